//! The two-link figures and Table 2 of `cargo xtask figures` (DESIGN.md §12, issue 15): De Luca
//! & Siciliano's arm, from the shipped `scenarios/two_link_dls.toml`.

use composite::chain::{ChainControl, ChainController, ChainFastLaw, ChainTrajectory, chain_learn, chain_linear_closed_loop, chain_run};
use composite::chain_spec::{ChainKindSpec, ChainSpec};
use flex_model::ChainModel;
use flexarm::plot::{Figure, Series};
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::Path;

fn e<E: std::fmt::Display>(err: E) -> String {
    err.to_string()
}

const SCENARIO: &str = include_str!("../../scenarios/two_link_dls.toml");

/// The shipped two-link scenario with payload `p` (J_p scaled with it: 5e-3 p).
pub fn dls(p: f64) -> Result<ChainSpec, String> {
    let spec = match flexarm::scenario_file::parse_any("scenarios/two_link_dls.toml", SCENARIO).map_err(e)? {
        flexarm::scenario_file::AnyScenario::Chain(s) => *s,
        flexarm::scenario_file::AnyScenario::One(_) => return Err("scenarios/two_link_dls.toml is not a two-link scenario".into()),
    };
    let mut spec = spec;
    spec.tip.payload_kg = p;
    spec.tip.payload_inertia_kg_m2 = 5e-3 * p;
    spec.name = format!("DLS two-link arm, {p} kg");
    Ok(spec)
}

/// Per-joint (or per-link) values joined by " / ", `d` decimals, NaN as —.
fn pair(v: &[f64], d: usize) -> String {
    v.iter().map(|x| if x.is_nan() { "—".to_string() } else { format!("{x:.*}", d) }).collect::<Vec<_>>().join(" / ")
}

fn fmt_gain(k: &[f64]) -> String {
    format!(
        "[{}; {}]",
        k[..4].iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "),
        k[4..].iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", ")
    )
}

/// The scenario's control run with another gain, fast law, payload schedule and horizon.
fn control(spec: &ChainSpec, gain: Vec<f64>, fast: ChainFastLaw, payloads: Vec<(f64, f64, f64)>, horizon: f64) -> ChainControl {
    ChainControl { payloads, horizon_s: horizon, ..spec.control(gain, fast) }
}

/// Writes the two-link figures, `two_link.md` (Table 2 and the run metrics) and returns
/// the summary's `two_link` entry.
pub fn figures(out: &Path, quick: bool) -> Result<Value, String> {
    let horizon = if quick { 4.0 } else { 10.0 };
    let mut md = String::from(
        "# Two links: De Luca & Siciliano's arm (written by `cargo xtask figures`)\n\n\
         Scenario `scenarios/two_link_dls.toml`: both links L = 0.5 m, ρ = 0.2 kg/m, EI = 1 N m², two clamped-mass modes each, \
         J_h = 0.1 kg m², m_h2 = 1 kg; payload m_p with J_p = 5e-3·m_p; step θ_d = [0, 0] → [0.6, 0.4] rad at 0 s; \
         Q = diag(4, 4, 0.4, 0.4), R = I on x^s = [ψ − θ_d, ψ̇] (ψ the rigid-body coordinates, `docs/two_link.md`); \
         fast law: sliding mode per channel on the LQ surface (R_f = 0.15, k = 1 N m, Φ = 0.7 N m). Sample time 1e-4 s, RK4.\n\n",
    );
    let (table, learned) = table2(&mut md)?;
    let (runs_json, fig_runs) = step_responses(&mut md, &learned, horizon)?;
    let change_json = payload_change(&mut md, &learned[1].1, horizon)?;
    run_figures(out, &fig_runs)?;
    iterates_figure(out, &learned[1].1)?;
    std::fs::write(out.join("two_link.md"), &md).map_err(e)?;
    Ok(json!({"table2": table, "runs": runs_json, "payload_change": change_json, "horizon_s": horizon}))
}

/// A run's trajectory with its controller's label.
type LabelledRun = (String, ChainTrajectory);

/// A payload's learning on the flexible arm, with its payload.
type Learned = (f64, composite::chain::ChainLearnResult);

/// Table 2: the learned against the LQR gain per payload, and the same learning on the rigid
/// arm; returns the table's summary entries and the learned gains.
fn table2(md: &mut String) -> Result<(Vec<Value>, Vec<Learned>), String> {
    // Table 2.
    let _ = writeln!(md, "## Table 2: learned vs LQR gain of the linearised slow subsystem\n");
    let _ = writeln!(
        md,
        "| m_p [kg] | K learned (RADP, flexible arm) | K LQR (linearised at θ_d) | ‖ΔK‖/‖K‖ | same, RADP on the rigid arm | iterations | rank (of 18) | cond |\n|---|---|---|---|---|---|---|---|"
    );
    let mut table = vec![];
    let mut learned = vec![];
    for p in [0.0, 0.1, 0.2] {
        let spec = dls(p)?;
        let model = ChainModel::new(&spec.arm()).map_err(e)?;
        let sp = spec.setpoints()[0].1.clone();
        let opts = spec_learning(&spec)?;
        let l = chain_learn(&model, &sp, &opts).map_err(e)?;
        // The same learning on the rigid arm (every link rigid, same masses): its error is what
        // the nonlinearity of the rigid dynamics (the linearisation) leaves.
        let mut rigid = spec.arm();
        for link in &mut rigid.links {
            link.rigid = true;
            link.n_modes = None;
            link.flexural_rigidity_n_m2 = None;
        }
        let rigid_model = ChainModel::new(&rigid).map_err(e)?;
        let mut ro = opts.clone();
        ro.fast = ChainFastLaw::None;
        let lr = chain_learn(&rigid_model, &sp, &ro).map_err(e)?;
        let _ = writeln!(
            md,
            "| {p} | {} | {} | {:.3e} | {:.3e} | {} | {} | {:.0} |",
            fmt_gain(&l.k_learned),
            fmt_gain(&l.k_lqr),
            l.relative_error,
            lr.relative_error,
            l.radp.iterates.iterations(),
            l.radp.rank,
            l.radp.condition
        );
        table.push(json!({"payload_kg": p, "k_learned": l.k_learned, "k_lqr": l.k_lqr, "relative_error": l.relative_error,
            "relative_error_rigid_arm": lr.relative_error, "iterations": l.radp.iterates.iterations(), "rank": l.radp.rank, "condition": l.radp.condition}));
        learned.push((p, l));
    }
    Ok((table, learned))
}

/// The step responses of every payload under each controller; returns their summary entries
/// and the 0.1 kg trajectories for the figures.
fn step_responses(md: &mut String, learned: &[Learned], horizon: f64) -> Result<(Vec<Value>, Vec<LabelledRun>), String> {
    // Runs per payload and controller.
    let _ = writeln!(md, "\n## Step responses ({horizon} s)\n");
    let _ = writeln!(
        md,
        "Settling: from the step until θ_i stays within 2 % of the step (2 mrad at least; the one-link definition); vibration: last time the fast part of link i's tip deflection \
         w^f_i ≥ 1 % of its peak; deflection: the same for the whole tip deflection w_i. Per joint / per link.\n"
    );
    let _ = writeln!(
        md,
        "| m_p [kg] | controller | settling [s] | overshoot [%] | vibration < 1 % after [s] | deflection < 1 % after [s] | peak torque [N m] |\n|---|---|---|---|---|---|---|"
    );
    let mut runs_json = vec![];
    let mut fig_runs: Vec<LabelledRun> = vec![];
    for (p, l) in learned {
        let spec = dls(*p)?;
        let model = ChainModel::new(&spec.arm()).map_err(e)?;
        let mut pd = vec![0.0; 8];
        for i in 0..2 {
            pd[i * 4 + i] = spec.controller.pd_gains[0];
            pd[i * 4 + 2 + i] = spec.controller.pd_gains[1];
        }
        let fast = spec.controller.fast.law();
        let cases: Vec<(&str, Vec<f64>, ChainFastLaw)> = vec![
            ("RADP + SMC", l.k_learned.clone(), fast),
            ("LQR + SMC", l.k_lqr.clone(), fast),
            ("RADP, no fast control", l.k_learned.clone(), ChainFastLaw::None),
            ("PD (kp = 2, kd = 1) + SMC", pd, fast),
        ];
        for (label, gain, law) in cases {
            // The linear closed-loop spectrum at θ_d: the slowest flexible mode's decay rate.
            let ctrl = ChainController::new(&model, &gain, law, &spec.setpoints()[0].1, None).map_err(e)?;
            let acl = chain_linear_closed_loop(&model, &ctrl).map_err(e)?;
            let max_re = acl.complex_eigenvalues().iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
            match chain_run(&spec.arm(), &control(&spec, gain.clone(), law, vec![], horizon)) {
                Ok((m, t)) => {
                    let _ = writeln!(
                        md,
                        "| {p} | {label} | {} | {} | {} | {} | {} |",
                        pair(&m.settling_time_s, 2),
                        pair(&m.overshoot_percent, 1),
                        pair(&m.vibration_decay_time_s, 2),
                        pair(&m.deflection_decay_time_s, 2),
                        pair(&m.peak_torque_n_m, 2)
                    );
                    runs_json.push(json!({"payload_kg": p, "controller": label, "metrics": m, "linear_max_real_part": max_re}));
                    if *p == 0.1 {
                        fig_runs.push((label.to_string(), t));
                    }
                }
                Err(err) => {
                    let _ = writeln!(md, "| {p} | {label} | {err} | | | | |");
                    runs_json.push(json!({"payload_kg": p, "controller": label, "error": err.to_string(), "linear_max_real_part": max_re}));
                }
            }
        }
    }
    Ok((runs_json, fig_runs))
}

/// A payload change 0.1 → 0.2 kg at half the horizon, the gain learned at 0.1 kg (`l01`) kept.
fn payload_change(md: &mut String, l01: &composite::chain::ChainLearnResult, horizon: f64) -> Result<Value, String> {
    let spec = dls(0.1)?;
    let t_change = (horizon / 2.0).round();
    let mut sp = spec.clone();
    sp.setpoint = vec![
        composite::chain_spec::ChainSetpointEntry { time_s: 0.0, theta_rad: vec![0.6, 0.4] },
        composite::chain_spec::ChainSetpointEntry { time_s: t_change, theta_rad: vec![0.3, -0.2] },
    ];
    let change = chain_run(
        &sp.arm(),
        &control(&sp, l01.k_learned.clone(), spec.controller.fast.law(), vec![(t_change, 0.2, 1e-3)], horizon + t_change),
    );
    let change_json = match &change {
        Ok((m, _)) => {
            let _ = writeln!(
                md,
                "\nPayload change 0.1 → 0.2 kg at {t_change} s with a step to θ_d = [0.3, −0.2] rad there (gain learned at 0.1 kg kept): \
                 after the second step settling {} s, overshoot {} %, vibration < 1 % after {} s.",
                pair(&m.settling_time_s, 2),
                pair(&m.overshoot_percent, 1),
                pair(&m.vibration_decay_time_s, 2)
            );
            json!({"metrics": m})
        }
        Err(err) => {
            let _ = writeln!(md, "\nPayload change 0.1 → 0.2 kg at {t_change} s: {err}");
            json!({"error": err.to_string()})
        }
    };
    Ok(change_json)
}

/// The joint angles, torques and tip deflections of the 0.1 kg runs.
fn run_figures(out: &Path, fig_runs: &[LabelledRun]) -> Result<(), String> {
    // Figures (m_p = 0.1 kg).
    if let Some((_, t)) = fig_runs.iter().find(|(l, _)| l == "RADP + SMC") {
        let series: Vec<Series> = (0..2)
            .flat_map(|i| {
                [
                    Series { label: format!("θ{}", i + 1), x: &t.times, y: &t.theta[i] },
                    Series { label: format!("θ{}_d", i + 1), x: &t.times, y: &t.theta_d[i] },
                ]
            })
            .collect();
        Figure::new("Two links (0.1 kg): joint angles and setpoints, RADP + SMC", "t [s]", "θ [rad]")
            .lines(&series)
            .draw(&out.join("two_link_theta.svg"))?;
        let mut series = vec![];
        for i in 0..2 {
            series.push(Series { label: format!("τ{}", i + 1), x: &t.times, y: &t.torque[i] });
            series.push(Series { label: format!("τ{}ᶠ", i + 1), x: &t.times, y: &t.torque_fast[i] });
        }
        Figure::new("Two links (0.1 kg): joint torques and their fast parts", "t [s]", "torque [N m]")
            .lines(&series)
            .draw(&out.join("two_link_torque.svg"))?;
    }
    let with = fig_runs.iter().find(|(l, _)| l == "RADP + SMC");
    let without = fig_runs.iter().find(|(l, _)| l == "RADP, no fast control");
    if let (Some((_, a)), Some((_, b))) = (with, without) {
        for i in 0..2 {
            let ya: Vec<f64> = a.tip[i].iter().map(|v| 1e3 * v).collect();
            let yb: Vec<f64> = b.tip[i].iter().map(|v| 1e3 * v).collect();
            Figure::new(
                &format!("Two links (0.1 kg): link {} tip deflection with and without the fast control", i + 1),
                "t [s]",
                &format!("w{}(L{}) [mm]", i + 1, i + 1),
            )
            .lines(&[
                Series { label: "RADP + SMC".into(), x: &a.times, y: &ya },
                Series { label: "RADP, no fast control".into(), x: &b.times, y: &yb },
            ])
            .draw(&out.join(format!("two_link_tip{}.svg", i + 1)))?;
        }
    }
    Ok(())
}

/// The RADP iterates of the 0.1 kg learning (`l`) against the LQR gain.
fn iterates_figure(out: &Path, l: &composite::chain::ChainLearnResult) -> Result<(), String> {
    // RADP iterates against the LQR gain (0.1 kg).
    let it: Vec<f64> = (0..l.radp.iterates.gains.len()).map(|k| k as f64).collect();
    let entries: Vec<(String, Vec<f64>, f64)> = [(0usize, 0usize), (0, 2), (1, 1), (1, 3)]
        .iter()
        .map(|&(i, j)| (format!("K{}{}", i + 1, j + 1), l.radp.iterates.gains.iter().map(|g| g[(i, j)]).collect(), l.k_lqr[i * 4 + j]))
        .collect();
    let refs: Vec<Vec<f64>> = entries.iter().map(|(_, _, r)| vec![*r; it.len()]).collect();
    let mut fig = Figure::new("Two links (0.1 kg): RADP iterates K_k against the LQR gain (dashed)", "iteration k", "gain")
        .lines(&entries.iter().map(|(n, y, _)| Series { label: n.clone(), x: &it, y }).collect::<Vec<_>>());
    for (c, (n, _, _)) in entries.iter().enumerate() {
        fig = fig.reference(Series { label: format!("{n} LQR"), x: &it, y: &refs[c] }, c);
    }
    fig.draw(&out.join("two_link_iterates.svg"))?;
    Ok(())
}

/// The learning options a shipped two-link scenario resolves to (the same as `flexarm learn`).
fn spec_learning(spec: &ChainSpec) -> Result<composite::chain::ChainLearning, String> {
    if spec.controller.kind != ChainKindSpec::Composite {
        return Err("scenarios/two_link_dls.toml must use the composite controller".into());
    }
    Ok(spec.learning_options())
}
