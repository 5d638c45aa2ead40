//! Running a scenario: the learning phase, the control run (single step or scheduled), the
//! modal report.

use super::{DEFAULT_ELEMENTS, ScenarioSpec, TruthModel};
use crate::controller::{ControllerKind, SlowLaw};
use crate::varying::{RelearnEvent, run_schedule};
use crate::{CompositeError, LearnResult, Metrics, lqr_gain, run};
use flex_model::{ArmModel, ArmParams};
use serde::Serialize;

/// The learning phase of a scenario (checked first, its memory estimate within
/// [`crate::budget::DEFAULT_MAX_MEMORY_BYTES`]).
pub fn learn_scenario(spec: &ScenarioSpec) -> Result<LearnResult, CompositeError> {
    learn_scenario_with_limit(spec, crate::budget::DEFAULT_MAX_MEMORY_BYTES)
}

/// [`learn_scenario`] with a memory limit of `max_memory_bytes`.
pub fn learn_scenario_with_limit(spec: &ScenarioSpec, max_memory_bytes: u64) -> Result<LearnResult, CompositeError> {
    spec.check()?;
    spec.learning_resources().check(max_memory_bytes)?;
    spec.learn_advised(&spec.scenario())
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
    /// The data model's own bias ([`LearnResult::data_model_bias`]; for the kinds that learn).
    pub data_model_bias: Option<f64>,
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
    /// What the run did not reach within its horizon ([`crate::goal_warnings`]); empty when it
    /// settled and its vibration decayed.
    pub warnings: Vec<String>,
    /// An unstable or limit-cycling closed loop ([`crate::closed_loop_failure`]), else
    /// `None`. `flexarm run` exits 1 on it unless `simulation.keep_going` is set.
    pub closed_loop_failure: Option<String>,
}

/// Runs a scenario: the learning phase if the controller learns, then the control run (the
/// schedule engine [`run_schedule`] when there are schedules or re-learning, [`run`] otherwise).
///
/// A scenario whose memory estimate ([`ScenarioSpec::resources`]) is above
/// [`crate::budget::DEFAULT_MAX_MEMORY_BYTES`] is refused before it starts
/// ([`CompositeError::ResourceLimit`]); [`run_scenario_with_limit`] takes another limit.
pub fn run_scenario(spec: &ScenarioSpec) -> Result<ScenarioRun, CompositeError> {
    run_scenario_with_limit(spec, crate::budget::DEFAULT_MAX_MEMORY_BYTES)
}

/// [`run_scenario`] with a memory limit of `max_memory_bytes`.
pub fn run_scenario_with_limit(spec: &ScenarioSpec, max_memory_bytes: u64) -> Result<ScenarioRun, CompositeError> {
    spec.check()?;
    spec.resources().check(max_memory_bytes)?;
    let scenario = spec.scenario();
    let k_lqr = lqr_gain(&scenario.arm, spec.controller.weights())?;
    let learned = if spec.controller.kind.learns() { Some(spec.learn_advised(&scenario)?) } else { None };
    let k_learned = learned.as_ref().map(|l| l.k_learned);
    let kind = spec.controller_kind(k_learned, k_lqr)?;
    let ControllerKind::Composite { slow, fast } = kind;
    let gain_of = |s: SlowLaw| match s {
        SlowLaw::Gain(k) => Some(k),
        SlowLaw::Fuzzy(_) => None,
    };
    let (mut detections, mut detection_statistic) = (vec![], vec![]);
    let (metrics, steps, relearn_events, trajectory) = if spec.has_schedule() {
        let r = run_schedule(&spec.varying(), slow, fast, &spec.relearn_options()).map_err(|e| spec.advised(e))?;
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
        let r = run(&scenario, &kind).map_err(|e| spec.advised(e))?;
        let len = r.times.len();
        // The single step from rest at θ = 0, by the rule of a schedule's steps.
        let steps = if scenario.setpoint_rad == 0.0 {
            vec![]
        } else {
            vec![crate::varying::step_of(
                &r.times,
                &r.theta,
                &r.vibration,
                (0.0, scenario.horizon_s),
                scenario.setpoint_rad,
                scenario.setpoint_rad,
                scenario.arm.payload_kg,
            )]
        };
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
        (r.metrics, steps, vec![], t)
    };
    Ok(ScenarioRun {
        k_learned,
        k_lqr,
        gain_error: k_learned.map(|k| crate::scenario::gain_error(k, k_lqr)),
        data_model_bias: learned.as_ref().and_then(|l| l.data_model_bias),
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
        warnings: {
            // One-link decay time: the last sample at or above 1 % of the peak (absolute time).
            let end = trajectory.times.last().copied().unwrap_or(0.0);
            let mut w =
                crate::goal_warnings("", metrics.settling_time_s, metrics.overshoot_percent, metrics.vibration_decay_time_s < end, end);
            w.extend(spec.data_model_bias_warning(learned.as_ref().and_then(|l| l.data_model_bias)));
            w
        },
        closed_loop_failure: if metrics.settling_time_s.is_nan() { spec.closed_loop_verdict(&trajectory) } else { None },
        trajectory,
    })
}

impl ScenarioSpec {
    /// The closed-loop verdict of a run that did not settle ([`crate::closed_loop_failure`]),
    /// judged only 10 LQR time constants 1/ω_s after the last change (15 s on the default arm,
    /// which settles in about 9 s), ω_s of the arm with its heaviest payload of the run (a
    /// payload slows the loop).
    fn closed_loop_verdict(&self, t: &ScenarioTrajectory) -> Option<String> {
        let last_step = self.setpoint.last().map_or(0.0, |s| s.theta_rad)
            - if self.setpoint.len() > 1 { self.setpoint[self.setpoint.len() - 2].theta_rad } else { 0.0 };
        let d = self.derived();
        let (l, arm) = (self.arm.length_m, &self.arm);
        let tip = self
            .payload
            .iter()
            .map(|p| p.payload_kg * l * l + p.payload_inertia_kg_m2)
            .fold(arm.payload_kg * l * l + arm.payload_inertia_kg_m2, f64::max);
        let omega_s = d.slow_omega_rad_s * (d.rigid_inertia_kg_m2 / (d.rigid_inertia_kg_m2 + tip)).sqrt();
        let min_segment_s = 10.0 / omega_s;
        crate::closed_loop_failure(&t.times, &t.theta, &t.theta_d, &t.payload_kg, last_step, min_segment_s)
    }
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
    /// Per free frequency of the design, (f' − f)/f where f' is the same frequency of the model
    /// with two more modes per flexible link (at most [`flex_model::MAX_MODES`]; empty when every
    /// link already has that many): how far the assumed modes are from converged. The assumed
    /// modes bound the exact frequencies from above, so the change is ≤ 0.
    pub free_frequencies_change: Vec<f64>,
    /// A warning per free frequency of the design that moves by more than
    /// [`FREQUENCY_CHANGE_WARNING`] with two more modes (the design's model is not converged
    /// there: raise `n_modes`).
    pub warnings: Vec<String>,
}

/// The relative change of a free frequency with two more modes above which `flexarm modes`
/// warns (1 %).
pub const FREQUENCY_CHANGE_WARNING: f64 = 0.01;

/// `free_frequencies_change` and its warnings: `coarse` the design's free frequencies, `fine`
/// those with two more modes (empty: none to compare with); `key` the setting to raise.
pub(crate) fn frequency_change(coarse: &[f64], fine: &[f64], key: &str) -> (Vec<f64>, Vec<String>) {
    if fine.is_empty() {
        return (vec![], vec![]);
    }
    let change: Vec<f64> = coarse.iter().zip(fine).map(|(c, f)| (f - c) / c).collect();
    let warnings = change
        .iter()
        .zip(coarse)
        .enumerate()
        .filter(|(_, (d, _))| d.abs() > FREQUENCY_CHANGE_WARNING)
        .map(|(i, (d, f))| {
            format!(
                "free frequency {} ({f:.4} Hz) moves by {:.2} % with two more modes: the model is not converged there; raise {key}",
                i + 1,
                100.0 * d
            )
        })
        .collect();
    (change, warnings)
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
    let free = free_frequencies_hz(&model)?;
    let more = (spec.arm.n_modes + 2).min(flex_model::MAX_MODES);
    let fine = if more > spec.arm.n_modes {
        free_frequencies_hz(&ArmModel::new(&ArmParams::new(flex_model::ArmConfig { n_modes: more, ..spec.arm.clone() })?)?)?
    } else {
        vec![]
    };
    let (free_frequencies_change, warnings) = frequency_change(&free, &fine, "arm.n_modes");
    Ok(ModesReport { links: vec![link], free_frequencies_hz: free, truth_free_frequencies_hz: truth, free_frequencies_change, warnings })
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
    Ok(flex_model::modes::frequencies_hz_of_squared(&w2)?)
}

impl ScenarioSpec {
    /// What this run will cost ([`crate::budget::Resources::of_run`]; the state of the larger of the design
    /// and truth models).
    pub fn resources(&self) -> crate::budget::Resources {
        let learning = if self.controller.kind.learns() { self.learning_duration_s() } else { 0.0 };
        let sim = &self.simulation;
        crate::budget::Resources::of_run(
            sim.horizon_s,
            learning,
            sim.sample_time_s,
            sim.record_every,
            self.budget_states(),
            Some(self.budget_first_hz()),
        )
    }

    /// What the learning phase alone (`flexarm learn`) will cost.
    pub fn learning_resources(&self) -> crate::budget::Resources {
        let sim = &self.simulation;
        crate::budget::Resources::of_run(0.0, self.learning_duration_s(), sim.sample_time_s, sim.record_every, self.budget_states(), None)
    }

    fn budget_states(&self) -> usize {
        2 + 2 * self.arm.n_modes.max(self.truth.n_modes.unwrap_or(0)).max(self.truth.elements.unwrap_or(0) * 2)
    }

    /// The truth arm's first free frequency by assumed modes, NaN (the worst case) if the arm
    /// does not build (the run then fails before it allocates).
    fn budget_first_hz(&self) -> f64 {
        flex_model::ArmParams::new(self.truth_arm())
            .ok()
            .and_then(|p| flex_model::ArmModel::new(&p).ok())
            .map_or(f64::NAN, |m| m.omegas_rad_s()[0] / (2.0 * std::f64::consts::PI))
    }
}
