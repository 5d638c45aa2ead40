//! composite: the learned gain against the model-based LQR gain, the closed-loop limits of the
//! issue, and the paper's printed variant failing loudly.

use adp::AdpError;
use composite::{CompositeError, ControllerKind, FastLaw, LearningOptions, Scenario, SlowLaw, learn, lqr_gain, run};
use smc::Switching;

/// The metrics of the run of `controller` at `payload` in the committed docs/figures/summary.json.
fn summary_run(payload: f64, controller: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/figures/summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["payload_kg"].as_f64() == Some(payload) && r["controller"] == controller)
        .unwrap_or_else(|| panic!("no run of {controller} at {payload} kg in summary.json"))["metrics"]
        .clone()
}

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
        // O(ε) ≈ 2e-3: measured 3.4e-4, 8.8e-4 and 1.65e-3 (Table 1, whose printed digits
        // tests/cli.rs holds against the README); 2.5e-3 is ε-sized and 1.5× the largest.
        assert!(r.relative_error < 2.5e-3, "payload {p}: {}", r.relative_error);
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
    let (mut settling, mut overshoot, mut decay) = (vec![], vec![], vec![]);
    for p in Scenario::paper_payloads() {
        let k = learned(p).k_learned;
        let sc = Scenario::paper(p);
        let with = run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::DEFAULT }).unwrap();
        let without = run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::None }).unwrap();
        let (m, w) = (with.metrics, without.metrics);
        eprintln!("RUN m_p {p}: with {m:?}\n   without {w:?}");
        // Measured: settled to 2 % after 8.9-9.2 s, overshoot 4.0 %, steady-state error below
        // 2e-3 rad, vibration below 1 % of its peak after 1.8-2.1 s; without the fast law the
        // vibration is still above 1 % of its peak at the end of the 20 s horizon. The bounds
        // are 10 % above those (the README's printed values are held exactly below).
        assert!(m.settling_time_s.is_finite() && m.settling_time_s < 10.0, "payload {p}: settling {}", m.settling_time_s);
        assert!(m.steady_state_error_rad < 2e-3, "payload {p}: {}", m.steady_state_error_rad);
        assert!(m.overshoot_percent < 4.5, "payload {p}: overshoot {}", m.overshoot_percent);
        assert!(m.vibration_decay_time_s < 2.3, "payload {p}: vibration decay {}", m.vibration_decay_time_s);
        assert!(w.vibration_decay_time_s > sc.horizon_s - 0.5, "payload {p}: undamped arm decays in {}", w.vibration_decay_time_s);
        settling.push(m.settling_time_s);
        overshoot.push(m.overshoot_percent);
        decay.push(m.vibration_decay_time_s);
        // docs/figures/summary.json is current: its run of this payload has these metrics (the
        // same arithmetic in the release build of xtask; 1e-12 relative leaves room for nothing
        // but a different libm).
        let committed = summary_run(p, "RADP + SMC (corrected)");
        let computed = serde_json::to_value(m).unwrap();
        for (key, v) in committed.as_object().unwrap() {
            let (a, b) = (v.as_f64().unwrap_or(f64::NAN), computed[key].as_f64().unwrap_or(f64::NAN));
            assert!(
                (a - b).abs() <= 1e-12 * a.abs().max(1e-300) || (a.is_nan() && b.is_nan()),
                "docs/figures/summary.json run at {p} kg: {key} = {a} committed, {b} computed; regenerate with `cargo xtask figures --studies --out docs/figures --no-data`"
            );
        }
    }
    crate::common::assert_docs_say(&format!(
        "2 % settling {} s, overshoot {} %, the vibration below 1 % of its peak after {} s; without the fast controller it never decays within the 20 s horizon.",
        crate::common::range(&settling, 1),
        crate::common::range(&overshoot, 1),
        crate::common::range(&decay, 1)
    ));
}

#[test]
fn the_papers_printed_variant_fails_loudly() {
    // Zero exploration (Step 1, γ = 0): the rank condition fails with a typed error.
    // From the setpoint step (as the paper's Figure 5 run), under u = −K_0x^s exactly.
    let opts = LearningOptions { exploration: None, fast: FastLaw::None, initial_error_rad: -1.0, ..LearningOptions::default() };
    match learn(&Scenario::paper(0.1), &opts) {
        // u = −K_0x^s makes the three I_xu-like columns combinations of the I_xx ones: rank 3 of 5.
        Err(CompositeError::Adp(AdpError::InsufficientExcitation { rank, required: 5, .. })) => assert_eq!(rank, 3),
        other => panic!("{other:?}"),
    }
    // The literal law (32), as `cargo xtask figures` runs it (0.1 kg, 10 s, the LQR gain of
    // Q = diag(1, 0.1)): with sat, τ^s + τ^f ≡ 0 (to round-off: the peak torque is 4e-16 N m)
    // and θ stays at 0; with sgn the arm runs away (7.9 rad under 643 N m peaks, measured).
    let k = lqr_gain(&Scenario::paper(0.1).arm, composite::SlowWeights::PAPER).unwrap();
    let sc = Scenario { horizon_s: 10.0, ..Scenario::paper(0.1) };
    let literal = |sw| run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::PaperLiteral(sw) }).unwrap();
    let sat = literal(Switching::Saturation { width: 1.0 });
    assert!(sat.theta.iter().all(|t| t.abs() < 1e-12) && sat.metrics.peak_torque_n_m < 1e-12, "sat: {:?}", sat.metrics);
    let sgn = literal(Switching::Sign);
    let (theta_t, peak) = (*sgn.theta.last().unwrap(), sgn.metrics.peak_torque_n_m);
    eprintln!("LITERAL sgn: θ(T) = {theta_t}, peak torque {peak}");
    assert!(theta_t > 5.0 && peak > 100.0, "sgn: θ(T) = {theta_t}, peak {peak}");
    crate::common::assert_docs_say(&format!(
        "The literal law (32) leaves the arm at θ = 0 with sat (τ^s + τ^f ≡ 0) and drives it to θ = {theta_t:.1} rad with sgn under {peak:.0} N m peaks."
    ));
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

#[test]
fn exploration_threshold_of_the_rank_test() {
    // The default learning (0.1 kg, 10 s, ten sines over 0.2-2.2 rad/s) with the exploration's
    // amplitude scaled down from 1 N m. Measured:
    // - from rest on the setpoint (the default), every amplitude 1 … 1e-8 N m learns the same K
    //   (8.5-8.8e-4 from the LQR gain, relative residual 3.5e-3: the arm is linear at these
    //   amplitudes and the rank test is column-scaled); at 1e-10 N m θ's rounding at 1 rad
    //   (ulp 2e-16 against a 1e-10 signal) lifts the residual to 6.3e-2: refused by the data-fit
    //   bound; from 1e-12 N m the rank test fails (rank 2 of 5);
    // - from the paper's 1 rad step under u = −K_0x^s without fast law, the step's vibration
    //   dominates: 1 N m passes the rank test but leaves a residual of 2.3e-2 (the gain would be
    //   262 % off: refused), 0.1 N m has rank 4, and from 1e-2 N m down the rank is 3 of 5, the
    //   right reason (u = −K_0x makes I_xu a combination of I_xx's columns).
    use adp::AdpError::{DataMismatch, InsufficientExcitation};
    let learn_at = |initial: f64, fast: FastLaw, amplitude: f64| {
        let opts = LearningOptions {
            exploration: Some(adp::radp::SumOfSines::sines(10, amplitude, 0.2, 2.2)),
            initial_error_rad: initial,
            fast,
            ..LearningOptions::default()
        };
        learn(&Scenario::paper(0.1), &opts)
    };
    for k in [0, 1, 2, 4, 6, 8] {
        let r = learn_at(0.0, FastLaw::DEFAULT, 10f64.powi(-k)).unwrap();
        assert!(r.relative_error < 1e-3 && r.radp.rank == 5, "1e-{k} N m: {}", r.relative_error);
    }
    assert!(matches!(learn_at(0.0, FastLaw::DEFAULT, 1e-10), Err(CompositeError::Adp(DataMismatch { .. }))));
    for k in [12, 14, 16] {
        let r = learn_at(0.0, FastLaw::DEFAULT, 10f64.powi(-k));
        assert!(matches!(r, Err(CompositeError::Adp(InsufficientExcitation { rank: 2, required: 5, .. }))), "1e-{k}: {r:?}");
    }
    assert!(matches!(learn_at(-1.0, FastLaw::None, 1.0), Err(CompositeError::Adp(DataMismatch { .. }))));
    assert!(matches!(learn_at(-1.0, FastLaw::None, 0.1), Err(CompositeError::Adp(InsufficientExcitation { rank: 4, .. }))));
    for k in [2, 4, 8, 16] {
        let r = learn_at(-1.0, FastLaw::None, 10f64.powi(-k));
        assert!(matches!(r, Err(CompositeError::Adp(InsufficientExcitation { rank: 3, required: 5, .. }))), "1e-{k}: {r:?}");
    }
}

#[test]
fn docs_figures_sweep_csv_is_current() {
    // Three rows of the committed docs/figures/sweep.csv (written by `cargo xtask sweep`, 20 s
    // horizon): the first, a noisy one and the last, recomputed and compared to their printed
    // digits (the CSV prints shortest round-trip floats: the same arithmetic gives the same text).
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/figures/sweep.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let header = reader.headers().unwrap().clone();
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let noisy = rows.iter().position(|r| r[col("noise_rad")].parse::<f64>().unwrap() > 0.0).unwrap();
    for i in [0, noisy, rows.len() - 1] {
        let r = &rows[i];
        let f = |name: &str| r[col(name)].parse::<f64>().unwrap();
        let point = composite::SweepPoint {
            payload_kg: f("payload_kg"),
            ei_scale: f("ei_scale"),
            hub_inertia_scale: f("hub_inertia_scale"),
            noise_rad: f("noise_rad"),
            seed: r[col("seed")].parse().unwrap(),
        };
        let m = composite::sweep_point(&point, 20.0).unwrap();
        for (name, v) in
            [("gain_error", m.gain_error), ("settling_time_s", m.settling_time_s), ("k1", m.k_learned[0]), ("k2", m.k_learned[1])]
        {
            assert_eq!(
                r[col(name)].parse::<f64>().unwrap(),
                v,
                "docs/figures/sweep.csv row {i} ({point:?}): {name}; regenerate with `cargo xtask sweep --out docs/figures`"
            );
        }
    }
}
