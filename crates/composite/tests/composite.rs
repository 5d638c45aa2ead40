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
    // Its vibration is still above 1 % of the peak at the last sample (decay time = the end):
    // not decayed, and said so for both links.
    assert_eq!(short.metrics.vibration_decay_time_s, vec![1.0, 1.0]);
    for j in [1, 2] {
        assert!(short.warnings.iter().any(|w| w.contains(&format!("vibration of joint {j} does not decay"))), "{:?}", short.warnings);
    }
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
    // Every event is annotated with the LQR gain of the payload in force at it and both gains'
    // errors against that.
    for e in &on.events {
        let kl = lqr_gain(&sc.arm_at(e.time_s), weights).unwrap();
        assert_eq!(e.k_lqr_current, kl, "t = {}", e.time_s);
        assert!((e.error_before - relative_gain_error(e.k_before, kl).unwrap()).abs() < 1e-14);
        match e.k_learned {
            Some(k) => assert!((e.error_learned - relative_gain_error(k, kl).unwrap()).abs() < 1e-14),
            None => assert!(e.error_learned.is_nan()),
        }
    }
    // The detector (ChangeDetection's documented protocol): exactly one detection after each
    // switch, within 0.5 s (measured 0.20 and 0.05 s), no false alarm; its statistic stays
    // under the threshold before the grasp and crosses it at the detection.
    let d = RelearnOptions::default().detection;
    assert_eq!(on.detections.len(), 2, "{:?}", on.detections);
    for (t, switch) in on.detections.iter().zip([20.0, 40.0]) {
        assert!(*t > switch && *t <= switch + 0.5, "detected at {t} for the switch at {switch}");
    }
    let stat = &on.detection_statistic;
    assert!(stat.iter().filter(|s| s.time_s < 20.0).all(|s| s.ratio <= d.threshold && s.ratio >= 0.0));
    assert!(stat.iter().any(|s| (s.time_s - on.detections[0]).abs() < 1e-9 && s.ratio > d.threshold));
    // Once `rows` rows are in after a detection, the stored gain fitting them best is recalled:
    // at the grasp only the gain in force is stored (no switch); at the release the 0 kg gain
    // learned before the grasp comes back at once.
    let recalls: Vec<_> = on.events.iter().filter(|e| matches!(e.decision, Decision::Recalled { .. })).collect();
    assert_eq!(recalls.len(), 2);
    let before_grasp = on.gain_history.iter().rfind(|g| g.time_s <= 20.0).unwrap().k;
    for (e, det) in recalls.iter().zip(&on.detections) {
        assert!((e.time_s - (det + d.rows as f64 * 0.05)).abs() < 1e-9, "recall at {} after the detection at {det}", e.time_s);
        let Decision::Recalled { relative_residual, in_force_residual, switched } = e.decision else { unreachable!() };
        assert!(relative_residual <= in_force_residual, "{e:?}");
        assert_eq!(switched, e.k_learned != Some(e.k_before));
    }
    assert!(matches!(recalls[0].decision, Decision::Recalled { switched: false, .. }));
    assert_eq!(recalls[1].k_learned, Some(before_grasp));
    assert!(recalls[1].decision.accepted());
    // After a recall RADP re-solves at every row until two successive solves agree to the
    // confirmation tolerance; the accepted gain is that second one.
    for (i, e) in on.events.iter().enumerate() {
        if let Decision::AwaitingConfirmation { distance, tolerance } = e.decision {
            assert_eq!(tolerance, d.confirm_tolerance);
            let next = &on.events[i + 1];
            assert!((next.time_s - e.time_s - 0.05).abs() < 1e-9, "{} then {}", e.time_s, next.time_s);
            let prev = &on.events[i - 1];
            match prev.decision {
                Decision::AwaitingConfirmation { .. } => {
                    let want = relative_gain_error(e.k_learned.unwrap(), prev.k_learned.unwrap()).unwrap();
                    assert!((distance - want).abs() < 1e-14 && distance > tolerance, "{distance} against {want}");
                }
                _ => assert!(distance.is_nan()),
            }
            if let Decision::Accepted { .. } = next.decision {
                assert!(relative_gain_error(next.k_learned.unwrap(), e.k_learned.unwrap()).unwrap() <= tolerance);
            }
        }
    }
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
    // The limits: settled, overshoot under 10 %, vibration decayed within 3 s. The soft arm with
    // the heavy hub has not settled in 10 s (measured: 4 cm from θ_d at the end, vibration
    // 3.15 s); the nominal arm meets them.
    assert!(m.settling_time_s.is_nan() && !m.meets_limits, "{m:?}");
    let nominal =
        sweep_point(&SweepPoint { payload_kg: 0.0, ei_scale: 1.0, hub_inertia_scale: 1.0, noise_rad: 0.0, seed: 1 }, 10.0).unwrap();
    assert!(nominal.meets_limits, "{nominal:?}");
    assert!(nominal.settling_time_s > 0.0 && nominal.overshoot_percent < 10.0 && nominal.vibration_decay_time_s < 3.0, "{nominal:?}");
}

#[test]
fn the_sweep_grid_is_every_combination_in_order_with_numbered_seeds() {
    use composite::sweep_grid;
    let g = sweep_grid(&[0.0, 0.1], &[1.0, 0.5, 2.0], &[1.0], &[0.0, 1e-3]);
    assert_eq!(g.len(), 12);
    for (i, p) in g.iter().enumerate() {
        // The last key varies fastest.
        let want = ([0.0, 0.1][i / 6], [1.0, 0.5, 2.0][(i / 2) % 3], 1.0, [0.0, 1e-3][i % 2]);
        assert_eq!((p.payload_kg, p.ei_scale, p.hub_inertia_scale, p.noise_rad), want, "point {i}");
        assert_eq!(p.seed, i as u64);
    }
    assert!(sweep_grid(&[], &[1.0], &[1.0], &[0.0]).is_empty());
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
        // From 1 s on (the observer has converged, the arm still moving): measured 2.6e-4 of the
        // peak for mode 1 and 6.8e-2 for mode 2 (6e-6 m at its peak, weakly observable in the
        // tip); held to 1e-3 and 0.2.
        let from = r.times.iter().position(|t| *t >= 1.0).unwrap();
        let moving = (from..n).map(|k| (qh[k] - q[k]).abs()).fold(0.0, f64::max);
        let bound = if i == 0 { 1e-3 } else { 0.2 };
        assert!(moving < bound * peak, "mode {}: error {moving:e} from 1 s, peak {peak:e}", i + 1);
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

#[test]
fn a_scenarios_cost_counts_its_largest_state_and_its_truth_arms_first_mode() {
    use composite::budget::Resources;
    // Each estimate is Resources::of_run of the scenario's own numbers: the horizon, the learning
    // phase (only for a learning controller), the state of the larger of the design and truth
    // models (2 + 2N assumed modes, 2 + 4·elements for the finite-element arm) and the truth
    // arm's first assumed-modes frequency.
    let sim = json!({ "horizon_s": 20.0, "sample_time_s": 1e-4, "record_every": 10 });
    let first_hz = |n_modes: usize| {
        let arm = ArmConfig { n_modes, ..ArmConfig::default() };
        ArmModel::new(&ArmParams::new(arm).unwrap()).unwrap().omegas_rad_s()[0] / (2.0 * std::f64::consts::PI)
    };
    let s = spec(json!({ "simulation": sim }));
    let learning_s = s.learning_duration_s();
    assert!(learning_s > 0.0 && s.controller.kind.learns());
    assert_eq!(s.resources(), Resources::of_run(20.0, learning_s, 1e-4, 10, 6, Some(first_hz(2))));
    assert_eq!(s.learning_resources(), Resources::of_run(0.0, learning_s, 1e-4, 10, 6, None));
    let more = spec(json!({ "simulation": sim, "truth": { "n_modes": 4 } }));
    assert_eq!(more.resources(), Resources::of_run(20.0, learning_s, 1e-4, 10, 10, Some(first_hz(4))));
    let fe = spec(json!({ "simulation": sim, "truth": { "model": "finite-element", "elements": 5 } }));
    assert_eq!(fe.resources(), Resources::of_run(20.0, learning_s, 1e-4, 10, 22, Some(first_hz(2))));
    let lqr = spec(json!({ "simulation": sim, "controller": { "kind": "lqr-composite" } }));
    assert_eq!(lqr.resources(), Resources::of_run(20.0, 0.0, 1e-4, 10, 6, Some(first_hz(2))));
    // The first mode lowers with the payload, and the chattering measure then has fewer bins.
    let heavy = spec(json!({ "simulation": sim, "arm": { "payload_kg": 0.5 } }));
    let hz = heavy.resources();
    assert!(hz.bytes < s.resources().bytes, "{hz:?}");
    // An arm that does not build is the worst case: every sample kept with its FFT.
    let broken = spec(json!({ "simulation": sim, "arm": { "length_m": -1.0 } }));
    assert_eq!(broken.resources(), Resources::of_run(20.0, learning_s, 1e-4, 10, 6, Some(f64::NAN)));
    // n links: 2(n + ΣN) states, no chattering measure; the learning phase only for a learning kind.
    let two = dls_lqr(3.0);
    assert_eq!(two.resources(), Resources::of_run(3.0, 0.0, 1e-4, 10, 12, None));
    let learned = chain_spec(json!({
        "links": [{}, { "rigid": true }],
        "simulation": { "horizon_s": 3.0, "sample_time_s": 1e-4, "record_every": 10 },
        "learning": { "duration_s": 7.0 }
    }));
    assert_eq!(learned.resources(), Resources::of_run(3.0, 7.0, 1e-4, 10, 8, None));
    assert_eq!(learned.learning_resources(), Resources::of_run(0.0, 7.0, 1e-4, 10, 8, None));
    // The limit refuses an estimate above it, naming the estimate, the limit and the counts,
    // and every front end checks it before it allocates.
    let r = s.resources();
    assert!(r.check(r.bytes).is_ok());
    match r.check(r.bytes - 1) {
        Err(composite::CompositeError::ResourceLimit { bytes, limit, samples, records }) => {
            assert_eq!((bytes, limit, samples, records), (r.bytes, r.bytes - 1, r.samples, r.records));
        }
        other => panic!("{other:?}"),
    }
    let is_limit = |e: composite::CompositeError| matches!(e, composite::CompositeError::ResourceLimit { .. });
    assert!(is_limit(composite::spec::run_scenario_with_limit(&s, 1 << 20).unwrap_err()));
    assert!(is_limit(composite::spec::learn_scenario_with_limit(&s, 1 << 20).unwrap_err()));
    assert!(is_limit(learned.run_with_limit(1 << 20).unwrap_err()));
    assert!(is_limit(learned.learn_with_limit(1 << 20).unwrap_err()));
    // Two jobs at once: twice the variable part, one fixed part, plus the extra bytes.
    let two = r.concurrent(2, 1000);
    assert_eq!(two.bytes, 2 * r.bytes - (64 << 20) + 1000);
    assert_eq!((two.samples, two.records), (r.samples, r.records));
    assert_eq!(r.concurrent(0, 0).bytes, r.bytes);
    // No samples without a positive sample time or horizon (validation refuses those first).
    assert_eq!(Resources::of_run(10.0, 5.0, 0.0, 1, 6, None).samples, 0);
    assert_eq!(Resources::of_run(-10.0, -5.0, 1e-3, 1, 6, None).samples, 0);
}

#[test]
fn the_adaptation_measures_integrate_the_gain_error_against_the_payload_in_force() {
    use composite::{FastLaw, PayloadSwitch, RelearnOptions, VaryingScenario, adaptation, adaptation_table, lqr_gain, run_varying};
    // A short fixed-gain run supplies the record; its times, payloads and gains are then set by
    // hand: samples every 0.5 s over [0, 10] s, a switch to 0.2 kg at 4 s, and a gain that is
    // the 0 kg LQR gain until 6 s, the 0.2 kg one after.
    let sc = VaryingScenario {
        switches: vec![PayloadSwitch { time_s: 4.0, payload_kg: 0.2, payload_inertia_kg_m2: 0.0 }],
        setpoints: vec![(0.0, 0.5)],
        horizon_s: 10.0,
        sample_time_s: 1e-3,
        record_every: 500,
        ..VaryingScenario::grasp_release()
    };
    let off = RelearnOptions { enabled: false, ..RelearnOptions::default() };
    let mut r = run_varying(&sc, [1.0, 2.14], FastLaw::DEFAULT, &off).unwrap();
    let w = composite::SlowWeights::PAPER;
    let k_of = |p: f64| lqr_gain(&flex_model::ArmConfig { payload_kg: p, ..sc.arm.clone() }, w).unwrap();
    let (k0, k2) = (k_of(0.0), k_of(0.2));
    r.times = (0..=20).map(|k| 0.5 * k as f64).collect();
    r.payload = r.times.iter().map(|t| if *t < 4.0 { 0.0 } else { 0.2 }).collect();
    r.gain = r.times.iter().map(|t| if *t < 6.0 { k0 } else { k2 }).collect();
    let a = adaptation(&r, &sc, w).unwrap();
    // The error is ‖K_0kg − K_0.2kg‖/‖K_0.2kg‖ on [4, 6) s and 0 elsewhere.
    let e = relative_gain_error(k0, k2).unwrap();
    assert!(e > 0.01, "{e}");
    for (k, t) in r.times.iter().enumerate() {
        let want = if *t >= 4.0 && *t < 6.0 { e } else { 0.0 };
        assert!((a.error[k] - want).abs() < 1e-15, "t = {t}: {} against {want}", a.error[k]);
        assert_eq!(a.lqr_gain[k], if *t < 4.0 { k0 } else { k2 });
    }
    // Trapezoids: e over the 1.5 s from 4 to 5.5 s, half of it on the two edges: 2e·1 s.
    assert!((a.integral_s - 2.0 * e).abs() < 1e-14, "{} against {}", a.integral_s, 2.0 * e);
    // Within 1 %: every interval whose start is, 8 of the 10 s.
    assert!((a.share_within_1_percent - 0.8).abs() < 1e-15, "{}", a.share_within_1_percent);
    assert_eq!(a.max_error, e);
    // From the switch at 4 s to the first sample after the last one above 1 % (5.5 s): 2 s.
    assert_eq!(a.recovery_s, vec![2.0]);
    // Never within 1 % after a switch: NaN; the table says so.
    r.gain = r.times.iter().map(|_| k0).collect();
    let never = adaptation(&r, &sc, w).unwrap();
    assert!(never.recovery_s[0].is_nan());
    let text = adaptation_table("T", &a, &never, 1.25);
    assert!(text.starts_with("T\n\n| | re-learning | fixed gain |"), "{text}");
    for cell in [
        format!("| {:.1} | {:.1} |", 100.0 * a.integral_s, 100.0 * never.integral_s),
        "| 80.0 % | 40.0 % |".to_string(),
        format!("| {:.2} % | {:.2} % |", 100.0 * e, 100.0 * e),
        "| 2.00 | not within the segment |".to_string(),
        "| 1.25 | |".to_string(),
    ] {
        assert!(text.contains(&cell), "{cell} missing from {text}");
    }
    // A ramp's many switches: the largest recovery and how many never came within 1 %.
    let ramp = composite::Adaptation { recovery_s: vec![0.5, 1.25, f64::NAN, 0.0, 2.5, 0.75, f64::NAN, 1.0], ..a.clone() };
    let calm = composite::Adaptation { recovery_s: vec![0.5; 8], ..a.clone() };
    let text = adaptation_table("R", &ramp, &calm, 0.0);
    assert!(text.contains("| largest of 8: 2.50, 2 not within the segment | largest of 8: 0.50 |"), "{text}");
}

#[test]
fn the_fuzzy_law_is_exactly_a_saturated_pd_law() {
    // The memberships of a = e/E (clamped to ±1) are a partition of unity whose mean set index
    // is a itself, and the levels (i + j)/2 never reach the clip: the weighted average is
    // u = −U(clamp(a) + clamp(b))/2 exactly, everywhere.
    let f = FuzzyPd { error_range_rad: 0.3, rate_range_rad_s: 1.7, output_n_m: 2.5 };
    for i in -12..=12 {
        for j in -12..=12 {
            let (e, ed) = (0.05 * i as f64, 0.3 * j as f64);
            let want = -2.5 * ((e / 0.3).clamp(-1.0, 1.0) + (ed / 1.7).clamp(-1.0, 1.0)) / 2.0;
            // A weighted average of nine products: rounding only.
            assert!((f.control(e, ed) - want).abs() < 1e-14, "u({e}, {ed}) = {} against {want}", f.control(e, ed));
        }
    }
    // Each range is named when refused.
    for (bad, name) in [
        (FuzzyPd { error_range_rad: 0.0, ..f }, "fuzzy error_range_rad"),
        (FuzzyPd { rate_range_rad_s: -1.0, ..f }, "fuzzy rate_range_rad_s"),
        (FuzzyPd { output_n_m: -1.0, ..f }, "fuzzy output_n_m"),
    ] {
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
    }
}

#[test]
fn a_scheduled_runs_records_follow_its_schedules_sample_by_sample() {
    use composite::{FastLaw, PayloadSwitch, RelearnOptions, VaryingScenario, lqr_gain, run_varying};
    let sc = VaryingScenario {
        switches: vec![
            PayloadSwitch { time_s: 1.5, payload_kg: 0.2, payload_inertia_kg_m2: 1e-3 },
            PayloadSwitch { time_s: 3.0, payload_kg: 0.05, payload_inertia_kg_m2: 0.0 },
        ],
        setpoints: vec![(0.0, 0.6), (2.0, 0.6), (2.5, -0.3)],
        horizon_s: 4.0,
        sample_time_s: 1e-3,
        record_every: 4,
        ..VaryingScenario::grasp_release()
    };
    let k0 = [1.0, 2.14];
    let off = RelearnOptions { enabled: false, ..RelearnOptions::default() };
    let r = run_varying(&sc, k0, FastLaw::DEFAULT, &off).unwrap();
    // Samples 0, 4, 8, … ms once each (a segment's first sample is the previous one's last: the
    // record at a switch instant is the state reached on the old payload).
    assert_eq!(r.times.len(), 1001);
    for (j, t) in r.times.iter().enumerate() {
        assert!((t - 4e-3 * j as f64).abs() < 1e-9, "record {j} at {t}");
        assert_eq!(r.setpoint[j], sc.setpoint_at(*t), "θ_d at {t}");
        assert_eq!(r.payload[j], sc.arm_at(*t - 1e-9).payload_kg, "payload at {t}");
        assert_eq!(r.gain[j], k0);
    }
    // The recorded tip is the deflection of the arm in force at each record.
    let model_at = |t: f64| ArmModel::new(&ArmParams::new(sc.arm_at(t - 1e-9)).unwrap()).unwrap();
    for j in [0, 300, 375, 376, 500, 750, 751, 800, 1000] {
        let m = model_at(r.times[j]);
        let mut x = vec![r.theta[j]];
        x.extend(r.q.iter().map(|q| q[j]));
        x.extend(std::iter::repeat_n(0.0, 1 + r.q.len()));
        assert!((r.tip[j] - m.tip_deflection(&x).unwrap()).abs() < 1e-15, "record {j}");
    }
    for j in 0..r.times.len() - 1 {
        assert_eq!(r.torque[j], r.torque_slow[j] + r.torque_fast[j], "record {j}");
    }
    // One step metric per non-zero setpoint step (the repeated 0.6 rad at 2 s is none), with the
    // payload carried at the step.
    let steps: Vec<(f64, f64)> = r.steps.iter().map(|s| (s.time_s, s.payload_kg)).collect();
    assert_eq!(steps, vec![(0.0, 0.0), (2.5, 0.2)]);
    // The gain checks: just before each switch and at the end, the fixed gain against the LQR
    // gain of the payload it controlled there.
    let w = composite::SlowWeights::PAPER;
    let k_of = |p: f64, j: f64| lqr_gain(&ArmConfig { payload_kg: p, payload_inertia_kg_m2: j, ..sc.arm.clone() }, w).unwrap();
    let want = [(1.5, k_of(0.0, 0.0)), (3.0, k_of(0.2, 1e-3)), (4.0, k_of(0.05, 0.0))];
    assert_eq!(r.gain_checks.len(), 3);
    for (c, (t, kl)) in r.gain_checks.iter().zip(want) {
        assert_eq!((c.time_s, c.k), (t, k0));
        assert!((c.gain_error - relative_gain_error(k0, kl).unwrap()).abs() < 1e-14, "{c:?}");
    }
    assert_eq!(r.final_gain, k0);
    assert!((r.final_gain_error - relative_gain_error(k0, k_of(0.05, 0.0)).unwrap()).abs() < 1e-14);
    assert!(r.events.is_empty() && r.detections.is_empty() && r.gain_history.len() <= 1);
}

#[test]
fn each_relearning_decision_follows_its_rule() {
    use adp::radp::SumOfSines;
    use composite::{Decision, FastLaw, RelearnOptions, VaryingScenario, lqr_gain, run_varying};
    // At rest on θ_d = 0 with 0.1 kg, the persistent exploration the only input: 4 s windows
    // of 0.05 s rows, re-solved every 10 rows once full, from a K_0 away from the LQR gain.
    let sc = VaryingScenario {
        arm: ArmConfig::default_arm(0.1),
        switches: vec![],
        setpoints: vec![(0.0, 0.0)],
        horizon_s: 8.0,
        sample_time_s: 1e-3,
        record_every: 50,
        ..VaryingScenario::grasp_release()
    };
    let base = RelearnOptions {
        exploration: SumOfSines::sines(10, 0.3, 0.3, 2.0),
        window_rows: 80,
        resolve_every_rows: 10,
        guard_after_setpoint_s: 0.0,
        ..RelearnOptions::default()
    };
    let k0 = [1.0, 2.14];
    let k_lqr = lqr_gain(&sc.arm, composite::SlowWeights::PAPER).unwrap();
    let r = run_varying(&sc, k0, FastLaw::DEFAULT, &base).unwrap();
    // The first solve when the window is full (80 rows: 4 s), then every 10 rows (0.5 s), up
    // to 7.5 s (the state at the horizon has no control evaluation of its own).
    let times: Vec<f64> = r.events.iter().map(|e| e.time_s).collect();
    assert_eq!(times.len(), 8, "{times:?}");
    for (i, t) in times.iter().enumerate() {
        assert!((t - (4.0 + 0.5 * i as f64)).abs() < 1e-9, "{times:?}");
    }
    // Every solve accepted (a full window in the steady phase needs no confirmation), each
    // within 1 % of the LQR gain the learner never sees, and each solve starts from the gain in
    // force.
    let mut in_force = k0;
    for e in &r.events {
        assert_eq!(e.k_before, in_force);
        let k = e.k_learned.unwrap();
        match e.decision {
            Decision::Accepted { relative_change } => {
                assert!((relative_change - relative_gain_error(k, in_force).unwrap()).abs() < 1e-14);
                in_force = k;
            }
            ref d => panic!("t = {}: {d}", e.time_s),
        }
        assert!(relative_gain_error(k, k_lqr).unwrap() < 1e-2, "{k:?} against {k_lqr:?}");
        assert_eq!(e.rank, 5);
    }
    assert_eq!(r.gain_history.len(), 9);
    assert_eq!(r.final_gain, in_force);
    // A bound on the change below every step: each solve an outlier, the gain kept.
    let tight = run_varying(&sc, k0, FastLaw::DEFAULT, &RelearnOptions { max_relative_change: 1e-6, ..base.clone() }).unwrap();
    assert_eq!(tight.events.len(), 8);
    for e in &tight.events {
        match e.decision {
            Decision::Outlier { relative_change, bound } => {
                assert_eq!(bound, 1e-6);
                assert!((relative_change - relative_gain_error(e.k_learned.unwrap(), k0).unwrap()).abs() < 1e-14);
            }
            ref d => panic!("{d}"),
        }
        assert_eq!(e.k_before, k0);
    }
    assert_eq!(tight.final_gain, k0);
    // Without exploration the data at rest excite nothing: insufficient rank.
    let silent = RelearnOptions { exploration: SumOfSines::sines(10, 0.0, 0.3, 2.0), ..base.clone() };
    let quiet = run_varying(&sc, k0, FastLaw::DEFAULT, &silent).unwrap();
    assert!(!quiet.events.is_empty());
    for e in &quiet.events {
        assert!(
            matches!(e.decision, Decision::InsufficientExcitation { rank, required: 5 } if rank < 5 && rank == e.rank),
            "{}",
            e.decision
        );
        assert!(e.k_learned.is_none());
    }
    // A residual bound below the windows' own misfit: no window is trusted.
    let strict = RelearnOptions { radp: adp::radp::RadpOptions { max_relative_residual: 1e-14, ..base.radp }, ..base.clone() };
    let r = run_varying(&sc, k0, FastLaw::DEFAULT, &strict).unwrap();
    for e in &r.events {
        assert!(
            matches!(e.decision, Decision::DataMismatch { relative_residual, bound } if bound == 1e-14 && relative_residual > 1e-14),
            "{}",
            e.decision
        );
    }
    assert_eq!(r.final_gain, k0);
}

#[test]
fn a_library_schedule_or_scenario_out_of_range_is_refused_by_name() {
    use composite::{FastLaw, PayloadSwitch, RelearnOptions, VaryingScenario, run_varying};
    let base = VaryingScenario {
        horizon_s: 2.0,
        sample_time_s: 1e-3,
        switches: vec![],
        setpoints: vec![(0.0, 0.5)],
        ..VaryingScenario::grasp_release()
    };
    let sw = |t: f64| PayloadSwitch { time_s: t, payload_kg: 0.1, payload_inertia_kg_m2: 0.0 };
    let off = RelearnOptions { enabled: false, ..RelearnOptions::default() };
    let cases: Vec<(VaryingScenario, &str)> = vec![
        (VaryingScenario { horizon_s: 0.0, ..base.clone() }, "horizon_s"),
        (VaryingScenario { horizon_s: f64::INFINITY, ..base.clone() }, "horizon_s"),
        (VaryingScenario { switches: vec![sw(0.0)], ..base.clone() }, "switch time_s"),
        (VaryingScenario { switches: vec![sw(2.0)], ..base.clone() }, "switch time_s"),
        (VaryingScenario { switches: vec![sw(1.0), sw(0.5)], ..base.clone() }, "switch time_s"),
        (VaryingScenario { setpoints: vec![], ..base.clone() }, "setpoints"),
        (VaryingScenario { setpoints: vec![(0.1, 0.5)], ..base.clone() }, "setpoints"),
        (VaryingScenario { setpoints: vec![(0.0, 0.5), (0.0, 0.2)], ..base.clone() }, "setpoints"),
        (VaryingScenario { setpoints: vec![(0.0, 0.5), (2.0, 0.2)], ..base.clone() }, "setpoints"),
        (VaryingScenario { setpoints: vec![(0.0, f64::NAN)], ..base.clone() }, "setpoints"),
        (VaryingScenario { record_every: 0, ..base.clone() }, "record_every"),
        (VaryingScenario { measurement_noise_rad: -1.0, ..base.clone() }, "measurement_noise_rad"),
    ];
    for (sc, name) in cases {
        let e = run_varying(&sc, [1.0, 2.0], FastLaw::DEFAULT, &off).unwrap_err().to_string();
        assert!(e.contains(name), "{name}: {e}");
    }
    assert!(
        run_varying(
            &VaryingScenario { switches: vec![sw(1.0)], setpoints: vec![(0.0, 0.5), (1.999, 0.2)], ..base.clone() },
            [1.0, 2.0],
            FastLaw::DEFAULT,
            &off
        )
        .is_ok()
    );
    // The re-learning options are checked where they are used.
    for (o, name) in [
        (RelearnOptions { window_rows: 4, ..RelearnOptions::default() }, "window_rows"),
        (RelearnOptions { resolve_every_rows: 0, ..RelearnOptions::default() }, "resolve_every_rows"),
        (RelearnOptions { interval_s: 4e-4, ..RelearnOptions::default() }, "interval_s"),
        (RelearnOptions { max_relative_change: 0.0, ..RelearnOptions::default() }, "max_relative_change"),
        (
            RelearnOptions { exploration: adp::radp::SumOfSines::seeded(2, 3, 0.1, 0.3, 2.0, 1), ..RelearnOptions::default() },
            "exploration channels",
        ),
    ] {
        let e = run_varying(&base, [1.0, 2.0], FastLaw::DEFAULT, &o).unwrap_err().to_string();
        assert!(e.contains(name), "{name}: {e}");
    }
    assert!(
        run_varying(
            &base,
            [1.0, 2.0],
            FastLaw::DEFAULT,
            &RelearnOptions { window_rows: 5, resolve_every_rows: 1, interval_s: 1e-3, ..RelearnOptions::default() }
        )
        .is_ok()
    );
    // A single-step scenario and its learning phase.
    let sc = Scenario { horizon_s: 1.0, sample_time_s: 1e-3, ..Scenario::paper(0.0) };
    let kind = composite::ControllerKind::Composite { slow: composite::SlowLaw::Gain([1.0, 2.0]), fast: composite::FastLaw::DEFAULT };
    let e = composite::run(&Scenario { measurement_noise_rad: -1.0, ..sc.clone() }, &kind).unwrap_err().to_string();
    assert!(e.contains("measurement_noise_rad"), "{e}");
    let e = composite::run(&Scenario { record_every: 0, ..sc.clone() }, &kind).unwrap_err().to_string();
    assert!(e.contains("record_every"), "{e}");
    for (interval, duration) in [(0.0, 1.0), (2.0, 1.0)] {
        let o = LearningOptions { interval_s: interval, duration_s: duration, ..LearningOptions::default() };
        assert!(learn(&sc, &o).unwrap_err().to_string().contains("interval_s"), "{interval}, {duration}");
    }
}

#[test]
fn with_detection_off_the_window_slides_without_alarms_or_recalls() {
    use composite::{ChangeDetection, Decision, FastLaw, RelearnOptions, VaryingScenario, run_varying};
    let sc = VaryingScenario::grasp_release();
    let options =
        RelearnOptions { detection: ChangeDetection { enabled: false, ..ChangeDetection::default() }, ..RelearnOptions::default() };
    let r = run_varying(&sc, [1.0, 2.14], FastLaw::DEFAULT, &options).unwrap();
    assert!(r.detections.is_empty() && r.detection_statistic.is_empty(), "{:?}", r.detections);
    assert!(r.events.iter().all(|e| !matches!(e.decision, Decision::Recalled { .. } | Decision::AwaitingConfirmation { .. })));
    // The first solve once the window is full: 200 rows (10 s) after the 3 s guard of the step
    // at 0; then every 20 new rows (1 s), the guard after each later step holding rows back: every
    // gap a whole number of 0.05 s rows, at least 1 s.
    let times: Vec<f64> = r.events.iter().map(|e| e.time_s).collect();
    assert!((times[0] - 13.0).abs() < 1e-9, "{times:?}");
    for w in times.windows(2) {
        let rows = (w[1] - w[0]) / 0.05;
        assert!((rows - rows.round()).abs() < 1e-6 && rows.round() >= 20.0, "{times:?}");
    }
}

#[test]
fn without_a_data_filter_the_rows_that_raised_the_alarm_are_kept_and_the_recall_is_immediate() {
    use composite::{Decision, FastLaw, RelearnOptions, VaryingScenario, run_varying};
    // A detection merges the last `rows` rows; without the filter's settling time to wait for,
    // the rows from the oldest of them on hold the new payload's data and stay in the window, so
    // the `rows` rows the recall needs are there at once: the recall is at the detection.
    let sc = VaryingScenario::grasp_release();
    let options = RelearnOptions { filter: None, ..RelearnOptions::default() };
    let r = run_varying(&sc, [1.0, 2.14], FastLaw::DEFAULT, &options).unwrap();
    assert!(!r.detections.is_empty(), "no detection without the filter");
    let recalls: Vec<f64> = r.events.iter().filter(|e| matches!(e.decision, Decision::Recalled { .. })).map(|e| e.time_s).collect();
    assert_eq!(recalls.len(), r.detections.len(), "{recalls:?} {:?}", r.detections);
    for (t, d) in recalls.iter().zip(&r.detections) {
        assert!((t - d).abs() < 1e-9, "recall at {t}, detection at {d}");
    }
}
