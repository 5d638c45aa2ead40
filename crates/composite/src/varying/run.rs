//! Running a scheduled scenario with a re-learning controller, and what the run produced.

use super::{RelearnEvent, RelearnOptions, RelearningController, VaryingScenario};
use crate::controller::{FastLaw, SlowLaw, Split};
use crate::imperfect::{Actuated, simulate_arm};
use crate::projection::Projected;
use crate::scenario::Noisy;
use crate::schedule::in_force;
use crate::{CompositeError, Metrics, metrics};
use flex_model::sim::{Controller, SimOptions};
use flex_model::{ArmModel, ArmParams};
use serde::Serialize;
use sp_decompose::Decomposition;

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
    /// the gain in force; a change is detected above [`ChangeDetection::threshold`](super::ChangeDetection::threshold).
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
///
/// The run in named steps: one simulation segment per payload (the state carried across each
/// switch as the module doc says), the recorded samples collected, then the events annotated
/// with the LQR gain of the payload in force, the gain checks, the per-step metrics and the
/// whole-run metrics.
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
    let mut actuator_state = (std::collections::VecDeque::new(), 0.0);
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
    let mut rec = Recorder::new(model.n_modes());
    // The chattering measures of the full-rate torque, streamed over every segment.
    let sims: Vec<SimOptions> = bounds
        .windows(2)
        .map(|w| SimOptions {
            sample_time_s: scenario.sample_time_s,
            horizon_s: w[1] - w[0],
            start_time_s: w[0],
            record_every: scenario.record_every,
            integrator: scenario.integrator,
            ..Default::default()
        })
        .collect();
    let mut n_samples = 0usize;
    for sim in &sims {
        n_samples = n_samples.saturating_add(sim.n_samples()?);
    }
    let mut chattering = smc::chattering::Streaming::new(n_samples, scenario.sample_time_s, first_hz)?;
    let mut lqr_at = vec![];
    let mut noise_seed = scenario.noise_seed.wrapping_add(1);
    for (seg, (w, sim)) in bounds.windows(2).zip(&sims).enumerate() {
        let arm = scenario.arm_at(w[0]);
        if seg > 0 {
            let new = ArmModel::new(&ArmParams::new(arm.clone())?)?;
            x = carry_across_switch(&model, &new, &x)?;
            model = new;
            // The design model keeps its t = 0 payload; the truth's modes moved with the payload.
            if let Some(d) = scenario.design_arm.as_ref().filter(|d| d.n_modes != model.n_modes()) {
                let dm = ArmModel::new(&ArmParams::new(d.clone())?)?;
                ctrl.set_map(Some(crate::projection::Projection::new(&dm, &model)?));
            }
        }
        lqr_at.push((w[0], crate::lqr_gain(&arm, options.weights)?));
        let mut parts = vec![];
        let mut calls = 0usize;
        let mut act = Actuated::new(&mut ctrl, scenario.actuator, scenario.sample_time_s);
        act.set_state(std::mem::take(&mut actuator_state));
        let mut noisy = Noisy::new(&mut act, scenario.sensor(), noise_seed, false);
        let chattering = &mut chattering;
        let mut wrapped = |t: f64, x: &[f64], u: &mut [f64]| {
            noisy.control(t, x, u);
            if calls.is_multiple_of(scenario.record_every) {
                parts.push(noisy.inner.inner.inner.last_split());
            }
            calls += 1;
            chattering.push(u[0]);
        };
        let traj = simulate_arm(&model, &scenario.disturbance, &mut wrapped, None, &x, sim);
        actuator_state = act.take_state();
        // A controller failure stops the run with a NaN torque: report it, not the divergence.
        if let Some(e) = ctrl.inner.take_failure() {
            return Err(e);
        }
        let traj = traj?;
        noise_seed = noise_seed.wrapping_add(1);
        // The last record repeats the final held input, as the trajectory's inputs do.
        parts.resize(traj.len(), ctrl.inner.last_split());
        // A segment's first sample is the previous segment's last one.
        rec.segment(&model, &traj, &parts, arm.payload_kg, usize::from(seg > 0))?;
        x = traj.final_state().to_vec();
    }
    finish(scenario, ctrl.inner, rec, &lqr_at, k0, chattering)
}

/// The result of a [`run_schedule`] from its recorded samples: the events annotated with the
/// LQR gain of the payload in force, the gain checks, the per-step and whole-run metrics.
fn finish(
    scenario: &VaryingScenario,
    relearning: &RelearningController,
    rec: Recorder,
    lqr_at: &[(f64, [f64; 2])],
    k0: [f64; 2],
    chattering: smc::chattering::Streaming,
) -> Result<VaryingResult, CompositeError> {
    let lqr_of = |t: f64| in_force(lqr_at, |e| e.0, t).map_or(lqr_at[0].1, |e| e.1);
    let mut events = relearning.events().to_vec();
    for e in &mut events {
        e.k_lqr_current = lqr_of(e.time_s);
        e.error_before = crate::scenario::gain_error(e.k_before, e.k_lqr_current);
        e.error_learned = e.k_learned.map_or(f64::NAN, |k| crate::scenario::gain_error(k, e.k_lqr_current));
    }
    let history = relearning.gain_history().to_vec();
    let gain_at = |t: f64| in_force(&history, |e| e.time_s, t).map_or(k0, |e| e.k);
    // Just before each switch (and the end): the gain that was controlling that payload.
    let check = |tc: f64| {
        let k = gain_at(tc - 1e-9);
        GainCheck { time_s: tc, k, gain_error: crate::scenario::gain_error(k, lqr_of(tc - 1e-9)) }
    };
    let gain_checks = scenario.switches.iter().map(|s| s.time_s).chain(std::iter::once(scenario.horizon_s)).map(check).collect();
    let steps = step_metrics(scenario, &rec);
    let metrics = metrics::compute(metrics::Recorded {
        times: &rec.times,
        theta: &rec.theta,
        tip: &rec.tip,
        vibration: &rec.vibration,
        chattering,
        setpoint: scenario.setpoints.last().map_or(0.0, |s| s.1),
    })?;
    let final_gain = gain_at(scenario.horizon_s);
    let final_gain_error = crate::scenario::gain_error(final_gain, lqr_of(scenario.horizon_s));
    Ok(VaryingResult {
        setpoint: rec.times.iter().map(|&t| scenario.setpoint_at(t)).collect(),
        gain: rec.times.iter().map(|&t| gain_at(t)).collect(),
        times: rec.times,
        theta: rec.theta,
        q: rec.q,
        tip: rec.tip,
        torque: rec.torque,
        torque_slow: rec.torque_slow,
        torque_fast: rec.torque_fast,
        sliding: rec.sliding,
        payload: rec.payload,
        metrics,
        gain_history: history,
        events,
        detections: relearning.detections().to_vec(),
        detection_statistic: relearning.detection_statistic().to_vec(),
        steps,
        final_gain,
        final_gain_error,
        gain_checks,
    })
}

/// The state of `old` carried to the arm `new` at a payload switch: θ and θ̇ unchanged, the
/// deflection and its rate as physical fields projected onto the new modes (the module doc).
fn carry_across_switch(old: &ArmModel, new: &ArmModel, x: &[f64]) -> Result<Vec<f64>, CompositeError> {
    let n = old.n_modes();
    let from = flex_model::ArmState::one_link(x, n)?;
    let (q, q_dot) = (new.project_deflection(old, from.q)?, new.project_deflection(old, from.q_dot)?);
    let mut y = vec![0.0; new.n_states()];
    let to = flex_model::ArmStateMut::one_link(&mut y, new.n_modes())?;
    to.theta[0] = from.hub_angle();
    to.theta_dot[0] = from.hub_rate();
    to.q.copy_from_slice(&q);
    to.q_dot.copy_from_slice(&q_dot);
    Ok(y)
}

/// The recorded series of a run, one entry per recorded sample (τ also at every sample).
struct Recorder {
    times: Vec<f64>,
    theta: Vec<f64>,
    q: Vec<Vec<f64>>,
    tip: Vec<f64>,
    torque: Vec<f64>,
    torque_slow: Vec<f64>,
    torque_fast: Vec<f64>,
    sliding: Vec<f64>,
    payload: Vec<f64>,
    /// w^f(L): the tip deflection minus the true quasi-static one under the applied τ^s.
    vibration: Vec<f64>,
}

impl Recorder {
    fn new(n_modes: usize) -> Self {
        Self {
            times: vec![],
            theta: vec![],
            q: vec![vec![]; n_modes],
            tip: vec![],
            torque: vec![],
            torque_slow: vec![],
            torque_fast: vec![],
            sliding: vec![],
            payload: vec![],
            vibration: vec![],
        }
    }

    /// Appends the samples `skip..` of one segment, simulated on `model`, with the controller's
    /// parts at each of them.
    fn segment(
        &mut self,
        model: &ArmModel,
        traj: &flex_model::sim::Trajectory,
        parts: &[Split],
        payload_kg: f64,
        skip: usize,
    ) -> Result<(), CompositeError> {
        let n = model.n_modes();
        let truth = Decomposition::new(model)?;
        let phi_tip = &model.integrals().phi_tip;
        for k in skip..traj.len() {
            let xk = traj.state(k);
            let st = flex_model::ArmState::one_link(xk, n)?;
            self.times.push(traj.times[k]);
            self.theta.push(st.hub_angle());
            for (qi, v) in self.q.iter_mut().zip(st.q) {
                qi.push(*v);
            }
            self.tip.push(model.tip_deflection(xk)?);
            self.torque.push(traj.input(k)[0]);
            self.torque_slow.push(parts[k].slow);
            self.torque_fast.push(parts[k].fast);
            self.sliding.push(parts[k].s);
            self.payload.push(payload_kg);
            let zs = truth.quasi_steady_z(parts[k].slow, st.hub_rate())?;
            self.vibration.push((0..n).map(|i| phi_tip[i] * (st.q[i] - truth.epsilon() * zs[i])).sum::<f64>());
        }
        Ok(())
    }
}

/// The tracking of every non-zero setpoint step, each measured on its own samples (from the
/// step to the next one) by [`step_of`].
fn step_metrics(scenario: &VaryingScenario, rec: &Recorder) -> Vec<StepMetrics> {
    let mut steps = vec![];
    let mut prev_sp = 0.0;
    for (i, &(ts, sp)) in scenario.setpoints.iter().enumerate() {
        let end = scenario.setpoints.get(i + 1).map_or(scenario.horizon_s, |s| s.0);
        let step = sp - prev_sp;
        prev_sp = sp;
        if step == 0.0 {
            continue;
        }
        steps.push(step_of(&rec.times, &rec.theta, &rec.vibration, (ts, end), sp, step, scenario.arm_at(ts).payload_kg));
    }
    steps
}

/// One setpoint step of size `step` to `sp` over `span` = (its time, the next step's or the
/// horizon), measured on the recorded samples inside it: settling and overshoot by
/// [`metrics::step_response`]; the vibration's decay from the step to the first sample after
/// the last one at ≥ 1 % of the step's peak (0 if never above, NaN if still above at the last
/// sample before the next step). The one rule for a schedule's steps and a single-step run.
pub(crate) fn step_of(
    times: &[f64],
    theta: &[f64],
    vibration: &[f64],
    span: (f64, f64),
    sp: f64,
    step: f64,
    payload_kg: f64,
) -> StepMetrics {
    let (ts, end) = span;
    // The samples of this step: from ts to the next step (times increase).
    let (a, b) = (times.partition_point(|&t| t < ts), times.partition_point(|&t| t < end));
    let (settling, overshoot) = metrics::step_response(&times[a..b], &theta[a..b], ts, sp, step);
    let window = &vibration[a..b];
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
    StepMetrics { time_s: ts, payload_kg, settling_time_s: settling, overshoot_percent: overshoot, vibration_decay_time_s: decay }
}
