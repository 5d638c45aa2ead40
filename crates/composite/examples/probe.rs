//! probe
use composite::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let noise: f64 = args.get(1).map_or(1e-4, |s| s.parse().unwrap());
    let counts: u64 = args.get(2).map_or(0, |s| s.parse().unwrap());
    let w: f64 = args.get(3).map_or(10.0, |s| s.parse().unwrap());
    let seeds: u64 = args.get(4).map_or(3, |s| s.parse().unwrap());
    for &m in &[0.0, 0.1, 0.2, 0.3, 0.4, 0.5] {
        let mut opts = LearningOptions::default();
        opts.filter = if w > 0.0 { Some(adp::radp::DataFilter { cutoff_rad_s: w, order: 2 }) } else { None };
        let clean = Scenario::paper(m);
        let l0 = learn(&clean, &opts).unwrap();
        let mut errs = vec![];
        for seed in 0..seeds {
            let sc = Scenario { measurement_noise_rad: noise, encoder_counts_per_rev: counts, noise_seed: seed, ..Scenario::paper(m) };
            match learn(&sc, &opts) {
                Ok(l) => errs.push(format!("{:.2e} (lqr {:.2e})", relative_gain_error(l.k_learned, l0.k_learned), l.relative_error)),
                Err(e) => errs.push(format!("err {e}")),
            }
        }
        println!("m {m}: clean vs lqr {:.2e}; noisy vs clean {:?}", l0.relative_error, errs);
    }
}
