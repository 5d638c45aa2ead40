//! Operator norms for the error and condition estimates of the Riccati solvers: Hager's 1-norm
//! estimator (LAPACK dlacn2, Higham's refinement) over operators on n × n matrices, the Stein
//! equation Z − A_clᵀZA_cl = W by Smith's squared iteration, and the reciprocal condition
//! numbers of the CARE and the DARE in the manner of SLICOT SB02QD / SB02SD.
//!
//! The condition number of a Riccati solution X (Byers 1985; Sun 1998; Konstantinov, Petkov &
//! Christov) is, with Ω the closed-loop Lyapunov (CARE) or Stein (DARE) operator,
//!
//! κ = (‖Q‖‖Ω⁻¹‖ + ‖A‖‖Θ‖ + ‖G‖‖Π‖)/‖X‖,
//!
//! - CARE: Ω(Z) = A_clᵀZ + ZA_cl, Θ(Z) = Ω⁻¹(ZᵀX + XZ), Π(Z) = Ω⁻¹(XZX);
//! - DARE: Ω(Z) = Z − A_clᵀZA_cl, Θ(Z) = Ω⁻¹(ZᵀXA_cl + A_clᵀXZ), Π(Z) = Ω⁻¹(A_clᵀXZXA_cl),
//!
//! G = BR⁻¹Bᵀ, the first-order perturbation ΔX of X under ΔQ, ΔA, ΔG being Ω⁻¹(ΔQ) + Θ(ΔA) −
//! Π(ΔG). `rcond` = 1/κ with the data's Frobenius norms and the operators' 1-norms (as
//! n² × n² matrices on the column-major vec), each estimated by Hager's method from solves with
//! Ω and its adjoint: within a small factor of the exact value, which the tests compute by
//! Kronecker products.

use crate::AdpError;
use crate::care::one_norm;
use faer::Mat;

/// An operator on n × n matrices and its adjoint (in the Frobenius inner product).
pub(crate) trait MatOperator {
    /// The matrices' order.
    fn n(&self) -> usize;
    /// T(z).
    fn apply(&self, z: &Mat<f64>) -> Result<Mat<f64>, AdpError>;
    /// Tᵀ(z).
    fn apply_adjoint(&self, z: &Mat<f64>) -> Result<Mat<f64>, AdpError>;
}

/// Hager's estimate of ‖T‖₁ (T as the n² × n² matrix on vec): a lower bound, usually exact or
/// within a factor 3 (Higham 1988), from at most 5 + 1 applications of T and 5 of Tᵀ.
pub(crate) fn hager_norm1<T: MatOperator + ?Sized>(op: &T) -> Result<f64, AdpError> {
    let n = op.n();
    let big_n = (n * n) as f64;
    if n == 0 {
        return Ok(0.0);
    }
    let sign = |y: &Mat<f64>| Mat::from_fn(n, n, |i, j| if y[(i, j)] >= 0.0 { 1.0 } else { -1.0 });
    let mut x = Mat::from_fn(n, n, |_, _| 1.0 / big_n);
    let mut y = op.apply(&x)?;
    let mut est = one_norm(y.as_ref());
    let mut xi = sign(&y);
    let mut z = op.apply_adjoint(&xi)?;
    for iter in 0..5 {
        // The entry of largest |z|: the next unit vector to try.
        let (mut bi, mut bj, mut bz) = (0, 0, -1.0);
        for j in 0..n {
            for i in 0..n {
                if z[(i, j)].abs() > bz {
                    (bi, bj, bz) = (i, j, z[(i, j)].abs());
                }
            }
        }
        let ztx: f64 = (0..n).flat_map(|j| (0..n).map(move |i| (i, j))).map(|(i, j)| z[(i, j)] * x[(i, j)]).sum();
        if iter > 0 && bz <= ztx {
            break;
        }
        x = Mat::zeros(n, n);
        x[(bi, bj)] = 1.0;
        y = op.apply(&x)?;
        let new = one_norm(y.as_ref());
        let new_sign = sign(&y);
        if new <= est || (0..n).all(|j| (0..n).all(|i| new_sign[(i, j)] == xi[(i, j)])) {
            est = est.max(new);
            break;
        }
        est = new;
        xi = new_sign;
        z = op.apply_adjoint(&xi)?;
    }
    // Higham's alternative vector guards against the estimator's known failures.
    let alt = Mat::from_fn(n, n, |i, j| {
        let k = (i + j * n) as f64;
        let s = if (i + j * n).is_multiple_of(2) { 1.0 } else { -1.0 };
        s * (1.0 + if big_n > 1.0 { k / (big_n - 1.0) } else { 0.0 })
    });
    let ya = op.apply(&alt)?;
    Ok(est.max(2.0 * one_norm(ya.as_ref()) / (3.0 * big_n)))
}

/// Solves the Stein equation Z − AᵀZA = W for a Schur-stable A (ρ(A) < 1) by Smith's squared
/// iteration: Z = Σ_k (Aᵀ)^k W A^k, summed by doubling (Z ← Z + A_kᵀZA_k, A_k ← A_k²), so
/// that k doublings sum 2^k terms.
///
/// # Errors
/// `NotConverged` when 64 doublings do not reach a relative change of n·ε (ρ(A) too near 1 or
/// not below it), `NonFinite` on overflow.
pub(crate) fn stein(A: &Mat<f64>, W: &Mat<f64>) -> Result<Mat<f64>, AdpError> {
    let n = A.nrows();
    let mut z = W.clone();
    let mut a = A.clone();
    let tol = (n.max(1) as f64) * f64::EPSILON;
    for k in 0..64 {
        let term = a.transpose() * &z * &a;
        let (tn, zn) = (term.norm_l2(), z.norm_l2());
        z += &term;
        if !(tn.is_finite() && zn.is_finite()) {
            return Err(AdpError::NonFinite { name: "Stein solution (ρ(A_cl) ≥ 1?)", value: tn, row: 0, col: 0 });
        }
        if tn <= tol * zn.max(f64::MIN_POSITIVE) {
            let _ = k;
            return Ok(z);
        }
        a = &a * &a;
    }
    Err(AdpError::NotConverged { method: "Stein (Smith doubling)", iterations: 64, residual: f64::NAN, tolerance: tol })
}

/// Ω⁻¹ of the DARE: Z ↦ the solution of Y − A_clᵀYA_cl = Z; its adjoint solves with A_clᵀ.
pub(crate) struct SteinInverse<'a> {
    pub a_cl: &'a Mat<f64>,
    pub a_cl_t: Mat<f64>,
}

impl<'a> SteinInverse<'a> {
    pub(crate) fn new(a_cl: &'a Mat<f64>) -> Self {
        Self { a_cl, a_cl_t: a_cl.transpose().to_owned() }
    }
}

impl MatOperator for SteinInverse<'_> {
    fn n(&self) -> usize {
        self.a_cl.nrows()
    }
    fn apply(&self, z: &Mat<f64>) -> Result<Mat<f64>, AdpError> {
        stein(self.a_cl, z)
    }
    fn apply_adjoint(&self, z: &Mat<f64>) -> Result<Mat<f64>, AdpError> {
        stein(&self.a_cl_t, z)
    }
}

/// Ω⁻¹ of the CARE: Z ↦ the solution Y of A_clᵀY + YA_cl = Z (by [`crate::lyap()`], which
/// solves AᵀP + PA + Q = 0, so Q = −Z); its adjoint solves with A_clᵀ.
pub(crate) struct LyapInverse<'a> {
    pub a_cl: &'a Mat<f64>,
    pub a_cl_t: Mat<f64>,
}

impl<'a> LyapInverse<'a> {
    pub(crate) fn new(a_cl: &'a Mat<f64>) -> Self {
        Self { a_cl, a_cl_t: a_cl.transpose().to_owned() }
    }
}

impl MatOperator for LyapInverse<'_> {
    fn n(&self) -> usize {
        self.a_cl.nrows()
    }
    fn apply(&self, z: &Mat<f64>) -> Result<Mat<f64>, AdpError> {
        Ok(crate::lyap(self.a_cl.as_ref(), (-z).as_ref())?.P)
    }
    fn apply_adjoint(&self, z: &Mat<f64>) -> Result<Mat<f64>, AdpError> {
        Ok(crate::lyap(self.a_cl_t.as_ref(), (-z).as_ref())?.P)
    }
}

/// Which Riccati equation a condition estimate is for.
#[derive(Clone, Copy)]
pub(crate) enum Kind {
    Continuous,
    Discrete,
}

/// Θ or Π: Ω⁻¹ composed with a linear map of Z built from X and A_cl.
struct Composed<'a, I: MatOperator> {
    inner: &'a I,
    x: &'a Mat<f64>,
    a_cl: &'a Mat<f64>,
    kind: Kind,
    /// Θ (true) or Π (false).
    theta: bool,
}

impl<I: MatOperator> Composed<'_, I> {
    /// The map before Ω⁻¹, and its adjoint.
    fn map(&self, z: &Mat<f64>, adjoint: bool) -> Mat<f64> {
        let (x, a) = (self.x, self.a_cl);
        match (self.kind, self.theta, adjoint) {
            // CARE Θ: ZᵀX + XZ; adjoint W ↦ XWᵀ + XW.
            (Kind::Continuous, true, false) => z.transpose() * x + x * z,
            (Kind::Continuous, true, true) => x * z.transpose() + x * z,
            // CARE Π: XZX (self-adjoint for symmetric X).
            (Kind::Continuous, false, _) => x * z * x,
            // DARE Θ: ZᵀXA + AᵀXZ; adjoint W ↦ XAWᵀ + XAW.
            (Kind::Discrete, true, false) => z.transpose() * x * a + a.transpose() * x * z,
            (Kind::Discrete, true, true) => x * a * z.transpose() + x * a * z,
            // DARE Π: AᵀXZXA; adjoint W ↦ XAWAᵀX.
            (Kind::Discrete, false, false) => a.transpose() * x * z * x * a,
            (Kind::Discrete, false, true) => x * a * z * a.transpose() * x,
        }
    }
}

impl<I: MatOperator> MatOperator for Composed<'_, I> {
    fn n(&self) -> usize {
        self.x.nrows()
    }
    fn apply(&self, z: &Mat<f64>) -> Result<Mat<f64>, AdpError> {
        self.inner.apply(&self.map(z, false))
    }
    fn apply_adjoint(&self, z: &Mat<f64>) -> Result<Mat<f64>, AdpError> {
        Ok(self.map(&self.inner.apply_adjoint(z)?, true))
    }
}

/// The estimates of ‖Ω⁻¹‖₁, ‖Θ‖₁, ‖Π‖₁ and the reciprocal condition number.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Condition {
    pub omega_inv: f64,
    pub rcond: f64,
}

/// The reciprocal condition number of X (module docs) for the data norms ‖Q‖_F, ‖A‖_F, ‖G‖_F.
pub(crate) fn condition<I: MatOperator>(
    inner: &I,
    kind: Kind,
    x: &Mat<f64>,
    a_cl: &Mat<f64>,
    norms: (f64, f64, f64),
) -> Result<Condition, AdpError> {
    let omega_inv = hager_norm1(inner)?;
    let theta = hager_norm1(&Composed { inner, x, a_cl, kind, theta: true })?;
    let pi = hager_norm1(&Composed { inner, x, a_cl, kind, theta: false })?;
    let (qn, an, gn) = norms;
    let den = qn * omega_inv + an * theta + gn * pi;
    let xn = x.norm_l2();
    let rcond = if den > 0.0 { (xn / den).min(1.0) } else { 1.0 };
    Ok(Condition { omega_inv, rcond })
}
