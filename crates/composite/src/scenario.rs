//! Scenarios, the learning phase and the control phase.

use crate::controller::{CompositeController, ControllerKind, FastLaw, SlowLaw};
use crate::imperfect::{Actuated, Actuator, Disturbance, simulate_arm};
use crate::observer::Measured;
use crate::projection::{Projected, Projection};
use crate::state::{one_link, one_link_mut, to_faer};
use crate::truth::TruthPlant;
use crate::{CompositeError, Metrics, metrics};
use adp::radp::{DataFilter, RadpData, RadpOptions, RadpResult, SplitMix64, SumOfSines, integrand_len, radp, write_integrand};
use adp::{KleinmanOptions, mat_from_row_major};
use flex_model::sim::Plant as _;
use flex_model::sim::{Controller, Integrand, Integrator, SimOptions};
use flex_model::{ArmConfig, ArmModel, ArmParams, ArmState, SlowState};
use serde::{Deserialize, Serialize};
use sp_decompose::Decomposition;

/// A setpoint scenario on one arm, as plain data shared by tests, benches and xtask.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// The arm (its payload included).
    pub arm: ArmConfig,
    /// θ_d \[rad\], from rest at θ = 0.
    pub setpoint_rad: f64,
    /// Horizon of the control phase \[s\].
    pub horizon_s: f64,
    /// ZOH sample time \[s\]; every sgn-based result depends on it.
    pub sample_time_s: f64,
    /// Record every k-th sample in the returned trajectories.
    pub record_every: usize,
    /// The arm the controller's model-based parts (decomposition, fast law) are designed on;
    /// `None`: the true arm. The slow gain is always learned from the true arm's data.
    #[serde(default)]
    pub design_arm: Option<ArmConfig>,
    /// Standard deviation of white Gaussian noise on the measured θ \[rad\] (0: none), seeded.
    #[serde(default)]
    pub measurement_noise_rad: f64,
    /// Seed of the measurement noise.
    #[serde(default)]
    pub noise_seed: u64,
    /// Encoder resolution on the measured θ (counts per revolution; 0: an ideal, continuous θ).
    /// The measured θ is rounded to the nearest multiple of 2π/counts, after the noise.
    #[serde(default)]
    pub encoder_counts_per_rev: u64,
    /// Integrator between samples.
    #[serde(default)]
    pub integrator: Integrator,
    /// The actuator between the controller and the hub (default: ideal).
    #[serde(default)]
    pub actuator: Actuator,
    /// Friction and torque disturbances at the hub (default: none).
    #[serde(default)]
    pub disturbance: Disturbance,
    /// Judge the controller on the finite-element model of `arm` with this many elements
    /// (`flex_model::FeArm`) instead of its assumed-modes model; the design is then `design_arm`
    /// or `arm` (its modes).
    #[serde(default)]
    pub truth_elements: Option<usize>,
    /// What the controller measures besides θ: the modal state (default) or, through a Kalman
    /// observer of the design model (`crate::observer`), the tip deflection or the root curvature.
    #[serde(default)]
    pub measured: Measured,
    /// Standard deviation of white noise on that sensor \[m, or 1/m for the root curvature\].
    #[serde(default)]
    pub sensor_noise: f64,
}

impl Scenario {
    /// The default arm with `payload_kg`, θ 0 → 1 rad, 20 s, 1e-4 s sample time.
    pub fn paper(payload_kg: f64) -> Self {
        Self {
            arm: ArmConfig::default_arm(payload_kg),
            setpoint_rad: 1.0,
            horizon_s: 20.0,
            sample_time_s: 1e-4,
            record_every: 50,
            design_arm: None,
            measurement_noise_rad: 0.0,
            noise_seed: 0,
            encoder_counts_per_rev: 0,
            integrator: Integrator::default(),
            actuator: Actuator::default(),
            disturbance: Disturbance::default(),
            truth_elements: None,
            measured: Measured::Modal,
            sensor_noise: 0.0,
        }
    }
    /// The measurement model of θ (noise and quantisation) of this scenario.
    pub(crate) fn sensor(&self) -> Sensor {
        Sensor::new(self.measurement_noise_rad, self.encoder_counts_per_rev)
    }
    /// The paper's three payloads 0, 0.1, 0.2 kg.
    pub fn paper_payloads() -> [f64; 3] {
        [0.0, 0.1, 0.2]
    }
    /// The true plant and the decomposition the controller is designed on.
    /// The true plant, the decomposition the controller is designed on, and the projection
    /// of the plant's state onto the design's modes when their numbers of modes differ.
    pub(crate) fn model(&self) -> Result<(TruthPlant, Decomposition, Option<Projection>), CompositeError> {
        if !(self.measurement_noise_rad.is_finite() && self.measurement_noise_rad >= 0.0) {
            return Err(CompositeError::InvalidParameter {
                name: "measurement_noise_rad",
                value: self.measurement_noise_rad,
                expected: "a finite standard deviation >= 0",
            });
        }
        self.actuator.validate()?;
        self.disturbance.validate()?;
        let params = ArmParams::new(self.arm.clone())?;
        let model = ArmModel::new(&params)?;
        match self.truth_elements {
            None => {
                let (dec, map) = design(&model, self.design_arm.as_ref())?;
                Ok((TruthPlant::Modes(model), dec, map))
            }
            Some(e) => {
                let fe = TruthPlant::Fe(Box::new(flex_model::FeArm::new(&params, e)?));
                let dm = match &self.design_arm {
                    Some(d) => ArmModel::new(&ArmParams::new(d.clone())?)?,
                    None => model,
                };
                let map = fe.projection_onto(&dm)?;
                Ok((fe, Decomposition::new(&dm)?, map))
            }
        }
    }
    /// The design's assumed-modes model (`design_arm`, or `arm`).
    pub(crate) fn design_model(&self) -> Result<ArmModel, CompositeError> {
        Ok(ArmModel::new(&ArmParams::new(self.design_arm.clone().unwrap_or_else(|| self.arm.clone()))?)?)
    }

    /// The observer of `[sensors] measured` (`None` for the modal state).
    pub(crate) fn observer(&self, plant: &TruthPlant) -> Result<Option<crate::observer::Observer>, CompositeError> {
        if self.measured == Measured::Modal {
            return Ok(None);
        }
        if !(self.sensor_noise.is_finite() && self.sensor_noise >= 0.0) {
            return Err(CompositeError::InvalidParameter {
                name: "sensor_noise",
                value: self.sensor_noise,
                expected: "a finite standard deviation >= 0",
            });
        }
        let design = self.design_model()?;
        Ok(Some(crate::observer::Observer::new(
            &design,
            self.measured,
            plant.sensor_row(self.measured),
            self.measurement_noise_rad,
            self.sensor_noise,
            self.sample_time_s,
            self.noise_seed.wrapping_add(7),
        )?))
    }

    /// The integrator of the truth plant: the finite-element arm's stiffest mode needs RK4
    /// substeps of ωh ≤ 2.5 (`FeArm::rk4_substeps`); at least the scenario's own.
    pub(crate) fn integrator_for(&self, plant: &TruthPlant) -> Integrator {
        match (plant, self.integrator) {
            (TruthPlant::Fe(f), Integrator::Rk4 { substeps }) => {
                Integrator::Rk4 { substeps: substeps.max(f.rk4_substeps(self.sample_time_s)) }
            }
            (_, i) => i,
        }
    }
}

/// The design decomposition of `design` (`None`: the plant itself) and, when its modes differ
/// in number from the plant's, the projection of plant states onto them.
pub(crate) fn design(plant: &ArmModel, design: Option<&ArmConfig>) -> Result<(Decomposition, Option<Projection>), CompositeError> {
    match design {
        None => Ok((Decomposition::new(plant)?, None)),
        Some(d) => {
            let dm = ArmModel::new(&ArmParams::new(d.clone())?)?;
            let map = if dm.n_modes() != plant.n_modes() { Some(Projection::new(&dm, plant)?) } else { None };
            Ok((Decomposition::new(&dm)?, map))
        }
    }
}

/// The LQ weights of the slow subsystem, cost ∫ x_sᵀ diag(q) x_s + r (u^s)² dt (DESIGN.md §7):
/// one type for the learning phase, the re-learning, the model-based LQR reference
/// ([`lqr_gain`]) and the figures. In files and JSON, its two fields sit flat beside the
/// options that hold it (`q = [1.0, 0.1]`, `r = 1.0`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlowWeights {
    /// Q = diag(q1, q2) on x_s = [θ − θ_d, θ̇].
    pub q: [f64; 2],
    /// R on u^s.
    pub r: f64,
}

impl SlowWeights {
    /// The paper's weights (section 4): Q = diag(1, 0.1), R = 1.
    pub const PAPER: Self = Self { q: [1.0, 0.1], r: 1.0 };

    /// Q as a 2 × 2 matrix (for adp).
    pub fn q_matrix(&self) -> faer::Mat<f64> {
        mat_from_row_major(&[self.q[0], 0.0, 0.0, self.q[1]], 2, 2)
    }

    /// R as a 1 × 1 matrix (for adp).
    pub fn r_matrix(&self) -> faer::Mat<f64> {
        mat_from_row_major(&[self.r], 1, 1)
    }
}

impl Default for SlowWeights {
    fn default() -> Self {
        Self::PAPER
    }
}

/// Options of the learning phase (DESIGN.md §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearningOptions {
    /// Initial stabilising gain K_0.
    pub k0: [f64; 2],
    /// The LQ weights (Q, R) the gain is learned for.
    #[serde(flatten)]
    pub weights: SlowWeights,
    /// Exploration e(t) added to τ^s (None: the paper's γ = 0, which is rank-deficient).
    pub exploration: Option<SumOfSines>,
    /// Data length \[s\].
    pub duration_s: f64,
    /// Interval Δt between data rows \[s\].
    pub interval_s: f64,
    /// Fast law during learning.
    pub fast: FastLaw,
    /// RADP options.
    pub radp: RadpOptions,
    /// θ(0) − θ_d at the start of the learning run \[rad\] (the arm starts at rest).
    pub initial_error_rad: f64,
    /// The low-pass filter of measured data (used when a sensor adds noise or an encoder; the
    /// noise-free data are exact integrals and are not filtered). None: raw samples.
    #[serde(default)]
    pub filter: Option<DataFilter>,
}

/// The default data filter: two first-order stages at 10 rad/s. Between the slow band
/// (exploration ≤ 2.2 rad/s, closed loop ≈ 0.7 rad/s, attenuated by ≤ 5 %, which the filter's
/// exactness makes harmless) and the first clamped mode (≥ 12 rad/s at 0.5 kg); measured on the
/// default arm at 0-0.5 kg: with 1e-4 rad θ noise the learned gain moves by 1.3-3.6 % raw and
/// ≤ 0.05 % filtered (5 rad/s: ≤ 0.07 %, 20 rad/s: ≤ 0.03 %); with a 4096-count encoder raw
/// data break Kleinman's iteration and filtered ones move the gain by ≤ 0.31 % (20 rad/s:
/// ≤ 0.6 %).
pub const DEFAULT_DATA_FILTER: DataFilter = DataFilter { cutoff_rad_s: 10.0, order: 2 };

/// The bound on RADP's relative least-squares residual for data of the flexible arm
/// ([`adp::radp::RadpOptions::max_relative_residual`]): the slow model's error on the arm is
/// O(ε) (measured 3.5e-3 on the default arm at 0.1 kg, 1.08e-2 at 0.5 kg, whose gains are
/// within 1.2 % of the LQR gain); learning from the 1 rad step without fast law, where the
/// vibration contaminates the data and the "learned" gain is 262 % off, leaves 2.3e-2, and an
/// exploration of 1e-10 N m (θ's rounding at 1 rad) 6.3e-2. 1.5e-2 lies between.
pub const MAX_DATA_RESIDUAL: f64 = 1.5e-2;

impl Default for LearningOptions {
    fn default() -> Self {
        Self {
            k0: [3.0, 5.0],
            weights: SlowWeights::PAPER,
            exploration: Some(SumOfSines::sines(10, 1.0, 0.2, 2.2)),
            duration_s: 10.0,
            interval_s: 0.05,
            fast: FastLaw::DEFAULT,
            // Rank tolerance 1e-3, not adp's numerical 1e-10: with γ = 0 the arm's vibration alone
            // lifts the smallest scaled pivot of [I_xx, I_xu] to ~3e-6 (measured), which passes a
            // numerical rank test yet carries no slow information (the learned K is then
            // negative). The default exploration gives ~0.25. See DESIGN.md §9 item 4.
            radp: RadpOptions {
                stop: KleinmanOptions { tolerance: 1e-8, max_iterations: 30 },
                rank_tolerance: 1e-3,
                max_relative_residual: crate::scenario::MAX_DATA_RESIDUAL,
            },
            initial_error_rad: 0.0,
            filter: Some(DEFAULT_DATA_FILTER),
        }
    }
}

/// What the learning phase produced.
#[derive(Debug, Clone)]
pub struct LearnResult {
    /// The RADP result (iterates, rank, condition).
    pub radp: RadpResult,
    /// The learned K.
    pub k_learned: [f64; 2],
    /// The model-based LQR gain of the same payload (for comparison only; not used to learn).
    pub k_lqr: [f64; 2],
    /// ‖K − K_lqr‖/‖K_lqr‖.
    pub relative_error: f64,
    /// The data model's own bias: ‖K − K_lqr‖/‖K_lqr‖ of the same learning settings on exact,
    /// noise-free data of the design arm (ideal sensors, actuator and hub, the design's modes),
    /// against that arm's slow LQR gain, from exact integrals. It is the part of that data's gain
    /// error that no exploration amplitude removes (on a light hub the hub angle is far from the
    /// arm's rigid-body coordinate); a sensor's filtered samples, whose filter also attenuates
    /// the vibration, can learn closer than it. Filled by the scenario-file path
    /// ([`crate::spec::learn_scenario`], [`crate::spec::run_scenario`]), which measures it on a
    /// second learning run when the plant is not already that ideal one (else it is
    /// `relative_error`); `None` from [`learn`] and when that second run is refused.
    pub data_model_bias: Option<f64>,
}

/// ‖K − K_ref‖ / ‖K_ref‖ (Euclidean norms of the 1 × 2 gains).
///
/// # Errors
/// [`CompositeError::InvalidParameter`] if an entry is not finite or K_ref = 0 (no relative
/// error is defined).
pub fn relative_gain_error(k: [f64; 2], reference: [f64; 2]) -> Result<f64, CompositeError> {
    crate::metrics::relative_gain_error_of(&k, &reference)
}

/// [`relative_gain_error`] where K_ref is a stabilising gain of the slow double integrator
/// (an LQR or learned gain, never 0: K = 0 does not stabilise it) and both are finite; NaN
/// otherwise (the same definition, [`crate::metrics::relative_gain_error_of`]).
pub(crate) fn gain_error(k: [f64; 2], reference: [f64; 2]) -> f64 {
    crate::metrics::relative_gain_error_of(&k, &reference).unwrap_or(f64::NAN)
}

/// The model-based LQR gain of the slow subsystem (A^s, B^s) of `arm`.
pub fn lqr_gain(arm: &ArmConfig, weights: SlowWeights) -> Result<[f64; 2], CompositeError> {
    let model = ArmModel::new(&ArmParams::new(arm.clone())?)?;
    let dec = Decomposition::new(&model)?;
    let s = dec.slow();
    let (a, b) = (to_faer(&s.A), to_faer(&s.B));
    let sol = adp::care(a.as_ref(), b.as_ref(), weights.q_matrix().as_ref(), weights.r_matrix().as_ref())?;
    Ok([sol.K[(0, 0)], sol.K[(0, 1)]])
}

/// The RADP integrand on the slow state x^s = [θ − θ_d, θ̇] with the total applied torque.
struct SlowIntegrand {
    n_modes: usize,
    setpoint: f64,
}

impl Integrand for SlowIntegrand {
    fn n_integrals(&self) -> usize {
        integrand_len(2, 1)
    }
    fn eval(&self, _t: f64, x: &[f64], u: &[f64], out: &mut [f64]) {
        let xs = ArmState::one_link(x, self.n_modes).map_or([f64::NAN; 2], |st| SlowState::of(&st, self.setpoint, 0.0).to_array());
        write_integrand(&xs, u, out);
    }
}

/// The learning phase: run the full arm under τ = −K_0x^s + e + τ^f with the RADP integrals
/// carried exactly as simulation states, then learn K by RADP from the data alone.
pub fn learn(scenario: &Scenario, options: &LearningOptions) -> Result<LearnResult, CompositeError> {
    if !(options.interval_s > 0.0 && options.duration_s >= options.interval_s) {
        return Err(CompositeError::InvalidParameter {
            name: "interval_s",
            value: options.interval_s,
            expected: "0 < interval_s <= duration_s",
        });
    }
    let (model, dec, map) = scenario.model()?;
    let n = model.n_coords();
    let mut composite =
        CompositeController::new(dec, SlowLaw::Gain(options.k0), options.fast, scenario.setpoint_rad, options.exploration.clone())?;
    let observer = scenario.observer(&model)?;
    let mut projected = Projected::new(&mut composite, map).with_observer(observer);
    let mut ctrl = Actuated::new(&mut projected, scenario.actuator, scenario.sample_time_s);
    let per = (options.interval_s / scenario.sample_time_s).round() as usize;
    let sim = SimOptions {
        sample_time_s: scenario.sample_time_s,
        horizon_s: options.duration_s,
        record_every: per.max(1),
        integrator: scenario.integrator_for(&model),
        ..Default::default()
    };
    let integrand = SlowIntegrand { n_modes: n, setpoint: scenario.setpoint_rad };
    // Learning starts at rest on the setpoint: a step of the setpoint would put a K_0-sized
    // torque step on the arm, whose vibration contaminates θ̇ and thus δ_xx (DESIGN.md §7).
    let mut x0 = vec![0.0; model.n_states()];
    x0[0] = scenario.setpoint_rad + options.initial_error_rad;
    let data = if scenario.sensor().is_active() {
        // With measurement noise the data must be what the controller measured: record the
        // measured slow state and the applied torque at every sample and integrate them by the
        // trapezoidal rule (the sampled-data fallback of adp), through the data filter when one
        // is set (adp::radp::filter: the same ẋ = Ax + Bu, with the noise attenuated).
        let mut noisy = Noisy::new(&mut ctrl, scenario.sensor(), scenario.noise_seed, true);
        let full = SimOptions { record_every: 1, ..sim };
        let run = simulate_arm(&model, &scenario.disturbance, &mut noisy, None, &x0, &full);
        let (times, xs, us) = noisy.take_record(scenario.setpoint_rad);
        if let Some(e) = composite.take_failure() {
            return Err(e);
        }
        run?;
        let boundaries: Vec<usize> = (0..times.len()).step_by(per.max(1)).collect();
        match options.filter {
            Some(f) => RadpData::from_filtered_samples(2, 1, &times, &xs, &us, &boundaries, f)?,
            None => RadpData::from_samples(2, 1, &times, &xs, &us, &boundaries)?,
        }
    } else {
        let traj = simulate_arm(&model, &scenario.disturbance, &mut ctrl, Some(&integrand), &x0, &sim);
        if let Some(e) = composite.take_failure() {
            return Err(e);
        }
        let traj = traj?;
        let xs: Vec<f64> =
            (0..traj.len()).flat_map(|k| SlowState::of(&one_link(traj.state(k)), scenario.setpoint_rad, 0.0).to_array()).collect();
        RadpData::from_integrals(2, 1, &xs, &traj.integrals)?
    };
    let k0 = mat_from_row_major(&options.k0, 1, 2);
    let res = radp(&data, options.weights.q_matrix().as_ref(), options.weights.r_matrix().as_ref(), k0.as_ref(), &options.radp)?;
    let k_learned = [res.K()[(0, 0)], res.K()[(0, 1)]];
    let k_lqr = lqr_gain(&scenario.arm, options.weights)?;
    let relative_error = gain_error(k_learned, k_lqr);
    tracing::info!(payload = scenario.arm.payload_kg, ?k_learned, ?k_lqr, relative_error, "RADP learned");
    Ok(LearnResult { radp: res, k_learned, k_lqr, relative_error, data_model_bias: None })
}

/// How θ is measured: white Gaussian noise of standard deviation `sigma`, then rounding to a
/// multiple of `step` (an encoder; 0: none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sensor {
    pub(crate) sigma: f64,
    pub(crate) step: f64,
}

impl Sensor {
    /// Noise of standard deviation `sigma` \[rad\], then an encoder of `counts` per revolution
    /// (0: continuous).
    pub(crate) fn new(sigma: f64, counts: u64) -> Self {
        Self { sigma, step: if counts == 0 { 0.0 } else { 2.0 * std::f64::consts::PI / counts as f64 } }
    }

    pub(crate) fn is_active(&self) -> bool {
        self.sigma > 0.0 || self.step > 0.0
    }
}

/// Adds seeded white Gaussian noise to the measured θ (Box-Muller on splitmix64) and rounds it
/// to the encoder's resolution, optionally recording the measured slow state and the applied
/// input at every sample.
pub(crate) struct Noisy<'a, C: Controller> {
    pub(crate) inner: &'a mut C,
    sensor: Sensor,
    rng: SplitMix64,
    buf: Vec<f64>,
    record: bool,
    times: Vec<f64>,
    theta: Vec<f64>,
    rate: Vec<f64>,
    inputs: Vec<f64>,
}

impl<'a, C: Controller> Noisy<'a, C> {
    pub(crate) fn new(inner: &'a mut C, sensor: Sensor, seed: u64, record: bool) -> Self {
        Self { inner, sensor, rng: SplitMix64::new(seed), buf: vec![], record, times: vec![], theta: vec![], rate: vec![], inputs: vec![] }
    }
    /// (times, measured x^s row-major, inputs).
    fn take_record(self, setpoint: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let xs = self.theta.iter().zip(&self.rate).flat_map(|(t, r)| [t - setpoint, *r]).collect();
        (self.times, xs, self.inputs)
    }
}

impl<C: Controller> Controller for Noisy<'_, C> {
    fn applied(&mut self, u: &[f64]) {
        self.inner.applied(u);
    }
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        if !self.sensor.is_active() && !self.record {
            return self.inner.control(t, x, u);
        }
        self.buf.clear();
        self.buf.extend_from_slice(x);
        if self.sensor.sigma > 0.0 {
            one_link_mut(&mut self.buf).theta[0] += self.sensor.sigma * self.rng.next_gaussian();
        }
        if self.sensor.step > 0.0 {
            let th = &mut one_link_mut(&mut self.buf).theta[0];
            *th = (*th / self.sensor.step).round() * self.sensor.step;
        }
        let measured = std::mem::take(&mut self.buf);
        self.inner.control(t, &measured, u);
        if self.record {
            self.times.push(t);
            let st = one_link(&measured);
            self.theta.push(st.hub_angle());
            self.rate.push(st.hub_rate());
            self.inputs.push(u[0]);
        }
        self.buf = measured;
    }
}

/// A control-phase run: recorded series and metrics.
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    /// Recorded times \[s\].
    pub times: Vec<f64>,
    /// θ.
    pub theta: Vec<f64>,
    /// q_i per mode.
    pub q: Vec<Vec<f64>>,
    /// Tip deflection w(L).
    pub tip: Vec<f64>,
    /// The vibration w^f(L): the tip deflection less the true arm's quasi-static one under τ^s
    /// (what [`Metrics::vibration_decay_time_s`] reads).
    pub vibration: Vec<f64>,
    /// Total torque τ.
    pub torque: Vec<f64>,
    /// τ^s at the recorded samples (as computed from the measured state).
    pub torque_slow: Vec<f64>,
    /// τ^f at the recorded samples.
    pub torque_fast: Vec<f64>,
    /// The sliding variable s at the recorded samples (see [`crate::Split::s`]).
    pub sliding: Vec<f64>,
    /// Metrics.
    pub metrics: Metrics,
    /// The fast law's boundary-layer width Φ (see `CompositeController::boundary_layer_width`).
    pub boundary_width: Option<f64>,
    /// With an observer: its estimate of the design's modal coordinates q̂_i at the recorded
    /// samples, one series per mode.
    pub estimate: Option<Vec<Vec<f64>>>,
}

/// The control phase: the full arm from rest under `kind`.
pub fn run(scenario: &Scenario, kind: &ControllerKind) -> Result<RunResult, CompositeError> {
    if scenario.record_every == 0 {
        return Err(CompositeError::InvalidParameter { name: "record_every", value: 0.0, expected: "an integer >= 1" });
    }
    let (model, dec, map) = scenario.model()?;
    let n = model.n_coords();
    let ControllerKind::Composite { slow, fast } = *kind;
    let mut composite = CompositeController::new(dec.clone(), slow, fast, scenario.setpoint_rad, None)?;
    let observer = scenario.observer(&model)?;
    let boundary_width = composite.boundary_layer_width();
    let mut projected = Projected::new(&mut composite, map.clone()).with_observer(observer);
    let mut ctrl = Actuated::new(&mut projected, scenario.actuator, scenario.sample_time_s);
    let sim = SimOptions {
        sample_time_s: scenario.sample_time_s,
        horizon_s: scenario.horizon_s,
        record_every: scenario.record_every,
        integrator: scenario.integrator_for(&model),
        ..Default::default()
    };
    // The chattering measures of the full-rate torque, streamed through a wrapper (the torque
    // itself is kept at the recorded samples only).
    let n_samples = sim.n_samples()?;
    let first_hz = model.first_hz()?;
    let mut chattering = smc::chattering::Streaming::new(n_samples, scenario.sample_time_s, first_hz)?;
    let mut calls = 0usize;
    let mut parts = Vec::with_capacity((n_samples / scenario.record_every + 2).min(1 << 16));
    let mut estimates: Vec<Vec<f64>> = vec![];
    let mut noisy = Noisy::new(&mut ctrl, scenario.sensor(), scenario.noise_seed.wrapping_add(1), false);
    let mut wrapped = |t: f64, x: &[f64], u: &mut [f64]| {
        flex_model::sim::Controller::control(&mut noisy, t, x, u);
        // The simulator records the samples 0, r, 2r, … (and the last one): keep their parts.
        if calls.is_multiple_of(scenario.record_every) {
            parts.push(noisy.inner.inner.inner.last_split());
            if let Some(e) = noisy.inner.inner.estimate() {
                estimates.push(e.to_vec());
            }
        }
        calls += 1;
        chattering.push(u[0]);
    };
    let traj = simulate_arm(&model, &scenario.disturbance, &mut wrapped, None, &vec![0.0; model.n_states()], &sim);
    // A controller failure stops the run with a NaN torque: report it, not the divergence.
    if let Some(e) = composite.take_failure() {
        return Err(e);
    }
    let traj = traj?;
    // The last record repeats the final held input, as the trajectory's inputs do.
    let last = composite.last_split();
    parts.resize(traj.len(), last);
    let mut vib = Vec::with_capacity(traj.len());
    let mut tip = Vec::with_capacity(traj.len());
    // The vibration is measured on the true arm: q minus the true quasi-static deflection under
    // the slow torque (not the design model's, which would count a model mismatch as vibration).
    let truth = model.vibration_reference()?;
    let mut slow_ctrl = CompositeController::new(dec, slow, FastLaw::None, scenario.setpoint_rad, None)?;
    let mut seen = vec![0.0; map.as_ref().map_or(0, Projection::design_len)];
    for k in 0..traj.len() {
        let x = traj.state(k);
        tip.push(model.tip_deflection(x)?);
        let (ts, _) = match &map {
            None => slow_ctrl.split(traj.times[k], x)?,
            Some(m) => {
                m.apply(x, &mut seen);
                slow_ctrl.split(traj.times[k], &seen)?
            }
        };
        vib.push(truth.vibration(x, ts)?);
    }
    let theta = traj.state_series(0);
    let metrics = metrics::compute(metrics::Recorded {
        times: &traj.times,
        theta: &theta,
        tip: &tip,
        vibration: &vib,
        chattering,
        setpoint: scenario.setpoint_rad,
    })?;
    Ok(RunResult {
        q: (0..n).map(|i| traj.state_series(1 + i)).collect(),
        torque: traj.input_series(0),
        torque_slow: parts.iter().map(|p| p.slow).collect(),
        torque_fast: parts.iter().map(|p| p.fast).collect(),
        sliding: parts.iter().map(|p| p.s).collect(),
        times: traj.times,
        theta,
        tip,
        vibration: vib,
        metrics,
        boundary_width,
        estimate: (!estimates.is_empty()).then(|| {
            let nd = one_link(&estimates[0]).q.len();
            (0..nd).map(|i| estimates.iter().map(|e| one_link(e).q[i]).collect()).collect()
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::Measured;

    #[test]
    fn the_truth_plant_design_and_integrator_are_the_scenarios() {
        let base = Scenario { sample_time_s: 1e-3, ..Scenario::paper(0.1) };
        // The design's own assumed modes: no projection, the scenario's integrator.
        let (plant, dec, map) = base.model().unwrap();
        assert!(matches!(plant, TruthPlant::Modes(ref m) if m.n_modes() == 2));
        assert!(map.is_none() && dec.n_modes() == 2);
        assert_eq!(base.integrator_for(&plant), base.integrator);
        // A 4-mode truth under a 2-mode design: the design decomposes, the projection maps 4 → 2.
        let more = Scenario { arm: ArmConfig { n_modes: 4, ..base.arm.clone() }, design_arm: Some(base.arm.clone()), ..base.clone() };
        let (plant, dec, map) = more.model().unwrap();
        assert!(matches!(plant, TruthPlant::Modes(ref m) if m.n_modes() == 4));
        assert_eq!(dec.n_modes(), 2);
        assert_eq!(map.map(|p| p.design_len()), Some(6));
        assert_eq!(more.design_model().unwrap().n_modes(), 2);
        // A design arm of the same modes (another payload): its decomposition, no projection.
        let other = Scenario { design_arm: Some(ArmConfig { payload_kg: 0.0, ..base.arm.clone() }), ..base.clone() };
        let (_, dec, map) = other.model().unwrap();
        assert!(map.is_none());
        let own = Decomposition::new(&ArmModel::new(&ArmParams::new(ArmConfig { payload_kg: 0.0, ..base.arm.clone() }).unwrap()).unwrap())
            .unwrap();
        assert_eq!(dec.epsilon(), own.epsilon());
        // The finite-element truth: its stiffest element needs RK4 substeps of ωh ≤ 2.5.
        let fe = Scenario { truth_elements: Some(8), ..base.clone() };
        let (plant, dec, map) = fe.model().unwrap();
        let TruthPlant::Fe(ref f) = plant else { panic!("not the finite-element truth") };
        let needed = f.rk4_substeps(1e-3);
        assert!(needed > 1, "{needed}");
        assert_eq!(fe.integrator_for(&plant), Integrator::Rk4 { substeps: needed });
        let many = Scenario { integrator: Integrator::Rk4 { substeps: needed + 5 }, ..fe.clone() };
        assert_eq!(many.integrator_for(&plant), Integrator::Rk4 { substeps: needed + 5 });
        let dp = Integrator::DormandPrince { rtol: 1e-8, atol: 1e-10 };
        assert_eq!(Scenario { integrator: dp, ..fe.clone() }.integrator_for(&plant), dp);
        assert_eq!(dec.n_modes(), 2);
        assert!(map.is_some());
        // The observer: none for the modal state; a sensor's noise must be a standard deviation.
        assert!(base.observer(&plant).unwrap().is_none());
        let tip = Scenario { measured: Measured::Tip, sensor_noise: 1e-5, ..base.clone() };
        let (plant, _, _) = tip.model().unwrap();
        assert_eq!(tip.observer(&plant).unwrap().map(|o| o.len()), Some(6));
        let e = Scenario { sensor_noise: -1.0, ..tip.clone() }.observer(&plant).unwrap_err().to_string();
        assert!(e.contains("sensor_noise"), "{e}");
        // The sensor model: noise and an encoder of 2π/counts.
        let s = Scenario { measurement_noise_rad: 1e-3, encoder_counts_per_rev: 1000, ..base.clone() }.sensor();
        assert_eq!((s.sigma, s.step), (1e-3, 2.0 * std::f64::consts::PI / 1000.0));
        assert!(s.is_active() && !base.sensor().is_active());
        assert!(Sensor::new(0.0, 10).is_active() && Sensor::new(1e-9, 0).is_active());
    }
}
