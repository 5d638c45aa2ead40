use super::*;

/// ẋ1 = x2, ẋ2 = −x1 + u: harmonic oscillator with known solution.
fn oscillator() -> LinearPlant {
    LinearPlant::new(&[0.0, 1.0, -1.0, 0.0], &[0.0, 1.0], 2, 1).unwrap()
}

/// Exact solution from x0 = [1, 0] with u = 0: [cos t, −sin t].
fn rk4_error(dt: f64) -> f64 {
    let opts = SimOptions { sample_time_s: dt, horizon_s: 2.0, ..Default::default() };
    let traj = simulate(&oscillator(), &mut |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 0.0, &[1.0, 0.0], &opts).unwrap();
    let x = traj.final_state();
    let t = *traj.times.last().unwrap();
    (x[0] - t.cos()).abs().max((x[1] + t.sin()).abs())
}

#[test]
fn rk4_converges_at_fourth_order() {
    // Halving the step must divide the error by 2^4 = 16; the observed order is within 0.1 of 4
    // (asymptotic regime: h = 0.02..0.005 on a unit-frequency problem).
    let e: Vec<f64> = [0.02, 0.01, 0.005].iter().map(|&h| rk4_error(h)).collect();
    for w in e.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((order - 4.0).abs() < 0.1, "observed order {order}, errors {e:?}");
    }
}

#[test]
fn dopri_step_is_fifth_order() {
    // One DP5 step of size h has local error O(h^6): halving h divides it by ~64
    // (observed order within 0.3 of 6 at h = 0.1..0.025).
    let p = oscillator();
    let mut dp = dopri::Dopri::new(2, 0.1);
    let local = |dp: &mut dopri::Dopri, h: f64| {
        dp.step(&p, 0.0, h, &[1.0, 0.0], &[0.0], super::dopri::Tolerance { rtol: 1.0, atol: 1.0 });
        (dp_y(dp)[0] - h.cos()).abs().max((dp_y(dp)[1] + h.sin()).abs())
    };
    let e: Vec<f64> = [0.1, 0.05, 0.025].iter().map(|&h| local(&mut dp, h)).collect();
    for w in e.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((order - 6.0).abs() < 0.3, "observed local order {order}, errors {e:?}");
    }
}

fn dp_y(dp: &dopri::Dopri) -> Vec<f64> {
    dp.y5_copy()
}

#[test]
fn dopri_meets_its_tolerance() {
    // With rtol = atol = 1e-10 over 20 s (~3 periods) the global error is a small multiple of
    // the tolerance; 1e-8 leaves two orders for error accumulation over ~1e3 steps.
    let opts = SimOptions {
        sample_time_s: 0.5,
        horizon_s: 20.0,
        integrator: Integrator::DormandPrince { rtol: 1e-10, atol: 1e-10 },
        ..Default::default()
    };
    let traj = simulate(&oscillator(), &mut |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 0.0, &[1.0, 0.0], &opts).unwrap();
    for k in 0..traj.len() {
        let t = traj.times[k];
        let x = traj.state(k);
        assert!((x[0] - t.cos()).abs() < 1e-8 && (x[1] + t.sin()).abs() < 1e-8, "t = {t}: {x:?}");
    }
}

#[test]
fn zoh_input_is_held_and_integrals_are_exact() {
    // ẋ = u with u held at the sample value t_k: x(t) is the left Riemann sum of t, exact to
    // round-off; ∫x dt carried as an integral state is then exact for the piecewise-linear x.
    let p = LinearPlant::new(&[0.0], &[1.0], 1, 1).unwrap();
    struct IntX;
    impl Integrand for IntX {
        fn n_integrals(&self) -> usize {
            1
        }
        fn eval(&self, _t: f64, x: &[f64], _u: &[f64], out: &mut [f64]) {
            out[0] = x[0];
        }
    }
    let opts = SimOptions { sample_time_s: 0.1, horizon_s: 1.0, ..Default::default() };
    let traj = simulate_with_integrals(&p, &mut |t: f64, _x: &[f64], u: &mut [f64]| u[0] = t, Some(&IntX), &[0.0], &opts).unwrap();
    let h = 0.1;
    // x(1) = Σ_{k=0}^{9} h·(k h) = h² · 45.
    assert!((traj.final_state()[0] - 0.45).abs() < 1e-14);
    // ∫x: exact integral of the piecewise-linear function.
    let mut exact = 0.0;
    for k in 0..10usize {
        let xk = h * h * (k * k.saturating_sub(1)) as f64 / 2.0;
        exact += xk * h + 0.5 * (k as f64 * h) * h * h;
    }
    assert!((traj.integral(traj.len() - 1)[0] - exact).abs() < 1e-14);
}

#[test]
fn divergence_is_an_error_naming_time_and_state() {
    // ẋ = x from 1 exceeds 1e3 at t = ln 1e3 ≈ 6.91 s.
    let p = LinearPlant::new(&[1.0], &[0.0], 1, 1).unwrap();
    let opts = SimOptions { sample_time_s: 0.01, horizon_s: 10.0, divergence_limit: 1e3, ..Default::default() };
    let err = simulate(&p, &mut |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 0.0, &[1.0], &opts).unwrap_err();
    match err {
        ModelError::Diverged { time_s, max_abs_state, state, .. } => {
            assert!((time_s - 1e3f64.ln()).abs() < 0.011, "{time_s}");
            assert!(max_abs_state > 1e3 && state.len() == 1);
        }
        e => panic!("unexpected {e}"),
    }
    let nan = simulate(&p, &mut |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = f64::NAN, &[1.0], &opts).unwrap_err();
    assert!(matches!(nan, ModelError::NonFiniteInput { .. }));
}

#[test]
fn bad_options_are_typed_errors() {
    let p = oscillator();
    let mut c = |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 0.0;
    for (opts, name) in [
        (SimOptions { sample_time_s: 0.0, ..Default::default() }, "sample_time_s"),
        (SimOptions { horizon_s: f64::NAN, ..Default::default() }, "horizon_s"),
        (SimOptions { record_every: 0, ..Default::default() }, "record_every"),
        (SimOptions { integrator: Integrator::Rk4 { substeps: 0 }, ..Default::default() }, "substeps"),
        (SimOptions { integrator: Integrator::DormandPrince { rtol: -1.0, atol: 1.0 }, ..Default::default() }, "rtol"),
    ] {
        match simulate(&p, &mut c, &[0.0, 0.0], &opts) {
            Err(ModelError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
    }
    assert!(matches!(
        simulate(&p, &mut c, &[0.0], &SimOptions::default()),
        Err(ModelError::ShapeMismatch { name: "x0", expected: 2, found: 1 })
    ));
}

/// Issue 27: a run of 1e10 samples that diverges at once must not reserve memory for its whole
/// horizon before the first sample (it aborted on a failed allocation of ~1e11 bytes).
#[test]
fn a_long_run_reserves_only_what_it_records() {
    let plant = LinearPlant::new(&[1e4], &[0.0], 1, 1).expect("a 1 × 1 plant");
    let mut ctrl = |_: f64, _: &[f64], u: &mut [f64]| u[0] = 0.0;
    let opts = SimOptions { sample_time_s: 1e-4, horizon_s: 1e6, record_every: 1, ..Default::default() };
    // ẋ = 1e4 x from x = 1 passes 1e6 within a few samples: diverged, with its time.
    match simulate(&plant, &mut ctrl, &[1.0], &opts) {
        Err(crate::ModelError::Diverged { time_s, .. }) => assert!(time_s < 0.01, "{time_s}"),
        other => panic!("expected a divergence, found {other:?}"),
    }
}
