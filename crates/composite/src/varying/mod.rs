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

use crate::CompositeError;
use crate::imperfect::{Actuator, Disturbance};
use crate::scenario::Sensor;
use crate::schedule::in_force;
use flex_model::ArmConfig;
use flex_model::sim::Integrator;
use serde::{Deserialize, Serialize};

mod adaptation;
mod controller;
mod decision;
mod options;
mod rows;
mod run;

pub use adaptation::*;
pub use controller::*;
pub use decision::*;
pub use options::*;
pub(crate) use rows::*;
pub use run::*;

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
