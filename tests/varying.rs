//! Varying loads: grasp and release with online re-learning, against the LQR gain of the
//! payload in force (which the controller is never told).

use composite::{CompositeError, FastLaw, LearningOptions, PayloadSwitch, RelearnOptions, Scenario, VaryingScenario, learn, run_varying};

fn initial_gain() -> [f64; 2] {
    learn(&Scenario::paper(0.0), &LearningOptions::default()).unwrap().k_learned
}

#[test]
fn grasp_and_release_with_relearning() {
    let sc = VaryingScenario::grasp_release();
    let k0 = initial_gain();
    let on = run_varying(&sc, k0, FastLaw::DEFAULT, &RelearnOptions::default()).unwrap();
    let off = run_varying(&sc, k0, FastLaw::DEFAULT, &RelearnOptions { enabled: false, ..RelearnOptions::default() }).unwrap();
    eprintln!("VARY steps on {:?}\n off {:?}", on.steps, off.steps);
    eprintln!("VARY checks on {:?}\n off {:?}", on.gain_checks, off.gain_checks);
    for e in &on.events {
        eprintln!(
            "VARY event t {:.2} acc {} {} before {:?} learned {:?} lqr {:?} err {:.2e} -> {:.2e}",
            e.time_s, e.accepted, e.reason, e.k_before, e.k_learned, e.k_lqr_current, e.error_before, e.error_learned
        );
    }
    // Tracking after each setpoint change stays within the composite limits: settled to 2 %
    // before the next change, overshoot below 10 %.
    for &(t, settling, overshoot) in &on.steps {
        assert!(settling.is_finite(), "step at {t} did not settle");
        assert!(overshoot < 10.0, "step at {t}: overshoot {overshoot}");
    }
    // Just before the release (0.2 kg in force since 20 s) and at the end (0 kg since 40 s), the
    // re-learned gain is within 1 % of the LQR gain of the current payload.
    for &(t, k, err) in &on.gain_checks[1..] {
        assert!(err < 0.01, "at {t}: K {k:?}, error {err}");
    }
    // With re-learning off, the fixed gain is ~2 % off while the payload is held.
    assert!(off.gain_checks[1].2 > 0.015, "{:?}", off.gain_checks);
    assert!(on.events.iter().any(|e| e.accepted));
    // The whole-run measures (every sample) that the README and docs/figures/varying.md state
    // come from this code: the same table, to its printed digits.
    let opts = RelearnOptions::default();
    let a_on = composite::adaptation(&on, &sc, opts.q, opts.r).unwrap();
    let a_off = composite::adaptation(&off, &sc, opts.q, opts.r).unwrap();
    let excess = composite::longest_excess_s(&on.times, &a_on, &a_off, 0.01);
    let table = composite::adaptation_table(sc.horizon_s, &a_on, &a_off, excess);
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let committed = std::fs::read_to_string(root.join("docs/figures/varying.md")).unwrap();
    assert_eq!(committed, table, "regenerate docs/figures with `cargo xtask figures --out docs/figures --no-data`");
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let rows = &table[table.find("| | re-learning").unwrap()..];
    assert!(readme.contains(rows), "README.md's varying-load table differs from:\n{rows}");
    // Integral of the error over time: the trapezoid of the recorded errors, bounded by the largest.
    assert!(a_on.integral_s <= a_on.max_error * sc.horizon_s && a_on.integral_s > 0.0);
}

#[test]
fn bad_varying_inputs_are_typed_errors() {
    let k = [1.0, 2.14];
    let mut sc = VaryingScenario::grasp_release();
    sc.switches[1].time_s = 70.0;
    assert!(matches!(
        run_varying(&sc, k, FastLaw::DEFAULT, &RelearnOptions::default()),
        Err(CompositeError::InvalidParameter { name: "switch time_s", .. })
    ));
    let mut sc = VaryingScenario::grasp_release();
    sc.switches[0] = PayloadSwitch { time_s: 20.0, payload_kg: -0.2, payload_inertia_kg_m2: 0.0 };
    assert!(matches!(
        run_varying(&sc, k, FastLaw::DEFAULT, &RelearnOptions::default()),
        Err(CompositeError::Model(flex_model::ModelError::InvalidParameter { name: "payload_kg", .. }))
    ));
    let sc = VaryingScenario::grasp_release();
    let short = RelearnOptions { window_rows: 4, ..RelearnOptions::default() };
    assert!(matches!(run_varying(&sc, k, FastLaw::DEFAULT, &short), Err(CompositeError::InvalidParameter { name: "window_rows", .. })));
}

#[test]
fn sweep_points_end_with_a_result_and_finite_metrics() {
    // Extremes of the sweep's ranges: every run ends with a result whose metrics are finite (no
    // NaN). Noise-free, the learned gain stays within 1.5 % of the true LQR gain (≲ 1 % measured
    // at the stiffness and payload extremes). With noise on θ no accuracy is claimed: noisy
    // endpoints bias δ_xx (errors in variables); 1e-4 rad gave a 5 % error here, measured.
    for p in [
        composite::SweepPoint { payload_kg: 0.5, ei_scale: 0.8, hub_inertia_scale: 1.2, noise_rad: 1e-4, seed: 1 },
        composite::SweepPoint { payload_kg: 0.0, ei_scale: 1.2, hub_inertia_scale: 0.8, noise_rad: 0.0, seed: 2 },
    ] {
        let m = composite::sweep_point(&p, 12.0).unwrap();
        eprintln!("SWEEP {p:?}: {m:?}");
        assert!(m.gain_error.is_finite() && m.settling_time_s.is_finite() && m.vibration_decay_time_s.is_finite());
        if p.noise_rad == 0.0 {
            assert!(m.gain_error < 0.015, "{m:?}");
        }
    }
    // Noise far above the exploration's θ excursion (1 mrad vs ~10 mrad): the iteration does not
    // converge on such data, and says so with a typed error instead of returning a gain.
    let loud = composite::SweepPoint { payload_kg: 0.2, ei_scale: 1.0, hub_inertia_scale: 1.0, noise_rad: 1e-3, seed: 3 };
    match composite::sweep_point(&loud, 5.0) {
        Ok(m) => assert!(m.gain_error.is_finite()),
        Err(e) => assert!(matches!(e, CompositeError::Adp(_)), "{e}"),
    }
    // A noise level that is not a standard deviation is a typed error.
    let bad = composite::SweepPoint { payload_kg: 0.1, ei_scale: 1.0, hub_inertia_scale: 1.0, noise_rad: -1.0, seed: 0 };
    assert!(matches!(composite::sweep_point(&bad, 5.0), Err(CompositeError::InvalidParameter { name: "measurement_noise_rad", .. })));
}

#[test]
fn the_bellman_residual_detects_the_grasp_and_the_release_and_nothing_else() {
    // Measured: the grasp (20 s) is detected at 20.30 s and the release (40 s) at 40.15 s; the
    // same schedule without a payload change raises no alarm in 60 s. The bound of 0.5 s is
    // the detector's 4-row average (0.2 s) plus the rows the change needs to show in the data.
    let k0 = initial_gain();
    let options =
        RelearnOptions { detection: composite::ChangeDetection { enabled: true, ..Default::default() }, ..RelearnOptions::default() };
    let sc = VaryingScenario::grasp_release();
    let on = run_varying(&sc, k0, FastLaw::DEFAULT, &options).unwrap();
    for switch in [20.0, 40.0] {
        let d = on.detections.iter().find(|&&t| t >= switch).copied();
        assert!(d.is_some_and(|t| t - switch < 0.5), "switch at {switch}: detections {:?}", on.detections);
    }
    let quiet = VaryingScenario { switches: vec![], ..VaryingScenario::grasp_release() };
    let r = run_varying(&quiet, k0, FastLaw::DEFAULT, &options).unwrap();
    assert!(r.detections.is_empty(), "false alarms at {:?}", r.detections);
    assert!(!r.detection_statistic.is_empty(), "the detector ran");
}
