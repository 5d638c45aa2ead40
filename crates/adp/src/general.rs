//! The descriptor matrix E and the cross term S of both Riccati equations (DESIGN.md §19),
//! reduced to the standard forms that [`crate::care_with`] and the doubling of
//! [`crate::dare_with`] solve:
//!
//! - E (invertible): with Y = EᵀXE, Ã = E⁻¹A and B̃ = E⁻¹B, the generalised CARE
//!   AᵀXE + EᵀXA − (EᵀXB + S)R⁻¹(BᵀXE + Sᵀ) + Q = 0 is the CARE of (Ã, B̃) in Y, and the
//!   generalised DARE AᵀXA − EᵀXE − (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ) + Q = 0 the DARE of
//!   (Ã, B̃) in Y; X = E⁻ᵀYE⁻¹.
//! - S: Â = Ã − B̃R⁻¹Sᵀ and Q̂ = Q − SR⁻¹Sᵀ give an equation without cross term with the same
//!   solution; the gain of the original equation is K = R⁻¹(BᵀXE + Sᵀ) (CARE) or
//!   (R + BᵀXB)⁻¹(BᵀXA + Sᵀ) (DARE). Q̂ may be indefinite (CARE accepts an indefinite Q).
//!
//! A singular E (a descriptor system with infinite eigenvalues) is refused: `Singular`.

use crate::check::{finite, shape, square, symmetric, symmetric_definite, symmetrize};
use crate::{AdpError, CareOptions, CareSolution};
use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;
use faer::{Mat, MatRef};

/// The standard-form data and the way back.
pub(crate) struct Reduced {
    pub a: Mat<f64>,
    pub b: Mat<f64>,
    pub q: Mat<f64>,
    pub r: Mat<f64>,
    e_inv: Option<Mat<f64>>,
    /// κ₁(E)² (1 without E): the factor by which a relative error of Y may grow in X.
    pub e_condition_squared: f64,
}

impl Reduced {
    /// X = E⁻ᵀYE⁻¹ (Y without E).
    pub(crate) fn solution(&self, y: &Mat<f64>) -> Mat<f64> {
        match &self.e_inv {
            Some(ei) => symmetrize((ei.transpose() * y * ei).as_ref()),
            None => y.clone(),
        }
    }
}

/// The induced 1-norm (largest column sum).
pub(crate) fn norm1(m: MatRef<'_, f64>) -> f64 {
    (0..m.ncols()).map(|j| (0..m.nrows()).map(|i| m[(i, j)].abs()).sum::<f64>()).fold(0.0, f64::max)
}

/// Checks the data and reduces them (module docs).
pub(crate) fn reduce(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    E: Option<MatRef<'_, f64>>,
    S: Option<MatRef<'_, f64>>,
) -> Result<Reduced, AdpError> {
    let (n, _) = check_data(A, B, Q, R, E, S)?;
    let (mut a, mut b, mut e_inv, mut kappa2) = (A.to_owned(), B.to_owned(), None, 1.0);
    if let Some(e) = E {
        let inv = e.partial_piv_lu().inverse();
        let kappa = norm1(e) * norm1(inv.as_ref());
        let rcond = if kappa.is_finite() && kappa > 0.0 { 1.0 / kappa } else { 0.0 };
        if !(rcond > (n.max(1) as f64) * f64::EPSILON) {
            return Err(AdpError::Singular { what: "E (a singular descriptor matrix is not supported)", rcond });
        }
        a = &inv * A;
        b = &inv * B;
        e_inv = Some(inv);
        kappa2 = kappa * kappa;
    }
    let mut q = Q.to_owned();
    if let Some(s) = S {
        let rinv = R.partial_piv_lu().inverse();
        a -= &b * &rinv * s.transpose();
        q = symmetrize((Q - s * &rinv * s.transpose()).as_ref());
    }
    Ok(Reduced { a, b, q, r: R.to_owned(), e_inv, e_condition_squared: kappa2 })
}

/// The generalised eigenvalues of (A − BK, E): those of E⁻¹(A − BK) (A − BK without E).
pub(crate) fn closed_loop_eigenvalues(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    E: Option<MatRef<'_, f64>>,
    K: &Mat<f64>,
) -> Result<Vec<(f64, f64)>, AdpError> {
    let acl = A - B * K;
    let m = match E {
        Some(e) => e.partial_piv_lu().solve(&acl),
        None => acl,
    };
    crate::kernels::eigenvalues_of(m.as_ref(), "closed-loop eigenvalues")
}

/// The generalised CARE AᵀXE + EᵀXA − (EᵀXB + S)R⁻¹(BᵀXE + Sᵀ) + Q = 0 (E = I, S = 0 when
/// omitted; scipy's `solve_continuous_are(a, b, q, r, e, s)`), by the reduction of the module
/// docs to [`crate::care_with`], whose method and checks it inherits; then the result is checked
/// again on the original equation: every generalised closed-loop eigenvalue of (A − BK, E) in
/// the open left half-plane, and the residual at most [`crate::RESIDUAL_BOUND_PER_N_EPS`]·n·ε
/// relative to the sizes of its terms. The returned residuals are the original equation's; the
/// forward error is the reduced solution's times κ₁(E)²; `rcond` (of the reduced equation) is
/// estimated when `opts.estimate_condition` is true.
#[allow(clippy::too_many_arguments)]
pub fn care_general(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    E: Option<MatRef<'_, f64>>,
    S: Option<MatRef<'_, f64>>,
    opts: &CareOptions,
) -> Result<CareSolution, AdpError> {
    let red = reduce(A, B, Q, R, E, S)?;
    let n = red.a.nrows();
    let mut sol = crate::care_with(red.a.as_ref(), red.b.as_ref(), red.q.as_ref(), red.r.as_ref(), opts)?;
    if E.is_none() && S.is_none() {
        return Ok(sol);
    }
    let x = red.solution(&sol.X);
    crate::check::finite("X (the CARE solution)", x.as_ref())?;
    // K = R⁻¹(BᵀXE + Sᵀ).
    let xe = match E {
        Some(e) => &x * e,
        None => x.clone(),
    };
    let mut rhs = B.transpose() * &xe;
    if let Some(s) = S {
        rhs += s.transpose();
    }
    let k = R.partial_piv_lu().solve(&rhs);
    let ev = closed_loop_eigenvalues(A, B, E, &k)?;
    let max_real = ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
    if !(max_real < 0.0) {
        return Err(AdpError::NotStabilising { name: "the generalised CARE solution's gain", max_real });
    }
    // Res = AᵀXE + EᵀXA − (EᵀXB + S)K + Q.
    let axe = A.transpose() * &xe;
    let mut exb_s = xe.transpose() * B;
    if let Some(s) = S {
        exb_s += s;
    }
    let cross = &exb_s * &k;
    let res = &axe + axe.transpose() - &cross + Q;
    let scale = Q.norm_l2() + 2.0 * axe.norm_l2() + cross.norm_l2();
    let normalised_residual = if scale > 0.0 { res.norm_l2() / scale } else { res.norm_l2() };
    let bound = crate::RESIDUAL_BOUND_PER_N_EPS * (n.max(1) as f64) * f64::EPSILON;
    if !(normalised_residual <= bound) {
        return Err(AdpError::ResidualTooLarge { what: "generalised CARE solution", residual: normalised_residual, bound });
    }
    let xn = x.norm_l2();
    sol.relative_residual = if xn > 0.0 { res.norm_l2() / xn } else { res.norm_l2() };
    sol.normalised_residual = normalised_residual;
    sol.forward_error *= red.e_condition_squared;
    sol.closed_loop_max_real = max_real;
    sol.closed_loop_eigenvalues = ev;
    sol.X = x;
    sol.K = k;
    Ok(sol)
}

/// The shapes and values a DARE or a generalised CARE accepts (n from A, m from B).
pub(crate) fn check_data(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    E: Option<MatRef<'_, f64>>,
    S: Option<MatRef<'_, f64>>,
) -> Result<(usize, usize), AdpError> {
    let n = square("A", A)?;
    finite("A", A)?;
    let m = B.ncols().max(1);
    shape("B", B, n, m)?;
    finite("B", B)?;
    shape("Q", Q, n, n)?;
    finite("Q", Q)?;
    shape("R", R, m, m)?;
    finite("R", R)?;
    symmetric("Q", Q)?;
    symmetric_definite("R", R, true)?;
    if let Some(e) = E {
        shape("E", e, n, n)?;
        finite("E", e)?;
    }
    if let Some(s) = S {
        shape("S", s, n, m)?;
        finite("S", s)?;
    }
    Ok((n, m))
}
