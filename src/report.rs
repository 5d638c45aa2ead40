//! What the front end reports (DESIGN.md §11), shared by the `flexarm` binary and the Python
//! bindings so that both give the same names and the same numbers: the run's `summary.json`,
//! the trajectory's columns, the learning phase's JSON and the sweep's summary.

use crate::sweep::{metric_columns, num};
use composite::LearnResult;
use composite::spec::{ScenarioRun, ScenarioSpec};
use serde_json::{Value, json};

/// `summary.json` of `flexarm run`.
pub fn run_summary(spec: &ScenarioSpec, r: &ScenarioRun) -> Value {
    json!({
        "scenario": spec,
        "metrics": r.metrics,
        "k_learned": r.k_learned,
        "k_lqr": r.k_lqr,
        "gain_error": r.gain_error,
        "learning": r.learning,
        "iterates": r.iterates,
        "steps": r.steps.iter().map(|(t, s, o)| json!({"time_s": t, "settling_time_s": s, "overshoot_percent": o})).collect::<Vec<_>>(),
        "relearn_events": r.relearn_events,
        "detections": r.detections,
        "detection_statistic": r.detection_statistic,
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
    let cols = trajectory_columns(r);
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
    let n_keys = header.len() - 2 - metric_columns().len();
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
