//! The error type of `smc`.

/// Invalid sliding-mode designs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SmcError {
    /// GB is (numerically) zero: the surface cannot be reached through this input.
    #[error("GB = {value:e} is below the tolerance {tolerance:e}: s = Gx has no control authority")]
    NoControlAuthority {
        /// G·B.
        value: f64,
        /// |GB| must exceed this.
        tolerance: f64,
    },
    /// A parameter is out of range (η ≤ 0, Φ ≤ 0, NaN, …).
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Name.
        name: &'static str,
        /// Value.
        value: f64,
        /// What is accepted.
        expected: &'static str,
    },
    /// Vectors or matrices of mismatched size.
    #[error("`{name}` has size {found}, expected {expected}")]
    Shape {
        /// Which argument.
        name: &'static str,
        /// Expected size.
        expected: usize,
        /// Found size.
        found: usize,
    },
    /// Super-twisting gains violate Levant's sufficient condition.
    #[error(
        "super-twisting gains k1 = {k1}, k2 = {k2} violate Levant's condition for |ḋ| ≤ {bound}: need k2 > L and k1² ≥ 4L(k2 + L)/(k2 − L)"
    )]
    SuperTwistingGains {
        /// k1.
        k1: f64,
        /// k2.
        k2: f64,
        /// L.
        bound: f64,
    },
}
