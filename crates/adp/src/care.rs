//! The continuous algebraic Riccati equation AᵀX + XA − XBR⁻¹BᵀX + Q = 0 (eq. (14)).

use crate::AdpError;
use crate::check::{finite, shape, square, symmetric_definite, symmetrize};
use crate::kernels::twofold::Acc;
use crate::kernels::{self, col_major, symmetrize_in_place};
use crate::lyap::sign_lyap;
use crate::sign::{self, Limit, SignFailure, SignRun, newton_sign};
use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;
use faer::{Mat, MatRef};

/// The normalised residual of a returned CARE solution is at most this · n · ε.
pub const RESIDUAL_BOUND_PER_N_EPS: f64 = 1e3;
const MAX_NEWTON_STEPS: usize = 6;
/// Each twofold correction contracts the error by the relative accuracy of its Lyapunov solve (CAREX
/// 2.4, with max Re λ = −1.4e-7: by 1e-2 to 1e-4 a step, four steps); ten leave room for harder cases.
const MAX_TWOFOLD_STEPS: usize = 10;

/// Options of [`care_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CareOptions {
    /// Refine X by Newton corrections with the residual in twice the working precision when
    /// the closed loop is this close to the imaginary axis relative to its spectrum:
    /// |max Re λ(A − BK)| < `twofold_below` · max |λ(A − BK)|. 0 never refines, +∞ always;
    /// an X from a sign iteration that stagnated (Hamiltonian eigenvalues within ~1e-7 of the
    /// imaginary axis, where its iterate is accurate to ~ε/δ only) is refined whatever the option.
    ///
    /// Default 1e-4. There the slowest closed-loop mode is over 10⁴ times slower than the
    /// fastest, and the closed-loop Lyapunov operator amplifies the residual's rounding by at
    /// least as much. Of the CAREX cases only 2.4 (7e-8) is below it; the next is 1.5 (2e-3),
    /// and the seeded random problems of the benches lie at 0.03-0.2. Those cases therefore pay
    /// nothing.
    pub twofold_below: f64,
    /// Estimate the forward error of X ([`CareSolution::forward_error`]). Default true. The
    /// estimate costs three to five Lyapunov solves with A_cl (measured: care at n = 2 / 50 / 200
    /// takes 6.4 µs / 3.7 ms / 90 ms with it, 2.9-4.0 µs / 2.2-2.5 ms / 56-69 ms without); false
    /// skips it and reports +∞ (no bound claimed).
    pub estimate_forward_error: bool,
    /// Estimate the reciprocal condition number ([`CareSolution::rcond`]). Default false: it
    /// costs about 15 Lyapunov solves with A_cl (three Hager estimates), several times the solve;
    /// [`crate::care_general`] and Python's `care` switch it on.
    pub estimate_condition: bool,
}

impl Default for CareOptions {
    fn default() -> Self {
        Self { twofold_below: 1e-4, estimate_forward_error: true, estimate_condition: false }
    }
}

/// The stabilising solution of a CARE and what was measured about it.
#[derive(Debug, Clone)]
pub struct CareSolution {
    /// X = Xᵀ ⪰ 0, the stabilising solution.
    pub X: Mat<f64>,
    /// K = R⁻¹BᵀX, the LQR gain (u = −Kx).
    pub K: Mat<f64>,
    /// Eigenvalues of A − BK as (re, im).
    pub closed_loop_eigenvalues: Vec<(f64, f64)>,
    /// max Re λ(A − BK) (< 0).
    pub closed_loop_max_real: f64,
    /// ‖Res(X)‖_F / ‖X‖_F.
    pub relative_residual: f64,
    /// ‖Res(X)‖_F / (‖Q‖_F + 2‖A‖_F‖X‖_F + ‖X‖_F²‖G‖_F), G = BR⁻¹Bᵀ.
    pub normalised_residual: f64,
    /// Condition estimate of the stable-subspace solve [W12; W22 + I]X = −[W11 + I; W21]
    /// (ratio of the extreme |R_ii| of its pivoted QR): large means an ill-conditioned
    /// invariant subspace, the CARE analogue of a large κ.
    pub subspace_condition: f64,
    /// Estimate of the relative forward error ‖X − X_true‖_F / ‖X‖_F, as SLICOT's sb02rd
    /// reports it (FERR): ‖L⁻¹‖ · (‖Res(X)‖ + a bound on its rounding) / ‖X‖, with L(E) =
    /// A_clᵀE + EA_cl the closed-loop Lyapunov operator and ‖L⁻¹‖ estimated by Hager's
    /// (LAPACK dlacn2's) 1-norm estimator from Lyapunov solves with A_cl and A_clᵀ (1-norms
    /// of the vectorised matrices), the residual's rounding bounded as in SLICOT's sb02qd. After
    /// twofold refinement, where the residual is summed in twice the working precision and is
    /// that of the stored X, the estimate is sharper: ‖L⁻¹(Res(X))‖₁/‖X‖₁ (the next Newton
    /// correction, the error to first order) + ε for the rounding of X itself. +∞ when
    /// [`CareOptions::estimate_forward_error`] is false.
    pub forward_error: f64,
    /// Reciprocal condition estimate of X: 1/κ with κ = (‖Q‖‖Ω⁻¹‖ + ‖A‖‖Θ‖ + ‖G‖‖Π‖)/‖X‖, Ω the
    /// closed-loop Lyapunov operator (in the manner of SLICOT SB02QD; the `condition` module's
    /// docs in the crate's source). NaN unless [`CareOptions::estimate_condition`].
    pub rcond: f64,
    /// Iterations of the Hamiltonian sign function.
    pub sign_iterations: usize,
    /// Whether the sign iteration met its stopping rule (false: it stagnated near the
    /// imaginary axis, and X is the refined solution from its last iterate, verified like any other).
    pub sign_converged: bool,
    /// Newton-Kleinman refinement steps that were accepted.
    pub newton_steps: usize,
    /// Newton corrections with the residual in twice the working precision that were accepted
    /// (0 unless the closed loop is near the imaginary axis: see [`care`]).
    pub twofold_steps: usize,
}

/// Solves the CARE for its stabilising solution.
///
/// Method: the matrix sign function of the Hamiltonian H = [A, −G; −Q, −Aᵀ] by the Newton
/// iteration with determinant scaling (Roberts 1980, Byers 1987; only LU is needed), the stable
/// invariant subspace from W = sign(H) by column-pivoted QR least squares, then Newton-Kleinman
/// refinement steps (each one [`lyap`](crate::lyap())) while they reduce the residual. Up to order 32 the
/// inverses, products, the subspace least squares and the closed-loop eigenvalues use small
/// unblocked kernels (LAPACK's and EISPACK's algorithms), faer beyond.
///
/// Where the closed loop is close to the imaginary axis, a residual at round-off level does not
/// mean a small error (the closed-loop Lyapunov operator amplifies the residual's rounding by up
/// to ~1/(2|max Re λ|)). There X is refined by Newton corrections X ← X + E,
/// A_clᵀE + EA_cl = −Res(X), with Res summed in twice the working precision, which brings X to
/// ~ε‖X‖ (CAREX 2.4: from 1e-10 to the reference's last digit). [`CareOptions::twofold_below`]
/// sets when (refining always brings every CAREX case, 4.1 with κ ≈ 7e8 among them, below
/// 2e-16); [`care_with`] takes the options.
///
/// Q need only be symmetric: an indefinite Q can still have a stabilising solution (CAREX 1.3,
/// the L-1011 aircraft, prints a Q rounded to 3 decimals whose smallest eigenvalue is −5.1e-4),
/// and existence is then decided by the Hamiltonian's spectrum. [`crate::kleinman()`] and
/// [`crate::radp::radp`], whose convergence theory needs Q ⪰ 0, reject an indefinite Q.
///
/// Checks, each a typed error: shapes; finite entries; Q symmetric; R symmetric PD;
/// (A, B) stabilisable by the PBH test on the eigenvalues of A with Re λ ≥ 0; no Hamiltonian
/// eigenvalues on the imaginary axis; the result stabilising.
pub fn care(A: MatRef<'_, f64>, B: MatRef<'_, f64>, Q: MatRef<'_, f64>, R: MatRef<'_, f64>) -> Result<CareSolution, AdpError> {
    care_with(A, B, Q, R, &CareOptions::default())
}

/// [`care`] with options: the same method and checks; an invalid option is a typed error.
pub fn care_with(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    opts: &CareOptions,
) -> Result<CareSolution, AdpError> {
    if !(opts.twofold_below >= 0.0) {
        return Err(AdpError::InvalidParameter {
            name: "twofold_below",
            value: opts.twofold_below,
            expected: "a value >= 0 (0: never refine, inf: always)",
        });
    }
    let n = square("A", A)?;
    let m = B.ncols().max(1);
    shape("B", B, n, m)?;
    finite("B", B)?;
    shape("Q", Q, n, n)?;
    let _ = m;
    finite("Q", Q)?;
    shape("R", R, m, m)?;
    finite("R", R)?;
    crate::check::symmetric("Q", Q)?;
    symmetric_definite("R", R, true)?;
    // Stabilisability is diagnosed only when the solve fails (the PBH test costs one SVD per
    // unstable eigenvalue, O(n⁴) in all): a failure with an uncontrollable unstable mode is
    // reported as NotStabilisable, any other failure as itself.
    solve(A, B, Q, R, opts).map_err(|e| match e {
        AdpError::ImaginaryAxisEigenvalues { .. } | AdpError::Singular { .. } | AdpError::NotStabilising { .. } => {
            pbh_stabilisable(A, B).err().unwrap_or(e)
        }
        other => other,
    })
}

fn solve(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    opts: &CareOptions,
) -> Result<CareSolution, AdpError> {
    let n = A.nrows();
    // The O(n³) work runs on the problem's column-major buffers through `kernels` (faer beyond
    // its sizes, and for the small products, through views of the same buffers).
    let p = Problem::new(A, B, Q, R);
    let (a, gc, qc) = (&p.a[..], &p.g[..], &p.q[..]);

    // The named steps: Hamiltonian, sign iteration, stable subspace, Newton refinement, then
    // (near the imaginary axis or after a stagnated sign iteration) twofold refinement.
    let n2 = 2 * n;
    let (w, SignRun { iterations: sign_iterations, converged: sign_converged, .. }) = sign(hamiltonian(a, gc, qc, n), n2)?;
    let (x, subspace_condition) = stable_subspace(&w, n)?;
    let mut work = ResidualWork::new(n);
    let res = work.residual(a, gc, qc, &x, n);
    let (qn, an, gn) = (kernels::norm(qc), kernels::norm(a), kernels::norm(gc));
    let scale = |xn: f64| qn + 2.0 * an * xn + xn * xn * gn;
    let round_off = n as f64 * f64::EPSILON;
    let newton = NewtonData { p: &p, round_off, scale: &scale };
    let (newton_steps, (x, mut res)) = newton_refine(&newton, &mut work, x, res)?;
    let mut x = Mat::from_fn(n, n, |i, j| x[i + j * n]);
    // K = R⁻¹BᵀX, the eigenvalues of A − BK and their max real part.
    type ClosedLoop = (Mat<f64>, Vec<(f64, f64)>, f64);
    let closed_loop = |x: &Mat<f64>| -> Result<ClosedLoop, AdpError> {
        let k = p.rinv() * p.b().transpose() * x;
        let ev = kernels::eigenvalues_of((p.a() - p.b() * &k).as_ref(), "closed-loop eigenvalues")?;
        let max_real = ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
        Ok((k, ev, max_real))
    };
    let (mut k, mut closed_loop_eigenvalues, mut closed_loop_max_real) = closed_loop(&x)?;
    // A residual at round-off level guarantees a small error only when the closed-loop
    // Lyapunov operator L(E) = A_clᵀE + EA_cl is well conditioned; ‖L⁻¹‖ ≥ 1/(2|max Re λ(A_cl)|).
    // Near the imaginary axis (relative to the spectrum), on either side of it, and whenever the
    // sign iteration stagnated, refine with the residual in twice the working precision before
    // deciding: a closed loop at +1e-14 from an X accurate to ε/δ may be the stabilising
    // solution rounded.
    let radius = closed_loop_eigenvalues.iter().map(|e| e.0.hypot(e.1)).fold(0.0f64, f64::max);
    let near_axis = closed_loop_max_real.abs() < opts.twofold_below * radius;
    let twofold = TwofoldData { a, b: &p.b, w: &p.rinv, q: qc, m: p.m };
    let mut twofold_steps = 0;
    if near_axis || !sign_converged {
        twofold_steps = refine_twofold(&twofold, p.a(), p.g(), &mut x)?;
        if twofold_steps > 0 {
            res = work.residual(a, gc, qc, &col_major(x.as_ref()), n);
            (k, closed_loop_eigenvalues, closed_loop_max_real) = closed_loop(&x)?;
        }
    }
    if !(closed_loop_max_real < 0.0) {
        return Err(AdpError::NotStabilising { name: "the CARE solution's gain", max_real: closed_loop_max_real });
    }
    let xn = x.norm_l2();
    let den = scale(xn);
    let normalised_residual = if den == 0.0 { 0.0 } else { res / den };
    // The backward-error check: measured ≤ 0.2·nε on every CAREX case and the benches' random
    // problems (n ≤ 50); 1000·nε leaves room for badly scaled data and still refuses a wrong X.
    let bound = RESIDUAL_BOUND_PER_N_EPS * n as f64 * f64::EPSILON;
    if !(normalised_residual <= bound) {
        return Err(AdpError::ResidualTooLarge { what: "CARE solution", residual: normalised_residual, bound });
    }
    let acl = p.a() - p.g() * &x;
    let forward_error = if !opts.estimate_forward_error {
        f64::INFINITY
    } else if twofold_steps > 0 {
        // The twofold residual is that of the stored X to about ε|Res|: the next correction
        // E = −L⁻¹(Res) is then the error to first order (the Lyapunov solve is accurate to
        // ε‖L⁻¹‖‖L‖ relative, below 1 wherever the refinement converged), plus X's own rounding.
        let res = twofold.residual(&col_major(x.as_ref()), n);
        let (e, _) = sign_lyap(acl.as_ref(), MatRef::from_column_major_slice(&res, n, n))?;
        let xn1 = one_norm(x.as_ref());
        if xn1 == 0.0 { 0.0 } else { one_norm(e.as_ref()) / xn1 + f64::EPSILON }
    } else {
        let resm = work.residual_matrix(a, gc, qc, &col_major(x.as_ref()), n);
        forward_error(acl.as_ref(), &resm, residual_rounding(p.a(), p.g(), Q, x.as_ref()), x.as_ref())?
    };
    let rcond = if opts.estimate_condition {
        let inner = crate::condition::LyapInverse::new(&acl);
        let norms = (Q.norm_l2(), p.a().norm_l2(), p.g().norm_l2());
        crate::condition::condition(&inner, crate::condition::Kind::Continuous, &x, &acl, norms)?.rcond
    } else {
        f64::NAN
    };
    Ok(CareSolution {
        rcond,
        relative_residual: if xn == 0.0 { res } else { res / xn },
        normalised_residual,
        X: x,
        K: k,
        closed_loop_eigenvalues,
        closed_loop_max_real,
        subspace_condition,
        forward_error,
        sign_iterations,
        sign_converged,
        newton_steps,
        twofold_steps,
    })
}

/// H = [[A, −G], [−Q, −Aᵀ]] (column-major 2n × 2n) of the column-major A, G = BR⁻¹Bᵀ, Q.
fn hamiltonian(a: &[f64], gc: &[f64], qc: &[f64], n: usize) -> Vec<f64> {
    let n2 = 2 * n;
    let mut z = vec![0.0; n2 * n2];
    for j in 0..n {
        for i in 0..n {
            z[i + j * n2] = a[i + j * n];
            z[i + (j + n) * n2] = -gc[i + j * n];
            z[i + n + j * n2] = -qc[i + j * n];
            z[i + n + (j + n) * n2] = -a[j + i * n];
        }
    }
    z
}

/// X from the stable invariant subspace of the sign W = sign(H): [W12; W22 + I]X = −[W11 + I; W21]
/// by column-pivoted QR, symmetrised, with the condition of the basis (refused beyond 1/(100ε)).
fn stable_subspace(w: &[f64], n: usize) -> Result<(Vec<f64>, f64), AdpError> {
    let n2 = 2 * n;
    let (mut lhs, mut rhs) = (vec![0.0; n2 * n], vec![0.0; n2 * n]);
    for j in 0..n {
        let (lc, rc) = (&mut lhs[j * n2..(j + 1) * n2], &mut rhs[j * n2..(j + 1) * n2]);
        let (w1, w2) = (&w[j * n2..(j + 1) * n2], &w[(j + n) * n2..(j + n + 1) * n2]);
        for i in 0..n2 {
            lc[i] = w2[i];
            rc[i] = -w1[i];
        }
        lc[j + n] += 1.0;
        rc[j] -= 1.0;
    }
    let mut x = vec![0.0; n * n];
    let (rmax, rmin) = if n2 <= kernels::MAX_SMALL {
        kernels::pivoted_lstsq_multi(&mut lhs, &mut rhs, &mut x, n2, n)
    } else {
        let qr = MatRef::from_column_major_slice(&lhs, n2, n).col_piv_qr();
        let rd = qr.thin_R();
        let d = (0..n).fold((0.0f64, f64::INFINITY), |(a, b), i| (a.max(rd[(i, i)].abs()), b.min(rd[(i, i)].abs())));
        x = col_major(qr.solve_lstsq(MatRef::from_column_major_slice(&rhs, n2, n)).as_ref());
        d
    };
    let subspace_condition = if rmin == 0.0 { f64::INFINITY } else { rmax / rmin };
    if !(subspace_condition < 1.0 / (1e2 * f64::EPSILON)) {
        return Err(AdpError::Singular { what: "the stable invariant subspace basis [W12; W22 + I]", rcond: 1.0 / subspace_condition });
    }
    symmetrize_in_place(&mut x, n);
    Ok((x, subspace_condition))
}

/// The problem in one storage form: column-major buffers, read by the kernels directly and by
/// faer through zero-copy views (`a()`, `b()`, …).
struct Problem {
    n: usize,
    m: usize,
    /// A (n × n).
    a: Vec<f64>,
    /// B (n × m).
    b: Vec<f64>,
    /// Q, symmetrised (n × n).
    q: Vec<f64>,
    /// R, symmetrised (m × m).
    r: Vec<f64>,
    /// R⁻¹ (m × m).
    rinv: Vec<f64>,
    /// G = BR⁻¹Bᵀ, symmetrised (n × n).
    g: Vec<f64>,
}

impl Problem {
    fn new(A: MatRef<'_, f64>, B: MatRef<'_, f64>, Q: MatRef<'_, f64>, R: MatRef<'_, f64>) -> Self {
        let r = symmetrize(R);
        let rinv = r.partial_piv_lu().inverse();
        let g = symmetrize((B * &rinv * B.transpose()).as_ref());
        Self {
            n: A.nrows(),
            m: B.ncols(),
            a: col_major(A),
            b: col_major(B),
            q: col_major(symmetrize(Q).as_ref()),
            r: col_major(r.as_ref()),
            rinv: col_major(rinv.as_ref()),
            g: col_major(g.as_ref()),
        }
    }

    fn a(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.a, self.n, self.n)
    }

    fn b(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.b, self.n, self.m)
    }

    fn q(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.q, self.n, self.n)
    }

    fn r(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.r, self.m, self.m)
    }

    fn rinv(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.rinv, self.m, self.m)
    }

    fn g(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.g, self.n, self.n)
    }
}

/// What the Newton-Kleinman refinement reads: the problem and the residual's round-off level and
/// normalising scale.
struct NewtonData<'a> {
    p: &'a Problem,
    round_off: f64,
    scale: &'a dyn Fn(f64) -> f64,
}

/// Newton-Kleinman refinement of the column-major X with residual `res`, unless the residual is
/// already at round-off level (n·ε of the normalising scale), where a Newton step cannot
/// improve it. Returns the steps taken and the refined (X, residual).
fn newton_refine(d: &NewtonData<'_>, work: &mut ResidualWork, mut x: Vec<f64>, mut res: f64) -> Result<(usize, (Vec<f64>, f64)), AdpError> {
    let (pr, n) = (d.p, d.p.n);
    let mut newton_steps = 0;
    let mut newton_converged = false;
    let mut last_improvement = f64::NAN;
    for _ in 0..MAX_NEWTON_STEPS {
        if res <= d.round_off * (d.scale)(kernels::norm(&x)) {
            newton_converged = true;
            break;
        }
        let xm = MatRef::from_column_major_slice(&x, n, n);
        let k = pr.rinv() * pr.b().transpose() * xm;
        let acl = pr.a() - pr.b() * &k;
        let qk = pr.q() + k.transpose() * pr.r() * &k;
        // The sign-function Lyapunov solve fails (rather than returning a wrong P) when A − BK is
        // not Hurwitz: the refinement stops there, and the checks after it decide on X.
        let Ok((p, _)) = sign_lyap(acl.as_ref(), qk.as_ref()) else {
            newton_converged = true;
            break;
        };
        let mut xn = col_major(p.as_ref());
        symmetrize_in_place(&mut xn, n);
        let rn = work.residual(&pr.a, &pr.g, &pr.q, &xn, n);
        // A step that does not halve the residual has reached the attainable accuracy of the
        // working precision (Newton converges quadratically until then): stop there.
        newton_converged = !(rn < 0.5 * res);
        if rn < res {
            last_improvement = rn / res;
            x = xn;
            res = rn;
            newton_steps += 1;
        }
        if newton_converged {
            break;
        }
    }
    if !newton_converged && !(res <= d.round_off * (d.scale)(kernels::norm(&x))) {
        return Err(AdpError::NotConverged {
            method: "CARE Newton refinement (residual ratio of the last step)",
            iterations: MAX_NEWTON_STEPS,
            residual: last_improvement,
            tolerance: 0.5,
        });
    }
    Ok((newton_steps, (x, res)))
}

/// ‖vec M‖₁ = Σ|M_ij| of a square M (column by column).
/// ‖vec(m)‖₁, the entrywise 1-norm (what Hager's estimator measures on vectorised matrices).
pub(crate) fn one_norm(m: MatRef<'_, f64>) -> f64 {
    (0..m.ncols()).map(|j| (0..m.nrows()).map(|i| m[(i, j)].abs()).sum::<f64>()).sum::<f64>()
}

/// A bound on the rounding of the residual evaluated in working precision, as the 1-norm of
/// its vectorised form: γ_(n+3) ‖vec(|Q| + |Aᵀ||X| + |X||A| + |X||G||X|)‖₁ with γ_k = kε/(1 − kε)
/// (Higham, Accuracy and Stability, §3.5; SLICOT's sb02qd bounds it the same way).
fn residual_rounding(A: MatRef<'_, f64>, G: MatRef<'_, f64>, Q: MatRef<'_, f64>, X: MatRef<'_, f64>) -> f64 {
    let n = A.nrows();
    let abs = |m: MatRef<'_, f64>| Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)].abs());
    let (aa, ga, qa, xa) = (abs(A), abs(G), abs(Q), abs(X));
    let t = &qa + aa.transpose() * &xa + &xa * &aa + &xa * &ga * &xa;
    let k = (n + 3) as f64 * f64::EPSILON;
    let gamma = k / (1.0 - k);
    gamma * one_norm(t.as_ref())
}

/// Hager's estimate (LAPACK dlacn2, at most five steps) of ‖L⁻¹‖₁ for L(E) = A_clᵀE + EA_cl on
/// vectorised n × n matrices, times (‖vec Res‖₁ + `rounding`), over ‖vec X‖₁: the forward-error
/// estimate of [`CareSolution::forward_error`]. Each step solves L(Y) = C and its adjoint
/// L*(Z) = A_cl Z + Z A_clᵀ = Ξ; a solve that fails (A_cl numerically not Hurwitz) is an error.
fn forward_error(acl: MatRef<'_, f64>, res: &[f64], rounding: f64, X: MatRef<'_, f64>) -> Result<f64, AdpError> {
    let xn = one_norm(X);
    let rn = res.iter().map(|v| v.abs()).sum::<f64>() + rounding;
    if xn == 0.0 || rn == 0.0 {
        return Ok(0.0);
    }
    Ok(lyap_inverse_norm(acl)? * rn / xn)
}

/// Largest order whose ‖L⁻¹‖₁ is computed exactly, column by column (n² Lyapunov solves, about
/// as many as the eleven of the estimate below for n ≤ 4).
const EXACT_INVERSE_NORM_MAX_N: usize = 4;

/// ‖L⁻¹‖₁ for L(E) = A_clᵀE + EA_cl on the vectorised 1-norm: exactly (the largest ‖L⁻¹(E_ij)‖₁
/// over the unit matrices) up to order [`EXACT_INVERSE_NORM_MAX_N`], beyond by Hager's estimate
/// as LAPACK's dlacn2 does it (at most five solves with L and five with Lᵀ, then Higham's
/// alternative vector against an underestimate): a lower bound, exact on most problems.
fn lyap_inverse_norm(acl: MatRef<'_, f64>) -> Result<f64, AdpError> {
    let n = acl.nrows();
    let nn = n * n;
    // L(Y) = C ⇔ A_clᵀY + YA_cl + (−C) = 0.
    let solve = |a: MatRef<'_, f64>, c: &Mat<f64>| sign_lyap(a, (-c).as_ref()).map(|(y, _)| y);
    if n <= EXACT_INVERSE_NORM_MAX_N {
        let mut norm = 0.0f64;
        for c in 0..nn {
            let mut e = Mat::<f64>::zeros(n, n);
            e[(c % n, c / n)] = 1.0;
            norm = norm.max(one_norm(solve(acl, &e)?.as_ref()));
        }
        return Ok(norm);
    }
    let mut x = Mat::from_fn(n, n, |_, _| 1.0 / nn as f64);
    let mut est = 0.0;
    for step in 0..5 {
        let y = solve(acl, &x)?;
        let e = one_norm(y.as_ref());
        if step > 0 && e <= est {
            break;
        }
        est = e;
        let xi = Mat::from_fn(n, n, |i, j| if y[(i, j)] < 0.0 { -1.0 } else { 1.0 });
        let z = solve(acl.transpose(), &xi)?;
        let (mut jmax, mut zmax) = ((0, 0), -1.0);
        for j in 0..n {
            for i in 0..n {
                if z[(i, j)].abs() > zmax {
                    (jmax, zmax) = ((i, j), z[(i, j)].abs());
                }
            }
        }
        let ztx: f64 = (0..n).map(|j| (0..n).map(|i| z[(i, j)] * x[(i, j)]).sum::<f64>()).sum();
        if step > 0 && zmax <= ztx {
            break;
        }
        x = Mat::zeros(n, n);
        x[jmax] = 1.0;
    }
    // Higham's alternative: x_k = (−1)^k (1 + k/(N − 1)) in vec order, est ≥ 2‖L⁻¹x‖₁/(3N).
    let alt = Mat::from_fn(n, n, |i, j| {
        let k = i + j * n;
        let v = 1.0 + k as f64 / (nn - 1) as f64;
        if k % 2 == 0 { v } else { -v }
    });
    Ok(est.max(2.0 * one_norm(solve(acl, &alt)?.as_ref()) / (3 * nn) as f64))
}

/// Buffers for the Riccati residual.
struct ResidualWork {
    s: Vec<f64>,
    y: Vec<f64>,
    xgx: Vec<f64>,
}

impl ResidualWork {
    fn new(n: usize) -> Self {
        Self { s: vec![0.0; n * n], y: vec![0.0; n * n], xgx: vec![0.0; n * n] }
    }

    /// ‖AᵀX + XA − XGX + Q‖_F for column-major n × n buffers and symmetric X, using XA = (AᵀX)ᵀ
    /// and XGX = Xᵀ(GX): three products.
    fn residual(&mut self, a: &[f64], g: &[f64], q: &[f64], x: &[f64], n: usize) -> f64 {
        self.products(a, g, x, n);
        let mut sum = 0.0;
        for j in 0..n {
            for i in 0..n {
                let v = self.entry(q, n, i, j);
                sum += v * v;
            }
        }
        sum.sqrt()
    }

    /// AᵀX + XA − XGX + Q itself, column-major (the products of [`Self::residual`]).
    fn residual_matrix(&mut self, a: &[f64], g: &[f64], q: &[f64], x: &[f64], n: usize) -> Vec<f64> {
        self.products(a, g, x, n);
        (0..n * n).map(|k| self.entry(q, n, k % n, k / n)).collect()
    }

    /// AᵀX, GX and XᵀGX into the buffers.
    fn products(&mut self, a: &[f64], g: &[f64], x: &[f64], n: usize) {
        kernels::square_product(&mut self.s, a, x, n, true);
        kernels::square_product(&mut self.y, g, x, n, false);
        kernels::square_product(&mut self.xgx, x, &self.y, n, true);
    }

    /// Entry (i, j) of the residual from the buffers of [`Self::products`].
    fn entry(&self, q: &[f64], n: usize, i: usize, j: usize) -> f64 {
        self.s[i + j * n] + self.s[j + i * n] - self.xgx[i + j * n] + q[i + j * n]
    }
}

/// The data of the twofold residual, column-major: A (n × n), B (n × m), W = R⁻¹ (m × m), Q.
struct TwofoldData<'a> {
    a: &'a [f64],
    b: &'a [f64],
    w: &'a [f64],
    q: &'a [f64],
    m: usize,
}

impl TwofoldData<'_> {
    /// Res(X) = Q + AᵀX + XA − (XB)W(XB)ᵀ for symmetric X, each entry summed in twice the
    /// working precision ([`Acc`]) and rounded once. XB and (XB)W are carried as
    /// double-doubles; W itself is R⁻¹ rounded once (a relative ε perturbation of R).
    fn residual(&self, x: &[f64], n: usize) -> Vec<f64> {
        let m = self.m;
        let (mut fh, mut fl) = (vec![0.0; n * m], vec![0.0; n * m]);
        for k in 0..m {
            for i in 0..n {
                let mut acc = Acc::default();
                for l in 0..n {
                    acc.add_prod(x[i + l * n], self.b[l + k * n]);
                }
                (fh[i + k * n], fl[i + k * n]) = acc.pair();
            }
        }
        let (mut hh, mut hl) = (vec![0.0; n * m], vec![0.0; n * m]);
        for k in 0..m {
            for i in 0..n {
                let mut acc = Acc::default();
                for p in 0..m {
                    acc.add_prod(fh[i + p * n], self.w[p + k * m]);
                    acc.add_low(fl[i + p * n] * self.w[p + k * m]);
                }
                (hh[i + k * n], hl[i + k * n]) = acc.pair();
            }
        }
        let mut res = vec![0.0; n * n];
        for j in 0..n {
            for i in 0..=j {
                let mut acc = Acc::default();
                acc.add(self.q[i + j * n]);
                for k in 0..n {
                    acc.add_prod(self.a[k + i * n], x[k + j * n]);
                    acc.add_prod(x[i + k * n], self.a[k + j * n]);
                }
                for k in 0..m {
                    acc.add_prod(-hh[i + k * n], fh[j + k * n]);
                    acc.add_low(-(hh[i + k * n] * fl[j + k * n] + hl[i + k * n] * fh[j + k * n]));
                }
                res[i + j * n] = acc.value();
                res[j + i * n] = res[i + j * n];
            }
        }
        res
    }
}

/// Newton corrections in correction form: X ← X + E with A_clᵀE + EA_cl = −Res(X),
/// A_cl = A − GX, and Res from [`TwofoldData::residual`]. The Lyapunov solve needs only a
/// relative accuracy below 1 for the error to contract by its accuracy each step, so X reaches
/// ~ε‖X‖ even when the closed-loop operator is ill conditioned. A correction is kept while
/// ‖E‖ decreases (a correction that does not is the attainable accuracy reached); the loop
/// stops once ‖E‖ ≤ 4ε‖X‖. The correction equation is solved by the sign iteration, or, when
/// A_cl is numerically not Hurwitz (an X a rounding away from the stabilising solution), by the
/// Kronecker form up to [`crate::lyap::MAX_KRONECKER_N`]; a correction that neither solves is an
/// error, and so is the cap reached ([`AdpError::NotConverged`] with the last ‖E‖/‖X‖).
/// Returns the number of accepted corrections.
fn refine_twofold(data: &TwofoldData<'_>, A: MatRef<'_, f64>, G: MatRef<'_, f64>, x: &mut Mat<f64>) -> Result<usize, AdpError> {
    let n = A.nrows();
    let mut last = f64::INFINITY;
    for step in 0..MAX_TWOFOLD_STEPS {
        let res = data.residual(&col_major(x.as_ref()), n);
        let acl = A - G * &*x;
        let res = MatRef::from_column_major_slice(&res, n, n);
        let e = match sign_lyap(acl.as_ref(), res) {
            Ok((e, _)) => e,
            Err(_) if n <= crate::lyap::MAX_KRONECKER_N => crate::lyap::lyap(acl.as_ref(), res)?.P,
            Err(e) => return Err(e),
        };
        let en = e.norm_l2();
        if !(en < last) {
            return Ok(step);
        }
        *x = symmetrize((&*x + &e).as_ref());
        last = en;
        if en <= 4.0 * f64::EPSILON * x.norm_l2() {
            return Ok(step + 1);
        }
    }
    Err(AdpError::NotConverged {
        method: "CARE twofold refinement (last ‖E‖/‖X‖)",
        iterations: MAX_TWOFOLD_STEPS,
        residual: last / x.norm_l2(),
        tolerance: 4.0 * f64::EPSILON,
    })
}

/// The sign of the column-major n2 × n2 Hamiltonian `z` by the shared scaled Newton
/// iteration ([`crate::sign`]); a Z_k singular to 1e2·ε in its LU pivots is
/// [`AdpError::ImaginaryAxisEigenvalues`].
fn sign(mut z: Vec<f64>, n2: usize) -> Result<(Vec<f64>, SignRun), AdpError> {
    match newton_sign(&mut z, n2, 1e2 * f64::EPSILON, Limit::Unknown, |_, _, _| {}) {
        Ok(run) => Ok((z, run)),
        Err(SignFailure::Singular { iterations, change }) => Err(AdpError::ImaginaryAxisEigenvalues { iterations, change }),
        Err(SignFailure::Cap { change, tolerance }) => {
            Err(AdpError::NotConverged { method: "CARE sign iteration", iterations: sign::MAX_ITERATIONS, residual: change, tolerance })
        }
    }
}

/// PBH test: every eigenvalue λ of A with Re λ ≥ 0 must have rank [A − λI, B] = n.
/// The complex test is done on the real 2n × 2(n+m) embedding; the threshold is
/// 1e-13·max(1, ‖[A B]‖_F) on the smallest singular value.
fn pbh_stabilisable(A: MatRef<'_, f64>, B: MatRef<'_, f64>) -> Result<(), AdpError> {
    let n = A.nrows();
    let m = B.ncols();
    let ev = kernels::eigenvalues_of(A, "eigenvalues of A")?;
    let scale = (A.norm_l2().powi(2) + B.norm_l2().powi(2)).sqrt().max(1.0);
    for &(a, b) in ev.iter().filter(|z| z.0 >= 0.0) {
        let mut e = Mat::<f64>::zeros(2 * n, 2 * (n + m));
        for i in 0..n {
            for j in 0..n {
                let d = if i == j { 1.0 } else { 0.0 };
                e[(i, j)] = A[(i, j)] - a * d;
                e[(i + n, j + n)] = A[(i, j)] - a * d;
                e[(i, j + n)] = b * d;
                e[(i + n, j)] = -b * d;
            }
            for j in 0..m {
                e[(i, 2 * n + j)] = B[(i, j)];
                e[(i + n, 2 * n + m + j)] = B[(i, j)];
            }
        }
        let sv = e.singular_values().map_err(|_| AdpError::Decomposition { what: "PBH singular values" })?;
        let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
        if smin < 1e-13 * scale {
            return Err(AdpError::NotStabilisable { re: a, im: b, sigma_min: smin / scale });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! The steps of `care` one by one, each against a second computation.
    use super::*;
    use crate::radp::SplitMix64;

    fn random(rng: &mut SplitMix64, r: usize, c: usize) -> Mat<f64> {
        Mat::from_fn(r, c, |_, _| rng.next_f64() - 0.5)
    }

    /// A seeded stable A (shifted left of its spectral abscissa) of order n.
    fn stable(rng: &mut SplitMix64, n: usize) -> Mat<f64> {
        let a = random(rng, n, n);
        let shift = crate::check::max_real_eig(a.as_ref()).unwrap() + 0.5;
        Mat::from_fn(n, n, |i, j| a[(i, j)] - if i == j { shift } else { 0.0 })
    }

    /// ‖L⁻¹‖₁ of L(E) = AᵀE + EA, exactly: the largest column sum of |K⁻¹|, K = I⊗Aᵀ + Aᵀ⊗I.
    fn exact_inverse_norm(a: &Mat<f64>) -> f64 {
        let n = a.nrows();
        let k = Mat::from_fn(n * n, n * n, |r, c| {
            let (i, j, p, q) = (r % n, r / n, c % n, c / n);
            // vec index r = i + j n: (AᵀE + EA)_ij = Σ_p A_pi E_pj + Σ_q E_iq A_qj.
            (if j == q { a[(p, i)] } else { 0.0 }) + (if i == p { a[(q, j)] } else { 0.0 })
        });
        let kinv = k.partial_piv_lu().inverse();
        (0..n * n).map(|c| (0..n * n).map(|r| kinv[(r, c)].abs()).sum::<f64>()).fold(0.0, f64::max)
    }

    #[test]
    fn lyapunov_inverse_norm_against_the_kronecker_inverse() {
        // Up to order 4 the norm is computed column by column: equal to the Kronecker inverse's
        // largest column sum up to the solves' round-off (1e-12 relative). Beyond, Hager's
        // estimate is a lower bound; on these 10 seeded operators of order 5-6 the worst
        // estimate/exact measured is 0.286 (printed by the test), within the factor 10 that Higham
        // (Accuracy and Stability, §15.3) gives as the practical worst case; the test holds it
        // at 0.25, just below the measured worst.
        let mut rng = SplitMix64::new(41);
        let mut worst: f64 = 1.0;
        for n in 1..=6 {
            for _ in 0..5 {
                let a = stable(&mut rng, n);
                let (est, exact) = (lyap_inverse_norm(a.as_ref()).unwrap(), exact_inverse_norm(&a));
                if n <= EXACT_INVERSE_NORM_MAX_N {
                    assert!((est - exact).abs() <= 1e-12 * exact, "n = {n}: {est} vs exact {exact}");
                } else {
                    assert!(est <= exact * (1.0 + 1e-12) && est >= 0.25 * exact, "n = {n}: estimate {est} vs exact {exact}");
                    worst = worst.min(est / exact);
                }
            }
        }
        eprintln!("Hager's estimate, orders 5-6: worst estimate/exact = {worst:.4}");
    }

    #[test]
    fn residual_buffers_match_the_residual_in_faer() {
        // AᵀX + XA − XGX + Q entry by entry, and its Frobenius norm (same sums: 1e-13 relative).
        let mut rng = SplitMix64::new(43);
        for n in [1, 2, 3, 5] {
            let (a, x0, g0, q0) = (random(&mut rng, n, n), random(&mut rng, n, n), random(&mut rng, n, n), random(&mut rng, n, n));
            let (x, g, q) = (&x0 + x0.transpose(), &g0 * g0.transpose(), &q0 + q0.transpose());
            let reference = a.transpose() * &x + &x * &a - &x * &g * &x + &q;
            let mut work = ResidualWork::new(n);
            let (ac, gc, qc, xc) = (col_major(a.as_ref()), col_major(g.as_ref()), col_major(q.as_ref()), col_major(x.as_ref()));
            let m = work.residual_matrix(&ac, &gc, &qc, &xc, n);
            for j in 0..n {
                for i in 0..n {
                    assert!((m[i + j * n] - reference[(i, j)]).abs() <= 1e-13 * (1.0 + reference.norm_l2()), "({i}, {j})");
                }
            }
            let norm = work.residual(&ac, &gc, &qc, &xc, n);
            assert!((norm - reference.norm_l2()).abs() <= 1e-13 * (1.0 + reference.norm_l2()));
        }
    }

    #[test]
    fn newton_refinement_recovers_a_perturbed_solution() {
        // X* of a seeded stabilisable problem, perturbed by 1e-4: Newton converges
        // quadratically back to X* in a few steps (to the round-off of X*, 1e-12 relative).
        let mut rng = SplitMix64::new(47);
        let n = 4;
        let (a, b) = (random(&mut rng, n, n), random(&mut rng, n, 2));
        let (q, r) = (Mat::<f64>::identity(n, n), Mat::<f64>::identity(2, 2));
        let exact = care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap().X;
        let p = Problem::new(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref());
        let mut start = col_major(exact.as_ref());
        for (k, v) in start.iter_mut().enumerate() {
            *v += 1e-4 * ((k % n) + (k / n)) as f64; // symmetric
        }
        let mut work = ResidualWork::new(n);
        let res0 = work.residual(&p.a, &p.g, &p.q, &start, n);
        let (qn, an, gn) = (kernels::norm(&p.q), kernels::norm(&p.a), kernels::norm(&p.g));
        let scale = |xn: f64| qn + 2.0 * an * xn + xn * xn * gn;
        let d = NewtonData { p: &p, round_off: n as f64 * f64::EPSILON, scale: &scale };
        let (steps, (x, res)) = newton_refine(&d, &mut work, start, res0).unwrap();
        assert!((2..=MAX_NEWTON_STEPS).contains(&steps), "{steps} steps");
        assert!(res < 1e-10 * res0, "{res} vs {res0}");
        let err = (MatRef::from_column_major_slice(&x, n, n) - &exact).norm_l2() / exact.norm_l2();
        assert!(err < 1e-12, "{err}");
    }

    #[test]
    fn residual_rounding_bound_entry_by_entry() {
        // γ_(n+3) Σ_ij (|Q| + |Aᵀ||X| + |X||A| + |X||G||X|)_ij, written out with plain loops
        // (a second implementation of the same sum; 1e-13 relative for its reordering).
        let mut rng = SplitMix64::new(53);
        let n = 3;
        let (a, g, q, x) = (random(&mut rng, n, n), random(&mut rng, n, n), random(&mut rng, n, n), random(&mut rng, n, n));
        let mut total = 0.0;
        for i in 0..n {
            for j in 0..n {
                let mut t = q[(i, j)].abs();
                for k in 0..n {
                    t += a[(k, i)].abs() * x[(k, j)].abs() + x[(i, k)].abs() * a[(k, j)].abs();
                    for l in 0..n {
                        t += x[(i, k)].abs() * g[(k, l)].abs() * x[(l, j)].abs();
                    }
                }
                total += t;
            }
        }
        let k = (n + 3) as f64 * f64::EPSILON;
        let want = k / (1.0 - k) * total;
        let got = residual_rounding(a.as_ref(), g.as_ref(), q.as_ref(), x.as_ref());
        assert!((got - want).abs() <= 1e-13 * want, "{got} vs {want}");
    }

    #[test]
    fn forward_error_is_the_inverse_norm_times_the_residual() {
        // ‖L⁻¹‖₁ (‖vec Res‖₁ + rounding)/‖vec X‖₁ with a residual ‖Res‖ far above ‖X‖ (so that
        // no other combination of the three agrees).
        let mut rng = SplitMix64::new(59);
        let acl = stable(&mut rng, 2);
        let x = Mat::from_fn(2, 2, |i, j| if i == j { 1e-3 } else { 0.0 });
        let res = [1.0, -2.0, 0.5, 3.0];
        let got = forward_error(acl.as_ref(), &res, 0.25, x.as_ref()).unwrap();
        let want = exact_inverse_norm(&acl) * (6.5 + 0.25) / 2e-3;
        assert!((got - want).abs() <= 1e-12 * want, "{got} vs {want}");
        assert_eq!(forward_error(acl.as_ref(), &[0.0; 4], 0.0, x.as_ref()).unwrap(), 0.0);
    }

    #[test]
    fn pbh_names_the_uncontrollable_unstable_mode() {
        let m = |r: usize, c: usize, v: &[f64]| Mat::from_fn(r, c, |i, j| v[i * c + j]);
        // A real unstable mode (λ = 1) that B does not reach.
        let (a, b) = (m(2, 2, &[1.0, 0.0, 0.0, -1.0]), m(2, 1, &[0.0, 1.0]));
        assert!(
            matches!(pbh_stabilisable(a.as_ref(), b.as_ref()), Err(AdpError::NotStabilisable { re, im, .. }) if re == 1.0 && im == 0.0)
        );
        // An unstable complex pair 0.1 ± i, unreachable, with two inputs on the stable mode.
        let a = m(3, 3, &[0.1, 1.0, 0.0, -1.0, 0.1, 0.0, 0.0, 0.0, -1.0]);
        let b = m(3, 2, &[0.0, 0.0, 0.0, 0.0, 1.0, 1.0]);
        let e = pbh_stabilisable(a.as_ref(), b.as_ref());
        assert!(
            matches!(e, Err(AdpError::NotStabilisable { re, im, .. }) if (re - 0.1).abs() < 1e-12 && (im.abs() - 1.0).abs() < 1e-12),
            "{e:?}"
        );
        assert!(matches!(
            care(a.as_ref(), b.as_ref(), Mat::<f64>::identity(3, 3).as_ref(), Mat::<f64>::identity(2, 2).as_ref()),
            Err(AdpError::NotStabilisable { .. })
        ));
        // Stabilisable: the unstable modes reached (through either input), the stable one not.
        let b = m(3, 2, &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        assert!(pbh_stabilisable(a.as_ref(), b.as_ref()).is_ok());
        let b = m(3, 2, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(pbh_stabilisable(a.as_ref(), b.as_ref()).is_ok());
        // Large entries: the threshold scales with ‖[A B]‖, so a reachable mode stays reachable.
        let a = m(2, 2, &[1e6, 0.0, 0.0, -1e6]);
        let b = m(2, 1, &[1.0, 0.0]);
        assert!(pbh_stabilisable(a.as_ref(), b.as_ref()).is_ok());
    }
}
