//! The Kalman observer of `[sensors] measured = "tip" | "root-strain"` (composite::observer): the
//! composite controller on θ plus one deflection sensor against the ideal (modal-state) case.

use composite::spec::{ScenarioSpec, run_scenario};

fn spec(payload: f64, extra: &str) -> ScenarioSpec {
    let text = format!("name = \"observer\"\n[arm]\npayload_kg = {payload}\n{extra}\n[simulation]\nhorizon_s = 20.0\nrecord_every = 100\n");
    flexarm::scenario_file::parse_scenario("observer.toml", &text).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn observer_on_tip_or_root_strain_with_noise_meets_the_ideal_targets() {
    let ideal = run_scenario(&spec(0.1, "")).unwrap().metrics;
    // Measured at 0.1 kg, 20 s: ideal settling 9.04 s, overshoot 4.00 %, vibration below 1 %
    // after 1.82 s; with θ noise 1e-4 rad and the observer on the tip or the root curvature:
    // 9.14 s, 3.57 %, 1.82 s (the noise, not the observer, moves the learned gain by 1.7 %,
    // issue 16). Margins: +0.25 s of settling (2.5× the measured +0.10 s), +0.1 s of vibration
    // decay (measured +0.00 s), overshoot no worse than the ideal's + 0.5 points.
    for sensor in ["tip", "root-strain"] {
        for noise in [0.0, 1e-4] {
            let r = run_scenario(&spec(0.1, &format!("[sensors]\nmeasured = \"{sensor}\"\ntheta_noise_rad = {noise}"))).unwrap();
            let m = r.metrics;
            assert!(
                m.settling_time_s < ideal.settling_time_s + 0.25,
                "{sensor}, {noise}: settling {} vs {}",
                m.settling_time_s,
                ideal.settling_time_s
            );
            assert!(
                m.vibration_decay_time_s < ideal.vibration_decay_time_s + 0.1,
                "{sensor}, {noise}: vibration {} vs {}",
                m.vibration_decay_time_s,
                ideal.vibration_decay_time_s
            );
            assert!(m.overshoot_percent < ideal.overshoot_percent + 0.5, "{sensor}, {noise}: overshoot {}", m.overshoot_percent);
            if noise == 0.0 {
                // Noise-free, the estimate leaves the learned gain as the ideal case's (8.844e-4 vs 8.842e-4).
                assert!((r.gain_error.unwrap() - 8.842e-4).abs() < 1e-5, "{sensor}: {:?}", r.gain_error);
            }
        }
    }
}

#[test]
fn observer_on_the_finite_element_truth() {
    // The observer is designed on the 2-mode model and fed the FE arm's tip deflection (its last
    // node) with 1e-4 rad θ noise. Measured: settling 8.96 / 9.88 s, vibration below 1 % after
    // 1.96 / 2.21 s at 0 / 0.5 kg (ideal: 8.86 / 9.71 s and 1.96 / 2.19 s).
    for (p, settle, vib) in [(0.0, 8.86, 1.96), (0.5, 9.71, 2.19)] {
        let r =
            run_scenario(&spec(p, "[sensors]\nmeasured = \"tip\"\ntheta_noise_rad = 1e-4\n[truth]\nmodel = \"finite-element\"")).unwrap();
        let m = r.metrics;
        assert!(m.settling_time_s < settle + 0.3, "{p} kg: settling {}", m.settling_time_s);
        assert!(m.vibration_decay_time_s < vib + 0.1, "{p} kg: vibration {}", m.vibration_decay_time_s);
    }
}

#[test]
fn observer_keys_are_checked() {
    let err =
        flexarm::scenario_file::parse_scenario("o.toml", "[sensors]\nmeasured = \"tip\"\ntip_noise_m = -1.0\n").unwrap_err().to_string();
    assert!(err.contains("sensors.tip_noise_m") && err.contains(">= 0"), "{err}");
    let err =
        flexarm::scenario_file::parse_scenario("o.toml", "[sensors]\nmeasured = \"tip\"\n[[payload]]\ntime_s = 5.0\npayload_kg = 0.2\n")
            .unwrap_err()
            .to_string();
    assert!(err.contains("sensors.measured") && err.contains("single steps"), "{err}");
}

/// The observer is really in the loop (issue 27: the tests above also pass with the observer
/// bypassed, since they only bound metrics by the ideal case): its estimate q̂ is recorded, it
/// differs from the true q early (the observer starts from rest while the arm deflects under the
/// first torque) and converges to it (a bypass gives q̂ = q from the first sample), and the run
/// with the observer differs from the modal-state run.
#[test]
fn the_observer_estimate_is_what_the_controller_uses() {
    use composite::{ControllerKind, FastLaw, SlowLaw, run};
    let base = spec(0.1, "").scenario();
    let k = composite::lqr_gain(&base.arm, composite::SlowWeights::PAPER).unwrap();
    let kind = ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::DEFAULT };
    let ideal = run(&base, &kind).unwrap();
    let sc = composite::Scenario { measured: composite::observer::Measured::Tip, ..base.clone() };
    let r = run(&sc, &kind).unwrap();
    let est = r.estimate.as_ref().expect("an observer run records its estimate");
    assert_eq!(est.len(), 2, "one series per design mode");
    let len = est[0].len().min(r.times.len());
    let err = |from: usize, to: usize| -> f64 {
        let mut worst = 0.0f64;
        for (q, qh) in r.q.iter().zip(est) {
            let peak = q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for k in from..to {
                worst = worst.max((q[k] - qh[k]).abs() / peak);
            }
        }
        worst
    };
    // Measured (0.1 kg, no noise, records every 100 samples): the largest error relative to each
    // mode's peak is 0.29 over the first 40th of the run (the observer's transient) and 8.4e-4
    // over its last half. Bounds: above 1e-3 early (a bypass is exactly 0; checked by feeding
    // the controller the true state: this test then fails), below 1e-2 late (12× the measured).
    let early = err(1, len / 40);
    let late = err(len / 2, len);
    assert!(early > 1e-3, "early estimate error {early:e}: the estimate equals the truth, is the observer bypassed?");
    assert!(late < 1e-2, "late estimate error {late:e}: the observer does not converge");
    // The observer's estimate drives the control: the torques of the two runs differ.
    let dt: f64 = ideal.torque.iter().zip(&r.torque).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(dt > 1e-6, "torques equal to {dt:e}: the controller ignores the estimate");
}
