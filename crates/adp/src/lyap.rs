//! The continuous Lyapunov equation AᵀP + PA + Q = 0.

use crate::AdpError;
use crate::check::{max_real_eig, shape, square};
use crate::kernels::{self, col_major, symmetrize_in_place};
use crate::sign::{self, Limit, SignFailure, newton_sign};
use faer::prelude::*;
use faer::{Mat, MatRef};

/// Largest n solved by the Kronecker (n² × n²) method when A is not Hurwitz.
pub const MAX_KRONECKER_N: usize = 30;

/// Solution of a Lyapunov equation.
#[derive(Debug, Clone)]
pub struct LyapSolution {
    /// P, symmetric when Q is.
    pub P: Mat<f64>,
    /// ‖AᵀP + PA + Q‖_F / (2‖A‖_F‖P‖_F + ‖Q‖_F).
    pub normalised_residual: f64,
    /// Iterations of the sign method (0 for the Kronecker solve).
    pub iterations: usize,
}

/// Solves AᵀP + PA + Q = 0.
///
/// For Hurwitz A, by the matrix-sign-function iteration with determinant scaling (Roberts 1980;
/// Byers 1987): A_{k+1} = (A_k/c + cA_k⁻¹)/2, Q_{k+1} = (Q_k/c + cA_k⁻ᵀQ_kA_k⁻¹)/2, which keeps
/// A_kᵀP + PA_k + Q_k = 0 invariant while A_k → −I, so P = Q_∞/2. Cost: one LU per iteration.
/// For non-Hurwitz A with n ≤ [`MAX_KRONECKER_N`], by the Kronecker form (I⊗Aᵀ + Aᵀ⊗I)vec P = −vec Q
/// (singular when λ_i + λ_j = 0, reported as [`AdpError::Singular`]).
pub fn lyap(A: MatRef<'_, f64>, Q: MatRef<'_, f64>) -> Result<LyapSolution, AdpError> {
    let n = square("A", A)?;
    shape("Q", Q, n, n)?;
    crate::check::finite("Q", Q)?;
    let max_real = max_real_eig(A)?;
    let (P, iterations) = if max_real < 0.0 {
        sign_lyap(A, Q)?
    } else if n <= MAX_KRONECKER_N {
        (kron_lyap(A, Q)?, 0)
    } else {
        return Err(AdpError::LyapUnsupported { max_real, n, max_kron: MAX_KRONECKER_N });
    };
    // A solution beyond the f64 range (‖Q‖/|λ| overflowing, e.g. an eigenvalue of A near 1e-300)
    // is refused, not returned as ∞.
    crate::check::finite("P (the solution overflows f64)", P.as_ref())?;
    let normalised_residual = lyap_residual(A, Q, P.as_ref());
    if !normalised_residual.is_finite() {
        return Err(AdpError::ResidualTooLarge { what: "Lyapunov solution", residual: normalised_residual, bound: f64::MAX });
    }
    Ok(LyapSolution { P, normalised_residual, iterations })
}

/// ‖AᵀP + PA + Q‖_F / (2‖A‖_F‖P‖_F + ‖Q‖_F).
pub fn lyap_residual(A: MatRef<'_, f64>, Q: MatRef<'_, f64>, P: MatRef<'_, f64>) -> f64 {
    let r = A.transpose() * P + P * A + Q;
    let den = 2.0 * A.norm_l2() * P.norm_l2() + Q.norm_l2();
    if den == 0.0 { 0.0 } else { r.norm_l2() / den }
}

/// The sign-function iteration of [`crate::sign`] on A with Q carried along; fails unless
/// A_k → −I, i.e. unless A is Hurwitz. Runs on column-major buffers with the kernels of
/// [`crate::kernels`] (faer beyond their size limit).
pub(crate) fn sign_lyap(A: MatRef<'_, f64>, Q: MatRef<'_, f64>) -> Result<(Mat<f64>, usize), AdpError> {
    let n = A.nrows();
    let mut a = col_major(A);
    let sym_q = (0..n).all(|j| (0..j).all(|i| Q[(i, j)] == Q[(j, i)]));
    // An exactly symmetric Q keeps its iterates exactly symmetric (re-symmetrised each step).
    let mut q = col_major(Q);
    let (mut qa, mut aqa) = (vec![0.0; n * n], vec![0.0; n * n]);
    // Q ← hQ + gA⁻ᵀQA⁻¹ with the same inverse and weights as A's step, which keeps
    // A_kᵀP + PA_k + Q_k = 0 invariant.
    let carry = |ainv: &[f64], h: f64, g: f64| {
        kernels::square_product(&mut qa, &q, ainv, n, false);
        kernels::square_product(&mut aqa, ainv, &qa, n, true);
        for (qv, mv) in q.iter_mut().zip(&aqa) {
            *qv = *qv * h + mv * g;
        }
        if sym_q {
            symmetrize_in_place(&mut q, n);
        }
    };
    // Only an exactly singular A_k is refused here (a Hurwitz A with a wide spread of time
    // constants has a small pivot ratio and is still solved); the limit is checked below.
    let run = match newton_sign(&mut a, n, 0.0, Limit::MinusIdentity, carry) {
        Ok(run) => run,
        Err(SignFailure::Singular { .. }) => {
            return Err(AdpError::Singular { what: "A_k in the Lyapunov sign iteration", rcond: 0.0 });
        }
        Err(SignFailure::Cap { change, tolerance }) => {
            return Err(AdpError::NotConverged {
                method: "lyap sign iteration",
                iterations: sign::MAX_ITERATIONS,
                residual: change,
                tolerance,
            });
        }
    };
    // Converged or stagnated: to −I only if A is Hurwitz (otherwise to a sign matrix with +1
    // eigenvalues, and P would be wrong). 1e-6 RMS per entry: a converged run is at ~nε; a
    // stagnated one at ~ε/δ for eigenvalues within δ of the axis, refused beyond δ ≈ 1e-10.
    let dist = run.distance_f / (n as f64).sqrt();
    if !(dist <= 1e-6) {
        return Err(AdpError::NotStabilising { name: "A (the Lyapunov sign iteration did not converge to −I)", max_real: f64::NAN });
    }
    // The invariant makes P = Q_∞/2 exact up to round-off.
    Ok((Mat::from_fn(n, n, |i, j| 0.5 * q[i + j * n]), run.iterations))
}

fn kron_lyap(A: MatRef<'_, f64>, Q: MatRef<'_, f64>) -> Result<Mat<f64>, AdpError> {
    let n = A.nrows();
    let nn = n * n;
    // vec(AᵀP + PA) = (I ⊗ Aᵀ + Aᵀ ⊗ I) vec P with column-major vec: index (i, j) → i + j n.
    let mut k = Mat::<f64>::zeros(nn, nn);
    for j in 0..n {
        for i in 0..n {
            let row = i + j * n;
            for l in 0..n {
                // (AᵀP)_ij = Σ_l A_li P_lj ; (PA)_ij = Σ_l P_il A_lj
                k[(row, l + j * n)] += A[(l, i)];
                k[(row, i + l * n)] += A[(l, j)];
            }
        }
    }
    let rhs = Mat::from_fn(nn, 1, |r, _| -Q[(r % n, r / n)]);
    let lu = k.partial_piv_lu();
    let u = lu.U();
    let (mut umax, mut umin) = (0.0f64, f64::INFINITY);
    for i in 0..nn {
        umax = umax.max(u[(i, i)].abs());
        umin = umin.min(u[(i, i)].abs());
    }
    let rcond = if umax == 0.0 { 0.0 } else { umin / umax };
    if rcond < 1e3 * f64::EPSILON {
        return Err(AdpError::Singular { what: "the Kronecker Lyapunov operator (λ_i + λ_j ≈ 0)", rcond });
    }
    let x = lu.solve(&rhs);
    Ok(Mat::from_fn(n, n, |i, j| x[(i + j * n, 0)]))
}
