//! A one-link scenario file resolved into the library's types: every key lands in the field it
//! names (the scenario reference, `docs/scenarios.md`).
#![allow(missing_docs)]

use adp::radp::{DataFilter, SumOfSines};
use composite::spec::ScenarioSpec;
use composite::{ControllerKind, FastLaw, FuzzyPd, SlowCoordinate, SlowLaw, SlowWeights};
use flex_model::sim::Integrator;
use serde_json::json;

fn spec(v: serde_json::Value) -> ScenarioSpec {
    let s: ScenarioSpec = serde_json::from_value(v).unwrap();
    s.validate().unwrap();
    s
}

#[test]
fn every_key_of_a_one_link_scenario_lands_in_its_field() {
    let s = spec(json!({
        "arm": { "payload_kg": 0.15, "n_modes": 2 },
        "truth": { "n_modes": 3 },
        "setpoint": [{ "time_s": 0.0, "theta_rad": 0.8 }],
        "simulation": { "horizon_s": 6.0, "sample_time_s": 2e-4, "record_every": 9, "integrator": "dopri5", "rtol": 1e-6, "atol": 1e-8 },
        "sensors": { "theta_noise_rad": 1e-4, "seed": 17, "encoder_counts_per_rev": 8192, "measured": "tip", "tip_noise_m": 2e-5, "root_strain_noise_per_m": 3e-3 },
        "actuator": { "delay_samples": 3, "torque_limit_n_m": 4.0 },
        "disturbance": { "viscous_n_m_s": 0.02 },
        "controller": { "q": [2.0, 0.3], "r": 0.7, "fast": { "law": "reaching", "switching": "tanh", "bandwidth_hz": 1.5 } },
        "learning": { "k0": [2.0, 4.0], "duration_s": 8.0, "interval_s": 0.04, "initial_error_rad": 0.01, "rank_tolerance": 2e-3,
            "max_relative_residual": 0.3, "tolerance": 1e-7, "max_iterations": 20,
            "exploration": { "amplitude_n_m": 0.6, "freq_min_rad_s": 0.3, "freq_max_rad_s": 2.0, "terms": 6, "seed": 5 },
            "filter": { "cutoff_rad_s": 15.0, "order": 3 } }
    }));
    let sc = s.scenario();
    // The truth arm: [arm] with the truth's modes; the design arm is then [arm] itself.
    assert_eq!((sc.arm.n_modes, sc.arm.payload_kg), (3, 0.15));
    assert_eq!(sc.design_arm.as_ref().map(|a| a.n_modes), Some(2));
    assert_eq!((sc.setpoint_rad, sc.horizon_s, sc.sample_time_s, sc.record_every), (0.8, 6.0, 2e-4, 9));
    assert_eq!(sc.integrator, Integrator::DormandPrince { rtol: 1e-6, atol: 1e-8 });
    assert_eq!((sc.measurement_noise_rad, sc.noise_seed, sc.encoder_counts_per_rev), (1e-4, 17, 8192));
    assert_eq!(sc.measured, composite::observer::Measured::Tip);
    assert_eq!(sc.sensor_noise, 2e-5);
    assert_eq!((sc.actuator.delay_samples, sc.actuator.torque_limit_n_m), (3, Some(4.0)));
    assert_eq!(sc.disturbance.viscous_n_m_s, 0.02);
    assert_eq!(sc.truth_elements, None);
    let l = s.learning_options();
    assert_eq!(l.k0, [2.0, 4.0]);
    assert_eq!(l.weights, SlowWeights { q: [2.0, 0.3], r: 0.7 });
    // A seeded exploration splits its amplitude over the terms.
    assert_eq!(l.exploration, Some(SumOfSines::seeded(1, 6, 0.6 / 6.0, 0.3, 2.0, 5)));
    assert_eq!((l.duration_s, l.interval_s, l.initial_error_rad), (8.0, 0.04, 0.01));
    assert_eq!(l.fast, FastLaw::ReachingTanh { bandwidth_hz: 1.5 });
    assert_eq!((l.radp.rank_tolerance, l.radp.max_relative_residual), (2e-3, 0.3));
    assert_eq!((l.radp.stop.tolerance, l.radp.stop.max_iterations), (1e-7, 20));
    assert_eq!(l.filter, Some(DataFilter { cutoff_rad_s: 15.0, order: 3 }));
    assert!(!s.has_schedule());
    // The root-strain sensor takes its own noise; the modal state none.
    let strain = spec(json!({ "sensors": { "measured": "root-strain", "tip_noise_m": 2e-5, "root_strain_noise_per_m": 3e-3 } }));
    assert_eq!(strain.scenario().sensor_noise, 3e-3);
    let modal = spec(json!({ "sensors": { "tip_noise_m": 2e-5 } }));
    assert_eq!(modal.scenario().sensor_noise, 0.0);
    // An unseeded exploration is equally spaced with its total amplitude; zero amplitude is none.
    let plain =
        spec(json!({ "learning": { "exploration": { "amplitude_n_m": 0.5, "terms": 4, "freq_min_rad_s": 0.2, "freq_max_rad_s": 1.0 } } }));
    assert_eq!(plain.learning_options().exploration, Some(SumOfSines::sines(4, 0.5, 0.2, 1.0)));
    let silent = spec(json!({ "learning": { "exploration": { "amplitude_n_m": 0.0 } }, "controller": { "kind": "pd" } }));
    assert_eq!(silent.learning_options().exploration, None);
    // The finite-element truth: its element count, or the default; the design arm is [arm].
    let fe = spec(json!({ "truth": { "model": "finite-element", "elements": 6 } }));
    assert_eq!(fe.scenario().truth_elements, Some(6));
    let fe_default = spec(json!({ "truth": { "model": "finite-element" } }));
    assert!(fe_default.scenario().truth_elements.is_some_and(|e| e >= 2));
    assert_eq!(spec(json!({})).scenario().design_arm, None);
}

#[test]
fn each_fast_law_and_controller_kind_resolves_to_its_own() {
    let law = |f: serde_json::Value| spec(json!({ "controller": { "fast": f } })).fast_law();
    assert_eq!(law(json!({ "bandwidth_hz": 2.0 })), FastLaw::Reaching { bandwidth_hz: 2.0 });
    assert_eq!(law(json!({ "switching": "sgn" })), FastLaw::ReachingSign);
    assert_eq!(law(json!({ "law": "lq-surface", "bandwidth_hz": 0.7 })), FastLaw::LqSurface { bandwidth_hz: 0.7 });
    assert_eq!(law(json!({ "law": "super-twisting", "k1": 0.2, "k2": 0.3 })), FastLaw::SuperTwisting { k1: 0.2, k2: 0.3 });
    assert_eq!(law(json!({ "law": "lq", "lq_r": 0.4 })), FastLaw::Lq { r: 0.4 });
    assert_eq!(law(json!({ "law": "none" })), FastLaw::None);
    assert_eq!(law(json!({ "law": "paper", "switching": "sgn" })), FastLaw::PaperLiteral(smc::Switching::Sign));
    assert_eq!(
        law(json!({ "law": "paper", "switching": "sat", "boundary_width": 0.3 })),
        FastLaw::PaperLiteral(smc::Switching::Saturation { width: 0.3 })
    );
    assert_eq!(
        law(json!({ "law": "paper", "switching": "tanh", "boundary_width": 0.2 })),
        FastLaw::PaperLiteral(smc::Switching::Tanh { width: 0.2 })
    );
    let (learned, lqr) = ([1.1, 2.2], [3.3, 4.4]);
    let kind = |k: &str| spec(json!({ "controller": { "kind": k, "pd_gains": [5.0, 6.0] } })).controller_kind(Some(learned), lqr).unwrap();
    let d = FastLaw::DEFAULT;
    assert_eq!(kind("composite"), ControllerKind::Composite { slow: SlowLaw::Gain(learned), fast: d });
    assert_eq!(kind("lqr-composite"), ControllerKind::Composite { slow: SlowLaw::Gain(lqr), fast: d });
    assert_eq!(kind("pd"), ControllerKind::Composite { slow: SlowLaw::Gain([5.0, 6.0]), fast: d });
    assert_eq!(kind("fuzzy"), ControllerKind::Composite { slow: SlowLaw::Fuzzy(FuzzyPd::default()), fast: d });
    assert_eq!(kind("slow-only"), ControllerKind::Composite { slow: SlowLaw::Gain(learned), fast: FastLaw::None });
    assert_eq!(
        kind("literal"),
        ControllerKind::Composite { slow: SlowLaw::Gain(learned), fast: FastLaw::PaperLiteral(smc::Switching::Saturation { width: 1.0 }) }
    );
    // A learning kind without a learned gain is refused, never given the LQR gain.
    let e = spec(json!({})).controller_kind(None, lqr).unwrap_err().to_string();
    assert!(e.contains("k_learned"), "{e}");
    assert!(spec(json!({ "controller": { "kind": "pd" } })).controller_kind(None, lqr).is_ok());
}

#[test]
fn a_schedule_resolves_to_the_varying_scenario_and_its_relearning_options() {
    let s = spec(json!({
        "setpoint": [{ "time_s": 1.0, "theta_rad": 0.5 }, { "time_s": 4.0, "theta_rad": -0.2 }],
        "payload": [{ "time_s": 3.0, "payload_kg": 0.3, "payload_inertia_kg_m2": 1e-3 }],
        "simulation": { "horizon_s": 8.0, "sample_time_s": 1e-3, "record_every": 4 },
        "sensors": { "theta_noise_rad": 2e-4, "seed": 3, "encoder_counts_per_rev": 4096 },
        "relearning": { "enabled": true, "interval_s": 0.04, "window_s": 4.0, "resolve_every_s": 0.4, "guard_after_setpoint_s": 1.5,
            "max_relative_change": 0.3, "rank_tolerance": 5e-3, "max_relative_residual": 0.2, "slow_coordinate": "rigid-body",
            "exploration": { "amplitude_n_m": 0.02, "terms": 5, "freq_min_rad_s": 0.4, "freq_max_rad_s": 1.8 },
            "filter": { "enabled": false }, "detection": { "threshold": 6.0 } }
    }));
    assert!(s.has_schedule());
    let v = s.varying();
    // A first setpoint after 0 holds θ_d = 0 before it.
    assert_eq!(v.setpoints, vec![(0.0, 0.0), (1.0, 0.5), (4.0, -0.2)]);
    assert_eq!(v.switches.len(), 1);
    assert_eq!((v.switches[0].time_s, v.switches[0].payload_kg, v.switches[0].payload_inertia_kg_m2), (3.0, 0.3, 1e-3));
    assert_eq!((v.horizon_s, v.sample_time_s, v.record_every), (8.0, 1e-3, 4));
    assert_eq!((v.measurement_noise_rad, v.noise_seed, v.encoder_counts_per_rev), (2e-4, 3, 4096));
    let r = s.relearn_options();
    assert!(r.enabled);
    assert_eq!(r.exploration, SumOfSines::sines(5, 0.02, 0.4, 1.8));
    // Windows in rows of the interval: 4 s / 0.04 s = 100 rows, re-solved every 10.
    assert_eq!((r.interval_s, r.window_rows, r.resolve_every_rows), (0.04, 100, 10));
    assert_eq!((r.guard_after_setpoint_s, r.max_relative_change), (1.5, 0.3));
    assert_eq!((r.radp.rank_tolerance, r.radp.max_relative_residual), (5e-3, 0.2));
    assert_eq!(r.slow_coordinate, SlowCoordinate::RigidBody);
    assert_eq!(r.filter, None);
    assert_eq!(r.detection.threshold, 6.0);
    assert_eq!(r.weights, SlowWeights::PAPER);
    // Re-learning off: a silent exploration; a single step at 0 needs no schedule.
    let off = spec(json!({ "relearning": { "exploration": { "amplitude_n_m": 0.02 } } }));
    let r = off.relearn_options();
    assert!(!r.enabled && r.exploration.amplitude_per_term == 0.0);
    assert!(!off.has_schedule());
    assert!(spec(json!({ "relearning": { "enabled": true } })).has_schedule());
    assert!(spec(json!({ "setpoint": [{ "time_s": 0.5, "theta_rad": 1.0 }] })).has_schedule());
}

#[test]
fn a_scenario_run_is_the_library_run_it_resolves_to() {
    use composite::spec::{learn_scenario, run_scenario};
    use composite::{learn, lqr_gain, relative_gain_error, run};
    let s = spec(json!({
        "setpoint": [{ "time_s": 0.0, "theta_rad": 0.7 }],
        "simulation": { "horizon_s": 12.0, "sample_time_s": 1e-3, "record_every": 20 },
        "learning": { "duration_s": 6.0 }
    }));
    let r = run_scenario(&s).unwrap();
    let sc = s.scenario();
    let l = learn(&sc, &s.learning_options()).unwrap();
    let k_lqr = lqr_gain(&sc.arm, s.controller.weights()).unwrap();
    assert_eq!(r.k_learned, Some(l.k_learned));
    assert_eq!(learn_scenario(&s).unwrap().k_learned, l.k_learned);
    assert_eq!(r.k_lqr, k_lqr);
    assert!((r.gain_error.unwrap() - relative_gain_error(l.k_learned, k_lqr).unwrap()).abs() < 1e-15);
    let summary = r.learning.as_ref().unwrap();
    assert_eq!((summary.rank, summary.required_rank), (l.radp.rank, l.radp.required_rank));
    assert_eq!(summary.iterations, l.radp.iterates.iterations());
    assert_eq!(summary.condition, l.radp.condition);
    // The iterates from K_0 to the learned gain.
    assert_eq!(r.iterates.first(), Some(&s.k0()));
    assert_eq!(r.iterates.last(), Some(&l.k_learned));
    assert_eq!(r.iterates.len(), l.radp.iterates.gains.len());
    // 6 s of data in the default 0.05 s rows.
    assert_eq!(l.radp.n_rows, 120);
    let direct = run(&sc, &s.controller_kind(Some(l.k_learned), k_lqr).unwrap()).unwrap();
    let bits = |m: &composite::Metrics| m.named().map(|(n, v)| (n, v.to_bits()));
    assert_eq!(bits(&r.metrics), bits(&direct.metrics));
    let t = &r.trajectory;
    assert_eq!((t.times.clone(), t.theta.clone(), t.torque.clone()), (direct.times, direct.theta, direct.torque));
    assert!(t.theta_d.iter().all(|v| *v == 0.7) && t.theta_d.len() == t.times.len());
    assert!(t.payload_kg.iter().all(|v| *v == sc.arm.payload_kg));
    assert!(t.gain.iter().all(|g| *g == Some(l.k_learned)));
    // One step from rest, measured by the rule of a schedule's steps: the run's settling and
    // overshoot; the vibration's decay at the first record after the last one at ≥ 1 % of the
    // peak (the whole-run metric is that last record's time: one record, 20 ms, earlier).
    assert_eq!(r.steps.len(), 1);
    let st = &r.steps[0];
    assert_eq!((st.time_s, st.payload_kg), (0.0, sc.arm.payload_kg));
    assert_eq!(st.settling_time_s, r.metrics.settling_time_s);
    assert_eq!(st.overshoot_percent, r.metrics.overshoot_percent);
    assert!((st.vibration_decay_time_s - r.metrics.vibration_decay_time_s - 0.02).abs() < 1e-9, "{st:?} {:?}", r.metrics);
    let rest = spec(
        json!({ "setpoint": [{ "time_s": 0.0, "theta_rad": 0.0 }], "controller": { "kind": "lqr-composite" }, "simulation": { "horizon_s": 1.0, "sample_time_s": 1e-3 } }),
    );
    assert!(run_scenario(&rest).unwrap().steps.is_empty(), "a zero step is no step");
    assert!(r.relearn_events.is_empty());
    // 12 s is enough to settle the default arm and damp it: no warning.
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    // A 1 s run has not settled and says so.
    let short = spec(json!({ "controller": { "kind": "lqr-composite" }, "simulation": { "horizon_s": 1.0, "sample_time_s": 1e-3 } }));
    let w = run_scenario(&short).unwrap();
    assert!(w.k_learned.is_none() && w.gain_error.is_none() && w.learning.is_none() && w.iterates.is_empty());
    assert!(w.trajectory.gain.iter().all(|g| *g == Some(w.k_lqr)));
    assert!(w.warnings.iter().any(|m| m.contains("does not settle")), "{:?}", w.warnings);
    // A schedule runs through the schedule engine: θ_d and the payload follow it; the fuzzy law has no gain.
    let sched = spec(json!({
        "controller": { "kind": "fuzzy" },
        "setpoint": [{ "time_s": 0.0, "theta_rad": 0.5 }, { "time_s": 2.0, "theta_rad": 0.2 }],
        "payload": [{ "time_s": 1.0, "payload_kg": 0.3, "payload_inertia_kg_m2": 0.0 }],
        "simulation": { "horizon_s": 3.0, "sample_time_s": 1e-3, "record_every": 10 }
    }));
    let v = run_scenario(&sched).unwrap();
    let t = &v.trajectory;
    for (j, tk) in t.times.iter().enumerate() {
        assert_eq!(t.theta_d[j], if *tk < 2.0 { 0.5 } else { 0.2 }, "θ_d at {tk}");
        assert_eq!(t.payload_kg[j], if *tk <= 1.0 { sched.arm.payload_kg } else { 0.3 }, "payload at {tk}");
        assert_eq!(t.gain[j], None);
    }
    assert_eq!(v.steps.len(), 2);
    assert!(v.relearn_events.is_empty());
}

/// The exact free-hub frequencies \[Hz\] of a uniform Euler–Bernoulli beam on a hub of inertia
/// J_h (pinned, free to turn) with a point mass m_p at its tip: y = A cos βx + B sin βx +
/// C cosh βx + D sinh βx with y(0) = 0, EIy''(0) = −J_hω²y'(0), y''(L) = 0,
/// EIy'''(L) = −m_pω²y(L), β⁴ = ρω²/EI; the roots of the 3 × 3 determinant in (A, B, D) by
/// bisection on a fine scan.
fn exact_free_hz(l: f64, rho: f64, ei: f64, jh: f64, mp: f64, count: usize) -> Vec<f64> {
    let det = |b: f64| {
        let (s, c, sh, ch) = ((b * l).sin(), (b * l).cos(), (b * l).sinh(), (b * l).cosh());
        let (j, k) = (jh * b.powi(3) / rho, mp * b / rho);
        let m = nalgebra::Matrix3::new(-2.0, j, j, -(c + ch), -s, sh, s - sh + k * (c - ch), -c + k * s, ch + k * sh);
        m.determinant() / ch.powi(2)
    };
    let mut out = vec![];
    let (mut b0, step) = (1e-3 / l, 1e-3 / l);
    while out.len() < count {
        let b1 = b0 + step;
        if det(b0).signum() != det(b1).signum() {
            let (mut lo, mut hi) = (b0, b1);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if det(lo).signum() == det(mid).signum() { lo = mid } else { hi = mid }
            }
            let b = 0.5 * (lo + hi);
            out.push(b * b * (ei / rho).sqrt() / (2.0 * std::f64::consts::PI));
        }
        b0 = b1;
    }
    out
}

#[test]
fn the_modes_report_says_how_far_the_design_is_from_converged() {
    use composite::spec::modes;
    // The determinant reproduces the published exact values of the default arm (3.401792 and
    // 20.49294 Hz, DESIGN.md §13; shared/ref) to their printed digits.
    let d = flex_model::ArmConfig::default();
    let exact = exact_free_hz(d.length_m, d.density_kg_per_m, d.flexural_rigidity_n_m2, d.hub_inertia_kg_m2, 0.0, 2);
    assert!((exact[0] - 3.401792).abs() < 1e-6 && (exact[1] - 20.49294).abs() < 1e-5, "{exact:?}");
    // With a tip mass the equation's extra term is exercised: the 8-mode model agrees to 1e-8
    // on the light arm below (measured), checked here on the default arm with 0.2 kg.
    let heavy = composite::spec::free_frequencies_hz(
        &flex_model::ArmModel::new(
            &flex_model::ArmParams::new(flex_model::ArmConfig { n_modes: 8, ..flex_model::ArmConfig::default_arm(0.2) }).unwrap(),
        )
        .unwrap(),
    )
    .unwrap();
    let with_tip = exact_free_hz(d.length_m, d.density_kg_per_m, d.flexural_rigidity_n_m2, d.hub_inertia_kg_m2, 0.2, 2);
    for i in 0..2 {
        assert!((heavy[i] - with_tip[i]).abs() < 1e-6 * with_tip[i], "{heavy:?} against {with_tip:?}");
    }
    // A light laboratory arm (issue 29: a 0.96 m aluminium strip, 25 × 1.5 mm, on a small
    // motor of 3e-4 kg m²): on a light hub two clamped-mass modes are far from the free ones.
    let (rho, ei) = (2700.0 * 0.025 * 0.0015, 69e9 * 0.025 * 0.0015f64.powi(3) / 12.0);
    let arm = |n: usize| json!({ "arm": { "length_m": 0.96, "density_kg_per_m": rho, "flexural_rigidity_n_m2": ei, "hub_inertia_kg_m2": 3e-4, "n_modes": n } });
    let exact = exact_free_hz(0.96, rho, ei, 3e-4, 0.0, 3);
    let two = modes(&spec(arm(2)), false).unwrap();
    let eight = modes(&spec(arm(8)), false).unwrap();
    for i in 0..2 {
        // Rayleigh–Ritz: from above; 8 modes within 1e-5 (measured 9e-8 and 2.7e-6).
        assert!(two.free_frequencies_hz[i] >= exact[i] * (1.0 - 1e-12));
        assert!(
            (eight.free_frequencies_hz[i] - exact[i]).abs() < 1e-5 * exact[i],
            "{i}: {:?} against {exact:?}",
            eight.free_frequencies_hz
        );
    }
    // Measured 7.0 % above the exact 15.49 Hz.
    let err2 = two.free_frequencies_hz[1] / exact[1] - 1.0;
    assert!(err2 > 0.01, "the second frequency at N = 2 is {:.2} % above the exact one", 100.0 * err2);
    // The change with two more modes: negative, at least 1 % on the second frequency (the model is
    // not converged), warned about with the key to raise; none at N = 8.
    assert_eq!(two.free_frequencies_change.len(), 2);
    let four = modes(&spec(arm(4)), false).unwrap();
    for i in 0..2 {
        let want = four.free_frequencies_hz[i] / two.free_frequencies_hz[i] - 1.0;
        assert!((two.free_frequencies_change[i] - want).abs() < 1e-14 && want <= 1e-12, "{i}: {want}");
    }
    assert!(two.free_frequencies_change[1] < -0.01, "{:?}", two.free_frequencies_change);
    assert!(two.warnings.iter().any(|w| w.contains("free frequency 2") && w.contains("arm.n_modes")), "{:?}", two.warnings);
    assert_eq!(two.warnings.len(), two.free_frequencies_change.iter().filter(|d| d.abs() > 0.01).count());
    assert!(eight.warnings.is_empty(), "{:?}", eight.warnings);
    // Measured: −0.10 % and −6.5 % at N = 2; at most 9.3e-6 in magnitude at N = 8.
    assert!(eight.free_frequencies_change.iter().all(|d| d.abs() < 1e-4), "{:?}", eight.free_frequencies_change);
    // The link's clamped-mass data are the model's.
    let model = flex_model::ArmModel::new(&flex_model::ArmParams::new(spec(arm(2)).arm.clone()).unwrap()).unwrap();
    let l = &two.links[0];
    let hz: Vec<f64> = model.omegas_rad_s().iter().map(|w| w / (2.0 * std::f64::consts::PI)).collect();
    assert_eq!(l.frequencies_hz, hz);
    assert_eq!(l.lambda, model.modes().iter().map(|m| m.lambda()).collect::<Vec<_>>());
    let ints = model.integrals();
    assert_eq!((&l.phi_tip, &l.dphi_tip), (&ints.phi_tip, &ints.dphi_tip));
    assert_eq!((&l.int_rho_phi, &l.int_rho_x_phi), (&ints.int_rho_phi, &ints.int_rho_x_phi));
    assert_eq!((l.tip_body_kg, l.tip_body_inertia_kg_m2), (Some(0.0), Some(0.0)));
    assert!(two.truth_free_frequencies_hz.is_none());
    // With a [truth] of more modes (asked for), its own free frequencies.
    let t = modes(&spec(json!({ "truth": { "n_modes": 6 } })), true).unwrap();
    let truth_model =
        flex_model::ArmModel::new(&flex_model::ArmParams::new(flex_model::ArmConfig { n_modes: 6, ..Default::default() }).unwrap())
            .unwrap();
    assert_eq!(t.truth_free_frequencies_hz, Some(composite::spec::free_frequencies_hz(&truth_model).unwrap()));
    let fe = modes(&spec(json!({ "truth": { "model": "finite-element", "elements": 10 } })), false).unwrap();
    assert_eq!(fe.truth_free_frequencies_hz.map(|f| f.len()), Some(4));
    // At the largest model there is nothing to compare with.
    let most = modes(&spec(arm(20)), false).unwrap();
    assert!(most.free_frequencies_change.is_empty() && most.warnings.is_empty());
    // n links: two more modes on every flexible link.
    let chain: composite::chain_spec::ChainSpec = serde_json::from_value(json!({ "links": [{ "n_modes": 1 }, {}] })).unwrap();
    let m = chain.modes().unwrap();
    assert_eq!(m.free_frequencies_change.len(), 3);
    let finer: composite::chain_spec::ChainSpec = serde_json::from_value(json!({ "links": [{ "n_modes": 3 }, { "n_modes": 4 }] })).unwrap();
    let f = finer.modes().unwrap().free_frequencies_hz;
    for i in 0..3 {
        assert!((m.free_frequencies_change[i] - (f[i] / m.free_frequencies_hz[i] - 1.0)).abs() < 1e-14);
    }
    assert_eq!(m.warnings.len(), m.free_frequencies_change.iter().filter(|d| d.abs() > 0.01).count());
}

#[test]
fn derived_settings_are_the_default_arms_on_the_default_arm_at_every_payload() {
    // The rules are written so that the default arm gets exactly DESIGN.md §7's settings (the
    // figures depend on them bit for bit): compared with ==, at every payload (the rules use
    // the bare arm) and at a sample time on whose grid 0.05 s lies.
    for payload in [0.0, 0.1, 0.2, 0.5] {
        let s = spec(json!({ "arm": { "payload_kg": payload }, "simulation": { "sample_time_s": 1e-3 } }));
        let o = s.learning_options();
        assert_eq!((o.k0, o.duration_s, o.interval_s), ([3.0, 5.0], 10.0, 0.05));
        assert_eq!(o.exploration, Some(SumOfSines::sines(10, 1.0, 0.2, 2.2)));
        assert_eq!(s.fast_law(), FastLaw::Reaching { bandwidth_hz: 1.0 });
        assert_eq!(o, composite::LearningOptions::default());
        assert_eq!(s.relearning_exploration(), composite::spec::RELEARNING_EXPLORATION);
        let (r, d) = (s.relearn_options(), composite::RelearnOptions::default());
        assert_eq!((r.detection, r.filter), (d.detection, d.filter));
    }
    // On the light strip (ω_1 = 11.1 rad/s caps the band: t = ω_1/19.8) the re-learning
    // exploration scales as the learning one: amplitude 0.015 × K_0[0]/3, band [0.3t, 2.0t]
    // (issue 29: the default arm's 0.015 N m moves the light strip's θ by about 0.6 rad).
    let light = spec(json!({ "arm": { "length_m": 0.96, "youngs_modulus_pa": 69e9, "material_density_kg_m3": 2700.0,
        "width_m": 0.025, "thickness_m": 0.002, "hub_inertia_kg_m2": 0.01 } }));
    let d = light.derived();
    let t = d.first_mode_rad_s / (9.0 * 2.2);
    let e = light.relearning_exploration();
    assert!((e.amplitude_n_m - 0.015 * d.k0[0] / 3.0).abs() < 1e-15, "{e:?}");
    assert!((e.freq_min_rad_s - 0.3 * t).abs() < 1e-12 && (e.freq_max_rad_s - 2.0 * t).abs() < 1e-12, "{e:?} t = {t}");
    assert!(e.amplitude_n_m < 2e-4, "{e:?}");
    // The filters and the boost: cutoffs 10 and 20 rad/s·max(t, s), the boost 0.2 N m·K_0[0]/3
    // over [0.5, 2.0]·s, s = ω_1/ω_10 (< 1 here), hand-computed from ω_10 = 1.8751²·√(18.4/0.54).
    let s_mode = d.first_mode_rad_s / (1.875_104_068_711_961f64.powi(2) * (18.4f64 / 0.54).sqrt());
    assert!(s_mode < 1.0 && s_mode < t, "{s_mode} {t}");
    let (o, r) = (light.learning_options(), light.relearn_options());
    assert!((o.filter.unwrap().cutoff_rad_s - 10.0 * t).abs() < 1e-12, "{:?}", o.filter);
    assert!((r.filter.unwrap().cutoff_rad_s - 20.0 * t).abs() < 1e-12, "{:?}", r.filter);
    assert!((r.detection.boost_amplitude_n_m - 0.2 * d.k0[0] / 3.0).abs() < 1e-15, "{:?}", r.detection);
    assert!((r.detection.boost_freq_min_rad_s - 0.5 * s_mode).abs() < 1e-12, "{:?}", r.detection);
    assert!((r.detection.boost_freq_max_rad_s - 2.0 * s_mode).abs() < 1e-12, "{:?}", r.detection);
    // A given value wins.
    let given = spec(json!({ "relearning": { "detection": { "boost_amplitude_n_m": 0.3 }, "filter": { "cutoff_rad_s": 7.0 } } }));
    let r = given.relearn_options();
    assert_eq!((r.detection.boost_amplitude_n_m, r.filter.unwrap().cutoff_rad_s), (0.3, 7.0));
    // Off the grid of 0.05 s (3 ms: 16.7 samples), the rows are the nearest whole number of
    // samples, 17.
    let s = spec(json!({ "simulation": { "sample_time_s": 3e-3, "horizon_s": 21.0 } }));
    assert!((s.learning_interval_s() - 17.0 * 3e-3).abs() < 1e-15, "{}", s.learning_interval_s());
}

#[test]
fn derived_k0_places_the_learning_loop_below_the_first_mode_with_the_default_damping() {
    // A second method: the poles of J s² + k2 s + k1 = 0 (the rigid arm under K_0), computed
    // from the quadratic, against the rule's ω_0 = min(√3·ω_s, ω_1/16) and ζ_0 = 5/(2√(3·J_0)).
    // Light strip (ω_1/16 binds), medium link (√3·ω_s binds), a stiff short arm.
    let zeta0 = 5.0 / (2.0 * (3.0f64 * 2.2411).sqrt());
    for (arm, q1, r, mode_binds) in [
        (
            json!({ "length_m": 0.96, "youngs_modulus_pa": 69e9, "material_density_kg_m3": 2700.0, "width_m": 0.025,
                  "thickness_m": 0.002, "hub_inertia_kg_m2": 0.01 }),
            1.0,
            1.0,
            true,
        ),
        (json!({ "length_m": 1.5, "density_kg_per_m": 0.81, "flexural_rigidity_n_m2": 62.1, "hub_inertia_kg_m2": 6.0 }), 1.0, 1.0, false),
        (json!({ "length_m": 0.5, "flexural_rigidity_n_m2": 100.0 }), 4.0, 0.5, false),
    ] {
        let (q1, r): (f64, f64) = (q1, r);
        let s = spec(json!({ "arm": arm, "controller": { "q": [q1, 0.1], "r": r } }));
        let (l, rho, ei, jh) = (s.arm.length_m, s.arm.density_kg_per_m, s.arm.flexural_rigidity_n_m2, s.arm.hub_inertia_kg_m2);
        let j = jh + rho * l.powi(3) / 3.0;
        let omega_1 = 1.875_104_068_711_961f64.powi(2) * (ei / (rho * l.powi(4))).sqrt();
        let omega_s = (q1 / r).powf(0.25) / j.sqrt();
        let k0 = s.k0();
        let (wn, zeta) = ((k0[0] / j).sqrt(), k0[1] / (2.0 * (k0[0] * j).sqrt()));
        assert_eq!(omega_1 / 16.0 < 3f64.sqrt() * omega_s, mode_binds, "which cap binds: ω_1 = {omega_1}, ω_s = {omega_s}");
        let expected = (3f64.sqrt() * omega_s).min(omega_1 / 16.0);
        // 1e-12: the rule and this check are two roundings of the same closed form.
        assert!((wn / expected - 1.0).abs() < 1e-12 && (zeta / zeta0 - 1.0).abs() < 1e-12, "{wn} vs {expected}, ζ {zeta}");
        let e = s.learning_exploration();
        // The default arm's ω_s0 = 1/√J_0, J_0 = 2.0611 + 0.54/3.
        let top = (2.2 * omega_s * (2.0611f64 + 0.54 / 3.0).sqrt()).min(omega_1 / 9.0);
        assert!((e.freq_max_rad_s / top - 1.0).abs() < 1e-12 && (e.freq_max_rad_s / e.freq_min_rad_s - 11.0).abs() < 1e-12, "{e:?}");
        assert!((e.amplitude_n_m - k0[0] / 3.0).abs() < 1e-15);
        // Duration 10 s/t and rows of 0.05 s/t (here on the 1e-4 s grid to 1e-6 of a sample),
        // t from the two caps directly.
        let t = (omega_s * (2.0611f64 + 0.54 / 3.0).sqrt()).min(omega_1 / 19.8);
        assert!((s.learning_duration_s() * t / 10.0 - 1.0).abs() < 1e-12, "{} vs t = {t}", s.learning_duration_s());
        assert!((s.learning_interval_s() - (0.05 / t / 1e-4).round() * 1e-4).abs() < 1e-10, "{}", s.learning_interval_s());
    }
}

#[test]
fn a_given_learning_or_fast_key_wins_over_the_derived_one() {
    let light = json!({ "length_m": 0.96, "density_kg_per_m": 0.135, "flexural_rigidity_n_m2": 1.15, "hub_inertia_kg_m2": 0.01 });
    let s = spec(json!({ "arm": light, "learning": { "k0": [0.5, 0.25], "duration_s": 7.0, "interval_s": 0.01,
        "exploration": { "amplitude_n_m": 0.2, "freq_max_rad_s": 1.1 } }, "controller": { "fast": { "bandwidth_hz": 0.8 } } }));
    let o = s.learning_options();
    assert_eq!((o.k0, o.duration_s, o.interval_s), ([0.5, 0.25], 7.0, 0.01));
    // The omitted lower edge follows the given upper one (ratio 11), not the derived band.
    assert_eq!(o.exploration, Some(SumOfSines::sines(10, 0.2, 0.1, 1.1)));
    assert_eq!(s.fast_law(), FastLaw::Reaching { bandwidth_hz: 0.8 });
    let d = s.derived();
    assert!(d.k0[0] < 0.1 && d.bandwidth_hz < 0.6, "the light arm's own values differ: {d:?}");
    // An arm that does not validate gets the default arm's settings (nothing NaN); the scenario
    // itself is refused by validation.
    let bad: ScenarioSpec = serde_json::from_value(json!({ "arm": { "length_m": -1.0 } })).unwrap();
    assert!(bad.validate().is_err());
    assert_eq!((bad.k0(), bad.learning_duration_s(), bad.fast_bandwidth_hz()), ([3.0, 5.0], 10.0, 1.0));
}
