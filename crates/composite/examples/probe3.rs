//! probe3: short-window learning accuracy
use composite::*;
use adp::radp::{DataFilter, SumOfSines};
fn main() {
    let k0 = lqr_gain(&flex_model::ArmConfig::default_arm(0.0), [1.0, 0.1], 1.0).unwrap();
    let amp: f64 = std::env::var("AMP").map_or(0.2, |s| s.parse().unwrap());
    let ie: f64 = std::env::var("IE").map_or(1.0, |s| s.parse().unwrap());
    let noise: f64 = std::env::var("NOISE").map_or(1e-12, |s| s.parse().unwrap());
    for &(lo, hi) in &[(0.3, 2.0), (1.0, 3.0), (2.0, 5.0)] {
        for &dur in &[1.5, 2.5, 5.0] {
            for &(w, ord) in &[(10.0, 2usize), (5.0, 2), (5.0, 3), (3.0, 3)] {
                let mut line = format!("band {lo}-{hi} dur {dur} filt {w}/{ord}:");
                for &m in &[0.0, 0.2] {
                    let opts = LearningOptions {
                        k0,
                        exploration: Some(SumOfSines::sines(8, amp, lo, hi)),
                        duration_s: dur,
                        filter: if std::env::var("NOFILT").is_ok() { None } else { Some(DataFilter { cutoff_rad_s: w, order: ord }) },
                        initial_error_rad: ie,
                        ..LearningOptions::default()
                    };
                    let mut sc = Scenario { measurement_noise_rad: noise, ..Scenario::paper(m) };
                    if std::env::var("STIFF").is_ok() { sc.arm.flexural_rigidity_n_m2 *= 1e4; }
                    match learn(&sc, &opts) {
                        Ok(l) => line += &format!(" m{m}: {:.2e} (cond {:.1e})", l.relative_error, l.radp.condition),
                        Err(e) => line += &format!(" m{m}: err {}", &e.to_string()[..30]),
                    }
                }
                println!("{line}");
            }
        }
    }
}
