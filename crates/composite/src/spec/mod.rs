//! Scenario files (DESIGN.md §11) as plain data: what `flexarm run`, `learn`, `modes`, `sweep`
//! and `cargo xtask figures` read, and how a scenario is run.
//!
//! Every table and key has a default (the default arm of DESIGN.md §3 and the settings of §7),
//! so an empty scenario is the paper's run at 0 kg. Unknown keys are rejected by serde
//! (`deny_unknown_fields`); values are checked by [`ScenarioSpec::validate`], whose
//! [`SpecError`] names the dotted key path, what was found and what was expected. This module
//! parses nothing and reads no file: the front end turns TOML text into a [`ScenarioSpec`] and
//! maps a [`SpecError`]'s path to a line and column.

use crate::imperfect::{Actuator, Disturbance};
use crate::varying::{ChangeDetection, RelearnOptions, SlowCoordinate};
use crate::{LearningOptions, SlowWeights};
use adp::radp::{DataFilter, SumOfSines};
use flex_model::ArmConfig;
use serde::{Deserialize, Serialize};

pub(crate) mod derive;
mod resolve;
mod run;
mod validate;

pub use derive::*;
pub use run::*;
pub use validate::SpecError;
pub(crate) use validate::{check, fmt_value, opt_pair, pair, positive, validate_payloads};

/// A scenario file, every key resolved (DESIGN.md §11).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioSpec {
    /// A label for the outputs.
    pub name: String,
    /// The arm the controller is designed on, with its payload at t = 0.
    pub arm: ArmConfig,
    /// Payload changes during the control run (increasing times, inside the horizon).
    pub payload: Vec<PayloadEntry>,
    /// The θ_d schedule (increasing times; before the first entry θ_d = 0).
    pub setpoint: Vec<SetpointEntry>,
    /// Horizon, sample time, integrator, recording.
    pub simulation: SimulationSpec,
    /// Which controller, its weights and its fast law.
    pub controller: ControllerSpec,
    /// The learning phase (for the controllers that learn).
    pub learning: LearningSpec,
    /// Online re-learning of the slow gain.
    pub relearning: RelearningSpec,
    /// What is measured, and how well.
    pub sensors: SensorsSpec,
    /// The actuator (torque and rate limits, delay; DESIGN.md §13).
    pub actuator: Actuator,
    /// Hub friction and torque disturbances (DESIGN.md §13).
    pub disturbance: Disturbance,
    /// The plant the controller is judged on.
    pub truth: TruthSpec,
}

impl Default for ScenarioSpec {
    fn default() -> Self {
        Self {
            name: "default arm".into(),
            arm: ArmConfig::default(),
            payload: vec![],
            setpoint: vec![SetpointEntry { time_s: 0.0, theta_rad: 1.0 }],
            simulation: SimulationSpec::default(),
            controller: ControllerSpec::default(),
            learning: LearningSpec::default(),
            relearning: RelearningSpec::default(),
            sensors: SensorsSpec::default(),
            actuator: Actuator::default(),
            disturbance: Disturbance::default(),
            truth: TruthSpec::default(),
        }
    }
}

/// One `[[payload]]` entry: the payload from `time_s` on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadEntry {
    /// From when \[s\] (control-run time, strictly inside the horizon).
    pub time_s: f64,
    /// Payload mass \[kg\].
    pub payload_kg: f64,
    /// Payload rotary inertia \[kg m²\].
    #[serde(default)]
    pub payload_inertia_kg_m2: f64,
}

/// One `[[setpoint]]` entry: θ_d from `time_s` on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetpointEntry {
    /// From when \[s\].
    pub time_s: f64,
    /// θ_d \[rad\].
    pub theta_rad: f64,
}

/// The integrators of `[simulation]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorKind {
    /// Fixed-step RK4, `substeps` per sample.
    Rk4,
    /// Adaptive Dormand-Prince 5(4) with `rtol`, `atol`.
    Dopri5,
}

/// The ωh per RK4 step of the plant's stiffest clamped-mass mode that an omitted
/// `simulation.substeps` is chosen for (the free modes lie a few per cent above the clamped ones;
/// RK4's limit is 2√2 ≈ 2.83).
pub const AUTO_SUBSTEPS_OMEGA_H: f64 = 2.0;

/// `[simulation]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSpec {
    /// Horizon of the control run \[s\].
    pub horizon_s: f64,
    /// ZOH sample time \[s\].
    pub sample_time_s: f64,
    /// Integrator between samples.
    pub integrator: IntegratorKind,
    /// RK4 steps per sample; omitted: chosen from the stiffest mode of the plant
    /// ([`AUTO_SUBSTEPS_OMEGA_H`]). A value that leaves that mode beyond RK4's stability limit
    /// is refused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub substeps: Option<usize>,
    /// Dormand-Prince relative tolerance.
    pub rtol: f64,
    /// Dormand-Prince absolute tolerance.
    pub atol: f64,
    /// Record every k-th sample in the trajectory.
    pub record_every: usize,
    /// `flexarm run` exits 0 on an unstable or limit-cycling closed loop (reported in
    /// `closed_loop_failure` and as a warning) instead of 1.
    pub keep_going: bool,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            horizon_s: 20.0,
            sample_time_s: 1e-4,
            integrator: IntegratorKind::Rk4,
            substeps: None,
            rtol: 1e-8,
            atol: 1e-10,
            record_every: 50,
            keep_going: false,
        }
    }
}

/// The controller kinds of `[controller] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKindSpec {
    /// RADP-learned slow gain + the fast law (the paper's method).
    Composite,
    /// Model-based LQR slow gain + the fast law.
    LqrComposite,
    /// τ^s = −k_p e − k_d ė with `pd_gains` + the fast law.
    Pd,
    /// The fuzzy PD slow law + the fast law.
    Fuzzy,
    /// The RADP-learned slow gain alone (τ^f = 0 in the control run).
    SlowOnly,
    /// The RADP-learned slow gain + the paper's literal law (32) with `fast.switching`.
    Literal,
}

impl ControllerKindSpec {
    /// Whether the controller runs the learning phase.
    pub fn learns(self) -> bool {
        matches!(self, Self::Composite | Self::SlowOnly | Self::Literal)
    }
}

/// `[controller]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// Which controller.
    pub kind: ControllerKindSpec,
    /// Q = diag(q1, q2) of the slow LQ problem.
    #[serde(deserialize_with = "pair")]
    pub q: [f64; 2],
    /// R of the slow LQ problem.
    pub r: f64,
    /// [k_p, k_d] of the `pd` kind.
    #[serde(deserialize_with = "pair")]
    pub pd_gains: [f64; 2],
    /// The fast law.
    pub fast: FastSpec,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        let SlowWeights { q, r } = SlowWeights::PAPER;
        Self { kind: ControllerKindSpec::Composite, q, r, pd_gains: [2.0, 3.0], fast: FastSpec::default() }
    }
}

impl ControllerSpec {
    /// `q` and `r` as the weights of learning, re-learning and the LQR reference (the file
    /// keeps them as two keys of `[controller]`, DESIGN.md §11).
    pub fn weights(&self) -> SlowWeights {
        SlowWeights { q: self.q, r: self.r }
    }
}

/// The fast laws of `[controller.fast] law`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FastLawKind {
    /// The corrected reaching law on the paper's G (the default).
    Reaching,
    /// The reaching law on an LQ-designed (Hurwitz) surface.
    LqSurface,
    /// The paper's literal law (32).
    Paper,
    /// Super-twisting on the paper's G.
    SuperTwisting,
    /// Linear LQ fast feedback.
    Lq,
    /// No fast control.
    None,
}

/// The switching functions of `[controller.fast] switching`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchingKind {
    /// sgn(s).
    Sgn,
    /// sat(s/Φ).
    Sat,
    /// tanh(s/Φ).
    Tanh,
}

/// `[controller.fast]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FastSpec {
    /// Which law.
    pub law: FastLawKind,
    /// Switching function of the reaching, LQ-surface and paper laws.
    pub switching: SwitchingKind,
    /// Reaching bandwidth inside the boundary layer \[Hz\] (reaching, lq-surface): Φ follows.
    /// Omitted: derived from the arm ([`ScenarioSpec::derived`]; 1 Hz on the default arm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bandwidth_hz: Option<f64>,
    /// Boundary-layer width Φ of the paper's law with sat or tanh.
    pub boundary_width: f64,
    /// R_f of the LQ fast law.
    pub lq_r: f64,
    /// Super-twisting k1 (fast time). The defaults (k1 = 0.03, k2 = 5e-4) match the reaching
    /// law's linear gain at the measured |s| ≈ 1e-3; measured on the default arm: the arm does
    /// not settle into the 2 % band within 20 s (the integral state v absorbs part of τ^s, as
    /// the literal law's GA^f x^f term does), and larger k2 drifts further (295 % overshoot at
    /// k2 = 5e-3). Provided for comparison, not as a working default.
    pub k1: f64,
    /// Super-twisting k2 (fast time).
    pub k2: f64,
}

impl Default for FastSpec {
    fn default() -> Self {
        Self {
            law: FastLawKind::Reaching,
            switching: SwitchingKind::Sat,
            bandwidth_hz: None,
            boundary_width: 1.0,
            lq_r: 1.0,
            k1: 0.03,
            k2: 5e-4,
        }
    }
}

/// `[learning.filter]` and `[relearning.filter]`: the low-pass filter of measured RADP data
/// (`adp::radp::filter`: state and input filtered alike, so the rows keep ẋ = Ax + Bu).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterSpec {
    /// Filter on (false: raw samples).
    pub enabled: bool,
    /// Cutoff of each stage \[rad/s\]; omitted: derived from the arm, 10 rad/s·max(t, s) for
    /// the learning phase and 20 rad/s·max(t, s) for re-learning (t the band's scale and s =
    /// min(1, ω_1/ω_10) of [`ScenarioSpec::derived`]; 10 and 20 rad/s on the default arm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cutoff_rad_s: Option<f64>,
    /// Number of first-order stages (1..=4).
    pub order: usize,
}

impl Default for FilterSpec {
    fn default() -> Self {
        Self { enabled: true, cutoff_rad_s: None, order: crate::DEFAULT_DATA_FILTER.order }
    }
}

impl FilterSpec {
    /// The filter (`None` when off), an omitted cutoff `derived_cutoff_rad_s`.
    pub fn filter(&self, derived_cutoff_rad_s: f64) -> Option<DataFilter> {
        self.enabled.then_some(DataFilter { cutoff_rad_s: self.cutoff_rad_s.unwrap_or(derived_cutoff_rad_s), order: self.order })
    }

    /// `DataFilter::validate`, its error located under `table` (e.g. `learning`).
    fn validate(&self, table: &str, derived_cutoff_rad_s: f64) -> Result<(), SpecError> {
        let cutoff_rad_s = self.cutoff_rad_s.unwrap_or(derived_cutoff_rad_s);
        match (DataFilter { cutoff_rad_s, order: self.order }).validate() {
            Err(adp::AdpError::InvalidParameter { name, value, expected }) => {
                Err(SpecError::new(format!("{table}.{name}"), fmt_value(value), expected))
            }
            _ => Ok(()),
        }
    }
}

/// `[learning.exploration]` and `[relearning.exploration]`: a sum of sines. An omitted
/// amplitude or band edge is derived from the arm for the learning phase
/// ([`ScenarioSpec::derived`]), for re-learning [`RELEARNING_EXPLORATION`]'s scaled to the arm
/// ([`DerivedSettings::relearning_exploration`]); an omitted
/// band edge beside a given one follows it (`freq_max_rad_s = 11 · freq_min_rad_s`, the ratio of
/// the default band 0.2-2.2 rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExplorationSpec {
    /// Total amplitude, split evenly over the terms \[N m\] (0: no exploration).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub amplitude_n_m: Option<f64>,
    /// Lowest frequency \[rad/s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub freq_min_rad_s: Option<f64>,
    /// Highest frequency \[rad/s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub freq_max_rad_s: Option<f64>,
    /// Number of sines.
    pub terms: usize,
    /// Omitted: equally spaced frequencies with zero phases; given: frequencies drawn uniformly
    /// in the band from this seed (splitmix64), zero phases.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// The ratio freq_max / freq_min of a band with one edge omitted (that of the default band).
pub const EXPLORATION_BAND_RATIO: f64 = 11.0;

/// The re-learning exploration's amplitude \[N m\] and band \[rad/s\] on the default arm, when
/// omitted (on another arm scaled by [`DerivedSettings::relearning_exploration`]).
pub const RELEARNING_EXPLORATION: Exploration =
    Exploration { amplitude_n_m: 0.015, freq_min_rad_s: 0.3, freq_max_rad_s: 2.0, terms: 10, seed: None };

/// An exploration with every value in force (an [`ExplorationSpec`] with its omitted values
/// filled).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Exploration {
    /// Total amplitude \[N m\].
    pub amplitude_n_m: f64,
    /// Lowest frequency \[rad/s\].
    pub freq_min_rad_s: f64,
    /// Highest frequency \[rad/s\].
    pub freq_max_rad_s: f64,
    /// Number of sines.
    pub terms: usize,
    /// The seed of drawn frequencies (`None`: equally spaced).
    pub seed: Option<u64>,
}

impl ExplorationSpec {
    /// The exploration in force: each omitted value from `defaults`, except that an omitted band
    /// edge beside a given one follows it ([`EXPLORATION_BAND_RATIO`]).
    pub fn in_force(&self, defaults: &Exploration) -> Exploration {
        let (fmin, fmax) = match (self.freq_min_rad_s, self.freq_max_rad_s) {
            (Some(lo), Some(hi)) => (lo, hi),
            (Some(lo), None) => (lo, lo * EXPLORATION_BAND_RATIO),
            (None, Some(hi)) => (hi / EXPLORATION_BAND_RATIO, hi),
            (None, None) => (defaults.freq_min_rad_s, defaults.freq_max_rad_s),
        };
        Exploration {
            amplitude_n_m: self.amplitude_n_m.unwrap_or(defaults.amplitude_n_m),
            freq_min_rad_s: fmin,
            freq_max_rad_s: fmax,
            terms: self.terms,
            seed: self.seed,
        }
    }
}

impl Exploration {
    /// The signal (`None` for zero amplitude).
    pub fn signal(&self) -> Option<SumOfSines> {
        if self.amplitude_n_m == 0.0 {
            return None;
        }
        Some(match self.seed {
            None => SumOfSines::sines(self.terms, self.amplitude_n_m, self.freq_min_rad_s, self.freq_max_rad_s),
            Some(seed) => {
                SumOfSines::seeded(1, self.terms, self.amplitude_n_m / self.terms as f64, self.freq_min_rad_s, self.freq_max_rad_s, seed)
            }
        })
    }

    fn validate(&self, table: &str) -> Result<(), SpecError> {
        let key = |k: &str| format!("{table}.{k}");
        check(
            &key("amplitude_n_m"),
            self.amplitude_n_m,
            self.amplitude_n_m.is_finite() && self.amplitude_n_m >= 0.0,
            "a finite amplitude >= 0",
        )?;
        check(
            &key("freq_min_rad_s"),
            self.freq_min_rad_s,
            self.freq_min_rad_s.is_finite() && self.freq_min_rad_s > 0.0,
            "a finite frequency > 0",
        )?;
        check(
            &key("freq_max_rad_s"),
            self.freq_max_rad_s,
            self.freq_max_rad_s.is_finite() && self.freq_max_rad_s >= self.freq_min_rad_s,
            "a finite frequency >= freq_min_rad_s",
        )?;
        if !(1..=1000).contains(&self.terms) {
            return Err(SpecError::new(key("terms"), self.terms.to_string(), "an integer in 1..=1000"));
        }
        Ok(())
    }
}

impl Default for ExplorationSpec {
    fn default() -> Self {
        Self { amplitude_n_m: None, freq_min_rad_s: None, freq_max_rad_s: None, terms: 10, seed: None }
    }
}

/// `[learning]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearningSpec {
    /// The initial stabilising gain K_0; omitted: derived from the arm
    /// ([`ScenarioSpec::derived`]; [3, 5] on the default arm).
    #[serde(deserialize_with = "opt_pair", skip_serializing_if = "Option::is_none")]
    pub k0: Option<[f64; 2]>,
    /// Data length \[s\]; omitted: derived from the arm (10 s on the default arm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Interval of one data row \[s\]; omitted: derived from the arm (0.05 s on the default
    /// arm), a whole number of sample times.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interval_s: Option<f64>,
    /// θ(0) − θ_d at the start of the learning run \[rad\].
    pub initial_error_rad: f64,
    /// Relative rank tolerance of the rank test on [I_xx, I_xu].
    pub rank_tolerance: f64,
    /// Largest accepted relative least-squares residual of the converged RADP iteration (the
    /// data's misfit to ẋ = Ax + Bu; default 1.5e-2, see [`crate::MAX_DATA_RESIDUAL`];
    /// `inf` switches the check off).
    pub max_relative_residual: f64,
    /// Stop when ‖P_k − P_{k−1}‖ is below this.
    pub tolerance: f64,
    /// Iteration cap (reaching it is an error).
    pub max_iterations: usize,
    /// The exploration e(t).
    pub exploration: ExplorationSpec,
    /// The filter of measured data (used when `[sensors]` adds noise or an encoder).
    pub filter: FilterSpec,
    /// Measure the data model's bias (`data_model_bias`) on a second learning run of the design
    /// arm's ideal plant when the plant is not that one (a sensor, the actuator, friction, a
    /// disturbance or another truth); that run costs one more learning phase (measured 71 → 101
    /// ms for the default arm's learning with θ noise). `false`: not measured on such plants.
    pub measure_bias: bool,
}

impl Default for LearningSpec {
    fn default() -> Self {
        let d = LearningOptions::default();
        Self {
            k0: None,
            duration_s: None,
            interval_s: None,
            initial_error_rad: d.initial_error_rad,
            rank_tolerance: d.radp.rank_tolerance,
            max_relative_residual: d.radp.max_relative_residual,
            tolerance: d.radp.stop.tolerance,
            max_iterations: d.radp.stop.max_iterations,
            exploration: ExplorationSpec::default(),
            filter: FilterSpec::default(),
            measure_bias: true,
        }
    }
}

/// `[relearning]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RelearningSpec {
    /// Re-learn the slow gain online.
    pub enabled: bool,
    /// Length of the sliding data window \[s\].
    pub window_s: f64,
    /// Interval of one data row \[s\].
    pub interval_s: f64,
    /// Re-solve every this long once the window is full \[s\].
    pub resolve_every_s: f64,
    /// Rows starting less than this after a setpoint change are dropped \[s\].
    pub guard_after_setpoint_s: f64,
    /// A learned gain that moves further than this (relative) is rejected as an outlier.
    pub max_relative_change: f64,
    /// Relative rank tolerance of the window's rank test.
    pub rank_tolerance: f64,
    /// Largest accepted relative least-squares residual of a window's converged RADP iteration
    /// (its data's misfit to ẋ = Ax + Bu); a window above it is not trusted (`data_mismatch`).
    /// `inf` switches the check off.
    pub max_relative_residual: f64,
    /// The persistent exploration (used only while re-learning is enabled).
    pub exploration: ExplorationSpec,
    /// Change detection and the exploration boost after a detected change.
    pub detection: DetectionSpec,
    /// The filter of the data rows.
    pub filter: FilterSpec,
    /// The angle of the data rows: "rigid-body" (ψ = θ + cᵀq of the design arm) or "hub" (θ).
    pub slow_coordinate: SlowCoordinate,
}

impl Default for RelearningSpec {
    fn default() -> Self {
        let d = RelearnOptions::default();
        Self {
            enabled: false,
            window_s: d.window_rows as f64 * d.interval_s,
            interval_s: d.interval_s,
            resolve_every_s: d.resolve_every_rows as f64 * d.interval_s,
            guard_after_setpoint_s: d.guard_after_setpoint_s,
            max_relative_change: d.max_relative_change,
            rank_tolerance: d.radp.rank_tolerance,
            max_relative_residual: d.radp.max_relative_residual,
            exploration: ExplorationSpec::default(),
            detection: DetectionSpec::default(),
            filter: d.filter.map_or(FilterSpec { enabled: false, ..FilterSpec::default() }, |f| FilterSpec {
                enabled: true,
                cutoff_rad_s: None,
                order: f.order,
            }),
            slow_coordinate: d.slow_coordinate,
        }
    }
}

/// `[relearning.detection]`: the change detector and the exploration boost after a detected
/// change ([`ChangeDetection`], whose documentation gives the measured defaults), with the
/// boost's amplitude and band derived from the arm when omitted: 0.2 N m·(K_0\[0\]/3) over
/// [0.5·s, 2.0·s] rad/s with s = min(1, ω_1/ω_10), K_0 and ω_1 those of
/// [`ScenarioSpec::derived`] (0.2 N m over 0.5-2.0 rad/s on the default arm; the band follows
/// the first mode only, [`DerivedSettings::mode_scale`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectionSpec {
    /// Detection on.
    pub enabled: bool,
    /// Alarm threshold, in multiples of the largest merged ρ of the accepted window.
    pub threshold: f64,
    /// Rows averaged by the alarm.
    pub rows: usize,
    /// Rows after a detection before the first re-solve (at most the window's length).
    pub min_rows: usize,
    /// Total amplitude of the boost exploration \[N m\] (added to the persistent one); omitted:
    /// derived from the arm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub boost_amplitude_n_m: Option<f64>,
    /// Boost duration \[s\], raised-cosine onset and end included.
    pub boost_duration_s: f64,
    /// Onset (and end) of the boost's raised-cosine envelope \[s\]: no torque step to ring the
    /// modes.
    pub boost_ramp_s: f64,
    /// Band of the boost's sines \[rad/s\]; omitted: derived from the arm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub boost_freq_min_rad_s: Option<f64>,
    /// Band of the boost's sines \[rad/s\]; omitted: derived from the arm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub boost_freq_max_rad_s: Option<f64>,
    /// Number of sines of the boost (Schroeder phases).
    pub boost_terms: usize,
    /// The tracking error bound \[rad\]: the boost is faded out linearly from full at half this
    /// |θ − θ_d| to none at it.
    pub boost_max_error_rad: f64,
    /// Floor of the baseline: residuals below `threshold × min_baseline` are not alarms.
    pub min_baseline: f64,
    /// After a detection a learned gain is accepted only when it agrees with the previous
    /// admissible one (one row earlier) to this relative difference.
    pub confirm_tolerance: f64,
}

impl Default for DetectionSpec {
    fn default() -> Self {
        let d = ChangeDetection::default();
        Self {
            enabled: d.enabled,
            threshold: d.threshold,
            rows: d.rows,
            min_rows: d.min_rows,
            boost_amplitude_n_m: None,
            boost_duration_s: d.boost_duration_s,
            boost_ramp_s: d.boost_ramp_s,
            boost_freq_min_rad_s: None,
            boost_freq_max_rad_s: None,
            boost_terms: d.boost_terms,
            boost_max_error_rad: d.boost_max_error_rad,
            min_baseline: d.min_baseline,
            confirm_tolerance: d.confirm_tolerance,
        }
    }
}

impl DetectionSpec {
    /// The detector in force, its omitted boost values from `derived`.
    pub fn in_force(&self, derived: &DerivedSettings) -> ChangeDetection {
        let d = ChangeDetection::default();
        let t = derived.mode_scale;
        ChangeDetection {
            enabled: self.enabled,
            threshold: self.threshold,
            rows: self.rows,
            min_rows: self.min_rows,
            boost_amplitude_n_m: self.boost_amplitude_n_m.unwrap_or(d.boost_amplitude_n_m * derived.amplitude_n_m),
            boost_duration_s: self.boost_duration_s,
            boost_ramp_s: self.boost_ramp_s,
            boost_freq_min_rad_s: self.boost_freq_min_rad_s.unwrap_or(d.boost_freq_min_rad_s * t),
            boost_freq_max_rad_s: self.boost_freq_max_rad_s.unwrap_or(d.boost_freq_max_rad_s * t),
            boost_terms: self.boost_terms,
            boost_max_error_rad: self.boost_max_error_rad,
            min_baseline: self.min_baseline,
            confirm_tolerance: self.confirm_tolerance,
        }
    }
}

/// What `[sensors] measured` gives the fast law: the observer's own enum, so that the file's
/// value and the run's sensor are one type.
pub type MeasuredKind = crate::observer::Measured;

/// `[sensors]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsSpec {
    /// Standard deviation of white noise on the measured θ \[rad\].
    pub theta_noise_rad: f64,
    /// Encoder counts per revolution (0: a continuous θ).
    pub encoder_counts_per_rev: u64,
    /// Seed of the measurement noise.
    pub seed: u64,
    /// What the fast law measures.
    pub measured: MeasuredKind,
    /// White noise on the tip deflection of `measured = "tip"` \[m\].
    pub tip_noise_m: f64,
    /// White noise on the root curvature of `measured = "root-strain"` \[1/m\].
    pub root_strain_noise_per_m: f64,
}

impl Default for SensorsSpec {
    fn default() -> Self {
        Self {
            theta_noise_rad: 0.0,
            encoder_counts_per_rev: 0,
            seed: 0,
            measured: MeasuredKind::Modal,
            tip_noise_m: 0.0,
            root_strain_noise_per_m: 0.0,
        }
    }
}

/// Elements of the finite-element truth when `[truth] elements` is omitted (DESIGN.md §13 asks for at least 20).
pub const DEFAULT_ELEMENTS: usize = 20;

/// The truth models of `[truth] model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TruthModel {
    /// The assumed-modes arm with `n_modes` modes.
    AssumedModes,
    /// The finite-element arm (`flex_model::FeArm`, `elements` Hermite elements, default 20).
    FiniteElement,
}

/// `[truth]`: the same physical arm as `[arm]`, discretised differently.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TruthSpec {
    /// Which model.
    pub model: TruthModel,
    /// Modes of the truth plant (omitted: those of `[arm]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n_modes: Option<usize>,
    /// Elements of the finite-element model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub elements: Option<usize>,
}

impl Default for TruthSpec {
    fn default() -> Self {
        Self { model: TruthModel::AssumedModes, n_modes: None, elements: None }
    }
}
