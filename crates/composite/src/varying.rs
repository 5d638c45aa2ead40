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

use crate::controller::{CompositeController, FastLaw, SlowLaw, Split};
use crate::imperfect::{Actuated, Actuator, Disturbance, simulate_arm};
use crate::projection::Projected;
use crate::scenario::{Noisy, Sensor};
use crate::{CompositeError, Metrics, metrics};
use adp::radp::{RadpData, RadpOptions, SinesTracker, SumOfSines, integrand_len, radp, write_integrand};
use adp::{KleinmanOptions, mat_from_row_major};
use flex_model::sim::{Controller, Integrator, SimOptions};
use flex_model::{ArmConfig, ArmModel, ArmParams};
use serde::{Deserialize, Serialize};
use sp_decompose::Decomposition;
use std::collections::VecDeque;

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
        self.setpoints.iter().rev().find(|s| s.0 <= t + 1e-12).map_or(0.0, |s| s.1)
    }

    /// The arm configuration in force at time t.
    pub fn arm_at(&self, t: f64) -> ArmConfig {
        let mut arm = self.arm.clone();
        for s in self.switches.iter().filter(|s| s.time_s <= t + 1e-12) {
            arm.payload_kg = s.payload_kg;
            arm.payload_inertia_kg_m2 = s.payload_inertia_kg_m2;
        }
        arm
    }
}

/// Online re-learning options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RelearnOptions {
    /// Re-learning on; off keeps the initial gain throughout (for comparison).
    pub enabled: bool,
    /// Persistent exploration added to τ^s.
    pub exploration: SumOfSines,
    /// Interval Δt of one data row \[s\].
    pub interval_s: f64,
    /// Window length in rows (the oldest rows are dropped).
    pub window_rows: usize,
    /// Re-solve every this many new rows once the window is full.
    pub resolve_every_rows: usize,
    /// Q = diag(q1, q2), R.
    pub q: [f64; 2],
    /// R.
    pub r: f64,
    /// RADP options (rank tolerance, stopping rule).
    pub radp: RadpOptions,
    /// Rows starting less than this after a setpoint change are dropped \[s\]: the torque step
    /// of a setpoint change rings the modes, and until the fast law has damped them (≈ 2.2 s to
    /// 1 %) their hub motion contaminates δ_xx.
    pub guard_after_setpoint_s: f64,
    /// A new gain is rejected if it differs from the current one by more than this relative
    /// amount (a learned gain that moves further is treated as an outlier).
    pub max_relative_change: f64,
    /// Change detection from the Bellman residual of the gain in force.
    #[serde(default)]
    pub detection: ChangeDetection,
}

/// Change detection from data (no knowledge of the payload): with the (P, K) of the last
/// accepted solve, each new data row's off-policy Bellman equation
/// δ(xᵀPx) + ∫xᵀQx − ∫xᵀKᵀRKx − 2∫uᵀRKx = 0 holds while the plant is the one the data came from;
/// its relative residual ρ (the residual over the sum of the terms' magnitudes) is compared
/// with its RMS over the accepted window (the baseline). When the mean |ρ| of the last `rows`
/// rows exceeds `threshold` × baseline, a change is detected: the rows from before it are
/// dropped, the exploration is raised to `boost_amplitude_n_m` for `boost_duration_s`, and RADP
/// re-solves as soon as `min_rows` new rows are in (then on the growing window).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChangeDetection {
    /// Detection on.
    pub enabled: bool,
    /// Alarm threshold, in multiples of the baseline RMS of ρ.
    pub threshold: f64,
    /// Rows averaged by the alarm.
    pub rows: usize,
    /// Rows after a detection before the first re-solve.
    pub min_rows: usize,
    /// Total exploration amplitude during the boost \[N m\].
    pub boost_amplitude_n_m: f64,
    /// Boost duration \[s\].
    pub boost_duration_s: f64,
}

impl Default for ChangeDetection {
    fn default() -> Self {
        // Threshold 15: measured on the grasp/release schedule without a payload change, the
        // statistic's 4-row mean peaked at 9.6 (a false alarm at 59.3 s with 8) and none above 15;
        // the grasp and the release raise it past 20 and 40 within 0.3 s.
        Self { enabled: false, threshold: 15.0, rows: 4, min_rows: 30, boost_amplitude_n_m: 0.2, boost_duration_s: 3.0 }
    }
}

impl Default for RelearnOptions {
    fn default() -> Self {
        Self {
            enabled: true,
            // 0.015 N m over 0.3-2 rad/s: θ ripple ≲ 1e-2 rad (inside the 2 % band), and far enough
            // below ω_1 ≈ 20 rad/s that the slow model holds to (ω/ω_1)² ≲ 1 % (faster
            // exploration, e.g. 2-6 rad/s, biased the learned gain by 2-6 %, measured).
            exploration: SumOfSines::sines(10, 0.015, 0.3, 2.0),
            interval_s: 0.05,
            window_rows: 200,
            resolve_every_rows: 20,
            q: [1.0, 0.1],
            r: 1.0,
            radp: RadpOptions { stop: KleinmanOptions { tolerance: 1e-8, max_iterations: 30 }, rank_tolerance: 1e-3 },
            max_relative_change: 0.5,
            guard_after_setpoint_s: 3.0,
            detection: ChangeDetection::default(),
        }
    }
}

impl RelearnOptions {
    fn validate(&self, sample_time_s: f64) -> Result<usize, CompositeError> {
        let required = adp::radp::n_quadratic(2) + 2;
        if self.window_rows < required {
            return Err(CompositeError::InvalidParameter {
                name: "window_rows",
                value: self.window_rows as f64,
                expected: "at least n(n+1)/2 + mn = 5 rows (the rank condition cannot hold on fewer)",
            });
        }
        if self.resolve_every_rows == 0 {
            return Err(CompositeError::InvalidParameter { name: "resolve_every_rows", value: 0.0, expected: "an integer >= 1" });
        }
        let per = (self.interval_s / sample_time_s).round();
        if !(self.interval_s.is_finite() && per >= 1.0) {
            return Err(CompositeError::InvalidParameter {
                name: "interval_s",
                value: self.interval_s,
                expected: "at least one sample time",
            });
        }
        if !(self.max_relative_change > 0.0) {
            return Err(CompositeError::InvalidParameter {
                name: "max_relative_change",
                value: self.max_relative_change,
                expected: "a value > 0",
            });
        }
        Ok(per as usize)
    }
}

/// One re-solve of the window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RelearnEvent {
    /// When \[s\].
    pub time_s: f64,
    /// Gain before.
    pub k_before: [f64; 2],
    /// Gain learned (None if the solve failed).
    pub k_learned: Option<[f64; 2]>,
    /// Whether the gain was switched.
    pub accepted: bool,
    /// Why (accepted, rank-deficient, not converged, outlier, …).
    pub reason: String,
    /// Rank of the window (0 if not computed).
    pub rank: usize,
    /// The LQR gain of the payload in force (filled in by [`run_varying`], unknown to the controller).
    pub k_lqr_current: [f64; 2],
    /// ‖k_before − K_lqr‖/‖K_lqr‖.
    pub error_before: f64,
    /// ‖k_learned − K_lqr‖/‖K_lqr‖ (NaN if none).
    pub error_learned: f64,
}

#[derive(Debug, Clone)]
struct Row {
    x0: [f64; 2],
    x1: [f64; 2],
    ints: [f64; 5],
}

/// The composite controller with online RADP re-learning of its slow gain.
///
/// Every sample it accumulates, by the trapezoidal rule at the sample rate (exact for the held
/// input, O(h²) for x̄), ∫x̄ and ∫x^s⊗τ; every `interval_s` it closes a data row (rows that span a
/// setpoint change are dropped, since x^s jumps there, and so are rows in a guard time after it);
/// once the window holds `window_rows` rows,
/// every `resolve_every_rows` new rows it runs RADP from the current gain. Rule: the new gain is
/// taken if RADP converged with the rank condition met, the learned P is positive definite, both
/// gains are positive (necessary for the slow double integrator to be stabilised) and it moved by at
/// most `max_relative_change`; otherwise the old gain is kept and the event records why.
/// The fast law is not re-designed: the controller is not told the payload.
#[derive(Debug, Clone)]
pub struct RelearningController {
    inner: CompositeController,
    schedule: Vec<(f64, f64)>,
    options: RelearnOptions,
    per_row: usize,
    k: [f64; 2],
    window: VecDeque<Row>,
    rows_since_solve: usize,
    // Row accumulation.
    prev: Option<([f64; 2], f64, f64)>,
    row_start: Option<[f64; 2]>,
    row_ints: [f64; 5],
    row_samples: usize,
    row_valid: bool,
    last_setpoint_change_s: f64,
    row_start_time_s: f64,
    dt: f64,
    events: Vec<RelearnEvent>,
    gain_history: Vec<(f64, [f64; 2])>,
    ebuf: [f64; 1],
    exploration: SinesTracker,
    last: Split,
    /// (P11, P12, P22) of the last accepted solve and the baseline RMS of ρ on its window.
    value: Option<([f64; 3], f64)>,
    recent: VecDeque<f64>,
    boost_until: f64,
    boost_factor: f64,
    after_detection: bool,
    detections: Vec<f64>,
    residuals: Vec<(f64, f64)>,
}

impl RelearningController {
    /// Builds the controller from the nominal decomposition, an initial gain and the schedule.
    pub fn new(
        dec: Decomposition,
        k0: [f64; 2],
        fast: FastLaw,
        schedule: Vec<(f64, f64)>,
        options: RelearnOptions,
        sample_time_s: f64,
    ) -> Result<Self, CompositeError> {
        Self::with_slow_law(dec, SlowLaw::Gain(k0), fast, schedule, options, sample_time_s)
    }

    /// [`Self::new`] for any slow law; re-learning (`options.enabled`) needs a gain law.
    pub fn with_slow_law(
        dec: Decomposition,
        slow: SlowLaw,
        fast: FastLaw,
        schedule: Vec<(f64, f64)>,
        options: RelearnOptions,
        sample_time_s: f64,
    ) -> Result<Self, CompositeError> {
        let per_row = options.validate(sample_time_s)?;
        let k0 = match slow {
            SlowLaw::Gain(k) => k,
            SlowLaw::Fuzzy(_) if options.enabled => {
                return Err(CompositeError::InvalidParameter {
                    name: "relearning.enabled",
                    value: 1.0,
                    expected: "a slow law with a gain to re-learn (the fuzzy law has none)",
                });
            }
            SlowLaw::Fuzzy(_) => [f64::NAN; 2],
        };
        let first = schedule.first().map_or(0.0, |s| s.1);
        let inner = CompositeController::new(dec, slow, fast, first, None)?;
        Ok(Self {
            inner,
            schedule,
            per_row,
            k: k0,
            window: VecDeque::with_capacity(options.window_rows + 1),
            rows_since_solve: 0,
            prev: None,
            row_start: None,
            row_ints: [0.0; 5],
            row_samples: 0,
            row_valid: true,
            last_setpoint_change_s: 0.0,
            row_start_time_s: 0.0,
            dt: sample_time_s,
            events: vec![],
            gain_history: vec![(0.0, k0)],
            ebuf: [0.0],
            exploration: SinesTracker::new(options.exploration.clone()),
            last: Split::default(),
            value: None,
            recent: VecDeque::new(),
            boost_until: f64::NEG_INFINITY,
            boost_factor: {
                let total =
                    options.exploration.amplitude_per_term * options.exploration.frequencies_rad_s.first().map_or(0, Vec::len) as f64;
                if total > 0.0 { options.detection.boost_amplitude_n_m / total } else { 0.0 }
            },
            after_detection: false,
            detections: vec![],
            residuals: vec![],
            options,
        })
    }

    /// The parts of the last control (τ^s with the exploration, τ^f, s).
    pub fn last_split(&self) -> Split {
        self.last
    }

    /// The slow law in force.
    pub fn slow(&self) -> SlowLaw {
        self.inner.slow()
    }

    /// Times of the detected changes.
    pub fn detections(&self) -> &[f64] {
        &self.detections
    }

    /// (time, ρ/baseline) of every row checked by the detector.
    pub fn detection_statistic(&self) -> &[(f64, f64)] {
        &self.residuals
    }

    /// The relative Bellman residual ρ of a row under (P, K) (see [`ChangeDetection`]).
    fn bellman(&self, p: &[f64; 3], row: &Row) -> f64 {
        let k = self.k;
        let (q, r) = (self.options.q, self.options.r);
        let quad = |x: &[f64; 2]| p[0] * x[0] * x[0] + 2.0 * p[1] * x[0] * x[1] + p[2] * x[1] * x[1];
        let d = quad(&row.x1) - quad(&row.x0);
        let i = &row.ints; // ∫x1², ∫x1x2, ∫x2², ∫x1u, ∫x2u
        let xqx = q[0] * i[0] + q[1] * i[2];
        let xkrkx = r * (k[0] * k[0] * i[0] + 2.0 * k[0] * k[1] * i[1] + k[1] * k[1] * i[2]);
        let urkx = r * (k[0] * i[3] + k[1] * i[4]);
        let res = d + xqx - xkrkx - 2.0 * urkx;
        let scale = d.abs() + xqx.abs() + xkrkx.abs() + 2.0 * urkx.abs();
        if scale > 0.0 { res / scale } else { 0.0 }
    }

    /// Checks a new row against the value of the gain in force; true on a detected change.
    fn detect(&mut self, t: f64, row: &Row) -> bool {
        let opts = self.options.detection;
        let Some((p, baseline)) = self.value.filter(|_| opts.enabled) else { return false };
        let z = self.bellman(&p, row).abs() / baseline;
        self.residuals.push((t, z));
        self.recent.push_back(z);
        if self.recent.len() > opts.rows.max(1) {
            self.recent.pop_front();
        }
        self.recent.len() == opts.rows.max(1) && self.recent.iter().sum::<f64>() / self.recent.len() as f64 > opts.threshold
    }

    /// The re-solve events.
    pub fn events(&self) -> &[RelearnEvent] {
        &self.events
    }
    /// (time, gain) each time the gain changed, starting with the initial one.
    pub fn gain_history(&self) -> &[(f64, [f64; 2])] {
        &self.gain_history
    }

    fn setpoint_at(&self, t: f64) -> f64 {
        self.schedule.iter().rev().find(|s| s.0 <= t + 1e-12).map_or(0.0, |s| s.1)
    }

    fn solve(&mut self, t: f64) {
        let rows: Vec<&Row> = self.window.iter().collect();
        let x0: Vec<f64> = rows.iter().flat_map(|r| r.x0).collect();
        let x1: Vec<f64> = rows.iter().flat_map(|r| r.x1).collect();
        let ints: Vec<f64> = rows.iter().flat_map(|r| r.ints).collect();
        let mut event = RelearnEvent {
            time_s: t,
            k_before: self.k,
            k_learned: None,
            accepted: false,
            reason: String::new(),
            rank: 0,
            k_lqr_current: [f64::NAN; 2],
            error_before: f64::NAN,
            error_learned: f64::NAN,
        };
        let q = mat_from_row_major(&[self.options.q[0], 0.0, 0.0, self.options.q[1]], 2, 2);
        let r = mat_from_row_major(&[self.options.r], 1, 1);
        let k0 = mat_from_row_major(&self.k, 1, 2);
        let result = RadpData::from_interval_rows(2, 1, &x0, &x1, &ints)
            .and_then(|d| radp(&d, q.as_ref(), r.as_ref(), k0.as_ref(), &self.options.radp));
        match result {
            Err(e) => {
                if let adp::AdpError::InsufficientExcitation { rank, .. } = e {
                    event.rank = rank;
                }
                event.reason = e.to_string();
            }
            Ok(res) => {
                let kn = [res.K()[(0, 0)], res.K()[(0, 1)]];
                event.k_learned = Some(kn);
                event.rank = res.rank;
                let p = res.P();
                let pd = p[(0, 0)] > 0.0 && p[(0, 0)] * p[(1, 1)] - p[(0, 1)] * p[(1, 0)] > 0.0;
                let change = crate::relative_gain_error(kn, self.k);
                if !pd {
                    event.reason = "learned P is not positive definite".into();
                } else if !(kn[0] > 0.0 && kn[1] > 0.0) {
                    event.reason = "learned gain is not positive".into();
                } else if !(change <= self.options.max_relative_change) {
                    event.reason = format!("outlier: relative change {change:.3} above {}", self.options.max_relative_change);
                } else {
                    event.accepted = true;
                    event.reason = format!("accepted (relative change {change:.2e})");
                    self.k = kn;
                    self.inner.set_slow(SlowLaw::Gain(kn));
                    self.gain_history.push((t, kn));
                    let pv = [p[(0, 0)], 0.5 * (p[(0, 1)] + p[(1, 0)]), p[(1, 1)]];
                    let n = self.window.len().max(1) as f64;
                    let rms = (self.window.iter().map(|row| self.bellman(&pv, row).powi(2)).sum::<f64>() / n).sqrt();
                    self.value = Some((pv, rms.max(1e-9)));
                    self.recent.clear();
                    self.after_detection = false;
                }
            }
        }
        tracing::debug!(time = t, accepted = event.accepted, reason = %event.reason, "RADP re-solve");
        self.events.push(event);
    }
}

impl Controller for RelearningController {
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        let n = self.inner.decomposition().n_modes();
        let sp = self.setpoint_at(t);
        self.inner.set_setpoint(sp);
        let xs = [x[0] - sp, x[n + 1]];
        // Close the previous sample interval of the running row.
        if let Some((px, pu, psp)) = self.prev {
            if psp != sp {
                self.row_valid = false;
                self.last_setpoint_change_s = t;
            }
            let mut g0 = [0.0; 5];
            let mut g1 = [0.0; 5];
            write_integrand(&px, &[pu], &mut g0);
            // The held input pu acts over the whole interval, at both ends.
            write_integrand(&[x[0] - psp, x[n + 1]], &[pu], &mut g1);
            for c in 0..integrand_len(2, 1) {
                self.row_ints[c] += 0.5 * self.dt * (g0[c] + g1[c]);
            }
            self.row_samples += 1;
            if self.row_samples == self.per_row {
                let guarded = self.row_start_time_s < self.last_setpoint_change_s + self.options.guard_after_setpoint_s;
                if self.row_valid
                    && !guarded
                    && self.options.enabled
                    && let Some(start) = self.row_start
                {
                    let row = Row { x0: start, x1: [x[0] - psp, x[n + 1]], ints: self.row_ints };
                    if self.detect(t, &row) {
                        // A change: never learn from a window that straddles it.
                        self.detections.push(t);
                        self.window.clear();
                        self.rows_since_solve = 0;
                        self.value = None;
                        self.recent.clear();
                        self.after_detection = true;
                        self.boost_until = t + self.options.detection.boost_duration_s;
                        tracing::debug!(time = t, "payload change detected");
                    } else {
                        self.window.push_back(row);
                    }
                    if self.window.len() > self.options.window_rows {
                        self.window.pop_front();
                    }
                    self.rows_since_solve += 1;
                }
                self.row_start = Some(xs);
                self.row_start_time_s = t;
                self.row_ints = [0.0; 5];
                self.row_samples = 0;
                self.row_valid = true;
                let enough = if self.after_detection {
                    self.window.len() >= self.options.detection.min_rows.max(adp::radp::n_quadratic(2) + 2)
                } else {
                    self.window.len() == self.options.window_rows
                };
                if self.options.enabled && enough && self.rows_since_solve >= self.options.resolve_every_rows.min(self.window.len()) {
                    self.rows_since_solve = 0;
                    self.solve(t);
                }
            }
        } else {
            self.row_start = Some(xs);
        }
        let parts = self.inner.evaluate(t, x);
        self.exploration.eval(t, &mut self.ebuf);
        if t < self.boost_until {
            self.ebuf[0] *= self.boost_factor;
        }
        self.last = Split { slow: parts.slow + self.ebuf[0], ..parts };
        u[0] = self.last.slow + parts.fast;
        self.prev = Some((xs, u[0], sp));
    }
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
    pub gain_history: Vec<(f64, [f64; 2])>,
    /// Every re-solve, with the LQR gain of the payload in force.
    pub events: Vec<RelearnEvent>,
    /// Times of the changes the detector found.
    pub detections: Vec<f64>,
    /// (time, ρ/baseline) of every row the detector checked.
    pub detection_statistic: Vec<(f64, f64)>,
    /// Per setpoint step: (step time, settling time after it \[s\] (NaN if not settled before the
    /// next step), overshoot \[%\]).
    pub steps: Vec<(f64, f64, f64)>,
    /// The gain in force at the end and its error against the final payload's LQR gain.
    pub final_gain: [f64; 2],
    /// ‖K_final − K_lqr(final payload)‖/‖K_lqr‖.
    pub final_gain_error: f64,
    /// Gain in force just before each switch and at the end, with its error against the LQR gain
    /// of the payload it was controlling: (time, K, error).
    pub gain_checks: Vec<(f64, [f64; 2], f64)>,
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
    let mut actuated_last = 0.0;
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
    let n = model.n_modes();
    let (mut times, mut theta, mut tip, mut torque, mut vib) = (vec![], vec![], vec![], vec![], vec![]);
    let mut q: Vec<Vec<f64>> = vec![vec![]; n];
    let (mut torque_slow, mut torque_fast, mut sliding, mut payload) = (vec![], vec![], vec![], vec![]);
    let mut torque_full = vec![];
    let mut lqr_at = vec![];
    let mut noise_seed = scenario.noise_seed.wrapping_add(1);
    for (seg, w) in bounds.windows(2).enumerate() {
        let arm = scenario.arm_at(w[0]);
        if seg > 0 {
            let new = ArmModel::new(&ArmParams::new(arm.clone())?)?;
            let q = new.project_deflection(&model, &x[1..=n])?;
            let qd = new.project_deflection(&model, &x[n + 2..])?;
            let mut xn = vec![0.0; 2 * (n + 1)];
            xn[0] = x[0];
            xn[n + 1] = x[n + 1];
            xn[1..=n].copy_from_slice(&q);
            xn[n + 2..].copy_from_slice(&qd);
            x = xn;
            model = new;
            // The design model keeps its t = 0 payload; the truth's modes moved with the payload.
            if let Some(d) = scenario.design_arm.as_ref().filter(|d| d.n_modes != n) {
                let dm = ArmModel::new(&ArmParams::new(d.clone())?)?;
                ctrl.set_map(Some(crate::projection::Projection::new(&dm, &model)?));
            }
        }
        lqr_at.push((w[0], crate::lqr_gain(&arm, options.q, options.r)?));
        let sim = SimOptions {
            sample_time_s: scenario.sample_time_s,
            horizon_s: w[1] - w[0],
            start_time_s: w[0],
            record_every: scenario.record_every,
            integrator: scenario.integrator,
            ..Default::default()
        };
        let mut parts = vec![];
        let mut calls = 0usize;
        let mut act = Actuated::new(&mut ctrl, scenario.actuator, scenario.sample_time_s);
        act.set_last(actuated_last);
        let mut noisy = Noisy::new(&mut act, scenario.sensor(), noise_seed, n, false);
        let mut wrapped = |t: f64, x: &[f64], u: &mut [f64]| {
            noisy.control(t, x, u);
            if calls.is_multiple_of(scenario.record_every) {
                parts.push(noisy.inner.inner.inner.last_split());
            }
            calls += 1;
            torque_full.push(u[0]);
        };
        let traj = simulate_arm(&model, &scenario.disturbance, &mut wrapped, None, &x, &sim)?;
        actuated_last = act.last();
        noise_seed = noise_seed.wrapping_add(1);
        // The last record repeats the final held input, as the trajectory's inputs do.
        let last = ctrl.inner.last_split();
        parts.resize(traj.len(), last);
        let truth = Decomposition::new(&model)?;
        let phi_tip = model.integrals().phi_tip.clone();
        let skip = usize::from(seg > 0);
        for k in skip..traj.len() {
            let xk = traj.state(k);
            times.push(traj.times[k]);
            theta.push(xk[0]);
            for (i, qi) in q.iter_mut().enumerate() {
                qi.push(xk[1 + i]);
            }
            tip.push(model.tip_deflection(xk)?);
            torque.push(traj.input(k)[0]);
            torque_slow.push(parts[k].slow);
            torque_fast.push(parts[k].fast);
            sliding.push(parts[k].s);
            payload.push(arm.payload_kg);
            // Vibration: q minus the true quasi-static deflection under the applied slow torque.
            let zs = truth.quasi_steady_z(parts[k].slow, xk[n + 1])?;
            vib.push((0..n).map(|i| phi_tip[i] * (xk[1 + i] - truth.epsilon() * zs[i])).sum());
        }
        x = traj.final_state().to_vec();
    }
    let lqr_of = |t: f64| lqr_at.iter().rev().find(|(s, _)| *s <= t + 1e-12).map_or(lqr_at[0].1, |(_, k)| *k);
    let mut events = ctrl.inner.events().to_vec();
    for e in &mut events {
        e.k_lqr_current = lqr_of(e.time_s);
        e.error_before = crate::relative_gain_error(e.k_before, e.k_lqr_current);
        e.error_learned = e.k_learned.map_or(f64::NAN, |k| crate::relative_gain_error(k, e.k_lqr_current));
    }
    let history = ctrl.inner.gain_history().to_vec();
    let detections = ctrl.inner.detections().to_vec();
    let detection_statistic = ctrl.inner.detection_statistic().to_vec();
    let gain_at = |t: f64| history.iter().rev().find(|(s, _)| *s <= t).map_or(k0, |(_, k)| *k);
    let mut gain_checks = vec![];
    for &tc in scenario.switches.iter().map(|s| &s.time_s).chain(std::iter::once(&scenario.horizon_s)) {
        let k = gain_at(tc - 1e-9);
        gain_checks.push((tc, k, crate::relative_gain_error(k, lqr_of(tc - 1e-9))));
    }
    let setpoint: Vec<f64> = times.iter().map(|&t| scenario.setpoint_at(t)).collect();
    let gain: Vec<[f64; 2]> = times.iter().map(|&t| gain_at(t)).collect();
    let mut steps = vec![];
    let mut prev_sp = 0.0;
    for (i, &(ts, sp)) in scenario.setpoints.iter().enumerate() {
        let end = scenario.setpoints.get(i + 1).map_or(scenario.horizon_s, |s| s.0);
        let step = sp - prev_sp;
        prev_sp = sp;
        if step == 0.0 {
            continue;
        }
        let idx: Vec<usize> = (0..times.len()).filter(|&k| times[k] >= ts && times[k] < end).collect();
        let band = 0.02 * step.abs();
        let last_out = idx.iter().rposition(|&k| (theta[k] - sp).abs() > band);
        let settling = match last_out {
            None => 0.0,
            Some(j) if j + 1 < idx.len() => times[idx[j + 1]] - ts,
            Some(_) => f64::NAN,
        };
        let over = idx.iter().map(|&k| (theta[k] - sp) * step.signum()).fold(0.0f64, f64::max);
        steps.push((ts, settling, 100.0 * over / step.abs()));
    }
    let final_setpoint = scenario.setpoints.last().map_or(0.0, |s| s.1);
    let metrics = metrics::compute(&times, &theta, &tip, &vib, &torque_full, scenario.sample_time_s, first_hz, final_setpoint);
    let final_gain = gain_at(scenario.horizon_s);
    let final_gain_error = crate::relative_gain_error(final_gain, lqr_of(scenario.horizon_s));
    Ok(VaryingResult {
        times,
        theta,
        setpoint,
        q,
        tip,
        torque,
        torque_slow,
        torque_fast,
        sliding,
        payload,
        gain,
        metrics,
        gain_history: history,
        events,
        detections,
        detection_statistic,
        steps,
        final_gain,
        final_gain_error,
        gain_checks,
    })
}

/// Whole-run measures of how well the slow gain in force follows the payload in force
/// (every recorded sample, not chosen instants).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Adaptation {
    /// ‖K(t) − K_lqr(payload(t))‖/‖K_lqr‖ at each recorded sample.
    pub error: Vec<f64>,
    /// ∫ error dt over the run \[s\] (trapezoidal rule on the recorded samples).
    pub integral_s: f64,
    /// Share of the run's duration with error ≤ 1 %.
    pub share_within_1_percent: f64,
    /// Largest error over the run.
    pub max_error: f64,
    /// Per payload switch: the time after it from which the error stays ≤ 1 % until the next
    /// switch (0 if it never exceeds 1 %, NaN if it is above 1 % at the segment's end) \[s\].
    pub recovery_s: Vec<f64>,
}

/// The [`Adaptation`] of a run of `scenario` with LQ weights (q, r).
pub fn adaptation(result: &VaryingResult, scenario: &VaryingScenario, q: [f64; 2], r: f64) -> Result<Adaptation, CompositeError> {
    let mut lqr: Vec<(f64, [f64; 2])> = vec![];
    let mut error = Vec::with_capacity(result.times.len());
    for (k, &t) in result.times.iter().enumerate() {
        let p = result.payload[k];
        let kl = match lqr.iter().find(|(m, _)| *m == p) {
            Some((_, kl)) => *kl,
            None => {
                let kl = crate::lqr_gain(&scenario.arm_at(t), q, r)?;
                lqr.push((p, kl));
                kl
            }
        };
        error.push(crate::relative_gain_error(result.gain[k], kl));
    }
    let t = &result.times;
    let (mut integral, mut within, mut total) = (0.0, 0.0, 0.0);
    for k in 1..t.len() {
        let dt = t[k] - t[k - 1];
        integral += 0.5 * dt * (error[k] + error[k - 1]);
        total += dt;
        if error[k - 1] <= 0.01 {
            within += dt;
        }
    }
    let mut bounds: Vec<f64> = scenario.switches.iter().map(|s| s.time_s).collect();
    bounds.push(scenario.horizon_s + 1.0);
    let recovery_s = bounds
        .windows(2)
        .map(|w| {
            let idx: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= w[0] && t[k] < w[1]).collect();
            match idx.iter().rposition(|&k| error[k] > 0.01) {
                None => 0.0,
                Some(j) if j + 1 < idx.len() => t[idx[j + 1]] - w[0],
                Some(_) => f64::NAN,
            }
        })
        .collect();
    Ok(Adaptation {
        integral_s: integral,
        share_within_1_percent: if total > 0.0 { within / total } else { 0.0 },
        max_error: error.iter().fold(0.0f64, |m, e| m.max(*e)),
        recovery_s,
        error,
    })
}

/// The longest stretch \[s\] during which `a`'s error exceeds `b`'s by more than `margin`
/// (both on the same recorded times).
pub fn longest_excess_s(times: &[f64], a: &Adaptation, b: &Adaptation, margin: f64) -> f64 {
    let (mut best, mut start) = (0.0f64, None);
    for (k, &t) in times.iter().enumerate() {
        let worse = a.error[k] > b.error[k] + margin;
        match (worse, start) {
            (true, None) => start = Some(t),
            (false, Some(s)) => {
                best = best.max(t - s);
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some(&end)) = (start, times.last()) {
        best = best.max(end - s);
    }
    best
}

/// The whole-run comparison of re-learning (`on`) and the fixed gain (`off`) as a markdown
/// table (what `docs/figures/varying.md` and the README show).
pub fn adaptation_table(horizon_s: f64, on: &Adaptation, off: &Adaptation, longest_excess_s: f64) -> String {
    let rec = |v: &[f64]| {
        v.iter().map(|x| if x.is_finite() { format!("{x:.2}") } else { "not within the segment".into() }).collect::<Vec<_>>().join(" / ")
    };
    format!(
        "Whole-run adaptation of the grasp/release run ({horizon_s} s, every recorded sample; `cargo xtask figures`).\n\n| | re-learning | fixed gain |\n|---|---|---|\n| ∫ gain error dt [% s] | {:.1} | {:.1} |\n| share of the run within 1 % | {:.1} % | {:.1} % |\n| largest gain error | {:.2} % | {:.2} % |\n| from each switch until within 1 % for good [s] | {} | {} |\n| longest stretch with re-learning > 1 % worse than fixed [s] | {longest_excess_s:.2} | |\n",
        100.0 * on.integral_s,
        100.0 * off.integral_s,
        100.0 * on.share_within_1_percent,
        100.0 * off.share_within_1_percent,
        100.0 * on.max_error,
        100.0 * off.max_error,
        rec(&on.recovery_s),
        rec(&off.recovery_s),
    )
}
