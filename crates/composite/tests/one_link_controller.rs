//! The one-link composite controller's laws at given states, against their formulas written
//! out from the paper and DESIGN.md §6 (G = [0, 0, ½, 1], η = ½, F = [0, 0, 50, 50]; the
//! reaching bandwidth in the fast time ξ = t/√ε) and, for the LQ law, the Kleinman fixed point
//! of the gain the controller applies (a Lyapunov solve by dense LU).
#![allow(non_snake_case, missing_docs)]

use composite::{CompositeController, FastLaw, FuzzyPd, SlowLaw};
use flex_model::sim::Controller;
use flex_model::{ArmConfig, ArmModel, ArmParams};
use nalgebra::{DMatrix, DVector};
use sp_decompose::Decomposition;

mod common;
use common::lyapunov;

fn decomposition(n_modes: usize) -> Decomposition {
    let arm = ArmConfig { n_modes, ..ArmConfig::default() };
    Decomposition::new(&ArmModel::new(&ArmParams::new(arm).unwrap()).unwrap()).unwrap()
}

/// The paper's G (N = 2), or its extension to N modes: 0 on positions, ½ on the first velocity,
/// 1 on the others; and k = η + G·F with F = 50 on every velocity.
fn paper_g(n: usize) -> (DVector<f64>, f64) {
    let g = DVector::from_fn(2 * n, |i, _| {
        if i < n {
            0.0
        } else if i == n {
            0.5
        } else {
            1.0
        }
    });
    let k = 0.5 + g.iter().skip(n).map(|v| 50.0 * v).sum::<f64>();
    (g, k)
}

/// A state near the setpoint `sp` whose modes are scaled by `scale`.
fn state(n: usize, sp: f64, scale: f64) -> Vec<f64> {
    let mut x = vec![0.0; 2 + 2 * n];
    x[0] = sp + 0.02;
    x[1 + n] = -0.05;
    for j in 0..n {
        x[1 + j] = scale * 1e-4 * (1.0 + j as f64);
        x[2 + n + j] = scale * 3e-3 * if j % 2 == 0 { 1.0 } else { -0.7 };
    }
    x
}

#[test]
fn the_slow_law_is_minus_k_times_the_slow_state() {
    let dec = decomposition(2);
    let k = [1.3, 2.1];
    let mut c = CompositeController::new(dec.clone(), SlowLaw::Gain(k), FastLaw::None, 0.4, None).unwrap();
    let x = state(2, 0.4, 1.0);
    let [e1, e2] = dec.slow_state(&x, 0.4, 0.0).unwrap();
    let sp = c.evaluate(0.0, &x).unwrap();
    assert_eq!(sp.slow, -k[0] * e1 - k[1] * e2);
    assert_eq!((sp.fast, sp.s), (0.0, 0.0));
    assert_eq!(c.split(0.0, &x).unwrap(), (sp.slow, 0.0));
    // The slow state measures ψ − θ_d: a new setpoint moves it by the difference.
    c.set_setpoint(0.1).unwrap();
    let moved = c.evaluate(0.0, &x).unwrap();
    assert!((moved.slow - (sp.slow - k[0] * 0.3)).abs() < 1e-12, "{moved:?}");
    // A fuzzy slow law is its rule base's output.
    let f = FuzzyPd::default();
    c.set_slow(SlowLaw::Fuzzy(f)).unwrap();
    let [e1, e2] = dec.slow_state(&x, 0.1, 0.0).unwrap();
    assert_eq!(c.evaluate(0.0, &x).unwrap().slow, f.control(e1, e2));
    assert_eq!(c.slow(), SlowLaw::Fuzzy(f));
    // Refused changes keep the law and the setpoint in force.
    assert!(c.set_slow(SlowLaw::Gain([f64::NAN, 1.0])).is_err());
    assert!(c.set_setpoint(f64::INFINITY).is_err());
    assert_eq!(c.slow(), SlowLaw::Fuzzy(f));
    assert_eq!(c.evaluate(0.0, &x).unwrap().slow, f.control(e1, e2));
}

#[test]
fn the_reaching_laws_are_the_switching_gain_over_gb_with_the_bandwidths_layer() {
    for n in [2, 3] {
        let dec = decomposition(n);
        let b = DVector::from_column_slice(dec.fast().B.as_slice());
        let (g, k) = paper_g(n);
        let gb = g.dot(&b);
        let eps = dec.epsilon();
        for bw in [0.5, 1.0, 3.0] {
            // Φ = k/ω_r with ω_r = 2π·bw in the fast time ξ = t/√ε.
            let width = k / (2.0 * std::f64::consts::PI * bw * eps.sqrt());
            for (law, sw) in
                [(FastLaw::Reaching { bandwidth_hz: bw }, 0), (FastLaw::ReachingTanh { bandwidth_hz: bw }, 1), (FastLaw::ReachingSign, 2)]
            {
                let mut c = CompositeController::new(dec.clone(), SlowLaw::Gain([2.0, 3.0]), law, 0.0, None).unwrap();
                let expected_width = if sw == 2 { 0.0 } else { width };
                let got = c.boundary_layer_width().unwrap();
                assert!((got - expected_width).abs() <= 1e-12 * width, "{law:?}: Φ = {got} against {expected_width}");
                // Small modes (inside the layer) and large ones (outside it).
                for scale in [1e-3, 1.0, 1e5] {
                    let x = state(n, 0.0, scale);
                    let sp = c.evaluate(0.0, &x).unwrap();
                    let xf = dec.fast_state(&x, sp.slow).unwrap();
                    let s = g.dot(&xf);
                    assert!((sp.s - s).abs() <= 1e-12 * s.abs(), "s = {} against {s}", sp.s);
                    let sw_value = match sw {
                        0 => (s / width).clamp(-1.0, 1.0),
                        1 => (s / width).tanh(),
                        _ => s.signum(),
                    };
                    let want = -k * sw_value / gb;
                    assert!(
                        (sp.fast - want).abs() <= 1e-12 * want.abs(),
                        "{n} modes, {law:?}, scale {scale}: τ^f = {} against {want}",
                        sp.fast
                    );
                }
            }
        }
    }
    // The states above reach both regimes: inside the layer at 1e-3, saturated at 1e5 (Φ ≈ k/(2π·1 Hz·√ε) is large in the units of s).
    let dec = decomposition(2);
    let mut c = CompositeController::new(dec.clone(), SlowLaw::Gain([2.0, 3.0]), FastLaw::DEFAULT, 0.0, None).unwrap();
    let w = c.boundary_layer_width().unwrap();
    assert!(c.evaluate(0.0, &state(2, 0.0, 1e-3)).unwrap().s.abs() < w);
    assert!(c.evaluate(0.0, &state(2, 0.0, 1e5)).unwrap().s.abs() > w);
}

#[test]
fn the_paper_literal_law_adds_the_gax_term() {
    // Eq. (32): τ^f = −(GB)⁻¹(GA x^f + (η + G·F) sw(s)).
    let dec = decomposition(2);
    let f = dec.fast();
    let b = DVector::from_column_slice(f.B.as_slice());
    let (g, k) = paper_g(2);
    let gb = g.dot(&b);
    let ga = f.A.transpose() * &g;
    for sw in [smc::Switching::Sign, smc::Switching::Saturation { width: 0.3 }] {
        let mut c = CompositeController::new(dec.clone(), SlowLaw::Gain([2.0, 3.0]), FastLaw::PaperLiteral(sw), 0.0, None).unwrap();
        assert_eq!(c.boundary_layer_width(), None);
        for scale in [1e-3, 1.0] {
            let x = state(2, 0.0, scale);
            let sp = c.evaluate(0.0, &x).unwrap();
            let xf = dec.fast_state(&x, sp.slow).unwrap();
            let want = -(ga.dot(&xf) + k * sw.apply(g.dot(&xf))) / gb;
            assert!((sp.fast - want).abs() <= 1e-12 * want.abs(), "{sw:?}: {} against {want}", sp.fast);
        }
    }
}

#[test]
fn super_twisting_integrates_its_state_in_fast_time() {
    let dec = decomposition(2);
    let b = DVector::from_column_slice(dec.fast().B.as_slice());
    let (g, _) = paper_g(2);
    let gb = g.dot(&b);
    let (k1, k2) = (0.03, 5e-4);
    let mut c = CompositeController::new(dec.clone(), SlowLaw::Gain([2.0, 3.0]), FastLaw::SuperTwisting { k1, k2 }, 0.0, None).unwrap();
    assert_eq!(c.boundary_layer_width(), None);
    let x = state(2, 0.0, 1.0);
    let xi = |dt: f64| dt / dec.epsilon().sqrt();
    // u_j = (−k1|s|^½ sgn s + v_j)/GB with v advanced after each evaluation by −k2 sgn(s)·Δξ of
    // the sample that ended at it: v = 0 at the first two calls, then −k2 sgn(s)Δξ(0.01 s).
    let mut v = 0.0;
    for (j, t) in [0.0, 0.01, 0.02, 0.05].into_iter().enumerate() {
        let sp = c.evaluate(t, &x).unwrap();
        let s = sp.s;
        let want = (-k1 * s.abs().sqrt() * s.signum() + v) / gb;
        assert!((sp.fast - want).abs() <= 1e-12 * want.abs(), "call {j} at {t}: {} against {want}", sp.fast);
        let dt = if j == 0 { 0.0 } else { t - [0.0, 0.0, 0.01, 0.02][j] };
        v -= k2 * s.signum() * xi(dt);
    }
    assert!(v.abs() > 0.0);
}

/// The gain the controller applies, τ^f = −K x^f, read from 2N states with independent fast parts.
fn applied_gain(c: &mut CompositeController, dec: &Decomposition, n: usize) -> DVector<f64> {
    let mut rows = DMatrix::zeros(2 * n, 2 * n);
    let mut tau = DVector::zeros(2 * n);
    for r in 0..2 * n {
        let mut x = vec![0.0; 2 + 2 * n];
        // At θ = θ_d, θ̇ = 0 and one modal coordinate set, τ^s = −Kx^s comes from ψ only.
        if r < n {
            x[1 + r] = 1e-3;
        } else {
            x[2 + n + (r - n)] = 1e-2;
        }
        let sp = c.evaluate(0.0, &x).unwrap();
        let xf = dec.fast_state(&x, sp.slow).unwrap();
        rows.row_mut(r).copy_from(&xf.transpose());
        tau[r] = -sp.fast;
    }
    rows.lu().solve(&tau).unwrap()
}

#[test]
fn the_lq_fast_law_applies_the_lqr_gain_of_the_fast_subsystem() {
    for (n, r) in [(2, 1.0), (2, 0.2), (3, 0.5)] {
        let dec = decomposition(n);
        let f = dec.fast();
        let mut c = CompositeController::new(dec.clone(), SlowLaw::Gain([2.0, 3.0]), FastLaw::Lq { r }, 0.0, None).unwrap();
        let k = applied_gain(&mut c, &dec, n);
        // K = R⁻¹BᵀP with P of (A − BK)ᵀP + P(A − BK) + I + KᵀRK = 0.
        let km = DMatrix::from_row_slice(1, 2 * n, k.as_slice());
        let w = DMatrix::identity(2 * n, 2 * n) + km.transpose() * &km * r;
        let p = lyapunov(&(&f.A - &f.B * &km), &w);
        let again = f.B.transpose() * &p / r;
        // A 4×4 or 6×6 dense solve on O(1e2)-scaled data, and the gain read back from 2N
        // evaluations: measured ≤ 1e-12.
        let err = (&again - &km).norm() / km.norm();
        assert!(err < 1e-8, "N = {n}, r = {r}: {err:e}\n{km}{again}");
        // The LQ law reports the combination it feeds back: s = K x^f = −τ^f.
        let sp = c.evaluate(0.0, &state(n, 0.0, 1.0)).unwrap();
        assert_eq!(sp.s, -sp.fast);
    }
}

#[test]
fn the_lq_surface_is_the_lq_gain_scaled_to_the_papers_gb() {
    let n = 2;
    let dec = decomposition(n);
    let b = DVector::from_column_slice(dec.fast().B.as_slice());
    let (g, _) = paper_g(n);
    let mut lq = CompositeController::new(dec.clone(), SlowLaw::Gain([2.0, 3.0]), FastLaw::Lq { r: 1.0 }, 0.0, None).unwrap();
    let kf = applied_gain(&mut lq, &dec, n);
    let mut c =
        CompositeController::new(dec.clone(), SlowLaw::Gain([2.0, 3.0]), FastLaw::LqSurface { bandwidth_hz: 1.0 }, 0.0, None).unwrap();
    let scale = g.dot(&b) / kf.dot(&b);
    for sc in [1e-3, 1.0] {
        let x = state(n, 0.0, sc);
        let sp = c.evaluate(0.0, &x).unwrap();
        let xf = dec.fast_state(&x, sp.slow).unwrap();
        let want = scale * kf.dot(&xf);
        // K_f read back by a 4×4 solve: 1e-10 relative.
        assert!((sp.s - want).abs() <= 1e-9 * want.abs(), "s = {} against {want}", sp.s);
    }
}

#[test]
fn bad_inputs_to_the_controller_are_typed_errors() {
    let dec = decomposition(2);
    let gain = SlowLaw::Gain([2.0, 3.0]);
    assert!(CompositeController::new(dec.clone(), gain, FastLaw::None, f64::NAN, None).is_err());
    assert!(CompositeController::new(dec.clone(), SlowLaw::Gain([1.0, f64::INFINITY]), FastLaw::None, 0.0, None).is_err());
    let bad_fuzzy = FuzzyPd { error_range_rad: -1.0, ..FuzzyPd::default() };
    assert!(CompositeController::new(dec.clone(), SlowLaw::Fuzzy(bad_fuzzy), FastLaw::None, 0.0, None).is_err());
    let two = adp::radp::SumOfSines::seeded(2, 3, 0.1, 0.5, 2.0, 1);
    let e = CompositeController::new(dec.clone(), gain, FastLaw::None, 0.0, Some(two)).unwrap_err().to_string();
    assert!(e.contains("exploration channels"), "{e}");
    for law in [FastLaw::Lq { r: 0.0 }, FastLaw::Reaching { bandwidth_hz: 0.0 }, FastLaw::SuperTwisting { k1: -1.0, k2: 1.0 }] {
        assert!(CompositeController::new(dec.clone(), gain, law, 0.0, None).is_err(), "{law:?}");
    }
    let mut c = CompositeController::new(dec.clone(), gain, FastLaw::DEFAULT, 0.0, None).unwrap();
    let x = state(2, 0.0, 1.0);
    let good = c.evaluate(0.0, &x).unwrap();
    assert!(c.evaluate(f64::NAN, &x).unwrap_err().to_string().contains("t"));
    assert!(c.evaluate(0.0, &x[..5]).is_err());
    // A state that overflows the slow law's product.
    let mut huge = x.clone();
    huge[3] = 1e308;
    assert!(c.evaluate(0.0, &huge).unwrap_err().to_string().contains("torque"));
    // Nothing is kept from a failed evaluation.
    assert_eq!(c.last_split(), good);
    // Through the simulator's interface: NaN torque and the first failure kept.
    let mut u = [0.0; 2];
    c.control(0.0, &x, &mut u);
    assert!(u.iter().all(|v| v.is_nan()));
    let mut u1 = [0.0];
    c.control(0.0, &huge, &mut u1);
    assert!(u1[0].is_nan());
    assert!(c.take_failure().unwrap().to_string().contains("u (length)"));
    assert!(c.take_failure().is_none());
    c.control(0.0, &x, &mut u1);
    assert_eq!(u1[0], good.slow + good.fast);
    // The exploration adds to τ^s: the signal's value at t.
    let one = adp::radp::SumOfSines::seeded(1, 3, 0.1, 0.5, 2.0, 1);
    let mut with = CompositeController::new(dec.clone(), gain, FastLaw::None, 0.0, Some(one.clone())).unwrap();
    let mut without = CompositeController::new(dec, gain, FastLaw::None, 0.0, None).unwrap();
    let mut e = [0.0];
    adp::radp::SinesTracker::new(one).unwrap().eval(0.7, &mut e).unwrap();
    let d = with.evaluate(0.7, &x).unwrap().slow - without.evaluate(0.7, &x).unwrap().slow;
    assert!((d - e[0]).abs() < 1e-15 && e[0] != 0.0, "{d} against {}", e[0]);
}
