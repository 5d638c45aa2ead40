//! The continuous algebraic Riccati equation AᵀX + XA − XBR⁻¹BᵀX + Q = 0 (eq. (14)).

use crate::AdpError;
use crate::check::{finite, shape, square, symmetric_definite, symmetrize};
use crate::dense;
use crate::lyap::sign_lyap;
use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;
use faer::{Mat, MatRef};

const MAX_SIGN_ITERATIONS: usize = 100;
const MAX_NEWTON_STEPS: usize = 6;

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
}

/// Solves the CARE for its stabilising solution.
///
/// Method: the matrix sign function of the Hamiltonian H = [A, −G; −Q, −Aᵀ] by the Newton
/// iteration with determinant scaling (Roberts 1980, Byers 1987; only LU is needed), the stable
/// invariant subspace from W = sign(H) by column-pivoted QR least squares, then Newton-Kleinman
/// refinement steps (each one [`lyap`]) while they reduce the residual.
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
    solve(A, B, Q, R).map_err(|e| match e {
        AdpError::ImaginaryAxisEigenvalues { .. } | AdpError::Singular { .. } | AdpError::NotStabilising { .. } => {
            pbh_stabilisable(A, B).err().unwrap_or(e)
        }
        other => other,
    })
}

fn solve(A: MatRef<'_, f64>, B: MatRef<'_, f64>, Q: MatRef<'_, f64>, R: MatRef<'_, f64>) -> Result<CareSolution, AdpError> {
    let n = A.nrows();
    let q = symmetrize(Q);
    let r = symmetrize(R);
    let rinv = r.partial_piv_lu().inverse();
    let g = symmetrize((B * &rinv * B.transpose()).as_ref());

    // Hamiltonian (column-major) and its sign.
    let n2 = 2 * n;
    let mut z = vec![0.0; n2 * n2];
    for j in 0..n {
        for i in 0..n {
            z[i + j * n2] = A[(i, j)];
            z[i + (j + n) * n2] = -g[(i, j)];
            z[i + n + j * n2] = -q[(i, j)];
            z[i + n + (j + n) * n2] = -A[(j, i)];
        }
    }
    let (w, sign_iterations) = sign(z, n2)?;
    let w = MatRef::from_column_major_slice(&w, n2, n2);
    let mut lhs = Mat::<f64>::zeros(2 * n, n);
    let mut rhs = Mat::<f64>::zeros(2 * n, n);
    for i in 0..n {
        for j in 0..n {
            lhs[(i, j)] = w[(i, j + n)];
            lhs[(i + n, j)] = w[(i + n, j + n)] + if i == j { 1.0 } else { 0.0 };
            rhs[(i, j)] = -(w[(i, j)] + if i == j { 1.0 } else { 0.0 });
            rhs[(i + n, j)] = -w[(i + n, j)];
        }
    }
    let qr = lhs.col_piv_qr();
    let rd = qr.thin_R();
    let (rmax, rmin) = (0..n).fold((0.0f64, f64::INFINITY), |(a, b), i| (a.max(rd[(i, i)].abs()), b.min(rd[(i, i)].abs())));
    let subspace_condition = if rmin == 0.0 { f64::INFINITY } else { rmax / rmin };
    if !(subspace_condition < 1.0 / (1e2 * f64::EPSILON)) {
        return Err(AdpError::Singular { what: "the stable invariant subspace basis [W12; W22 + I]", rcond: 1.0 / subspace_condition });
    }
    let mut x = symmetrize(qr.solve_lstsq(&rhs).as_ref());
    let mut res = riccati_residual(A, g.as_ref(), q.as_ref(), x.as_ref());
    let scale = |x: &Mat<f64>| q.norm_l2() + 2.0 * A.norm_l2() * x.norm_l2() + x.norm_l2().powi(2) * g.norm_l2();
    // Newton-Kleinman refinement, unless the residual is already at round-off level (n·ε of the
    // normalising scale), where a Newton step cannot improve it.
    let round_off = n as f64 * f64::EPSILON;
    let mut newton_steps = 0;
    for _ in 0..MAX_NEWTON_STEPS {
        if res <= round_off * scale(&x) {
            break;
        }
        let k = &rinv * B.transpose() * &x;
        let acl = A - B * &k;
        let qk = &q + k.transpose() * &r * &k;
        // The sign-function Lyapunov solve fails (rather than returning a wrong P) when A − BK is
        // not Hurwitz, so no separate eigenvalue check is needed here.
        let Ok((p, _)) = sign_lyap(acl.as_ref(), qk.as_ref()) else { break };
        let xn = symmetrize(p.as_ref());
        let rn = riccati_residual(A, g.as_ref(), q.as_ref(), xn.as_ref());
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
    let k = &rinv * B.transpose() * &x;
    let acl = A - B * &k;
    let closed_loop_eigenvalues = eigenvalues(acl.as_ref())?;
    let closed_loop_max_real = closed_loop_eigenvalues.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
    if !(closed_loop_max_real < 0.0) {
        return Err(AdpError::NotStabilising { name: "the CARE solution's gain", max_real: closed_loop_max_real });
    }
    let xn = x.norm_l2();
    let den = q.norm_l2() + 2.0 * A.norm_l2() * xn + xn * xn * g.norm_l2();
    Ok(CareSolution {
        relative_residual: if xn == 0.0 { res } else { res / xn },
        normalised_residual: if den == 0.0 { 0.0 } else { res / den },
        X: x,
        K: k,
        closed_loop_eigenvalues,
        closed_loop_max_real,
        subspace_condition,
        sign_iterations,
        newton_steps,
    })
}

/// ‖AᵀX + XA − XGX + Q‖_F.
fn riccati_residual(A: MatRef<'_, f64>, G: MatRef<'_, f64>, Q: MatRef<'_, f64>, X: MatRef<'_, f64>) -> f64 {
    (A.transpose() * X + X * A - X * G * X + Q).norm_l2()
}

/// Eigenvalues (re, im) of a square matrix: the small kernel of [`dense`] up to its size limit
/// (faer if that QR iteration does not converge), faer beyond.
pub(crate) fn eigenvalues(a: MatRef<'_, f64>) -> Result<Vec<(f64, f64)>, AdpError> {
    let n = a.nrows();
    if n <= dense::MAX_SMALL {
        let mut buf: Vec<f64> = (0..n * n).map(|k| a[(k % n, k / n)]).collect();
        if let Some(ev) = dense::eigenvalues(&mut buf, n) {
            return Ok(ev);
        }
    }
    let ev = a.eigenvalues().map_err(|_| AdpError::Decomposition { what: "closed-loop eigenvalues" })?;
    Ok(ev.iter().map(|z| (z.re, z.im)).collect())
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
    if change < 1e-8 {
        // Stagnation at round-off level (typical of badly scaled Hamiltonians): accept, the
        // Newton-Kleinman refinement polishes the result.
        return Ok((z, MAX_SIGN_ITERATIONS));
    }
    Err(AdpError::ImaginaryAxisEigenvalues { iterations: MAX_SIGN_ITERATIONS, change })
}

/// PBH test: every eigenvalue λ of A with Re λ ≥ 0 must have rank [A − λI, B] = n.
/// The complex test is done on the real 2n × 2(n+m) embedding; the threshold is
/// 1e-13·max(1, ‖[A B]‖_F) on the smallest singular value.
fn pbh_stabilisable(A: MatRef<'_, f64>, B: MatRef<'_, f64>) -> Result<(), AdpError> {
    let n = A.nrows();
    let m = B.ncols();
    let ev = A.eigenvalues().map_err(|_| AdpError::Decomposition { what: "eigenvalues of A" })?;
    let scale = (A.norm_l2().powi(2) + B.norm_l2().powi(2)).sqrt().max(1.0);
    for lam in ev.iter().filter(|z| z.re >= 0.0) {
        let (a, b) = (lam.re, lam.im);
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
