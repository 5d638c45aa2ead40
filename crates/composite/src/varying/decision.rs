//! What the re-learning decided at each re-solve.

use serde::Serialize;

/// The outcome of one re-solve of the window (or of a recall from the library).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "decision", rename_all = "snake_case")]
pub enum Decision {
    /// The learned gain was switched in.
    Accepted {
        /// ‖K_new − K_old‖/‖K_old‖.
        relative_change: f64,
    },
    /// After a detection, the stored gain that fits the new rows best (switched in unless it is
    /// the gain in force).
    Recalled {
        /// Its merged relative Bellman residual on the new rows.
        relative_residual: f64,
        /// That of the gain in force.
        in_force_residual: f64,
        /// Whether the gain changed.
        switched: bool,
    },
    /// The window does not excite the policy-evaluation unknowns.
    InsufficientExcitation {
        /// Its numerical rank.
        rank: usize,
        /// The rank needed.
        required: usize,
    },
    /// RADP failed otherwise.
    SolverError {
        /// Its error's message.
        message: String,
    },
    /// The window's data do not fit ẋ = Ax + Bu to `max_relative_residual` (a transient, a
    /// disturbance, noise): the solve is not trusted.
    DataMismatch {
        /// The converged iteration's relative least-squares residual.
        relative_residual: f64,
        /// The bound.
        bound: f64,
    },
    /// The learned P is not positive definite.
    NotPositiveDefinite,
    /// The learned gain has a non-positive entry.
    GainNotPositive,
    /// The change from the gain in force is above `max_relative_change`.
    Outlier {
        /// ‖K_new − K_old‖/‖K_old‖.
        relative_change: f64,
        /// The bound.
        bound: f64,
    },
    /// After a detection, waiting for two successive solves to agree.
    AwaitingConfirmation {
        /// The relative distance from the previous candidate (NaN if none).
        distance: f64,
        /// The confirmation tolerance.
        tolerance: f64,
    },
    /// The controller refused the gain.
    RefusedByController {
        /// Its error's message.
        message: String,
    },
}

impl Decision {
    /// Whether the gain in force changed.
    pub fn accepted(&self) -> bool {
        matches!(self, Decision::Accepted { .. } | Decision::Recalled { switched: true, .. })
    }
}

impl std::fmt::Display for Decision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Decision::Accepted { relative_change } => write!(f, "accepted (relative change {relative_change:.2e})"),
            Decision::Recalled { relative_residual, in_force_residual, .. } => write!(
                f,
                "recalled the stored gain that fits the new rows best (relative residual {relative_residual:.2e}; gain in force {in_force_residual:.2e})"
            ),
            Decision::InsufficientExcitation { rank, required } => write!(f, "insufficient excitation: rank {rank} of {required}"),
            Decision::SolverError { message } => write!(f, "{message}"),
            Decision::DataMismatch { relative_residual, bound } => {
                write!(f, "the window does not fit a linear model: relative residual {relative_residual:.2e} above {bound:.2e}")
            }
            Decision::NotPositiveDefinite => write!(f, "learned P is not positive definite"),
            Decision::GainNotPositive => write!(f, "learned gain is not positive"),
            Decision::Outlier { relative_change, bound } => write!(f, "outlier: relative change {relative_change:.3} above {bound}"),
            Decision::AwaitingConfirmation { distance, tolerance } => {
                write!(f, "awaiting confirmation: {distance:.2e} from the previous candidate (needs <= {tolerance})")
            }
            Decision::RefusedByController { message } => write!(f, "refused by the controller: {message}"),
        }
    }
}

/// One re-solve of the window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RelearnEvent {
    /// When \[s\].
    pub time_s: f64,
    /// Gain before.
    pub k_before: [f64; 2],
    /// Gain learned (None if the solve failed).
    pub k_learned: Option<[f64; 2]>,
    /// What became of the solve, and why.
    pub decision: Decision,
    /// Rank of the window (0 if not computed).
    pub rank: usize,
    /// The LQR gain of the payload in force (filled in by [`run_varying`](super::run_varying), unknown to the controller).
    pub k_lqr_current: [f64; 2],
    /// ‖k_before − K_lqr‖/‖K_lqr‖.
    pub error_before: f64,
    /// ‖k_learned − K_lqr‖/‖K_lqr‖ (NaN if none).
    pub error_learned: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 27: `summary.json` of a run whose re-learning met a solver error panicked, because
    /// serde cannot write a newtype variant of an internally tagged enum. Every variant must
    /// serialise, with its tag and its fields.
    #[test]
    fn every_decision_serialises_with_its_tag() {
        let all = [
            Decision::Accepted { relative_change: 0.1 },
            Decision::Recalled { relative_residual: 0.1, in_force_residual: 0.2, switched: true },
            Decision::InsufficientExcitation { rank: 3, required: 5 },
            Decision::SolverError { message: "P_3 not positive definite".into() },
            Decision::DataMismatch { relative_residual: 0.2, bound: 0.1 },
            Decision::NotPositiveDefinite,
            Decision::GainNotPositive,
            Decision::Outlier { relative_change: 0.9, bound: 0.5 },
            Decision::AwaitingConfirmation { distance: 0.1, tolerance: 0.01 },
            Decision::RefusedByController { message: "gain rejected".into() },
        ];
        let tags = [
            "accepted",
            "recalled",
            "insufficient_excitation",
            "solver_error",
            "data_mismatch",
            "not_positive_definite",
            "gain_not_positive",
            "outlier",
            "awaiting_confirmation",
            "refused_by_controller",
        ];
        for (d, tag) in all.iter().zip(tags) {
            let v = serde_json::to_value(d).unwrap_or_else(|e| panic!("{d:?} does not serialise: {e}"));
            assert_eq!(v["decision"], tag, "{d:?}");
        }
        let v = serde_json::to_value(&all[3]).expect("serialises");
        assert_eq!(v["message"], "P_3 not positive definite");
    }
}
