#![allow(non_snake_case, missing_docs)]

//! The Riccati family (DESIGN.md §19): the DARE against closed forms and a published example,
//! Hewer's iteration against the DARE, the generalised forms (E, S) against their own equations,
//! and the condition estimates against the exact values from Kronecker products.

use adp::{AdpError, CareOptions, DareOptions, KleinmanOptions, care_general, dare, dare_with, hewer};
use faer::Mat;
use nalgebra::DMatrix;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

fn m(rows: usize, cols: usize, v: &[f64]) -> Mat<f64> {
    Mat::from_fn(rows, cols, |i, j| v[i * cols + j])
}

fn random(rng: &mut SmallRng, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0))
}

fn rel(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    (a - b).norm_l2() / b.norm_l2().max(f64::MIN_POSITIVE)
}

#[test]
fn scalar_dares_equal_their_closed_form() {
    // x = a²x − a²b²x²/(r + b²x) + q ⇔ b²x² + (r(1 − a²) − qb²)x − qr = 0, the positive root.
    // Stable, unstable and nearly marginal a; 1e-14 relative (a 1 × 1 problem: round-off).
    for (a, b, q, r) in [(0.5, 1.0, 1.0, 1.0), (2.0, 1.0, 1.0, 1.0), (1.0, 0.5, 2.0, 3.0), (-3.0, 2.0, 0.1, 0.01), (0.999, 1.0, 1e-3, 1.0)]
    {
        let p: f64 = r * (1.0 - a * a) - q * b * b;
        let x = (-p + (p * p + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
        let s = dare(m(1, 1, &[a]).as_ref(), m(1, 1, &[b]).as_ref(), m(1, 1, &[q]).as_ref(), m(1, 1, &[r]).as_ref()).unwrap();
        assert!((s.X[(0, 0)] - x).abs() < 1e-14 * x, "{a} {b} {q} {r}: {} vs {x}", s.X[(0, 0)]);
        let k = a * b * x / (r + b * b * x);
        assert!((s.K[(0, 0)] - k).abs() < 1e-13 * k.abs().max(1.0));
        assert!(s.closed_loop_spectral_radius < 1.0 && (s.closed_loop_spectral_radius - (a - b * k).abs()).abs() < 1e-14);
        assert!(s.forward_error < 1e-12, "{}", s.forward_error);
        // rcond of a scalar DARE: κ from its closed-form derivatives (the Kronecker test below
        // covers n > 1); here only that it is a number in (0, 1].
        assert!(s.rcond > 0.0 && s.rcond <= 1.0, "{}", s.rcond);
    }
}

#[test]
fn darex_1_1_van_dooren_has_its_published_solution() {
    // DAREX example 1 (Benner, Laub & Mehrmann 1995, from Van Dooren 1981): A = [[4, 3],
    // [−4.5, −3.5]], B = [1; −1], R = 1, Q = [[9, 6], [6, 4]]; X = (1 + √5)/2 · [[9, 6], [6, 4]].
    let A = m(2, 2, &[4.0, 3.0, -4.5, -3.5]);
    let B = m(2, 1, &[1.0, -1.0]);
    let Q = m(2, 2, &[9.0, 6.0, 6.0, 4.0]);
    let R = m(1, 1, &[1.0]);
    let s = dare(A.as_ref(), B.as_ref(), Q.as_ref(), R.as_ref()).unwrap();
    let want = &Q * faer::Scale((1.0 + 5f64.sqrt()) / 2.0);
    // Q is rank one and the pencil has an eigenvalue pair far from the circle: the solution is
    // well conditioned; 1e-13 relative.
    assert!(rel(&s.X, &want) < 1e-13, "{:?}", s.X);
    assert!(s.normalised_residual < 1e-15, "{}", s.normalised_residual);
}

#[test]
fn hewer_iterates_converge_to_the_dare_solution_monotonically() {
    let mut rng = SmallRng::seed_from_u64(19);
    for n in [2usize, 4, 6] {
        let A = random(&mut rng, n, n) * faer::Scale(1.2);
        let B = random(&mut rng, n, 2);
        let C = random(&mut rng, 1, n);
        let Q = C.transpose() * &C + Mat::<f64>::identity(n, n) * faer::Scale(1e-2);
        let R = Mat::<f64>::identity(2, 2);
        let s = dare(A.as_ref(), B.as_ref(), Q.as_ref(), R.as_ref()).unwrap();
        // A Schur-stabilising K0: the DARE gain of a heavily weighted problem.
        let k0 = dare(A.as_ref(), B.as_ref(), (&Q * faer::Scale(100.0)).as_ref(), R.as_ref()).unwrap().K;
        let h = hewer(A.as_ref(), B.as_ref(), Q.as_ref(), R.as_ref(), k0.as_ref(), &KleinmanOptions::default()).unwrap();
        // Hewer 1971: P_k ⪰ P_{k+1} ⪰ X; the limit is X (1e-10: the stopping tolerance on ‖ΔP‖).
        for w in h.values.windows(2) {
            let d = &w[0] - &w[1];
            let ev = d.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
            assert!(ev.iter().all(|v| *v > -1e-9 * w[0].norm_l2()), "n {n}: not monotone {ev:?}");
        }
        assert!(rel(h.P(), &s.X) < 1e-9, "n {n}: {}", rel(h.P(), &s.X));
        assert!(rel(h.K(), &s.K) < 1e-8, "n {n}");
    }
    // A K0 that does not stabilise is refused.
    let r = hewer(
        m(1, 1, &[2.0]).as_ref(),
        m(1, 1, &[1.0]).as_ref(),
        m(1, 1, &[1.0]).as_ref(),
        m(1, 1, &[1.0]).as_ref(),
        m(1, 1, &[0.5]).as_ref(),
        &KleinmanOptions::default(),
    );
    assert!(matches!(r, Err(AdpError::NotSchurStable { name: "K0", .. })), "{r:?}");
}

/// The generalised DARE's residual, computed here from its definition.
fn dare_residual(A: &Mat<f64>, B: &Mat<f64>, Q: &Mat<f64>, R: &Mat<f64>, E: &Mat<f64>, S: &Mat<f64>, X: &Mat<f64>) -> f64 {
    let g = R + B.transpose() * X * B;
    let l = A.transpose() * X * B + S;
    let gi = DMatrix::from_fn(g.nrows(), g.ncols(), |i, j| g[(i, j)]).try_inverse().unwrap();
    let gi = Mat::from_fn(g.nrows(), g.ncols(), |i, j| gi[(i, j)]);
    let res = A.transpose() * X * A - E.transpose() * X * E - &l * gi * l.transpose() + Q;
    res.norm_l2() / (A.transpose() * X * A).norm_l2()
}

#[test]
fn generalised_dares_and_cares_satisfy_their_equations() {
    let mut rng = SmallRng::seed_from_u64(30);
    for n in [2usize, 3, 5, 8] {
        let mcols = 1 + n % 3;
        let A = random(&mut rng, n, n);
        let B = random(&mut rng, n, mcols);
        let E = Mat::<f64>::identity(n, n) + random(&mut rng, n, n) * faer::Scale(0.2);
        // Q ⪰ 0 of rank n − 1 (semidefinite), S small enough that [Q S; Sᵀ R] ⪰ 0.
        let C = random(&mut rng, n - 1, n);
        let Q = C.transpose() * &C + Mat::<f64>::identity(n, n) * faer::Scale(1e-3);
        let R = Mat::<f64>::identity(mcols, mcols) * faer::Scale(2.0);
        let S = random(&mut rng, n, mcols) * faer::Scale(0.01);
        let s =
            dare_with(A.as_ref(), B.as_ref(), Q.as_ref(), R.as_ref(), Some(E.as_ref()), Some(S.as_ref()), &DareOptions::default()).unwrap();
        // Backward stable: measured 2.4e-16 … 4.9e-16 (n = 2 … 8); 1e-14 is 20× the largest.
        let res = dare_residual(&A, &B, &Q, &R, &E, &S, &s.X);
        assert!(res < 1e-14, "DARE n {n}: residual {res:e}");
        // The closed loop: every generalised eigenvalue of (A − BK, E) inside the unit circle,
        // computed here by nalgebra on E⁻¹(A − BK).
        let acl = &A - &B * &s.K;
        let ed = DMatrix::from_fn(n, n, |i, j| E[(i, j)]);
        let ad = DMatrix::from_fn(n, n, |i, j| acl[(i, j)]);
        let ev = (ed.clone().try_inverse().unwrap() * ad).complex_eigenvalues();
        assert!(ev.iter().all(|z| z.norm() < 1.0), "DARE n {n}: {ev:?}");
        // The generalised CARE: AᵀXE + EᵀXA − (EᵀXB + S)R⁻¹(BᵀXE + Sᵀ) + Q = 0, closed loop Hurwitz.
        let c = care_general(A.as_ref(), B.as_ref(), Q.as_ref(), R.as_ref(), Some(E.as_ref()), Some(S.as_ref()), &CareOptions::default())
            .unwrap();
        let l = E.transpose() * &c.X * &B + &S;
        let rinv = Mat::<f64>::identity(mcols, mcols) * faer::Scale(0.5);
        let res = A.transpose() * &c.X * &E + E.transpose() * &c.X * &A - &l * &rinv * l.transpose() + &Q;
        let r = res.norm_l2() / (A.transpose() * &c.X * &E).norm_l2();
        // Measured 2.6e-15 … 1.3e-14; 1e-13 is 8× the largest.
        assert!(r < 1e-13, "CARE n {n}: residual {r:e}");
        let acl = &A - &B * &c.K;
        let ad = DMatrix::from_fn(n, n, |i, j| acl[(i, j)]);
        let ev = (ed.clone().try_inverse().unwrap() * ad).complex_eigenvalues();
        assert!(ev.iter().all(|z| z.re < 0.0), "CARE n {n}: {ev:?}");
    }
}

#[test]
fn riccati_refusals_are_typed() {
    let one = m(1, 1, &[1.0]);
    // No stabilising solution: an uncontrollable unstable mode.
    let r = dare(m(2, 2, &[2.0, 0.0, 0.0, 0.5]).as_ref(), m(2, 1, &[0.0, 1.0]).as_ref(), Mat::<f64>::identity(2, 2).as_ref(), one.as_ref());
    assert!(r.is_err(), "{r:?}");
    // A singular descriptor.
    let e = Mat::<f64>::zeros(1, 1);
    let r = dare_with(one.as_ref(), one.as_ref(), one.as_ref(), one.as_ref(), Some(e.as_ref()), None, &DareOptions::default());
    assert!(matches!(r, Err(AdpError::Singular { .. })), "{r:?}");
    // Shapes, R not definite, a non-finite entry.
    assert!(matches!(
        dare(one.as_ref(), m(2, 1, &[1.0, 1.0]).as_ref(), one.as_ref(), one.as_ref()),
        Err(AdpError::Shape { name: "B", .. })
    ));
    assert!(matches!(dare(one.as_ref(), one.as_ref(), one.as_ref(), m(1, 1, &[-1.0]).as_ref()), Err(AdpError::NotDefinite { .. })));
    assert!(matches!(
        dare(m(1, 1, &[f64::NAN]).as_ref(), one.as_ref(), one.as_ref(), one.as_ref()),
        Err(AdpError::NonFinite { name: "A", .. })
    ));
    let s = m(2, 1, &[0.0, 0.0]);
    assert!(matches!(
        dare_with(one.as_ref(), one.as_ref(), one.as_ref(), one.as_ref(), None, Some(s.as_ref()), &DareOptions::default()),
        Err(AdpError::Shape { name: "S", .. })
    ));
    assert!(matches!(
        dare_with(
            one.as_ref(),
            one.as_ref(),
            one.as_ref(),
            one.as_ref(),
            None,
            None,
            &DareOptions { max_doublings: 0, ..Default::default() }
        ),
        Err(AdpError::InvalidParameter { name: "max_doublings", .. })
    ));
}

/// ‖T‖₁ of an n² × n² matrix.
fn norm1(t: &DMatrix<f64>) -> f64 {
    (0..t.ncols()).map(|j| t.column(j).iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max)
}

fn to_d(a: &Mat<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

/// The commutation matrix P: P vec(Z) = vec(Zᵀ) (column-major vec).
fn commutation(n: usize) -> DMatrix<f64> {
    let mut p = DMatrix::zeros(n * n, n * n);
    for i in 0..n {
        for j in 0..n {
            p[(j + i * n, i + j * n)] = 1.0;
        }
    }
    p
}

#[test]
fn rcond_is_within_a_factor_10_of_the_kronecker_condition_number() {
    // κ = (‖Q‖_F‖Ω⁻¹‖₁ + ‖A‖_F‖Θ‖₁ + ‖G‖_F‖Π‖₁)/‖X‖_F with the operators as n² × n² matrices
    // (vec(AZB) = (Bᵀ ⊗ A)vec Z): exact here, estimated by Hager's method in the solvers.
    // Measured ratios estimate/exact: 1.00 … 1.08 (DARE), 1.00 … 1.009 (CARE) over n = 2 … 10;
    // the bound is the factor 10.
    let mut rng = SmallRng::seed_from_u64(10);
    for n in [2usize, 3, 5, 8, 10] {
        let A = random(&mut rng, n, n);
        let B = random(&mut rng, n, 2);
        let Q = {
            let c = random(&mut rng, n, n);
            c.transpose() * &c
        };
        let R = Mat::<f64>::identity(2, 2);
        let G = to_d(&(&B * B.transpose()));
        let id = DMatrix::<f64>::identity(n * n, n * n);
        let idn = DMatrix::<f64>::identity(n, n);
        let p = commutation(n);
        // DARE: Ω = I − A_clᵀ ⊗ A_clᵀ.
        let s = dare(A.as_ref(), B.as_ref(), Q.as_ref(), R.as_ref()).unwrap();
        let (x, acl) = (to_d(&s.X), to_d(&(&A - &B * &s.K)));
        let omega_inv = (&id - acl.transpose().kronecker(&acl.transpose())).try_inverse().unwrap();
        let xa = &x * &acl;
        let theta = &omega_inv * (xa.transpose().kronecker(&idn) * &p + idn.kronecker(&xa.transpose()));
        let pi = &omega_inv * xa.transpose().kronecker(&xa.transpose());
        let kappa = (Q.norm_l2() * norm1(&omega_inv) + A.norm_l2() * norm1(&theta) + G.norm() * norm1(&pi)) / x.norm();
        let exact = (1.0 / kappa).min(1.0);
        let ratio = s.rcond / exact;
        assert!((0.1..=10.0).contains(&ratio), "DARE n {n}: rcond {} vs exact {exact} (×{ratio})", s.rcond);
        // CARE: Ω = I ⊗ A_clᵀ + A_clᵀ ⊗ I.
        let c = care_general(
            A.as_ref(),
            B.as_ref(),
            Q.as_ref(),
            R.as_ref(),
            None,
            None,
            &CareOptions { estimate_condition: true, ..Default::default() },
        )
        .unwrap();
        let (x, acl) = (to_d(&c.X), to_d(&(&A - &B * &c.K)));
        let omega_inv = (idn.kronecker(&acl.transpose()) + acl.transpose().kronecker(&idn)).try_inverse().unwrap();
        let theta = &omega_inv * (x.kronecker(&idn) * &p + idn.kronecker(&x));
        let pi = &omega_inv * x.kronecker(&x);
        let kappa = (Q.norm_l2() * norm1(&omega_inv) + A.norm_l2() * norm1(&theta) + G.norm() * norm1(&pi)) / x.norm();
        let exact = (1.0 / kappa).min(1.0);
        let ratio = c.rcond / exact;
        assert!((0.1..=10.0).contains(&ratio), "CARE n {n}: rcond {} vs exact {exact} (×{ratio})", c.rcond);
    }
}

#[test]
fn data_driven_discrete_iterates_equal_hewers_on_exact_data() {
    use adp::radp::{DiscreteData, RadpOptions, SplitMix64, discrete_policy_iteration};
    // The textbook sampled double integrator (T = 0.1 s): A = [[1, T], [0, 1]], B = [T²/2; T],
    // Q = I, R = 1; samples of x_{k+1} = Ax_k + Bu_k under u = −K_0x + e (seeded noise).
    let t = 0.1;
    let A = m(2, 2, &[1.0, t, 0.0, 1.0]);
    let B = m(2, 1, &[t * t / 2.0, t]);
    let (Q, R) = (Mat::<f64>::identity(2, 2), m(1, 1, &[1.0]));
    let k0 = m(1, 2, &[0.5, 1.0]);
    let mut rng = SplitMix64::new(3);
    let (mut x, mut states, mut inputs) = ([1.0, 0.0], vec![1.0, 0.0], vec![]);
    for _ in 0..60 {
        let u = -(k0[(0, 0)] * x[0] + k0[(0, 1)] * x[1]) + 0.5 * rng.next_gaussian();
        x = [A[(0, 0)] * x[0] + A[(0, 1)] * x[1] + B[(0, 0)] * u, A[(1, 0)] * x[0] + A[(1, 1)] * x[1] + B[(1, 0)] * u];
        states.extend(x);
        inputs.push(u);
    }
    let data = DiscreteData::new(2, 1, &states, &inputs).unwrap();
    let opts = RadpOptions { stop: KleinmanOptions { tolerance: 1e-10, max_iterations: 30 }, ..Default::default() };
    let learned = discrete_policy_iteration(&data, Q.as_ref(), R.as_ref(), k0.as_ref(), &opts).unwrap();
    let model = hewer(A.as_ref(), B.as_ref(), Q.as_ref(), R.as_ref(), k0.as_ref(), &opts.stop).unwrap();
    assert_eq!(learned.iterates.gains.len(), model.gains.len());
    // Iterate by iterate: equal to 1e-10 (exact data: only the least squares' round-off,
    // amplified by its condition, reported beside).
    for (j, (a, b)) in learned.iterates.gains.iter().zip(&model.gains).enumerate() {
        assert!(rel(a, b) < 1e-10, "K_{j}: {:e} (condition {:e})", rel(a, b), learned.condition);
    }
    let s = dare(A.as_ref(), B.as_ref(), Q.as_ref(), R.as_ref()).unwrap();
    assert!(rel(learned.K(), &s.K) < 1e-9, "the DARE gain: {:e}", rel(learned.K(), &s.K));
    assert_eq!(learned.rank, learned.required_rank);
    // Without exploration the data are rank-deficient: refused, not solved.
    let (mut x, mut states, mut inputs) = ([1.0, 0.0], vec![1.0, 0.0], vec![]);
    for _ in 0..60 {
        let u = -(k0[(0, 0)] * x[0] + k0[(0, 1)] * x[1]);
        x = [A[(0, 0)] * x[0] + A[(0, 1)] * x[1] + B[(0, 0)] * u, A[(1, 0)] * x[0] + A[(1, 1)] * x[1] + B[(1, 0)] * u];
        states.extend(x);
        inputs.push(u);
    }
    let data = DiscreteData::new(2, 1, &states, &inputs).unwrap();
    let r = discrete_policy_iteration(&data, Q.as_ref(), R.as_ref(), k0.as_ref(), &opts);
    assert!(matches!(r, Err(AdpError::InsufficientExcitation { .. })), "{r:?}");
    assert!(DiscreteData::new(2, 1, &states[1..], &inputs).is_err());
}
