//! How fast a run's gain follows the payload: the gain error against the LQR gain of the
//! payload in force, per sample, and the comparison of re-learning with a fixed gain.

use super::{RelearnOptions, VaryingResult, VaryingScenario, run_varying};
use crate::CompositeError;
use crate::controller::FastLaw;
use crate::scenario::SlowWeights;
use serde::Serialize;

/// Whole-run measures of how well the slow gain in force follows the payload in force
/// (every recorded sample, not chosen instants).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Adaptation {
    /// ‖K(t) − K_lqr(payload(t))‖/‖K_lqr‖ at each recorded sample.
    pub error: Vec<f64>,
    /// K_lqr(payload(t)), the LQR gain of the payload in force, at each recorded sample.
    pub lqr_gain: Vec<[f64; 2]>,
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

/// The [`Adaptation`] of a run of `scenario` against the LQR gains for `weights`.
pub fn adaptation(result: &VaryingResult, scenario: &VaryingScenario, weights: SlowWeights) -> Result<Adaptation, CompositeError> {
    let mut lqr: Vec<(f64, [f64; 2])> = vec![];
    let mut error = Vec::with_capacity(result.times.len());
    let mut lqr_gain = Vec::with_capacity(result.times.len());
    for (k, &t) in result.times.iter().enumerate() {
        let p = result.payload[k];
        let kl = match lqr.iter().find(|(m, _)| *m == p) {
            Some((_, kl)) => *kl,
            None => {
                let kl = crate::lqr_gain(&scenario.arm_at(t), weights)?;
                lqr.push((p, kl));
                kl
            }
        };
        error.push(crate::scenario::gain_error(result.gain[k], kl));
        lqr_gain.push(kl);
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
        lqr_gain,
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
pub fn adaptation_table(title: &str, on: &Adaptation, off: &Adaptation, longest_excess_s: f64) -> String {
    let one = |x: &f64| if x.is_finite() { format!("{x:.2}") } else { "not within the segment".into() };
    // A ramp's many small switches: the largest, and how many never came within 1 %.
    let rec = |v: &[f64]| {
        if v.len() <= 6 {
            return v.iter().map(one).collect::<Vec<_>>().join(" / ");
        }
        let never = v.iter().filter(|x| !x.is_finite()).count();
        let worst = v.iter().copied().filter(|x| x.is_finite()).fold(0.0f64, f64::max);
        format!("largest of {}: {worst:.2}{}", v.len(), if never > 0 { format!(", {never} not within the segment") } else { String::new() })
    };
    format!(
        "{title}\n\n| | re-learning | fixed gain |\n|---|---|---|\n| ∫ gain error dt [% s] | {:.1} | {:.1} |\n| share of the run within 1 % | {:.1} % | {:.1} % |\n| largest gain error | {:.2} % | {:.2} % |\n| from each switch until within 1 % for good [s] | {} | {} |\n| longest stretch with re-learning > 1 % worse than fixed [s] | {longest_excess_s:.2} | |\n",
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

/// Re-learning against the fixed gain on one schedule: both runs (the fixed-gain run keeps the
/// persistent exploration, so both see the same input) and the whole-run measures.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The run with re-learning.
    pub relearning: VaryingResult,
    /// The run with the initial gain kept.
    pub fixed: VaryingResult,
    /// Whole-run adaptation of the re-learning run.
    pub relearning_adaptation: Adaptation,
    /// Whole-run adaptation of the fixed gain.
    pub fixed_adaptation: Adaptation,
    /// The longest stretch with the re-learning gain more than 1 % further from the LQR gain
    /// than the fixed gain \[s\].
    pub longest_excess_s: f64,
}

/// Runs `scenario` with re-learning (`options`) and with the fixed initial gain `k0`, the two
/// runs in parallel.
pub fn compare_relearning(
    scenario: &VaryingScenario,
    k0: [f64; 2],
    fast: FastLaw,
    options: &RelearnOptions,
) -> Result<Comparison, CompositeError> {
    let fixed_options = RelearnOptions { enabled: false, ..options.clone() };
    let (on, off) = std::thread::scope(|s| {
        let fixed = s.spawn(|| run_varying(scenario, k0, fast, &fixed_options));
        (run_varying(scenario, k0, fast, options), fixed.join())
    });
    let relearning = on?;
    // A panic in the fixed-gain run is an internal invariant broken: it goes on as a panic.
    let fixed = off.unwrap_or_else(|p| std::panic::resume_unwind(p))?;
    let relearning_adaptation = adaptation(&relearning, scenario, options.weights)?;
    let fixed_adaptation = adaptation(&fixed, scenario, options.weights)?;
    let longest_excess_s = longest_excess_s(&relearning.times, &relearning_adaptation, &fixed_adaptation, 0.01);
    Ok(Comparison { relearning, fixed, relearning_adaptation, fixed_adaptation, longest_excess_s })
}

impl Comparison {
    /// The whole-run table ([`adaptation_table`]) under a title.
    pub fn adaptation_table(&self, title: &str) -> String {
        adaptation_table(title, &self.relearning_adaptation, &self.fixed_adaptation, self.longest_excess_s)
    }

    /// One schedule's section of `docs/figures/varying.md` (and of the README): the whole-run
    /// table, the detections and the per-step tracking of both runs.
    pub fn section(&self, title: &str, file: &str) -> String {
        let det: Vec<String> = self.relearning.detections.iter().map(|t| format!("{t:.2}")).collect();
        format!(
            "## {title} (`scenarios/{file}`)\n\n{}\nChanges detected at [s]: {}.\n\nTracking per setpoint step:\n\n{}",
            self.adaptation_table("Whole run, every recorded sample:"),
            if det.is_empty() { "none".to_string() } else { det.join(", ") },
            self.steps_table()
        )
    }

    /// Per setpoint step, the tracking of both runs side by side, as a markdown table.
    pub fn steps_table(&self) -> String {
        let f = |v: f64| if v.is_finite() { format!("{v:.2}") } else { "not settled".into() };
        let mut out = String::from(
            "| step at [s] | payload [kg] | settling [s] re-learning / fixed | overshoot [%] re-learning / fixed | vibration below 1 % after [s] re-learning / fixed |\n|---|---|---|---|---|\n",
        );
        for (a, b) in self.relearning.steps.iter().zip(&self.fixed.steps) {
            out += &format!(
                "| {:.0} | {} | {} / {} | {:.1} / {:.1} | {} / {} |\n",
                a.time_s,
                a.payload_kg,
                f(a.settling_time_s),
                f(b.settling_time_s),
                a.overshoot_percent,
                b.overshoot_percent,
                f(a.vibration_decay_time_s),
                f(b.vibration_decay_time_s)
            );
        }
        out
    }
}
