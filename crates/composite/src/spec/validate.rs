//! What a value of a scenario may be: [`SpecError`] and the validators, one per table, in the
//! file's order.

use super::{
    ControllerKindSpec, ControllerSpec, LearningSpec, MeasuredKind, PayloadEntry, RelearningSpec, ScenarioSpec, SensorsSpec, SetpointEntry,
    SimulationSpec, TruthModel, TruthSpec,
};
use crate::CompositeError;
use flex_model::{ArmParams, ModelError};
use serde::Deserialize;

pub use crate::error::SpecError;

/// A pair of numbers: exactly two, never silently cut (serde's fixed-size arrays ignore extra
/// elements of a longer sequence).
pub(crate) fn pair<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let v: Vec<f64> = Vec::deserialize(d)?;
    match v.as_slice() {
        [a, b] => Ok([*a, *b]),
        _ => Err(serde::de::Error::invalid_length(v.len(), &"an array of 2 numbers")),
    }
}

/// [`pair`] of an optional key (`#[serde(default)]` gives `None` when it is omitted).
pub(crate) fn opt_pair<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
    pair(d).map(Some)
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

/// A library check's error as a scenario error under `table`: a parameter error names its key,
/// any other error (every variant, none let through) is reported at the table with its message.
pub(crate) fn located_error(table: &str, e: CompositeError) -> SpecError {
    match e {
        CompositeError::InvalidParameter { name, value, expected }
        | CompositeError::Model(ModelError::InvalidParameter { name, value, expected }) => {
            SpecError::new(format!("{table}.{name}"), fmt_value(value), expected)
        }
        CompositeError::Spec(e) => e,
        other => SpecError::new(table, other.to_string(), "values the library accepts"),
    }
}

pub(crate) fn positive(path: &str, v: f64) -> Result<(), SpecError> {
    check(path, v, v.is_finite() && v > 0.0, "a finite value > 0")
}

pub(crate) fn non_negative(path: &str, v: f64) -> Result<(), SpecError> {
    check(path, v, v.is_finite() && v >= 0.0, "a finite value >= 0")
}

/// The shortest controller period a scenario may have \[s\] (DESIGN.md §16).
pub const MIN_SAMPLE_TIME_S: f64 = 1e-4;
/// The longest controller period a scenario may have \[s\] (DESIGN.md §16).
pub const MAX_SAMPLE_TIME_S: f64 = 2e-2;

impl SimulationSpec {
    /// Checks the sampling and integration keys (`simulation.*`).
    pub(crate) fn validate(&self) -> Result<(), SpecError> {
        let sim = self;
        positive("simulation.horizon_s", sim.horizon_s)?;
        positive("simulation.sample_time_s", sim.sample_time_s)?;
        // The controller's period (DESIGN.md §16): a drive's loop runs at 50 Hz to 10 kHz; below
        // 1e-4 s a run of a few seconds is tens of millions of samples, above 2e-2 s the ZOH
        // design is no longer near the continuous one.
        check(
            "simulation.sample_time_s",
            sim.sample_time_s,
            (MIN_SAMPLE_TIME_S..=MAX_SAMPLE_TIME_S).contains(&sim.sample_time_s),
            &format!("a controller period from {MIN_SAMPLE_TIME_S:e} to {MAX_SAMPLE_TIME_S:e} s"),
        )?;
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
        if sim.substeps == Some(0) {
            return Err(SpecError::new("simulation.substeps", "0", "an integer >= 1"));
        }
        positive("simulation.rtol", sim.rtol)?;
        positive("simulation.atol", sim.atol)?;
        Ok(())
    }

    /// With RK4 and `substeps` given: refused if the plant's stiffest mode (`stiffest`, rad/s;
    /// `None`: none to check, asked only then) is beyond RK4's stability limit at that step (the
    /// run would diverge); the error says how many are needed and that omitting the key chooses
    /// them.
    pub(crate) fn check_substeps(&self, stiffest: impl FnOnce() -> Option<f64>) -> Result<(), SpecError> {
        let (Some(s), super::IntegratorKind::Rk4) = (self.substeps, self.integrator) else { return Ok(()) };
        let Some(omega_rad_s) = stiffest() else { return Ok(()) };
        let wh = omega_rad_s * self.sample_time_s / s as f64;
        if wh > flex_model::sim::RK4_STABILITY_LIMIT {
            let needed = flex_model::sim::rk4_substeps_for(omega_rad_s, self.sample_time_s, super::AUTO_SUBSTEPS_OMEGA_H);
            return Err(SpecError::new(
                "simulation.substeps",
                s.to_string(),
                format!(
                    "at least {needed}: the stiffest mode ({omega_rad_s:.4e} rad/s) takes ωh = {wh:.3} per RK4 step at \
                     sample_time_s = {}, beyond RK4's stability limit 2√2 (omit substeps to have them chosen, or use \
                     integrator = \"dopri5\")",
                    self.sample_time_s
                ),
            ));
        }
        Ok(())
    }

    /// The integrator of the runs: RK4 with `substeps`, or, when omitted, the count that keeps
    /// the plant's stiffest mode (`stiffest`, asked only then; `None`: one step) at
    /// ωh ≤ [`super::AUTO_SUBSTEPS_OMEGA_H`]; or Dormand-Prince with `rtol`, `atol`.
    pub(crate) fn integrator(&self, stiffest: impl FnOnce() -> Option<f64>) -> flex_model::sim::Integrator {
        use flex_model::sim::{Integrator, rk4_substeps_for};
        match self.integrator {
            super::IntegratorKind::Rk4 => Integrator::Rk4 {
                substeps: self
                    .substeps
                    .unwrap_or_else(|| stiffest().map_or(1, |w| rk4_substeps_for(w, self.sample_time_s, super::AUTO_SUBSTEPS_OMEGA_H))),
            },
            super::IntegratorKind::Dopri5 => Integrator::DormandPrince { rtol: self.rtol, atol: self.atol },
        }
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
        check(&p, s.time_s, sim.on_grid(s.time_s), "a whole number of sample times (simulation.sample_time_s)")?;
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
        if let Some(b) = f.bandwidth_hz {
            positive("controller.fast.bandwidth_hz", b)?;
        }
        positive("controller.fast.boundary_width", f.boundary_width)?;
        positive("controller.fast.lq_r", f.lq_r)?;
        positive("controller.fast.k1", f.k1)?;
        positive("controller.fast.k2", f.k2)?;
        Ok(())
    }
}

impl LearningSpec {
    /// `[learning]` for the controller `kind` (the sample-time bounds only when it learns).
    /// `spec` gives the values in force of the omitted keys that are derived from the arm.
    fn validate(&self, spec: &ScenarioSpec) -> Result<(), SpecError> {
        let (kind, sim) = (spec.controller.kind, &spec.simulation);
        let l = self;
        let (k0, interval_s, duration_s) = (spec.k0(), spec.learning_interval_s(), spec.learning_duration_s());
        for (i, k) in k0.iter().enumerate() {
            check(
                &format!("learning.k0[{i}]"),
                *k,
                k.is_finite() && *k > 0.0,
                "a finite gain > 0 (K_0 must stabilise the slow double integrator)",
            )?;
        }
        positive("learning.interval_s", interval_s)?;
        if kind.learns() {
            check(
                "learning.interval_s",
                interval_s,
                interval_s >= sim.sample_time_s,
                "at least one sample time (simulation.sample_time_s)",
            )?;
            check("learning.interval_s", interval_s, sim.on_grid(interval_s), "a whole number of sample times (simulation.sample_time_s)")?;
            check(
                "learning.duration_s",
                duration_s,
                !(duration_s / sim.sample_time_s > 1e9),
                "at most 1e9 sample times (duration_s / simulation.sample_time_s)",
            )?;
        }
        positive("learning.duration_s", duration_s)?;
        check(
            "learning.duration_s",
            duration_s,
            duration_s >= 5.0 * interval_s,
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
        spec.learning_exploration().validate("learning.exploration")?;
        l.filter.validate("learning", spec.derived().filter_cutoff_rad_s)?;
        Ok(())
    }
}

impl RelearningSpec {
    /// `[relearning]` for the controller `kind`.
    fn validate(&self, kind: ControllerKindSpec, sim: &SimulationSpec, derived_settings: &super::DerivedSettings) -> Result<(), SpecError> {
        let derived = &derived_settings.relearning_exploration();
        let relearning_cutoff_rad_s = derived_settings.relearning_filter_cutoff_rad_s;
        let r = self;
        positive("relearning.interval_s", r.interval_s)?;
        if r.enabled {
            check(
                "relearning.interval_s",
                r.interval_s,
                r.interval_s >= sim.sample_time_s,
                "at least one sample time (simulation.sample_time_s)",
            )?;
            check(
                "relearning.interval_s",
                r.interval_s,
                sim.on_grid(r.interval_s),
                "a whole number of sample times (simulation.sample_time_s)",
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
        check("relearning.max_relative_residual", r.max_relative_residual, r.max_relative_residual > 0.0, "a bound > 0 (inf: no check)")?;
        r.exploration.in_force(derived).validate("relearning.exploration")?;
        r.filter.validate("relearning", relearning_cutoff_rad_s)?;
        r.detection.in_force(derived_settings).validate().map_err(|e| located_error("relearning", e))?;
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
        ArmParams::new(self.arm.clone()).map_err(|e| located_error("arm", CompositeError::Model(e)))?;
        let sim = &self.simulation;
        sim.validate()?;
        validate_setpoints(&self.setpoint, sim)?;
        validate_payloads(&self.payload, sim)?;
        self.controller.validate()?;
        self.learning.validate(self)?;
        let d = self.derived();
        self.relearning.validate(self.controller.kind, sim, &d)?;
        self.sensors.validate(self.has_schedule())?;
        for (table, r) in [("actuator", self.actuator.validate()), ("disturbance", self.disturbance.validate())] {
            r.map_err(|e| located_error(table, e))?;
        }
        self.truth.validate(self.has_schedule())?;
        sim.check_substeps(|| self.stiffest_omega_rad_s())
    }
}
