//! One point of the robustness sweep: a true arm that differs from the design arm in payload,
//! EI and hub inertia, with noise on the measured θ; the slow gain learned by RADP from the true
//! arm's (noisy) data, the fast law designed on the nominal arm.

use crate::controller::{ControllerKind, FastLaw, SlowLaw};
use crate::{CompositeError, LearningOptions, Scenario, learn, lqr_gain, run};
use flex_model::ArmConfig;
use serde::{Deserialize, Serialize};

/// One sweep point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// True payload \[kg\].
    pub payload_kg: f64,
    /// True EI / nominal EI.
    pub ei_scale: f64,
    /// True J_h / nominal J_h.
    pub hub_inertia_scale: f64,
    /// Measurement noise on θ \[rad\] (standard deviation).
    pub noise_rad: f64,
    /// Noise seed.
    pub seed: u64,
}

/// What one sweep point measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepMetrics {
    /// Learned K.
    pub k_learned: [f64; 2],
    /// LQR gain of the true arm's slow subsystem.
    pub k_lqr_true: [f64; 2],
    /// ‖K − K_lqr‖/‖K_lqr‖.
    pub gain_error: f64,
    /// 2 % settling time \[s\].
    pub settling_time_s: f64,
    /// Overshoot \[%\].
    pub overshoot_percent: f64,
    /// |θ(T) − θ_d| \[rad\].
    pub steady_state_error_rad: f64,
    /// Vibration below 1 % of its peak after \[s\].
    pub vibration_decay_time_s: f64,
    /// Settled within the horizon, overshoot < 10 %, vibration decayed within 3 s.
    pub meets_limits: bool,
}

/// The nominal (design) arm: the default arm without payload.
pub fn nominal_arm() -> ArmConfig {
    ArmConfig::default_arm(0.0)
}

/// Runs one sweep point (learning phase then control phase, θ 0 → 1 rad over `horizon_s`).
pub fn sweep_point(point: &SweepPoint, horizon_s: f64) -> Result<SweepMetrics, CompositeError> {
    let nominal = nominal_arm();
    let arm = ArmConfig {
        payload_kg: point.payload_kg,
        flexural_rigidity_n_m2: nominal.flexural_rigidity_n_m2 * point.ei_scale,
        hub_inertia_kg_m2: nominal.hub_inertia_kg_m2 * point.hub_inertia_scale,
        ..nominal.clone()
    };
    let sc = Scenario {
        arm: arm.clone(),
        horizon_s,
        design_arm: Some(nominal),
        measurement_noise_rad: point.noise_rad,
        noise_seed: point.seed,
        record_every: 100,
        ..Scenario::paper(point.payload_kg)
    };
    let options = LearningOptions::default();
    let learned = learn(&sc, &options)?;
    let k_lqr_true = lqr_gain(&arm, options.weights)?;
    let k = learned.k_learned;
    let gain_error = crate::scenario::gain_error(k, k_lqr_true);
    let r = run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::DEFAULT })?;
    let m = r.metrics;
    Ok(SweepMetrics {
        k_learned: k,
        k_lqr_true,
        gain_error,
        settling_time_s: m.settling_time_s,
        overshoot_percent: m.overshoot_percent,
        steady_state_error_rad: m.steady_state_error_rad,
        vibration_decay_time_s: m.vibration_decay_time_s,
        meets_limits: m.settling_time_s.is_finite() && m.overshoot_percent < 10.0 && m.vibration_decay_time_s < 3.0,
    })
}

/// The full grid: every combination of the given values, seeds numbered in order.
pub fn sweep_grid(payloads: &[f64], ei_scales: &[f64], hub_scales: &[f64], noises: &[f64]) -> Vec<SweepPoint> {
    let mut out = vec![];
    for &payload_kg in payloads {
        for &ei_scale in ei_scales {
            for &hub_inertia_scale in hub_scales {
                for &noise_rad in noises {
                    out.push(SweepPoint { payload_kg, ei_scale, hub_inertia_scale, noise_rad, seed: out.len() as u64 });
                }
            }
        }
    }
    out
}
