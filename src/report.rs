//! What the front end reports (DESIGN.md §11), shared by the `flexarm` binary and the Python
//! bindings so that both give the same names and the same numbers: the run's `summary.json`,
//! the trajectory's columns, the learning phase's JSON and the sweep's summary.

use crate::sweep::{metric_start, num};
use composite::LearnResult;
use composite::chain_spec::{ChainRun, ChainSpec};
use composite::spec::{ScenarioRun, ScenarioSpec};
use serde_json::{Value, json};

/// The line `flexarm run` prints when a one-link run is done: each setpoint step's settling
/// time, overshoot and vibration decay, timed from its own step (one step from rest: its
/// numbers; several: one value per step, in order), the peak torque and the learned gain's
/// error.
pub fn run_line(name: &str, r: &ScenarioRun, out: &str) -> String {
    let m = &r.metrics;
    let join = |f: &dyn Fn(&composite::StepMetrics) -> f64, digits: usize| {
        r.steps.iter().map(|s| format!("{:.digits$}", f(s))).collect::<Vec<_>>().join(" / ")
    };
    let tracking = if r.steps.is_empty() {
        format!(
            "settling {:.2} s, overshoot {:.2} %, vibration < 1 % after {:.2} s",
            m.settling_time_s, m.overshoot_percent, m.vibration_decay_time_s
        )
    } else {
        let per = if r.steps.len() > 1 { format!(" (steps at {} s)", join(&|s| s.time_s, 2)) } else { String::new() };
        format!(
            "settling {} s, overshoot {} %, vibration < 1 % after {} s{per}",
            join(&|s| s.settling_time_s, 2),
            join(&|s| s.overshoot_percent, 2),
            join(&|s| s.vibration_decay_time_s, 2)
        )
    };
    format!(
        "{name}: {tracking}, peak torque {:.3} N m{}; written under {out}",
        m.peak_torque_n_m,
        r.gain_error.map_or(String::new(), |e| format!(", learned-gain error {e:.3e}"))
    )
}

/// `summary.json` of `flexarm run`.
pub fn run_summary(spec: &ScenarioSpec, r: &ScenarioRun) -> Value {
    json!({
        "scenario": spec,
        "metrics": r.metrics,
        "k_learned": r.k_learned,
        "k_lqr": r.k_lqr,
        "gain_error": r.gain_error,
        "data_model_bias": r.data_model_bias,
        "learning": r.learning,
        "iterates": r.iterates,
        "steps": r.steps,
        "relearn_events": r.relearn_events,
        "detections": r.detections,
        "detection_statistic": r.detection_statistic,
        "warnings": r.warnings,
        "closed_loop_failure": r.closed_loop_failure,
    })
}

/// The columns of `trajectory.csv`, named as its header: `t_s, theta_rad, theta_d_rad, q1..qN,
/// tip_m, tau_n_m, tau_s_n_m, tau_f_n_m, s, payload_kg, k1, k2` (k = NaN for a law without gain,
/// an empty cell in the CSV).
pub fn trajectory_columns(r: &ScenarioRun) -> Vec<(String, Vec<f64>)> {
    let t = &r.trajectory;
    let mut cols =
        vec![("t_s".to_string(), t.times.clone()), ("theta_rad".into(), t.theta.clone()), ("theta_d_rad".into(), t.theta_d.clone())];
    cols.extend(t.q.iter().enumerate().map(|(i, q)| (format!("q{}", i + 1), q.clone())));
    cols.extend([
        ("tip_m".to_string(), t.tip.clone()),
        ("tau_n_m".into(), t.torque.clone()),
        ("tau_s_n_m".into(), t.torque_slow.clone()),
        ("tau_f_n_m".into(), t.torque_fast.clone()),
        ("s".into(), t.sliding.clone()),
        ("payload_kg".into(), t.payload_kg.clone()),
    ]);
    for i in 0..2 {
        cols.push((format!("k{}", i + 1), t.gain.iter().map(|g| g.map_or(f64::NAN, |g| g[i])).collect()));
    }
    cols
}

/// `trajectory.csv` (through the `csv` crate; numbers in their shortest round-trip form).
pub fn trajectory_csv(r: &ScenarioRun) -> Result<Vec<u8>, String> {
    columns_csv(&trajectory_columns(r))
}

/// `summary.json` of `flexarm run` on an n-link scenario: the one-link names, per joint and
/// per link where the one-link value is a number (metrics are arrays), gains as n rows of 2n.
pub fn chain_summary(spec: &ChainSpec, r: &ChainRun) -> Value {
    json!({
        "scenario": spec,
        "metrics": r.metrics,
        "k_learned": r.k_learned,
        "k_lqr": r.k_lqr,
        "gain_error": r.gain_error,
        "learning": r.learning,
        "iterates": r.iterates,
        "relearn_events": [],
        "warnings": r.warnings,
        "closed_loop_failure": r.closed_loop_failure,
    })
}

/// The columns of an n-link run's `trajectory.csv`: `t_s`, then per joint i `theta{i}_rad`,
/// `theta{i}_d_rad`, per mode j of link i `q{i}_{j}`, per link `tip{i}_m` and `tip_fast{i}_m`,
/// per joint `tau{i}_n_m`, `tau_s{i}_n_m`, `tau_f{i}_n_m`, `s{i}`, then `payload_kg` and the gain
/// in force `k{i}_{j}` (row i, column j of K, 1-based).
pub fn chain_trajectory_columns(r: &ChainRun, spec: &ChainSpec, gain: &[Vec<f64>]) -> Vec<(String, Vec<f64>)> {
    let t = &r.trajectory;
    let n = t.theta.len();
    let len = t.times.len();
    let mut cols = vec![("t_s".to_string(), t.times.clone())];
    for i in 0..n {
        cols.push((format!("theta{}_rad", i + 1), t.theta[i].clone()));
    }
    for i in 0..n {
        cols.push((format!("theta{}_d_rad", i + 1), t.theta_d[i].clone()));
    }
    let mut k = 0;
    for i in 0..spec.links.len() {
        for j in 0..spec.plant_link_modes(i) {
            cols.push((format!("q{}_{}", i + 1, j + 1), t.q[k].clone()));
            k += 1;
        }
    }
    for i in 0..n {
        cols.push((format!("tip{}_m", i + 1), t.tip[i].clone()));
    }
    for i in 0..n {
        cols.push((format!("tip_fast{}_m", i + 1), t.tip_fast[i].clone()));
    }
    for (name, series) in [("tau", &t.torque), ("tau_s", &t.torque_slow), ("tau_f", &t.torque_fast)] {
        for i in 0..n {
            cols.push((format!("{name}{}_n_m", i + 1), series[i].clone()));
        }
    }
    for i in 0..n {
        cols.push((format!("s{}", i + 1), t.sliding[i].clone()));
    }
    cols.push(("payload_kg".into(), t.payload_kg.clone()));
    for (i, row) in gain.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            cols.push((format!("k{}_{}", i + 1, j + 1), vec![*v; len]));
        }
    }
    cols
}

/// The slow gain an n-link run used (n rows of 2n): learned, LQR, or the per-joint PD gains.
pub fn chain_gain_in_force(spec: &ChainSpec, r: &ChainRun) -> Vec<Vec<f64>> {
    use composite::chain_spec::ChainKindSpec;
    let n = spec.n();
    match (&r.k_learned, spec.controller.kind) {
        (Some(k), _) => k.clone(),
        (None, ChainKindSpec::LqrComposite) => r.k_lqr.clone(),
        _ => (0..n)
            .map(|i| {
                (0..2 * n)
                    .map(|j| {
                        if j == i {
                            spec.controller.pd_gains[0]
                        } else if j == n + i {
                            spec.controller.pd_gains[1]
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect(),
    }
}

/// Any set of named columns as CSV.
pub fn columns_csv(cols: &[(String, Vec<f64>)]) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(vec![]);
    w.write_record(cols.iter().map(|c| c.0.as_str())).map_err(|e| e.to_string())?;
    let len = cols.first().map_or(0, |c| c.1.len());
    for k in 0..len {
        let row = cols.iter().map(|(name, v)| if v[k].is_nan() && name.starts_with('k') { String::new() } else { num(v[k]) });
        w.write_record(row).map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}

/// The JSON of `flexarm learn`.
pub fn learn_json(spec: &ScenarioSpec, l: &LearnResult) -> Value {
    let iterates: Vec<Value> = l
        .radp
        .iterates
        .gains
        .iter()
        .enumerate()
        .map(|(i, k)| {
            let p = l.radp.iterates.values.get(i).map(|p| json!([[p[(0, 0)], p[(0, 1)]], [p[(1, 0)], p[(1, 1)]]]));
            json!({"k": [k[(0, 0)], k[(0, 1)]], "p": p})
        })
        .collect();
    json!({
        "name": spec.name,
        "k_learned": l.k_learned,
        "k_lqr": l.k_lqr,
        "gain_error": l.relative_error,
        "data_model_bias": l.data_model_bias,
        "warnings": spec.data_model_bias_warning(l.data_model_bias).into_iter().collect::<Vec<_>>(),
        "iterations": l.radp.iterates.iterations(),
        "rank": l.radp.rank,
        "required_rank": l.radp.required_rank,
        "condition": l.radp.condition,
        "scaled_condition": l.radp.scaled_condition,
        "excitation_ratio": l.radp.excitation_ratio,
        "rows": l.radp.n_rows,
        "iterates": iterates,
    })
}

/// `sweep.csv` as bytes.
pub fn sweep_csv(header: &[String], rows: &[Vec<String>]) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(vec![]);
    w.write_record(header).map_err(|e| e.to_string())?;
    for r in rows {
        w.write_record(r).map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}

/// `sweep_summary.json`, computed from the CSV cells (so that a merge, which reads them back,
/// gives the same bytes): per metric the count, min, median, mean and max of its finite values.
pub fn sweep_summary(name: &str, points: usize, header: &[String], rows: &[Vec<String>], shard: Option<(usize, usize)>) -> Value {
    // A header that ends with neither metric set (only a hand-made one) counts no key.
    let n_keys = metric_start(header).map_or(0, |m| m - 2);
    let mut stats = serde_json::Map::new();
    for (c, col) in header.iter().enumerate().skip(2 + n_keys) {
        if col == "error" {
            continue;
        }
        let mut v: Vec<f64> = rows.iter().filter_map(|r| r.get(c)?.parse::<f64>().ok()).filter(|v| v.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            stats.insert(col.clone(), json!({"count": 0}));
            continue;
        }
        let median = if v.len() % 2 == 1 { v[v.len() / 2] } else { 0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2]) };
        stats.insert(
            col.clone(),
            json!({"count": v.len(), "min": v[0], "median": median, "mean": v.iter().sum::<f64>() / v.len() as f64, "max": v[v.len() - 1]}),
        );
    }
    let errors: Vec<Value> = rows
        .iter()
        .filter(|r| r.last().is_some_and(|e| !e.is_empty()))
        .map(|r| json!({"index": r[0].parse::<usize>().unwrap_or(usize::MAX), "error": r.last()}))
        .collect();
    let mut summary = json!({
        "name": name,
        "points": points,
        "rows": rows.len(),
        "keys": header[2..2 + n_keys],
        "errors": errors.len(),
        "error_rows": errors,
        "metrics": stats,
    });
    if let Some((i, n)) = shard {
        summary["shard"] = json!([i, n]);
    }
    summary
}
