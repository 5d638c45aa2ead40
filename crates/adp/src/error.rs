//! The error type of `adp`.

/// Everything that can go wrong in `lyap`, `care`, `kleinman` and the RADP solver.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AdpError {
    /// A matrix has the wrong shape.
    #[error("`{name}` is {found_rows}×{found_cols}, expected {expected_rows}×{expected_cols}")]
    Shape {
        /// Which matrix.
        name: &'static str,
        /// Expected rows.
        expected_rows: usize,
        /// Expected columns.
        expected_cols: usize,
        /// Rows found.
        found_rows: usize,
        /// Columns found.
        found_cols: usize,
    },
    /// A matrix has a NaN or infinite entry.
    #[error("`{name}` has a non-finite entry {value} at ({row}, {col})")]
    NonFinite {
        /// Which matrix.
        name: &'static str,
        /// Row.
        row: usize,
        /// Column.
        col: usize,
        /// The value.
        value: f64,
    },
    /// A matrix that must be symmetric is not.
    #[error("`{name}` is not symmetric: max |M − Mᵀ| = {asymmetry:e} (tolerance {tolerance:e})")]
    NotSymmetric {
        /// Which matrix.
        name: &'static str,
        /// max |M_ij − M_ji|.
        asymmetry: f64,
        /// Allowed asymmetry.
        tolerance: f64,
    },
    /// Q must be positive semi-definite (R positive definite).
    #[error("`{name}` is not positive {kind}: smallest eigenvalue {min_eigenvalue:e}")]
    NotDefinite {
        /// Which matrix.
        name: &'static str,
        /// "definite" or "semi-definite".
        kind: &'static str,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
    },
    /// (A, B) has an uncontrollable eigenvalue in the closed right half-plane.
    #[error("(A, B) is not stabilisable: eigenvalue {re} + {im}i is uncontrollable (PBH σ_min = {sigma_min:e})")]
    NotStabilisable {
        /// Real part.
        re: f64,
        /// Imaginary part.
        im: f64,
        /// Smallest singular value of [A − λI, B], relative.
        sigma_min: f64,
    },
    /// A gain that must stabilise A − BK does not.
    #[error("`{name}` does not stabilise A − BK: closed-loop max Re λ = {max_real}")]
    NotStabilising {
        /// Which gain.
        name: &'static str,
        /// Max real part of the closed-loop eigenvalues.
        max_real: f64,
    },
    /// A discrete-time closed loop that must be Schur stable is not.
    #[error("`{name}` does not make A − BK Schur stable: closed-loop spectral radius = {spectral_radius}")]
    NotSchurStable {
        /// Which gain.
        name: &'static str,
        /// Largest modulus of the closed-loop eigenvalues.
        spectral_radius: f64,
    },
    /// The Lyapunov equation with this A has no unique solution by the methods offered.
    #[error("lyap: A is not Hurwitz (max Re λ = {max_real}) and n = {n} is too large for the Kronecker solve (≤ {max_kron})")]
    LyapUnsupported {
        /// Max real part of eig(A).
        max_real: f64,
        /// Dimension.
        n: usize,
        /// Largest n solved by the Kronecker method.
        max_kron: usize,
    },
    /// A linear system was singular (e.g. λ_i + λ_j = 0 in a Lyapunov equation).
    #[error("{what} is singular to working precision (reciprocal condition {rcond:e})")]
    Singular {
        /// What was being solved.
        what: &'static str,
        /// Reciprocal condition estimate.
        rcond: f64,
    },
    /// The Hamiltonian has eigenvalues on (or numerically at) the imaginary axis.
    #[error(
        "the Hamiltonian has eigenvalues on the imaginary axis: no stabilising solution (sign iteration: {iterations} iterations, last change {change:e})"
    )]
    ImaginaryAxisEigenvalues {
        /// Iterations run.
        iterations: usize,
        /// Last relative change of the iterate.
        change: f64,
    },
    /// The data do not satisfy the rank condition (23) of the paper.
    #[error(
        "insufficient excitation: rank [I_xx, I_xu] = {rank}, {required} required (relative tolerance {tolerance:e}); add exploration noise"
    )]
    InsufficientExcitation {
        /// Numerical rank found.
        rank: usize,
        /// n(n+1)/2 + mn.
        required: usize,
        /// Relative tolerance used.
        tolerance: f64,
    },
    /// A policy-iteration iterate broke Kleinman's theory: every P_k must be positive definite and
    /// P_k ⪯ P_(k−1) (Loewner order). From data, this means the data do not fit ẋ = Ax + Bu
    /// with the recorded input (a disturbance, friction, noise) or excite it too little.
    #[error(
        "{method} iteration {iteration}: {what} (smallest eigenvalue {min_eigenvalue:e}); Kleinman's iterates must have every P_k positive definite and P_k ⪯ P_(k−1), so the data do not fit ẋ = Ax + Bu with the recorded input (disturbance, friction, noise?) or excite it too little"
    )]
    PolicyIteration {
        /// Which method.
        method: &'static str,
        /// k (P_k evaluates K_k; K_0 is the initial gain).
        iteration: usize,
        /// What failed.
        what: &'static str,
        /// The smallest eigenvalue of P_k, or of P_(k−1) − P_k.
        min_eigenvalue: f64,
    },
    /// The initial gain of a data-driven policy iteration does not stabilise the system the data
    /// come from: its first evaluation fails (P_0 not positive definite, or Θ_0 singular, as
    /// when two closed-loop eigenvalues of A − BK_0 sum to zero). From exact data of a linear
    /// system with a Hurwitz A − BK_0, P_0 is positive definite; so either K_0 does not stabilise
    /// or the data do not fit ẋ = Ax + Bu.
    #[error(
        "{method}: the initial gain K0 does not stabilise the system of the data ({why}); Kleinman's iteration needs a K0 with A − BK0 Hurwitz: give a stabilising K0 (or the data do not fit ẋ = Ax + Bu)"
    )]
    InitialGainNotStabilising {
        /// Which method.
        method: &'static str,
        /// What failed in the first evaluation.
        why: String,
    },
    /// A policy-iteration gain K_k whose closed loop A − BK_k is not Hurwitz (Kleinman's theory
    /// keeps every iterate stabilising from a stabilising K_0; this is a numerical breakdown).
    #[error("{method} iteration {iteration}: A − BK_k is not Hurwitz (max Re λ = {max_real:e})")]
    IterateNotStabilising {
        /// Which method.
        method: &'static str,
        /// k.
        iteration: usize,
        /// max Re λ(A − BK_k).
        max_real: f64,
    },
    /// The converged RADP iteration leaves a least-squares residual above the bound of
    /// [`crate::radp::RadpOptions::max_relative_residual`]: the data do not fit a linear model.
    #[error(
        "the data do not fit ẋ = Ax + Bu with the recorded input: relative least-squares residual {relative_residual:e} above {bound:e} (vibration, a disturbance, friction, noise or too little excitation?)"
    )]
    DataMismatch {
        /// ‖Θ_k y − Ξ_k‖/‖Ξ_k‖ of the converged iteration.
        relative_residual: f64,
        /// The bound.
        bound: f64,
    },
    /// A result whose residual is above the bound it is checked against.
    #[error("{what}: normalised residual {residual:e} above the bound {bound:e}")]
    ResidualTooLarge {
        /// Which result.
        what: &'static str,
        /// The residual found.
        residual: f64,
        /// The bound.
        bound: f64,
    },
    /// An iteration hit its cap before meeting its stopping rule.
    #[error("{method} did not converge in {iterations} iterations: last change {residual:e} (tolerance {tolerance:e})")]
    NotConverged {
        /// Which method.
        method: &'static str,
        /// Iterations run.
        iterations: usize,
        /// The last change of the iterate in the method's own measure (Kleinman, RADP:
        /// ‖P_k − P_(k−1)‖ relative; sign iterations: relative change of the iterate).
        residual: f64,
        /// Tolerance asked for.
        tolerance: f64,
    },
    /// An option, a parameter or a datum is out of range.
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Option name.
        name: &'static str,
        /// Value.
        value: f64,
        /// What is accepted.
        expected: &'static str,
    },
    /// An eigenvalue or SVD computation failed to converge.
    #[error("{what}: the dense eigen/singular value solver did not converge")]
    Decomposition {
        /// What was being decomposed.
        what: &'static str,
    },
}
