//! composite: the learned gain against the model-based LQR gain, the closed-loop limits of the
//! issue, and the paper's printed variant failing loudly.

use adp::AdpError;
use composite::{CompositeError, ControllerKind, FastLaw, LearningOptions, Scenario, SlowLaw, learn, lqr_gain, run};
use smc::Switching;

fn learned(payload: f64) -> composite::LearnResult {
    learn(&Scenario::paper(payload), &LearningOptions::default()).unwrap()
}

#[test]
fn radp_gain_from_full_arm_data_is_within_one_percent_of_lqr() {
    let mut k2 = vec![];
    for p in Scenario::paper_payloads() {
        let r = learned(p);
        eprintln!(
            "LEARN m_p {p}: K {:?} LQR {:?} rel {:.3e} its {} rank {} cond {:.3e}",
            r.k_learned,
            r.k_lqr,
            r.relative_error,
            r.radp.iterates.iterations(),
            r.radp.rank,
            r.radp.condition
        );
        // The data come from the flexible arm, whose slow dynamics differ from (A^s, B^s) by
        // O(ε) ≈ 2e-3: 1 % is the bound and leaves that margin several times over.
        assert!(r.relative_error < 0.01, "payload {p}: {}", r.relative_error);
        // The closed form of the LQR gain (DESIGN.md §5): K = [1, √(0.1 + 2J_t)].
        let jt = 2.2411 + p;
        assert!((r.k_lqr[0] - 1.0).abs() < 1e-12 && (r.k_lqr[1] - (0.1 + 2.0 * jt).sqrt()).abs() < 1e-12);
        k2.push(r.k_learned[1]);
    }
    // The physics: K_2 grows with the payload (the paper's Table 1 repeats one gain).
    assert!(k2[0] < k2[1] && k2[1] < k2[2], "{k2:?}");
}

#[test]
fn composite_tracks_and_damps_for_every_payload() {
    for p in Scenario::paper_payloads() {
        let k = learned(p).k_learned;
        let sc = Scenario::paper(p);
        let with = run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::DEFAULT }).unwrap();
        let without = run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::None }).unwrap();
        let (m, w) = (with.metrics, without.metrics);
        eprintln!("RUN m_p {p}: with {m:?}\n   without {w:?}");
        assert!(m.settling_time_s.is_finite() && m.settling_time_s < sc.horizon_s, "payload {p}: not settled");
        assert!(m.steady_state_error_rad < 0.02, "payload {p}");
        assert!(m.overshoot_percent < 10.0, "payload {p}: overshoot {}", m.overshoot_percent);
        assert!(m.vibration_decay_time_s < 3.0, "payload {p}: vibration decay {}", m.vibration_decay_time_s);
        assert!(w.vibration_decay_time_s > 3.0, "payload {p}: undamped arm decays in {}", w.vibration_decay_time_s);
    }
}

#[test]
fn the_papers_printed_variant_fails_loudly() {
    // Zero exploration (Step 1, γ = 0): the rank condition fails with a typed error.
    // From the setpoint step (as the paper's Figure 5 run), under u = −K_0x^s exactly.
    let opts = LearningOptions { exploration: None, fast: FastLaw::None, initial_error_rad: -1.0, ..LearningOptions::default() };
    match learn(&Scenario::paper(0.1), &opts) {
        Err(CompositeError::Adp(AdpError::InsufficientExcitation { rank, required: 5, .. })) => assert!(rank < 5),
        other => panic!("{other:?}"),
    }
    // The literal law (32) with sat: τ^s + τ^f no longer depends on τ^s, the arm does not track.
    let k = lqr_gain(&Scenario::paper(0.1).arm, [1.0, 0.1], 1.0).unwrap();
    let sc = Scenario { horizon_s: 10.0, ..Scenario::paper(0.1) };
    let r =
        run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::PaperLiteral(Switching::Saturation { width: 1.0 }) });
    match r {
        Ok(r) => {
            let final_theta = *r.theta.last().unwrap();
            eprintln!("LITERAL sat: θ(T) = {final_theta}");
            assert!((final_theta - 1.0).abs() > 0.5, "the literal law tracked: θ(T) = {final_theta}");
        }
        Err(e) => eprintln!("LITERAL sat failed with {e}"),
    }
}

#[test]
fn bad_scenarios_are_typed_errors() {
    let mut sc = Scenario::paper(0.0);
    sc.arm.payload_kg = -0.1;
    assert!(matches!(
        run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain([1.0, 2.0]), fast: FastLaw::None }),
        Err(CompositeError::Model(_))
    ));
    let sc = Scenario { sample_time_s: 0.0, ..Scenario::paper(0.0) };
    assert!(matches!(
        run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain([1.0, 2.0]), fast: FastLaw::None }),
        Err(CompositeError::Model(_))
    ));
    let sc = Scenario::paper(0.0);
    assert!(matches!(
        run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain([f64::NAN, 2.0]), fast: FastLaw::None }),
        Err(CompositeError::InvalidParameter { .. })
    ));
}
