//! Scenario files (DESIGN.md §11) as plain data: what `flexarm run`, `learn`, `modes`, `sweep`
//! and `cargo xtask figures` read, and how a scenario is run.
//!
//! Every table and key has a default (the default arm of DESIGN.md §3 and the settings of §7),
//! so an empty scenario is the paper's run at 0 kg. Unknown keys are rejected by serde
//! (`deny_unknown_fields`); values are checked by [`ScenarioSpec::validate`], whose
//! [`SpecError`] names the dotted key path, what was found and what was expected. This module
//! parses nothing and reads no file: the front end turns TOML text into a [`ScenarioSpec`] and
//! maps a [`SpecError`]'s path to a line and column.

use crate::controller::{ControllerKind, FastLaw, SlowLaw};
use crate::imperfect::{Actuator, Disturbance};
use crate::varying::{ChangeDetection, PayloadSwitch, RelearnEvent, RelearnOptions, SlowCoordinate, VaryingScenario, run_schedule};
use crate::{CompositeError, FuzzyPd, LearnResult, LearningOptions, Metrics, Scenario, SlowWeights, learn, lqr_gain, run};
use adp::KleinmanOptions;
use adp::radp::{DataFilter, RadpOptions, SumOfSines};
use flex_model::sim::Integrator;
use flex_model::{ArmConfig, ArmModel, ArmParams, ModelError};
use serde::{Deserialize, Serialize};
use smc::Switching;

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
    /// RK4 steps per sample.
    pub substeps: usize,
    /// Dormand-Prince relative tolerance.
    pub rtol: f64,
    /// Dormand-Prince absolute tolerance.
    pub atol: f64,
    /// Record every k-th sample in the trajectory.
    pub record_every: usize,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            horizon_s: 20.0,
            sample_time_s: 1e-4,
            integrator: IntegratorKind::Rk4,
            substeps: 1,
            rtol: 1e-8,
            atol: 1e-10,
            record_every: 50,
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
    pub bandwidth_hz: f64,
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
            bandwidth_hz: 1.0,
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
    /// Cutoff of each stage \[rad/s\].
    pub cutoff_rad_s: f64,
    /// Number of first-order stages (1..=4).
    pub order: usize,
}

impl Default for FilterSpec {
    fn default() -> Self {
        let d = crate::DEFAULT_DATA_FILTER;
        Self { enabled: true, cutoff_rad_s: d.cutoff_rad_s, order: d.order }
    }
}

impl FilterSpec {
    /// The filter (`None` when off).
    pub fn filter(&self) -> Option<DataFilter> {
        self.enabled.then_some(DataFilter { cutoff_rad_s: self.cutoff_rad_s, order: self.order })
    }

    /// `DataFilter::validate`, its error located under `table` (e.g. `learning`).
    fn validate(&self, table: &str) -> Result<(), SpecError> {
        match (DataFilter { cutoff_rad_s: self.cutoff_rad_s, order: self.order }).validate() {
            Err(adp::AdpError::InvalidParameter { name, value, expected }) => {
                Err(SpecError::new(format!("{table}.{name}"), fmt_value(value), expected))
            }
            _ => Ok(()),
        }
    }
}

/// `[learning.exploration]` and `[relearning.exploration]`: a sum of sines.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExplorationSpec {
    /// Total amplitude, split evenly over the terms \[N m\] (0: no exploration).
    pub amplitude_n_m: f64,
    /// Lowest frequency \[rad/s\].
    pub freq_min_rad_s: f64,
    /// Highest frequency \[rad/s\].
    pub freq_max_rad_s: f64,
    /// Number of sines.
    pub terms: usize,
    /// Omitted: equally spaced frequencies with zero phases; given: frequencies drawn uniformly
    /// in the band from this seed (splitmix64), zero phases.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl ExplorationSpec {
    const LEARNING: Self = Self { amplitude_n_m: 1.0, freq_min_rad_s: 0.2, freq_max_rad_s: 2.2, terms: 10, seed: None };
    const RELEARNING: Self = Self { amplitude_n_m: 0.015, freq_min_rad_s: 0.3, freq_max_rad_s: 2.0, terms: 10, seed: None };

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
        Self::LEARNING
    }
}

/// `[learning]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearningSpec {
    /// The initial stabilising gain K_0.
    #[serde(deserialize_with = "pair")]
    pub k0: [f64; 2],
    /// Data length \[s\].
    pub duration_s: f64,
    /// Interval of one data row \[s\].
    pub interval_s: f64,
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
}

impl Default for LearningSpec {
    fn default() -> Self {
        let d = LearningOptions::default();
        Self {
            k0: d.k0,
            duration_s: d.duration_s,
            interval_s: d.interval_s,
            initial_error_rad: d.initial_error_rad,
            rank_tolerance: d.radp.rank_tolerance,
            max_relative_residual: d.radp.max_relative_residual,
            tolerance: d.radp.stop.tolerance,
            max_iterations: d.radp.stop.max_iterations,
            exploration: ExplorationSpec::LEARNING,
            filter: FilterSpec::default(),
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
    /// The persistent exploration (used only while re-learning is enabled).
    pub exploration: ExplorationSpec,
    /// Change detection and the exploration boost after a detected change.
    pub detection: ChangeDetection,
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
            exploration: ExplorationSpec::RELEARNING,
            detection: d.detection,
            filter: d.filter.map_or(FilterSpec { enabled: false, ..FilterSpec::default() }, |f| FilterSpec {
                enabled: true,
                cutoff_rad_s: f.cutoff_rad_s,
                order: f.order,
            }),
            slow_coordinate: d.slow_coordinate,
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

/// A value of a scenario that is out of range: where, what was found, what was expected.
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

/// A pair of numbers: exactly two, never silently cut (serde's fixed-size arrays ignore extra
/// elements of a longer sequence).
pub(crate) fn pair<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let v: Vec<f64> = Vec::deserialize(d)?;
    match v.as_slice() {
        [a, b] => Ok([*a, *b]),
        _ => Err(serde::de::Error::invalid_length(v.len(), &"an array of 2 numbers")),
    }
}

pub(crate) fn check(path: &str, value: f64, ok: bool, expected: &str) -> Result<(), SpecError> {
    if ok { Ok(()) } else { Err(SpecError::new(path, fmt_value(value), expected)) }
}

pub(crate) fn fmt_value(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{v}")
    }
}

pub(crate) fn positive(path: &str, v: f64) -> Result<(), SpecError> {
    check(path, v, v.is_finite() && v > 0.0, "a finite value > 0")
}

pub(crate) fn non_negative(path: &str, v: f64) -> Result<(), SpecError> {
    check(path, v, v.is_finite() && v >= 0.0, "a finite value >= 0")
}

impl SimulationSpec {
    /// Checks the sampling and integration keys (`simulation.*`).
    pub(crate) fn validate(&self) -> Result<(), SpecError> {
        let sim = self;
        positive("simulation.horizon_s", sim.horizon_s)?;
        positive("simulation.sample_time_s", sim.sample_time_s)?;
        check("simulation.sample_time_s", sim.sample_time_s, sim.sample_time_s <= sim.horizon_s, "a sample time <= horizon_s")?;
        let samples = sim.horizon_s / sim.sample_time_s;
        check("simulation.horizon_s", sim.horizon_s, samples <= 1e9, "at most 1e9 sample times (horizon_s / sample_time_s)")?;
        // The simulator runs whole samples: a horizon or a payload change between two samples
        // would be moved to the nearest one without a word.
        check(
            "simulation.horizon_s",
            sim.horizon_s,
            sim.on_grid(sim.horizon_s),
            "a whole number of sample times (simulation.sample_time_s)",
        )?;
        if sim.record_every == 0 {
            return Err(SpecError::new("simulation.record_every", "0", "an integer >= 1"));
        }
        if sim.substeps == 0 {
            return Err(SpecError::new("simulation.substeps", "0", "an integer >= 1"));
        }
        positive("simulation.rtol", sim.rtol)?;
        positive("simulation.atol", sim.atol)?;
        Ok(())
    }

    /// Whether `t` is a whole number of sample times (to 1e-6 of a sample).
    pub(crate) fn on_grid(&self, t: f64) -> bool {
        ((t / self.sample_time_s) - (t / self.sample_time_s).round()).abs() <= 1e-6
    }
}

/// Checks a `[[payload]]` schedule: increasing times after 0, inside the horizon, on the sample grid, masses and inertias >= 0.
pub(crate) fn validate_payloads(payload: &[PayloadEntry], sim: &SimulationSpec) -> Result<(), SpecError> {
    let mut last = 0.0;
    for (i, p) in payload.iter().enumerate() {
        let path = format!("payload[{i}].time_s");
        check(&path, p.time_s, p.time_s.is_finite() && p.time_s > last, &format!("a time after the previous change ({last}) and after 0"))?;
        check(
            &path,
            p.time_s,
            p.time_s < sim.horizon_s,
            &format!("a time inside the horizon (< simulation.horizon_s = {})", sim.horizon_s),
        )?;
        check(&path, p.time_s, sim.on_grid(p.time_s), "a whole number of sample times (simulation.sample_time_s)")?;
        non_negative(&format!("payload[{i}].payload_kg"), p.payload_kg)?;
        non_negative(&format!("payload[{i}].payload_inertia_kg_m2"), p.payload_inertia_kg_m2)?;
        last = p.time_s;
    }
    Ok(())
}

/// `[[setpoint]]`: a non-empty schedule of increasing times inside the horizon.
fn validate_setpoints(setpoint: &[SetpointEntry], sim: &SimulationSpec) -> Result<(), SpecError> {
    if setpoint.is_empty() {
        return Err(SpecError::new("setpoint", "an empty schedule", "at least one [[setpoint]] entry"));
    }
    let mut last = f64::NEG_INFINITY;
    for (i, s) in setpoint.iter().enumerate() {
        let p = format!("setpoint[{i}].time_s");
        check(&p, s.time_s, s.time_s.is_finite() && s.time_s >= 0.0, "a finite time >= 0")?;
        check(&p, s.time_s, s.time_s > last, &format!("a time after the previous entry's ({})", fmt_value(last)))?;
        check(&p, s.time_s, s.time_s < sim.horizon_s, &format!("a time inside the horizon (< simulation.horizon_s = {})", sim.horizon_s))?;
        check(&format!("setpoint[{i}].theta_rad"), s.theta_rad, s.theta_rad.is_finite(), "a finite angle")?;
        last = s.time_s;
    }
    Ok(())
}

impl ControllerSpec {
    /// `[controller]` and `[controller.fast]`.
    fn validate(&self) -> Result<(), SpecError> {
        let c = self;
        positive("controller.q[0]", c.q[0])?;
        non_negative("controller.q[1]", c.q[1])?;
        positive("controller.r", c.r)?;
        for (i, g) in c.pd_gains.iter().enumerate() {
            check(
                &format!("controller.pd_gains[{i}]"),
                *g,
                g.is_finite() && *g > 0.0,
                "a finite gain > 0 (a PD law with a zero gain does not stabilise the slow subsystem)",
            )?;
        }
        let f = &c.fast;
        positive("controller.fast.bandwidth_hz", f.bandwidth_hz)?;
        positive("controller.fast.boundary_width", f.boundary_width)?;
        positive("controller.fast.lq_r", f.lq_r)?;
        positive("controller.fast.k1", f.k1)?;
        positive("controller.fast.k2", f.k2)?;
        Ok(())
    }
}

impl LearningSpec {
    /// `[learning]` for the controller `kind` (the sample-time bounds only when it learns).
    fn validate(&self, kind: ControllerKindSpec, sim: &SimulationSpec) -> Result<(), SpecError> {
        let l = self;
        for (i, k) in l.k0.iter().enumerate() {
            check(
                &format!("learning.k0[{i}]"),
                *k,
                k.is_finite() && *k > 0.0,
                "a finite gain > 0 (K_0 must stabilise the slow double integrator)",
            )?;
        }
        positive("learning.interval_s", l.interval_s)?;
        if kind.learns() {
            check(
                "learning.interval_s",
                l.interval_s,
                l.interval_s >= sim.sample_time_s,
                "at least one sample time (simulation.sample_time_s)",
            )?;
            check(
                "learning.duration_s",
                l.duration_s,
                !(l.duration_s / sim.sample_time_s > 1e9),
                "at most 1e9 sample times (duration_s / simulation.sample_time_s)",
            )?;
        }
        positive("learning.duration_s", l.duration_s)?;
        check(
            "learning.duration_s",
            l.duration_s,
            l.duration_s >= 5.0 * l.interval_s,
            "at least 5 intervals (the rank condition needs n(n+1)/2 + mn = 5 rows)",
        )?;
        check("learning.initial_error_rad", l.initial_error_rad, l.initial_error_rad.is_finite(), "a finite angle")?;
        check(
            "learning.rank_tolerance",
            l.rank_tolerance,
            l.rank_tolerance > 0.0 && l.rank_tolerance < 1.0,
            "a relative tolerance in (0, 1)",
        )?;
        check("learning.max_relative_residual", l.max_relative_residual, l.max_relative_residual > 0.0, "a bound > 0 (inf: no check)")?;
        positive("learning.tolerance", l.tolerance)?;
        if l.max_iterations == 0 {
            return Err(SpecError::new("learning.max_iterations", "0", "an integer >= 1"));
        }
        l.exploration.validate("learning.exploration")?;
        l.filter.validate("learning")?;
        Ok(())
    }
}

impl RelearningSpec {
    /// `[relearning]` for the controller `kind`.
    fn validate(&self, kind: ControllerKindSpec, sim: &SimulationSpec) -> Result<(), SpecError> {
        let r = self;
        positive("relearning.interval_s", r.interval_s)?;
        if r.enabled {
            check(
                "relearning.interval_s",
                r.interval_s,
                r.interval_s >= sim.sample_time_s,
                "at least one sample time (simulation.sample_time_s)",
            )?;
        }
        positive("relearning.window_s", r.window_s)?;
        check("relearning.window_s", r.window_s, r.window_s >= 5.0 * r.interval_s, "at least 5 intervals (relearning.interval_s)")?;
        positive("relearning.resolve_every_s", r.resolve_every_s)?;
        check(
            "relearning.resolve_every_s",
            r.resolve_every_s,
            r.resolve_every_s >= r.interval_s,
            "at least one interval (relearning.interval_s)",
        )?;
        non_negative("relearning.guard_after_setpoint_s", r.guard_after_setpoint_s)?;
        positive("relearning.max_relative_change", r.max_relative_change)?;
        check(
            "relearning.rank_tolerance",
            r.rank_tolerance,
            r.rank_tolerance > 0.0 && r.rank_tolerance < 1.0,
            "a relative tolerance in (0, 1)",
        )?;
        r.exploration.validate("relearning.exploration")?;
        r.filter.validate("relearning")?;
        if let Err(CompositeError::InvalidParameter { name, value, expected }) = r.detection.validate() {
            return Err(SpecError::new(format!("relearning.{name}"), fmt_value(value), expected));
        }
        if r.enabled && kind == ControllerKindSpec::Fuzzy {
            return Err(SpecError::new("relearning.enabled", "true", "false for kind = \"fuzzy\" (the fuzzy law has no gain to re-learn)"));
        }
        Ok(())
    }
}

impl SensorsSpec {
    /// `[sensors]`; an observer (`measured` other than modal) runs single steps only.
    fn validate(&self, has_schedule: bool) -> Result<(), SpecError> {
        let s = self;
        non_negative("sensors.theta_noise_rad", s.theta_noise_rad)?;
        non_negative("sensors.tip_noise_m", s.tip_noise_m)?;
        non_negative("sensors.root_strain_noise_per_m", s.root_strain_noise_per_m)?;
        if s.measured != MeasuredKind::Modal && has_schedule {
            let found = if s.measured == MeasuredKind::Tip { "\"tip\"" } else { "\"root-strain\"" };
            return Err(SpecError::new(
                "sensors.measured",
                found,
                "\"modal\" with payload or setpoint schedules or re-learning (the observer runs single steps)",
            ));
        }
        Ok(())
    }
}

impl TruthSpec {
    /// `[truth]`; the finite-element truth runs single steps only.
    fn validate(&self, has_schedule: bool) -> Result<(), SpecError> {
        let t = self;
        if t.model == TruthModel::FiniteElement {
            if let Some(n) = t.n_modes {
                return Err(SpecError::new(
                    "truth.n_modes",
                    n.to_string(),
                    "no `n_modes` key with the finite-element truth (it has `elements`)",
                ));
            }
            if let Some(e) = t.elements
                && !(2..=flex_model::fe::MAX_ELEMENTS).contains(&e)
            {
                return Err(SpecError::new("truth.elements", e.to_string(), format!("an integer in 2..={}", flex_model::fe::MAX_ELEMENTS)));
            }
            if has_schedule {
                return Err(SpecError::new(
                    "truth.model",
                    "\"finite-element\"",
                    "\"assumed-modes\" with payload or setpoint schedules or re-learning (the finite-element truth runs single steps)",
                ));
            }
        } else if let Some(e) = t.elements {
            return Err(SpecError::new("truth.elements", e.to_string(), "no `elements` key with the assumed-modes truth"));
        }
        if let Some(n) = t.n_modes
            && !(1..=flex_model::MAX_MODES).contains(&n)
        {
            return Err(SpecError::new("truth.n_modes", n.to_string(), format!("an integer in 1..={}", flex_model::MAX_MODES)));
        }
        Ok(())
    }
}

impl ScenarioSpec {
    /// Checks every value (ranges, schedules) and returns the first that is out of range, table
    /// by table in the file's order.
    pub fn validate(&self) -> Result<(), SpecError> {
        if let Err(ModelError::InvalidParameter { name, value, expected }) = ArmParams::new(self.arm.clone()) {
            return Err(SpecError::new(format!("arm.{name}"), fmt_value(value), expected));
        }
        let sim = &self.simulation;
        sim.validate()?;
        validate_setpoints(&self.setpoint, sim)?;
        validate_payloads(&self.payload, sim)?;
        self.controller.validate()?;
        self.learning.validate(self.controller.kind, sim)?;
        self.relearning.validate(self.controller.kind, sim)?;
        self.sensors.validate(self.has_schedule())?;
        for (table, r) in [("actuator", self.actuator.validate()), ("disturbance", self.disturbance.validate())] {
            if let Err(CompositeError::InvalidParameter { name, value, expected }) = r {
                return Err(SpecError::new(format!("{table}.{name}"), fmt_value(value), expected));
            }
        }
        self.truth.validate(self.has_schedule())
    }

    /// The true plant's arm at t = 0: `[arm]` with the truth's number of modes.
    pub fn truth_arm(&self) -> ArmConfig {
        ArmConfig { n_modes: self.truth.n_modes.unwrap_or(self.arm.n_modes), ..self.arm.clone() }
    }

    fn design_arm(&self) -> Option<ArmConfig> {
        (self.truth_arm() != self.arm).then(|| self.arm.clone())
    }

    fn integrator(&self) -> Integrator {
        match self.simulation.integrator {
            IntegratorKind::Rk4 => Integrator::Rk4 { substeps: self.simulation.substeps },
            IntegratorKind::Dopri5 => Integrator::DormandPrince { rtol: self.simulation.rtol, atol: self.simulation.atol },
        }
    }

    /// The single-step [`Scenario`] of the learning phase and of a run without schedules: the
    /// true arm at t = 0, the first setpoint, the control horizon.
    pub fn scenario(&self) -> Scenario {
        Scenario {
            arm: self.truth_arm(),
            setpoint_rad: self.setpoint[0].theta_rad,
            horizon_s: self.simulation.horizon_s,
            sample_time_s: self.simulation.sample_time_s,
            record_every: self.simulation.record_every,
            design_arm: self.design_arm(),
            measurement_noise_rad: self.sensors.theta_noise_rad,
            noise_seed: self.sensors.seed,
            encoder_counts_per_rev: self.sensors.encoder_counts_per_rev,
            integrator: self.integrator(),
            actuator: self.actuator,
            disturbance: self.disturbance,
            truth_elements: (self.truth.model == TruthModel::FiniteElement).then(|| self.truth.elements.unwrap_or(DEFAULT_ELEMENTS)),
            measured: self.sensors.measured,
            sensor_noise: match self.sensors.measured {
                MeasuredKind::Modal => 0.0,
                MeasuredKind::Tip => self.sensors.tip_noise_m,
                MeasuredKind::RootStrain => self.sensors.root_strain_noise_per_m,
            },
        }
    }

    /// The options of the learning phase.
    pub fn learning_options(&self) -> LearningOptions {
        let l = &self.learning;
        LearningOptions {
            k0: l.k0,
            weights: self.controller.weights(),
            exploration: l.exploration.signal(),
            duration_s: l.duration_s,
            interval_s: l.interval_s,
            fast: self.fast_law(),
            radp: RadpOptions {
                stop: KleinmanOptions { tolerance: l.tolerance, max_iterations: l.max_iterations },
                rank_tolerance: l.rank_tolerance,
                max_relative_residual: l.max_relative_residual,
            },
            initial_error_rad: l.initial_error_rad,
            filter: l.filter.filter(),
        }
    }

    /// The re-learning options (with the persistent exploration only when enabled).
    pub fn relearn_options(&self) -> RelearnOptions {
        let r = &self.relearning;
        let d = RelearnOptions::default();
        let rows = |s: f64| (s / r.interval_s).round().max(1.0) as usize;
        let exploration = match (r.enabled, r.exploration.signal()) {
            (true, Some(e)) => e,
            // Silent: zero amplitude on the same frequencies.
            _ => SumOfSines { amplitude_per_term: 0.0, ..SumOfSines::sines(1, 0.0, 1.0, 1.0) },
        };
        RelearnOptions {
            enabled: r.enabled,
            exploration,
            interval_s: r.interval_s,
            window_rows: rows(r.window_s),
            resolve_every_rows: rows(r.resolve_every_s),
            weights: self.controller.weights(),
            radp: RadpOptions { rank_tolerance: r.rank_tolerance, ..d.radp },
            guard_after_setpoint_s: r.guard_after_setpoint_s,
            max_relative_change: r.max_relative_change,
            detection: r.detection,
            filter: r.filter.filter(),
            slow_coordinate: r.slow_coordinate,
        }
    }

    /// The fast law of `[controller.fast]` (what the composite kinds use).
    pub fn fast_law(&self) -> FastLaw {
        let f = &self.controller.fast;
        match f.law {
            FastLawKind::Reaching => match f.switching {
                SwitchingKind::Sat => FastLaw::Reaching { bandwidth_hz: f.bandwidth_hz },
                SwitchingKind::Tanh => FastLaw::ReachingTanh { bandwidth_hz: f.bandwidth_hz },
                SwitchingKind::Sgn => FastLaw::ReachingSign,
            },
            FastLawKind::LqSurface => FastLaw::LqSurface { bandwidth_hz: f.bandwidth_hz },
            FastLawKind::Paper => FastLaw::PaperLiteral(self.paper_switching()),
            FastLawKind::SuperTwisting => FastLaw::SuperTwisting { k1: f.k1, k2: f.k2 },
            FastLawKind::Lq => FastLaw::Lq { r: f.lq_r },
            FastLawKind::None => FastLaw::None,
        }
    }

    /// The switching function of the paper's law (32): `switching` with `boundary_width`.
    fn paper_switching(&self) -> Switching {
        let f = &self.controller.fast;
        match f.switching {
            SwitchingKind::Sgn => Switching::Sign,
            SwitchingKind::Sat => Switching::Saturation { width: f.boundary_width },
            SwitchingKind::Tanh => Switching::Tanh { width: f.boundary_width },
        }
    }

    /// The controller of the control run, given the learned gain (for the kinds that learn) and
    /// the LQR gain.
    pub fn controller_kind(&self, k_learned: Option<[f64; 2]>, k_lqr: [f64; 2]) -> ControllerKind {
        let learned = k_learned.unwrap_or(k_lqr);
        let fast = self.fast_law();
        let (slow, fast) = match self.controller.kind {
            ControllerKindSpec::Composite => (SlowLaw::Gain(learned), fast),
            ControllerKindSpec::LqrComposite => (SlowLaw::Gain(k_lqr), fast),
            ControllerKindSpec::Pd => (SlowLaw::Gain(self.controller.pd_gains), fast),
            ControllerKindSpec::Fuzzy => (SlowLaw::Fuzzy(FuzzyPd::default()), fast),
            ControllerKindSpec::SlowOnly => (SlowLaw::Gain(learned), FastLaw::None),
            ControllerKindSpec::Literal => (SlowLaw::Gain(learned), FastLaw::PaperLiteral(self.paper_switching())),
        };
        ControllerKind::Composite { slow, fast }
    }

    /// Whether the control run needs the schedule engine (payload changes, several setpoints,
    /// a first setpoint after 0, or re-learning).
    pub fn has_schedule(&self) -> bool {
        !self.payload.is_empty() || self.setpoint.len() > 1 || self.setpoint[0].time_s > 0.0 || self.relearning.enabled
    }

    /// The scheduled run's scenario (payload switches, setpoints from t = 0).
    pub fn varying(&self) -> VaryingScenario {
        let mut setpoints: Vec<(f64, f64)> = self.setpoint.iter().map(|s| (s.time_s, s.theta_rad)).collect();
        if setpoints[0].0 > 0.0 {
            setpoints.insert(0, (0.0, 0.0));
        }
        VaryingScenario {
            arm: self.truth_arm(),
            switches: self
                .payload
                .iter()
                .map(|p| PayloadSwitch { time_s: p.time_s, payload_kg: p.payload_kg, payload_inertia_kg_m2: p.payload_inertia_kg_m2 })
                .collect(),
            setpoints,
            horizon_s: self.simulation.horizon_s,
            sample_time_s: self.simulation.sample_time_s,
            record_every: self.simulation.record_every,
            integrator: self.integrator(),
            design_arm: self.design_arm(),
            measurement_noise_rad: self.sensors.theta_noise_rad,
            noise_seed: self.sensors.seed,
            encoder_counts_per_rev: self.sensors.encoder_counts_per_rev,
            actuator: self.actuator,
            disturbance: self.disturbance,
        }
    }

    fn check(&self) -> Result<(), CompositeError> {
        self.validate().map_err(CompositeError::Spec)
    }

    /// Re-learning against the fixed gain on `schedule` (this scenario's [`Self::varying`],
    /// possibly changed), from the gain of this scenario's learning phase, with its fast law and
    /// re-learning options.
    pub fn compare_relearning(&self, schedule: &VaryingScenario) -> Result<crate::varying::Comparison, CompositeError> {
        let k0 = learn(&self.scenario(), &self.learning_options())?.k_learned;
        crate::varying::compare_relearning(schedule, k0, self.fast_law(), &self.relearn_options())
    }
}

/// The learning phase of a scenario (checked first).
pub fn learn_scenario(spec: &ScenarioSpec) -> Result<LearnResult, CompositeError> {
    spec.check()?;
    learn(&spec.scenario(), &spec.learning_options())
}

/// The recorded series of a scenario run, one entry per recorded sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioTrajectory {
    /// t \[s\].
    pub times: Vec<f64>,
    /// θ \[rad\].
    pub theta: Vec<f64>,
    /// θ_d \[rad\].
    pub theta_d: Vec<f64>,
    /// q_i per mode of the true plant.
    pub q: Vec<Vec<f64>>,
    /// w(L) \[m\].
    pub tip: Vec<f64>,
    /// τ \[N m\].
    pub torque: Vec<f64>,
    /// τ^s \[N m\].
    pub torque_slow: Vec<f64>,
    /// τ^f \[N m\].
    pub torque_fast: Vec<f64>,
    /// s.
    pub sliding: Vec<f64>,
    /// The true payload in force \[kg\].
    pub payload_kg: Vec<f64>,
    /// The slow gain in force (`None` for the fuzzy law, which has none).
    pub gain: Vec<Option<[f64; 2]>>,
}

/// What `learning` reports in a run's summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LearningSummary {
    /// Policy iterations.
    pub iterations: usize,
    /// Rank of [I_xx, I_xu].
    pub rank: usize,
    /// The rank needed.
    pub required_rank: usize,
    /// Condition estimate of the last Θ_k.
    pub condition: f64,
}

/// What a scenario run produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioRun {
    /// The learned gain (for the kinds that learn).
    pub k_learned: Option<[f64; 2]>,
    /// The slow LQR gain of the true arm at t = 0 (for comparison).
    pub k_lqr: [f64; 2],
    /// ‖K_learned − K_lqr‖/‖K_lqr‖ (for the kinds that learn).
    pub gain_error: Option<f64>,
    /// The learning phase's rank, condition and iterations.
    pub learning: Option<LearningSummary>,
    /// Every RADP iterate K_k of the learning phase.
    pub iterates: Vec<[f64; 2]>,
    /// Metrics of the control run.
    pub metrics: Metrics,
    /// The tracking of every setpoint step of a scheduled run.
    pub steps: Vec<crate::varying::StepMetrics>,
    /// Re-learning events (with re-learning on).
    pub relearn_events: Vec<RelearnEvent>,
    /// Times of the payload changes the detector found (with detection on).
    pub detections: Vec<f64>,
    /// Every row the detector checked, with its ratio ρ/baseline.
    pub detection_statistic: Vec<crate::varying::DetectionSample>,
    /// The recorded series.
    pub trajectory: ScenarioTrajectory,
}

/// Runs a scenario: the learning phase if the controller learns, then the control run (the
/// schedule engine [`run_schedule`] when there are schedules or re-learning, [`run`] otherwise).
pub fn run_scenario(spec: &ScenarioSpec) -> Result<ScenarioRun, CompositeError> {
    spec.check()?;
    let scenario = spec.scenario();
    let k_lqr = lqr_gain(&scenario.arm, spec.controller.weights())?;
    let learned = if spec.controller.kind.learns() { Some(learn(&scenario, &spec.learning_options())?) } else { None };
    let k_learned = learned.as_ref().map(|l| l.k_learned);
    let kind = spec.controller_kind(k_learned, k_lqr);
    let ControllerKind::Composite { slow, fast } = kind;
    let gain_of = |s: SlowLaw| match s {
        SlowLaw::Gain(k) => Some(k),
        SlowLaw::Fuzzy(_) => None,
    };
    let (mut detections, mut detection_statistic) = (vec![], vec![]);
    let (metrics, steps, relearn_events, trajectory) = if spec.has_schedule() {
        let r = run_schedule(&spec.varying(), slow, fast, &spec.relearn_options())?;
        let gain = r.gain.iter().map(|k| gain_of(slow).map(|_| *k)).collect();
        let t = ScenarioTrajectory {
            theta_d: r.setpoint,
            q: r.q,
            tip: r.tip,
            torque: r.torque,
            torque_slow: r.torque_slow,
            torque_fast: r.torque_fast,
            sliding: r.sliding,
            payload_kg: r.payload,
            gain,
            times: r.times,
            theta: r.theta,
        };
        let events = if spec.relearning.enabled { r.events } else { vec![] };
        detections = r.detections;
        detection_statistic = r.detection_statistic;
        (r.metrics, r.steps, events, t)
    } else {
        let r = run(&scenario, &kind)?;
        let len = r.times.len();
        let t = ScenarioTrajectory {
            theta_d: vec![scenario.setpoint_rad; len],
            q: r.q,
            tip: r.tip,
            torque: r.torque,
            torque_slow: r.torque_slow,
            torque_fast: r.torque_fast,
            sliding: r.sliding,
            payload_kg: vec![scenario.arm.payload_kg; len],
            gain: vec![gain_of(slow); len],
            times: r.times,
            theta: r.theta,
        };
        (r.metrics, vec![], vec![], t)
    };
    Ok(ScenarioRun {
        k_learned,
        k_lqr,
        gain_error: k_learned.map(|k| crate::scenario::gain_error(k, k_lqr)),
        learning: learned.as_ref().map(|l| LearningSummary {
            iterations: l.radp.iterates.iterations(),
            rank: l.radp.rank,
            required_rank: l.radp.required_rank,
            condition: l.radp.condition,
        }),
        iterates: learned.as_ref().map_or(vec![], |l| l.radp.iterates.gains.iter().map(|g| [g[(0, 0)], g[(0, 1)]]).collect()),
        metrics,
        steps,
        relearn_events,
        detections,
        detection_statistic,
        trajectory,
    })
}

/// The modal data of one link (DESIGN.md §11 `modes`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkModes {
    /// Clamped-mass frequencies \[Hz\].
    pub frequencies_hz: Vec<f64>,
    /// Roots λ_i = β_iL of the characteristic equation.
    pub lambda: Vec<f64>,
    /// φ_i(L) (unit modal mass, φ''(0) > 0).
    pub phi_tip: Vec<f64>,
    /// φ_i'(L) \[1/m\].
    pub dphi_tip: Vec<f64>,
    /// ∫ρφ_i dx \[kg\].
    pub int_rho_phi: Vec<f64>,
    /// ∫ρxφ_i dx \[kg m\].
    pub int_rho_x_phi: Vec<f64>,
    /// Mass of the tip body the modes carry (the payload for one link; everything beyond the
    /// link for a chain) \[kg\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip_body_kg: Option<f64>,
    /// Its inertia about the link tip \[kg m²\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip_body_inertia_kg_m2: Option<f64>,
}

/// `flexarm modes`: per link the clamped-mass modes, and the free frequencies of the arm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModesReport {
    /// One entry per link.
    pub links: Vec<LinkModes>,
    /// Frequencies \[Hz\] of the whole arm linearised at rest with a free joint (the assumed
    /// modes bound the exact ones from above).
    pub free_frequencies_hz: Vec<f64>,
    /// The same for the `[truth]` plant, when a `[truth]` table sets its own modes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth_free_frequencies_hz: Option<Vec<f64>>,
}

/// The modal data of a scenario's arm at t = 0.
pub fn modes(spec: &ScenarioSpec, with_truth: bool) -> Result<ModesReport, CompositeError> {
    spec.check()?;
    let model = ArmModel::new(&ArmParams::new(spec.arm.clone())?)?;
    let hz = |w: f64| w / (2.0 * std::f64::consts::PI);
    let ints = model.integrals();
    let link = LinkModes {
        frequencies_hz: model.omegas_rad_s().into_iter().map(hz).collect(),
        lambda: model.modes().iter().map(|m| m.lambda()).collect(),
        phi_tip: ints.phi_tip.clone(),
        dphi_tip: ints.dphi_tip.clone(),
        int_rho_phi: ints.int_rho_phi.clone(),
        int_rho_x_phi: ints.int_rho_x_phi.clone(),
        tip_body_kg: Some(spec.arm.payload_kg),
        tip_body_inertia_kg_m2: Some(spec.arm.payload_inertia_kg_m2),
    };
    let truth = if spec.truth.model == TruthModel::FiniteElement {
        // The finite-element arm's free-hub frequencies, as many as the design has modes (at least 4).
        let fe = flex_model::FeArm::new(&ArmParams::new(spec.arm.clone())?, spec.truth.elements.unwrap_or(DEFAULT_ELEMENTS))?;
        Some(fe.free_frequencies_hz(spec.arm.n_modes.max(4))?)
    } else if with_truth {
        Some(free_frequencies_hz(&ArmModel::new(&ArmParams::new(spec.truth_arm())?)?)?)
    } else {
        None
    };
    Ok(ModesReport { links: vec![link], free_frequencies_hz: free_frequencies_hz(&model)?, truth_free_frequencies_hz: truth })
}

/// The free-joint frequencies \[Hz\] of an arm linearised at rest: with θ free,
/// J_tθ̈ + mᵀq̈ = 0, so (I − mmᵀ/J_t)q̈ + Dq = 0; the generalised symmetric eigenproblem
/// D v = ω²(I − mmᵀ/J_t)v is solved by a Cholesky factor of the (positive definite) mass.
pub fn free_frequencies_hz(model: &ArmModel) -> Result<Vec<f64>, CompositeError> {
    use nalgebra::DMatrix;
    let n = model.n_modes();
    let m = model.coupling();
    let jt = model.total_inertia_kg_m2();
    let mass = DMatrix::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 } - m[i] * m[j] / jt);
    let stiffness = model.modal_stiffness();
    let chol = mass.cholesky().ok_or(CompositeError::InvalidParameter {
        name: "free-joint mass I − mmᵀ/J_t",
        value: jt,
        expected: "a positive definite reduced mass (J_t larger than the modes' coupling)",
    })?;
    let l_inv = chol.l().try_inverse().ok_or(CompositeError::InvalidParameter {
        name: "free-joint mass I − mmᵀ/J_t",
        value: jt,
        expected: "an invertible Cholesky factor",
    })?;
    let a = &l_inv * stiffness * l_inv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let mut w2: Vec<f64> = a.symmetric_eigen().eigenvalues.iter().copied().collect();
    w2.sort_by(f64::total_cmp);
    Ok(w2.into_iter().map(|v| v.max(0.0).sqrt() / (2.0 * std::f64::consts::PI)).collect())
}
