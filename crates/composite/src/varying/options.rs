//! The options of the re-learning and of its change detector.

use crate::CompositeError;
use crate::scenario::SlowWeights;
use adp::KleinmanOptions;
use adp::radp::{DataFilter, RadpOptions, SumOfSines};

/// The default bound on a re-learning window's relative least-squares residual (see
/// [`RelearnOptions::radp`]): about 5 times the largest a window of the shipped schedules
/// reaches (measured over every re-solve: grasp/release 1.2e-4, with θ noise 2.7e-3, multi-step
/// 6.6e-5, the payload ramp 1.06e-2).
pub const RELEARNING_MAX_RESIDUAL: f64 = 5e-2;
use serde::{Deserialize, Serialize};

/// The re-learning data filter's cutoff on the default arm \[rad/s\] (see
/// [`RelearnOptions::default`]).
pub const RELEARNING_FILTER_CUTOFF_RAD_S: f64 = 20.0;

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
    /// The LQ weights (Q, R) the gain is re-learned for.
    #[serde(flatten)]
    pub weights: SlowWeights,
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
    /// The low-pass filter of the data rows (the angle, its rate and the input alike;
    /// `adp::radp::filter`). None: raw samples with the held input.
    #[serde(default)]
    pub filter: Option<DataFilter>,
    /// The angle of the data rows.
    #[serde(default)]
    pub slow_coordinate: SlowCoordinate,
}

/// The angle whose rows the re-learning fits to ẋ = Ax + Bu.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SlowCoordinate {
    /// The hub angle θ (what the paper and the learning phase use). Its rows carry the modes:
    /// θ = ψ − cᵀq, and −cᵀq̈ is not in the slow model, which a short window does not average
    /// out (measured on the grasp: the window's dynamic relations hold to 2e-2 relative, against
    /// 1e-5 at rest on the design payload).
    Hub,
    /// The rigid-body angle ψ = θ + cᵀq with c = M_θθ⁻¹M_θq of the design arm
    /// ([`sp_decompose::Decomposition::rigid_body_coupling`], the model the fast law already
    /// uses): M_θθ ψ̈ = τ holds on the linearised arm whatever the modes do, with the same
    /// (A, B) as the slow subsystem, so the learned K is the same gain. On a payload other than
    /// the design one c is off by the change of the modes, which leaves a residual 5-10× smaller
    /// than the hub angle's (measured). The learner still knows nothing of A or B.
    RigidBody,
    /// ψ = θ + cᵀq with c identified from the window's own rows at every re-solve: the hub
    /// row of the linearised arm, M_θθθ̈ + M_θqq̈ = τ, integrated over each row, is linear in
    /// (c, 1/M_θθ), solved by column-pivoted QR; the design arm's c while the rows do not
    /// determine it. For payloads far from the design one, where the design c is off
    /// (measured: a grasp of 0.3 or 0.5 kg on the 0 kg design re-learned within 1 % after 1.75 s,
    /// against 9.7 and 14.8 s with the design arm's c).
    #[default]
    Identified,
}

/// Change detection from data (no knowledge of the payload), and what follows a detection.
///
/// **Statistic.** With the (P, K) of the last accepted solve of a full window, every data row's
/// off-policy Bellman equation δ(xᵀPx) + ∫xᵀQx − ∫xᵀKᵀRKx − 2∫uᵀRKx = 0 holds while the plant
/// is the one the data came from. The relative residual of the last `rows` rows merged into one
/// interval (the residual over the sum of the terms' magnitudes; merging grows the integrals
/// while the end-point noise of δ(xᵀPx) stays) is divided by its largest value over the
/// accepted window (floored at `min_baseline`); above `threshold` a change is detected. The detector runs only
/// on values of a full window.
///
/// **After a detection.** Rows from before the oldest merged row, plus the data filter's
/// settling time, are dropped (no window straddles a detected change); the gain whose stored
/// value fits the first `rows` new rows best (the gains in force before earlier changes, and
/// the one just left) takes over at once; a boost exploration (a Schroeder multisine,
/// `boost_amplitude_n_m` over `boost_freq_*`, raised-cosine onset and end of `boost_ramp_s`,
/// faded out as |θ − θ_d| nears `boost_max_error_rad`) runs for `boost_duration_s`; once
/// `min_rows` new rows are in, RADP re-solves at every row, and a gain is accepted when it
/// agrees with the previous admissible one to `confirm_tolerance`; the window then grows to its
/// full length, re-solved every `resolve_every_rows`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChangeDetection {
    /// Detection on.
    pub enabled: bool,
    /// Alarm threshold, in multiples of the largest merged ρ of the accepted window.
    pub threshold: f64,
    /// Rows averaged by the alarm.
    pub rows: usize,
    /// Rows after a detection before the first re-solve (at most the window's length).
    pub min_rows: usize,
    /// Total amplitude of the boost exploration \[N m\] (added to the persistent one).
    pub boost_amplitude_n_m: f64,
    /// Boost duration \[s\], raised-cosine onset and end included.
    pub boost_duration_s: f64,
    /// Onset (and end) of the boost's raised-cosine envelope \[s\]: no torque step to ring the
    /// modes.
    pub boost_ramp_s: f64,
    /// Band of the boost's sines \[rad/s\].
    pub boost_freq_min_rad_s: f64,
    /// Band of the boost's sines \[rad/s\].
    pub boost_freq_max_rad_s: f64,
    /// Number of sines of the boost (Schroeder phases).
    pub boost_terms: usize,
    /// The tracking error bound \[rad\]: the boost is faded out linearly from full at half this
    /// |θ − θ_d| to none at it.
    pub boost_max_error_rad: f64,
    /// Floor of the baseline: a value fits its own window better than new data of another kind
    /// (a step after data at rest), by about the accuracy of its gain; residuals below
    /// `threshold × min_baseline` are not alarms.
    pub min_baseline: f64,
    /// After a detection a learned gain is accepted only when it agrees with the previous
    /// admissible one (one row earlier) to this relative difference.
    pub confirm_tolerance: f64,
}

impl Default for ChangeDetection {
    /// Measured on the shipped schedules (noise-free): the grasp is detected 0.20 s and the
    /// release 0.05 s after the switch, the three changes of the multi-step run after 0.20,
    /// 0.05 and 0.05 s, and neither the grasp/release run without a change nor the multi-step
    /// run raises a false alarm (threshold 8 on the window's largest merged residual; with 15
    /// on its RMS, the multi-step run raised one at 76 s). `tests/varying.rs`. The boost band
    /// 0.5-2 rad/s: the slow model holds there to (ω/ω_1)² ≲ 1 % (faster sines bias the gain),
    /// and its Schroeder multisine makes a 1.5 s window of data full rank (the persistent
    /// 0.3-2 rad/s sines do not: rank 3-4 of 5 at rest). The 1 s raised-cosine onset: a 0.3 s
    /// onset rang the modes enough to break the first 2 s of rows (P_0 indefinite).
    fn default() -> Self {
        Self {
            enabled: true,
            threshold: 8.0,
            rows: 4,
            min_rows: 30,
            boost_amplitude_n_m: 0.2,
            boost_duration_s: 3.0,
            boost_ramp_s: 1.0,
            boost_freq_min_rad_s: 0.5,
            boost_freq_max_rad_s: 2.0,
            boost_terms: 6,
            boost_max_error_rad: 0.05,
            confirm_tolerance: 2e-3,
            min_baseline: 1e-6,
        }
    }
}

impl ChangeDetection {
    /// The boost's envelope at `since` seconds after the detection (0 outside the boost).
    pub(super) fn envelope(&self, since: f64) -> f64 {
        let (d, r) = (self.boost_duration_s, self.boost_ramp_s.min(0.5 * self.boost_duration_s));
        if !(since >= 0.0 && since < d) {
            return 0.0;
        }
        let edge = since.min(d - since);
        if r > 0.0 && edge < r { 0.5 - 0.5 * (std::f64::consts::PI * edge / r).cos() } else { 1.0 }
    }

    /// Checks every option; the error names it (`detection.<key>`).
    pub fn validate(&self) -> Result<(), CompositeError> {
        let bad = |name, value, expected| Err(CompositeError::InvalidParameter { name, value, expected });
        if !(self.threshold.is_finite() && self.threshold > 0.0) {
            return bad("detection.threshold", self.threshold, "a finite threshold > 0");
        }
        if self.rows == 0 {
            return bad("detection.rows", 0.0, "an integer >= 1");
        }
        if self.min_rows < 5 {
            return bad("detection.min_rows", self.min_rows as f64, "at least 5 rows (the rank condition needs n(n+1)/2 + mn = 5)");
        }
        for (name, v) in [
            ("detection.boost_amplitude_n_m", self.boost_amplitude_n_m),
            ("detection.boost_duration_s", self.boost_duration_s),
            ("detection.boost_ramp_s", self.boost_ramp_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, v, "a finite value >= 0");
            }
        }
        if !(self.boost_freq_min_rad_s.is_finite() && self.boost_freq_min_rad_s > 0.0) {
            return bad("detection.boost_freq_min_rad_s", self.boost_freq_min_rad_s, "a finite frequency > 0");
        }
        if !(self.boost_freq_max_rad_s.is_finite() && self.boost_freq_max_rad_s >= self.boost_freq_min_rad_s) {
            return bad("detection.boost_freq_max_rad_s", self.boost_freq_max_rad_s, "a finite frequency >= boost_freq_min_rad_s");
        }
        if !(1..=1000).contains(&self.boost_terms) {
            return bad("detection.boost_terms", self.boost_terms as f64, "an integer in 1..=1000");
        }
        if !(self.min_baseline.is_finite() && self.min_baseline > 0.0) {
            return bad("detection.min_baseline", self.min_baseline, "a finite floor > 0");
        }
        if !(self.confirm_tolerance > 0.0) {
            return bad("detection.confirm_tolerance", self.confirm_tolerance, "a relative tolerance > 0");
        }
        if !(self.boost_max_error_rad > 0.0) {
            return bad("detection.boost_max_error_rad", self.boost_max_error_rad, "a bound > 0 (inf: none)");
        }
        Ok(())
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
            weights: SlowWeights::PAPER,
            // A residual bound well above the windows' own misfit (transients after a change
            // raise it; the re-learning's acceptance rules, confirmation and outliers, judge the
            // rest): a window that does not fit a linear model at all is never solved on.
            radp: RadpOptions {
                stop: KleinmanOptions { tolerance: 1e-8, max_iterations: 30 },
                rank_tolerance: 1e-3,
                max_relative_residual: RELEARNING_MAX_RESIDUAL,
            },
            max_relative_change: 0.5,
            guard_after_setpoint_s: 3.0,
            detection: ChangeDetection::default(),
            // 20 rad/s, not the learning phase's 10: after a detected change the rows are kept
            // only from the filter's settling time (to 1 %) on, 0.33 s at 20 rad/s against
            // 0.66 s at 10, and the grasp of the shipped run leaves 2 s before the next step.
            filter: Some(DataFilter { cutoff_rad_s: RELEARNING_FILTER_CUTOFF_RAD_S, order: 2 }),
            slow_coordinate: SlowCoordinate::Identified,
        }
    }
}

impl RelearnOptions {
    pub(super) fn validate(&self, sample_time_s: f64) -> Result<usize, CompositeError> {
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
        self.detection.validate()?;
        if let Some(f) = self.filter {
            f.validate()?;
        }
        Ok(per as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The boost's envelope: a raised cosine up over `boost_ramp_s`, flat, down over the same
    /// ramp, 0 outside [0, duration); the ramp is at most half the duration.
    #[test]
    fn the_boost_envelope_is_a_raised_cosine_window() {
        let d = ChangeDetection { boost_duration_s: 3.0, boost_ramp_s: 1.0, ..ChangeDetection::default() };
        let close = |a: f64, b: f64| (a - b).abs() < 1e-15;
        for (since, expected) in [
            (-0.1, 0.0),
            (0.0, 0.0),
            (0.25, 0.5 - 0.5 * 0.5f64.sqrt()),
            (0.5, 0.5),
            (1.0, 1.0),
            (1.5, 1.0),
            (2.5, 0.5),
            (3.0, 0.0),
            (4.0, 0.0),
        ] {
            assert!(close(d.envelope(since), expected), "envelope({since}) = {} (expected {expected})", d.envelope(since));
        }
        assert_eq!(d.envelope(f64::NAN), 0.0);
        // A ramp longer than half the duration is cut to it: the peak is reached at the middle.
        let short = ChangeDetection { boost_duration_s: 1.0, boost_ramp_s: 5.0, ..ChangeDetection::default() };
        assert!(close(short.envelope(0.5), 1.0) && close(short.envelope(0.25), 0.5), "{}", short.envelope(0.25));
    }

    /// Every detection option out of range is refused by name; the defaults pass.
    #[test]
    fn detection_options_out_of_range_are_refused_by_name() {
        let d = ChangeDetection::default();
        assert!(d.validate().is_ok());
        let cases: [(&str, ChangeDetection); 6] = [
            ("detection.min_baseline", ChangeDetection { min_baseline: -1.0, ..d }),
            ("detection.min_baseline", ChangeDetection { min_baseline: f64::INFINITY, ..d }),
            ("detection.boost_terms", ChangeDetection { boost_terms: 0, ..d }),
            ("detection.confirm_tolerance", ChangeDetection { confirm_tolerance: 0.0, ..d }),
            ("detection.boost_max_error_rad", ChangeDetection { boost_max_error_rad: f64::NAN, ..d }),
            ("detection.boost_freq_max_rad_s", ChangeDetection { boost_freq_max_rad_s: 0.1, boost_freq_min_rad_s: 0.5, ..d }),
        ];
        for (name, c) in cases {
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{name}: {e}");
        }
    }
}
