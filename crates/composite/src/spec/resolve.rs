//! A checked scenario as the library's types: the single-step [`Scenario`], the learning and
//! re-learning options, the fast law and the schedules.

use super::{ControllerKindSpec, DEFAULT_ELEMENTS, FastLawKind, MeasuredKind, ScenarioSpec, SwitchingKind, TruthModel};
use crate::controller::{ControllerKind, FastLaw, SlowLaw};
use crate::varying::{PayloadSwitch, RelearnOptions, VaryingScenario};
use crate::{CompositeError, FuzzyPd, LearningOptions, Scenario, learn};
use adp::KleinmanOptions;
use adp::radp::{RadpOptions, SumOfSines};
use flex_model::ArmConfig;
use flex_model::sim::Integrator;
use smc::Switching;

impl ScenarioSpec {
    /// The true plant's arm at t = 0: `[arm]` with the truth's number of modes.
    pub fn truth_arm(&self) -> ArmConfig {
        ArmConfig { n_modes: self.truth.n_modes.unwrap_or(self.arm.n_modes), ..self.arm.clone() }
    }

    fn design_arm(&self) -> Option<ArmConfig> {
        (self.truth_arm() != self.arm).then(|| self.arm.clone())
    }

    /// The stiffest clamped-mass mode of the assumed-modes truth plant \[rad/s\]; `None` for the
    /// finite-element truth (which sets its own substeps, `Scenario::integrator_for`) or an arm
    /// that does not build.
    pub(crate) fn stiffest_omega_rad_s(&self) -> Option<f64> {
        if self.truth.model == TruthModel::FiniteElement {
            return None;
        }
        let model = flex_model::ArmModel::new(&flex_model::ArmParams::new(self.truth_arm()).ok()?).ok()?;
        model.omegas_rad_s().into_iter().reduce(f64::max)
    }

    /// The RK4 steps per sample the runs use (`simulation.substeps`, or chosen from the stiffest
    /// mode when omitted); `None` with `dopri5`.
    pub fn substeps_in_force(&self) -> Option<usize> {
        self.integrator().rk4_substeps()
    }

    fn integrator(&self) -> Integrator {
        self.simulation.integrator(|| self.stiffest_omega_rad_s())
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
            k0: self.k0(),
            weights: self.controller.weights(),
            exploration: self.learning_exploration().signal(),
            duration_s: self.learning_duration_s(),
            interval_s: self.learning_interval_s(),
            fast: self.fast_law(),
            radp: RadpOptions {
                stop: KleinmanOptions { tolerance: l.tolerance, max_iterations: l.max_iterations },
                rank_tolerance: l.rank_tolerance,
                max_relative_residual: l.max_relative_residual,
            },
            initial_error_rad: l.initial_error_rad,
            filter: l.filter.filter(self.derived().filter_cutoff_rad_s),
        }
    }

    /// The re-learning options (with the persistent exploration only when enabled).
    pub fn relearn_options(&self) -> RelearnOptions {
        let r = &self.relearning;
        let d = RelearnOptions::default();
        let rows = |s: f64| (s / r.interval_s).round().max(1.0) as usize;
        let exploration = match (r.enabled, self.relearning_exploration().signal()) {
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
            radp: RadpOptions { rank_tolerance: r.rank_tolerance, max_relative_residual: r.max_relative_residual, ..d.radp },
            guard_after_setpoint_s: r.guard_after_setpoint_s,
            max_relative_change: r.max_relative_change,
            detection: r.detection.in_force(&self.derived()),
            filter: r.filter.filter(self.derived().relearning_filter_cutoff_rad_s),
            slow_coordinate: r.slow_coordinate,
        }
    }

    /// The fast law of `[controller.fast]` (what the composite kinds use).
    pub fn fast_law(&self) -> FastLaw {
        let f = &self.controller.fast;
        let bandwidth_hz = self.fast_bandwidth_hz();
        match f.law {
            FastLawKind::Reaching => match f.switching {
                SwitchingKind::Sat => FastLaw::Reaching { bandwidth_hz },
                SwitchingKind::Tanh => FastLaw::ReachingTanh { bandwidth_hz },
                SwitchingKind::Sgn => FastLaw::ReachingSign,
            },
            FastLawKind::LqSurface => FastLaw::LqSurface { bandwidth_hz },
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
    ///
    /// # Errors
    /// `InvalidParameter { name: "k_learned" }` when the kind learns and no learned gain is given
    /// (it never stands in for the LQR gain).
    pub fn controller_kind(&self, k_learned: Option<[f64; 2]>, k_lqr: [f64; 2]) -> Result<ControllerKind, CompositeError> {
        let learned = match (self.controller.kind.learns(), k_learned) {
            (true, None) => {
                return Err(CompositeError::InvalidParameter {
                    name: "k_learned",
                    value: f64::NAN,
                    expected: "the learned slow gain for a controller kind that learns (composite, slow-only, literal)",
                });
            }
            (_, k) => k.unwrap_or([f64::NAN; 2]),
        };
        let fast = self.fast_law();
        let (slow, fast) = match self.controller.kind {
            ControllerKindSpec::Composite => (SlowLaw::Gain(learned), fast),
            ControllerKindSpec::LqrComposite => (SlowLaw::Gain(k_lqr), fast),
            ControllerKindSpec::Pd => (SlowLaw::Gain(self.controller.pd_gains), fast),
            ControllerKindSpec::Fuzzy => (SlowLaw::Fuzzy(FuzzyPd::default()), fast),
            ControllerKindSpec::SlowOnly => (SlowLaw::Gain(learned), FastLaw::None),
            ControllerKindSpec::Literal => (SlowLaw::Gain(learned), FastLaw::PaperLiteral(self.paper_switching())),
        };
        Ok(ControllerKind::Composite { slow, fast })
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

    pub(super) fn check(&self) -> Result<(), CompositeError> {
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
