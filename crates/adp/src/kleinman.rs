//! Kleinman's iteration (the paper's eqs. (19)-(20); DESIGN.md §5).

use crate::AdpError;
use crate::check::{finite, max_real_eig, shape, square, symmetrize};
use crate::lyap::lyap;
use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

/// Stopping rule of Kleinman's iteration and of RADP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KleinmanOptions {
    /// Stop when ‖P_k − P_{k−1}‖_F ≤ `tolerance` (the α of Step 4).
    pub tolerance: f64,
    /// Iteration cap; reaching it is [`AdpError::NotConverged`].
    pub max_iterations: usize,
}

impl Default for KleinmanOptions {
    fn default() -> Self {
        Self { tolerance: 1e-10, max_iterations: 50 }
    }
}

impl KleinmanOptions {
    pub(crate) fn validate(&self) -> Result<(), AdpError> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(AdpError::InvalidParameter { name: "tolerance", value: self.tolerance, expected: "a finite value > 0" });
        }
        if self.max_iterations == 0 {
            return Err(AdpError::InvalidParameter { name: "max_iterations", value: 0.0, expected: "an integer >= 1" });
        }
        Ok(())
    }
}

/// Every iterate of a Kleinman (or RADP) run.
#[derive(Debug, Clone)]
pub struct KleinmanResult {
    /// K_0, K_1, …, K_{k+1}: the gain sequence (the last is the result).
    pub gains: Vec<Mat<f64>>,
    /// P_0, …, P_k: the value matrices (P_j evaluates K_j).
    pub values: Vec<Mat<f64>>,
    /// ‖P_j − P_{j−1}‖_F for j ≥ 1.
    pub changes: Vec<f64>,
}

impl KleinmanResult {
    /// The final gain.
    ///
    /// # Panics
    /// If `gains` is empty, which no result returned by this crate is (it holds at least K_0).
    #[track_caller]
    pub fn K(&self) -> &Mat<f64> {
        self.gains.last().expect("at least K_0")
    }
    /// The final value matrix.
    ///
    /// # Panics
    /// If `values` is empty, which no result returned by this crate is (it holds at least P_0).
    #[track_caller]
    pub fn P(&self) -> &Mat<f64> {
        self.values.last().expect("at least P_0")
    }
    /// Number of policy evaluations done.
    pub fn iterations(&self) -> usize {
        self.values.len()
    }
}

/// Kleinman's iteration: from a stabilising K_0, solve
/// (A − BK_k)ᵀP_k + P_k(A − BK_k) + Q + K_kᵀRK_k = 0 and set K_{k+1} = R⁻¹BᵀP_k.
///
/// P_k decreases monotonically to the stabilising CARE solution and every K_k stabilises.
pub fn kleinman(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    K0: MatRef<'_, f64>,
    options: &KleinmanOptions,
) -> Result<KleinmanResult, AdpError> {
    options.validate()?;
    let n = square("A", A)?;
    let m = B.ncols().max(1);
    shape("B", B, n, m)?;
    finite("B", B)?;
    crate::check::weights_and_gain(Q, R, K0, n, m)?;
    let max_real = max_real_eig((A - B * K0).as_ref())?;
    if !(max_real < 0.0) {
        return Err(AdpError::NotStabilising { name: "K0", max_real });
    }
    let rinv = R.partial_piv_lu().inverse();
    iterate(
        "Kleinman iteration",
        K0,
        options,
        // Every iterate must stabilise (Kleinman 1968): a breakdown is an error naming k, never
        // a silent switch to the Kronecker solve of a non-Hurwitz Lyapunov equation.
        |acl| max_real_eig(acl.as_ref()),
        |acl, qk| Ok(lyap(acl.as_ref(), qk.as_ref())?.P),
        |p| &rinv * B.transpose() * p,
        (A, B, Q, R),
    )
}

/// The closed-loop matrices and weights of one policy iteration.
type Data<'a> = (MatRef<'a, f64>, MatRef<'a, f64>, MatRef<'a, f64>, MatRef<'a, f64>);

/// The policy iteration shared by Kleinman's and Hewer's: from K_0, evaluate K_k (P_k from the
/// closed loop A − BK_k and Q + K_kᵀRK_k by `evaluate`), improve (K_{k+1} = `improve`(P_k)),
/// until ‖P_k − P_{k−1}‖_F ≤ tolerance. `margin` measures each iterate's closed loop (max Re λ
/// for Kleinman, ρ − 1 for Hewer): it must be negative.
fn iterate(
    method: &'static str,
    K0: MatRef<'_, f64>,
    options: &KleinmanOptions,
    margin: impl Fn(&Mat<f64>) -> Result<f64, AdpError>,
    evaluate: impl Fn(&Mat<f64>, &Mat<f64>) -> Result<Mat<f64>, AdpError>,
    improve: impl Fn(&Mat<f64>) -> Mat<f64>,
    (A, B, Q, R): Data<'_>,
) -> Result<KleinmanResult, AdpError> {
    let mut result = KleinmanResult { gains: vec![K0.to_owned()], values: vec![], changes: vec![] };
    for it in 0..options.max_iterations {
        let k = result.K().clone();
        let acl = A - B * &k;
        if it > 0 {
            let max_real = margin(&acl)?;
            if !(max_real < 0.0) {
                return Err(AdpError::IterateNotStabilising { method, iteration: it, max_real });
            }
        }
        let qk = Q + k.transpose() * R * &k;
        let p = symmetrize(evaluate(&acl, &qk)?.as_ref());
        let change = result.values.last().map(|prev| (&p - prev).norm_l2());
        result.gains.push(improve(&p));
        result.values.push(p);
        if let Some(c) = change {
            result.changes.push(c);
            if c <= options.tolerance {
                return Ok(result);
            }
        }
    }
    Err(AdpError::NotConverged {
        method,
        iterations: options.max_iterations,
        residual: result.changes.last().copied().unwrap_or(f64::NAN),
        tolerance: options.tolerance,
    })
}

/// The largest modulus of the eigenvalues of a square matrix.
pub(crate) fn spectral_radius(m: MatRef<'_, f64>) -> Result<f64, AdpError> {
    let ev = crate::kernels::eigenvalues_of(m, "eigenvalues")?;
    Ok(ev.iter().map(|z| z.0.hypot(z.1)).fold(0.0, f64::max))
}

/// Hewer's iteration (Hewer 1971), the discrete-time Kleinman: from a Schur-stabilising K_0,
/// solve the Stein equation P_k − (A − BK_k)ᵀP_k(A − BK_k) = Q + K_kᵀRK_k and set
/// K_{k+1} = (R + BᵀP_kB)⁻¹BᵀP_kA.
///
/// P_k decreases monotonically to the stabilising DARE solution and every K_k is Schur
/// stabilising. Checks as [`kleinman`]: shapes, finite entries, Q ⪰ 0, R ≻ 0, ρ(A − BK_0) < 1
/// (`NotSchurStable`), every iterate Schur stable (`IterateNotStabilising`, its spectral radius
/// minus 1 as `max_real`), the cap (`NotConverged`).
pub fn hewer(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    K0: MatRef<'_, f64>,
    options: &KleinmanOptions,
) -> Result<KleinmanResult, AdpError> {
    options.validate()?;
    let n = square("A", A)?;
    finite("A", A)?;
    let m = B.ncols().max(1);
    shape("B", B, n, m)?;
    finite("B", B)?;
    crate::check::weights_and_gain(Q, R, K0, n, m)?;
    let rho = spectral_radius((A - B * K0).as_ref())?;
    if !(rho < 1.0) {
        return Err(AdpError::NotSchurStable { name: "K0", spectral_radius: rho });
    }
    iterate(
        "Hewer iteration",
        K0,
        options,
        |acl| Ok(spectral_radius(acl.as_ref())? - 1.0),
        |acl, qk| crate::condition::stein(acl, &symmetrize(qk.as_ref())),
        |p| (R + B.transpose() * p * B).partial_piv_lu().solve(&(B.transpose() * p * A)),
        (A, B, Q, R),
    )
}
