//! Learning and fast-law settings derived from the arm (README, "Settings derived from your
//! arm"): what an omitted
//! `learning.k0`, `learning.duration_s`, `learning.interval_s`, `[learning.exploration]`
//! amplitude and band, `[relearning.exploration]` amplitude and band
//! ([`DerivedSettings::relearning_exploration`]) and `controller.fast.bandwidth_hz` are; and the
//! advice that a refusal or a diverged simulation carries, and the data-model bias.
//!
//! The rules make the learning run on any arm dynamically similar to the run that works on the
//! default arm (`LearningOptions::default` and the default `[controller.fast]`: K_0 = [3, 5],
//! 1 N m over 0.2-2.2 rad/s for 10 s in rows of 0.05 s, a 1 Hz reaching law), so that the default arm keeps exactly those values. They use
//! three numbers of the bare arm (no payload: the learning settings do not jump with the
//! payload, and a payload only slows the arm, which the margins below absorb):
//!
//! - the rigid inertia J = J_h + ρAL³/3,
//! - the LQR loop's natural frequency ω_s = (q1/r)^{1/4}/√J (the slow subsystem is J θ̈ = τ,
//!   whose LQR gain has k1 = √(q1/r)),
//! - the first clamped-free mode ω_1 = 1.8751²·√(EI/(ρA L⁴)).
//!
//! Writing 0 for the default arm's values (J_0 = 2.2411 kg m², ω_s0 = 0.668 rad/s,
//! ω_10 = 20.52 rad/s):
//!
//! - K_0 puts the learning loop at ω_0 = m·√3·ω_s with damping 0.96 (the default's),
//!   m = min(1, ω_1/(16·√3·ω_s)): at most ω_1/16, so that the data stay quasi-static for the
//!   modes: K_0 = [3·√(q1/r)·m², 5·√(J/J_0)·(q1/r)^{1/4}·m];
//! - the exploration moves θ by about 1/3 rad: amplitude = K_0\[0\]/3 N m;
//! - the band scales with the loop, kept a factor 9 below the first mode:
//!   t = min(ω_s/ω_s0, ω_1/(9·2.2 rad/s)), band = [0.2·t, 2.2·t] rad/s;
//! - the data cover as many periods of the band: duration = 10 s/t, rows of 0.05 s/t (rounded
//!   to a whole number of sample times, at least one);
//! - the reaching law's bandwidth follows the first mode: bandwidth = 1 Hz·ω_1/ω_10.
//!
//! Measured (`tests/own_arm.rs`, the table in the README): three arms of 1/45, 3.1 and 10 times
//! the default's inertia at three payloads each learn within 0.2 % of the slow LQR gain with no
//! learning or fast-law key in the file; with the default arm's settings written out the light
//! one is refused at every payload and the heavy one is 1.04 % off at 0 kg and refused at 1 and
//! 2 kg.

use super::{Exploration, ScenarioSpec};
use crate::{CompositeError, LearnResult, Scenario, SlowWeights, learn};
use flex_model::ArmConfig;
use serde::Serialize;

/// The data-model bias ([`LearnResult::data_model_bias`]) above which a run warns: 2 %, above the
/// O(ε) bias of the default arm's own settings (at most 1.2 % at 0 to 0.5 kg).
pub const DATA_MODEL_BIAS_WARNING: f64 = 0.02;

/// β_1·L of the clamped-free beam's first mode (cos βL·cosh βL = −1).
const BETA1_L: f64 = 1.875_104_068_711_961;
/// ω_0 ≤ ω_1 / this.
const LOOP_BELOW_MODE: f64 = 16.0;
/// The band's top ≤ ω_1 / this.
const BAND_BELOW_MODE: f64 = 9.0;

/// The settings derived from the arm, and the three numbers of the arm they come from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DerivedSettings {
    /// J = J_h + ρAL³/3 of the bare arm \[kg m²\].
    pub rigid_inertia_kg_m2: f64,
    /// ω_s = (q1/r)^{1/4}/√J \[rad/s\].
    pub slow_omega_rad_s: f64,
    /// ω_1 of the bare clamped-free beam \[rad/s\].
    pub first_mode_rad_s: f64,
    /// `learning.k0`.
    pub k0: [f64; 2],
    /// `learning.duration_s` \[s\].
    pub duration_s: f64,
    /// `learning.interval_s` \[s\] (on the sample grid).
    pub interval_s: f64,
    /// `learning.exploration.amplitude_n_m` \[N m\].
    pub amplitude_n_m: f64,
    /// `learning.exploration.freq_min_rad_s` \[rad/s\].
    pub freq_min_rad_s: f64,
    /// `learning.exploration.freq_max_rad_s` \[rad/s\].
    pub freq_max_rad_s: f64,
    /// `controller.fast.bandwidth_hz` \[Hz\].
    pub bandwidth_hz: f64,
    /// The band's scale t (1 on the default arm): the re-learning exploration's band is
    /// [0.3·t, 2.0·t] rad/s and its amplitude 0.015 times the learning amplitude
    /// ([`DerivedSettings::relearning_exploration`]).
    pub band_scale: f64,
    /// `learning.filter.cutoff_rad_s`: 10 rad/s·max(t, s), s = [`Self::mode_scale`] \[rad/s\]:
    /// at least 4.5 times the band's top 2.2·t, at most ω_1/2 (t ≤ ω_1/19.8 and 10·s ≤
    /// ω_1/2.05). A slow loop on a stiff link keeps the cutoff of its modes, not of its loop: the
    /// filter's settling time is where re-learning rows start after a change.
    pub filter_cutoff_rad_s: f64,
    /// `relearning.filter.cutoff_rad_s`: 20 rad/s·max(t, s) \[rad/s\].
    pub relearning_filter_cutoff_rad_s: f64,
    /// min(1, ω_1/ω_10): the scale of the re-learning boost's band, which is bounded by the
    /// first mode only (the slow model holds there to (ω/ω_1)² ≲ 1 %), not by the loop's speed
    /// (a slower band would only slow the re-learning).
    pub mode_scale: f64,
}

/// (J, ω_s, ω_1) of `arm` without its payload, for the slow weights `q1`, `r`.
fn arm_numbers(arm: &ArmConfig, q1: f64, r: f64) -> (f64, f64, f64) {
    let (l, rho, ei) = (arm.length_m, arm.density_kg_per_m, arm.flexural_rigidity_n_m2);
    let j = arm.hub_inertia_kg_m2 + rho * l.powi(3) / 3.0;
    let omega_s = (q1 / r).sqrt().sqrt() / j.sqrt();
    let omega_1 = BETA1_L * BETA1_L * (ei / (rho * l.powi(4))).sqrt();
    (j, omega_s, omega_1)
}

impl DerivedSettings {
    /// The settings for `arm` with slow weights `q1`, `r`, at sample time `sample_time_s`.
    pub fn of(arm: &ArmConfig, q1: f64, r: f64, sample_time_s: f64) -> Self {
        let w = SlowWeights::PAPER;
        let (j0, omega_s0, omega_10) = arm_numbers(&ArmConfig::default_arm(0.0), w.q[0], w.r);
        let (j, omega_s, omega_1) = arm_numbers(arm, q1, r);
        let root_k1 = (q1 / r).sqrt();
        let m = (omega_1 / (LOOP_BELOW_MODE * 3f64.sqrt() * omega_s)).min(1.0);
        let k0 = [3.0 * root_k1 * m * m, 5.0 * (j / j0).sqrt() * root_k1.sqrt() * m];
        let t = (omega_s / omega_s0).min(omega_1 / (BAND_BELOW_MODE * 2.2));
        let mode_scale = (omega_1 / omega_10).min(1.0);
        let interval = 0.05 / t;
        let steps = interval / sample_time_s;
        let interval_s =
            if (steps - steps.round()).abs() <= 1e-6 && steps >= 1.0 { interval } else { steps.round().max(1.0) * sample_time_s };
        Self {
            rigid_inertia_kg_m2: j,
            slow_omega_rad_s: omega_s,
            first_mode_rad_s: omega_1,
            k0,
            duration_s: 10.0 / t,
            interval_s,
            amplitude_n_m: k0[0] / 3.0,
            freq_min_rad_s: 0.2 * t,
            freq_max_rad_s: 2.2 * t,
            bandwidth_hz: omega_1 / omega_10,
            band_scale: t,
            filter_cutoff_rad_s: crate::DEFAULT_DATA_FILTER.cutoff_rad_s * t.max(mode_scale),
            relearning_filter_cutoff_rad_s: crate::varying::RELEARNING_FILTER_CUTOFF_RAD_S * t.max(mode_scale),
            mode_scale,
        }
    }

    /// The re-learning exploration these settings give: the default arm's
    /// ([`super::RELEARNING_EXPLORATION`], 0.015 N m over 0.3-2.0 rad/s) scaled as the learning
    /// exploration is, amplitude with the learning amplitude (1 N m on the default arm) and band
    /// with t, so that it moves θ by the same 5 mrad on any arm (0.015 N m moves the light
    /// strip's θ by about 0.6 rad).
    pub fn relearning_exploration(&self) -> Exploration {
        let d = super::RELEARNING_EXPLORATION;
        Exploration {
            amplitude_n_m: d.amplitude_n_m * self.amplitude_n_m,
            freq_min_rad_s: d.freq_min_rad_s * self.band_scale,
            freq_max_rad_s: d.freq_max_rad_s * self.band_scale,
            ..d
        }
    }

    /// The learning exploration these settings give (10 equally spaced sines).
    pub fn exploration(&self) -> Exploration {
        Exploration {
            amplitude_n_m: self.amplitude_n_m,
            freq_min_rad_s: self.freq_min_rad_s,
            freq_max_rad_s: self.freq_max_rad_s,
            terms: 10,
            seed: None,
        }
    }
}

impl ScenarioSpec {
    /// The settings derived from `[arm]`, `controller.q`, `controller.r` and the sample time
    /// (module documentation); each stands in for its key when the key is omitted.
    ///
    /// An arm, weights or sample time that do not validate (the scenario is then refused
    /// before it runs) get the default arm's settings, so that nothing derived is NaN.
    pub fn derived(&self) -> DerivedSettings {
        let (q1, r, dt) = (self.controller.q[0], self.controller.r, self.simulation.sample_time_s);
        let valid = flex_model::ArmParams::new(self.arm.clone()).is_ok()
            && q1.is_finite()
            && q1 > 0.0
            && r.is_finite()
            && r > 0.0
            && dt.is_finite()
            && dt > 0.0;
        if valid {
            DerivedSettings::of(&self.arm, q1, r, dt)
        } else {
            let w = SlowWeights::PAPER;
            DerivedSettings::of(&ArmConfig::default_arm(0.0), w.q[0], w.r, if dt.is_finite() && dt > 0.0 { dt } else { 1e-4 })
        }
    }

    /// `learning.k0` in force.
    pub fn k0(&self) -> [f64; 2] {
        self.learning.k0.unwrap_or_else(|| self.derived().k0)
    }

    /// `learning.duration_s` in force \[s\].
    pub fn learning_duration_s(&self) -> f64 {
        self.learning.duration_s.unwrap_or_else(|| self.derived().duration_s)
    }

    /// `learning.interval_s` in force \[s\].
    pub fn learning_interval_s(&self) -> f64 {
        self.learning.interval_s.unwrap_or_else(|| self.derived().interval_s)
    }

    /// `[learning.exploration]` in force.
    pub fn learning_exploration(&self) -> Exploration {
        self.learning.exploration.in_force(&self.derived().exploration())
    }

    /// `[relearning.exploration]` in force (its omitted values derived from the arm).
    pub fn relearning_exploration(&self) -> Exploration {
        self.relearning.exploration.in_force(&self.derived().relearning_exploration())
    }

    /// `controller.fast.bandwidth_hz` in force \[Hz\].
    pub fn fast_bandwidth_hz(&self) -> f64 {
        self.controller.fast.bandwidth_hz.unwrap_or_else(|| self.derived().bandwidth_hz)
    }
}

/// What to change when a simulation diverged (`error` is [`flex_model::ModelError::Diverged`];
/// `None` for other errors), for both the one-link and the n-link scenarios. With RK4
/// (`substeps` in force) it names `simulation.substeps` and the ωh its stiffest mode takes per
/// step (RK4 is stable up to 2√2 ≈ 2.83; the advice asks for ωh ≤
/// [`super::AUTO_SUBSTEPS_OMEGA_H`], the automatic choice), and the Dormand-Prince integrator; a
/// divergence within that limit is the closed loop's own, whose keys are `loop_gains`.
pub(crate) fn divergence_advice(
    error: &CompositeError,
    substeps: Option<usize>,
    stiffest_rad_s: Option<f64>,
    sample_time_s: f64,
    loop_gains: &str,
) -> Option<String> {
    let CompositeError::Model(flex_model::ModelError::Diverged { .. }) = error else { return None };
    Some(match (substeps, stiffest_rad_s) {
        (Some(n), Some(w)) => {
            let wh = w * sample_time_s / n as f64;
            if wh > super::AUTO_SUBSTEPS_OMEGA_H {
                format!(
                    "simulation.substeps = {n} to at least {} (the stiffest mode, {} rad/s, takes ωh = {} per RK4 step, RK4 is \
                     stable up to 2.83), or integrator = \"dopri5\"",
                    flex_model::sim::rk4_substeps_for(w, sample_time_s, super::AUTO_SUBSTEPS_OMEGA_H),
                    sig(w),
                    sig(wh)
                )
            } else {
                format!(
                    "the integrator is within its limit (ωh = {} per RK4 step at simulation.substeps = {n}): the closed loop \
                     itself diverges; check {loop_gains}",
                    sig(wh)
                )
            }
        }
        _ => format!("the integrator's tolerances (simulation.rtol, atol) or the closed loop ({loop_gains})"),
    })
}

/// `scenario` on its design arm's ideal plant: that arm (the design's modes) with ideal sensors
/// (the modal state, no noise, no encoder), an ideal actuator and no friction or disturbance,
/// its assumed-modes model as the truth.
fn ideal_twin(scenario: &Scenario) -> Scenario {
    let d = Scenario::paper(0.0);
    Scenario {
        arm: scenario.design_arm.clone().unwrap_or_else(|| scenario.arm.clone()),
        design_arm: None,
        measurement_noise_rad: d.measurement_noise_rad,
        encoder_counts_per_rev: d.encoder_counts_per_rev,
        actuator: d.actuator,
        disturbance: d.disturbance,
        truth_elements: None,
        measured: d.measured,
        sensor_noise: d.sensor_noise,
        ..scenario.clone()
    }
}

/// An error of RADP about its data (too little excitation, Kleinman's theory broken, a misfit,
/// no convergence, a K_0 that does not stabilise): what the learning advice speaks to.
pub(crate) fn is_learning_data_error(e: &adp::AdpError) -> bool {
    use adp::AdpError as A;
    matches!(
        e,
        A::InsufficientExcitation { .. }
            | A::InitialGainNotStabilising { .. }
            | A::PolicyIteration { .. }
            | A::DataMismatch { .. }
            | A::NotConverged { .. }
            | A::Singular { .. }
            | A::IterateNotStabilising { .. }
    )
}

/// The tip for a learning phase that reached its iteration cap.
pub(crate) fn iteration_cap_tip(max_iterations: usize, tolerance: f64) -> String {
    format!("learning.max_iterations = {max_iterations} (raise it) or learning.tolerance = {} (loosen it)", sig(tolerance))
}

/// A value for a message: 3 significant digits.
pub(crate) fn sig(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    if !(1e-4..1e6).contains(&v.abs()) {
        // 1e300, not 301 digits.
        let s = format!("{v:.2e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
        return format!("{m}e{e}");
    }
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

impl ScenarioSpec {
    /// The learning phase on `scenario` with this scenario's options; a refusal of the data
    /// (too little excitation, a misfit to ẋ = Ax + Bu, Kleinman's theory broken, no
    /// convergence) comes back as [`CompositeError::WithAdvice`] with
    /// [`Self::learning_advice`].
    ///
    /// The result carries [`LearnResult::data_model_bias`]: when `scenario` is not already the
    /// ideal plant of its design arm, the same options learn once more on that plant (unless
    /// `learning.measure_bias = false`).
    pub(crate) fn learn_advised(&self, scenario: &Scenario) -> Result<LearnResult, CompositeError> {
        let options = self.learning_options();
        let mut l = learn(scenario, &options).map_err(|e| self.advised(e))?;
        let twin = ideal_twin(scenario);
        l.data_model_bias = if twin == *scenario {
            Some(l.relative_error)
        } else if !self.learning.measure_bias {
            None
        } else {
            // The twin's data are exact integrals, never filtered (as any ideal run's).
            learn(&twin, &options).ok().map(|t| t.relative_error)
        };
        Ok(l)
    }

    /// The warning for a data-model bias above [`DATA_MODEL_BIAS_WARNING`], with the learning
    /// keys that are far from the arm's own (an exploration amplitude is not among them: the
    /// bias does not depend on it); `None` below it or when it is not known.
    pub fn data_model_bias_warning(&self, bias: Option<f64>) -> Option<String> {
        let b = bias.filter(|b| *b > DATA_MODEL_BIAS_WARNING)?;
        let tips: Vec<String> =
            self.far_setting_tips().into_iter().filter(|t| !t.starts_with("learning.exploration.amplitude_n_m")).collect();
        let change = if tips.is_empty() {
            "a slower learning loop (a smaller learning.k0), a lower band (learning.exploration.freq_max_rad_s) or a slower \
             LQR loop (a larger controller.r) reduce it"
                .to_string()
        } else {
            format!("to reduce it: {}", tips.join("; "))
        };
        Some(format!(
            "the learned gain carries a bias of the data model: on exact, noise-free data of the design arm these learning \
             settings learn a gain {:.2} % from its slow LQR gain (the hub angle is not the arm's rigid-body coordinate at \
             these settings), which a larger exploration does not reduce; {change}",
            100.0 * b
        ))
    }

    /// `error` with [`Self::learning_advice`] or [`Self::divergence_advice`] attached
    /// ([`CompositeError::WithAdvice`]) when either has something to say.
    pub(crate) fn advised(&self, error: CompositeError) -> CompositeError {
        match self.learning_advice(&error).or_else(|| self.divergence_advice(&error)) {
            Some(advice) => CompositeError::WithAdvice { cause: Box::new(error), advice },
            None => error,
        }
    }

    /// What to change when a simulation of this scenario diverged: `None` for other errors.
    /// With RK4 it names `simulation.substeps` in force and the ωh its stiffest mode takes
    /// per step (RK4 is stable up to 2√2 ≈ 2.83), and the Dormand-Prince integrator; a
    /// divergence within that limit is the closed loop's own (its gains).
    pub fn divergence_advice(&self, error: &CompositeError) -> Option<String> {
        use super::ControllerKindSpec as K;
        let loop_gains = match self.controller.kind {
            K::Pd => "controller.pd_gains or controller.fast",
            K::LqrComposite => "controller.q, controller.r or controller.fast",
            K::Fuzzy => "controller.fast",
            K::Composite | K::SlowOnly | K::Literal => "controller.q, controller.r, controller.fast or the learning settings",
        };
        divergence_advice(error, self.substeps_in_force(), self.stiffest_omega_rad_s(), self.simulation.sample_time_s, loop_gains)
    }

    /// What to change when the learning phase failed with `error`: `None` for errors that are
    /// not about the learning data. The advice names keys and values: each learning key given
    /// in the file whose value is far (more than a factor 1.5) from the one derived from the arm,
    /// with the derived value; an exploration that moves θ by less than 0.03 rad (raise its
    /// amplitude to the derived one); a band whose top is above ω_1/9 (lower it); and,
    /// when every key is already derived, the slow loop's separation from the first mode
    /// (raise `controller.r`, which slows the loop as r^(-1/4)).
    pub fn learning_advice(&self, error: &CompositeError) -> Option<String> {
        let CompositeError::Adp(e) = error else { return None };
        use adp::AdpError as A;
        if !crate::spec::derive::is_learning_data_error(e) {
            return None;
        }
        let d = self.derived();
        let l = &self.learning;
        let mut tips = vec![];
        if let A::NotConverged { .. } = e {
            tips.push(crate::spec::derive::iteration_cap_tip(l.max_iterations, l.tolerance));
        }
        tips.extend(self.far_setting_tips());
        if tips.is_empty() {
            // Every learning setting is the arm's own: what is left is the loop itself.
            let ratio = d.first_mode_rad_s / d.slow_omega_rad_s;
            let target = d.first_mode_rad_s / 5.0;
            let r = self.controller.q[0] / (target * target * d.rigid_inertia_kg_m2).powi(2);
            if ratio < 5.0 && r > self.controller.r {
                tips.push(format!(
                    "controller.r = {} to about {} (the LQR loop's ω_s = {} rad/s is only {:.1} times below the first mode's {} rad/s; \
                     this puts it 5 times below)",
                    sig(self.controller.r),
                    sig(r),
                    sig(d.slow_omega_rad_s),
                    ratio,
                    sig(d.first_mode_rad_s)
                ));
            } else {
                tips.push(
                    "the settings are the arm's own; the misfit is in the plant (friction, a disturbance or sensor noise not in \
                     ẋ = Ax + Bu): see [disturbance] and [sensors], or lengthen learning.duration_s"
                        .to_string(),
                );
            }
        }
        Some(tips.join("; "))
    }

    /// The learning settings given in the file that are far (more than a factor 1.5) from the
    /// ones derived from the arm, each with its derived value (k0, duration, amplitude, either
    /// band edge, interval); an exploration that moves θ by less than 0.03 rad; a band whose top
    /// is above ω_1/9.
    fn far_setting_tips(&self) -> Vec<String> {
        let d = self.derived();
        let (l, x) = (&self.learning, &self.learning.exploration);
        let e_in = self.learning_exploration();
        let far = |given: f64, derived: f64| !(given > 0.0 && derived > 0.0 && given / derived <= 1.5 && derived / given <= 1.5);
        let mut tips = vec![];
        let k0_far = l.k0.is_some_and(|k| far(k[0], d.k0[0]) || far(k[1], d.k0[1]));
        if let Some(k) = l.k0.filter(|_| k0_far) {
            tips.push(format!("learning.k0 = [{}, {}] to about [{}, {}]", sig(k[0]), sig(k[1]), sig(d.k0[0]), sig(d.k0[1])));
        }
        if let Some(v) = l.duration_s.filter(|v| far(*v, d.duration_s)) {
            tips.push(format!("learning.duration_s = {} to about {}", sig(v), sig(d.duration_s)));
        }
        let k0 = self.k0();
        let moves = e_in.amplitude_n_m / k0[0];
        let amplitude_far = x.amplitude_n_m.is_some_and(|a| far(a, d.amplitude_n_m));
        // A derived amplitude beside a far K_0 follows the K_0 tip.
        if (moves < 0.03 && !(k0_far && x.amplitude_n_m.is_none())) || amplitude_far {
            tips.push(format!(
                "learning.exploration.amplitude_n_m = {} (it moves θ by about {} rad) to about {}",
                sig(e_in.amplitude_n_m),
                sig(moves),
                sig(if amplitude_far { d.amplitude_n_m } else { k0[0] / 3.0 })
            ));
        }
        let top = d.first_mode_rad_s / 9.0;
        if e_in.freq_max_rad_s > top * 1.01 || x.freq_max_rad_s.is_some_and(|f| far(f, d.freq_max_rad_s)) {
            tips.push(format!(
                "learning.exploration.freq_max_rad_s = {} to about {} (at most ω_1/9 = {} rad/s of the first mode)",
                sig(e_in.freq_max_rad_s),
                sig(d.freq_max_rad_s),
                sig(top)
            ));
        }
        // A given lower edge far from the arm's (the upper one follows it when omitted).
        if let Some(f) = x.freq_min_rad_s.filter(|f| far(*f, d.freq_min_rad_s)) {
            tips.push(format!("learning.exploration.freq_min_rad_s = {} to about {}", sig(f), sig(d.freq_min_rad_s)));
        }
        if let Some(v) = l.interval_s.filter(|v| far(*v, d.interval_s)) {
            tips.push(format!("learning.interval_s = {} to about {}", sig(v), sig(d.interval_s)));
        }
        tips
    }
}

#[cfg(test)]
mod tests {
    use super::sig;

    /// Three significant digits, trailing zeros dropped; outside [1e-4, 1e6) in exponent form
    /// (1e300 once printed its 301 digits).
    #[test]
    fn sig_prints_three_digits_and_exponents_at_the_extremes() {
        assert_eq!(sig(0.335_11), "0.335");
        assert_eq!(sig(41.887), "41.9");
        assert_eq!(sig(3.0), "3");
        assert_eq!(sig(123_456.0), "123456");
        assert_eq!(sig(1e300), "1e300");
        assert_eq!(sig(-2.5e-7), "-2.5e-7");
        assert_eq!(sig(1.234_5e7), "1.23e7");
        assert_eq!(sig(0.0), "0");
    }
}
