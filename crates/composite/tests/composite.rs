//! composite's own tests of its public API, held against references outside the code under
//! test: Euler–Bernoulli frequencies, the linearity of a static equilibrium in its load, the
//! documented defaults, the identity τ = τ^s + τ^f, LQR gains solved by adp's CARE, the
//! spectrum of the linearised closed loop. A mutant of composite is judged by rebuilding
//! composite alone (the root package's tests run the same pipeline through the front end).
#![allow(non_snake_case, missing_docs)]

use composite::chain::{ChainController, ChainFastLaw, ChainLearning, chain_linear_closed_loop, chain_lqr_gain};
use composite::chain_spec::ChainSpec;
use composite::spec::{ScenarioSpec, free_frequencies_hz, run_scenario};
use composite::{FuzzyPd, LearningOptions, Scenario, goal_warnings, learn, relative_gain_error};
use flex_model::{ArmConfig, ArmModel, ArmParams, ChainConfig, ChainModel, LinkConfig, TipConfig};
use serde_json::json;

fn spec(v: serde_json::Value) -> ScenarioSpec {
    serde_json::from_value(v).unwrap()
}

fn chain_spec(v: serde_json::Value) -> ChainSpec {
    serde_json::from_value(v).unwrap()
}

/// De Luca & Siciliano's two-link arm with 0.1 kg at the tip, under the LQR-designed composite
/// controller (no learning phase), for `horizon_s`.
fn dls_lqr(horizon_s: f64) -> ChainSpec {
    chain_spec(json!({
        "links": [{}, {}],
        "tip": { "payload_kg": 0.1, "payload_inertia_kg_m2": 5e-4 },
        "setpoint": [{ "time_s": 0.0, "theta_rad": [0.6, 0.4] }],
        "simulation": { "horizon_s": horizon_s, "sample_time_s": 1e-4, "record_every": 10 },
        "controller": { "kind": "lqr-composite", "q": [4.0, 4.0, 0.4, 0.4], "r": [1.0, 1.0] }
    }))
}

#[test]
fn free_frequencies_of_a_near_clamped_arm_are_the_euler_bernoulli_cantilevers() {
    // A hub inertia 1e6 times the default clamps the joint: the free frequencies tend to the
    // cantilever's, ω_i = (β_iL)²√(EI/(ρL⁴)) with β_1L = 1.875104069, β_2L = 4.694091133
    // (the first roots of 1 + cos βL cosh βL = 0). The clamped-mass modes of
    // a payload-free arm are those exact cantilever modes, so the only error is the hub's
    // finite inertia, ~(m/J) ≈ 1e-6 relative: held to 1e-5.
    let base = ArmConfig::default_arm(0.0);
    let arm = ArmConfig { hub_inertia_kg_m2: base.hub_inertia_kg_m2 * 1e6, n_modes: 3, ..base };
    let model = ArmModel::new(&ArmParams::new(arm.clone()).unwrap()).unwrap();
    let f = free_frequencies_hz(&model).unwrap();
    assert_eq!(f.len(), 3);
    let scale = (arm.flexural_rigidity_n_m2 / (arm.density_kg_per_m * arm.length_m.powi(4))).sqrt() / (2.0 * std::f64::consts::PI);
    for (i, bl) in [1.875_104_069, 4.694_091_133].iter().enumerate() {
        let exact = bl * bl * scale;
        assert!((f[i] - exact).abs() < 1e-5 * exact, "mode {}: {} Hz against {exact} Hz", i + 1, f[i]);
    }
    // With the default (light) hub the joint is free to counter-rotate: every free frequency
    // lies above its clamped one (the pinned-free beam is stiffer in its first mode).
    let free = free_frequencies_hz(&ArmModel::new(&ArmParams::default_arm(0.0).unwrap()).unwrap()).unwrap();
    assert!(free[0] > 1.01 * 1.875_104_069f64.powi(2) * scale, "{free:?}");
}

#[test]
fn relative_gain_error_is_the_euclidean_ratio_and_refuses_what_has_none() {
    // ‖[0.3, −0.4]‖ / ‖[3, 4]‖ = 0.5 / 5.
    let e = relative_gain_error([3.3, 3.6], [3.0, 4.0]).unwrap();
    assert!((e - 0.1).abs() < 1e-15, "{e}");
    assert_eq!(relative_gain_error([1.0, 2.0], [1.0, 2.0]).unwrap(), 0.0);
    assert!(relative_gain_error([1.0, 2.0], [0.0, 0.0]).is_err());
    assert!(relative_gain_error([f64::NAN, 2.0], [1.0, 2.0]).is_err());
}

#[test]
fn goal_warnings_name_what_was_not_reached() {
    assert!(goal_warnings("", 1.2, 3.0, true, 20.0).is_empty());
    let w = goal_warnings("joint 2", f64::NAN, 137.0, false, 10.0);
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(w[0].contains("angle of joint 2 does not settle") && w[0].contains("overshoot 137.0 %"), "{}", w[0]);
    assert!(w[1].contains("vibration of joint 2 does not decay") && w[1].contains("t = 10 s"), "{}", w[1]);
}

#[test]
fn fuzzy_ranges_must_be_positive_and_the_scale_not_negative() {
    let ok = FuzzyPd::default();
    assert!(ok.validate().is_ok());
    for (e, r, o) in [(0.0, 1.0, 1.0), (1.0, 0.0, 1.0), (-1.0, 1.0, 1.0), (1.0, 1.0, -1.0), (f64::NAN, 1.0, 1.0), (1.0, 1.0, f64::INFINITY)]
    {
        let f = FuzzyPd { error_range_rad: e, rate_range_rad_s: r, output_n_m: o };
        assert!(f.validate().is_err(), "({e}, {r}, {o}) accepted");
    }
    assert!(FuzzyPd { output_n_m: 0.0, ..ok }.validate().is_ok());
}

#[test]
fn a_step_torque_disturbance_offsets_the_equilibrium_in_proportion() {
    // PD slow law with the fast law: at rest the equilibrium is linear in the constant hub
    // torque d (every law is in its linear regime), so the steady offset θ(T) − θ_d is
    // proportional to d and has its sign; it is d/k_p for a rigid arm (k_p = 2 N m/rad), and
    // the fast law's share of the static torque moves it by a few per cent at most.
    let offset = |d: f64| {
        let mut v = json!({
            "controller": { "kind": "pd", "pd_gains": [2.0, 3.0] },
            "simulation": { "horizon_s": 20.0, "record_every": 100 }
        });
        if d != 0.0 {
            v["disturbance"] = json!({ "torque": { "kind": "step", "amplitude_n_m": d, "time_s": 0.0 } });
        }
        let r = run_scenario(&spec(v)).unwrap();
        let t = &r.trajectory;
        t.theta.last().unwrap() - t.theta_d.last().unwrap()
    };
    let (none, small, large) = (offset(0.0), offset(0.05), offset(0.1));
    // Measured: −2.0e-6 rad without d (the PD loop still settling at 20 s); with d = 0.05 N m
    // 0.024998 rad, 2e-6 relative from d/k_p once the undisturbed offset is removed, and twice
    // that at 0.1 N m to 1e-7: held to 1e-3 relative (room for the fast law's static share).
    assert!(none.abs() < 1e-4, "{none}");
    assert!((small - none - 0.025).abs() < 1e-3 * 0.025, "{small}");
    assert!(((large - none) - 2.0 * (small - none)).abs() < 1e-3 * large.abs(), "{small} {large}");
}

#[test]
fn learning_under_measurement_noise_finds_the_lqr_gain() {
    // θ measured with 1e-4 rad of white noise: the learning phase records what the controller
    // measured and integrates it (trapezoids, through the default data filter). Measured
    // 9.8e-4 (seed 3); held to twice that.
    let sc = Scenario { measurement_noise_rad: 1e-4, noise_seed: 3, ..Scenario::paper(0.1) };
    let l = learn(&sc, &LearningOptions::default()).unwrap();
    assert!(l.relative_error < 2e-3, "gain error {:.3e}: {:?} against {:?}", l.relative_error, l.k_learned, l.k_lqr);
}

#[test]
fn relearning_intervals_must_be_whole_sample_times() {
    let base = || json!({ "relearning": { "enabled": true, "interval_s": 0.05 } });
    assert!(spec(base()).validate().is_ok());
    for (interval, expected) in [(0.05005, "a whole number of sample times"), (5e-5, "at least one sample time"), (-1.0, "> 0")] {
        let mut v = base();
        v["relearning"]["interval_s"] = json!(interval);
        let e = spec(v).validate().unwrap_err().to_string();
        assert!(e.contains("relearning.interval_s") && e.contains(expected), "{interval}: {e}");
    }
}

#[test]
fn the_chain_defaults_are_the_documented_ones() {
    // K_0 = [I, I] (n rows of 2n), Q = diag(10 I, I), R = I for the library's learning options.
    let d = ChainLearning::default_for(2);
    assert_eq!(d.k0, vec![1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0]);
    assert_eq!(d.q, vec![10.0, 10.0, 1.0, 1.0]);
    assert_eq!(ChainLearning::default_for(1).k0, vec![1.0, 1.0]);
    // The scenario's K_0 in force: the same [I, I] unless given.
    let s = dls_lqr(1.0);
    assert_eq!(s.k0(), vec![1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0]);
    let three = chain_spec(json!({ "links": [{}, {}, {}] }));
    let k = three.k0();
    assert_eq!(k.len(), 18);
    for i in 0..3 {
        for j in 0..6 {
            assert_eq!(k[i * 6 + j], if j == i || j == 3 + i { 1.0 } else { 0.0 }, "K_0[{i}][{j}]");
        }
    }
    let given = chain_spec(json!({ "links": [{}], "learning": { "k0": [2.0, 3.0] } }));
    assert_eq!(given.k0(), vec![2.0, 3.0]);
}

#[test]
fn the_two_link_torque_is_slow_plus_fast_and_the_run_settles_without_warnings() {
    let r = dls_lqr(4.0).run().unwrap();
    let t = &r.trajectory;
    for i in 0..2 {
        assert_eq!(t.torque[i].len(), t.times.len());
        for k in 0..t.times.len() {
            assert!((t.torque[i][k] - (t.torque_slow[i][k] + t.torque_fast[i][k])).abs() <= 1e-12 * t.torque[i][k].abs().max(1.0));
        }
        // Both parts act: the slow torque moves with the state, the fast one damps the links.
        let spread = |s: &[f64]| s.iter().copied().fold(f64::NEG_INFINITY, f64::max) - s.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(spread(&t.torque_slow[i]) > 0.1, "joint {i}: τ^s spread {}", spread(&t.torque_slow[i]));
        assert!(spread(&t.torque_fast[i]) > 1e-3, "joint {i}: τ^f spread {}", spread(&t.torque_fast[i]));
    }
    // The learned run of the same arm settles in 2.76 / 2.38 s (root tests, docs/two_link.md);
    // the LQR design likewise within 4 s, with no warning.
    for i in 0..2 {
        assert!(r.metrics.settling_time_s[i] < 3.5, "{:?}", r.metrics.settling_time_s);
    }
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    // Cut at 1 s the same run has not settled: it completes and says so, per joint.
    let short = dls_lqr(1.0).run().unwrap();
    assert!(short.warnings.iter().any(|w| w.contains("angle of joint 1 does not settle")), "{:?}", short.warnings);
}

#[test]
fn a_rigid_chain_takes_no_fast_law() {
    let rigid = |law: &str| {
        chain_spec(json!({
            "links": [{ "rigid": true }, { "rigid": true }],
            "simulation": { "horizon_s": 1.0, "sample_time_s": 1e-3, "record_every": 10 },
            "controller": { "kind": "lqr-composite", "fast": { "law": law } }
        }))
        .run()
    };
    let e = rigid("reaching").unwrap_err().to_string();
    assert!(e.contains("controller.fast.law"), "{e}");
    let r = rigid("none").unwrap();
    assert!(r.trajectory.torque_fast.iter().flatten().all(|f| *f == 0.0));
}

#[test]
fn the_linearised_two_link_loop_is_stable_with_the_fast_law() {
    let model =
        ChainModel::new(&ChainConfig { links: vec![LinkConfig::default(), LinkConfig::default()], tip: TipConfig::default() }).unwrap();
    let sp = [0.6, 0.4];
    let k = chain_lqr_gain(&model, &sp, &[4.0, 4.0, 0.4, 0.4], &[1.0, 1.0]).unwrap();
    let c = ChainController::new(&model, &k, ChainFastLaw::DEFAULT, &sp, None).unwrap();
    let a = chain_linear_closed_loop(&model, &c).unwrap();
    // x = [q, q̇] of 2 joints and 4 modes: 12 states.
    assert_eq!((a.nrows(), a.ncols()), (12, 12));
    let re: Vec<f64> = a.complex_eigenvalues().iter().map(|z| z.re).collect();
    // Measured max Re λ = −0.03 (the weakly controllable 101 rad/s mode).
    assert!(re.iter().all(|r| *r < -0.01), "{re:?}");
}

#[test]
fn grasp_and_release_relearns_the_lqr_gain_and_reports_both_runs() {
    use composite::{Decision, FastLaw, RelearnOptions, VaryingScenario, compare_relearning, lqr_gain};
    let sc = VaryingScenario::grasp_release();
    let c = compare_relearning(&sc, [1.0, 2.14], FastLaw::DEFAULT, &RelearnOptions::default()).unwrap();
    let on = &c.relearning;
    // Every accepted gain is the LQR gain (solved by adp's CARE on the true slow model, which
    // the learner never sees) of one of the two payloads the arm carries, 0 or 0.2 kg, to 1 %
    // (measured ≤ 0.04 % without an actuator delay, README); a solve at a switch still sees
    // the old payload's window. While the payload is held the 0.2 kg gain is learned.
    let weights = composite::SlowWeights::PAPER;
    let k_of = |p: f64| lqr_gain(&ArmConfig { payload_kg: p, ..sc.arm.clone() }, weights).unwrap();
    let (k_empty, k_held) = (k_of(0.0), k_of(0.2));
    let accepted: Vec<_> = on.events.iter().filter(|e| matches!(e.decision, Decision::Accepted { .. })).collect();
    for e in &accepted {
        let k = e.k_learned.unwrap();
        let err = relative_gain_error(k, k_empty).unwrap().min(relative_gain_error(k, k_held).unwrap());
        assert!(err < 1e-2, "t = {}: {k:?} against {k_empty:?} / {k_held:?}", e.time_s);
    }
    assert!(
        accepted.iter().any(|e| e.time_s > 20.0 && e.time_s < 40.0 && relative_gain_error(e.k_learned.unwrap(), k_held).unwrap() < 1e-2),
        "{:?}",
        on.events.iter().map(|e| (e.time_s, &e.decision)).collect::<Vec<_>>()
    );
    // The run ends on the empty arm: its final gain is the 0 kg LQR gain.
    assert!(relative_gain_error(on.final_gain, k_empty).unwrap() < 1e-2, "{:?} against {k_empty:?}", on.final_gain);
    assert!(on.final_gain_error < 1e-2, "{}", on.final_gain_error);
    // The gain held fixed never changes.
    assert!(c.fixed.gain.iter().all(|k| *k == [1.0, 2.14]));
    // Each of the three setpoint steps settles and its vibration decays within 3 s (the
    // paper's bound; measured 1.3-2.5 s), in both runs.
    for r in [on, &c.fixed] {
        assert_eq!(r.steps.len(), 3);
        for s in &r.steps {
            assert!(s.settling_time_s.is_finite() && s.vibration_decay_time_s.is_finite() && s.vibration_decay_time_s < 3.0, "{s:?}");
        }
        assert!(r.metrics.vibration_decay_time_s.is_finite(), "{:?}", r.metrics);
    }
    // The report names the schedule, the detections and both runs' steps.
    let text = c.section("Grasp and release", "grasp_release.toml");
    assert!(text.starts_with("## Grasp and release (`scenarios/grasp_release.toml`)"), "{text}");
    assert!(text.contains("Changes detected at [s]:"), "{text}");
    for t in &on.detections {
        assert!(text.contains(&format!("{t:.2}")), "{t} missing from {text}");
    }
    assert!(text.contains("| step at [s] |") && text.matches("\n| ").count() >= 3 + 2, "{text}");
}

#[test]
fn a_sweep_point_is_the_arm_it_names() {
    use composite::{SweepPoint, lqr_gain, nominal_arm, sweep_point};
    let point = SweepPoint { payload_kg: 0.1, ei_scale: 0.5, hub_inertia_scale: 2.0, noise_rad: 0.0, seed: 1 };
    let m = sweep_point(&point, 10.0).unwrap();
    let n = nominal_arm();
    let arm = ArmConfig {
        payload_kg: 0.1,
        flexural_rigidity_n_m2: 0.5 * n.flexural_rigidity_n_m2,
        hub_inertia_kg_m2: 2.0 * n.hub_inertia_kg_m2,
        ..n
    };
    let k = lqr_gain(&arm, composite::SlowWeights::PAPER).unwrap();
    assert!(relative_gain_error(m.k_lqr_true, k).unwrap() < 1e-12, "{:?} against {k:?}", m.k_lqr_true);
    assert!((m.gain_error - relative_gain_error(m.k_learned, k).unwrap()).abs() < 1e-12);
}

#[test]
fn relearning_behind_a_delayed_actuator_uses_the_applied_torque() {
    // Issue 27: with a 10 ms actuator delay re-learning integrated the commanded torque and
    // accepted gains 0.6-7.5 % off the LQR gain. From the applied torque, measured: 18 accepted
    // gains, 17 within 0.0016 % of the LQR gain of a payload the arm carried (0 or 0.2 kg) and
    // one 0.20 % off (t = 41.7 s, just after the release); held to 1 %.
    use composite::{Decision, FastLaw, RelearnOptions, VaryingScenario, lqr_gain, run_varying};
    let mut sc = VaryingScenario::grasp_release();
    sc.actuator.delay_samples = 100;
    let r = run_varying(&sc, [1.0, 2.14], FastLaw::DEFAULT, &RelearnOptions::default()).unwrap();
    let w = composite::SlowWeights::PAPER;
    let k_of = |p: f64| lqr_gain(&ArmConfig { payload_kg: p, ..sc.arm.clone() }, w).unwrap();
    let (k_empty, k_held) = (k_of(0.0), k_of(0.2));
    let mut n = 0;
    for e in r.events.iter().filter(|e| matches!(e.decision, Decision::Accepted { .. })) {
        let k = e.k_learned.unwrap();
        let err = relative_gain_error(k, k_empty).unwrap().min(relative_gain_error(k, k_held).unwrap());
        assert!(err < 1e-2, "t = {}: {k:?} against {k_empty:?} / {k_held:?}", e.time_s);
        n += 1;
    }
    assert!(n >= 10, "{n} gains accepted");
}

#[test]
fn the_relearning_adaptation_integrates_the_gain_error() {
    // The whole-run adaptation of the grasp/release runs: ∫ relative gain error dt by
    // trapezoids over the recorded samples, recomputed here from its own error series; the
    // re-learning run's is below the fixed gain's (measured 0.091 against 0.763 s).
    use composite::{FastLaw, RelearnOptions, VaryingScenario, compare_relearning};
    let sc = VaryingScenario::grasp_release();
    let c = compare_relearning(&sc, [1.0, 2.14], FastLaw::DEFAULT, &RelearnOptions::default()).unwrap();
    for (a, r) in [(&c.relearning_adaptation, &c.relearning), (&c.fixed_adaptation, &c.fixed)] {
        assert_eq!(a.error.len(), r.times.len());
        let trapezoids: f64 = (1..r.times.len()).map(|k| 0.5 * (r.times[k] - r.times[k - 1]) * (a.error[k] + a.error[k - 1])).sum();
        assert!(a.integral_s > 0.0 && (a.integral_s - trapezoids).abs() < 1e-12 * trapezoids, "{} against {trapezoids}", a.integral_s);
        assert!(a.error.iter().all(|e| *e >= 0.0) && a.max_error >= a.error.iter().copied().fold(0.0, f64::max));
        assert!((0.0..=1.0).contains(&a.share_within_1_percent));
    }
    assert!(c.relearning_adaptation.integral_s < 0.5 * c.fixed_adaptation.integral_s);
}

#[test]
fn a_truth_with_more_modes_leaves_the_design_arm_to_the_controller() {
    // [truth] n_modes = 4 on a 2-mode design: the plant is the 4-mode arm, the controller's
    // decomposition the 2-mode one.
    let s = spec(json!({ "arm": { "n_modes": 2 }, "truth": { "n_modes": 4 } }));
    let sc = s.scenario();
    assert_eq!(sc.arm.n_modes, 4);
    assert_eq!(sc.design_arm.as_ref().map(|a| a.n_modes), Some(2));
    let same = spec(json!({ "arm": { "n_modes": 2 } }));
    assert!(same.scenario().design_arm.is_none() && same.scenario().arm.n_modes == 2);
}

#[test]
fn learning_options_out_of_range_are_refused() {
    let sc = Scenario::paper(0.0);
    for (interval, duration) in [(0.0, 10.0), (-0.05, 10.0), (0.5, 0.1), (f64::NAN, 10.0)] {
        let o = LearningOptions { interval_s: interval, duration_s: duration, ..LearningOptions::default() };
        let e = learn(&sc, &o).unwrap_err().to_string();
        assert!(e.contains("interval_s"), "({interval}, {duration}): {e}");
    }
}

#[test]
fn two_link_learning_starts_from_its_k0_and_ends_at_the_lqr_gain() {
    use composite::chain::chain_learn;
    let model = ChainModel::new(&ChainConfig {
        links: vec![LinkConfig::default(), LinkConfig::default()],
        tip: TipConfig { payload_kg: 0.1, payload_inertia_kg_m2: 5e-4 },
    })
    .unwrap();
    let mut options = ChainLearning::default_for(2);
    options.q = vec![4.0, 4.0, 0.4, 0.4];
    options.k0 = vec![1.0, 0.0, 1.0, 0.0, 0.0, 1.5, 0.0, 1.5];
    let sp = [0.6, 0.4];
    let l = chain_learn(&model, &sp, &options).unwrap();
    let k0 = &l.radp.iterates.gains[0];
    for (i, v) in options.k0.iter().enumerate() {
        assert_eq!(k0[(i / 4, i % 4)], *v, "K_0[{i}]");
    }
    // Against adp's CARE on the linearised slow subsystem: measured 0.17 % with the library's
    // default exploration; held to 2 % (issue 15's bound).
    let k_lqr = chain_lqr_gain(&model, &sp, &options.q, &options.r).unwrap();
    assert_eq!(l.k_lqr, k_lqr);
    assert!(l.relative_error < 2e-2, "{}", l.relative_error);
}

#[test]
fn a_chain_payload_schedule_takes_valid_changes_and_refuses_the_others() {
    let with = |time: f64, kg: f64, inertia: f64| {
        let mut s = dls_lqr(1.0);
        s.payload = serde_json::from_value(json!([{ "time_s": time, "payload_kg": kg, "payload_inertia_kg_m2": inertia }])).unwrap();
        s.run()
    };
    let r = with(0.5, 0.3, 1e-3).unwrap();
    let t = &r.trajectory;
    let at = |time: f64| t.payload_kg[t.times.iter().position(|x| *x >= time).unwrap()];
    assert_eq!((at(0.2), at(0.7)), (0.1, 0.3));
    assert!(with(0.5, 0.3, 0.0).is_ok());
    for (time, kg, inertia) in [(0.5, -0.1, 0.0), (0.5, 0.3, -1e-3), (0.0, 0.3, 0.0), (2.0, 0.3, 0.0)] {
        assert!(with(time, kg, inertia).is_err(), "({time}, {kg}, {inertia}) accepted");
    }
    // The error names the offending value: the mass if it is bad, else the inertia.
    assert!(with(0.5, -0.1, -5.0).unwrap_err().to_string().contains("-0.1"));
    assert!(with(0.5, 0.3, -5.0).unwrap_err().to_string().contains("-5"));
}

#[test]
fn the_split_is_the_slow_gain_on_the_rigid_coordinate_and_no_fast_torque_at_rest() {
    use composite::{CompositeController, FastLaw, SlowLaw};
    // Undeflected (q = 0, so ψ = θ) and 0.5 rad short of θ_d = 1: x^s = [ψ − θ_d, ψ̇] =
    // [−0.5, 0], so τ^s = −K x^s = 0.5 k_1.
    let model = ArmModel::new(&ArmParams::default_arm(0.1).unwrap()).unwrap();
    let dec = sp_decompose::Decomposition::new(&model).unwrap();
    let k = [2.0, 3.0];
    let mut c = CompositeController::new(dec, SlowLaw::Gain(k), FastLaw::DEFAULT, 1.0, None).unwrap();
    let mut x = vec![0.0; model.n_states()];
    x[0] = 0.5;
    let (slow, _fast) = c.split(0.0, &x).unwrap();
    assert!((slow - 0.5 * k[0]).abs() < 1e-12, "{slow}");
    // Moving at 0.2 rad/s adds −k_2·0.2.
    let nm = model.n_modes();
    x[1 + nm] = 0.2;
    let (slow2, _) = c.split(0.0, &x).unwrap();
    assert!((slow2 - (0.5 * k[0] - 0.2 * k[1])).abs() < 1e-12, "{slow2}");
    assert!(c.split(0.0, &x[..3]).is_err());
}

#[test]
fn the_fuzzy_rule_base_interpolates_between_its_levels() {
    // Triangular memberships on e/E and ė/Ė, levels (i + j − 2)/2 clipped to ±1, output −U·level:
    // at the corners ±U, on one axis ±U/2, half-way U/4, odd in (e, ė).
    let f = FuzzyPd { error_range_rad: 0.4, rate_range_rad_s: 2.0, output_n_m: 3.0 };
    let close = |a: f64, b: f64| (a - b).abs() < 1e-14;
    for (e, ed, u) in
        [(0.0, 0.0, 0.0), (0.4, 0.0, -1.5), (0.4, 2.0, -3.0), (9.0, 9.0, -3.0), (0.2, 0.0, -0.75), (0.0, 1.0, -0.75), (0.4, -2.0, 0.0)]
    {
        assert!(close(f.control(e, ed), u), "u({e}, {ed}) = {} (expected {u})", f.control(e, ed));
        assert!(close(f.control(-e, -ed), -u), "odd at ({e}, {ed})");
    }
}

#[test]
fn a_payload_switch_at_the_start_or_past_the_horizon_is_refused() {
    use composite::{FastLaw, PayloadSwitch, RelearnOptions, VaryingScenario, run_varying};
    for t in [0.0, -1.0, 60.0, 61.0] {
        let mut sc = VaryingScenario::grasp_release();
        sc.switches = vec![PayloadSwitch { time_s: t, payload_kg: 0.2, payload_inertia_kg_m2: 0.0 }];
        let e = run_varying(&sc, [1.0, 2.14], FastLaw::DEFAULT, &RelearnOptions::default()).unwrap_err().to_string();
        assert!(e.contains("switch time_s"), "{t}: {e}");
    }
}

#[test]
fn infinite_values_are_named_with_their_sign() {
    for (v, shown) in [(f64::INFINITY, "found inf"), (f64::NEG_INFINITY, "found -inf"), (f64::NAN, "found nan")] {
        let mut s = ScenarioSpec::default();
        s.controller.r = v;
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("controller.r") && e.contains(shown), "{v}: {e}");
    }
}

#[test]
fn the_finite_element_truth_takes_its_element_count() {
    let fe = |elements: u64| spec(json!({ "truth": { "model": "finite-element", "elements": elements } })).validate();
    assert!(fe(8).is_ok() && fe(2).is_ok());
    for bad in [0, 1, 100_000] {
        let e = fe(bad).unwrap_err().to_string();
        assert!(e.contains("truth.elements"), "{bad}: {e}");
    }
}

#[test]
fn the_observer_estimate_converges_to_the_modal_state() {
    use composite::{ControllerKind, FastLaw, SlowLaw, lqr_gain, run};
    // θ and the tip deflection measured (no noise), the modes estimated by the Kalman observer
    // from a zero start: the estimate fed to the controller converges to the true q.
    let base = Scenario::paper(0.1);
    let k = lqr_gain(&base.arm, composite::SlowWeights::PAPER).unwrap();
    let sc = Scenario { measured: composite::observer::Measured::Tip, horizon_s: 10.0, ..base };
    let r = run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::DEFAULT }).unwrap();
    let est = r.estimate.as_ref().unwrap();
    assert_eq!(est.len(), r.q.len());
    // One estimate per recorded sample but the final state (no control is computed there).
    let n = r.times.len() - 1;
    for (i, (qh, q)) in est.iter().zip(&r.q).enumerate() {
        assert_eq!(qh.len(), n);
        let peak = q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let late = (n / 2..n).map(|k| (qh[k] - q[k]).abs()).fold(0.0, f64::max);
        // Measured: the late error is below 1e-3 of the mode's peak; held to 1e-2.
        assert!(peak > 0.0 && late < 1e-2 * peak, "mode {}: late error {late:e} of peak {peak:e}", i + 1);
    }
}

#[test]
fn a_payload_switch_that_changes_nothing_leaves_the_run_unchanged() {
    // The run is simulated in segments between payload switches; the actuator (a 10 ms delay
    // line and a 20 N m/s rate limit) must carry across them: a switch to the payload already
    // carried, at 22.5 s while the arm moves, leaves every recorded sample as it was.
    use composite::{FastLaw, PayloadSwitch, RelearnOptions, VaryingScenario, run_varying};
    let mut sc = VaryingScenario::grasp_release();
    sc.switches.clear();
    sc.horizon_s = 30.0;
    sc.setpoints.truncate(2);
    sc.actuator.delay_samples = 100;
    sc.actuator.rate_limit_n_m_s = Some(20.0);
    let options = RelearnOptions { enabled: false, ..RelearnOptions::default() };
    let plain = run_varying(&sc, [1.0, 2.14], FastLaw::DEFAULT, &options).unwrap();
    sc.switches = vec![PayloadSwitch { time_s: 22.5, payload_kg: 0.0, payload_inertia_kg_m2: 0.0 }];
    let split = run_varying(&sc, [1.0, 2.14], FastLaw::DEFAULT, &options).unwrap();
    let at_switch = plain.times.iter().position(|t| *t >= 22.5).unwrap();
    assert!(plain.torque[at_switch].abs() > 0.05, "the arm is not driven at the switch: {}", plain.torque[at_switch]);
    let mut worst = 0.0f64;
    for (k, t) in plain.times.iter().enumerate() {
        // The segment's clock restarts at the switch: its times match to round-off. The record
        // at the switch itself is the first segment's end, whose torque is the input held over
        // the sample before (the recorder's convention at a switch), so it is left out.
        if (t - 22.5).abs() < 1e-9 {
            continue;
        }
        let j = split.times.iter().position(|s| (s - t).abs() < 1e-9).unwrap_or_else(|| panic!("t = {t} not recorded with the switch"));
        worst = worst.max((plain.torque[k] - split.torque[j]).abs()).max((plain.theta[k] - split.theta[j]).abs());
    }
    // Equal to round-off (measured 2.2e-15: the segment clock t_0 + k h; 0.66 before the
    // delay line and the rate limit were carried across the switch).
    assert!(worst < 1e-12, "largest difference {worst:e}");
}

#[test]
fn the_streamed_chattering_metrics_equal_the_fft_of_the_full_rate_torque() {
    use composite::{ControllerKind, FastLaw, SlowLaw, lqr_gain, run};
    // Recording every sample, the run's torque series is the full-rate torque (plus the final
    // state's repeat of the held input): smc's FFT periodogram of it, cut at the arm's first
    // clamped-mass frequency, is a second method for the metrics streamed during the run.
    let base = Scenario::paper(0.1);
    let k = lqr_gain(&base.arm, composite::SlowWeights::PAPER).unwrap();
    let sc = Scenario { horizon_s: 5.0, record_every: 1, ..base };
    let r = run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::DEFAULT }).unwrap();
    let f1 = ArmModel::new(&ArmParams::new(sc.arm.clone()).unwrap()).unwrap().omegas_rad_s()[0] / (2.0 * std::f64::consts::PI);
    let n = r.torque.len() - 1;
    let fft = smc::chattering::measure(&r.torque[..n], sc.sample_time_s, f1).unwrap();
    let m = &r.metrics;
    // The streamed measure equals the FFT to 1e-14 (smc's tests); held to 1e-10.
    assert!(
        (m.torque_high_frequency_share - fft.high_frequency_share).abs() < 1e-10,
        "{} against {}",
        m.torque_high_frequency_share,
        fft.high_frequency_share
    );
    assert!((m.torque_total_variation - fft.total_variation).abs() < 1e-10 * fft.total_variation);
    assert!(fft.high_frequency_share > 1e-4, "{}", fft.high_frequency_share);
}

#[test]
fn the_varying_run_streams_its_chattering_metrics_over_every_segment() {
    use composite::{FastLaw, PayloadSwitch, RelearnOptions, VaryingScenario, run_varying};
    let mut sc = VaryingScenario::grasp_release();
    sc.horizon_s = 4.0;
    sc.setpoints.truncate(1);
    sc.switches = vec![PayloadSwitch { time_s: 2.0, payload_kg: 0.2, payload_inertia_kg_m2: 0.0 }];
    sc.record_every = 1;
    let r = run_varying(&sc, [1.0, 2.14], FastLaw::DEFAULT, &RelearnOptions { enabled: false, ..RelearnOptions::default() }).unwrap();
    // One record per sample and the final state's; the record at the switch is the first
    // segment's end (the input held over the sample before), so the torque applied over the
    // switch's own sample is the one sample of the 40 000 the records do not hold. The cutoff
    // is the nominal (t = 0) arm's first mode.
    let at_switch = r.times.iter().position(|t| (*t - 2.0).abs() < 1e-9).unwrap();
    let mut u: Vec<f64> = r.torque[..at_switch].to_vec();
    u.extend_from_slice(&r.torque[at_switch + 1..r.torque.len() - 1]);
    assert_eq!(u.len(), 39_999);
    let f1 = ArmModel::new(&ArmParams::new(sc.arm.clone()).unwrap()).unwrap().omegas_rad_s()[0] / (2.0 * std::f64::consts::PI);
    let fft = smc::chattering::measure(&u, sc.sample_time_s, f1).unwrap();
    let d = (r.metrics.torque_high_frequency_share - fft.high_frequency_share).abs();
    // Measured 2.0e-7 of a 0.0252 share, the missing sample's weight; held to 1e-5 (a cutoff
    // off by any factor moves the share by its order).
    assert!(d < 1e-5, "{} against {}", r.metrics.torque_high_frequency_share, fft.high_frequency_share);
}

#[test]
fn relearning_windows_need_enough_rows() {
    use composite::{FastLaw, RelearnOptions, VaryingScenario, run_varying};
    // RADP on x^s ∈ R²: 3 + 2 unknowns, so at least 5 rows a window.
    let sc = VaryingScenario::grasp_release();
    let e = run_varying(&sc, [1.0, 2.14], FastLaw::DEFAULT, &RelearnOptions { window_rows: 4, ..RelearnOptions::default() })
        .unwrap_err()
        .to_string();
    assert!(e.contains("window_rows"), "{e}");
}

#[test]
fn noise_free_learning_integrates_exactly() {
    // Without sensor noise the RADP integrals are simulation states (exact): the default
    // arm's gain error is 3.394e-4 (README, Table 1 at 0 kg); with the sampled-data fallback
    // it would differ.
    let l = learn(&Scenario::paper(0.0), &LearningOptions::default()).unwrap();
    assert!((l.relative_error - 3.394e-4).abs() < 1e-7, "{:e}", l.relative_error);
}

#[test]
fn the_chain_run_reports_gains_as_rows_of_its_joints() {
    let r = dls_lqr(0.5).run().unwrap();
    let model = ChainModel::new(&dls_lqr(0.5).arm()).unwrap();
    let k = chain_lqr_gain(&model, &[0.6, 0.4], &[4.0, 4.0, 0.4, 0.4], &[1.0, 1.0]).unwrap();
    assert_eq!(r.k_lqr, vec![k[..4].to_vec(), k[4..].to_vec()]);
}

#[test]
fn disturbance_and_detection_options_out_of_range_are_refused() {
    for (torque, key) in [
        (json!({ "kind": "sine", "amplitude_n_m": 0.1, "frequency_hz": 0.0 }), "frequency_hz"),
        (json!({ "kind": "sine", "amplitude_n_m": 0.1, "frequency_hz": -1.0 }), "frequency_hz"),
        (json!({ "kind": "noise", "rms_n_m": -0.1, "bandwidth_hz": 5.0 }), "rms_n_m"),
        (json!({ "kind": "noise", "rms_n_m": 0.1, "bandwidth_hz": 0.0 }), "bandwidth_hz"),
    ] {
        let e = spec(json!({ "disturbance": { "torque": torque } })).validate().unwrap_err().to_string();
        assert!(e.contains(key), "{key}: {e}");
    }
    assert!(spec(json!({ "disturbance": { "torque": { "kind": "sine", "amplitude_n_m": 0.1, "frequency_hz": 2.0 } } })).validate().is_ok());
    let mut d = composite::ChangeDetection::default();
    for bad in [0.0, -1.0, f64::INFINITY, f64::NAN] {
        d.boost_freq_min_rad_s = bad;
        assert!(d.validate().unwrap_err().to_string().contains("boost_freq_min_rad_s"), "{bad}");
    }
}

#[test]
fn the_longest_excess_is_the_longest_run_of_samples_worse_by_the_margin() {
    use composite::{Adaptation, longest_excess_s};
    let adaptation = |error: Vec<f64>| Adaptation {
        lqr_gain: vec![[1.0, 1.0]; error.len()],
        integral_s: 0.0,
        share_within_1_percent: 0.0,
        max_error: 0.0,
        recovery_s: vec![],
        error,
    };
    let times: Vec<f64> = (0..10).map(|k| 10.0 + k as f64).collect();
    let a = adaptation(vec![0.0, 0.5, 0.5, 0.0, 0.5, 0.5, 0.5, 0.0, 0.0, 0.5]);
    let b = adaptation(vec![0.0; 10]);
    // Worse from 14 to 17 s (3 s), from 11 to 13 s (2 s), and from 19 s to the end (0 s).
    assert_eq!(longest_excess_s(&times, &a, &b, 0.1), 3.0);
    assert_eq!(longest_excess_s(&times, &a, &b, 0.6), 0.0);
    // A run that lasts to the end counts to the last sample.
    let c = adaptation(vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.5, 0.5, 0.5]);
    assert_eq!(longest_excess_s(&times, &c, &b, 0.1), 4.0);
}
