//! Varying loads during operation: payload switches mid-run (grasp and release), online RADP
//! re-learning on a sliding window of data, and single runs of the robustness sweep.
//!
//! ## State across a payload switch
//! At a switch the assumed modes, M and D are rebuilt for the new payload. θ and θ̇ are carried
//! unchanged; the deflection w(x) and its rate ẇ(x) are carried as *physical fields*: the new modal
//! coordinates are their projections onto the new modes in the new mass inner product
//! ([`flex_model::ArmModel::project_deflection`]), exact when the old deflection lies in the span
//! of the new modes and the mass-norm best approximation otherwise. (A grasp is thus modelled as
//! the payload attaching with the tip's velocity; angular momentum is not conserved through the
//! switch unless the tip is at rest, which is how the scenarios grasp: on a settled arm.)

use crate::controller::{CompositeController, FastLaw, SlowLaw, Split};
use crate::imperfect::{Actuated, Actuator, Disturbance, simulate_arm};
use crate::projection::Projected;
use crate::scenario::{Noisy, Sensor, SlowWeights};
use crate::schedule::in_force;
use crate::{CompositeError, Metrics, metrics};
use adp::radp::{DataFilter, FilterState, RadpData, RadpOptions, SinesTracker, SumOfSines, radp, sym_index, write_integrand};
use adp::{KleinmanOptions, mat_from_row_major};
use faer::linalg::solvers::SolveLstsq;
use flex_model::sim::{Controller, Integrator, SimOptions};
use flex_model::{ArmConfig, ArmModel, ArmParams};
use serde::{Deserialize, Serialize};
use sp_decompose::Decomposition;
use std::collections::VecDeque;

/// A payload change at a given time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PayloadSwitch {
    /// Switch time \[s\], strictly inside the horizon.
    pub time_s: f64,
    /// New payload mass \[kg\].
    pub payload_kg: f64,
    /// New payload rotary inertia \[kg m²\].
    pub payload_inertia_kg_m2: f64,
}

/// A run with payload switches and a piecewise-constant setpoint schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VaryingScenario {
    /// The arm with its initial payload.
    pub arm: ArmConfig,
    /// Payload switches, in increasing time.
    pub switches: Vec<PayloadSwitch>,
    /// Setpoint schedule (time \[s\], θ_d \[rad\]), increasing times, the first at t = 0.
    pub setpoints: Vec<(f64, f64)>,
    /// Horizon \[s\].
    pub horizon_s: f64,
    /// ZOH sample time \[s\].
    pub sample_time_s: f64,
    /// Record every k-th sample.
    pub record_every: usize,
    /// Integrator between samples.
    #[serde(default)]
    pub integrator: Integrator,
    /// The arm the decomposition and fast law are designed on (its payload the one at t = 0);
    /// `None`: `arm`. The true plant is always `arm` with the payload schedule.
    #[serde(default)]
    pub design_arm: Option<ArmConfig>,
    /// Standard deviation of white noise on the measured θ \[rad\] (0: none).
    #[serde(default)]
    pub measurement_noise_rad: f64,
    /// Seed of the measurement noise.
    #[serde(default)]
    pub noise_seed: u64,
    /// Encoder counts per revolution on the measured θ (0: continuous).
    #[serde(default)]
    pub encoder_counts_per_rev: u64,
    /// The actuator between the controller and the hub (default: ideal).
    #[serde(default)]
    pub actuator: Actuator,
    /// Friction and torque disturbances at the hub (default: none).
    #[serde(default)]
    pub disturbance: Disturbance,
}

impl VaryingScenario {
    /// Grasp 0 → 0.2 kg at 20 s and release at 40 s; setpoint 0 → 1 rad at 0 s, 1 → 0 at 22 s,
    /// 0 → 1 at 42 s; 60 s.
    pub fn grasp_release() -> Self {
        Self {
            arm: ArmConfig::default_arm(0.0),
            switches: vec![
                PayloadSwitch { time_s: 20.0, payload_kg: 0.2, payload_inertia_kg_m2: 0.0 },
                PayloadSwitch { time_s: 40.0, payload_kg: 0.0, payload_inertia_kg_m2: 0.0 },
            ],
            setpoints: vec![(0.0, 1.0), (22.0, 0.0), (42.0, 1.0)],
            horizon_s: 60.0,
            sample_time_s: 1e-4,
            record_every: 100,
            integrator: Integrator::default(),
            design_arm: None,
            measurement_noise_rad: 0.0,
            noise_seed: 0,
            encoder_counts_per_rev: 0,
            actuator: Actuator::default(),
            disturbance: Disturbance::default(),
        }
    }

    fn sensor(&self) -> Sensor {
        Sensor::new(self.measurement_noise_rad, self.encoder_counts_per_rev)
    }

    fn validate(&self) -> Result<(), CompositeError> {
        let bad = |name, value, expected| Err(CompositeError::InvalidParameter { name, value, expected });
        if !(self.horizon_s.is_finite() && self.horizon_s > 0.0) {
            return bad("horizon_s", self.horizon_s, "a finite horizon > 0");
        }
        let mut last = 0.0;
        for s in &self.switches {
            if !(s.time_s > last && s.time_s < self.horizon_s) {
                return bad("switch time_s", s.time_s, "increasing switch times strictly inside (0, horizon_s)");
            }
            last = s.time_s;
        }
        if self.setpoints.first().map(|s| s.0) != Some(0.0) {
            return bad("setpoints", self.setpoints.len() as f64, "a schedule whose first entry is at t = 0");
        }
        if self.setpoints.windows(2).any(|w| !(w[1].0 > w[0].0 && w[1].0 < self.horizon_s))
            || self.setpoints.iter().any(|s| !s.1.is_finite())
        {
            return bad("setpoints", self.setpoints.len() as f64, "increasing times inside the horizon and finite angles");
        }
        if self.record_every == 0 {
            return bad("record_every", 0.0, "an integer >= 1");
        }
        if !(self.measurement_noise_rad.is_finite() && self.measurement_noise_rad >= 0.0) {
            return bad("measurement_noise_rad", self.measurement_noise_rad, "a finite standard deviation >= 0");
        }
        self.actuator.validate()?;
        self.disturbance.validate()
    }

    /// θ_d at time t.
    pub fn setpoint_at(&self, t: f64) -> f64 {
        in_force(&self.setpoints, |s| s.0, t).map_or(0.0, |s| s.1)
    }

    /// The arm configuration in force at time t.
    pub fn arm_at(&self, t: f64) -> ArmConfig {
        let mut arm = self.arm.clone();
        if let Some(s) = in_force(&self.switches, |s| s.time_s, t) {
            arm.payload_kg = s.payload_kg;
            arm.payload_inertia_kg_m2 = s.payload_inertia_kg_m2;
        }
        arm
    }
}

/// Online re-learning options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RelearnOptions {
    /// Re-learning on; off keeps the initial gain throughout (for comparison).
    pub enabled: bool,
    /// Persistent exploration added to τ^s.
    pub exploration: SumOfSines,
    /// Interval Δt of one data row \[s\].
    pub interval_s: f64,
    /// Window length in rows (the oldest rows are dropped).
    pub window_rows: usize,
    /// Re-solve every this many new rows once the window is full.
    pub resolve_every_rows: usize,
    /// The LQ weights (Q, R) the gain is re-learned for.
    #[serde(flatten)]
    pub weights: SlowWeights,
    /// RADP options (rank tolerance, stopping rule).
    pub radp: RadpOptions,
    /// Rows starting less than this after a setpoint change are dropped \[s\]: the torque step
    /// of a setpoint change rings the modes, and until the fast law has damped them (≈ 2.2 s to
    /// 1 %) their hub motion contaminates δ_xx.
    pub guard_after_setpoint_s: f64,
    /// A new gain is rejected if it differs from the current one by more than this relative
    /// amount (a learned gain that moves further is treated as an outlier).
    pub max_relative_change: f64,
    /// Change detection from the Bellman residual of the gain in force.
    #[serde(default)]
    pub detection: ChangeDetection,
    /// The low-pass filter of the data rows (the angle, its rate and the input alike;
    /// `adp::radp::filter`). None: raw samples with the held input.
    #[serde(default)]
    pub filter: Option<DataFilter>,
    /// The angle of the data rows.
    #[serde(default)]
    pub slow_coordinate: SlowCoordinate,
}

/// The angle whose rows the re-learning fits to ẋ = Ax + Bu.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SlowCoordinate {
    /// The hub angle θ (what the paper and the learning phase use). Its rows carry the modes:
    /// θ = ψ − cᵀq, and −cᵀq̈ is not in the slow model, which a short window does not average
    /// out (measured on the grasp: the window's dynamic relations hold to 2e-2 relative, against
    /// 1e-5 at rest on the design payload).
    Hub,
    /// The rigid-body angle ψ = θ + cᵀq with c = M_θθ⁻¹M_θq of the design arm
    /// ([`sp_decompose::Decomposition::rigid_body_coupling`], the model the fast law already
    /// uses): M_θθ ψ̈ = τ holds on the linearised arm whatever the modes do, with the same
    /// (A, B) as the slow subsystem, so the learned K is the same gain. On a payload other than
    /// the design one c is off by the change of the modes, which leaves a residual 5-10× smaller
    /// than the hub angle's (measured). The learner still knows nothing of A or B.
    RigidBody,
    /// ψ = θ + cᵀq with c identified from the window's own rows at every re-solve: the hub
    /// row of the linearised arm, M_θθθ̈ + M_θqq̈ = τ, integrated over each row, is linear in
    /// (c, 1/M_θθ), solved by column-pivoted QR; the design arm's c while the rows do not
    /// determine it. For payloads far from the design one, where the design c is off
    /// (measured: a grasp of 0.3 or 0.5 kg on the 0 kg design re-learned within 1 % after 1.75 s,
    /// against 9.7 and 14.8 s with the design arm's c).
    #[default]
    Identified,
}

/// Change detection from data (no knowledge of the payload), and what follows a detection.
///
/// **Statistic.** With the (P, K) of the last accepted solve of a full window, every data row's
/// off-policy Bellman equation δ(xᵀPx) + ∫xᵀQx − ∫xᵀKᵀRKx − 2∫uᵀRKx = 0 holds while the plant
/// is the one the data came from. The relative residual of the last `rows` rows merged into one
/// interval (the residual over the sum of the terms' magnitudes; merging grows the integrals
/// while the end-point noise of δ(xᵀPx) stays) is divided by its largest value over the
/// accepted window (floored at `min_baseline`); above `threshold` a change is detected. The detector runs only
/// on values of a full window.
///
/// **After a detection.** Rows from before the oldest merged row, plus the data filter's
/// settling time, are dropped (no window straddles a detected change); the gain whose stored
/// value fits the first `rows` new rows best (the gains in force before earlier changes, and
/// the one just left) takes over at once; a boost exploration (a Schroeder multisine,
/// `boost_amplitude_n_m` over `boost_freq_*`, raised-cosine onset and end of `boost_ramp_s`,
/// faded out as |θ − θ_d| nears `boost_max_error_rad`) runs for `boost_duration_s`; once
/// `min_rows` new rows are in, RADP re-solves at every row, and a gain is accepted when it
/// agrees with the previous admissible one to `confirm_tolerance`; the window then grows to its
/// full length, re-solved every `resolve_every_rows`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChangeDetection {
    /// Detection on.
    pub enabled: bool,
    /// Alarm threshold, in multiples of the largest merged ρ of the accepted window.
    pub threshold: f64,
    /// Rows averaged by the alarm.
    pub rows: usize,
    /// Rows after a detection before the first re-solve (at most the window's length).
    pub min_rows: usize,
    /// Total amplitude of the boost exploration \[N m\] (added to the persistent one).
    pub boost_amplitude_n_m: f64,
    /// Boost duration \[s\], raised-cosine onset and end included.
    pub boost_duration_s: f64,
    /// Onset (and end) of the boost's raised-cosine envelope \[s\]: no torque step to ring the
    /// modes.
    pub boost_ramp_s: f64,
    /// Band of the boost's sines \[rad/s\].
    pub boost_freq_min_rad_s: f64,
    /// Band of the boost's sines \[rad/s\].
    pub boost_freq_max_rad_s: f64,
    /// Number of sines of the boost (Schroeder phases).
    pub boost_terms: usize,
    /// The tracking error bound \[rad\]: the boost is faded out linearly from full at half this
    /// |θ − θ_d| to none at it.
    pub boost_max_error_rad: f64,
    /// Floor of the baseline: a value fits its own window better than new data of another kind
    /// (a step after data at rest), by about the accuracy of its gain; residuals below
    /// `threshold × min_baseline` are not alarms.
    pub min_baseline: f64,
    /// After a detection a learned gain is accepted only when it agrees with the previous
    /// admissible one (one row earlier) to this relative difference.
    pub confirm_tolerance: f64,
}

impl Default for ChangeDetection {
    /// Measured on the shipped schedules (noise-free): the grasp is detected 0.20 s and the
    /// release 0.05 s after the switch, the three changes of the multi-step run after 0.20,
    /// 0.05 and 0.05 s, and neither the grasp/release run without a change nor the multi-step
    /// run raises a false alarm (threshold 8 on the window's largest merged residual; with 15
    /// on its RMS, the multi-step run raised one at 76 s). `tests/varying.rs`. The boost band
    /// 0.5-2 rad/s: the slow model holds there to (ω/ω_1)² ≲ 1 % (faster sines bias the gain),
    /// and its Schroeder multisine makes a 1.5 s window of data full rank (the persistent
    /// 0.3-2 rad/s sines do not: rank 3-4 of 5 at rest). The 1 s raised-cosine onset: a 0.3 s
    /// onset rang the modes enough to break the first 2 s of rows (P_0 indefinite).
    fn default() -> Self {
        Self {
            enabled: true,
            threshold: 8.0,
            rows: 4,
            min_rows: 30,
            boost_amplitude_n_m: 0.2,
            boost_duration_s: 3.0,
            boost_ramp_s: 1.0,
            boost_freq_min_rad_s: 0.5,
            boost_freq_max_rad_s: 2.0,
            boost_terms: 6,
            boost_max_error_rad: 0.05,
            confirm_tolerance: 2e-3,
            min_baseline: 1e-6,
        }
    }
}

impl ChangeDetection {
    /// The boost's envelope at `since` seconds after the detection (0 outside the boost).
    fn envelope(&self, since: f64) -> f64 {
        let (d, r) = (self.boost_duration_s, self.boost_ramp_s.min(0.5 * self.boost_duration_s));
        if !(since >= 0.0 && since < d) {
            return 0.0;
        }
        let edge = since.min(d - since);
        if r > 0.0 && edge < r { 0.5 - 0.5 * (std::f64::consts::PI * edge / r).cos() } else { 1.0 }
    }

    /// Checks every option; the error names it (`detection.<key>`).
    pub fn validate(&self) -> Result<(), CompositeError> {
        let bad = |name, value, expected| Err(CompositeError::InvalidParameter { name, value, expected });
        if !(self.threshold.is_finite() && self.threshold > 0.0) {
            return bad("detection.threshold", self.threshold, "a finite threshold > 0");
        }
        if self.rows == 0 {
            return bad("detection.rows", 0.0, "an integer >= 1");
        }
        if self.min_rows < 5 {
            return bad("detection.min_rows", self.min_rows as f64, "at least 5 rows (the rank condition needs n(n+1)/2 + mn = 5)");
        }
        for (name, v) in [
            ("detection.boost_amplitude_n_m", self.boost_amplitude_n_m),
            ("detection.boost_duration_s", self.boost_duration_s),
            ("detection.boost_ramp_s", self.boost_ramp_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, v, "a finite value >= 0");
            }
        }
        if !(self.boost_freq_min_rad_s.is_finite() && self.boost_freq_min_rad_s > 0.0) {
            return bad("detection.boost_freq_min_rad_s", self.boost_freq_min_rad_s, "a finite frequency > 0");
        }
        if !(self.boost_freq_max_rad_s.is_finite() && self.boost_freq_max_rad_s >= self.boost_freq_min_rad_s) {
            return bad("detection.boost_freq_max_rad_s", self.boost_freq_max_rad_s, "a finite frequency >= boost_freq_min_rad_s");
        }
        if !(1..=1000).contains(&self.boost_terms) {
            return bad("detection.boost_terms", self.boost_terms as f64, "an integer in 1..=1000");
        }
        if !(self.min_baseline.is_finite() && self.min_baseline > 0.0) {
            return bad("detection.min_baseline", self.min_baseline, "a finite floor > 0");
        }
        if !(self.confirm_tolerance > 0.0) {
            return bad("detection.confirm_tolerance", self.confirm_tolerance, "a relative tolerance > 0");
        }
        if !(self.boost_max_error_rad > 0.0) {
            return bad("detection.boost_max_error_rad", self.boost_max_error_rad, "a bound > 0 (inf: none)");
        }
        Ok(())
    }
}

impl Default for RelearnOptions {
    fn default() -> Self {
        Self {
            enabled: true,
            // 0.015 N m over 0.3-2 rad/s: θ ripple ≲ 1e-2 rad (inside the 2 % band), and far enough
            // below ω_1 ≈ 20 rad/s that the slow model holds to (ω/ω_1)² ≲ 1 % (faster
            // exploration, e.g. 2-6 rad/s, biased the learned gain by 2-6 %, measured).
            exploration: SumOfSines::sines(10, 0.015, 0.3, 2.0),
            interval_s: 0.05,
            window_rows: 200,
            resolve_every_rows: 20,
            weights: SlowWeights::PAPER,
            // No residual bound: a window's fit is judged by the re-learning's own acceptance rules
            // (confirmation, outliers), and transients after a change raise its residual.
            radp: RadpOptions {
                stop: KleinmanOptions { tolerance: 1e-8, max_iterations: 30 },
                rank_tolerance: 1e-3,
                max_relative_residual: f64::INFINITY,
            },
            max_relative_change: 0.5,
            guard_after_setpoint_s: 3.0,
            detection: ChangeDetection::default(),
            // 20 rad/s, not the learning phase's 10: after a detected change the rows are kept
            // only from the filter's settling time (to 1 %) on, 0.33 s at 20 rad/s against
            // 0.66 s at 10, and the grasp of the shipped run leaves 2 s before the next step.
            filter: Some(DataFilter { cutoff_rad_s: 20.0, order: 2 }),
            slow_coordinate: SlowCoordinate::Identified,
        }
    }
}

impl RelearnOptions {
    fn validate(&self, sample_time_s: f64) -> Result<usize, CompositeError> {
        let required = adp::radp::n_quadratic(2) + 2;
        if self.window_rows < required {
            return Err(CompositeError::InvalidParameter {
                name: "window_rows",
                value: self.window_rows as f64,
                expected: "at least n(n+1)/2 + mn = 5 rows (the rank condition cannot hold on fewer)",
            });
        }
        if self.resolve_every_rows == 0 {
            return Err(CompositeError::InvalidParameter { name: "resolve_every_rows", value: 0.0, expected: "an integer >= 1" });
        }
        let per = (self.interval_s / sample_time_s).round();
        if !(self.interval_s.is_finite() && per >= 1.0) {
            return Err(CompositeError::InvalidParameter {
                name: "interval_s",
                value: self.interval_s,
                expected: "at least one sample time",
            });
        }
        if !(self.max_relative_change > 0.0) {
            return Err(CompositeError::InvalidParameter {
                name: "max_relative_change",
                value: self.max_relative_change,
                expected: "a value > 0",
            });
        }
        self.detection.validate()?;
        if let Some(f) = self.filter {
            f.validate()?;
        }
        Ok(per as usize)
    }
}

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
    /// RADP failed otherwise (its error).
    SolverError(String),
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
    /// The controller refused the gain (its error).
    RefusedByController(String),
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
            Decision::SolverError(e) => write!(f, "{e}"),
            Decision::NotPositiveDefinite => write!(f, "learned P is not positive definite"),
            Decision::GainNotPositive => write!(f, "learned gain is not positive"),
            Decision::Outlier { relative_change, bound } => write!(f, "outlier: relative change {relative_change:.3} above {bound}"),
            Decision::AwaitingConfirmation { distance, tolerance } => {
                write!(f, "awaiting confirmation: {distance:.2e} from the previous candidate (needs <= {tolerance})")
            }
            Decision::RefusedByController(e) => write!(f, "refused by the controller: {e}"),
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
    /// The LQR gain of the payload in force (filled in by [`run_varying`], unknown to the controller).
    pub k_lqr_current: [f64; 2],
    /// ‖k_before − K_lqr‖/‖K_lqr‖.
    pub error_before: f64,
    /// ‖k_learned − K_lqr‖/‖K_lqr‖ (NaN if none).
    pub error_learned: f64,
}

/// Where the re-learning stands.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// The sliding window, re-solved every `resolve_every_rows` once full.
    Steady,
    /// After a detected change, before a gain is accepted: re-solved at every new row once the
    /// window holds `min_rows`; a candidate must agree with the previous one.
    Searching {
        /// The previous admissible candidate.
        candidate: Option<[f64; 2]>,
    },
    /// After the first accepted gain of a change, while the window grows to full length:
    /// re-solved every `resolve_every_rows`; a solve is accepted when it agrees with the
    /// previous one (a short window's solves wander, measured: 0.07 % then 2.3 % a second later).
    Growing {
        /// The previous solve (the gain accepted last, at first).
        candidate: Option<[f64; 2]>,
    },
}

/// An accepted gain with its learned value function and the residual scale of its window.
#[derive(Debug, Clone, PartialEq)]
struct Value {
    /// (P11, P12, P22).
    p: [f64; 3],
    k: [f64; 2],
    /// The c of ψ = θ + cᵀq its rows were formed with.
    c: Vec<f64>,
    /// The largest relative residual of `rows` merged rows over the accepted window, floored at
    /// `min_baseline`.
    baseline: f64,
}

/// The Bellman residual of one row (or of merged rows) under (P, K), and the sum of its terms'
/// magnitudes: δ(xᵀPx) + ∫xᵀQx − ∫xᵀKᵀRKx − 2∫uᵀRKx, which vanishes on data of the plant whose
/// value P is.
fn bellman_terms(w: SlowWeights, p: &[f64; 3], k: &[f64; 2], row: &SlowRow) -> (f64, f64) {
    let quad = |x: &[f64; 2]| p[0] * x[0] * x[0] + 2.0 * p[1] * x[0] * x[1] + p[2] * x[1] * x[1];
    let d = quad(&row.x1) - quad(&row.x0);
    let i = &row.ints; // ∫x1², ∫x1x2, ∫x2², ∫x1u, ∫x2u
    let (q, r) = (w.q, w.r);
    let xqx = q[0] * i[0] + q[1] * i[2];
    let xkrkx = r * (k[0] * k[0] * i[0] + 2.0 * k[0] * k[1] * i[1] + k[1] * k[1] * i[2]);
    let urkx = r * (k[0] * i[3] + k[1] * i[4]);
    (d + xqx - xkrkx - 2.0 * urkx, d.abs() + xqx.abs() + xkrkx.abs() + 2.0 * urkx.abs())
}

/// |Σ residual| / Σ scale of merged rows (0 for no scale): the relative residual of the
/// merged interval, whose end-point noise does not grow with its length.
fn merged_rho(terms: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (res, scale) = terms.fold((0.0, 0.0), |(a, b), (r, s)| (a + r, b + s));
    if scale > 0.0 { res.abs() / scale } else { 0.0 }
}

/// One data row as moments of the full state z = [θ − θ_d, q, θ̇, q̇] (filtered), enough to
/// form the row of any angle ψ = θ + cᵀq afterwards ([`Row::project`]): c can then be
/// identified from the same rows.
#[derive(Debug, Clone)]
struct Row {
    /// Start time \[s\].
    t0: f64,
    z0: Vec<f64>,
    z1: Vec<f64>,
    /// ∫zzᵀ (the distinct products in `adp::radp::write_integrand`'s order), ∫z u, ∫u.
    ints: Vec<f64>,
}

/// A data row of RADP on x = [ψ − θ_d, ψ̇]: the ends and ∫[x̄, x⊗u].
#[derive(Debug, Clone, Copy)]
struct SlowRow {
    x0: [f64; 2],
    x1: [f64; 2],
    ints: [f64; 5],
}

impl Row {
    /// The row of ψ = θ + cᵀq.
    fn project(&self, c: &[f64]) -> SlowRow {
        let nz = self.z0.len();
        // The weights of ψ = θ + cᵀq (w0) and of ψ̇ = θ̇ + cᵀq̇ (w1) on the state's layout.
        let (mut w0, mut w1) = (vec![0.0; nz], vec![0.0; nz]);
        let v0 = crate::scenario::one_link_mut(&mut w0);
        v0.theta[0] = 1.0;
        v0.q.copy_from_slice(&c[..v0.q.len()]);
        let v1 = crate::scenario::one_link_mut(&mut w1);
        v1.theta_dot[0] = 1.0;
        v1.q_dot.copy_from_slice(&c[..v1.q_dot.len()]);
        let dot = |w: &[f64], z: &[f64]| w.iter().zip(z).map(|(a, b)| a * b).sum::<f64>();
        let quad = |a: &[f64], b: &[f64]| {
            let mut s = 0.0;
            for i in 0..nz {
                if a[i] == 0.0 {
                    continue;
                }
                for j in 0..nz {
                    if b[j] != 0.0 {
                        s += a[i] * b[j] * self.ints[sym_index(nz, i, j)];
                    }
                }
            }
            s
        };
        let nzz = nz * (nz + 1) / 2;
        let zu = &self.ints[nzz..nzz + nz];
        SlowRow {
            x0: [dot(&w0, &self.z0), dot(&w1, &self.z0)],
            x1: [dot(&w0, &self.z1), dot(&w1, &self.z1)],
            ints: [quad(&w0, &w0), quad(&w0, &w1), quad(&w1, &w1), dot(&w0, zu), dot(&w1, zu)],
        }
    }

    /// The hub row's velocity relation over the row, Δθ̇ + cᵀΔq̇ = G∫u (M_θθθ̈ + M_θqq̈ = τ of
    /// the linearised arm, G = 1/M_θθ): its coefficients [Δq̇, −∫u] and right side −Δθ̇.
    fn hub_relation(&self) -> (Vec<f64>, f64) {
        let nz = self.z0.len();
        let (z0, z1) = (crate::scenario::one_link(&self.z0), crate::scenario::one_link(&self.z1));
        let mut a: Vec<f64> = z1.q_dot.iter().zip(z0.q_dot).map(|(b, a)| b - a).collect();
        a.push(-self.ints[nz * (nz + 1) / 2 + nz]);
        (a, -(z1.hub_rate() - z0.hub_rate()))
    }
}

/// c of ψ = θ + cᵀq identified from the rows' hub relation: the first mode's coefficient and
/// G = 1/M_θθ by column-pivoted QR least squares (columns scaled to unit norm first), the higher
/// modes' coefficients kept at `design` (their coordinates are too small at the slow band to
/// determine them: measured, c_2 came out 100× off on 1.5 s of rows while c_1 and G were right
/// to 1e-3). None if the rows do not determine it (fewer than 10 rows, a scaled pivot below
/// 1e-6 of the largest, or G ≤ 0).
fn identify_coupling(rows: &VecDeque<Row>, design: &[f64]) -> Option<Vec<f64>> {
    let first = rows.front()?;
    let n = (first.z0.len() - 2) / 2;
    let l = rows.len();
    if n == 0 || l < 10 {
        return None;
    }
    let mut a = faer::Mat::<f64>::zeros(l, 2);
    let mut y = faer::Mat::<f64>::zeros(l, 1);
    for (r, row) in rows.iter().enumerate() {
        let (coef, rhs) = row.hub_relation();
        // Δθ̇ + c_1Δq̇_1 + Σ_(i>1) c_i^design Δq̇_i = G∫u.
        a[(r, 0)] = coef[0];
        a[(r, 1)] = coef[n];
        y[(r, 0)] = rhs - (1..n).map(|i| design[i] * coef[i]).sum::<f64>();
    }
    let scale: Vec<f64> = (0..2).map(|c| (0..l).map(|r| a[(r, c)].powi(2)).sum::<f64>().sqrt()).collect();
    if scale.iter().any(|s| !(*s > 0.0 && s.is_finite())) {
        return None;
    }
    for c in 0..2 {
        for r in 0..l {
            a[(r, c)] /= scale[c];
        }
    }
    let qr = a.col_piv_qr();
    let rd = qr.thin_R();
    let (rmax, rmin) = (0..2).fold((0.0f64, f64::INFINITY), |(x, y), i| (x.max(rd[(i, i)].abs()), y.min(rd[(i, i)].abs())));
    if !(rmin > 1e-6 * rmax) {
        return None;
    }
    let sol = qr.solve_lstsq(&y);
    let (c1, g) = (sol[(0, 0)] / scale[0], sol[(1, 0)] / scale[1]);
    if !(g > 0.0 && c1.is_finite()) {
        return None;
    }
    let mut c = design.to_vec();
    c[0] = c1;
    Some(c)
}

/// The data row being accumulated.
#[derive(Debug, Clone, Default)]
struct RowAccumulator {
    /// z at the row's start (None before the first sample).
    start: Option<Vec<f64>>,
    /// ∫zzᵀ (packed), ∫z u, ∫u so far.
    ints: Vec<f64>,
    /// Samples so far.
    samples: usize,
    /// False once the row spans a setpoint change.
    valid: bool,
    /// Start time \[s\].
    start_time_s: f64,
}

impl RowAccumulator {
    fn start(z: Vec<f64>, len: usize, t: f64) -> Self {
        Self { start: Some(z), ints: vec![0.0; len], samples: 0, valid: true, start_time_s: t }
    }
}

/// Writes [z̄, z u, u] (`adp::radp::write_integrand` of z and u, then u) for z with θ_d
/// subtracted from its first entry; `shifted` is scratch of z's length.
fn write_moments(z: &[f64], setpoint: f64, u: f64, shifted: &mut [f64], out: &mut [f64]) {
    shifted.copy_from_slice(z);
    shifted[0] -= setpoint;
    let (integrand, last) = out.split_at_mut(out.len() - 1);
    write_integrand(shifted, &[u], integrand);
    last[0] = u;
}

/// The composite controller with online RADP re-learning of its slow gain.
///
/// Every sample it filters the measured state z = [θ, q, θ̇, q̇] and the input alike
/// (`RelearnOptions::filter`) and accumulates, by the trapezoidal rule at the sample rate, the
/// moments ∫zzᵀ, ∫z u, ∫u; every `interval_s` it closes a data row (rows that span a setpoint
/// change are dropped, since x^s jumps there, and so are rows in a guard time after it). At each
/// re-solve the rows are projected onto x = [ψ − θ_d, ψ̇], ψ = θ + cᵀq (`SlowCoordinate`), and
/// RADP runs from the current gain: once the window holds `window_rows` rows every
/// `resolve_every_rows` new rows, and after a detected change as [`ChangeDetection`] describes.
/// Rule: the new gain is taken if RADP converged with the rank condition met, the learned P is
/// positive definite, both gains are positive (necessary for the slow double integrator to be
/// stabilised), it moved by at most `max_relative_change` and, after a change, it agrees with the
/// previous solve to `confirm_tolerance`; otherwise the old gain is kept and the event records why.
/// The fast law is not re-designed: the controller is not told the payload.
#[derive(Debug, Clone)]
pub struct RelearningController {
    inner: CompositeController,
    schedule: Vec<(f64, f64)>,
    options: RelearnOptions,
    per_row: usize,
    k: [f64; 2],
    window: VecDeque<Row>,
    rows_since_solve: usize,
    /// Whether a sample has been seen (the data start at the first).
    started: bool,
    /// The data state z = [θ, q, θ̇, q̇] (filtered) at the previous sample, its filtered input,
    /// the input held from it, and θ_d in force at it.
    prev_z: Vec<f64>,
    prev_uf: f64,
    prev_input: f64,
    prev_sp: f64,
    /// Scratch: the raw z of this sample, z with θ_d subtracted, and the moments at the
    /// interval's two ends (with the θ_d the end moments were formed with).
    z_raw: Vec<f64>,
    z_shifted: Vec<f64>,
    g0: Vec<f64>,
    g1: Vec<f64>,
    g1_setpoint: f64,
    /// c of the data angle ψ = θ + cᵀq in force (the design arm's, or identified; zero: θ).
    c: Vec<f64>,
    /// The design arm's c.
    design_c: Vec<f64>,
    row: RowAccumulator,
    filter: Option<FilterState>,
    last_setpoint_change_s: f64,
    dt: f64,
    events: Vec<RelearnEvent>,
    gain_history: Vec<GainChange>,
    ebuf: [f64; 1],
    exploration: SinesTracker,
    last: Split,
    failure: Option<CompositeError>,
    /// The value of the last accepted solve (the detector's reference).
    value: Option<Value>,
    /// (residual, scale) of the newest rows under `value`.
    recent: VecDeque<(f64, f64)>,
    /// The values of the gains accepted before each detected change (and the first), for
    /// recall when the arm returns to a load it has carried.
    library: Vec<Value>,
    /// When the last boost began (−∞: none).
    boost_start: f64,
    boost: SinesTracker,
    phase: Phase,
    /// Whether the stored gains were tried since the last detection.
    recalled: bool,
    detections: Vec<f64>,
    residuals: Vec<DetectionSample>,
}

impl RelearningController {
    /// Builds the controller from the nominal decomposition, an initial gain and the schedule.
    pub fn new(
        dec: Decomposition,
        k0: [f64; 2],
        fast: FastLaw,
        schedule: Vec<(f64, f64)>,
        options: RelearnOptions,
        sample_time_s: f64,
    ) -> Result<Self, CompositeError> {
        Self::with_slow_law(dec, SlowLaw::Gain(k0), fast, schedule, options, sample_time_s)
    }

    /// [`Self::new`] for any slow law; re-learning (`options.enabled`) needs a gain law.
    pub fn with_slow_law(
        dec: Decomposition,
        slow: SlowLaw,
        fast: FastLaw,
        schedule: Vec<(f64, f64)>,
        options: RelearnOptions,
        sample_time_s: f64,
    ) -> Result<Self, CompositeError> {
        let per_row = options.validate(sample_time_s)?;
        if options.exploration.channels() != 1 {
            return Err(CompositeError::InvalidParameter {
                name: "relearning exploration channels",
                value: options.exploration.channels() as f64,
                expected: "1 (one actuator)",
            });
        }
        let k0 = match slow {
            SlowLaw::Gain(k) => k,
            SlowLaw::Fuzzy(_) if options.enabled => {
                return Err(CompositeError::InvalidParameter {
                    name: "relearning.enabled",
                    value: 1.0,
                    expected: "a slow law with a gain to re-learn (the fuzzy law has none)",
                });
            }
            SlowLaw::Fuzzy(_) => [f64::NAN; 2],
        };
        let first = schedule.first().map_or(0.0, |s| s.1);
        let n = dec.n_modes();
        let nz = 2 * n + 2;
        let moments = nz * (nz + 1) / 2 + nz + 1;
        let c = match options.slow_coordinate {
            SlowCoordinate::Hub => vec![0.0; n],
            SlowCoordinate::RigidBody | SlowCoordinate::Identified => dec.rigid_body_coupling().iter().copied().collect(),
        };
        let inner = CompositeController::new(dec, slow, fast, first, None)?;
        Ok(Self {
            inner,
            schedule,
            per_row,
            k: k0,
            window: VecDeque::with_capacity(options.window_rows + 1),
            rows_since_solve: 0,
            started: false,
            prev_z: vec![0.0; nz],
            prev_uf: 0.0,
            prev_input: 0.0,
            prev_sp: 0.0,
            z_raw: vec![0.0; nz],
            z_shifted: vec![0.0; nz],
            g0: vec![0.0; moments],
            g1: vec![0.0; moments],
            g1_setpoint: f64::NAN,
            design_c: c.clone(),
            c,
            row: RowAccumulator::default(),
            filter: match options.filter {
                Some(f) => Some(FilterState::new(f, &vec![0.0; nz], &[0.0])?),
                None => None,
            },
            last_setpoint_change_s: 0.0,
            dt: sample_time_s,
            events: vec![],
            gain_history: vec![GainChange { time_s: 0.0, k: k0 }],
            ebuf: [0.0],
            exploration: SinesTracker::new(options.exploration.clone())?,
            last: Split::default(),
            failure: None,
            value: None,
            recent: VecDeque::new(),
            library: vec![],
            boost_start: f64::NEG_INFINITY,
            boost: {
                let d = options.detection;
                SinesTracker::new(SumOfSines::multisine(
                    d.boost_terms,
                    d.boost_amplitude_n_m,
                    d.boost_freq_min_rad_s,
                    d.boost_freq_max_rad_s,
                ))?
            },
            phase: Phase::Steady,
            recalled: false,
            detections: vec![],
            residuals: vec![],
            options,
        })
    }

    /// The parts of the last control (τ^s with the exploration, τ^f, s).
    pub fn last_split(&self) -> Split {
        self.last
    }

    /// The slow law in force.
    pub fn slow(&self) -> SlowLaw {
        self.inner.slow()
    }

    /// Times of the detected changes.
    pub fn detections(&self) -> &[f64] {
        &self.detections
    }

    /// (time, ρ/baseline) of every row checked by the detector.
    pub fn detection_statistic(&self) -> &[DetectionSample] {
        &self.residuals
    }

    /// The value of (P, K) on the accepted window, with its baseline: the largest relative
    /// residual of every run of `rows` consecutive rows, floored at `min_baseline`.
    fn value_of(&self, p: [f64; 3], k: [f64; 2]) -> Value {
        let n = self.options.detection.rows.max(1);
        let c = self.c.clone();
        let terms: Vec<(f64, f64)> = self.window.iter().map(|row| bellman_terms(self.options.weights, &p, &k, &row.project(&c))).collect();
        let rhos: Vec<f64> = terms.windows(n.min(terms.len()).max(1)).map(|w| merged_rho(w.iter().copied())).collect();
        // The largest, not the RMS: the window mixes rows at rest and in motion, whose relative
        // residuals differ by the slow model's mismatch; with the RMS, data at rest after a
        // window with a step raised a false alarm (multi-step run, 76 s; measured).
        let largest = rhos.iter().copied().fold(0.0f64, f64::max);
        Value { p, k, c, baseline: largest.max(self.options.detection.min_baseline) }
    }

    /// Checks a new row against the value of the gain in force; true on a detected change.
    /// Runs only on the value of a full window (phase Steady): a value learned from the short
    /// window after a change fits its own data better than data of another kind (a step after
    /// data at rest), so its in-sample baseline would raise false alarms.
    fn detect(&mut self, t: f64, row: &Row) -> bool {
        let opts = self.options.detection;
        let Some(v) = self.value.as_ref().filter(|_| opts.enabled && self.phase == Phase::Steady) else { return false };
        let terms = bellman_terms(self.options.weights, &v.p, &v.k, &row.project(&v.c));
        let baseline = v.baseline;
        self.recent.push_back(terms);
        if self.recent.len() > opts.rows.max(1) {
            self.recent.pop_front();
        }
        if self.recent.len() < opts.rows.max(1) {
            return false;
        }
        let z = merged_rho(self.recent.iter().copied()) / baseline;
        self.residuals.push(DetectionSample { time_s: t, ratio: z });
        z > opts.threshold
    }

    /// After a detection, once `rows` rows are in: the stored gain whose value fits them best
    /// (smallest merged relative Bellman residual; the gain in force before the change is
    /// among them) takes over at once, until a gain learned from the new data is accepted.
    fn recall(&mut self, t: f64) {
        let n = self.options.detection.rows.max(1);
        if self.library.is_empty() || self.window.len() < n {
            return;
        }
        let rows: Vec<&Row> = self.window.iter().rev().take(n).collect();
        let w = self.options.weights;
        let fit = |v: &Value| merged_rho(rows.iter().map(|row| bellman_terms(w, &v.p, &v.k, &row.project(&v.c))));
        let Some((rho, v)) = self.library.iter().map(|v| (fit(v), v.clone())).min_by(|a, b| a.0.total_cmp(&b.0)) else { return };
        // No hysteresis: measured, the fit of the gain in force over the best one's was 1.6 and
        // 6 on true changes and 10 after the one false alarm of the shipped runs (multi-step,
        // 76 s), so no factor separates them.
        let current = self.library.iter().find(|w| w.k == self.k).map_or(f64::NAN, fit);
        let mut event = RelearnEvent {
            time_s: t,
            k_before: self.k,
            k_learned: Some(v.k),
            decision: Decision::Recalled { relative_residual: rho, in_force_residual: current, switched: false },
            rank: 0,
            k_lqr_current: [f64::NAN; 2],
            error_before: f64::NAN,
            error_learned: f64::NAN,
        };
        // A stored gain is a gain that was accepted, finite: the controller takes it.
        if v.k != self.k && self.inner.set_slow(SlowLaw::Gain(v.k)).is_ok() {
            event.decision = Decision::Recalled { relative_residual: rho, in_force_residual: current, switched: true };
            self.k = v.k;
            self.gain_history.push(GainChange { time_s: t, k: v.k });
        }
        self.events.push(event);
    }

    /// The re-solve events.
    pub fn events(&self) -> &[RelearnEvent] {
        &self.events
    }
    /// (time, gain) each time the gain changed, starting with the initial one.
    pub fn gain_history(&self) -> &[GainChange] {
        &self.gain_history
    }

    fn setpoint_at(&self, t: f64) -> f64 {
        in_force(&self.schedule, |s| s.0, t).map_or(0.0, |s| s.1)
    }

    /// A completed data row: checked by the detector, then added to the window.
    fn close_row(&mut self, t: f64, row: Row) {
        if self.detect(t, &row) {
            // A change, somewhere in the merged rows that raised the alarm: rows are kept only
            // from the data filter's settling time after the oldest of them (the filter's
            // memory of the old plant; none without a filter), so no window straddles a
            // detected change.
            let n = self.options.detection.rows.max(1);
            // The oldest of the other n − 1 merged rows (fewer if the window is shorter).
            let oldest = if n > 1 { self.window.get(self.window.len().saturating_sub(n - 1)) } else { None };
            let change_s = oldest.map_or(row.t0, |r| r.t0);
            let settle = self.filter.as_ref().map_or(0.0, |f| f.filter().settling_time_s(1e-2));
            self.detections.push(t);
            if let Some(v) = self.value.take() {
                // One entry per load: a gain within 1 % of a stored one replaces it.
                self.library.retain(|w| crate::scenario::gain_error(w.k, v.k) > 1e-2);
                self.library.push(v);
            }
            let old = std::mem::take(&mut self.window);
            self.window.extend(old.into_iter().filter(|r| r.t0 >= change_s + settle));
            if row.t0 >= change_s + settle {
                self.window.push_back(row);
            }
            self.recalled = false;
            self.rows_since_solve = self.window.len();
            self.recent.clear();
            self.phase = Phase::Searching { candidate: None };
            self.boost_start = t;
            tracing::debug!(time = t, change_s, kept = self.window.len(), "payload change detected");
        } else {
            self.window.push_back(row);
        }
        if self.window.len() > self.options.window_rows {
            self.window.pop_front();
        }
        self.rows_since_solve += 1;
    }

    /// After each row boundary: the recall after a detection, the phase, and a re-solve when due.
    fn after_row(&mut self, t: f64) {
        if matches!(self.phase, Phase::Searching { .. }) && !self.recalled && self.window.len() >= self.options.detection.rows.max(1) {
            self.recalled = true;
            self.recall(t);
        }
        let full = self.window.len() == self.options.window_rows;
        if full && matches!(self.phase, Phase::Growing { .. }) {
            self.phase = Phase::Steady;
        }
        // A window shorter than min_rows re-solves once it is full.
        let min_rows = self.options.detection.min_rows.min(self.options.window_rows).max(adp::radp::n_quadratic(2) + 2);
        let (enough, every) = match self.phase {
            Phase::Steady => (full, self.options.resolve_every_rows.min(self.window.len())),
            // Re-learn as soon as the data allow.
            Phase::Searching { .. } => (self.window.len() >= min_rows, 1),
            Phase::Growing { .. } => (true, self.options.resolve_every_rows),
        };
        if enough && self.rows_since_solve >= every {
            self.rows_since_solve = 0;
            self.solve(t);
        }
    }

    fn solve(&mut self, t: f64) {
        if self.options.slow_coordinate == SlowCoordinate::Identified
            && let Some(c) = identify_coupling(&self.window, &self.design_c)
        {
            self.c = c;
        }
        let rows: Vec<SlowRow> = self.window.iter().map(|r| r.project(&self.c)).collect();
        let x0: Vec<f64> = rows.iter().flat_map(|r| r.x0).collect();
        let x1: Vec<f64> = rows.iter().flat_map(|r| r.x1).collect();
        let ints: Vec<f64> = rows.iter().flat_map(|r| r.ints).collect();
        let mut event = RelearnEvent {
            time_s: t,
            k_before: self.k,
            k_learned: None,
            decision: Decision::SolverError(String::new()),
            rank: 0,
            k_lqr_current: [f64::NAN; 2],
            error_before: f64::NAN,
            error_learned: f64::NAN,
        };
        let (q, r) = (self.options.weights.q_matrix(), self.options.weights.r_matrix());
        let k0 = mat_from_row_major(&self.k, 1, 2);
        let result = RadpData::from_interval_rows(2, 1, &x0, &x1, &ints)
            .and_then(|d| radp(&d, q.as_ref(), r.as_ref(), k0.as_ref(), &self.options.radp));
        match result {
            Err(e) => {
                event.decision = match e {
                    adp::AdpError::InsufficientExcitation { rank, required, .. } => {
                        event.rank = rank;
                        Decision::InsufficientExcitation { rank, required }
                    }
                    other => Decision::SolverError(other.to_string()),
                };
            }
            Ok(res) => {
                let kn = [res.K()[(0, 0)], res.K()[(0, 1)]];
                event.k_learned = Some(kn);
                event.rank = res.rank;
                let p = res.P();
                let pd = p[(0, 0)] > 0.0 && p[(0, 0)] * p[(1, 1)] - p[(0, 1)] * p[(1, 0)] > 0.0;
                let change = crate::scenario::gain_error(kn, self.k);
                if !pd {
                    event.decision = Decision::NotPositiveDefinite;
                } else if !(kn[0] > 0.0 && kn[1] > 0.0) {
                    event.decision = Decision::GainNotPositive;
                } else if !(change <= self.options.max_relative_change) {
                    event.decision = Decision::Outlier { relative_change: change, bound: self.options.max_relative_change };
                } else if let Phase::Searching { candidate } | Phase::Growing { candidate } = self.phase
                    && !candidate.is_some_and(|c| crate::scenario::gain_error(kn, c) <= self.options.detection.confirm_tolerance)
                {
                    let d = candidate.map_or(f64::NAN, |c| crate::scenario::gain_error(kn, c));
                    event.decision = Decision::AwaitingConfirmation { distance: d, tolerance: self.options.detection.confirm_tolerance };
                    self.phase = match self.phase {
                        Phase::Growing { .. } => Phase::Growing { candidate: Some(kn) },
                        _ => Phase::Searching { candidate: Some(kn) },
                    };
                } else if let Err(e) = self.inner.set_slow(SlowLaw::Gain(kn)) {
                    event.decision = Decision::RefusedByController(e.to_string());
                } else {
                    event.decision = Decision::Accepted { relative_change: change };
                    self.k = kn;
                    self.gain_history.push(GainChange { time_s: t, k: kn });
                    let pv = [p[(0, 0)], 0.5 * (p[(0, 1)] + p[(1, 0)]), p[(1, 1)]];
                    self.value = Some(self.value_of(pv, kn));
                    self.recent.clear();
                    if self.phase != Phase::Steady {
                        self.phase = Phase::Growing { candidate: Some(kn) };
                    }
                }
            }
        }
        tracing::debug!(time = t, accepted = event.decision.accepted(), decision = %event.decision, "RADP re-solve");
        self.events.push(event);
    }
}

impl Controller for RelearningController {
    /// A state of the wrong length, a non-finite state or time, or a `u` that is not of length
    /// 1 writes NaN into `u` and keeps the error for [`RelearningController::take_failure`]
    /// (the [`Controller`] interface cannot return it); nothing is learned from that sample.
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        if let Err(e) = self.control_checked(t, x, u) {
            u.iter_mut().for_each(|v| *v = f64::NAN);
            self.failure.get_or_insert(e);
        }
    }
}

impl RelearningController {
    /// The first error met by [`Controller::control`] since the last call (see there);
    /// [`run_varying`] returns it in place of the simulator's divergence report.
    pub fn take_failure(&mut self) -> Option<CompositeError> {
        self.failure.take().or_else(|| self.inner.take_failure())
    }

    fn control_checked(&mut self, t: f64, x: &[f64], u: &mut [f64]) -> Result<(), CompositeError> {
        let n = self.inner.decomposition().n_modes();
        let nz = 2 * n + 2;
        if u.len() != 1 {
            return Err(CompositeError::InvalidParameter { name: "u (length)", value: u.len() as f64, expected: "1 (one actuator)" });
        }
        if !t.is_finite() {
            return Err(CompositeError::InvalidParameter { name: "t", value: t, expected: "a finite time" });
        }
        // The state's length and finiteness, checked before any data work.
        self.inner.decomposition().slow_state(x, 0.0, 0.0)?;
        let sp = self.setpoint_at(t);
        self.inner.set_setpoint(sp)?;
        // The data: only when re-learning (a fixed gain needs none).
        if self.options.enabled {
            self.z_raw.copy_from_slice(&x[..nz]);
            // Close the previous sample interval of the running row.
            if self.started {
                let psp = self.prev_sp;
                if psp != sp {
                    self.row.valid = false;
                    self.last_setpoint_change_s = t;
                }
                // The data at the new sample: filtered z and input, or the raw state with the held
                // input at both ends of the interval.
                let (uf_start, uf_end) = match self.filter.as_mut() {
                    Some(f) => {
                        f.step(self.dt, &self.z_raw, &[self.prev_input])?;
                        (self.prev_uf, f.input()[0])
                    }
                    None => (self.prev_input, self.prev_input),
                };
                // The interval's start moments are the last interval's end moments when both were
                // formed with the same θ_d and, filtered, with the same (continuous) input; raw
                // data hold a new input over the new interval.
                if self.filter.is_some() && self.g1_setpoint == psp {
                    std::mem::swap(&mut self.g0, &mut self.g1);
                } else {
                    write_moments(&self.prev_z, psp, uf_start, &mut self.z_shifted, &mut self.g0);
                }
                let z_now: &[f64] = match self.filter.as_ref() {
                    Some(f) => f.state(),
                    None => &self.z_raw,
                };
                write_moments(z_now, psp, uf_end, &mut self.z_shifted, &mut self.g1);
                self.g1_setpoint = psp;
                self.prev_z.copy_from_slice(z_now);
                for (acc, (a, b)) in self.row.ints.iter_mut().zip(self.g0.iter().zip(&self.g1)) {
                    *acc += 0.5 * self.dt * (a + b);
                }
                self.row.samples += 1;
                if self.row.samples == self.per_row {
                    let guarded = self.row.start_time_s < self.last_setpoint_change_s + self.options.guard_after_setpoint_s;
                    let mut z_end = self.prev_z.clone();
                    z_end[0] -= psp;
                    let mut z_next = self.prev_z.clone();
                    z_next[0] -= sp;
                    let start = self.row.start.take();
                    if self.row.valid
                        && !guarded
                        && let Some(start) = start
                    {
                        let row = Row { t0: self.row.start_time_s, z0: start, z1: z_end, ints: std::mem::take(&mut self.row.ints) };
                        self.close_row(t, row);
                    }
                    let len = self.g0.len();
                    self.row = RowAccumulator::start(z_next, len, t);
                    self.after_row(t);
                }
                self.prev_uf = uf_end;
            } else {
                // The first sample: the filter starts at rest here, with no input before it.
                self.started = true;
                if let Some(f) = self.filter.as_mut() {
                    f.reset(&self.z_raw, &[0.0])?;
                }
                self.prev_z.copy_from_slice(&self.z_raw);
                let mut z0 = self.z_raw.clone();
                z0[0] -= sp;
                let len = self.g0.len();
                self.row = RowAccumulator::start(z0, len, t);
                self.prev_uf = 0.0;
            }
        }
        self.prev_sp = sp;
        let parts = self.inner.evaluate(t, x)?;
        self.exploration.eval(t, &mut self.ebuf)?;
        let since = t - self.boost_start;
        let d = self.options.detection;
        if since >= 0.0 && since < d.boost_duration_s {
            // The tracking error bound: full boost up to half the bound, none at the bound.
            let err = (crate::scenario::one_link(x).hub_angle() - sp).abs() / d.boost_max_error_rad;
            let fade = (2.0 - 2.0 * err).clamp(0.0, 1.0);
            let mut b = [0.0];
            self.boost.eval(t, &mut b)?;
            self.ebuf[0] += d.envelope(since) * fade * b[0];
        }
        self.last = Split { slow: parts.slow + self.ebuf[0], ..parts };
        u[0] = self.last.slow + parts.fast;
        self.prev_input = u[0];
        Ok(())
    }
}

/// The slow gain taking effect at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GainChange {
    /// When the gain took effect \[s\].
    pub time_s: f64,
    /// The gain from then on (u^s = −K x_s).
    pub k: [f64; 2],
}

/// The gain in force just before a check time (each payload switch and the end of the run),
/// against the LQR gain of the payload it was controlling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GainCheck {
    /// The check time \[s\].
    pub time_s: f64,
    /// The gain in force just before it.
    pub k: [f64; 2],
    /// ‖K − K_lqr‖/‖K_lqr‖ with the LQR gain of the payload in force just before it.
    pub gain_error: f64,
}

/// One row the change detector checked.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DetectionSample {
    /// The row's time \[s\].
    pub time_s: f64,
    /// ρ/baseline: the merged relative Bellman residual of the last rows over the baseline of
    /// the gain in force; a change is detected above [`ChangeDetection::threshold`].
    pub ratio: f64,
}

/// The tracking of one setpoint step, measured until the next step (or the end).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepMetrics {
    /// When the step was commanded \[s\].
    pub time_s: f64,
    /// The payload in force at the step \[kg\].
    pub payload_kg: f64,
    /// From the step until θ stays within 2 % of the step \[s\] (NaN if not before the next).
    pub settling_time_s: f64,
    /// Overshoot beyond the new setpoint \[% of the step\].
    pub overshoot_percent: f64,
    /// From the step until the vibration w^f(L) stays below 1 % of its peak within the step \[s\]
    /// (NaN if not before the next step).
    pub vibration_decay_time_s: f64,
}

/// What a varying-load run produced.
#[derive(Debug, Clone, Serialize)]
pub struct VaryingResult {
    /// Recorded times \[s\].
    pub times: Vec<f64>,
    /// θ.
    pub theta: Vec<f64>,
    /// θ_d.
    pub setpoint: Vec<f64>,
    /// q_i per mode of the true plant (the modal coordinates of the payload in force).
    pub q: Vec<Vec<f64>>,
    /// Tip deflection w(L) \[m\].
    pub tip: Vec<f64>,
    /// Total torque.
    pub torque: Vec<f64>,
    /// τ^s (with the persistent exploration) at the recorded samples.
    pub torque_slow: Vec<f64>,
    /// τ^f at the recorded samples.
    pub torque_fast: Vec<f64>,
    /// The sliding variable at the recorded samples.
    pub sliding: Vec<f64>,
    /// The true payload in force \[kg\].
    pub payload: Vec<f64>,
    /// The slow gain in force at each recorded sample (NaN for a law without gain).
    pub gain: Vec<[f64; 2]>,
    /// Metrics of the whole run, against the last setpoint (settling: the last time outside
    /// its 2 % band, measured from t = 0).
    pub metrics: Metrics,
    /// (time, K) whenever the gain changed.
    pub gain_history: Vec<GainChange>,
    /// Every re-solve, with the LQR gain of the payload in force.
    pub events: Vec<RelearnEvent>,
    /// Times of the changes the detector found.
    pub detections: Vec<f64>,
    /// Every row the detector checked, with its ratio ρ/baseline.
    pub detection_statistic: Vec<DetectionSample>,
    /// The tracking metrics of every setpoint step.
    pub steps: Vec<StepMetrics>,
    /// The gain in force at the end and its error against the final payload's LQR gain.
    pub final_gain: [f64; 2],
    /// ‖K_final − K_lqr(final payload)‖/‖K_lqr‖.
    pub final_gain_error: f64,
    /// The gain in force just before each switch and at the end, with its error against the LQR
    /// gain of the payload it was controlling.
    pub gain_checks: Vec<GainCheck>,
}

/// Runs a varying-load scenario with a relearning controller started from gain `k0`.
pub fn run_varying(
    scenario: &VaryingScenario,
    k0: [f64; 2],
    fast: FastLaw,
    options: &RelearnOptions,
) -> Result<VaryingResult, CompositeError> {
    run_schedule(scenario, SlowLaw::Gain(k0), fast, options)
}

/// [`run_varying`] for any slow law (re-learning, when enabled, needs a gain law).
pub fn run_schedule(
    scenario: &VaryingScenario,
    slow: SlowLaw,
    fast: FastLaw,
    options: &RelearnOptions,
) -> Result<VaryingResult, CompositeError> {
    scenario.validate()?;
    let nominal = ArmModel::new(&ArmParams::new(scenario.arm.clone())?)?;
    let (dec, map) = crate::scenario::design(&nominal, scenario.design_arm.as_ref())?;
    let mut relearning =
        RelearningController::with_slow_law(dec, slow, fast, scenario.setpoints.clone(), options.clone(), scenario.sample_time_s)?;
    let mut ctrl = Projected::new(&mut relearning, map);
    let mut actuated_last = 0.0;
    let k0 = match slow {
        SlowLaw::Gain(k) => k,
        SlowLaw::Fuzzy(_) => [f64::NAN; 2],
    };
    let mut bounds: Vec<f64> = vec![0.0];
    bounds.extend(scenario.switches.iter().map(|s| s.time_s));
    bounds.push(scenario.horizon_s);
    let mut x = vec![0.0; nominal.n_states()];
    let first_hz = nominal.omegas_rad_s()[0] / (2.0 * std::f64::consts::PI);
    let mut model = nominal;
    let n = model.n_modes();
    let (mut times, mut theta, mut tip, mut torque, mut vib) = (vec![], vec![], vec![], vec![], vec![]);
    let mut q: Vec<Vec<f64>> = vec![vec![]; n];
    let (mut torque_slow, mut torque_fast, mut sliding, mut payload) = (vec![], vec![], vec![], vec![]);
    let mut torque_full = vec![];
    let mut lqr_at = vec![];
    let mut noise_seed = scenario.noise_seed.wrapping_add(1);
    for (seg, w) in bounds.windows(2).enumerate() {
        let arm = scenario.arm_at(w[0]);
        if seg > 0 {
            let new = ArmModel::new(&ArmParams::new(arm.clone())?)?;
            let old = flex_model::ArmState::one_link(&x, n)?;
            let (q, qd) = (new.project_deflection(&model, old.q)?, new.project_deflection(&model, old.q_dot)?);
            let mut xn = vec![0.0; 2 * (n + 1)];
            let v = flex_model::ArmStateMut::one_link(&mut xn, n)?;
            v.theta[0] = old.hub_angle();
            v.theta_dot[0] = old.hub_rate();
            v.q.copy_from_slice(&q);
            v.q_dot.copy_from_slice(&qd);
            x = xn;
            model = new;
            // The design model keeps its t = 0 payload; the truth's modes moved with the payload.
            if let Some(d) = scenario.design_arm.as_ref().filter(|d| d.n_modes != n) {
                let dm = ArmModel::new(&ArmParams::new(d.clone())?)?;
                ctrl.set_map(Some(crate::projection::Projection::new(&dm, &model)?));
            }
        }
        lqr_at.push((w[0], crate::lqr_gain(&arm, options.weights)?));
        let sim = SimOptions {
            sample_time_s: scenario.sample_time_s,
            horizon_s: w[1] - w[0],
            start_time_s: w[0],
            record_every: scenario.record_every,
            integrator: scenario.integrator,
            ..Default::default()
        };
        let mut parts = vec![];
        let mut calls = 0usize;
        let mut act = Actuated::new(&mut ctrl, scenario.actuator, scenario.sample_time_s);
        act.set_last(actuated_last);
        let mut noisy = Noisy::new(&mut act, scenario.sensor(), noise_seed, false);
        let mut wrapped = |t: f64, x: &[f64], u: &mut [f64]| {
            noisy.control(t, x, u);
            if calls.is_multiple_of(scenario.record_every) {
                parts.push(noisy.inner.inner.inner.last_split());
            }
            calls += 1;
            torque_full.push(u[0]);
        };
        let traj = simulate_arm(&model, &scenario.disturbance, &mut wrapped, None, &x, &sim);
        actuated_last = act.last();
        // A controller failure stops the run with a NaN torque: report it, not the divergence.
        if let Some(e) = ctrl.inner.take_failure() {
            return Err(e);
        }
        let traj = traj?;
        noise_seed = noise_seed.wrapping_add(1);
        // The last record repeats the final held input, as the trajectory's inputs do.
        let last = ctrl.inner.last_split();
        parts.resize(traj.len(), last);
        let truth = Decomposition::new(&model)?;
        let phi_tip = model.integrals().phi_tip.clone();
        let skip = usize::from(seg > 0);
        for k in skip..traj.len() {
            let xk = traj.state(k);
            let st = flex_model::ArmState::one_link(xk, n)?;
            times.push(traj.times[k]);
            theta.push(st.hub_angle());
            for (qi, v) in q.iter_mut().zip(st.q) {
                qi.push(*v);
            }
            tip.push(model.tip_deflection(xk)?);
            torque.push(traj.input(k)[0]);
            torque_slow.push(parts[k].slow);
            torque_fast.push(parts[k].fast);
            sliding.push(parts[k].s);
            payload.push(arm.payload_kg);
            // Vibration: q minus the true quasi-static deflection under the applied slow torque.
            let st = flex_model::ArmState::one_link(xk, n)?;
            let zs = truth.quasi_steady_z(parts[k].slow, st.hub_rate())?;
            vib.push((0..n).map(|i| phi_tip[i] * (st.q[i] - truth.epsilon() * zs[i])).sum::<f64>());
        }
        x = traj.final_state().to_vec();
    }
    let lqr_of = |t: f64| in_force(&lqr_at, |e| e.0, t).map_or(lqr_at[0].1, |e| e.1);
    let mut events = ctrl.inner.events().to_vec();
    for e in &mut events {
        e.k_lqr_current = lqr_of(e.time_s);
        e.error_before = crate::scenario::gain_error(e.k_before, e.k_lqr_current);
        e.error_learned = e.k_learned.map_or(f64::NAN, |k| crate::scenario::gain_error(k, e.k_lqr_current));
    }
    let history = ctrl.inner.gain_history().to_vec();
    let detections = ctrl.inner.detections().to_vec();
    let detection_statistic = ctrl.inner.detection_statistic().to_vec();
    let gain_at = |t: f64| in_force(&history, |e| e.time_s, t).map_or(k0, |e| e.k);
    let mut gain_checks = vec![];
    for &tc in scenario.switches.iter().map(|s| &s.time_s).chain(std::iter::once(&scenario.horizon_s)) {
        let k = gain_at(tc - 1e-9);
        gain_checks.push(GainCheck { time_s: tc, k, gain_error: crate::scenario::gain_error(k, lqr_of(tc - 1e-9)) });
    }
    let setpoint: Vec<f64> = times.iter().map(|&t| scenario.setpoint_at(t)).collect();
    let gain: Vec<[f64; 2]> = times.iter().map(|&t| gain_at(t)).collect();
    let mut steps = vec![];
    let mut prev_sp = 0.0;
    for (i, &(ts, sp)) in scenario.setpoints.iter().enumerate() {
        let end = scenario.setpoints.get(i + 1).map_or(scenario.horizon_s, |s| s.0);
        let step = sp - prev_sp;
        prev_sp = sp;
        if step == 0.0 {
            continue;
        }
        // The samples of this step: from ts to the next step (times increase).
        let (a, b) = (times.partition_point(|&t| t < ts), times.partition_point(|&t| t < end));
        let (settling, overshoot) = metrics::step_response(&times[a..b], &theta[a..b], ts, sp, step);
        // Vibration: from the step until it stays below 1 % of its peak (0 if never above, NaN
        // if still above at the last sample before the next step).
        let window = &vib[a..b];
        let peak = window.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let decay = if peak > 0.0 {
            match window.iter().rposition(|v| v.abs() >= 0.01 * peak) {
                None => 0.0,
                Some(j) if a + j + 1 < b => times[a + j + 1] - ts,
                Some(_) => f64::NAN,
            }
        } else {
            0.0
        };
        steps.push(StepMetrics {
            time_s: ts,
            payload_kg: scenario.arm_at(ts).payload_kg,
            settling_time_s: settling,
            overshoot_percent: overshoot,
            vibration_decay_time_s: decay,
        });
    }
    let final_setpoint = scenario.setpoints.last().map_or(0.0, |s| s.1);
    let metrics = metrics::compute(&metrics::Recorded {
        times: &times,
        theta: &theta,
        tip: &tip,
        vibration: &vib,
        torque_full_rate: &torque_full,
        dt: scenario.sample_time_s,
        first_mode_hz: first_hz,
        setpoint: final_setpoint,
    });
    let final_gain = gain_at(scenario.horizon_s);
    let final_gain_error = crate::scenario::gain_error(final_gain, lqr_of(scenario.horizon_s));
    Ok(VaryingResult {
        times,
        theta,
        setpoint,
        q,
        tip,
        torque,
        torque_slow,
        torque_fast,
        sliding,
        payload,
        gain,
        metrics,
        gain_history: history,
        events,
        detections,
        detection_statistic,
        steps,
        final_gain,
        final_gain_error,
        gain_checks,
    })
}

/// Whole-run measures of how well the slow gain in force follows the payload in force
/// (every recorded sample, not chosen instants).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Adaptation {
    /// ‖K(t) − K_lqr(payload(t))‖/‖K_lqr‖ at each recorded sample.
    pub error: Vec<f64>,
    /// K_lqr(payload(t)), the LQR gain of the payload in force, at each recorded sample.
    pub lqr_gain: Vec<[f64; 2]>,
    /// ∫ error dt over the run \[s\] (trapezoidal rule on the recorded samples).
    pub integral_s: f64,
    /// Share of the run's duration with error ≤ 1 %.
    pub share_within_1_percent: f64,
    /// Largest error over the run.
    pub max_error: f64,
    /// Per payload switch: the time after it from which the error stays ≤ 1 % until the next
    /// switch (0 if it never exceeds 1 %, NaN if it is above 1 % at the segment's end) \[s\].
    pub recovery_s: Vec<f64>,
}

/// The [`Adaptation`] of a run of `scenario` against the LQR gains for `weights`.
pub fn adaptation(result: &VaryingResult, scenario: &VaryingScenario, weights: SlowWeights) -> Result<Adaptation, CompositeError> {
    let mut lqr: Vec<(f64, [f64; 2])> = vec![];
    let mut error = Vec::with_capacity(result.times.len());
    let mut lqr_gain = Vec::with_capacity(result.times.len());
    for (k, &t) in result.times.iter().enumerate() {
        let p = result.payload[k];
        let kl = match lqr.iter().find(|(m, _)| *m == p) {
            Some((_, kl)) => *kl,
            None => {
                let kl = crate::lqr_gain(&scenario.arm_at(t), weights)?;
                lqr.push((p, kl));
                kl
            }
        };
        error.push(crate::scenario::gain_error(result.gain[k], kl));
        lqr_gain.push(kl);
    }
    let t = &result.times;
    let (mut integral, mut within, mut total) = (0.0, 0.0, 0.0);
    for k in 1..t.len() {
        let dt = t[k] - t[k - 1];
        integral += 0.5 * dt * (error[k] + error[k - 1]);
        total += dt;
        if error[k - 1] <= 0.01 {
            within += dt;
        }
    }
    let mut bounds: Vec<f64> = scenario.switches.iter().map(|s| s.time_s).collect();
    bounds.push(scenario.horizon_s + 1.0);
    let recovery_s = bounds
        .windows(2)
        .map(|w| {
            let idx: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= w[0] && t[k] < w[1]).collect();
            match idx.iter().rposition(|&k| error[k] > 0.01) {
                None => 0.0,
                Some(j) if j + 1 < idx.len() => t[idx[j + 1]] - w[0],
                Some(_) => f64::NAN,
            }
        })
        .collect();
    Ok(Adaptation {
        integral_s: integral,
        share_within_1_percent: if total > 0.0 { within / total } else { 0.0 },
        max_error: error.iter().fold(0.0f64, |m, e| m.max(*e)),
        recovery_s,
        error,
        lqr_gain,
    })
}

/// The longest stretch \[s\] during which `a`'s error exceeds `b`'s by more than `margin`
/// (both on the same recorded times).
pub fn longest_excess_s(times: &[f64], a: &Adaptation, b: &Adaptation, margin: f64) -> f64 {
    let (mut best, mut start) = (0.0f64, None);
    for (k, &t) in times.iter().enumerate() {
        let worse = a.error[k] > b.error[k] + margin;
        match (worse, start) {
            (true, None) => start = Some(t),
            (false, Some(s)) => {
                best = best.max(t - s);
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some(&end)) = (start, times.last()) {
        best = best.max(end - s);
    }
    best
}

/// The whole-run comparison of re-learning (`on`) and the fixed gain (`off`) as a markdown
/// table (what `docs/figures/varying.md` and the README show).
pub fn adaptation_table(title: &str, on: &Adaptation, off: &Adaptation, longest_excess_s: f64) -> String {
    let one = |x: &f64| if x.is_finite() { format!("{x:.2}") } else { "not within the segment".into() };
    // A ramp's many small switches: the largest, and how many never came within 1 %.
    let rec = |v: &[f64]| {
        if v.len() <= 6 {
            return v.iter().map(one).collect::<Vec<_>>().join(" / ");
        }
        let never = v.iter().filter(|x| !x.is_finite()).count();
        let worst = v.iter().copied().filter(|x| x.is_finite()).fold(0.0f64, f64::max);
        format!("largest of {}: {worst:.2}{}", v.len(), if never > 0 { format!(", {never} not within the segment") } else { String::new() })
    };
    format!(
        "{title}\n\n| | re-learning | fixed gain |\n|---|---|---|\n| ∫ gain error dt [% s] | {:.1} | {:.1} |\n| share of the run within 1 % | {:.1} % | {:.1} % |\n| largest gain error | {:.2} % | {:.2} % |\n| from each switch until within 1 % for good [s] | {} | {} |\n| longest stretch with re-learning > 1 % worse than fixed [s] | {longest_excess_s:.2} | |\n",
        100.0 * on.integral_s,
        100.0 * off.integral_s,
        100.0 * on.share_within_1_percent,
        100.0 * off.share_within_1_percent,
        100.0 * on.max_error,
        100.0 * off.max_error,
        rec(&on.recovery_s),
        rec(&off.recovery_s),
    )
}

/// Re-learning against the fixed gain on one schedule: both runs (the fixed-gain run keeps the
/// persistent exploration, so both see the same input) and the whole-run measures.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The run with re-learning.
    pub relearning: VaryingResult,
    /// The run with the initial gain kept.
    pub fixed: VaryingResult,
    /// Whole-run adaptation of the re-learning run.
    pub relearning_adaptation: Adaptation,
    /// Whole-run adaptation of the fixed gain.
    pub fixed_adaptation: Adaptation,
    /// The longest stretch with the re-learning gain more than 1 % further from the LQR gain
    /// than the fixed gain \[s\].
    pub longest_excess_s: f64,
}

/// Runs `scenario` with re-learning (`options`) and with the fixed initial gain `k0`, the two
/// runs in parallel.
pub fn compare_relearning(
    scenario: &VaryingScenario,
    k0: [f64; 2],
    fast: FastLaw,
    options: &RelearnOptions,
) -> Result<Comparison, CompositeError> {
    let fixed_options = RelearnOptions { enabled: false, ..options.clone() };
    let (on, off) = std::thread::scope(|s| {
        let fixed = s.spawn(|| run_varying(scenario, k0, fast, &fixed_options));
        (run_varying(scenario, k0, fast, options), fixed.join())
    });
    let relearning = on?;
    // A panic in the fixed-gain run is an internal invariant broken: it goes on as a panic.
    let fixed = off.unwrap_or_else(|p| std::panic::resume_unwind(p))?;
    let relearning_adaptation = adaptation(&relearning, scenario, options.weights)?;
    let fixed_adaptation = adaptation(&fixed, scenario, options.weights)?;
    let longest_excess_s = longest_excess_s(&relearning.times, &relearning_adaptation, &fixed_adaptation, 0.01);
    Ok(Comparison { relearning, fixed, relearning_adaptation, fixed_adaptation, longest_excess_s })
}

impl Comparison {
    /// The whole-run table ([`adaptation_table`]) under a title.
    pub fn adaptation_table(&self, title: &str) -> String {
        adaptation_table(title, &self.relearning_adaptation, &self.fixed_adaptation, self.longest_excess_s)
    }

    /// One schedule's section of `docs/figures/varying.md` (and of the README): the whole-run
    /// table, the detections and the per-step tracking of both runs.
    pub fn section(&self, title: &str, file: &str) -> String {
        let det: Vec<String> = self.relearning.detections.iter().map(|t| format!("{t:.2}")).collect();
        format!(
            "## {title} (`scenarios/{file}`)\n\n{}\nChanges detected at [s]: {}.\n\nTracking per setpoint step:\n\n{}",
            self.adaptation_table("Whole run, every recorded sample:"),
            if det.is_empty() { "none".to_string() } else { det.join(", ") },
            self.steps_table()
        )
    }

    /// Per setpoint step, the tracking of both runs side by side, as a markdown table.
    pub fn steps_table(&self) -> String {
        let f = |v: f64| if v.is_finite() { format!("{v:.2}") } else { "not settled".into() };
        let mut out = String::from(
            "| step at [s] | payload [kg] | settling [s] re-learning / fixed | overshoot [%] re-learning / fixed | vibration below 1 % after [s] re-learning / fixed |\n|---|---|---|---|---|\n",
        );
        for (a, b) in self.relearning.steps.iter().zip(&self.fixed.steps) {
            out += &format!(
                "| {:.0} | {} | {} / {} | {:.1} / {:.1} | {} / {} |\n",
                a.time_s,
                a.payload_kg,
                f(a.settling_time_s),
                f(b.settling_time_s),
                a.overshoot_percent,
                b.overshoot_percent,
                f(a.vibration_decay_time_s),
                f(b.vibration_decay_time_s)
            );
        }
        out
    }
}
