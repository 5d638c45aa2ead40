//! The error type of `sp-decompose`.

use flex_model::ModelError;

/// Everything that can go wrong in the decomposition and the Tikhonov checks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DecomposeError {
    /// The model has no flexible modes: there is no fast subsystem.
    #[error("the arm has no flexible modes (N = 0): nothing to decompose")]
    NoModes,
    /// A matrix of the model has the wrong shape.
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
    /// A matrix is singular (M, H22, or the quasi-static operator D̃ − εθ̇²N).
    #[error("`{name}` is singular (smallest |pivot| {pivot:e})")]
    Singular {
        /// Which matrix.
        name: &'static str,
        /// Smallest pivot magnitude.
        pivot: f64,
    },
    /// ε = 1/min eig(D) is not a finite positive number.
    #[error("ε = {epsilon} is not finite and positive (min eig(D) = {min_stiffness}); D must be positive definite")]
    InvalidEpsilon {
        /// The value computed.
        epsilon: f64,
        /// min eig(D).
        min_stiffness: f64,
    },
    /// An option is out of range.
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Name.
        name: &'static str,
        /// Value.
        value: f64,
        /// What is accepted.
        expected: &'static str,
    },
    /// The model or a simulation failed.
    #[error(transparent)]
    Model(#[from] ModelError),
}
