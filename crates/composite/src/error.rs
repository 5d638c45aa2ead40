//! The error type of `composite`, wrapping the layers below.

/// Everything that can go wrong in a composite learning or control run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CompositeError {
    /// The arm model or the simulation failed.
    #[error(transparent)]
    Model(#[from] flex_model::ModelError),
    /// The decomposition failed.
    #[error(transparent)]
    Decompose(#[from] sp_decompose::DecomposeError),
    /// RADP, CARE or Kleinman failed (e.g. insufficient excitation).
    #[error(transparent)]
    Adp(#[from] adp::AdpError),
    /// The sliding-mode design is invalid.
    #[error(transparent)]
    Smc(#[from] smc::SmcError),
    /// A scenario file's value is out of range (the key path, the value, what is accepted).
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// A run whose memory estimate ([`crate::budget::Resources`]) is above the limit.
    #[error(
        "this would need about {:.2} GiB of memory ({samples} samples simulated, {records} recorded), above the limit of {:.2} GiB: shorten simulation.horizon_s or learning.duration_s, raise simulation.record_every, lower [monte_carlo] samples or --jobs (a sweep), or raise the limit with --max-memory",
        *bytes as f64 / (1u64 << 30) as f64,
        *limit as f64 / (1u64 << 30) as f64
    )]
    ResourceLimit {
        /// The estimate \[bytes\].
        bytes: u64,
        /// The limit \[bytes\].
        limit: u64,
        /// Samples to simulate.
        samples: u64,
        /// Samples to record.
        records: u64,
    },
    /// A scenario's learning phase or run failed (`cause`); `advice` names the scenario keys to
    /// change and the values to try ([`crate::spec::ScenarioSpec::learning_advice`],
    /// [`crate::spec::ScenarioSpec::divergence_advice`]).
    #[error("{cause}; to change: {advice}")]
    WithAdvice {
        /// The error of the learning phase.
        cause: Box<CompositeError>,
        /// The keys to change, with values.
        advice: String,
    },
    /// A scenario or option is out of range.
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Name.
        name: &'static str,
        /// Value.
        value: f64,
        /// What is accepted.
        expected: &'static str,
    },
}

impl CompositeError {
    /// The error under any [`CompositeError::WithAdvice`].
    pub fn cause(&self) -> &CompositeError {
        match self {
            Self::WithAdvice { cause, .. } => cause.cause(),
            e => e,
        }
    }
}

/// A value of a scenario that is out of range: where, what was found, what was expected
/// (re-exported as `spec::SpecError`, where the scenario files are read).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{path}: found {found}, expected {expected}")]
pub struct SpecError {
    /// The dotted key path (`arm.length_m`, `setpoint[1].time_s`).
    pub path: String,
    /// The value found.
    pub found: String,
    /// What is accepted.
    pub expected: String,
}

impl SpecError {
    pub(crate) fn new(path: impl Into<String>, found: impl Into<String>, expected: impl Into<String>) -> Self {
        Self { path: path.into(), found: found.into(), expected: expected.into() }
    }
}
