//! Imperfect plants (DESIGN.md §13): an actuator with a torque limit, a rate limit and a delay,
//! and hub friction and torque disturbances, as plain data (the `[actuator]` and
//! `[disturbance]` tables of a scenario file) and as wrappers around the controller and the arm.
//!
//! The actuator acts on the controller's output: the command of sample k is applied at sample
//! k + `delay_samples` (zero torque before), moved by at most `rate_limit_n_m_s`·T from the
//! previous applied torque, then clipped to ±`torque_limit_n_m`. The recorded τ is the applied
//! torque; τ^s and τ^f are the controller's command. RADP integrates the applied torque, as it
//! must (DESIGN.md §5: the *total* input).
//!
//! The disturbance acts on the plant: the hub sees τ − F_c·tanh(θ̇/ω_c) − bθ̇ + d(t), with a
//! Coulomb friction smoothed over ω_c (a discontinuous sgn(θ̇) inside an RK4 step is not a
//! model of stiction either; ω_c = 1e-3 rad/s by default), viscous friction b and a torque
//! disturbance d(t): a step, a sine, or band-limited noise (a sum of sines with seeded random
//! frequencies below the bandwidth and random phases, scaled to the requested RMS).

use crate::CompositeError;
use crate::truth::HubPlant;
use adp::radp::SplitMix64;
use flex_model::ArmModel;
use flex_model::sim::{Controller, Plant};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// `[actuator]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Actuator {
    /// |τ| ≤ this \[N m\] (omitted: no limit).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_limit_n_m: Option<f64>,
    /// |dτ/dt| ≤ this \[N m/s\] (omitted: no limit).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_limit_n_m_s: Option<f64>,
    /// Samples between a command and its application.
    pub delay_samples: usize,
}

impl Actuator {
    /// Whether the actuator is ideal.
    pub fn is_ideal(&self) -> bool {
        self.torque_limit_n_m.is_none() && self.rate_limit_n_m_s.is_none() && self.delay_samples == 0
    }

    /// Checks the values; the name of the first bad one.
    pub fn validate(&self) -> Result<(), CompositeError> {
        for (name, v) in [("torque_limit_n_m", self.torque_limit_n_m), ("rate_limit_n_m_s", self.rate_limit_n_m_s)] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(CompositeError::InvalidParameter { name, value: v, expected: "a finite limit > 0" });
            }
        }
        if self.delay_samples > 100_000 {
            return Err(CompositeError::InvalidParameter {
                name: "delay_samples",
                value: self.delay_samples as f64,
                expected: "at most 100000 samples",
            });
        }
        Ok(())
    }
}

/// The actuator between a controller and the plant.
pub(crate) struct Actuated<'a, C: Controller> {
    pub(crate) inner: &'a mut C,
    spec: Actuator,
    dt: f64,
    queue: VecDeque<f64>,
    last: f64,
}

impl<'a, C: Controller> Actuated<'a, C> {
    pub(crate) fn new(inner: &'a mut C, spec: Actuator, dt: f64) -> Self {
        Self { inner, spec, dt, queue: VecDeque::with_capacity(spec.delay_samples + 1), last: 0.0 }
    }
    /// The actuator's state: its delay line and the last applied torque, for a run in segments
    /// (the plant's segments are the simulation's, not the actuator's: a payload switch must
    /// not empty the delay line nor restart the rate limit from 0).
    pub(crate) fn take_state(&mut self) -> (VecDeque<f64>, f64) {
        (std::mem::take(&mut self.queue), self.last)
    }
    /// Continues from [`Self::take_state`] of the previous segment.
    pub(crate) fn set_state(&mut self, (queue, last): (VecDeque<f64>, f64)) {
        self.queue = queue;
        self.last = last;
    }
}

impl<C: Controller> Controller for Actuated<'_, C> {
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        self.inner.control(t, x, u);
        if self.spec.is_ideal() {
            return;
        }
        self.queue.push_back(u[0]);
        let mut v = if self.queue.len() > self.spec.delay_samples { self.queue.pop_front().unwrap_or(0.0) } else { 0.0 };
        if let Some(r) = self.spec.rate_limit_n_m_s {
            let step = r * self.dt;
            v = v.clamp(self.last - step, self.last + step);
        }
        if let Some(l) = self.spec.torque_limit_n_m {
            v = v.clamp(-l, l);
        }
        self.last = v;
        u[0] = v;
        self.inner.applied(u);
    }
}

/// A torque disturbance d(t) on the hub.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TorqueDisturbance {
    /// d = amplitude for t ≥ time_s.
    Step {
        /// \[N m\].
        amplitude_n_m: f64,
        /// \[s\].
        time_s: f64,
    },
    /// d = amplitude · sin(2π f t).
    Sine {
        /// \[N m\].
        amplitude_n_m: f64,
        /// \[Hz\].
        frequency_hz: f64,
    },
    /// Band-limited noise of the given RMS: 64 sines with seeded frequencies in (0, bandwidth].
    Noise {
        /// \[N m\].
        rms_n_m: f64,
        /// \[Hz\].
        bandwidth_hz: f64,
        /// Seed of the frequencies and phases.
        #[serde(default)]
        seed: u64,
    },
}

/// `[disturbance]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Disturbance {
    /// Coulomb friction F_c on the hub \[N m\].
    pub coulomb_n_m: f64,
    /// Viscous friction b \[N m s\].
    pub viscous_n_m_s: f64,
    /// The hub rate over which the Coulomb friction is smoothed (tanh(θ̇/ω_c)) \[rad/s\].
    pub coulomb_smoothing_rad_s: f64,
    /// A torque disturbance (omitted: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque: Option<TorqueDisturbance>,
}

impl Default for Disturbance {
    fn default() -> Self {
        Self { coulomb_n_m: 0.0, viscous_n_m_s: 0.0, coulomb_smoothing_rad_s: 1e-3, torque: None }
    }
}

impl Disturbance {
    /// Whether the plant is undisturbed.
    pub fn is_none(&self) -> bool {
        self.coulomb_n_m == 0.0 && self.viscous_n_m_s == 0.0 && self.torque.is_none()
    }

    /// Checks the values; the name of the first bad one.
    pub fn validate(&self) -> Result<(), CompositeError> {
        let bad = |name, value, expected| Err(CompositeError::InvalidParameter { name, value, expected });
        for (name, v) in [("coulomb_n_m", self.coulomb_n_m), ("viscous_n_m_s", self.viscous_n_m_s)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, v, "a finite value >= 0");
            }
        }
        if !(self.coulomb_smoothing_rad_s.is_finite() && self.coulomb_smoothing_rad_s > 0.0) {
            return bad("coulomb_smoothing_rad_s", self.coulomb_smoothing_rad_s, "a finite rate > 0");
        }
        match self.torque {
            Some(TorqueDisturbance::Step { amplitude_n_m, time_s }) => {
                if !amplitude_n_m.is_finite() {
                    return bad("torque.amplitude_n_m", amplitude_n_m, "a finite torque");
                }
                if !(time_s.is_finite() && time_s >= 0.0) {
                    return bad("torque.time_s", time_s, "a finite time >= 0");
                }
            }
            Some(TorqueDisturbance::Sine { amplitude_n_m, frequency_hz }) => {
                if !amplitude_n_m.is_finite() {
                    return bad("torque.amplitude_n_m", amplitude_n_m, "a finite torque");
                }
                if !(frequency_hz.is_finite() && frequency_hz > 0.0) {
                    return bad("torque.frequency_hz", frequency_hz, "a finite frequency > 0");
                }
            }
            Some(TorqueDisturbance::Noise { rms_n_m, bandwidth_hz, .. }) => {
                if !(rms_n_m.is_finite() && rms_n_m >= 0.0) {
                    return bad("torque.rms_n_m", rms_n_m, "a finite RMS >= 0");
                }
                if !(bandwidth_hz.is_finite() && bandwidth_hz > 0.0) {
                    return bad("torque.bandwidth_hz", bandwidth_hz, "a finite bandwidth > 0");
                }
            }
            None => {}
        }
        Ok(())
    }
}

/// [`simulate_with_integrals`](flex_model::sim::simulate_with_integrals) on the arm, or on the
/// disturbed arm when `disturbance` is not empty (so that the undisturbed case keeps the bare
/// arm's kernel in the integrator, without a per-stage branch).
pub(crate) fn simulate_arm<P: HubPlant, C: Controller + ?Sized>(
    model: &P,
    disturbance: &Disturbance,
    controller: &mut C,
    integrand: Option<&dyn flex_model::sim::Integrand>,
    x0: &[f64],
    options: &flex_model::sim::SimOptions,
) -> Result<flex_model::sim::Trajectory, flex_model::ModelError> {
    if disturbance.is_none() {
        flex_model::sim::simulate_with_integrals(model, controller, integrand, x0, options)
    } else {
        flex_model::sim::simulate_with_integrals(&DisturbedArm::new(model, *disturbance), controller, integrand, x0, options)
    }
}

/// Terms of the band-limited noise.
const NOISE_TERMS: usize = 64;

/// The arm with friction and a torque disturbance at its hub.
pub(crate) struct DisturbedArm<'a, P: HubPlant> {
    model: &'a P,
    spec: Disturbance,
    /// (ω, φ) of the noise terms and their amplitude.
    noise: Vec<(f64, f64)>,
    noise_amplitude: f64,
}

impl<'a, P: HubPlant> DisturbedArm<'a, P> {
    pub(crate) fn new(model: &'a P, spec: Disturbance) -> Self {
        let (mut noise, mut noise_amplitude) = (vec![], 0.0);
        if let Some(TorqueDisturbance::Noise { rms_n_m, bandwidth_hz, seed }) = spec.torque {
            let mut rng = SplitMix64::new(seed);
            let two_pi = 2.0 * std::f64::consts::PI;
            noise = (0..NOISE_TERMS).map(|_| (two_pi * bandwidth_hz * (1.0 - rng.next_f64()), two_pi * rng.next_f64())).collect();
            // Each sine has mean square a²/2: N terms give the RMS a·√(N/2).
            noise_amplitude = rms_n_m * (2.0 / NOISE_TERMS as f64).sqrt();
        }
        Self { model, spec, noise, noise_amplitude }
    }

    /// The hub torque of the disturbance and friction at (t, θ̇).
    #[inline]
    fn extra(&self, t: f64, theta_dot: f64) -> f64 {
        let s = &self.spec;
        let mut d = -s.coulomb_n_m * (theta_dot / s.coulomb_smoothing_rad_s).tanh() - s.viscous_n_m_s * theta_dot;
        d += match s.torque {
            Some(TorqueDisturbance::Step { amplitude_n_m, time_s }) if t >= time_s => amplitude_n_m,
            None | Some(TorqueDisturbance::Step { .. }) => 0.0,
            Some(TorqueDisturbance::Sine { amplitude_n_m, frequency_hz }) => {
                amplitude_n_m * (2.0 * std::f64::consts::PI * frequency_hz * t).sin()
            }
            Some(TorqueDisturbance::Noise { .. }) => self.noise_amplitude * self.noise.iter().map(|(w, p)| (w * t + p).sin()).sum::<f64>(),
        };
        d
    }
}

impl<P: HubPlant> Plant for DisturbedArm<'_, P> {
    fn n_states(&self) -> usize {
        self.model.n_states()
    }
    fn n_inputs(&self) -> usize {
        1
    }
    #[inline(always)]
    fn derivative(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.model.hub_dynamics(x, u[0] + self.extra(t, x[self.model.rate_index()]), dx);
    }
}

impl HubPlant for ArmModel {
    fn rate_index(&self) -> usize {
        self.n_modes() + 1
    }
    #[inline(always)]
    fn hub_dynamics(&self, x: &[f64], torque: f64, dx: &mut [f64]) {
        self.dynamics(x, torque, dx);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flex_model::ArmParams;

    #[test]
    fn the_actuator_delays_limits_and_clips() {
        // A controller that commands 10 N m from the first sample: with a 2-sample delay, a
        // 1000 N m/s rate limit at T = 1 ms (1 N m per sample) and a 2.5 N m limit, the applied
        // torque is 0, 0, 1, 2, 2.5, 2.5.
        let mut c = |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 10.0;
        let spec = Actuator { torque_limit_n_m: Some(2.5), rate_limit_n_m_s: Some(1000.0), delay_samples: 2 };
        let mut a = Actuated::new(&mut c, spec, 1e-3);
        let mut u = [0.0];
        let applied: Vec<f64> = (0..6)
            .map(|k| {
                a.control(k as f64 * 1e-3, &[], &mut u);
                u[0]
            })
            .collect();
        assert_eq!(applied, [0.0, 0.0, 1.0, 2.0, 2.5, 2.5]);
    }

    #[test]
    fn band_limited_noise_has_the_requested_rms() {
        // The mean square of a sum of sines with distinct frequencies is Σa²/2 over a long
        // window; 64 terms below 2 Hz averaged over 2000 s: within 3 % (the cross terms decay
        // like 1/(Δω T), Δω ≳ 1e-3 rad/s for these seeded frequencies).
        let model = ArmModel::new(&ArmParams::default_arm(0.0).unwrap()).unwrap();
        let spec =
            Disturbance { torque: Some(TorqueDisturbance::Noise { rms_n_m: 0.2, bandwidth_hz: 2.0, seed: 5 }), ..Disturbance::default() };
        let arm = DisturbedArm::new(&model, spec);
        let n = 400_000;
        let ms: f64 = (0..n).map(|k| arm.extra(k as f64 * 5e-3, 0.0).powi(2)).sum::<f64>() / n as f64;
        assert!((ms.sqrt() / 0.2 - 1.0).abs() < 0.03, "RMS {}", ms.sqrt());
        // Friction opposes the motion and saturates at F_c.
        let f = DisturbedArm::new(&model, Disturbance { coulomb_n_m: 0.3, viscous_n_m_s: 0.1, ..Disturbance::default() });
        assert!((f.extra(0.0, 1.0) + 0.3 + 0.1).abs() < 1e-12);
        assert!((f.extra(0.0, -2.0) - 0.3 - 0.2).abs() < 1e-12);
        assert_eq!(f.extra(0.0, 0.0), 0.0);
    }

    /// A controller that commands a given sequence and records what the actuator applied.
    struct Script {
        commands: Vec<f64>,
        k: usize,
        applied: Vec<f64>,
    }

    impl Controller for Script {
        fn control(&mut self, _t: f64, _x: &[f64], u: &mut [f64]) {
            u[0] = self.commands[self.k];
            self.k += 1;
        }
        fn applied(&mut self, u: &[f64]) {
            self.applied.push(u[0]);
        }
    }

    fn apply(spec: Actuator, commands: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let mut c = Script { commands: commands.to_vec(), k: 0, applied: vec![] };
        let mut a = Actuated::new(&mut c, spec, 1e-3);
        let mut u = [0.0];
        let out = (0..commands.len())
            .map(|k| {
                a.control(k as f64 * 1e-3, &[], &mut u);
                u[0]
            })
            .collect();
        (out, c.applied)
    }

    #[test]
    fn each_actuator_limit_acts_alone_and_the_controller_hears_the_applied_torque() {
        let cmd = [3.0, -4.0, 5.0, 0.5, -0.5, 2.0];
        // A delay alone shifts the commands by its samples, zero before.
        let (out, heard) = apply(Actuator { delay_samples: 2, ..Actuator::default() }, &cmd);
        assert_eq!(out, [0.0, 0.0, 3.0, -4.0, 5.0, 0.5]);
        assert_eq!(heard, out);
        // A rate limit of 2000 N m/s at 1 ms moves at most 2 N m a sample, both ways.
        let (out, _) = apply(Actuator { rate_limit_n_m_s: Some(2000.0), ..Actuator::default() }, &cmd);
        assert_eq!(out, [2.0, 0.0, 2.0, 0.5, -0.5, 1.5]);
        // A torque limit alone clips symmetrically.
        let (out, _) = apply(Actuator { torque_limit_n_m: Some(1.0), ..Actuator::default() }, &cmd);
        assert_eq!(out, [1.0, -1.0, 1.0, 0.5, -0.5, 1.0]);
        // The ideal actuator passes every command through, and tells the controller nothing
        // (it applied what it commanded).
        let (out, heard) = apply(Actuator::default(), &cmd);
        assert_eq!(out, cmd);
        assert!(heard.is_empty());
        assert!(Actuator::default().is_ideal());
        for a in [
            Actuator { delay_samples: 1, ..Actuator::default() },
            Actuator { rate_limit_n_m_s: Some(1.0), ..Actuator::default() },
            Actuator { torque_limit_n_m: Some(1.0), ..Actuator::default() },
        ] {
            assert!(!a.is_ideal(), "{a:?}");
        }
        // The delay line continues across segments.
        let mut c = Script { commands: cmd.to_vec(), k: 0, applied: vec![] };
        let spec = Actuator { delay_samples: 2, rate_limit_n_m_s: Some(2000.0), ..Actuator::default() };
        let mut u = [0.0];
        let mut a = Actuated::new(&mut c, spec, 1e-3);
        let mut out = vec![];
        for k in 0..3 {
            a.control(k as f64 * 1e-3, &[], &mut u);
            out.push(u[0]);
        }
        let state = a.take_state();
        let mut b = Actuated::new(a.inner, spec, 1e-3);
        b.set_state(state);
        for k in 3..6 {
            b.control(k as f64 * 1e-3, &[], &mut u);
            out.push(u[0]);
        }
        assert_eq!(out, apply(spec, &cmd).0);
    }

    #[test]
    fn the_disturbance_torques_are_their_formulas() {
        let model = ArmModel::new(&ArmParams::default_arm(0.0).unwrap()).unwrap();
        let with = |torque| DisturbedArm::new(&model, Disturbance { torque: Some(torque), ..Disturbance::default() });
        let step = with(TorqueDisturbance::Step { amplitude_n_m: 0.7, time_s: 1.5 });
        assert_eq!((step.extra(1.4999, 0.0), step.extra(1.5, 0.0), step.extra(9.0, 0.0)), (0.0, 0.7, 0.7));
        let sine = with(TorqueDisturbance::Sine { amplitude_n_m: 0.4, frequency_hz: 2.0 });
        for t in [0.0, 0.1, 0.33, 1.7] {
            assert!((sine.extra(t, 0.0) - 0.4 * (4.0 * std::f64::consts::PI * t).sin()).abs() < 1e-15, "{t}");
        }
        // Band-limited: 64 sines of frequency ≤ 0.01 Hz drift by at most a·Σω·Δt over Δt.
        let slow = with(TorqueDisturbance::Noise { rms_n_m: 1.0, bandwidth_hz: 0.01, seed: 3 });
        let a = (2.0f64 / 64.0).sqrt();
        let bound = a * 64.0 * 2.0 * std::f64::consts::PI * 0.01 * 1.0;
        assert!((slow.extra(1.0, 0.0) - slow.extra(0.0, 0.0)).abs() <= bound);
        assert!(slow.extra(0.0, 0.0).abs() > 1e-3, "random phases: d(0) = {}", slow.extra(0.0, 0.0));
        // A different seed draws different frequencies and phases.
        let other = with(TorqueDisturbance::Noise { rms_n_m: 1.0, bandwidth_hz: 0.01, seed: 4 });
        assert_ne!(other.extra(0.0, 0.0), slow.extra(0.0, 0.0));
        // The Coulomb friction is smoothed over ω_c: −F_c·tanh(1) at θ̇ = ω_c.
        let f = DisturbedArm::new(&model, Disturbance { coulomb_n_m: 0.3, coulomb_smoothing_rad_s: 0.01, ..Disturbance::default() });
        assert!((f.extra(0.0, 0.01) + 0.3 * 1f64.tanh()).abs() < 1e-15);
        // The disturbed arm is the arm under τ + d at its hub.
        let x: Vec<f64> = (0..model.n_states()).map(|i| 0.01 * (i as f64 + 1.0)).collect();
        let (mut d1, mut d2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        step.derivative(2.0, &x, &[0.2], &mut d1);
        model.dynamics(&x, 0.9, &mut d2);
        assert_eq!(d1, d2);
        assert_eq!((step.n_states(), step.n_inputs()), (model.n_states(), 1));
        assert!(Disturbance::default().is_none());
        assert!(!Disturbance { viscous_n_m_s: 0.1, ..Disturbance::default() }.is_none());
        assert!(!Disturbance { coulomb_n_m: 0.1, ..Disturbance::default() }.is_none());
    }
}
