//! The one-link pipeline against closed forms and statistics: the slow LQR gain of J_t θ̈ = τ,
//! what the controller measures through an encoder and through seeded Gaussian noise (read back
//! from the slow torque it applied at the recorded states).
#![allow(missing_docs)]

use composite::{ControllerKind, FastLaw, Scenario, SlowLaw, SlowWeights, lqr_gain, run};
use flex_model::{ArmConfig, ArmModel, ArmParams};
use sp_decompose::Decomposition;

#[test]
fn the_slow_lqr_gain_is_the_double_integrators_closed_form() {
    // x^s = [ψ − θ_d, ψ̇], J_t ψ̈ = τ^s: K = [√(q₁/r), √((q₂ + 2J_t√(q₁r))/r)].
    for payload in [0.0, 0.2, 1.0] {
        let arm = ArmConfig::default_arm(payload);
        let jt = ArmParams::new(arm.clone()).unwrap().total_inertia_kg_m2();
        for w in [SlowWeights::PAPER, SlowWeights { q: [10.0, 0.0], r: 0.5 }, SlowWeights { q: [2.0, 3.0], r: 4.0 }] {
            let [q1, q2] = w.q;
            let k = lqr_gain(&arm, w).unwrap();
            let want = [(q1 / w.r).sqrt(), ((q2 + 2.0 * jt * (q1 * w.r).sqrt()) / w.r).sqrt()];
            // The CARE's residual is checked at 1e-10; measured agreement 1e-15.
            for (g, e) in k.iter().zip(want) {
                assert!((g - e).abs() < 1e-9 * e, "payload {payload}, {w:?}: {k:?} against {want:?}");
            }
        }
    }
    assert!(lqr_gain(&ArmConfig { length_m: -1.0, ..ArmConfig::default() }, SlowWeights::PAPER).is_err());
}

/// ψ − θ_d of recorded sample k (its rates set to 0: the callers' slow law has k₂ = 0), and the
/// τ^s the controller applied there.
fn slow_at(r: &composite::RunResult, dec: &Decomposition, k: usize, sp: f64) -> (f64, f64) {
    let mut x = vec![r.theta[k]];
    x.extend(r.q.iter().map(|s| s[k]));
    x.extend(std::iter::repeat_n(0.0, 1 + r.q.len()));
    let [e1, _] = dec.slow_state(&x, sp, 0.0).unwrap();
    (e1, r.torque_slow[k])
}

fn scenario(counts: u64, noise: f64) -> Scenario {
    Scenario {
        horizon_s: 2.0,
        sample_time_s: 1e-3,
        record_every: 1,
        encoder_counts_per_rev: counts,
        measurement_noise_rad: noise,
        noise_seed: 11,
        ..Scenario::paper(0.1)
    }
}

#[test]
fn the_encoder_rounds_the_measured_angle_and_the_noise_has_its_standard_deviation() {
    // With the proportional slow law τ^s = −k₁(ψ_m − θ_d) and ψ_m = ψ + (θ_m − θ), the
    // measurement error at each recorded sample is θ_m − θ = −τ^s/k₁ − (ψ − θ_d), ψ from the
    // recorded true state (the final sample has no evaluation of its own).
    let k = [3.0, 0.0];
    let kind = ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::None };
    let dec = Decomposition::new(&ArmModel::new(&ArmParams::new(Scenario::paper(0.1).arm).unwrap()).unwrap()).unwrap();
    let error_of = |s: &Scenario| {
        let r = run(s, &kind).unwrap();
        (0..r.times.len() - 1)
            .map(|j| {
                let (e1, ts) = slow_at(&r, &dec, j, s.setpoint_rad);
                (-ts / k[0] - e1, r.theta[j])
            })
            .collect::<Vec<_>>()
    };
    // Ideal sensor: no measurement error (up to the rounding of ψ's products).
    for (e, _) in error_of(&scenario(0, 0.0)) {
        assert!(e.abs() < 1e-12, "{e}");
    }
    // An encoder of 4096 counts: θ_m is the nearest multiple of 2π/4096.
    let step = 2.0 * std::f64::consts::PI / 4096.0;
    let errs = error_of(&scenario(4096, 0.0));
    for (e, theta) in &errs {
        let want = (theta / step).round() * step - theta;
        assert!((e - want).abs() < 1e-12, "θ = {theta}: error {e} against {want}");
    }
    assert!(errs.iter().any(|(e, _)| e.abs() > 0.25 * step));
    // Noise of 1 mrad: 2000 samples of mean 0 and standard deviation 1e-3 (the sample's
    // standard deviation is within 5 % of σ with probability 1 − 2e-6 for 2000 Gaussian draws:
    // its relative standard error is 1/√(2·2000) = 1.6 %; the mean within 4σ/√n).
    let errs: Vec<f64> = error_of(&scenario(0, 1e-3)).into_iter().map(|(e, _)| e).collect();
    let n = errs.len() as f64;
    let mean = errs.iter().sum::<f64>() / n;
    let sd = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!(mean.abs() < 4.0 * 1e-3 / n.sqrt(), "mean {mean:e}");
    assert!((sd / 1e-3 - 1.0).abs() < 0.05, "sd {sd:e}");
    // Successive draws are uncorrelated (lag-1 autocorrelation within 4/√n of 0).
    let lag1 = errs.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum::<f64>() / ((n - 1.0) * sd * sd);
    assert!(lag1.abs() < 4.0 / n.sqrt(), "lag-1 autocorrelation {lag1}");
    // Noise and encoder together: the noisy angle is rounded.
    let step = 2.0 * std::f64::consts::PI / 1024.0;
    for (e, theta) in error_of(&scenario(1024, 1e-3)) {
        let m = theta + e;
        assert!(((m / step) - (m / step).round()).abs() < 1e-6, "θ_m = {m} is not on the 1024-count grid");
    }
}

#[test]
fn a_runs_records_are_the_controllers_parts_at_the_recorded_samples() {
    let kind = ControllerKind::Composite { slow: SlowLaw::Gain([3.0, 0.0]), fast: FastLaw::None };
    let dec = Decomposition::new(&ArmModel::new(&ArmParams::new(Scenario::paper(0.1).arm).unwrap()).unwrap()).unwrap();
    let model = ArmModel::new(&ArmParams::new(Scenario::paper(0.1).arm).unwrap()).unwrap();
    for every in [1, 3, 10] {
        let s = Scenario { record_every: every, ..scenario(0, 0.0) };
        let r = run(&s, &kind).unwrap();
        // Samples 0, r, 2r, … of the 2000, and the final state at 2 s.
        let len = r.times.len();
        assert_eq!(len, 2000usize.div_ceil(every) + 1);
        for (j, t) in r.times[..len - 1].iter().enumerate() {
            assert!((t - 1e-3 * (j * every) as f64).abs() < 1e-12, "{every}: record {j} at {t}");
        }
        assert!((r.times[len - 1] - 2.0).abs() < 1e-12);
        for j in 0..r.times.len() - 1 {
            // τ^s of the proportional law at the recorded state itself.
            let (e1, ts) = slow_at(&r, &dec, j, s.setpoint_rad);
            assert!((ts + 3.0 * e1).abs() < 1e-12, "{every}: record {j}: τ^s = {ts} against {}", -3.0 * e1);
            assert_eq!(r.torque[j], r.torque_slow[j] + r.torque_fast[j]);
            // The tip deflection of the recorded modal coordinates, Σφ_i(L)q_i.
            let mut x = vec![r.theta[j]];
            x.extend(r.q.iter().map(|q| q[j]));
            x.extend(std::iter::repeat_n(0.0, 1 + r.q.len()));
            assert!((r.tip[j] - model.tip_deflection(&x).unwrap()).abs() < 1e-15);
        }
        assert_eq!(r.boundary_width, None);
        if every == 1 {
            // Every sample recorded: the torque measures are those of the recorded torque (the
            // last record repeats the held input).
            let peak = r.torque.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let tv: f64 = r.torque.windows(2).map(|w| (w[1] - w[0]).abs()).sum();
            assert_eq!(r.metrics.peak_torque_n_m, peak);
            assert!((r.metrics.torque_total_variation - tv).abs() < 1e-12 * tv, "{} against {tv}", r.metrics.torque_total_variation);
        }
    }
}
