//! Varying loads: grasp and release with online re-learning, against the LQR gain of the
//! payload in force (which the controller is never told).

use composite::{CompositeError, FastLaw, LearningOptions, PayloadSwitch, RelearnOptions, Scenario, VaryingScenario, learn, run_varying};

/// A shipped varying-load scenario file, its schedule and its comparison with the fixed gain.
fn compare(file: &str, text: &str, seed: Option<u64>, switches: bool) -> (VaryingScenario, composite::Comparison) {
    let spec = flexarm::scenario_file::parse_scenario(file, text).unwrap();
    let mut sc = spec.varying();
    if let Some(seed) = seed {
        sc.noise_seed = seed;
    }
    if !switches {
        sc.switches.clear();
    }
    let c = spec.compare_relearning(&sc).unwrap();
    (sc, c)
}

const GRASP: &str = include_str!("../scenarios/grasp_release.toml");
const MULTI: &str = include_str!("../scenarios/multi_step.toml");
const NOISY: &str = include_str!("../scenarios/grasp_release_noisy.toml");
const RAMP: &str = include_str!("../scenarios/payload_ramp.toml");

#[test]
fn relearning_follows_the_grasp_and_the_release_within_3_s_and_beats_the_fixed_gain() {
    let (sc, c) = compare("grasp_release.toml", GRASP, None, true);
    let (on, off) = (&c.relearning_adaptation, &c.fixed_adaptation);
    eprintln!(
        "VARY recovery {:?} integral {:.3} vs {:.3} excess {:.2} detections {:?}",
        on.recovery_s, on.integral_s, off.integral_s, c.longest_excess_s, c.relearning.detections
    );
    // Issue 16's three whole-run measures. Measured: within 1 % for good 1.75 s after the grasp
    // (learned from the 1.5 s of rows before the step at 22 s) and 0.25 s after the release
    // (the stored 0 kg gain recalled); ∫ error 8.9 against 75.7 %·s; the longest stretch worse
    // than the fixed gain by > 1 % is 0.24 s (the release, until the recall).
    assert_eq!(on.recovery_s.len(), 2);
    for (i, r) in on.recovery_s.iter().enumerate() {
        assert!(*r <= 3.0, "switch {i}: within 1 % only after {r} s");
    }
    assert!(on.integral_s < 0.5 * off.integral_s, "∫ error {} vs fixed {}", on.integral_s, off.integral_s);
    assert!(c.longest_excess_s <= 1.0, "{} s worse than the fixed gain", c.longest_excess_s);
    // Both switches detected, within 0.5 s (measured 0.20 and 0.05 s), nothing else.
    assert_eq!(c.relearning.detections.len(), 2, "{:?}", c.relearning.detections);
    for (d, sw) in c.relearning.detections.iter().zip(&sc.switches) {
        assert!(*d > sw.time_s && *d - sw.time_s < 0.5, "switch at {}: detected at {d}", sw.time_s);
    }
    // Tracking after each setpoint change stays within the composite limits: settled to 2 %
    // before the next change, overshoot below 10 % (measured 8.86-9.04 s, 3.9-4.2 %).
    for st in &c.relearning.steps {
        assert!(st.settling_time_s.is_finite() && st.overshoot_percent < 10.0, "{st:?}");
        assert!(st.vibration_decay_time_s < 3.0, "{st:?}");
    }
    // The tables that the README and docs/figures/varying.md state come from this code.
    let section = c.section("Grasp (0 → 0.2 kg) at 20 s, release at 40 s", "grasp_release.toml");
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let committed = std::fs::read_to_string(root.join("docs/figures/varying.md")).unwrap();
    assert!(
        committed.contains(&section),
        "regenerate docs/figures with `cargo xtask figures --studies --out docs/figures --no-data`:\n{section}"
    );
    let docs = crate::common::docs_text();
    for table in [c.adaptation_table("").trim_start().to_string(), c.steps_table()] {
        assert!(docs.contains(&table), "the varying-load tables of docs/results.md differ from:\n{table}");
    }
}

#[test]
fn relearning_follows_a_payload_that_changes_three_times() {
    let (_, c) = compare("multi_step.toml", MULTI, None, true);
    let (on, off) = (&c.relearning_adaptation, &c.fixed_adaptation);
    eprintln!(
        "MULTI recovery {:?} integral {:.3} vs {:.3} excess {:.2} detections {:?}",
        on.recovery_s, on.integral_s, off.integral_s, c.longest_excess_s, c.relearning.detections
    );
    // Measured: within 1 % 1.75 s after 0 → 0.2 kg, 0.25 s after 0.2 → 0.05 kg (recall of the
    // 0 kg gain, 0.98 % off at 0.05 kg) and 1.60 s after 0.05 → 0.3 kg; ∫ error 15.5 against
    // 202.7 %·s, longest excess 0.24 s; detected after 0.20, 0.05 and 0.05 s.
    for (i, r) in on.recovery_s.iter().enumerate() {
        assert!(*r <= 3.0, "switch {i}: within 1 % only after {r} s ({:?})", on.recovery_s);
    }
    assert_eq!(c.relearning.detections.len(), 3, "{:?}", c.relearning.detections);
    assert!(on.integral_s < 0.5 * off.integral_s, "∫ error {} vs fixed {}", on.integral_s, off.integral_s);
    assert!(c.longest_excess_s <= 1.0, "{} s worse than the fixed gain", c.longest_excess_s);
    assert!(on.max_error <= off.max_error + 0.01, "{} vs {}", on.max_error, off.max_error);
    let r = &on.recovery_s;
    crate::common::assert_docs_say(&format!(
        "within 1 % {:.2}, {:.2} (recall of the 0 kg gain) and {:.2} s after the three changes, ∫ error {:.1} against {:.1} %·s, longest stretch worse than the fixed gain {:.2} s, no false alarm.",
        r[0],
        r[1],
        r[2],
        100.0 * on.integral_s,
        100.0 * off.integral_s,
        c.longest_excess_s
    ));
}

#[test]
fn relearning_follows_a_slow_payload_ramp() {
    let (_, c) = compare("payload_ramp.toml", RAMP, None, true);
    let (on, off) = (&c.relearning_adaptation, &c.fixed_adaptation);
    eprintln!("RAMP integral {:.3} vs {:.3} detections {:?}", on.integral_s, off.integral_s, c.relearning.detections);
    // Measured: ∫ error 37.9 against 218.1 %·s; the detector fires once, on the ramp's first
    // steps, and the sliding window follows the rest.
    assert!(on.integral_s < 0.25 * off.integral_s, "∫ error {} vs fixed {}", on.integral_s, off.integral_s);
    assert!(!c.relearning.detections.is_empty() && c.relearning.detections.len() <= 2, "{:?}", c.relearning.detections);
    crate::common::assert_docs_say(&format!("(∫ error {:.1} against {:.1} %·s;", 100.0 * on.integral_s, 100.0 * off.integral_s));
}

#[test]
fn the_identified_rigid_body_angle_follows_loads_far_from_the_design_one() {
    // A grasp of 0.5 kg on the 0 kg design: with c_1 identified from the rows, within 1 % 1.75 s
    // after the grasp and 0.25 s after the release (measured); with the design arm's c the
    // grasp takes 14.8 s (measured), which this test also holds, so it fails if the
    // identification stops mattering or stops working.
    let spec = flexarm::scenario_file::parse_scenario("grasp_release.toml", GRASP).unwrap();
    let mut sc = spec.varying();
    sc.switches[0].payload_kg = 0.5;
    let k0 = learn(&spec.scenario(), &spec.learning_options()).unwrap().k_learned;
    let mut options = spec.relearn_options();
    let identified = composite::compare_relearning(&sc, k0, spec.fast_law(), &options).unwrap();
    let r = &identified.relearning_adaptation.recovery_s;
    assert!(r[0] <= 3.0 && r[1] <= 3.0, "identified: {r:?}");
    options.slow_coordinate = composite::SlowCoordinate::RigidBody;
    let design = composite::compare_relearning(&sc, k0, spec.fast_law(), &options).unwrap();
    assert!(design.relearning_adaptation.recovery_s[0] > 5.0, "design c: {:?}", design.relearning_adaptation.recovery_s);
}

#[test]
fn no_false_alarm_without_a_change_and_detection_under_noise() {
    // Noise-free, the grasp/release schedule without its payload changes: no alarm in 60 s.
    let (_, quiet) = compare("grasp_release.toml", GRASP, None, false);
    assert!(quiet.relearning.detections.is_empty(), "false alarms at {:?}", quiet.relearning.detections);
    assert!(!quiet.relearning.detection_statistic.is_empty(), "the detector ran");
    // With 1e-4 rad θ noise (grasp_release_noisy.toml), seeds 0-7. Measured: no alarm in any of
    // the 8 runs without a change; 15 of the 16 changes detected (seed 1 misses the grasp),
    // after 0.85-1.1 s (grasp) and 0.2-0.55 s (release); one spurious alarm (seed 5, 55 s) in
    // the 8 runs with changes. The bounds below are those counts: a detector that got worse
    // fails them.
    let (mut detected, mut spurious) = (0, 0);
    let (mut integrals, mut fixed) = (vec![], vec![]);
    for seed in 0..8 {
        let (_, q) = compare("grasp_release_noisy.toml", NOISY, Some(seed), false);
        assert!(q.relearning.detections.is_empty(), "seed {seed}: false alarms at {:?}", q.relearning.detections);
        let (sc, c) = compare("grasp_release_noisy.toml", NOISY, Some(seed), true);
        let d = &c.relearning.detections;
        for (i, sw) in sc.switches.iter().enumerate() {
            let next = sc.switches.get(i + 1).map_or(sc.horizon_s, |n| n.time_s);
            let hits = d.iter().filter(|&&t| t > sw.time_s && t < next).count();
            if d.iter().any(|&t| t > sw.time_s && t - sw.time_s < 1.5) {
                detected += 1;
                spurious += hits - 1;
            } else {
                spurious += hits;
            }
        }
        assert!(c.relearning_adaptation.integral_s < c.fixed_adaptation.integral_s, "seed {seed}");
        integrals.push(100.0 * c.relearning_adaptation.integral_s);
        fixed.push(100.0 * c.fixed_adaptation.integral_s);
    }
    assert!(detected >= 15 && spurious <= 1, "{detected} of 16 detected, {spurious} spurious");
    crate::common::assert_docs_say(&format!("{detected} of the 16 changes detected"));
    crate::common::assert_docs_say(&format!(
        "∫ error {} against {} %·s, below the fixed gain for every seed.",
        crate::common::range(&integrals, 1),
        crate::common::range(&fixed, 1)
    ));
}

#[test]
fn learning_from_noisy_or_quantised_theta_stays_within_1_percent_of_the_noise_free_gain() {
    // The default data filter (10 rad/s, two stages) on the measured samples. Measured over
    // 0-0.5 kg: 1e-4 rad noise moves the gain by ≤ 3.7e-4 (raw data: 1.3-3.6 %), a 4096-count
    // encoder by ≤ 3.1e-3 (raw data: Kleinman's iteration breaks, a typed error).
    let mut worst = [0.0f64; 2];
    for m in [0.0, 0.1, 0.2, 0.3, 0.4, 0.5] {
        let clean = learn(&Scenario::paper(m), &LearningOptions::default()).unwrap().k_learned;
        for (i, (noise, counts)) in [(1e-4, 0), (0.0, 4096)].into_iter().enumerate() {
            let sc = Scenario { measurement_noise_rad: noise, encoder_counts_per_rev: counts, ..Scenario::paper(m) };
            let k = learn(&sc, &LearningOptions::default()).unwrap().k_learned;
            let err = composite::relative_gain_error(k, clean).unwrap();
            // The bound: within 1 % (measured ≤ 3.7e-4 and ≤ 3.1e-3, printed exactly below).
            assert!(err < 0.01, "{m} kg, noise {noise}, {counts} counts: {err:.2e}");
            worst[i] = worst[i].max(err);
        }
    }
    crate::common::assert_docs_say(&format!("moves the learned gain by ≤ {:.3} %", 100.0 * worst[0]));
    crate::common::assert_docs_say(&format!("a 4096-count encoder by ≤ {:.2} %", 100.0 * worst[1]));
    // The filter is what makes it: raw samples at 0.3 kg with the same noise leave a data misfit
    // of 3.3e-2 (measured), above composite's bound, and are refused; without the bound their
    // gain is 2.2 % off (measured), which the bound exists to keep from being returned.
    let sc = Scenario { measurement_noise_rad: 1e-4, ..Scenario::paper(0.3) };
    let raw = learn(&sc, &LearningOptions { filter: None, ..LearningOptions::default() });
    assert!(matches!(raw, Err(CompositeError::Adp(adp::AdpError::DataMismatch { .. }))), "{raw:?}");
    let mut unbounded = LearningOptions { filter: None, ..LearningOptions::default() };
    unbounded.radp.max_relative_residual = f64::INFINITY;
    let raw = learn(&sc, &unbounded).unwrap().k_learned;
    let clean = learn(&Scenario::paper(0.3), &LearningOptions::default()).unwrap().k_learned;
    assert!(composite::relative_gain_error(raw, clean).unwrap() > 0.01);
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
    // Extremes of the sweep's ranges: every run ends with a result whose metrics are finite.
    // Noise-free, the learned gain is within 1.5 % of the true LQR gain (0.84 % measured at
    // 0.5 kg, EI −20 %, J_h +20 %); through the data filter, 1e-4 rad of θ noise moves it by
    // 2.4e-4 (measured; 5 % before the filter) and 1e-3 rad still learns it to 0.24 %.
    let noisy = composite::SweepPoint { payload_kg: 0.5, ei_scale: 0.8, hub_inertia_scale: 1.2, noise_rad: 1e-4, seed: 1 };
    let clean = composite::SweepPoint { noise_rad: 0.0, ..noisy };
    let (mn, mc) = (composite::sweep_point(&noisy, 12.0).unwrap(), composite::sweep_point(&clean, 12.0).unwrap());
    for m in [&mn, &mc] {
        assert!(m.gain_error < 0.015 && m.settling_time_s.is_finite() && m.vibration_decay_time_s.is_finite(), "{m:?}");
    }
    assert!(composite::relative_gain_error(mn.k_learned, mc.k_learned).unwrap() < 2e-3, "{mn:?} vs {mc:?}");
    let loud = composite::SweepPoint { payload_kg: 0.2, ei_scale: 1.0, hub_inertia_scale: 1.0, noise_rad: 1e-3, seed: 3 };
    let m = composite::sweep_point(&loud, 5.0).unwrap();
    assert!(m.gain_error < 0.01, "{m:?}");
    // A noise level that is not a standard deviation is a typed error.
    let bad = composite::SweepPoint { payload_kg: 0.1, ei_scale: 1.0, hub_inertia_scale: 1.0, noise_rad: -1.0, seed: 0 };
    assert!(matches!(composite::sweep_point(&bad, 5.0), Err(CompositeError::InvalidParameter { name: "measurement_noise_rad", .. })));
}
