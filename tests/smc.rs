//! smc: the literal law's defect, sliding-motion spectra, reaching, chattering, errors.

use composite::{CompositeController, FastLaw, SlowLaw};
use flex_model::{ArmModel, ArmParams};
use nalgebra::{DMatrix, DVector};
use smc::chattering::measure;
use smc::{PaperLaw, ReachingLaw, SlidingSurface, SmcError, SuperTwisting, Switching, sliding_motion_eigenvalues};
use sp_decompose::Decomposition;

fn dec(p: f64) -> Decomposition {
    Decomposition::new(&ArmModel::new(&ArmParams::default_arm(p).unwrap()).unwrap()).unwrap()
}

fn paper_surface(d: &Decomposition) -> SlidingSurface {
    let (g, _, _) = PaperLaw::paper_parameters();
    SlidingSurface::new(g, d.fast().A.clone(), DVector::from_column_slice(d.fast().B.as_slice())).unwrap()
}

#[test]
fn literal_law_cancels_the_slow_control() {
    // x^f contains z^s ∝ τ^s, and GA^f x^f returns exactly GB·τ^s: τ^s + τ^f is independent of
    // τ^s. Checked to round-off (1e-12 relative to the torques involved) for every payload.
    for p in [0.0, 0.1, 0.2] {
        let d = dec(p);
        let (g, eta, f) = PaperLaw::paper_parameters();
        let law = PaperLaw::new(paper_surface(&d), eta, &f, Switching::Saturation { width: 1.0 }).unwrap();
        let _ = g;
        let x = [0.2, 1e-3, -1e-4, 0.0, 0.02, -0.01];
        let totals: Vec<f64> =
            [-3.0, -0.5, 0.0, 1.0, 4.0].iter().map(|&ts| ts + law.control(&d.fast_state(&x, ts).unwrap()).unwrap()).collect();
        for t in &totals {
            assert!((t - totals[0]).abs() < 1e-12 * 4.0, "payload {p}: {totals:?}");
        }
    }
    // The corrected law keeps τ^s: on the slow manifold (q = εz^s(τ^s), q̇ = 0, so x^f = 0 and
    // s = 0) τ^f vanishes and τ^s + τ^f moves one-for-one with τ^s, for three slow gains (three
    // τ^s at the same θ); the literal law at the same states returns one total whatever τ^s.
    let d = dec(0.1);
    let eps = d.epsilon();
    let mut off_totals = vec![];
    for k in [[1.0, 2.0], [3.0, 0.5], [10.0, 1.0]] {
        let ts_expected = -k[0] * (0.7 - 1.0);
        let zs = d.quasi_steady_z(ts_expected, 0.0).unwrap();
        let x = [0.7, eps * zs[0], eps * zs[1], 0.0, 0.0, 0.0];
        let mut c = CompositeController::new(d.clone(), SlowLaw::Gain(k), FastLaw::DEFAULT, 1.0, None).unwrap();
        let (ts, tf) = c.split(0.0, &x).unwrap();
        // ts: one product and a sign (exact to 1 ulp); tf: x^f = q/ε − z^s is rounding-sized
        // (≤ 1e-16·|z^s|), times the law's gain k/(ΦGB) (≤ 1e3 here): 1e-12·|τ^s| bounds it.
        assert!((ts - ts_expected).abs() <= 1e-15 * ts_expected.abs() && tf.abs() <= 1e-12 * ts.abs(), "{k:?}: {ts} {tf}");
        // Off the manifold (the state of the first check) the corrected law does not cancel
        // τ^s: the totals of the three gains differ.
        let off = [0.7, 1e-3, -1e-4, 0.0, 0.02, -0.01];
        let (os, of) = c.split(0.0, &off).unwrap();
        off_totals.push((os, os + of));
    }
    // Totals that move with τ^s: at least 10 % of its changes (0.3 → 0.9 → 3 N m).
    for w in off_totals.windows(2) {
        assert!((w[1].1 - w[0].1).abs() > 0.1 * (w[1].0 - w[0].0).abs(), "{off_totals:?}");
    }
    // A state of the wrong length is the decomposition's error, not a panic or a NaN torque.
    let mut c = CompositeController::new(d, SlowLaw::Gain([1.0, 2.0]), FastLaw::DEFAULT, 1.0, None).unwrap();
    assert!(matches!(c.split(0.0, &[0.0; 5]), Err(composite::CompositeError::Decompose(_))));
    assert!(matches!(c.split(0.0, &[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]), Err(composite::CompositeError::Decompose(_))));
}

#[test]
fn paper_surface_has_zero_sliding_eigenvalues_and_the_default_loop_is_hurwitz() {
    let d = dec(0.1);
    let s = paper_surface(&d);
    let ev = sliding_motion_eigenvalues(&s);
    // Velocity-only G: besides the s-direction the positions are free: a double zero
    // eigenvalue (a Jordan block, which an eigensolver returns as ±√ε_mach·‖A‖ ≈ ±1e-8, hence
    // the 1e-6 tolerance), and no eigenvalue strictly in the left half-plane.
    let zeros = ev.iter().filter(|(re, im)| re.abs() < 1e-6 && im.abs() < 1e-6).count();
    assert!(zeros >= 2, "{ev:?}");
    assert!(ev.iter().all(|(re, _)| *re > -1e-6), "{ev:?}");
    // The corrected default inside its boundary layer: u = −(k/(ΦGB))s,
    // closed fast loop A − B(k/(ΦGB))G.
    let (g, eta, f) = PaperLaw::paper_parameters();
    let k = eta + g.dot(&f);
    let FastLaw::Reaching { bandwidth_hz } = FastLaw::DEFAULT else { panic!("the default fast law is the reaching law") };
    let width = ReachingLaw::width_for_bandwidth(k, 2.0 * std::f64::consts::PI * bandwidth_hz * d.epsilon().sqrt()).unwrap();
    let b = DVector::from_column_slice(d.fast().B.as_slice());
    let acl = &d.fast().A - &b * g.transpose() * (k / (width * s.gb()));
    let max = acl.complex_eigenvalues().iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
    assert!(max < 0.0, "closed fast loop not Hurwitz: {max}");
}

/// Simulates dx/dξ = Ax + B(u + d(ξ)) with ZOH u at step h, returning the s history and u.
fn run_fast(mut law: impl FnMut(&DVector<f64>) -> f64, s: &SlidingSurface, h: f64, steps: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = DVector::from_vec(vec![0.5, -0.2, 1.0, 0.5]);
    let (mut ss, mut us) = (vec![], vec![]);
    for k in 0..steps {
        let u = law(&x);
        let dist = 0.3 * (3.0 * k as f64 * h).sin();
        for _ in 0..10 {
            let dx = s.A() * &x + s.B() * (u + dist);
            x += dx * (h / 10.0);
        }
        ss.push(s.s(&x).unwrap());
        us.push(u);
    }
    (ss, us)
}

#[test]
fn reaching_boundary_layer_and_super_twisting() {
    let d = dec(0.0);
    let s = paper_surface(&d);
    let (_, eta, f) = PaperLaw::paper_parameters();
    // Sign law: s·ṡ ≤ −η|s| off the surface, checked on the continuous model with a matched
    // disturbance |GB·d| below G·F (the law's reaching margin).
    let law = PaperLaw::new(s.clone(), eta, &f, Switching::Sign).unwrap();
    let x = DVector::from_vec(vec![0.1, 0.2, 0.7, -0.1]);
    let u = law.control(&x).unwrap();
    for dist in [-0.3, 0.0, 0.3] {
        let sdot = s.G().dot(&(s.A() * &x + s.B() * (u + dist)));
        let sx = s.s(&x).unwrap();
        assert!(sx * sdot <= -eta * sx.abs(), "reaching condition violated");
    }
    let h = 1e-3;
    // Saturation: |s| enters the layer Φ and stays.
    let width = 0.05;
    let sat = PaperLaw::new(s.clone(), eta, &f, Switching::Saturation { width }).unwrap();
    let (ss, u_sat) = run_fast(|x| sat.control(x).unwrap(), &s, h, 20000);
    let entry = ss.iter().position(|v| v.abs() <= width).expect("never entered the boundary layer");
    assert!(ss[entry..].iter().all(|v| v.abs() <= width * 1.01), "left the boundary layer");
    let sgn = PaperLaw::new(s.clone(), eta, &f, Switching::Sign).unwrap();
    let (_, u_sgn) = run_fast(|x| sgn.control(x).unwrap(), &s, h, 20000);
    // Super-twisting (continuous control) drives s to a small neighbourhood of 0.
    let mut st = SuperTwisting::new(s.clone(), 4.0, 2.0, 0.9).unwrap();
    let (ss_st, u_st) = run_fast(|x| st.control(x, h).unwrap(), &s, h, 20000);
    assert!(ss_st[15000..].iter().all(|v| v.abs() < 0.05), "super-twisting did not converge");
    let tv = |u: &[f64]| measure(u, h, 10.0).unwrap().total_variation;
    let (a, b, c) = (tv(&u_sgn), tv(&u_sat), tv(&u_st));
    eprintln!("CHATTER TV sgn {a:e} sat {b:e} st {c:e}");
    assert!(a > 100.0 * b && a > 100.0 * c, "sgn {a} sat {b} st {c}");
}

#[test]
fn bad_designs_are_typed_errors() {
    let a = DMatrix::<f64>::identity(2, 2);
    let b = DVector::from_vec(vec![1.0, 0.0]);
    assert!(matches!(
        SlidingSurface::new(DVector::from_vec(vec![0.0, 1.0]), a.clone(), b.clone()),
        Err(SmcError::NoControlAuthority { .. })
    ));
    assert!(matches!(SlidingSurface::new(DVector::from_vec(vec![1.0]), a.clone(), b.clone()), Err(SmcError::Shape { name: "G", .. })));
    assert!(matches!(
        SlidingSurface::new(DVector::from_vec(vec![f64::NAN, 1.0]), a.clone(), b.clone()),
        Err(SmcError::InvalidParameter { .. })
    ));
    let s = SlidingSurface::new(DVector::from_vec(vec![1.0, 1.0]), a, b).unwrap();
    let f = DVector::zeros(2);
    assert!(matches!(PaperLaw::new(s.clone(), 0.0, &f, Switching::Sign), Err(SmcError::InvalidParameter { name: "eta", .. })));
    assert!(matches!(
        PaperLaw::new(s.clone(), 0.5, &f, Switching::Saturation { width: 0.0 }),
        Err(SmcError::InvalidParameter { name: "width", .. })
    ));
    assert!(matches!(PaperLaw::new(s.clone(), 0.5, &DVector::zeros(3), Switching::Sign), Err(SmcError::Shape { name: "F", .. })));
    assert!(matches!(ReachingLaw::new(s.clone(), f64::NAN, Switching::Sign), Err(SmcError::InvalidParameter { .. })));
    assert!(matches!(SuperTwisting::new(s.clone(), 0.1, 0.5, 1.0), Err(SmcError::SuperTwistingGains { .. })));
    // The laws at a state of the wrong size or with a non-finite entry, and a bad step.
    let (short, nan) = (DVector::zeros(3), DVector::from_vec(vec![f64::NAN, 0.0]));
    assert!(matches!(s.s(&short), Err(SmcError::Shape { expected: 2, found: 3, .. })));
    assert!(matches!(s.ga_x(&nan), Err(SmcError::InvalidParameter { .. })));
    let paper = PaperLaw::new(s.clone(), 0.5, &f, Switching::Sign).unwrap();
    assert!(matches!(paper.control(&short), Err(SmcError::Shape { .. })));
    assert!(matches!(ReachingLaw::new(s.clone(), 1.0, Switching::Sign).unwrap().control(&nan), Err(SmcError::InvalidParameter { .. })));
    let mut st = SuperTwisting::new(s, 4.0, 2.0, 0.9).unwrap();
    assert!(matches!(st.control(&short, 1e-3), Err(SmcError::Shape { .. })));
    for dt in [-1e-3, f64::NAN, f64::INFINITY] {
        assert!(matches!(st.control(&DVector::zeros(2), dt), Err(SmcError::InvalidParameter { name: "dt", .. })));
    }
    assert!(matches!(measure(&[1.0, f64::NAN], 1e-3, 1.0), Err(SmcError::InvalidParameter { .. })));
}
