//! `cargo xtask sweep`: the robustness sweep, and the sweep tables and heat maps that
//! `figures` reuses for its coarse sweep.

use composite::{SweepMetrics, SweepPoint, sweep_grid, sweep_point};
use flexarm::plot::{self};
use serde_json::{Value, json};
use std::path::Path;

use crate::e;

/// One row of a sweep: the point and its metrics or its typed error (as text).
pub type SweepRow = (SweepPoint, Result<SweepMetrics, String>);

/// Runs `points` in parallel (rayon), with a progress bar on an interactive stderr.
pub fn run_sweep(points: &[SweepPoint], horizon_s: f64, progress: bool) -> Vec<SweepRow> {
    use rayon::prelude::*;
    let bar = if progress { flexarm::progress_bar(points.len() as u64) } else { indicatif::ProgressBar::hidden() };
    let rows = points
        .par_iter()
        .map(|p| {
            let r = sweep_point(p, horizon_s).map_err(e);
            bar.inc(1);
            (*p, r)
        })
        .collect();
    bar.finish();
    rows
}

pub(crate) fn sweep_json(rows: &[SweepRow]) -> Value {
    let ok: Vec<&SweepMetrics> = rows.iter().filter_map(|r| r.1.as_ref().ok()).collect();
    let meeting = ok.iter().filter(|m| m.meets_limits).count();
    json!({
        "runs": rows.len(),
        "errors": rows.len() - ok.len(),
        "meeting_limits": meeting,
        "share_meeting_limits": meeting as f64 / rows.len().max(1) as f64,
        "max_gain_error": ok.iter().map(|m| m.gain_error).fold(0.0, f64::max),
        "rows": rows.iter().map(|(p, r)| match r { Ok(m) => json!({"point": p, "metrics": m}), Err(err) => json!({"point": p, "error": err}) }).collect::<Vec<_>>(),
    })
}

/// Writes `<name>.csv` and heat maps of settling time and learned-gain error over the
/// payload-EI plane (at the first hub-inertia scale and noise level of the grid).
pub fn write_sweep(out: &Path, name: &str, rows: &[SweepRow]) -> Result<(), String> {
    let header = [
        "payload_kg",
        "ei_scale",
        "hub_inertia_scale",
        "noise_rad",
        "seed",
        "k1",
        "k2",
        "k1_lqr",
        "k2_lqr",
        "gain_error",
        "settling_time_s",
        "overshoot_percent",
        "steady_state_error_rad",
        "vibration_decay_time_s",
        "meets_limits",
        "error",
    ];
    let table: Vec<Vec<String>> = rows
        .iter()
        .map(|(p, r)| {
            let mut row: Vec<String> = [p.payload_kg, p.ei_scale, p.hub_inertia_scale, p.noise_rad].iter().map(f64::to_string).collect();
            row.push(p.seed.to_string());
            match r {
                Ok(m) => {
                    row.extend(
                        [
                            m.k_learned[0],
                            m.k_learned[1],
                            m.k_lqr_true[0],
                            m.k_lqr_true[1],
                            m.gain_error,
                            m.settling_time_s,
                            m.overshoot_percent,
                            m.steady_state_error_rad,
                            m.vibration_decay_time_s,
                        ]
                        .iter()
                        .map(f64::to_string),
                    );
                    row.extend([m.meets_limits.to_string(), String::new()]);
                }
                Err(err) => {
                    row.extend(std::iter::repeat_n(String::new(), 9));
                    row.extend(["false".to_string(), err.clone()]);
                }
            }
            row
        })
        .collect();
    plot::write_table(&out.join(format!("{name}.csv")), &header, &table)?;
    let Some(first) = rows.first() else { return Ok(()) };
    let slice: Vec<&SweepRow> =
        rows.iter().filter(|(p, _)| p.hub_inertia_scale == first.0.hub_inertia_scale && p.noise_rad == first.0.noise_rad).collect();
    let mut xs: Vec<f64> = slice.iter().map(|(p, _)| p.payload_kg).collect();
    let mut ys: Vec<f64> = slice.iter().map(|(p, _)| p.ei_scale).collect();
    for v in [&mut xs, &mut ys] {
        v.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        v.dedup();
    }
    let cell = |f: &dyn Fn(&SweepMetrics) -> f64| -> Vec<Vec<f64>> {
        xs.iter()
            .map(|&x| {
                ys.iter()
                    .map(|&y| {
                        slice
                            .iter()
                            .find(|(p, _)| p.payload_kg == x && p.ei_scale == y)
                            .and_then(|(_, r)| r.as_ref().ok())
                            .map_or(f64::NAN, f)
                    })
                    .collect()
            })
            .collect()
    };
    let (settling, gain_error) = (cell(&|m| m.settling_time_s), cell(&|m| m.gain_error));
    let axes = |title, values, scale, unit| plot::Heat {
        title,
        xlabel: "payload [kg]",
        ylabel: "EI / nominal",
        xs: &xs,
        ys: &ys,
        values,
        scale,
        unit,
    };
    plot::heatmap(
        &out.join(format!("{name}_settling.svg")),
        &axes("2 % settling time after the step 0 → 1 rad", &settling, 1.0, "settling time [s]"),
    )?;
    plot::heatmap(
        &out.join(format!("{name}_gain_error.svg")),
        &axes("learned-gain error against the LQR gain of the true arm", &gain_error, 100.0, "gain error [%]"),
    )?;
    Ok(())
}

/// `cargo xtask sweep`: the full robustness sweep (180 points of 20 s), written under `out`;
/// with `quick`, the corners of its payload-stiffness plane at the nominal hub inertia without
/// noise (4 points of 10 s), the same files.
pub fn full_sweep(out: &Path, quick: bool) -> Result<Value, String> {
    std::fs::create_dir_all(out).map_err(e)?;
    plot::register_font();
    let (points, horizon) = if quick {
        (sweep_grid(&[0.0, 0.5], &[0.8, 1.2], &[1.0], &[0.0]), 10.0)
    } else {
        (sweep_grid(&[0.0, 0.1, 0.2, 0.3, 0.4, 0.5], &[0.8, 0.9, 1.0, 1.1, 1.2], &[0.8, 1.0, 1.2], &[0.0, 1e-4]), 20.0)
    };
    let start = std::time::Instant::now();
    let rows = run_sweep(&points, horizon, true);
    let wall = start.elapsed().as_secs_f64();
    // Heat maps at the nominal hub inertia without noise: put those rows first.
    let mut ordered: Vec<SweepRow> = rows.iter().filter(|(p, _)| p.hub_inertia_scale == 1.0 && p.noise_rad == 0.0).cloned().collect();
    ordered.extend(rows.iter().filter(|(p, _)| !(p.hub_inertia_scale == 1.0 && p.noise_rad == 0.0)).cloned());
    write_sweep(out, "sweep", &ordered)?;
    let mut summary = sweep_json(&rows);
    summary["wall_time_s"] = json!(wall);
    std::fs::write(out.join("sweep_summary.json"), serde_json::to_string_pretty(&summary).map_err(e)?).map_err(e)?;
    Ok(summary)
}
