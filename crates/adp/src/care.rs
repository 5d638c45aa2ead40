//! The continuous algebraic Riccati equation AᵀX + XA − XBR⁻¹BᵀX + Q = 0 (eq. (14)).

use crate::AdpError;
use crate::check::{finite, shape, square, symmetric_definite, symmetrize};
use crate::dense::{self, col_major, symmetrize_in_place};
use crate::lyap::sign_lyap;
use crate::twofold::Acc;
use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;
use faer::{Mat, MatRef};

const MAX_SIGN_ITERATIONS: usize = 100;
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
    /// |max Re λ(A − BK)| < `twofold_below` · max |λ(A − BK)|. 0 never refines, +∞ always.
    ///
    /// Default 1e-4. There the slowest closed-loop mode is over 10⁴ times slower than the
    /// fastest, and the closed-loop Lyapunov operator amplifies the residual's rounding by at
    /// least as much. Of the CAREX cases only 2.4 (7e-8) is below it; the next is 1.5 (2e-3),
    /// and the seeded random problems of the benches lie at 0.03-0.2. Those cases therefore pay
    /// nothing.
    pub twofold_below: f64,
}

impl Default for CareOptions {
    fn default() -> Self {
        Self { twofold_below: 1e-4 }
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
    /// Iterations of the Hamiltonian sign function.
    pub sign_iterations: usize,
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
    let m = B.ncols();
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
    let q = symmetrize(Q);
    let r = symmetrize(R);
    let rinv = r.partial_piv_lu().inverse();
    let g = symmetrize((B * &rinv * B.transpose()).as_ref());
    // The O(n³) work runs on column-major buffers through `dense` (faer beyond its sizes).
    let (a, gc, qc) = (col_major(A), col_major(g.as_ref()), col_major(q.as_ref()));

    // Hamiltonian and its sign.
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
    let (w, sign_iterations) = sign(z, n2)?;
    // The stable invariant subspace: [W12; W22 + I]X = −[W11 + I; W21].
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
    let (rmax, rmin) = if n2 <= dense::MAX_SMALL {
        dense::pivoted_lstsq(&mut lhs, &mut rhs, &mut x, n2, n)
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
    let mut work = ResidualWork::new(n);
    let mut res = work.residual(&a, &gc, &qc, &x, n);
    let (qn, an, gn) = (dense::norm(&qc), dense::norm(&a), dense::norm(&gc));
    let scale = |xn: f64| qn + 2.0 * an * xn + xn * xn * gn;
    // Newton-Kleinman refinement, unless the residual is already at round-off level (n·ε of the
    // normalising scale), where a Newton step cannot improve it.
    let round_off = n as f64 * f64::EPSILON;
    let mut newton_steps = 0;
    for _ in 0..MAX_NEWTON_STEPS {
        if res <= round_off * scale(dense::norm(&x)) {
            break;
        }
        let xm = MatRef::from_column_major_slice(&x, n, n);
        let k = &rinv * B.transpose() * xm;
        let acl = A - B * &k;
        let qk = &q + k.transpose() * &r * &k;
        // The sign-function Lyapunov solve fails (rather than returning a wrong P) when A − BK is
        // not Hurwitz, so no separate eigenvalue check is needed here.
        let Ok((p, _)) = sign_lyap(acl.as_ref(), qk.as_ref()) else { break };
        let mut xn = col_major(p.as_ref());
        symmetrize_in_place(&mut xn, n);
        let rn = work.residual(&a, &gc, &qc, &xn, n);
        if rn < res {
            let improvement = rn / res;
            x = xn;
            res = rn;
            newton_steps += 1;
            if improvement > 0.5 {
                break;
            }
        } else {
            break;
        }
    }
    let mut x = Mat::from_fn(n, n, |i, j| x[i + j * n]);
    // K = R⁻¹BᵀX, the eigenvalues of A − BK and their max real part.
    type ClosedLoop = (Mat<f64>, Vec<(f64, f64)>, f64);
    let closed_loop = |x: &Mat<f64>| -> Result<ClosedLoop, AdpError> {
        let k = &rinv * B.transpose() * x;
        let ev = dense::eigenvalues_of((A - B * &k).as_ref(), "closed-loop eigenvalues")?;
        let max_real = ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
        Ok((k, ev, max_real))
    };
    let (mut k, mut closed_loop_eigenvalues, mut closed_loop_max_real) = closed_loop(&x)?;
    // A residual at round-off level guarantees a small error only when the closed-loop
    // Lyapunov operator L(E) = A_clᵀE + EA_cl is well conditioned; ‖L⁻¹‖ ≥ 1/(2|max Re λ(A_cl)|).
    // Near the imaginary axis (relative to the spectrum), refine with the residual in twice the
    // working precision.
    let radius = closed_loop_eigenvalues.iter().map(|e| e.0.hypot(e.1)).fold(0.0f64, f64::max);
    let mut twofold_steps = 0;
    if closed_loop_max_real < 0.0 && closed_loop_max_real.abs() < opts.twofold_below * radius {
        let data = TwofoldData { a: &a, b: col_major(B), w: col_major(rinv.as_ref()), q: &qc, m: B.ncols() };
        twofold_steps = refine_twofold(&data, A, g.as_ref(), &mut x);
        if twofold_steps > 0 {
            res = work.residual(&a, &gc, &qc, &col_major(x.as_ref()), n);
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
    Ok(CareSolution {
        relative_residual: if xn == 0.0 { res } else { res / xn },
        normalised_residual,
        X: x,
        K: k,
        closed_loop_eigenvalues,
        closed_loop_max_real,
        subspace_condition,
        sign_iterations,
        newton_steps,
        twofold_steps,
    })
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
        dense::square_product(&mut self.s, a, x, n, true);
        dense::square_product(&mut self.y, g, x, n, false);
        dense::square_product(&mut self.xgx, x, &self.y, n, true);
        let mut sum = 0.0;
        for j in 0..n {
            for i in 0..n {
                let v = self.s[i + j * n] + self.s[j + i * n] - self.xgx[i + j * n] + q[i + j * n];
                sum += v * v;
            }
        }
        sum.sqrt()
    }
}

/// The data of the twofold residual, column-major: A (n × n), B (n × m), W = R⁻¹ (m × m), Q.
struct TwofoldData<'a> {
    a: &'a [f64],
    b: Vec<f64>,
    w: Vec<f64>,
    q: &'a [f64],
    m: usize,
}

impl TwofoldData<'_> {
    /// Res(X) = Q + AᵀX + XA − (XB)W(XB)ᵀ for symmetric X, each entry summed in twice the
    /// working precision ([`twofold::Acc`]) and rounded once. XB and (XB)W are carried as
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
/// ‖E‖ decreases; the loop stops once ‖E‖ ≤ 4ε‖X‖. Returns the number of accepted corrections.
fn refine_twofold(data: &TwofoldData<'_>, A: MatRef<'_, f64>, G: MatRef<'_, f64>, x: &mut Mat<f64>) -> usize {
    let n = A.nrows();
    let mut last = f64::INFINITY;
    for step in 0..MAX_TWOFOLD_STEPS {
        let res = data.residual(&col_major(x.as_ref()), n);
        let acl = A - G * &*x;
        let Ok((e, _)) = sign_lyap(acl.as_ref(), MatRef::from_column_major_slice(&res, n, n)) else { return step };
        let en = e.norm_l2();
        if !(en < last) {
            return step;
        }
        *x = symmetrize((&*x + &e).as_ref());
        last = en;
        if en <= 4.0 * f64::EPSILON * x.norm_l2() {
            return step + 1;
        }
    }
    MAX_TWOFOLD_STEPS
}

/// The matrix sign function of the column-major n2 × n2 `z` by the scaled Newton iteration.
fn sign(mut z: Vec<f64>, n2: usize) -> Result<(Vec<f64>, usize), AdpError> {
    let mut zinv = vec![0.0; n2 * n2];
    let mut work = Vec::new();
    let mut change = f64::INFINITY;
    for it in 1..=MAX_SIGN_ITERATIONS {
        let lu = dense::inverse_into(&z, n2, &mut zinv, &mut work);
        if !(lu.umin > lu.umax * 1e2 * f64::EPSILON) {
            return Err(AdpError::ImaginaryAxisEigenvalues { iterations: it, change });
        }
        // Determinant scaling while far from convergence, plain Newton near it.
        let c = if change > 1e-2 { (lu.log_abs_det / n2 as f64).exp() } else { 1.0 };
        // Z ← (Z/c + cZ⁻¹)/2 in place, with ‖Z_new − Z‖_F and ‖Z_new‖_F in the same pass (the
        // iterates are O(‖H‖), far from overflow in their squares for any finite CAREX-like data;
        // a non-finite sum is caught by the stopping test, which it fails).
        let (a, b) = (0.5 / c, 0.5 * c);
        let (mut diff2, mut next2) = (0.0, 0.0);
        for (zv, iv) in z.iter_mut().zip(&zinv) {
            let next = *zv * a + iv * b;
            diff2 += (next - *zv) * (next - *zv);
            next2 += next * next;
            *zv = next;
        }
        change = (diff2 / next2).sqrt();
        if !change.is_finite() {
            return Err(AdpError::ImaginaryAxisEigenvalues { iterations: it, change });
        }
        if change < 1e-14 * n2 as f64 {
            return Ok((z, it));
        }
    }
    // The cap reached: not converged, whatever the last change (no iterate is accepted as if
    // it had met the stopping rule).
    Err(AdpError::NotConverged {
        method: "CARE sign iteration",
        iterations: MAX_SIGN_ITERATIONS,
        residual: change,
        tolerance: 1e-14 * n2 as f64,
    })
}

/// PBH test: every eigenvalue λ of A with Re λ ≥ 0 must have rank [A − λI, B] = n.
/// The complex test is done on the real 2n × 2(n+m) embedding; the threshold is
/// 1e-13·max(1, ‖[A B]‖_F) on the smallest singular value.
fn pbh_stabilisable(A: MatRef<'_, f64>, B: MatRef<'_, f64>) -> Result<(), AdpError> {
    let n = A.nrows();
    let m = B.ncols();
    let ev = dense::eigenvalues_of(A, "eigenvalues of A")?;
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
