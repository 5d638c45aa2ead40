//! `cargo xtask figures`: every figure and table of the paper and of the later issues.

use composite::{
    ControllerKind, FastLaw, FuzzyPd, PayloadSwitch, RunResult, Scenario, SlowLaw, SlowWeights, VaryingScenario, learn, run, sweep_grid,
};
use flex_model::{ArmConfig, ArmModel, ArmParams};
use flexarm::plot::{self, Series, line_plot};
use serde_json::{Value, json};
use smc::Switching;
use sp_decompose::{TikhonovOptions, tikhonov, tikhonov_sweep};
use std::path::Path;

use crate::sweep::{full_sweep, run_sweep, sweep_json, write_sweep};
use crate::{e, imperfect, output, paper, shipped, two_link};

/// The controllers compared per payload in figure 5 (label, kind).
fn controllers(k_radp: [f64; 2], k_lqr: [f64; 2]) -> Vec<(&'static str, ControllerKind)> {
    vec![
        (RADP_SMC, ControllerKind::Composite { slow: SlowLaw::Gain(k_radp), fast: FastLaw::DEFAULT }),
        ("LQR + SMC", ControllerKind::Composite { slow: SlowLaw::Gain(k_lqr), fast: FastLaw::DEFAULT }),
        ("PD (kp = 2, kd = 3)", ControllerKind::Composite { slow: SlowLaw::Gain([2.0, 3.0]), fast: FastLaw::None }),
        ("fuzzy PD + LQ fast", ControllerKind::Composite { slow: SlowLaw::Fuzzy(FuzzyPd::default()), fast: FastLaw::Lq { r: 1.0 } }),
        (RADP_NO_FAST, ControllerKind::Composite { slow: SlowLaw::Gain(k_radp), fast: FastLaw::None }),
    ]
}

/// Table 1 (learned gain per payload against the LQR gain): its fields, formatted once for the
/// Markdown table, the CSV file and `summary.json`.
struct Table1Row {
    payload_kg: f64,
    k_radp: [f64; 2],
    k_lqr: [f64; 2],
    rel_error: f64,
    iterations: usize,
    rank: usize,
    condition: f64,
}

const TABLE1_MD_HEADER: &str =
    "| payload [kg] | RADP K | LQR K | rel. error | iterations | rank | condition |\n|---|---|---|---|---|---|---|\n";
const TABLE1_CSV_HEADER: [&str; 9] =
    ["payload_kg", "k1_radp", "k2_radp", "k1_lqr", "k2_lqr", "rel_error", "iterations", "rank", "condition"];

impl Table1Row {
    fn markdown(&self) -> String {
        format!(
            "| {} | [{:.4}, {:.4}] | [{:.4}, {:.4}] | {:.3e} | {} | {} | {:.1} |\n",
            self.payload_kg,
            self.k_radp[0],
            self.k_radp[1],
            self.k_lqr[0],
            self.k_lqr[1],
            self.rel_error,
            self.iterations,
            self.rank,
            self.condition
        )
    }
    fn csv(&self) -> Vec<String> {
        [self.payload_kg, self.k_radp[0], self.k_radp[1], self.k_lqr[0], self.k_lqr[1], self.rel_error]
            .iter()
            .map(f64::to_string)
            .chain([self.iterations.to_string(), self.rank.to_string(), self.condition.to_string()])
            .collect()
    }
    fn json(&self) -> Value {
        json!({"payload_kg": self.payload_kg, "k_radp": self.k_radp, "k_lqr": self.k_lqr, "rel_error": self.rel_error, "iterations": self.iterations, "rank": self.rank, "condition": self.condition})
    }
}

/// The names of the runs that figures 6 and 7 compare.
const RADP_SMC: &str = "RADP + SMC (corrected)";
const RADP_NO_FAST: &str = "RADP, no fast control";

/// The run called `name` among `runs`.
fn named<'a>(runs: &'a [(&str, RunResult)], name: &str) -> Result<&'a RunResult, String> {
    runs.iter().find(|(n, _)| *n == name).map(|(_, r)| r).ok_or_else(|| format!("no run named `{name}`"))
}

/// Options of [`figures`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FigureOptions {
    /// Short horizons and sweeps (for the test suite).
    pub quick: bool,
    /// Write the CSV data and PNG bitmaps next to every SVG.
    pub data_files: bool,
    /// Also the heavy studies that the README links to but does not show: the imperfect-plant
    /// study (`imperfect.md`, 13 imperfections × 6 fast laws, truths with more modes and the
    /// finite-element truth) and the full robustness sweep (`sweep.csv`). Measured on 2 cores:
    /// the figures without them take 16 s, the studies another 180 s. `--quick` runs their
    /// quick forms whatever this says.
    pub studies: bool,
}

/// Writes every figure, table and `summary.json` under `out`; returns the number of files
/// written (counted from the folder, see [`output::Written`]).
pub fn figures(out: &Path, options: FigureOptions) -> Result<usize, String> {
    let quick = options.quick;
    std::fs::create_dir_all(out).map_err(|err| format!("{}: {err}", out.display()))?;
    let written = output::Written::since_now(out);
    plot::register_font();
    plot::set_data_files(options.data_files);
    let payloads = Scenario::paper_payloads();
    let horizon = if quick { 4.0 } else { 20.0 };

    let clock = std::time::Instant::now();
    let lap = |what: &str| eprintln!("figures: {what} done at {:.1} s", clock.elapsed().as_secs_f64());
    mode_figures(out, &payloads)?;
    lap("modes");
    let (tk, sweep) = tikhonov_figures(out, quick)?;
    lap("tikhonov");
    // Learning (figure 4, Table 1) and control runs (figures 5-7), per payload, in parallel.
    let (results, laws): (Vec<Result<PayloadRuns, String>>, LawRuns) = std::thread::scope(|s| {
        let handles: Vec<_> = payloads.iter().map(|&p| s.spawn(move || payload_runs(p, horizon))).collect();
        let laws = s.spawn(move || fast_law_comparison(if quick { 3.0 } else { 12.0 }));
        (
            handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err("a worker panicked".into()))).collect(),
            laws.join().unwrap_or_else(|_| Err("a worker panicked".into())),
        )
    });
    lap("payload runs and fast laws");
    let laws = laws?;
    let laws_json = fast_law_table(out, &laws)?;
    let (table1, runs_json) = payload_figures(out, results)?;
    lap("payload figures");
    let literal = literal_figure(out, quick)?;
    lap("literal law");
    // Varying loads: the schedules of VARYING, with and without re-learning.
    let vary = varying_figures(out, quick)?;
    lap("varying loads");
    let coarse = coarse_sweep(out, quick)?;
    lap("coarse sweep");
    let two_link = two_link::figures(out, quick)?;
    lap("two links");
    let imperfect = if quick || options.studies {
        let v = imperfect::figures(out, quick)?;
        lap("imperfect plants");
        v
    } else {
        Value::Null
    };

    let summary = json!({
        "quick": quick,
        "studies": quick || options.studies,
        "two_link": two_link,
        "imperfect": imperfect,
        "table1": table1,
        "runs": runs_json,
        "literal_law": literal,
        "varying_loads": vary,
        "sweep_coarse": coarse,
        "fast_law_comparison": laws_json,
        "tikhonov": {"epsilon": tk.epsilon, "max_theta_error": tk.max_theta_error, "max_q_error": tk.max_q_error, "max_q_relative_error": tk.max_q_relative_error},
        "tikhonov_sweep": sweep,
        "frequencies_csv": "frequencies.csv",
    });
    std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary).map_err(e)?).map_err(e)?;
    // The full robustness sweep too (sweep.csv, its two heat maps as SVG and PNG and
    // sweep_summary.json), so that one command regenerates docs/figures.
    if options.studies && !quick {
        full_sweep(out, false)?;
        lap("full sweep");
    }
    Ok(written.count())
}

/// The clamped-mass modes of each payload (one figure each) and `frequencies.csv`.
fn mode_figures(out: &Path, payloads: &[f64]) -> Result<(), String> {
    // Modes and frequencies.
    let mut freq_rows: Vec<Vec<String>> = vec![];
    for &p in payloads {
        let model = ArmModel::new(&ArmParams::default_arm(p).map_err(e)?).map_err(e)?;
        let xs: Vec<f64> = (0..=100).map(|i| i as f64 / 100.0).collect();
        let ys: Vec<Vec<f64>> = model.modes().iter().map(|m| xs.iter().map(|&x| m.eval(x).phi).collect()).collect();
        let series: Vec<Series> = ys.iter().enumerate().map(|(i, y)| Series { label: format!("φ{}", i + 1), x: &xs, y }).collect();
        line_plot(&out.join(format!("modes_m{p}.svg")), &format!("Clamped-mass modes, m_p = {p} kg"), "x [m]", "φ(x)", &series, false)?;
        for (i, m) in model.modes().iter().enumerate() {
            freq_rows.push(vec![
                p.to_string(),
                (i + 1).to_string(),
                m.lambda().to_string(),
                m.omega_rad_s().to_string(),
                (m.omega_rad_s() / (2.0 * std::f64::consts::PI)).to_string(),
            ]);
        }
    }
    plot::write_table(&out.join("frequencies.csv"), &["payload_kg", "mode", "lambda", "omega_rad_s", "frequency_hz"], &freq_rows)?;

    Ok(())
}

/// Figures 1-3 (the Tikhonov check on the default arm, m_p = 0) and the ε sweep with its slopes.
fn tikhonov_figures(out: &Path, quick: bool) -> Result<(sp_decompose::TikhonovReport, sp_decompose::TikhonovSweep), String> {
    // Figures 1-3: Tikhonov check on the default arm (m_p = 0), and the ε sweep.
    let model0 = ArmModel::new(&ArmParams::default_arm(0.0).map_err(e)?).map_err(e)?;
    let tk = tikhonov(&model0, &TikhonovOptions { horizon_s: if quick { 2.0 } else { 5.0 }, ..Default::default() }).map_err(e)?;
    line_plot(
        &out.join("fig1_theta_vs_slow.svg"),
        "Fig. 1: θ of the full arm vs θˢ of the slow subsystem",
        "t [s]",
        "θ [rad]",
        &[
            Series { label: "θ (full)".into(), x: &tk.times, y: &tk.theta_full },
            Series { label: "θˢ (slow)".into(), x: &tk.times, y: &tk.theta_slow },
        ],
        false,
    )?;
    for (i, name) in [(0usize, "fig2_q1_vs_fast"), (1, "fig3_q2_vs_fast")] {
        line_plot(
            &out.join(format!("{name}.svg")),
            &format!("Fig. {}: q{} of the full arm vs ε(zˢ + zᶠ)", i + 2, i + 1),
            "t [s]",
            &format!("q{} [m]", i + 1),
            &[
                Series { label: format!("q{} (full)", i + 1), x: &tk.times, y: &tk.q_full[i] },
                Series { label: "ε(zˢ + zᶠ)".into(), x: &tk.times, y: &tk.q_approx[i] },
            ],
            false,
        )?;
    }
    let scales: Vec<f64> = if quick { vec![0.5, 2.0, 8.0] } else { vec![0.25, 0.5, 1.0, 2.0, 4.0, 8.0] };
    let sweep = tikhonov_sweep(
        &ArmConfig::default_arm(0.1),
        &scales,
        &TikhonovOptions { horizon_s: if quick { 1.0 } else { 4.0 }, record_every: 20, ..Default::default() },
    )
    .map_err(e)?;
    // Measured points as markers, the least-squares lines through them (the reported slopes),
    // and a slope-1 reference (O(ε)) through the θ points' geometric mean.
    let fit = |ys: &[f64], slope: f64| -> Vec<f64> {
        let n = ys.len() as f64;
        let c = ys.iter().zip(&sweep.epsilons).map(|(y, e)| y.ln() - slope * e.ln()).sum::<f64>() / n;
        sweep.epsilons.iter().map(|e| (c + slope * e.ln()).exp()).collect()
    };
    let theta_fit = fit(&sweep.theta_errors, sweep.theta_slope);
    let q_fit = fit(&sweep.q_errors, sweep.q_slope);
    let slope_one: Vec<f64> = {
        let g = sweep.theta_errors.iter().map(|v| v.ln()).sum::<f64>() / sweep.theta_errors.len() as f64;
        let ge = sweep.epsilons.iter().map(|v| v.ln()).sum::<f64>() / sweep.epsilons.len() as f64;
        sweep.epsilons.iter().map(|e| (g + (e.ln() - ge)).exp() * 0.5).collect()
    };
    plot::Figure::new(
        &format!("Tikhonov errors vs ε (fitted slopes: θ {:.2}, q {:.2})", sweep.theta_slope, sweep.q_slope),
        "ε [s²]",
        "max error (θ in rad, q in m)",
    )
    .log(true)
    .markers(Series { label: "max|θ − θˢ| [rad]".into(), x: &sweep.epsilons, y: &sweep.theta_errors }, 0)
    .markers(Series { label: "max|q − ε(zˢ+zᶠ)| [m]".into(), x: &sweep.epsilons, y: &sweep.q_errors }, 1)
    .reference(Series { label: format!("θ fit, slope {:.2}", sweep.theta_slope), x: &sweep.epsilons, y: &theta_fit }, 0)
    .reference(Series { label: format!("q fit, slope {:.2}", sweep.q_slope), x: &sweep.epsilons, y: &q_fit }, 1)
    .reference(Series { label: "slope 1 (O(ε))".into(), x: &sweep.epsilons, y: &slope_one }, 7)
    .draw(&out.join("tikhonov_slope.svg"))?;

    Ok((tk, sweep))
}

/// `fast_laws.md`: every fast-law candidate on every payload; returns their summary entries.
fn fast_law_table(out: &Path, laws: &[LawRun]) -> Result<Vec<Value>, String> {
    let mut laws_md = String::from(
        "Fast-law candidates in the composite loop (LQR slow gain, θ 0 → 1 rad; the default is picked by the worst vibration decay over the payloads).\n\n| fast law | payload [kg] | settling [s] | overshoot [%] | vibration < 1 % after [s] | peak vibration [mm] | peak τ [N m] | TV(τ) [N m] | power above ω₁ |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for (name, p, r) in laws {
        let m = &r.metrics;
        laws_md += &format!(
            "| {name} | {p} | {:.2} | {:.2} | {:.2} | {:.3} | {:.2} | {:.3e} | {:.3} |\n",
            m.settling_time_s,
            m.overshoot_percent,
            m.vibration_decay_time_s,
            1e3 * m.peak_vibration_m,
            m.peak_torque_n_m,
            m.torque_total_variation,
            m.torque_high_frequency_share
        );
    }
    std::fs::write(out.join("fast_laws.md"), &laws_md).map_err(e)?;
    let laws_json: Vec<Value> = laws.iter().map(|(n, p, r)| json!({"fast_law": n, "payload_kg": p, "metrics": r.metrics})).collect();
    Ok(laws_json)
}

/// Figure 4 (the RADP iterates), Table 1 and figures 5-7 of every payload; returns Table 1's
/// and the runs' summary entries.
fn payload_figures(out: &Path, results: Vec<Result<PayloadRuns, String>>) -> Result<(Vec<Value>, Vec<Value>), String> {
    let mut table_md = String::from(TABLE1_MD_HEADER);
    let mut table_rows: Vec<Vec<String>> = vec![];
    let mut table1 = vec![];
    let mut runs_json = vec![];
    for r in results {
        let r = r?;
        let p = r.row.payload_kg;
        let its: Vec<f64> = (0..r.gains.len()).map(|i| i as f64).collect();
        let k1: Vec<f64> = r.gains.iter().map(|g| g[0]).collect();
        let k2: Vec<f64> = r.gains.iter().map(|g| g[1]).collect();
        let l1 = vec![r.row.k_lqr[0]; its.len()];
        let l2 = vec![r.row.k_lqr[1]; its.len()];
        plot::Figure::new(&format!("Fig. 4: RADP iterates K_k vs the LQR gain, m_p = {p} kg"), "iteration k", "gain")
            .integer_x()
            .markers(Series { label: "K1 (RADP)".into(), x: &its, y: &k1 }, 0)
            .markers(Series { label: "K2 (RADP)".into(), x: &its, y: &k2 }, 1)
            .reference(Series { label: "K1 (LQR)".into(), x: &its, y: &l1 }, 0)
            .reference(Series { label: "K2 (LQR)".into(), x: &its, y: &l2 }, 1)
            .draw(&out.join(format!("fig4_gains_m{p}.svg")))?;

        let row = &r.row;
        table_md += &row.markdown();
        table_rows.push(row.csv());
        table1.push(row.json());
        let th: Vec<Series> = r.runs.iter().map(|(name, run)| Series { label: name.to_string(), x: &run.times, y: &run.theta }).collect();
        line_plot(
            &out.join(format!("fig5_theta_m{p}.svg")),
            &format!("Fig. 5: θ under each controller, m_p = {p} kg (θ_d = 1 rad)"),
            "t [s]",
            "θ [rad]",
            &th,
            false,
        )?;
        let (with, without) = (named(&r.runs, RADP_SMC)?, named(&r.runs, RADP_NO_FAST)?);
        for (i, fig) in [(0usize, 6), (1, 7)] {
            line_plot(
                &out.join(format!("fig{fig}_q{}_m{p}.svg", i + 1)),
                &format!("Fig. {fig}: q{} with and without the fast controller, m_p = {p} kg", i + 1),
                "t [s]",
                &format!("q{} [m]", i + 1),
                &[
                    Series { label: "RADP + SMC".into(), x: &with.times, y: &with.q[i] },
                    Series { label: "no fast control".into(), x: &without.times, y: &without.q[i] },
                ],
                false,
            )?;
        }
        for (name, run) in &r.runs {
            runs_json.push(json!({"controller": name, "payload_kg": p, "metrics": run.metrics}));
        }
    }
    std::fs::write(out.join("table1.md"), &table_md).map_err(e)?;
    plot::write_table(&out.join("table1.csv"), &TABLE1_CSV_HEADER, &table_rows)?;

    Ok((table1, runs_json))
}

/// The paper's literal law (32) next to the corrected law.
fn literal_figure(out: &Path, quick: bool) -> Result<Vec<Value>, String> {
    // The literal law (32) next to the corrected law.
    let lit = literal_comparison(if quick { 3.0 } else { 10.0 })?;
    let series: Vec<Series> = lit.iter().map(|(n, r)| Series { label: n.to_string(), x: &r.times, y: &r.theta }).collect();
    line_plot(
        &out.join("literal_law.svg"),
        "The paper's law (32) cancels τˢ: θ does not track (m_p = 0.1 kg)",
        "t [s]",
        "θ [rad]",
        &series,
        false,
    )?;
    let literal: Vec<Value> =
        lit.iter().map(|(n, r)| json!({"controller": n, "theta_final": r.theta.last(), "metrics": r.metrics})).collect();

    Ok(literal)
}

/// A coarse robustness sweep over the payload-stiffness plane (the full one: `cargo xtask
/// sweep`): its two heat maps and CSV; returns its summary entry.
fn coarse_sweep(out: &Path, quick: bool) -> Result<Value, String> {
    let coarse = if quick {
        sweep_grid(&[0.0, 0.5], &[0.8, 1.2], &[1.0], &[0.0])
    } else {
        sweep_grid(&[0.0, 0.25, 0.5], &[0.8, 1.0, 1.2], &[1.0], &[0.0])
    };
    let coarse_rows = run_sweep(&coarse, if quick { 10.0 } else { 20.0 }, false);
    write_sweep(out, "sweep_coarse", &coarse_rows)?;
    Ok(sweep_json(&coarse_rows))
}

/// One payload's learning (its Table 1 row and the RADP iterates) and control runs.
struct PayloadRuns {
    row: Table1Row,
    gains: Vec<[f64; 2]>,
    runs: Vec<(&'static str, RunResult)>,
}

fn payload_runs(p: f64, horizon: f64) -> Result<PayloadRuns, String> {
    let spec = paper(p)?;
    let sc = Scenario { horizon_s: horizon, ..spec.scenario() };
    let l = learn(&sc, &spec.learning_options()).map_err(e)?;
    let gains = l.radp.iterates.gains.iter().map(|g| [g[(0, 0)], g[(0, 1)]]).collect();
    let mut runs = vec![];
    for (name, kind) in controllers(l.k_learned, l.k_lqr) {
        runs.push((name, run(&sc, &kind).map_err(|err| format!("{name}, m_p = {p}: {err}"))?));
    }
    let row = Table1Row {
        payload_kg: p,
        k_radp: l.k_learned,
        k_lqr: l.k_lqr,
        rel_error: l.relative_error,
        iterations: l.radp.iterates.iterations(),
        rank: l.radp.rank,
        condition: l.radp.condition,
    };
    Ok(PayloadRuns { row, gains, runs })
}

/// Payloads of the fast-law comparison (beyond the paper's 0.2 kg, to pick a robust default).
const LAW_PAYLOADS: [f64; 3] = [0.0, 0.2, 0.5];

/// One fast-law comparison run: law name, payload, result.
type LawRun = (&'static str, f64, RunResult);
type LawRuns = Result<Vec<LawRun>, String>;

fn fast_law_comparison(horizon: f64) -> LawRuns {
    let laws = [
        ("reaching, paper G, sat, 1 Hz (default)", FastLaw::DEFAULT),
        ("reaching, paper G, sat, 2 Hz", FastLaw::Reaching { bandwidth_hz: 2.0 }),
        ("reaching, paper G, sat, 5 Hz", FastLaw::Reaching { bandwidth_hz: 5.0 }),
        ("reaching, paper G, tanh, 1 Hz", FastLaw::ReachingTanh { bandwidth_hz: 1.0 }),
        ("reaching, LQ surface, sat, 1 Hz", FastLaw::LqSurface { bandwidth_hz: 1.0 }),
        ("linear LQ fast feedback", FastLaw::Lq { r: 1.0 }),
        ("literal (32), sat(s/1)", FastLaw::PaperLiteral(Switching::Saturation { width: 1.0 })),
        ("no fast control", FastLaw::None),
    ];
    let per_payload: Vec<LawRuns> = std::thread::scope(|s| {
        let handles: Vec<_> = LAW_PAYLOADS
            .iter()
            .map(|&p| {
                s.spawn(move || {
                    let sc = Scenario { horizon_s: horizon, ..Scenario::paper(p) };
                    let k = composite::lqr_gain(&sc.arm, SlowWeights::PAPER).map_err(e)?;
                    laws.iter()
                        .map(|&(name, fast)| {
                            run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast })
                                .map(|r| (name, p, r))
                                .map_err(|err| format!("{name}: {err}"))
                        })
                        .collect::<Result<Vec<_>, String>>()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err("a worker panicked".into()))).collect()
    });
    let mut out = vec![];
    for r in per_payload {
        out.extend(r?);
    }
    Ok(out)
}

/// The varying-load schedules of `cargo xtask figures`: (scenario file, figure prefix, title).
pub const VARYING: [(&str, &str, &str); 4] = [
    ("grasp_release.toml", "varying", "Grasp (0 → 0.2 kg) at 20 s, release at 40 s"),
    ("multi_step.toml", "multi_step", "Payload 0 → 0.2 → 0.05 → 0.3 kg at 20, 40, 60 s"),
    ("payload_ramp.toml", "payload_ramp", "Payload ramp 0 → 0.3 kg over 20-40 s"),
    ("grasp_release_noisy.toml", "varying_noisy", "Grasp/release with 1e-4 rad θ noise"),
];

/// The re-learning comparison of one shipped schedule (shortened with `quick`).
pub fn varying_comparison(file: &str, quick: bool) -> Result<(VaryingScenario, composite::Comparison), String> {
    let spec = shipped(file)?;
    let mut sc = spec.varying();
    if quick {
        sc = VaryingScenario {
            switches: vec![PayloadSwitch { time_s: 4.0, payload_kg: 0.2, payload_inertia_kg_m2: 0.0 }],
            setpoints: vec![(0.0, 1.0), (5.0, 0.0)],
            horizon_s: 8.0,
            ..sc
        };
    }
    let c = spec.compare_relearning(&sc).map_err(e)?;
    Ok((sc, c))
}

fn varying_figures(out: &Path, quick: bool) -> Result<Value, String> {
    let runs = std::thread::scope(|s| {
        let handles: Vec<_> = VARYING.iter().map(|(file, _, _)| s.spawn(move || varying_comparison(file, quick))).collect();
        handles.into_iter().map(|h| h.join().map_err(|_| "worker panicked".to_string())?).collect::<Result<Vec<_>, String>>()
    })?;
    let mut md = String::from(
        "# Varying loads: re-learning against the fixed gain\n\nWritten by `cargo xtask figures`; every number is over the whole run (every recorded sample), against the LQR gain of the payload in force (which the controller is never told).\n\n",
    );
    let mut summary = serde_json::Map::new();
    for ((file, prefix, title), (sc, c)) in VARYING.iter().zip(&runs) {
        varying_plots(out, prefix, title, sc, c)?;
        md += &c.section(title, file);
        md += "\n";
        let measures = |a: &composite::Adaptation| json!({"integral_s": a.integral_s, "share_within_1_percent": a.share_within_1_percent, "max_error": a.max_error, "recovery_s": a.recovery_s});
        let (on, off) = (&c.relearning, &c.fixed);
        summary.insert(
            prefix.to_string(),
            json!({
                "scenario": sc,
                "relearning": {"steps": on.steps, "gain_checks": on.gain_checks, "gain_history": on.gain_history, "re_solves": on.events.len(), "final_gain": on.final_gain, "final_gain_error": on.final_gain_error, "adaptation": measures(&c.relearning_adaptation)},
                "fixed_gain": {"steps": off.steps, "gain_checks": off.gain_checks, "adaptation": measures(&c.fixed_adaptation)},
                "longest_excess_over_fixed_s": c.longest_excess_s,
                "detections": on.detections,
            }),
        );
    }
    std::fs::write(out.join("varying.md"), &md).map_err(e)?;
    Ok(Value::Object(summary))
}

/// θ, tip deflection, torque, the gain in force against the LQR gain, and the gain error of
/// one schedule.
fn varying_plots(out: &Path, prefix: &str, title: &str, sc: &VaryingScenario, c: &composite::Comparison) -> Result<(), String> {
    let (on, off) = (&c.relearning, &c.fixed);
    // Payload switches (at most 6 labelled: a ramp has many), setpoint steps and detections as
    // labelled vertical markers on every figure.
    let mut events: Vec<(f64, String)> = if sc.switches.len() <= 6 {
        sc.switches.iter().map(|w| (w.time_s, format!("m_p → {} kg", w.payload_kg))).collect()
    } else {
        vec![]
    };
    events.extend(sc.setpoints.iter().skip(1).map(|(t, v)| (*t, format!("θ_d → {v}"))));
    events.extend(on.detections.iter().map(|t| (*t, "detected".to_string())));
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    plot::Figure::new(&format!("{title}: θ"), "t [s]", "θ [rad]")
        .lines(&[
            Series { label: "θ_d".into(), x: &on.times, y: &on.setpoint },
            Series { label: "θ, re-learning".into(), x: &on.times, y: &on.theta },
            Series { label: "θ, fixed gain".into(), x: &off.times, y: &off.theta },
        ])
        .events(&events)
        .draw(&out.join(format!("{prefix}_theta.svg")))?;
    let tip_mm: Vec<f64> = on.tip.iter().map(|v| 1e3 * v).collect();
    let tip_off_mm: Vec<f64> = off.tip.iter().map(|v| 1e3 * v).collect();
    plot::Figure::new(&format!("{title}: tip deflection w(L)"), "t [s]", "w(L) [mm]")
        .lines(&[
            Series { label: "re-learning".into(), x: &on.times, y: &tip_mm },
            Series { label: "fixed gain".into(), x: &off.times, y: &tip_off_mm },
        ])
        .events(&events)
        .draw(&out.join(format!("{prefix}_tip.svg")))?;
    plot::Figure::new(&format!("{title}: hub torque"), "t [s]", "τ [N m]")
        .lines(&[Series { label: "re-learning".into(), x: &on.times, y: &on.torque }])
        .events(&events)
        .draw(&out.join(format!("{prefix}_torque.svg")))?;
    // The gain in force at every recorded sample, against the LQR gain of the payload in force.
    let k2: Vec<f64> = on.gain.iter().map(|k| k[1]).collect();
    let lqr_k2: Vec<f64> = c.relearning_adaptation.lqr_gain.iter().map(|k| k[1]).collect();
    let accepted_t: Vec<f64> = on.gain_history.iter().skip(1).map(|g| g.time_s).collect();
    let accepted_k2: Vec<f64> = on.gain_history.iter().skip(1).map(|g| g.k[1]).collect();
    plot::Figure::new(&format!("{title}: K2 in force (re-learning) vs the LQR K2 of the payload in force"), "t [s]", "K2")
        .lines(&[
            Series { label: "K2 in force".into(), x: &on.times, y: &k2 },
            Series { label: "K2 LQR (current payload)".into(), x: &on.times, y: &lqr_k2 },
        ])
        .markers(Series { label: "gain taken over (learned or recalled)".into(), x: &accepted_t, y: &accepted_k2 }, 0)
        .events(&events)
        .draw(&out.join(format!("{prefix}_gain.svg")))?;
    let pct = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| 100.0 * x).collect() };
    let (e_on, e_off) = (pct(&c.relearning_adaptation.error), pct(&c.fixed_adaptation.error));
    plot::Figure::new(&format!("{title}: gain error against the LQR gain of the payload in force"), "t [s]", "gain error [%]")
        .lines(&[
            Series { label: "re-learning".into(), x: &on.times, y: &e_on },
            Series { label: "fixed gain".into(), x: &off.times, y: &e_off },
        ])
        .events(&events)
        .draw(&out.join(format!("{prefix}_gain_error.svg")))?;
    Ok(())
}

fn literal_comparison(horizon: f64) -> Result<Vec<(&'static str, RunResult)>, String> {
    let sc = Scenario { horizon_s: horizon, ..Scenario::paper(0.1) };
    let k = composite::lqr_gain(&sc.arm, SlowWeights::PAPER).map_err(e)?;
    let mut out = vec![];
    for (name, fast) in [
        ("literal (32), sat(s/1)", FastLaw::PaperLiteral(Switching::Saturation { width: 1.0 })),
        ("literal (32), sgn", FastLaw::PaperLiteral(Switching::Sign)),
        ("corrected (default)", FastLaw::DEFAULT),
    ] {
        match run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast }) {
            Ok(r) => out.push((name, r)),
            Err(err) => return Err(format!("{name}: {err}")),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn quick_pipeline_writes_every_file() {
        let dir = std::env::temp_dir().join(format!("flexarm-figures-{}", std::process::id()));
        let n = super::figures(&dir, super::FigureOptions { quick: true, data_files: true, studies: false }).unwrap();
        for f in [
            "table1.md",
            "table1.csv",
            "summary.json",
            "fig1_theta_vs_slow.svg",
            "fig4_gains_m0.1.svg",
            "fig5_theta_m0.2.svg",
            "fig7_q2_m0.svg",
            "literal_law.svg",
            "tikhonov_slope.csv",
        ] {
            assert!(dir.join(f).exists(), "{f} missing");
        }
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["table1"].as_array().unwrap().len(), 3);
        assert_eq!(summary["runs"].as_array().unwrap().len(), 15);
        // The folder is new: the count is every file in it.
        let in_dir = std::fs::read_dir(&dir).unwrap().filter(|e| e.as_ref().unwrap().metadata().unwrap().is_file()).count();
        assert_eq!(n, in_dir);
        assert!(n > 30);
        // Every CSV reads with a standard reader and every row has the header's width (labels
        // such as "PD (kp = 2, kd = 3)" once broke the columns of fig5_theta_m*.csv).
        let mut csvs = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|x| x == "csv") {
                let mut rdr = csv::ReaderBuilder::new().flexible(true).from_path(&path).unwrap();
                let width = rdr.headers().unwrap().len();
                let mut rows = 0;
                for rec in rdr.records() {
                    let rec = rec.unwrap();
                    assert_eq!(rec.len(), width, "{}: row {rows} has {} cells, the header {width}", path.display(), rec.len());
                    rows += 1;
                }
                assert!(rows > 0, "{}: no rows", path.display());
                csvs += 1;
            }
        }
        assert!(csvs >= 20, "only {csvs} CSV files");
        // Every SVG: numeric labels with at most 6 significant digits, and no two labels of one
        // axis (or one row of heat-map cells) overlapping.
        let mut svgs = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|x| x == "svg") {
                let text = std::fs::read_to_string(&path).unwrap();
                if let Err(m) = crate::svg_check::check_labels(&text) {
                    panic!("{}: {m}", path.display());
                }
                svgs += 1;
            }
        }
        assert!(svgs >= 25, "only {svgs} SVG files");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
