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
        eprintln!("VARY event t {:.2} acc {} {} before {:?} learned {:?} lqr {:?} err {:.2e} -> {:.2e}", e.time_s, e.accepted, e.reason, e.k_before, e.k_learned, e.k_lqr_current, e.error_before, e.error_learned);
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
}

#[test]
fn bad_varying_inputs_are_typed_errors() {
    let k = [1.0, 2.14];
    let mut sc = VaryingScenario::grasp_release();
    sc.switches[1].time_s = 70.0;
    assert!(matches!(run_varying(&sc, k, FastLaw::DEFAULT, &RelearnOptions::default()), Err(CompositeError::InvalidParameter { name: "switch time_s", .. })));
    let mut sc = VaryingScenario::grasp_release();
    sc.switches[0] = PayloadSwitch { time_s: 20.0, payload_kg: -0.2, payload_inertia_kg_m2: 0.0 };
    assert!(matches!(run_varying(&sc, k, FastLaw::DEFAULT, &RelearnOptions::default()), Err(CompositeError::Model(flex_model::ModelError::InvalidParameter { name: "payload_kg", .. }))));
    let sc = VaryingScenario::grasp_release();
    let short = RelearnOptions { window_rows: 4, ..RelearnOptions::default() };
    assert!(matches!(run_varying(&sc, k, FastLaw::DEFAULT, &short), Err(CompositeError::InvalidParameter { name: "window_rows", .. })));
}
