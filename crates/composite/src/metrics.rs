//! Closed-loop performance metrics of one run.

use crate::CompositeError;
use serde::{Deserialize, Serialize};

/// The relative gain error ‖K − K_ref‖_F/‖K_ref‖_F of gains of any shape (as flat slices of
/// equal length): the one definition behind every `gain_error` that flexarm reports (one link,
/// n links, re-learning, sweeps). The norms are accumulated by `hypot`, so gains near the top
/// of the f64 range do not overflow.
///
/// # Errors
/// [`CompositeError::InvalidParameter`] if the lengths differ, an entry is not finite, K_ref = 0
/// or the difference overflows.
pub fn relative_gain_error_of(k: &[f64], reference: &[f64]) -> Result<f64, CompositeError> {
    if k.len() != reference.len() {
        return Err(CompositeError::InvalidParameter {
            name: "k (length of the reference)",
            value: k.len() as f64,
            expected: "a gain of the reference's size",
        });
    }
    if let Some(v) = k.iter().chain(reference).find(|v| !v.is_finite()) {
        return Err(CompositeError::InvalidParameter { name: "gain", value: *v, expected: "finite entries" });
    }
    let norm = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0f64, f64::hypot);
    let den = norm(&mut reference.iter().copied());
    if den == 0.0 {
        return Err(CompositeError::InvalidParameter { name: "reference gain", value: 0.0, expected: "a nonzero gain" });
    }
    let e = norm(&mut k.iter().zip(reference).map(|(a, b)| a - b)) / den;
    if !e.is_finite() {
        return Err(CompositeError::InvalidParameter { name: "gain", value: e, expected: "gains whose difference is finite" });
    }
    Ok(e)
}

/// Metrics of a setpoint run (DESIGN.md §7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Until θ stays within 2 % of the step (2 mrad at least): the first recorded sample after
    /// the last one outside \[s\] (NaN if it never settles in the horizon).
    pub settling_time_s: f64,
    /// max(θ − θ_d)/step, in percent (0 if no overshoot).
    pub overshoot_percent: f64,
    /// |θ(T) − θ_d| at the end of the horizon \[rad\].
    pub steady_state_error_rad: f64,
    /// RMS of θ − θ_d over the run \[rad\].
    pub rms_error_rad: f64,
    /// max |w(L)| \[m\].
    pub peak_tip_deflection_m: f64,
    /// max |w^f(L)|, the tip deflection of the fast part q − q^s \[m\].
    pub peak_vibration_m: f64,
    /// Last time |w^f(L)| ≥ 1 % of its peak \[s\].
    pub vibration_decay_time_s: f64,
    /// max |τ| \[N m\].
    pub peak_torque_n_m: f64,
    /// Σ|τ_{k+1} − τ_k| \[N m\].
    pub torque_total_variation: f64,
    /// Share of τ's power above the first clamped-mass frequency.
    pub torque_high_frequency_share: f64,
}

impl Metrics {
    /// The field names, in declaration order.
    pub fn default_names() -> [&'static str; 10] {
        let m = Metrics {
            settling_time_s: 0.0,
            overshoot_percent: 0.0,
            steady_state_error_rad: 0.0,
            rms_error_rad: 0.0,
            peak_tip_deflection_m: 0.0,
            peak_vibration_m: 0.0,
            vibration_decay_time_s: 0.0,
            peak_torque_n_m: 0.0,
            torque_total_variation: 0.0,
            torque_high_frequency_share: 0.0,
        };
        m.named().map(|(n, _)| n)
    }

    /// Every metric with its field name, in declaration order (for tables and CSV columns).
    pub fn named(&self) -> [(&'static str, f64); 10] {
        [
            ("settling_time_s", self.settling_time_s),
            ("overshoot_percent", self.overshoot_percent),
            ("steady_state_error_rad", self.steady_state_error_rad),
            ("rms_error_rad", self.rms_error_rad),
            ("peak_tip_deflection_m", self.peak_tip_deflection_m),
            ("peak_vibration_m", self.peak_vibration_m),
            ("vibration_decay_time_s", self.vibration_decay_time_s),
            ("peak_torque_n_m", self.peak_torque_n_m),
            ("torque_total_variation", self.torque_total_variation),
            ("torque_high_frequency_share", self.torque_high_frequency_share),
        ]
    }
}

/// The recorded series of one run that [`compute`] reads.
pub(crate) struct Recorded<'a> {
    /// Recorded times [s].
    pub times: &'a [f64],
    /// θ at the recorded times.
    pub theta: &'a [f64],
    /// Tip deflection w(L) at the recorded times.
    pub tip: &'a [f64],
    /// Tip deflection of the fast part, w^f(L), at the recorded times.
    pub vibration: &'a [f64],
    /// The chattering measures of τ at every sample (not only the recorded ones), streamed
    /// during the run ([`smc::chattering::Streaming`], its cut-off the first clamped-mass
    /// frequency).
    pub chattering: smc::chattering::Streaming,
    /// θ_d [rad].
    pub setpoint: f64,
}

/// Computes the metrics from recorded series.
///
/// # Errors
/// The chattering measures' error (fewer than two torque samples, or a non-finite one: a run that
/// produced such a torque has failed, and its metrics would be NaN without a word).
pub(crate) fn compute(r: Recorded<'_>) -> Result<Metrics, crate::CompositeError> {
    let Recorded { times, theta, tip, vibration, chattering, setpoint } = r;
    // From rest at θ = 0: the step is θ_d.
    let err: Vec<f64> = theta.iter().map(|t| t - setpoint).collect();
    let (settling_time_s, overshoot_percent) = step_response(times, theta, 0.0, setpoint, setpoint);
    let peak_vib = vibration.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // No vibration at all has decayed from the start.
    let decay = if peak_vib > 0.0 { vibration.iter().rposition(|v| v.abs() >= 0.01 * peak_vib).map_or(0.0, |k| times[k]) } else { 0.0 };
    let ch = chattering.finish()?;
    Ok(Metrics {
        settling_time_s,
        overshoot_percent,
        steady_state_error_rad: err.last().copied().unwrap_or(f64::NAN).abs(),
        rms_error_rad: (err.iter().map(|e| e * e).sum::<f64>() / err.len() as f64).sqrt(),
        peak_tip_deflection_m: tip.iter().fold(0.0f64, |m, v| m.max(v.abs())),
        peak_vibration_m: peak_vib,
        vibration_decay_time_s: decay,
        peak_torque_n_m: ch.peak,
        torque_total_variation: ch.total_variation,
        torque_high_frequency_share: ch.high_frequency_share,
    })
}

/// The settling band: this share of the step's size …
pub const SETTLING_BAND: f64 = 0.02;
/// … and at least this \[rad\] (0.11°), for a joint held still (a zero step) or a step under
/// 0.1 rad, whose 2 % band would be narrower than the ripple of the exploration and the sensor.
pub const SETTLING_BAND_FLOOR_RAD: f64 = 2e-3;

/// Settling time and overshoot of θ (sampled at `times`) after a step of size `step` to
/// `target` at `t0`: the settling time is from t0 to the first sample after the last one outside
/// the band max([`SETTLING_BAND`]·|step|, [`SETTLING_BAND_FLOOR_RAD`]) around the target: 0 if
/// none is outside, NaN if the last sample still is. The overshoot is
/// max((θ − target)·sgn(step), 0) in percent of |step| (0 for a zero step). The one definition
/// of both, for whole runs, each step of a schedule and each joint of an n-link arm.
pub(crate) fn step_response(times: &[f64], theta: &[f64], t0: f64, target: f64, step: f64) -> (f64, f64) {
    let size = step.abs();
    let band = (SETTLING_BAND * size).max(SETTLING_BAND_FLOOR_RAD);
    let settling = match theta.iter().rposition(|t| (t - target).abs() > band) {
        None => 0.0,
        Some(k) if k + 1 < times.len() => times[k + 1] - t0,
        Some(_) => f64::NAN,
    };
    let over = theta.iter().map(|t| (t - target) * step.signum()).fold(0.0f64, f64::max);
    (settling, if size > 0.0 { 100.0 * over / size } else { 0.0 })
}

/// What a run did not reach within its horizon, as warnings a user reads: θ not settled into
/// its band (a NaN settling time, [`Metrics::settling_time_s`]), or the vibration not decayed (still at or above 1 % of its
/// peak at the last recorded sample). `label` names the joint or link ("" for one link);
/// `end_s` is the time of the last recorded sample.
pub fn goal_warnings(label: &str, settling_time_s: f64, overshoot_percent: f64, vibration_decayed: bool, end_s: f64) -> Vec<String> {
    let mut w = vec![];
    let of = if label.is_empty() { String::new() } else { format!(" of {label}") };
    if settling_time_s.is_nan() {
        w.push(format!(
            "the angle{of} does not settle within the horizon (still outside its {:.0} % band, at least {} rad, at t = {end_s} s; overshoot {overshoot_percent:.1} %)",
            100.0 * SETTLING_BAND,
            SETTLING_BAND_FLOOR_RAD
        ));
    }
    if !vibration_decayed {
        w.push(format!("the vibration{of} does not decay within the horizon (still at or above 1 % of its peak at t = {end_s} s)"));
    }
    w
}

/// How a run that did not settle ended, from the tracking error e = θ − θ_d over the second
/// half of the segment after the last setpoint or payload change (`times`, `theta`, `theta_d`,
/// `payload_kg` the recorded series, `step_rad` the last setpoint change's size): with p₃ and p₄
/// the peaks of |e| over its third and fourth quarters and the settling band
/// b = max(2 %·|step|, 2 mrad), `Some` when p₄ > b and either p₄ > 1.05·p₃ (the error grows:
/// unstable; a non-finite error counts as infinite) or it does not decay: p₄ ≥ p₃/2 for an
/// oscillation (a limit cycle: the error changes sign at least twice over the second half) or
/// p₄ ≥ 0.9·p₃ for a one-signed error (a standing offset; an overdamped loop decaying slower than
/// that is not called one). `None` when
/// the error still decays, or when the segment is shorter than `min_segment_s` (a loop that has
/// had too little time to be judged: a horizon cut short, a change near the end) or has fewer
/// than 8 samples.
pub fn closed_loop_failure(
    times: &[f64],
    theta: &[f64],
    theta_d: &[f64],
    payload_kg: &[f64],
    step_rad: f64,
    min_segment_s: f64,
) -> Option<String> {
    let n = times.len().min(theta.len()).min(theta_d.len()).min(payload_kg.len());
    let changed = |k: usize| theta_d[k] != theta_d[k + 1] || payload_kg[k] != payload_kg[k + 1];
    let last = (0..n.saturating_sub(1)).rev().find(|&k| changed(k)).map_or(0, |k| k + 1);
    let seg = n - last;
    if seg < 8 || !(times[n - 1] - times[last] >= min_segment_s) {
        return None;
    }
    let e = |k: usize| theta[k] - theta_d[k];
    // A non-finite error is the fastest growth there is (f64::max would drop a NaN).
    let peak = |a: usize, b: usize| (a..b).map(|k| if e(k).is_finite() { e(k).abs() } else { f64::INFINITY }).fold(0.0, f64::max);
    let (q3, q4) = (last + seg / 2, last + 3 * seg / 4);
    let (p3, p4) = (peak(q3, q4), peak(q4, n));
    let band = (SETTLING_BAND * step_rad.abs()).max(SETTLING_BAND_FLOOR_RAD);
    let window = format!("t = {:.3}-{:.3} s", times[q3], times[n - 1]);
    if !(p4 > band) {
        return None;
    }
    // An oscillation (the error changes sign at least twice over the second half) that keeps
    // half its peak is a limit cycle; a one-signed error must keep 90 % of it (a standing
    // offset), so that a slow, overdamped decay is not called one.
    let crossings = (q3..n - 1).filter(|&k| e(k) * e(k + 1) < 0.0).count();
    let keeps = if crossings >= 2 { 0.5 } else { 0.9 };
    if p4 > 1.05 * p3 {
        Some(format!(
            "the closed loop is unstable: |θ − θ_d| grows from {p3:.3e} to {p4:.3e} rad over {window} (the settling band is {band:.1e} rad)"
        ))
    } else if p4 >= keeps * p3 {
        let what = if crossings >= 2 { "limit-cycles" } else { "holds an offset" };
        Some(format!(
            "the closed loop {what}: |θ − θ_d| stays at {p4:.3e} rad over {window} (from {p3:.3e}; the settling band is {band:.1e} rad)"
        ))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    /// The one gain error: ‖K − K_ref‖_F/‖K_ref‖_F by hand on a 2 × 4 gain (a 3-4-5 triangle in
    /// each row), equal to the 1 × 2 form, refusing mismatched lengths, a zero reference and
    /// non-finite entries, and not overflowing near the top of the f64 range.
    #[test]
    fn the_relative_gain_error_is_the_frobenius_ratio_for_any_shape() {
        let reference = [3.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0];
        let k = [3.0, 0.3, 0.0, 4.0, 0.0, 0.0, 0.4, 0.0];
        // ‖ΔK‖ = 0.5, ‖K_ref‖ = 5.
        assert!((relative_gain_error_of(&k, &reference).unwrap() - 0.1).abs() < 1e-15);
        assert_eq!(relative_gain_error_of(&[1.0, 2.0], &[1.0, 2.5]).unwrap(), 0.5 / 1.0f64.hypot(2.5));
        assert!(relative_gain_error_of(&k[..7], &reference).is_err());
        assert!(relative_gain_error_of(&[1.0, 2.0], &[0.0, 0.0]).is_err());
        assert!(relative_gain_error_of(&[f64::NAN, 2.0], &[1.0, 2.0]).is_err());
        // Squares of 2e200 overflow; hypot does not. A difference that itself overflows is refused.
        let big = relative_gain_error_of(&[1e200, 1e200], &[1e200, -1e200]).unwrap();
        assert!((big - 2.0f64.sqrt()).abs() < 4.0 * f64::EPSILON, "{big}");
        assert!(relative_gain_error_of(&[1e308, 1e308], &[1e308, -1e308]).is_err());
    }

    use super::*;

    /// A synthetic response sampled every 0.1 s: up 0 → 1.1 rad (10 % overshoot), back inside the
    /// 2 % band from the sample at 1.5 s on; the same mirrored for a downward step.
    #[test]
    fn step_response_times_the_band_and_measures_the_overshoot() {
        let times: Vec<f64> = (0..30).map(|k| 1.0 + 0.1 * k as f64).collect();
        let up: Vec<f64> = times
            .iter()
            .map(|t| {
                if *t < 1.5 {
                    0.5
                } else if *t < 2.0 {
                    1.1
                } else if *t < 2.5 {
                    1.03
                } else {
                    1.01
                }
            })
            .collect();
        let (settling, overshoot) = step_response(&times, &up, 1.0, 1.0, 1.0);
        // The last sample outside ±0.02 is at 2.4 s; the next at 2.5 s, 1.5 s after t0 = 1.
        assert!((settling - 1.5).abs() < 1e-12, "{settling}");
        assert!((overshoot - 10.0).abs() < 1e-9, "{overshoot}");
        // Downward from 1 to 0: the mirrored samples, the same times, the same overshoot.
        let down: Vec<f64> = up.iter().map(|v| 1.0 - v).collect();
        let (s2, o2) = step_response(&times, &down, 1.0, 0.0, -1.0);
        assert!((s2 - 1.5).abs() < 1e-12 && (o2 - 10.0).abs() < 1e-9, "{s2} {o2}");
        // Still outside at the last sample: NaN; never outside: 0.
        let (s3, _) = step_response(&times, &vec![0.5; 30], 1.0, 1.0, 1.0);
        assert!(s3.is_nan());
        assert_eq!(step_response(&times, &vec![1.0; 30], 1.0, 1.0, 1.0), (0.0, 0.0));
    }

    /// The names are the serialised fields: a JSON object keyed by them, one value each,
    /// is a whole `Metrics`, and each field comes back under its name.
    #[test]
    fn metric_names_are_the_serialised_fields() {
        let names = Metrics::default_names();
        let obj: serde_json::Map<String, serde_json::Value> =
            names.iter().enumerate().map(|(i, n)| (n.to_string(), serde_json::json!(i as f64))).collect();
        assert_eq!(obj.len(), 10);
        let m: Metrics = serde_json::from_value(serde_json::Value::Object(obj)).unwrap();
        assert_eq!((m.settling_time_s, m.torque_high_frequency_share), (0.0, 9.0));
        let back = serde_json::to_value(m).unwrap();
        for (i, n) in names.iter().enumerate() {
            assert_eq!(back[n], serde_json::json!(i as f64), "{n}");
        }
    }

    /// A joint held still (a zero step) has no overshoot, whatever it does, and settles into the
    /// 2 mrad floor band.
    #[test]
    fn a_zero_step_has_no_overshoot_and_the_floor_band() {
        let times: Vec<f64> = (0..10).map(|k| 0.1 * k as f64).collect();
        let theta = [0.5, 0.51, 0.505, 0.503, 0.5015, 0.501, 0.5, 0.5, 0.5, 0.5];
        let (settling, overshoot) = step_response(&times, &theta, 0.0, 0.5, 0.0);
        assert_eq!(overshoot, 0.0);
        // Outside |θ − 0.5| ≤ 2e-3 up to the sample at 0.3 s: settled from 0.4 s.
        assert!((settling - 0.4).abs() < 1e-12, "{settling}");
    }

    /// A hand-made record: θ = 1 − e^{−2t} to θ_d = 1 over [0, 5] s every 0.01 s, a tip and a
    /// vibration that decay, and a torque whose measures smc computes.
    #[test]
    fn compute_reads_each_series_into_its_metric() {
        let times: Vec<f64> = (0..=500).map(|k| 0.01 * k as f64).collect();
        let theta: Vec<f64> = times.iter().map(|t| 1.0 - (-2.0 * t).exp()).collect();
        let tip: Vec<f64> = times.iter().map(|t| -0.03 * (-t).exp() * (9.0 * t).cos()).collect();
        let vibration: Vec<f64> = times.iter().map(|t| if *t <= 3.0 { 0.02 * (1.0 - t / 3.0) + 1e-3 } else { 1e-4 }).collect();
        let torque: Vec<f64> = times.iter().map(|t| 2.0 * (-3.0 * t).exp() + 0.1 * (60.0 * t).sin()).collect();
        let mut chattering = smc::chattering::Streaming::new(torque.len(), 0.01, 5.0).unwrap();
        torque.iter().for_each(|u| chattering.push(*u));
        let m = compute(Recorded { times: &times, theta: &theta, tip: &tip, vibration: &vibration, chattering, setpoint: 1.0 }).unwrap();
        let reference = smc::chattering::measure(&torque, 0.01, 5.0).unwrap();
        // e^{−2t} ≤ 0.02 from t = ln(50)/2 = 1.956 s: the next sample, 1.96 s.
        assert!((m.settling_time_s - 1.96).abs() < 1e-9, "{}", m.settling_time_s);
        assert_eq!(m.overshoot_percent, 0.0);
        assert!((m.steady_state_error_rad - (-10.0f64).exp()).abs() < 1e-15);
        let rms = (times.iter().map(|t| (-4.0 * t).exp()).sum::<f64>() / times.len() as f64).sqrt();
        assert!((m.rms_error_rad - rms).abs() < 1e-15, "{} against {rms}", m.rms_error_rad);
        assert_eq!(m.peak_tip_deflection_m, 0.03);
        assert!((m.peak_vibration_m - 0.021).abs() < 1e-15);
        // Last sample at or above 1 % of the 0.021 m peak: 1e-3 m at 3 s (1e-4 m after).
        assert!((m.vibration_decay_time_s - 3.0).abs() < 1e-12, "{}", m.vibration_decay_time_s);
        assert_eq!(m.peak_torque_n_m, reference.peak);
        assert_eq!(m.torque_total_variation, reference.total_variation);
        assert!((m.torque_high_frequency_share - reference.high_frequency_share).abs() < 1e-12);
        assert!(m.torque_high_frequency_share > 1e-3);
        // No vibration at all has decayed at 0.
        let zero = vec![0.0; times.len()];
        let mut ch = smc::chattering::Streaming::new(torque.len(), 0.01, 5.0).unwrap();
        torque.iter().for_each(|u| ch.push(*u));
        let m = compute(Recorded { times: &times, theta: &theta, tip: &tip, vibration: &zero, chattering: ch, setpoint: 1.0 }).unwrap();
        assert_eq!((m.vibration_decay_time_s, m.peak_vibration_m), (0.0, 0.0));
    }

    /// The closed-loop verdict on synthetic errors about θ_d = 1 after a step of 1 rad (band
    /// 0.02 rad), 0-20 s every 0.01 s: a growing oscillation is unstable, a standing one a
    /// limit cycle, a standing offset too; a decaying one (a slow loop cut short) and one
    /// inside the band are not failures.
    #[test]
    fn closed_loop_failure_tells_growth_and_standing_oscillation_from_decay() {
        let times: Vec<f64> = (0..=2000).map(|k| 0.01 * k as f64).collect();
        let verdict = |e: &dyn Fn(f64) -> f64| {
            let theta: Vec<f64> = times.iter().map(|&t| 1.0 + e(t)).collect();
            closed_loop_failure(&times, &theta, &vec![1.0; times.len()], &vec![0.0; times.len()], 1.0, 15.0)
        };
        let grow = verdict(&|t| 0.05 * (0.1 * t).exp() * (3.0 * t).sin()).unwrap();
        assert!(grow.starts_with("the closed loop is unstable"), "{grow}");
        let cycle = verdict(&|t| 0.1 * (3.0 * t).sin()).unwrap();
        assert!(cycle.starts_with("the closed loop limit-cycles"), "{cycle}");
        assert!(verdict(&|_| 0.05).unwrap().starts_with("the closed loop holds an offset"));
        // The bounds: an oscillation whose envelope e^{λt} changes by the factor r per quarter
        // (5 s): unstable above r = 1.05, a limit cycle from 0.5, decaying below. Each quarter's
        // peak falls up to one period (2.1 s) after its start, so the peaks' ratio is r to the
        // power 1 ± 0.21: r = 1.1, 0.6 and 0.4 stay on their sides of 1.05 and 0.5.
        let per_quarter = |r: f64| move |t: f64| 0.1 * (r.ln() / 5.0 * t).exp() * (3.0 * t).sin();
        assert!(verdict(&per_quarter(1.1)).unwrap().starts_with("the closed loop is unstable"));
        assert!(verdict(&per_quarter(1.0)).unwrap().starts_with("the closed loop limit-cycles"));
        assert!(verdict(&per_quarter(0.6)).unwrap().starts_with("the closed loop limit-cycles"));
        assert_eq!(verdict(&per_quarter(0.4)), None);
        // A one-signed slow decay (an overdamped loop) keeping 80 % per quarter is not an offset;
        // 95 % is.
        assert_eq!(verdict(&|t| 0.1 * (0.8f64.ln() / 5.0 * t).exp()), None);
        assert!(verdict(&|t| 0.1 * (0.95f64.ln() / 5.0 * t).exp()).unwrap().starts_with("the closed loop holds an offset"));
        // A NaN is unstable; a series too short to judge is not judged.
        assert!(verdict(&|t| if t > 19.0 { f64::NAN } else { 0.1 }).unwrap().starts_with("the closed loop is unstable"));
        assert_eq!(closed_loop_failure(&times[..5], &times[..5], &[1.0; 5], &[0.0; 5], 1.0, 0.0), None);
        assert_eq!(closed_loop_failure(&[], &[], &[], &[], 1.0, 0.0), None);
        // Decaying by e^{-0.2·5} ≈ 0.37 per quarter: still outside the band, but converging.
        assert_eq!(verdict(&|t| 0.5 * (-0.2 * t).exp() * (3.0 * t).sin()), None);
        assert_eq!(verdict(&|t| 0.019 * (3.0 * t).sin()), None);
        // Only the segment after the last setpoint change counts: a big error before it does not.
        let theta_d: Vec<f64> = times.iter().map(|&t| if t < 10.0 { 0.0 } else { 1.0 }).collect();
        let theta: Vec<f64> = times.iter().map(|&t| if t < 10.0 { 5.0 * (3.0 * t).sin() } else { 1.0 + 0.1 * (3.0 * t).sin() }).collect();
        let zero = vec![0.0; times.len()];
        let v = closed_loop_failure(&times, &theta, &theta_d, &zero, 1.0, 5.0).unwrap();
        assert!(v.contains("over t = 15.000-20.000 s"), "{v}");
        // A payload change counts as a change too; and a segment shorter than min_segment_s is
        // not judged (10 s after the change against 15 s asked).
        let payload: Vec<f64> = times.iter().map(|&t| if t < 10.0 { 0.0 } else { 0.1 }).collect();
        let v = closed_loop_failure(&times, &theta, &vec![1.0; times.len()], &payload, 1.0, 5.0).unwrap();
        assert!(v.contains("over t = 15.000-20.000 s"), "{v}");
        assert_eq!(closed_loop_failure(&times, &theta, &theta_d, &zero, 1.0, 15.0), None);
    }
}
