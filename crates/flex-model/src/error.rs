//! The error type of `flex-model`.

/// Everything that can go wrong when building an arm model or simulating a plant.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A physical or numerical parameter is out of its admissible range.
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Parameter name, as in [`crate::ArmConfig`] or the option struct.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What would have been accepted.
        expected: &'static str,
    },
    /// A parameter of one link of a [`crate::ChainConfig`] is out of its admissible range.
    #[error("invalid parameter `links[{link}].{name}` = {value}: expected {expected}")]
    InvalidLinkParameter {
        /// Index of the link (0-based, as in the `[[links]]` array of a scenario file).
        link: usize,
        /// Parameter name, as in [`crate::LinkConfig`].
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What would have been accepted.
        expected: &'static str,
    },
    /// The root finder of the characteristic equation did not find as many roots as requested.
    #[error("found {found} roots of the clamped-mass characteristic equation, {requested} requested (search up to λ = {lambda_max})")]
    RootsNotFound {
        /// Roots found.
        found: usize,
        /// Roots requested.
        requested: usize,
        /// Upper end of the search.
        lambda_max: f64,
    },
    /// A vector or matrix handed to the public API has the wrong size.
    #[error("`{name}` has length {found}, expected {expected}")]
    ShapeMismatch {
        /// Which argument.
        name: &'static str,
        /// Expected length.
        expected: usize,
        /// Length found.
        found: usize,
    },
    /// The simulation produced a non-finite or exploding state.
    #[error("simulation diverged at t = {time_s} s: |x|∞ = {max_abs_state} (limit {limit}); state = {state:?}")]
    Diverged {
        /// Time of the first bad sample.
        time_s: f64,
        /// Largest absolute state entry (NaN if a NaN was found).
        max_abs_state: f64,
        /// The divergence limit in force.
        limit: f64,
        /// The whole state at that time.
        state: Vec<f64>,
    },
    /// The controller returned a non-finite input.
    #[error("controller returned a non-finite input at t = {time_s} s: u = {input:?}")]
    NonFiniteInput {
        /// Sample time.
        time_s: f64,
        /// The input vector.
        input: Vec<f64>,
    },
    /// The adaptive integrator could not meet its tolerance.
    #[error("adaptive step size fell below {min_step_s} s at t = {time_s} s")]
    StepSizeUnderflow {
        /// Time at which the step collapsed.
        time_s: f64,
        /// The minimum step allowed.
        min_step_s: f64,
    },
    /// A controller failed; its own error is carried as text because `flex-model` sits below the controller crates.
    #[error("controller failed at t = {time_s} s: {message}")]
    Controller {
        /// Sample time.
        time_s: f64,
        /// The controller's error, displayed.
        message: String,
    },
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ModelError::InvalidParameter { name, value, expected: "a finite value > 0" })
    }
}

/// Checks that `value` is finite and non-negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ModelError::InvalidParameter { name, value, expected: "a finite value >= 0" })
    }
}
