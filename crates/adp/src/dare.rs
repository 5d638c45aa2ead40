//! The discrete algebraic Riccati equation, with the cross term S and the descriptor E
//! (DESIGN.md §19; scipy's `solve_discrete_are(a, b, q, r, e, s)` conventions):
//!
//! AᵀXA − EᵀXE − (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ) + Q = 0, K = (R + BᵀXB)⁻¹(BᵀXA + Sᵀ),
//!
//! E = I and S = 0 when omitted. The stabilising solution makes every generalised eigenvalue of
//! (A − BK, E) lie strictly inside the unit circle.

use crate::AdpError;
use crate::check::{finite, symmetric_definite};
use crate::condition::{self, Kind, SteinInverse};
use crate::general::norm1;
use faer::Mat;
use faer::MatRef;
use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;

/// The normalised residual of a returned DARE solution is at most this · n · ε (as for
/// [`crate::care`]).
pub const DARE_RESIDUAL_BOUND_PER_N_EPS: f64 = crate::RESIDUAL_BOUND_PER_N_EPS;

/// Options of [`dare_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DareOptions {
    /// Cap on the doubling steps (each doubles the number of closed-loop powers summed; reaching
    /// it is [`AdpError::NotConverged`]). Default 64.
    pub max_doublings: usize,
    /// Estimate the forward error of X ([`DareSolution::forward_error`]; default true, +∞ off).
    pub estimate_forward_error: bool,
    /// Estimate the reciprocal condition number ([`DareSolution::rcond`]; default true, NaN off).
    pub estimate_condition: bool,
}

impl Default for DareOptions {
    fn default() -> Self {
        Self { max_doublings: 64, estimate_forward_error: true, estimate_condition: true }
    }
}

/// The stabilising solution of a DARE and what was measured about it.
#[derive(Debug, Clone)]
pub struct DareSolution {
    /// X = Xᵀ, the stabilising solution.
    pub X: Mat<f64>,
    /// K = (R + BᵀXB)⁻¹(BᵀXA + Sᵀ) (u = −Kx).
    pub K: Mat<f64>,
    /// The generalised eigenvalues of (A − BK, E) as (re, im).
    pub closed_loop_eigenvalues: Vec<(f64, f64)>,
    /// Their largest modulus (< 1).
    pub closed_loop_spectral_radius: f64,
    /// ‖Res(X)‖_F / ‖X‖_F.
    pub relative_residual: f64,
    /// ‖Res(X)‖_F / (‖Q‖_F + ‖AᵀXA‖_F + ‖EᵀXE‖_F + ‖(AᵀXB + S)K‖_F): the residual against the
    /// size of the equation's terms.
    pub normalised_residual: f64,
    /// Estimate of ‖X − X_true‖_F/‖X‖_F: ‖Ω⁻¹‖₁ (Ω the closed-loop Stein operator, Hager's
    /// estimate) times the residual and a bound on its rounding, over ‖X‖; with E, times κ₁(E)²
    /// (X = E⁻ᵀYE⁻¹). +∞ when not estimated.
    pub forward_error: f64,
    /// Reciprocal condition estimate of X (crate docs of the condition module: 1/κ with κ =
    /// (‖Q‖‖Ω⁻¹‖ + ‖A‖‖Θ‖ + ‖G‖‖Π‖)/‖X‖, in the manner of SLICOT SB02SD), of the equation
    /// reduced to E = I, S = 0. NaN when not estimated.
    pub rcond: f64,
    /// Doubling steps of the structured doubling algorithm.
    pub doublings: usize,
    /// Newton (Hewer) refinement steps accepted.
    pub newton_steps: usize,
}

/// The DARE AᵀXA − X − AᵀXB(R + BᵀXB)⁻¹BᵀXA + Q = 0 (E = I, S = 0): [`dare_with`] with the
/// default options.
pub fn dare(A: MatRef<'_, f64>, B: MatRef<'_, f64>, Q: MatRef<'_, f64>, R: MatRef<'_, f64>) -> Result<DareSolution, AdpError> {
    dare_with(A, B, Q, R, None, None, &DareOptions::default())
}

/// Solves the generalised DARE (module docs) for its stabilising solution.
///
/// Method: E is factored out (Ã = E⁻¹A, B̃ = E⁻¹B; the equation in Y = EᵀXE is the standard
/// one), the cross term is absorbed (Â = Ã − B̃R⁻¹Sᵀ, Q̂ = Q − SR⁻¹Sᵀ, the same Y), the
/// standard DARE X = ÂᵀX(I + GX)⁻¹Â + Q̂, G = B̃R⁻¹B̃ᵀ, is solved by the structured doubling
/// algorithm (Chu, Fan & Lin 2005; quadratic convergence when the closed loop is Schur stable),
/// then refined by Newton (Hewer) steps while they reduce the residual. X = E⁻ᵀYE⁻¹.
///
/// Checks, each a typed error: shapes; finite entries; Q symmetric; R symmetric positive
/// definite; E invertible (a singular descriptor is refused, `Singular`); the doubling
/// converged; X finite and symmetric; every closed-loop eigenvalue inside the unit circle
/// (`NotSchurStable`); the residual of the original equation at most
/// [`DARE_RESIDUAL_BOUND_PER_N_EPS`]·n·ε relative to its terms.
#[allow(clippy::too_many_arguments)]
pub fn dare_with(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    E: Option<MatRef<'_, f64>>,
    S: Option<MatRef<'_, f64>>,
    opts: &DareOptions,
) -> Result<DareSolution, AdpError> {
    if opts.max_doublings == 0 {
        return Err(AdpError::InvalidParameter { name: "max_doublings", value: 0.0, expected: "an integer >= 1" });
    }
    let reduced = crate::general::reduce(A, B, Q, R, E, S)?;
    let (a, b, q, r) = (&reduced.a, &reduced.b, &reduced.q, &reduced.r);
    let n = a.nrows();
    let rinv = r.partial_piv_lu().inverse();
    let g = crate::check::symmetrize((b * &rinv * b.transpose()).as_ref());
    let (mut y, doublings) = doubling(a, &g, q, opts.max_doublings)?;
    // Newton (Hewer) steps on the reduced equation while they reduce its residual.
    let mut res = reduced_residual(a, b, q, r, &y);
    let mut newton_steps = 0;
    for _ in 0..4 {
        let Ok(next) = hewer_step(a, b, q, r, &y) else { break };
        let next_res = reduced_residual(a, b, q, r, &next);
        if !(next_res < res) {
            break;
        }
        (y, res) = (next, next_res);
        newton_steps += 1;
    }
    finite("X (the DARE solution)", y.as_ref())?;
    let a_cl_reduced = {
        let k = reduced_gain(a, b, r, &y)?;
        a - b * &k
    };
    // Back to the original data: X, K, the closed loop, the residual of the original equation.
    let x = reduced.solution(&y);
    let k = original_gain(A, B, R, S, &x)?;
    let ev = crate::general::closed_loop_eigenvalues(A, B, E, &k)?;
    let radius = ev.iter().map(|e| e.0.hypot(e.1)).fold(0.0f64, f64::max);
    if !(radius < 1.0) {
        return Err(AdpError::NotSchurStable { name: "the DARE solution's gain", spectral_radius: radius });
    }
    let (res_norm, scale) = original_residual(A, B, Q, E, S, &x, &k);
    let normalised_residual = if scale > 0.0 { res_norm / scale } else { res_norm };
    let bound = DARE_RESIDUAL_BOUND_PER_N_EPS * (n.max(1) as f64) * f64::EPSILON;
    if !(normalised_residual <= bound) {
        return Err(AdpError::ResidualTooLarge { what: "DARE solution", residual: normalised_residual, bound });
    }
    let xn = x.norm_l2();
    let relative_residual = if xn > 0.0 { res_norm / xn } else { res_norm };
    let inner = SteinInverse::new(&a_cl_reduced);
    let mut omega_inv = f64::NAN;
    let rcond = if opts.estimate_condition {
        let c = condition::condition(&inner, Kind::Discrete, &y, &a_cl_reduced, (q.norm_l2(), a.norm_l2(), g.norm_l2()))?;
        omega_inv = c.omega_inv;
        c.rcond
    } else {
        f64::NAN
    };
    let forward_error = if opts.estimate_forward_error {
        if omega_inv.is_nan() {
            omega_inv = condition::hager_norm1(&inner)?;
        }
        let yn1 = norm1(y.as_ref());
        // The rounding of the residual's terms (as SB02SD bounds it): n ε times their sizes.
        let round = (n.max(1) as f64) * f64::EPSILON * (norm1(q.as_ref()) + 2.0 * norm1((a.transpose() * &y * a).as_ref()) + yn1);
        let fe = if yn1 > 0.0 { omega_inv * (res * yn1 + round) / yn1 } else { 0.0 };
        fe * reduced.e_condition_squared
    } else {
        f64::INFINITY
    };
    Ok(DareSolution {
        X: x,
        K: k,
        closed_loop_eigenvalues: ev,
        closed_loop_spectral_radius: radius,
        relative_residual,
        normalised_residual,
        forward_error,
        rcond,
        doublings,
        newton_steps,
    })
}

/// The structured doubling algorithm for X = AᵀX(I + GX)⁻¹A + Q: H_k → X.
fn doubling(a: &Mat<f64>, g: &Mat<f64>, q: &Mat<f64>, cap: usize) -> Result<(Mat<f64>, usize), AdpError> {
    let n = a.nrows();
    let (mut ak, mut gk, mut hk) = (a.clone(), g.clone(), q.clone());
    let tol = (n.max(1) as f64) * f64::EPSILON;
    let mut change = f64::INFINITY;
    for k in 1..=cap {
        let w = Mat::<f64>::identity(n, n) + &gk * &hk;
        let lu = w.partial_piv_lu();
        let t1 = lu.solve(&ak);
        let t2 = lu.solve(&gk);
        let a_next = &ak * &t1;
        let g_next = crate::check::symmetrize((&gk + &ak * &t2 * ak.transpose()).as_ref());
        let h_next = crate::check::symmetrize((&hk + ak.transpose() * &hk * &t1).as_ref());
        let hn = h_next.norm_l2();
        if !(hn.is_finite() && g_next.norm_l2().is_finite() && a_next.norm_l2().is_finite()) {
            return Err(AdpError::NotConverged {
                method: "DARE (structured doubling: diverged)",
                iterations: k,
                residual: change,
                tolerance: tol,
            });
        }
        change = (&h_next - &hk).norm_l2() / hn.max(f64::MIN_POSITIVE);
        (ak, gk, hk) = (a_next, g_next, h_next);
        if change <= tol {
            return Ok((hk, k));
        }
    }
    Err(AdpError::NotConverged { method: "DARE (structured doubling)", iterations: cap, residual: change, tolerance: tol })
}

/// K = (R + BᵀXB)⁻¹BᵀXA of the reduced equation.
fn reduced_gain(a: &Mat<f64>, b: &Mat<f64>, r: &Mat<f64>, x: &Mat<f64>) -> Result<Mat<f64>, AdpError> {
    let m = r + b.transpose() * x * b;
    symmetric_definite("R + BᵀXB", crate::check::symmetrize(m.as_ref()).as_ref(), true)?;
    Ok(m.partial_piv_lu().solve(&(b.transpose() * x * a)))
}

/// ‖ÂᵀXÂ − X − ÂᵀXB̃(R + B̃ᵀXB̃)⁻¹B̃ᵀXÂ + Q̂‖_F relative to ‖X‖_F (the refinement's measure).
fn reduced_residual(a: &Mat<f64>, b: &Mat<f64>, q: &Mat<f64>, r: &Mat<f64>, x: &Mat<f64>) -> f64 {
    let m = r + b.transpose() * x * b;
    let axb = a.transpose() * x * b;
    let res = a.transpose() * x * a - x - &axb * m.partial_piv_lu().solve(&axb.transpose()) + q;
    res.norm_l2() / x.norm_l2().max(f64::MIN_POSITIVE)
}

/// One Newton (Hewer) step: K from X, then X⁺ − A_clᵀX⁺A_cl = Q + KᵀRK.
fn hewer_step(a: &Mat<f64>, b: &Mat<f64>, q: &Mat<f64>, r: &Mat<f64>, x: &Mat<f64>) -> Result<Mat<f64>, AdpError> {
    let k = reduced_gain(a, b, r, x)?;
    let a_cl = a - b * &k;
    let w = crate::check::symmetrize((q + k.transpose() * r * &k).as_ref());
    Ok(crate::check::symmetrize(condition::stein(&a_cl, &w)?.as_ref()))
}

/// K = (R + BᵀXB)⁻¹(BᵀXA + Sᵀ) of the original data.
fn original_gain(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    S: Option<MatRef<'_, f64>>,
    x: &Mat<f64>,
) -> Result<Mat<f64>, AdpError> {
    let m = R + B.transpose() * x * B;
    let mut rhs = B.transpose() * x * A;
    if let Some(s) = S {
        rhs += s.transpose();
    }
    let k = m.partial_piv_lu().solve(&rhs);
    finite("K (the DARE gain)", k.as_ref())?;
    Ok(k)
}

/// ‖Res(X)‖_F of the original equation and the sum of its terms' norms.
#[allow(clippy::too_many_arguments)]
fn original_residual(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    E: Option<MatRef<'_, f64>>,
    S: Option<MatRef<'_, f64>>,
    x: &Mat<f64>,
    k: &Mat<f64>,
) -> (f64, f64) {
    let axa = A.transpose() * x * A;
    let exe = match E {
        Some(e) => e.transpose() * x * e,
        None => x.clone(),
    };
    let mut axb_s = A.transpose() * x * B;
    if let Some(s) = S {
        axb_s += s;
    }
    // (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ) = (AᵀXB + S)K.
    let cross = &axb_s * k;
    let res = &axa - &exe - &cross + Q;
    (res.norm_l2(), Q.norm_l2() + axa.norm_l2() + exe.norm_l2() + cross.norm_l2())
}
