//! The re-learning controller: the composite law with its slow gain re-learned by RADP on a
//! sliding window, the change detector and the gain library.

use super::{
    Decision, DetectionSample, GainChange, RelearnEvent, RelearnOptions, Row, RowAccumulator, SlowCoordinate, SlowRow, bellman_terms,
    identify_coupling, merged_rho, write_moments,
};
use crate::CompositeError;
use crate::controller::{CompositeController, FastLaw, SlowLaw, Split};
use crate::schedule::in_force;
use adp::mat_from_row_major;
use adp::radp::{FilterState, RadpData, SinesTracker, SumOfSines, radp};
use flex_model::sim::Controller;
use sp_decompose::Decomposition;
use std::collections::VecDeque;

/// Where the re-learning stands.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// The sliding window, re-solved every `resolve_every_rows` once full.
    Steady,
    /// After a detected change, before a gain is accepted: re-solved at every new row once the
    /// window holds `min_rows`; a candidate must agree with the previous one.
    Searching {
        /// The previous admissible candidate.
        candidate: Option<[f64; 2]>,
    },
    /// After the first accepted gain of a change, while the window grows to full length:
    /// re-solved every `resolve_every_rows`; a solve is accepted when it agrees with the
    /// previous one (a short window's solves wander, measured: 0.07 % then 2.3 % a second later).
    Growing {
        /// The previous solve (the gain accepted last, at first).
        candidate: Option<[f64; 2]>,
    },
}

/// An accepted gain with its learned value function and the residual scale of its window.
#[derive(Debug, Clone, PartialEq)]
struct Value {
    /// (P11, P12, P22).
    p: [f64; 3],
    k: [f64; 2],
    /// The c of ψ = θ + cᵀq its rows were formed with.
    c: Vec<f64>,
    /// The largest relative residual of `rows` merged rows over the accepted window, floored at
    /// `min_baseline`.
    baseline: f64,
}

/// The composite controller with online RADP re-learning of its slow gain.
///
/// Every sample it filters the measured state z = [θ, q, θ̇, q̇] and the input alike
/// (`RelearnOptions::filter`) and accumulates, by the trapezoidal rule at the sample rate, the
/// moments ∫zzᵀ, ∫z u, ∫u; every `interval_s` it closes a data row (rows that span a setpoint
/// change are dropped, since x^s jumps there, and so are rows in a guard time after it). At each
/// re-solve the rows are projected onto x = [ψ − θ_d, ψ̇], ψ = θ + cᵀq (`SlowCoordinate`), and
/// RADP runs from the current gain: once the window holds `window_rows` rows every
/// `resolve_every_rows` new rows, and after a detected change as [`ChangeDetection`](super::ChangeDetection) describes.
/// Rule: the new gain is taken if RADP converged with the rank condition met, the learned P is
/// positive definite, both gains are positive (necessary for the slow double integrator to be
/// stabilised), it moved by at most `max_relative_change` and, after a change, it agrees with the
/// previous solve to `confirm_tolerance`; otherwise the old gain is kept and the event records why.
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
    /// Whether a sample has been seen (the data start at the first).
    started: bool,
    /// The data state z = [θ, q, θ̇, q̇] (filtered) at the previous sample, its filtered input,
    /// the input held from it, and θ_d in force at it.
    prev_z: Vec<f64>,
    prev_uf: f64,
    prev_input: f64,
    prev_sp: f64,
    /// Scratch: the raw z of this sample, z with θ_d subtracted, and the moments at the
    /// interval's two ends (with the θ_d the end moments were formed with).
    z_raw: Vec<f64>,
    z_shifted: Vec<f64>,
    g0: Vec<f64>,
    g1: Vec<f64>,
    g1_setpoint: f64,
    /// c of the data angle ψ = θ + cᵀq in force (the design arm's, or identified; zero: θ).
    c: Vec<f64>,
    /// The design arm's c.
    design_c: Vec<f64>,
    row: RowAccumulator,
    filter: Option<FilterState>,
    last_setpoint_change_s: f64,
    dt: f64,
    events: Vec<RelearnEvent>,
    gain_history: Vec<GainChange>,
    ebuf: [f64; 1],
    exploration: SinesTracker,
    last: Split,
    failure: Option<CompositeError>,
    /// The value of the last accepted solve (the detector's reference).
    value: Option<Value>,
    /// (residual, scale) of the newest rows under `value`.
    recent: VecDeque<(f64, f64)>,
    /// The values of the gains accepted before each detected change (and the first), for
    /// recall when the arm returns to a load it has carried.
    library: Vec<Value>,
    /// When the last boost began (−∞: none).
    boost_start: f64,
    boost: SinesTracker,
    phase: Phase,
    /// Whether the stored gains were tried since the last detection.
    recalled: bool,
    detections: Vec<f64>,
    residuals: Vec<DetectionSample>,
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
        if options.exploration.channels() != 1 {
            return Err(CompositeError::InvalidParameter {
                name: "relearning exploration channels",
                value: options.exploration.channels() as f64,
                expected: "1 (one actuator)",
            });
        }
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
        let n = dec.n_modes();
        let nz = 2 * n + 2;
        let moments = nz * (nz + 1) / 2 + nz + 1;
        let c = match options.slow_coordinate {
            SlowCoordinate::Hub => vec![0.0; n],
            SlowCoordinate::RigidBody | SlowCoordinate::Identified => dec.rigid_body_coupling().iter().copied().collect(),
        };
        let inner = CompositeController::new(dec, slow, fast, first, None)?;
        Ok(Self {
            inner,
            schedule,
            per_row,
            k: k0,
            window: VecDeque::with_capacity(options.window_rows + 1),
            rows_since_solve: 0,
            started: false,
            prev_z: vec![0.0; nz],
            prev_uf: 0.0,
            prev_input: 0.0,
            prev_sp: 0.0,
            z_raw: vec![0.0; nz],
            z_shifted: vec![0.0; nz],
            g0: vec![0.0; moments],
            g1: vec![0.0; moments],
            g1_setpoint: f64::NAN,
            design_c: c.clone(),
            c,
            row: RowAccumulator::default(),
            filter: match options.filter {
                Some(f) => Some(FilterState::new(f, &vec![0.0; nz], &[0.0])?),
                None => None,
            },
            last_setpoint_change_s: 0.0,
            dt: sample_time_s,
            events: vec![],
            gain_history: vec![GainChange { time_s: 0.0, k: k0 }],
            ebuf: [0.0],
            exploration: SinesTracker::new(options.exploration.clone())?,
            last: Split::default(),
            failure: None,
            value: None,
            recent: VecDeque::new(),
            library: vec![],
            boost_start: f64::NEG_INFINITY,
            boost: {
                let d = options.detection;
                SinesTracker::new(SumOfSines::multisine(
                    d.boost_terms,
                    d.boost_amplitude_n_m,
                    d.boost_freq_min_rad_s,
                    d.boost_freq_max_rad_s,
                ))?
            },
            phase: Phase::Steady,
            recalled: false,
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
    pub fn detection_statistic(&self) -> &[DetectionSample] {
        &self.residuals
    }

    /// The value of (P, K) on the accepted window, with its baseline: the largest relative
    /// residual of every run of `rows` consecutive rows, floored at `min_baseline`.
    fn value_of(&self, p: [f64; 3], k: [f64; 2]) -> Value {
        let n = self.options.detection.rows.max(1);
        let c = self.c.clone();
        let terms: Vec<(f64, f64)> = self.window.iter().map(|row| bellman_terms(self.options.weights, &p, &k, &row.project(&c))).collect();
        let rhos: Vec<f64> = terms.windows(n.min(terms.len()).max(1)).map(|w| merged_rho(w.iter().copied())).collect();
        // The largest, not the RMS: the window mixes rows at rest and in motion, whose relative
        // residuals differ by the slow model's mismatch; with the RMS, data at rest after a
        // window with a step raised a false alarm (multi-step run, 76 s; measured).
        let largest = rhos.iter().copied().fold(0.0f64, f64::max);
        Value { p, k, c, baseline: largest.max(self.options.detection.min_baseline) }
    }

    /// Checks a new row against the value of the gain in force; true on a detected change.
    /// Runs only on the value of a full window (phase Steady): a value learned from the short
    /// window after a change fits its own data better than data of another kind (a step after
    /// data at rest), so its in-sample baseline would raise false alarms.
    fn detect(&mut self, t: f64, row: &Row) -> bool {
        let opts = self.options.detection;
        let Some(v) = self.value.as_ref().filter(|_| opts.enabled && self.phase == Phase::Steady) else { return false };
        let terms = bellman_terms(self.options.weights, &v.p, &v.k, &row.project(&v.c));
        let baseline = v.baseline;
        self.recent.push_back(terms);
        if self.recent.len() > opts.rows.max(1) {
            self.recent.pop_front();
        }
        if self.recent.len() < opts.rows.max(1) {
            return false;
        }
        let z = merged_rho(self.recent.iter().copied()) / baseline;
        self.residuals.push(DetectionSample { time_s: t, ratio: z });
        z > opts.threshold
    }

    /// After a detection, once `rows` rows are in: the stored gain whose value fits them best
    /// (smallest merged relative Bellman residual; the gain in force before the change is
    /// among them) takes over at once, until a gain learned from the new data is accepted.
    fn recall(&mut self, t: f64) {
        let n = self.options.detection.rows.max(1);
        if self.library.is_empty() || self.window.len() < n {
            return;
        }
        let rows: Vec<&Row> = self.window.iter().rev().take(n).collect();
        let w = self.options.weights;
        let fit = |v: &Value| merged_rho(rows.iter().map(|row| bellman_terms(w, &v.p, &v.k, &row.project(&v.c))));
        let Some((rho, v)) = self.library.iter().map(|v| (fit(v), v.clone())).min_by(|a, b| a.0.total_cmp(&b.0)) else { return };
        // No hysteresis: measured, the fit of the gain in force over the best one's was 1.6 and
        // 6 on true changes and 10 after the one false alarm of the shipped runs (multi-step,
        // 76 s), so no factor separates them.
        let current = self.library.iter().find(|w| w.k == self.k).map_or(f64::NAN, fit);
        let mut event = RelearnEvent {
            time_s: t,
            k_before: self.k,
            k_learned: Some(v.k),
            decision: Decision::Recalled { relative_residual: rho, in_force_residual: current, switched: false },
            rank: 0,
            k_lqr_current: [f64::NAN; 2],
            error_before: f64::NAN,
            error_learned: f64::NAN,
        };
        // A stored gain is a gain that was accepted, finite: the controller takes it.
        if v.k != self.k && self.inner.set_slow(SlowLaw::Gain(v.k)).is_ok() {
            event.decision = Decision::Recalled { relative_residual: rho, in_force_residual: current, switched: true };
            self.k = v.k;
            self.gain_history.push(GainChange { time_s: t, k: v.k });
        }
        self.events.push(event);
    }

    /// The re-solve events.
    pub fn events(&self) -> &[RelearnEvent] {
        &self.events
    }
    /// (time, gain) each time the gain changed, starting with the initial one.
    pub fn gain_history(&self) -> &[GainChange] {
        &self.gain_history
    }

    fn setpoint_at(&self, t: f64) -> f64 {
        in_force(&self.schedule, |s| s.0, t).map_or(0.0, |s| s.1)
    }

    /// A completed data row: checked by the detector, then added to the window.
    fn close_row(&mut self, t: f64, row: Row) {
        if self.detect(t, &row) {
            // A change, somewhere in the merged rows that raised the alarm: rows are kept only
            // from the data filter's settling time after the oldest of them (the filter's
            // memory of the old plant; none without a filter), so no window straddles a
            // detected change.
            let n = self.options.detection.rows.max(1);
            // The oldest of the other n − 1 merged rows (fewer if the window is shorter).
            let oldest = if n > 1 { self.window.get(self.window.len().saturating_sub(n - 1)) } else { None };
            let change_s = oldest.map_or(row.t0, |r| r.t0);
            let settle = self.filter.as_ref().map_or(0.0, |f| f.filter().settling_time_s(1e-2));
            self.detections.push(t);
            if let Some(v) = self.value.take() {
                // One entry per load: a gain within 1 % of a stored one replaces it.
                self.library.retain(|w| crate::scenario::gain_error(w.k, v.k) > 1e-2);
                self.library.push(v);
            }
            let old = std::mem::take(&mut self.window);
            self.window.extend(old.into_iter().filter(|r| r.t0 >= change_s + settle));
            if row.t0 >= change_s + settle {
                self.window.push_back(row);
            }
            self.recalled = false;
            self.rows_since_solve = self.window.len();
            self.recent.clear();
            self.phase = Phase::Searching { candidate: None };
            self.boost_start = t;
            tracing::debug!(time = t, change_s, kept = self.window.len(), "payload change detected");
        } else {
            self.window.push_back(row);
        }
        if self.window.len() > self.options.window_rows {
            self.window.pop_front();
        }
        self.rows_since_solve += 1;
    }

    /// After each row boundary: the recall after a detection, the phase, and a re-solve when due.
    fn after_row(&mut self, t: f64) {
        if matches!(self.phase, Phase::Searching { .. }) && !self.recalled && self.window.len() >= self.options.detection.rows.max(1) {
            self.recalled = true;
            self.recall(t);
        }
        let full = self.window.len() == self.options.window_rows;
        if full && matches!(self.phase, Phase::Growing { .. }) {
            self.phase = Phase::Steady;
        }
        // A window shorter than min_rows re-solves once it is full.
        let min_rows = self.options.detection.min_rows.min(self.options.window_rows).max(adp::radp::n_quadratic(2) + 2);
        let (enough, every) = match self.phase {
            Phase::Steady => (full, self.options.resolve_every_rows.min(self.window.len())),
            // Re-learn as soon as the data allow.
            Phase::Searching { .. } => (self.window.len() >= min_rows, 1),
            Phase::Growing { .. } => (true, self.options.resolve_every_rows),
        };
        if enough && self.rows_since_solve >= every {
            self.rows_since_solve = 0;
            self.solve(t);
        }
    }

    fn solve(&mut self, t: f64) {
        if self.options.slow_coordinate == SlowCoordinate::Identified
            && let Some(c) = identify_coupling(&self.window, &self.design_c)
        {
            self.c = c;
        }
        let rows: Vec<SlowRow> = self.window.iter().map(|r| r.project(&self.c)).collect();
        let x0: Vec<f64> = rows.iter().flat_map(|r| r.x0).collect();
        let x1: Vec<f64> = rows.iter().flat_map(|r| r.x1).collect();
        let ints: Vec<f64> = rows.iter().flat_map(|r| r.ints).collect();
        let mut event = RelearnEvent {
            time_s: t,
            k_before: self.k,
            k_learned: None,
            decision: Decision::SolverError { message: String::new() },
            rank: 0,
            k_lqr_current: [f64::NAN; 2],
            error_before: f64::NAN,
            error_learned: f64::NAN,
        };
        let (q, r) = (self.options.weights.q_matrix(), self.options.weights.r_matrix());
        let k0 = mat_from_row_major(&self.k, 1, 2);
        let result = RadpData::from_interval_rows(2, 1, &x0, &x1, &ints)
            .and_then(|d| radp(&d, q.as_ref(), r.as_ref(), k0.as_ref(), &self.options.radp));
        match result {
            Err(e) => {
                event.decision = match e {
                    adp::AdpError::InsufficientExcitation { rank, required, .. } => {
                        event.rank = rank;
                        Decision::InsufficientExcitation { rank, required }
                    }
                    adp::AdpError::DataMismatch { relative_residual, bound } => Decision::DataMismatch { relative_residual, bound },
                    other => Decision::SolverError { message: other.to_string() },
                };
            }
            Ok(res) => {
                let kn = [res.K()[(0, 0)], res.K()[(0, 1)]];
                event.k_learned = Some(kn);
                event.rank = res.rank;
                let p = res.P();
                let pd = p[(0, 0)] > 0.0 && p[(0, 0)] * p[(1, 1)] - p[(0, 1)] * p[(1, 0)] > 0.0;
                let change = crate::scenario::gain_error(kn, self.k);
                if !pd {
                    event.decision = Decision::NotPositiveDefinite;
                } else if !(kn[0] > 0.0 && kn[1] > 0.0) {
                    event.decision = Decision::GainNotPositive;
                } else if !(change <= self.options.max_relative_change) {
                    event.decision = Decision::Outlier { relative_change: change, bound: self.options.max_relative_change };
                } else if let Phase::Searching { candidate } | Phase::Growing { candidate } = self.phase
                    && !candidate.is_some_and(|c| crate::scenario::gain_error(kn, c) <= self.options.detection.confirm_tolerance)
                {
                    let d = candidate.map_or(f64::NAN, |c| crate::scenario::gain_error(kn, c));
                    event.decision = Decision::AwaitingConfirmation { distance: d, tolerance: self.options.detection.confirm_tolerance };
                    self.phase = match self.phase {
                        Phase::Growing { .. } => Phase::Growing { candidate: Some(kn) },
                        _ => Phase::Searching { candidate: Some(kn) },
                    };
                } else if let Err(e) = self.inner.set_slow(SlowLaw::Gain(kn)) {
                    event.decision = Decision::RefusedByController { message: e.to_string() };
                } else {
                    event.decision = Decision::Accepted { relative_change: change };
                    self.k = kn;
                    self.gain_history.push(GainChange { time_s: t, k: kn });
                    let pv = [p[(0, 0)], 0.5 * (p[(0, 1)] + p[(1, 0)]), p[(1, 1)]];
                    self.value = Some(self.value_of(pv, kn));
                    self.recent.clear();
                    if self.phase != Phase::Steady {
                        self.phase = Phase::Growing { candidate: Some(kn) };
                    }
                }
            }
        }
        tracing::debug!(time = t, accepted = event.decision.accepted(), decision = %event.decision, "RADP re-solve");
        self.events.push(event);
    }
}

impl Controller for RelearningController {
    /// The data of the sample just begun hold the applied torque, not the commanded one.
    fn applied(&mut self, u: &[f64]) {
        if let Some(&v) = u.first() {
            self.prev_input = v;
        }
    }

    /// A state of the wrong length, a non-finite state or time, or a `u` that is not of length
    /// 1 writes NaN into `u` and keeps the error for [`RelearningController::take_failure`]
    /// (the [`Controller`] interface cannot return it); nothing is learned from that sample.
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        if let Err(e) = self.control_checked(t, x, u) {
            u.iter_mut().for_each(|v| *v = f64::NAN);
            self.failure.get_or_insert(e);
        }
    }
}

impl RelearningController {
    /// The first error met by [`Controller::control`] since the last call (see there);
    /// [`run_varying`](super::run_varying) returns it in place of the simulator's divergence report.
    pub fn take_failure(&mut self) -> Option<CompositeError> {
        self.failure.take().or_else(|| self.inner.take_failure())
    }

    fn control_checked(&mut self, t: f64, x: &[f64], u: &mut [f64]) -> Result<(), CompositeError> {
        let n = self.inner.decomposition().n_modes();
        let nz = 2 * n + 2;
        if u.len() != 1 {
            return Err(CompositeError::InvalidParameter { name: "u (length)", value: u.len() as f64, expected: "1 (one actuator)" });
        }
        if !t.is_finite() {
            return Err(CompositeError::InvalidParameter { name: "t", value: t, expected: "a finite time" });
        }
        // The state's length and finiteness, checked before any data work.
        self.inner.decomposition().slow_state(x, 0.0, 0.0)?;
        let sp = self.setpoint_at(t);
        self.inner.set_setpoint(sp)?;
        // The data: only when re-learning (a fixed gain needs none).
        if self.options.enabled {
            self.accumulate(t, x, sp, nz)?;
        }
        self.prev_sp = sp;
        let parts = self.inner.evaluate(t, x)?;
        self.exploration.eval(t, &mut self.ebuf)?;
        let since = t - self.boost_start;
        let d = self.options.detection;
        if since >= 0.0 && since < d.boost_duration_s {
            // The tracking error bound: full boost up to half the bound, none at the bound.
            let err = (crate::state::one_link(x).hub_angle() - sp).abs() / d.boost_max_error_rad;
            let fade = (2.0 - 2.0 * err).clamp(0.0, 1.0);
            let mut b = [0.0];
            self.boost.eval(t, &mut b)?;
            self.ebuf[0] += d.envelope(since) * fade * b[0];
        }
        self.last = Split { slow: parts.slow + self.ebuf[0], ..parts };
        u[0] = self.last.slow + parts.fast;
        self.prev_input = u[0];
        Ok(())
    }

    /// Adds the sample (t, x) at setpoint `sp` to the running data row (the first `nz` states):
    /// closes the previous sample interval, and the row when it is full.
    fn accumulate(&mut self, t: f64, x: &[f64], sp: f64, nz: usize) -> Result<(), CompositeError> {
        self.z_raw.copy_from_slice(&x[..nz]);
        // Close the previous sample interval of the running row.
        if self.started {
            let psp = self.prev_sp;
            if psp != sp {
                self.row.valid = false;
                self.last_setpoint_change_s = t;
            }
            // The data at the new sample: filtered z and input, or the raw state with the held
            // input at both ends of the interval.
            let (uf_start, uf_end) = match self.filter.as_mut() {
                Some(f) => {
                    f.step(self.dt, &self.z_raw, &[self.prev_input])?;
                    (self.prev_uf, f.input()[0])
                }
                None => (self.prev_input, self.prev_input),
            };
            // The interval's start moments are the last interval's end moments when both were
            // formed with the same θ_d and, filtered, with the same (continuous) input; raw
            // data hold a new input over the new interval.
            if self.filter.is_some() && self.g1_setpoint == psp {
                std::mem::swap(&mut self.g0, &mut self.g1);
            } else {
                write_moments(&self.prev_z, psp, uf_start, &mut self.z_shifted, &mut self.g0);
            }
            let z_now: &[f64] = match self.filter.as_ref() {
                Some(f) => f.state(),
                None => &self.z_raw,
            };
            write_moments(z_now, psp, uf_end, &mut self.z_shifted, &mut self.g1);
            self.g1_setpoint = psp;
            self.prev_z.copy_from_slice(z_now);
            for (acc, (a, b)) in self.row.ints.iter_mut().zip(self.g0.iter().zip(&self.g1)) {
                *acc += 0.5 * self.dt * (a + b);
            }
            self.row.samples += 1;
            if self.row.samples == self.per_row {
                let guarded = self.row.start_time_s < self.last_setpoint_change_s + self.options.guard_after_setpoint_s;
                let mut z_end = self.prev_z.clone();
                z_end[0] -= psp;
                let mut z_next = self.prev_z.clone();
                z_next[0] -= sp;
                let start = self.row.start.take();
                if self.row.valid
                    && !guarded
                    && let Some(start) = start
                {
                    let row = Row { t0: self.row.start_time_s, z0: start, z1: z_end, ints: std::mem::take(&mut self.row.ints) };
                    self.close_row(t, row);
                }
                let len = self.g0.len();
                self.row = RowAccumulator::start(z_next, len, t);
                self.after_row(t);
            }
            self.prev_uf = uf_end;
        } else {
            // The first sample: the filter starts at rest here, with no input before it.
            self.started = true;
            if let Some(f) = self.filter.as_mut() {
                f.reset(&self.z_raw, &[0.0])?;
            }
            self.prev_z.copy_from_slice(&self.z_raw);
            let mut z0 = self.z_raw.clone();
            z0[0] -= sp;
            let len = self.g0.len();
            self.row = RowAccumulator::start(z0, len, t);
            self.prev_uf = 0.0;
        }
        Ok(())
    }
}
