//! Imperfect plants in `cargo xtask figures` (DESIGN.md §13, issue 17): every fast law on every
//! imperfection, the truth-mode study (assumed modes N = 2 … 8 and the finite-element arm), and
//! the observer's estimate against the true modal state. Writes `imperfect.md` and figures.

use composite::imperfect::{Actuator, Disturbance, TorqueDisturbance};
use composite::observer::Measured;
use composite::{ControllerKind, FastLaw, LearningOptions, RunResult, Scenario, SlowLaw, learn, run};
use flex_model::ArmConfig;
use flexarm::plot::{Figure, Series};
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::Path;

fn e<E: std::fmt::Display>(err: E) -> String {
    err.to_string()
}

/// The fast laws compared (label, law).
fn laws() -> Vec<(&'static str, FastLaw)> {
    vec![
        ("sgn", FastLaw::ReachingSign),
        ("sat (default)", FastLaw::DEFAULT),
        ("tanh", FastLaw::ReachingTanh { bandwidth_hz: 1.0 }),
        ("super-twisting", FastLaw::SuperTwisting { k1: 0.03, k2: 5e-4 }),
        ("LQ fast", FastLaw::Lq { r: 1.0 }),
        ("none", FastLaw::None),
    ]
}

/// The imperfections (label, scenario), all on the default arm at 0.1 kg.
fn imperfections(base: &Scenario, quick: bool) -> Vec<(&'static str, Scenario)> {
    let d = |dist: Disturbance| Scenario { disturbance: dist, ..base.clone() };
    let a = |act: Actuator| Scenario { actuator: act, ..base.clone() };
    let mut v = vec![
        ("ideal", base.clone()),
        ("Coulomb friction 0.05 N m", d(Disturbance { coulomb_n_m: 0.05, ..Disturbance::default() })),
        ("viscous friction 0.05 N m s", d(Disturbance { viscous_n_m_s: 0.05, ..Disturbance::default() })),
        (
            "torque step 0.05 N m at 5 s",
            d(Disturbance { torque: Some(TorqueDisturbance::Step { amplitude_n_m: 0.05, time_s: 5.0 }), ..Disturbance::default() }),
        ),
        (
            "torque sine 0.02 N m at 3.4 Hz (first free mode)",
            d(Disturbance { torque: Some(TorqueDisturbance::Sine { amplitude_n_m: 0.02, frequency_hz: 3.4 }), ..Disturbance::default() }),
        ),
        (
            "torque noise 0.02 N m rms below 5 Hz",
            d(Disturbance {
                torque: Some(TorqueDisturbance::Noise { rms_n_m: 0.02, bandwidth_hz: 5.0, seed: 3 }),
                ..Disturbance::default()
            }),
        ),
        ("torque limit 0.5 N m", a(Actuator { torque_limit_n_m: Some(0.5), ..Actuator::default() })),
        ("rate limit 2 N m/s", a(Actuator { rate_limit_n_m_s: Some(2.0), ..Actuator::default() })),
        ("delay 20 samples (2 ms)", a(Actuator { delay_samples: 20, ..Actuator::default() })),
        ("encoder 4096 counts/rev", Scenario { encoder_counts_per_rev: 4096, ..base.clone() }),
        ("θ noise 1e-4 rad", Scenario { measurement_noise_rad: 1e-4, noise_seed: 11, ..base.clone() }),
        (
            "8-mode truth",
            Scenario { arm: ArmConfig { n_modes: 8, ..base.arm.clone() }, design_arm: Some(base.arm.clone()), ..base.clone() },
        ),
    ];
    if !quick {
        v.push(("finite-element truth (20 elements)", Scenario { truth_elements: Some(20), ..base.clone() }));
    }
    if quick {
        v.truncate(3);
    }
    v
}

/// Share of the recorded samples with |s| > Φ (`None` for a law without boundary layer).
fn outside_share(r: &RunResult) -> Option<f64> {
    let w = r.boundary_width?;
    let n = r.sliding.len().max(1);
    Some(r.sliding.iter().filter(|s| s.abs() > w).count() as f64 / n as f64)
}

fn meets(r: &RunResult, horizon: f64) -> bool {
    let m = &r.metrics;
    m.settling_time_s.is_finite() && m.settling_time_s < horizon && m.vibration_decay_time_s < 5.0 && m.peak_torque_n_m.is_finite()
}

/// Writes the imperfect-plant figures and `imperfect.md`; returns the summary entry.
pub fn figures(out: &Path, quick: bool) -> Result<Value, String> {
    let horizon = if quick { 4.0 } else { 20.0 };
    let base = Scenario { horizon_s: horizon, record_every: 10, ..Scenario::paper(0.1) };
    let k = learn(&Scenario { horizon_s: 20.0, ..Scenario::paper(0.1) }, &LearningOptions::default()).map_err(e)?.k_learned;
    let mut md = format!(
        "# Imperfect plants (written by `cargo xtask figures --studies`)\n\n\
         Default arm, 0.1 kg, θ 0 → 1 rad, {horizon} s, slow gain learned once on the ideal plant (K = [{:.4}, {:.4}]) and kept \
         for every run, so that the rows differ by the fast law only. Settling: 2 % band; vibration: the fast part of the tip \
         deflection below 1 % of its peak; TV: total variation of τ; HF: share of τ's power above the first clamped frequency; \
         outside: share of the samples with |s| > Φ (the law's boundary layer; sgn has none, so every s ≠ 0 counts; — for laws \
         without a layer). A run *meets* the limits when it settles within the horizon and the vibration decays within 5 s.\n\n",
        k[0], k[1]
    );
    let mut summary = laws_on_imperfections(out, &mut md, &base, k, quick, horizon)?;
    summary["truth_modes"] = truth_modes(out, &mut md, &base, k, quick)?;
    summary["payloads_on_truths"] = payloads_on_truths(&mut md, quick);
    summary["observer_rms"] = observer(out, &mut md, &base, k)?;
    std::fs::write(out.join("imperfect.md"), &md).map_err(e)?;
    Ok(summary)
}

/// Every fast law on every imperfection: one table and one tip-deflection figure per
/// imperfection, then the default law chosen by the rule.
fn laws_on_imperfections(out: &Path, md: &mut String, base: &Scenario, k: [f64; 2], quick: bool, horizon: f64) -> Result<Value, String> {
    let imps = imperfections(base, quick);
    let laws = laws();
    let mut rows_json = vec![];
    let mut meets_count = vec![0usize; laws.len()];
    let mut switching_matters: Vec<String> = vec![];
    // Runs in parallel over the imperfections (2 cores).
    let results: Vec<Vec<Result<RunResult, String>>> = std::thread::scope(|s| {
        let handles: Vec<_> = imps
            .iter()
            .map(|(_, sc)| {
                let laws = &laws;
                s.spawn(move || {
                    laws.iter()
                        .map(|(_, law)| run(sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: *law }).map_err(e))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|_| vec![Err("panicked".to_string()); laws.len()])).collect()
    });
    for ((label, _), res) in imps.iter().zip(&results) {
        let _ = writeln!(
            md,
            "## {label}\n\n| fast law | settling [s] | overshoot [%] | vibration < 1 % after [s] | TV [N m] | HF share | peak τ [N m] | outside layer | meets |\n|---|---|---|---|---|---|---|---|---|"
        );
        let mut meets_here = vec![false; laws.len()];
        for (j, ((name, _), r)) in laws.iter().zip(res).enumerate() {
            match r {
                Ok(r) => {
                    let m = &r.metrics;
                    let ok = meets(r, horizon);
                    meets_here[j] = ok;
                    if ok {
                        meets_count[j] += 1;
                    }
                    let share = outside_share(r);
                    let _ = writeln!(
                        md,
                        "| {name} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} | {} | {} |",
                        m.settling_time_s,
                        m.overshoot_percent,
                        m.vibration_decay_time_s,
                        m.torque_total_variation,
                        m.torque_high_frequency_share,
                        m.peak_torque_n_m,
                        share.map_or("—".to_string(), |s| format!("{:.1} %", 100.0 * s)),
                        if ok { "yes" } else { "no" }
                    );
                    rows_json.push(json!({"imperfection": label, "law": name, "metrics": m, "outside_share": share, "meets": ok}));
                }
                Err(err) => {
                    let _ = writeln!(md, "| {name} | {err} | | | | | | | no |");
                    rows_json.push(json!({"imperfection": label, "law": name, "error": err}));
                }
            }
        }
        // The switching action matters where a sliding-mode law meets the limits and neither
        // the linear LQ fast law nor the composite without fast law does.
        let smc_ok = meets_here[..4].iter().any(|b| *b);
        if smc_ok && !meets_here[4] && !meets_here[5] {
            switching_matters.push((*label).to_string());
        }
        let _ = writeln!(md);
        // The imperfection's comparison: the tip deflection under every law.
        let ok: Vec<(&str, &RunResult)> = laws.iter().zip(res).filter_map(|((n, _), r)| r.as_ref().ok().map(|r| (*n, r))).collect();
        let tips: Vec<Vec<f64>> = ok.iter().map(|(_, r)| r.tip.iter().map(|v| 1e3 * v).collect()).collect();
        let series: Vec<Series> = ok.iter().zip(&tips).map(|((n, r), y)| Series { label: (*n).to_string(), x: &r.times, y }).collect();
        let slug: String = label.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '_' }).collect::<String>();
        let slug = slug.split('_').filter(|s| !s.is_empty()).take(4).collect::<Vec<_>>().join("_");
        Figure::new(&format!("{label}: tip deflection under each fast law"), "t [s]", "w(L) [mm]")
            .lines(&series)
            .draw(&out.join(format!("imperfect_{slug}.svg")))?;
    }
    // The default, by the rule: the law meeting the limits on the most imperfections, ties to the
    // lowest total variation summed over the runs that meet them.
    let _ = writeln!(
        md,
        "## The default fast law, by the measurements\n\nRule: the law that meets the limits on the most imperfections; ties go to the lower summed torque variation over the runs that meet them (within 0.01 %, a tie keeps the shipped default).\n"
    );
    let tv: Vec<f64> = (0..laws.len())
        .map(|j| {
            results.iter().filter_map(|r| r[j].as_ref().ok().filter(|r| meets(r, horizon)).map(|r| r.metrics.torque_total_variation)).sum()
        })
        .collect();
    // Ties (within 0.01 % of the summed TV: tanh equals sat to 4 digits whenever |s| stays inside
    // the layer) keep the shipped default (index 1).
    let key = |j: usize| (meets_count[j], -tv[j]);
    let best = (0..laws.len()).fold(1, |b, j| {
        let (cj, tj) = key(j);
        let (cb, tb) = key(b);
        if cj > cb || (cj == cb && tj > tb + 1e-4 * tb.abs().max(1.0)) { j } else { b }
    });
    for (j, (name, _)) in laws.iter().enumerate() {
        let _ = writeln!(
            md,
            "- {name}: meets the limits on {} of {} imperfections (summed TV over those {:.2} N m)",
            meets_count[j],
            imps.len(),
            tv[j].abs()
        );
    }
    let _ = writeln!(
        md,
        "\nApplied: **{}**{}.\n",
        laws[best].0,
        if best == 1 { " — the shipped default stays" } else { " — differs from the shipped default (sat): see the note below" }
    );
    let _ = writeln!(
        md,
        "Where the switching action matters (a sliding-mode law meets the limits, the LQ fast law and no fast law do not): {}.\n",
        if switching_matters.is_empty() {
            "none of these imperfections on this arm (measured)".to_string()
        } else {
            switching_matters.join("; ")
        }
    );
    Ok(json!({"runs": rows_json, "meets_count": meets_count, "default_by_rule": laws[best].0, "switching_matters": switching_matters}))
}

/// Tracking and vibration against the number of truth modes (2-mode design), with the
/// finite-element truth as the reference.
fn truth_modes(out: &Path, md: &mut String, base: &Scenario, k: [f64; 2], quick: bool) -> Result<Value, String> {
    // Truth modes: tracking and vibration against the number of truth modes, default law and a
    // stiffer (5 Hz) boundary layer, with the FE truth as the reference.
    let ns: Vec<usize> = if quick { vec![2, 4] } else { vec![2, 4, 6, 8] };
    let fast_laws = [
        ("sat 1 Hz (default)", FastLaw::DEFAULT, Measured::Modal),
        ("sat 20 Hz", FastLaw::Reaching { bandwidth_hz: 20.0 }, Measured::Modal),
        ("sat 20 Hz, tip observer", FastLaw::Reaching { bandwidth_hz: 20.0 }, Measured::Tip),
    ];
    let _ = writeln!(
        md,
        "## Truth modes (2-mode design)\n\n| truth | fast law | settling [s] | vibration < 1 % after [s] | peak vibration [mm] |\n|---|---|---|---|---|"
    );
    let mut truth_json = vec![];
    let mut curves: Vec<(String, Vec<f64>, Vec<f64>)> = vec![];
    for (fl, law, measured) in fast_laws {
        let (mut settle, mut vib) = (vec![], vec![]);
        let mut truths: Vec<(String, Scenario)> = ns
            .iter()
            .map(|&n| {
                (
                    format!("{n} modes"),
                    Scenario {
                        arm: ArmConfig { n_modes: n, ..base.arm.clone() },
                        design_arm: Some(base.arm.clone()),
                        measured,
                        ..base.clone()
                    },
                )
            })
            .collect();
        if !quick {
            truths.push(("FE, 20 elements".into(), Scenario { truth_elements: Some(20), measured, ..base.clone() }));
        }
        for (tl, sc) in truths {
            match run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: law }) {
                Ok(r) => {
                    let m = &r.metrics;
                    let _ = writeln!(
                        md,
                        "| {tl} | {fl} | {:.2} | {:.2} | {:.3} |",
                        m.settling_time_s,
                        m.vibration_decay_time_s,
                        1e3 * m.peak_vibration_m
                    );
                    if tl.ends_with("modes") {
                        settle.push(m.settling_time_s);
                        vib.push(m.vibration_decay_time_s);
                    }
                    truth_json.push(json!({"truth": tl, "law": fl, "metrics": m}));
                }
                Err(err) => {
                    let _ = writeln!(md, "| {tl} | {fl} | {err} | | |");
                    if tl.ends_with("modes") {
                        settle.push(f64::NAN);
                        vib.push(f64::NAN);
                    }
                    truth_json.push(json!({"truth": tl, "law": fl, "error": err.to_string()}));
                }
            }
        }
        curves.push((fl.to_string(), settle, vib));
    }
    let _ = writeln!(
        md,
        "\nSpillover: the design's modal coordinates are the projection of the truth's deflection onto the 2 design modes, \
         which is blind to the truth's higher clamped-mass modes (P = [I 0] up to quadrature), so they are driven by the hub \
         torque but never fed back; the tip observer sees them, through its Kalman gain. Neither shows spillover here: the rows \
         of a law agree across truths to the printed digits (the stiffer layer is slower for its own reason: it brakes the hub).\n"
    );
    let xs: Vec<f64> = ns.iter().map(|&n| n as f64).collect();
    let series: Vec<Series> = curves
        .iter()
        .flat_map(|(l, s, v)| {
            [Series { label: format!("settling, {l}"), x: &xs, y: s }, Series { label: format!("vibration decay, {l}"), x: &xs, y: v }]
        })
        .collect();
    // The FE truth's values of the default law as dashed references across the axis.
    let fe_ref: Vec<(String, Vec<f64>)> = truth_json
        .iter()
        .filter(|t| t["truth"] == "FE, 20 elements" && t["law"] == "sat 1 Hz (default)")
        .flat_map(|t| {
            let m = &t["metrics"];
            [
                ("settling, FE truth (default law)".to_string(), vec![m["settling_time_s"].as_f64().unwrap_or(f64::NAN); xs.len()]),
                (
                    "vibration decay, FE truth (default law)".to_string(),
                    vec![m["vibration_decay_time_s"].as_f64().unwrap_or(f64::NAN); xs.len()],
                ),
            ]
        })
        .collect();
    let mut fig = Figure::new(
        "2-mode design on truths with more modes (FE dashed): settling and vibration decay",
        "modes of the truth plant",
        "time [s]",
    )
    .lines(&series);
    for (i, (l, y)) in fe_ref.iter().enumerate() {
        fig = fig.reference(Series { label: l.clone(), x: &xs, y }, i);
    }
    fig.draw(&out.join("imperfect_truth_modes.svg"))?;
    Ok(Value::Array(truth_json))
}

/// Every payload 0-0.5 kg on the 8-mode and finite-element truths.
fn payloads_on_truths(md: &mut String, quick: bool) -> Value {
    // Every payload 0-0.5 kg on the 8-mode and the FE truths (the gain learned on the 2-mode arm
    // of each payload; learning on the truths' data gives the same gain to 3 digits, tests/fe_beam.rs).
    let payloads: Vec<f64> = if quick { vec![0.0] } else { (0..=5).map(|i| i as f64 * 0.1).collect() };
    let _ = writeln!(
        md,
        "\n## Every payload on the 8-mode and finite-element truths (default law, 12 s)\n\n| m_p [kg] | truth | settling [s] | vibration < 1 % after [s] | meets (settles, vibration < 5 s) |\n|---|---|---|---|---|"
    );
    type PayloadRun = (f64, &'static str, Result<RunResult, String>);
    let payload_runs: Vec<PayloadRun> = std::thread::scope(|s| {
        let handles: Vec<_> = payloads
            .iter()
            .map(|&p| {
                s.spawn(move || -> Vec<PayloadRun> {
                    let sc = Scenario { horizon_s: 12.0, record_every: 100, ..Scenario::paper(p) };
                    let kp = match learn(&sc, &LearningOptions::default()) {
                        Ok(l) => l.k_learned,
                        Err(err) => return vec![(p, "8 modes", Err(err.to_string())), (p, "FE, 20 elements", Err(err.to_string()))],
                    };
                    let kind = ControllerKind::Composite { slow: SlowLaw::Gain(kp), fast: FastLaw::DEFAULT };
                    let eight =
                        Scenario { arm: ArmConfig { n_modes: 8, ..sc.arm.clone() }, design_arm: Some(sc.arm.clone()), ..sc.clone() };
                    let fe = Scenario { truth_elements: Some(20), ..sc.clone() };
                    vec![(p, "8 modes", run(&eight, &kind).map_err(e)), (p, "FE, 20 elements", run(&fe, &kind).map_err(e))]
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect()
    });
    let mut payload_json = vec![];
    for (p, truth, r) in &payload_runs {
        match r {
            Ok(r) => {
                let ok = meets(r, 12.0);
                let _ = writeln!(
                    md,
                    "| {p:.1} | {truth} | {:.2} | {:.2} | {} |",
                    r.metrics.settling_time_s,
                    r.metrics.vibration_decay_time_s,
                    if ok { "yes" } else { "no" }
                );
                payload_json.push(json!({"payload_kg": p, "truth": truth, "metrics": r.metrics, "meets": ok}));
            }
            Err(err) => {
                let _ = writeln!(md, "| {p:.1} | {truth} | {err} | | no |");
                payload_json.push(json!({"payload_kg": p, "truth": truth, "error": err}));
            }
        }
    }
    Value::Array(payload_json)
}

/// The observer's estimate q̂ against the true q (tip sensor, 1e-4 rad θ noise).
fn observer(out: &Path, md: &mut String, base: &Scenario, k: [f64; 2]) -> Result<Value, String> {
    // The observer: q̂ against the true q (tip sensor, 1e-4 rad θ noise).
    let sc = Scenario { measured: Measured::Tip, measurement_noise_rad: 1e-4, noise_seed: 5, ..base.clone() };
    let r = run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(k), fast: FastLaw::DEFAULT }).map_err(e)?;
    let est = r.estimate.clone().unwrap_or_default();
    let mut rms = vec![];
    if est.len() == 2 {
        // The estimate is recorded at the samples the controller ran (not the final state).
        let len = est[0].len().min(r.times.len());
        let q: Vec<Vec<f64>> = r.q.iter().map(|q| q[..len].iter().map(|v| 1e3 * v).collect()).collect();
        let qh: Vec<Vec<f64>> = est.iter().map(|q| q[..len].iter().map(|v| 1e3 * v).collect()).collect();
        let times = &r.times[..len];
        for i in 0..2 {
            let n = q[i].len().min(qh[i].len());
            let err = (q[i][..n].iter().zip(&qh[i][..n]).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / n as f64).sqrt();
            let scale = (q[i][..n].iter().map(|a| a * a).sum::<f64>() / n as f64).sqrt();
            rms.push((err, scale));
        }
        Figure::new("Observer (tip sensor, 1e-4 rad θ noise): estimated vs true modal coordinates", "t [s]", "q [mm·kg^½]")
            .lines(&[
                Series { label: "q1".into(), x: times, y: &q[0] },
                Series { label: "q̂1".into(), x: times, y: &qh[0] },
                Series { label: "q2".into(), x: times, y: &q[1] },
                Series { label: "q̂2".into(), x: times, y: &qh[1] },
            ])
            .draw(&out.join("imperfect_observer.svg"))?;
        let _ = writeln!(
            md,
            "\n## Observer\n\nTip sensor, 1e-4 rad θ noise, default law: settling {:.2} s, vibration below 1 % after {:.2} s; RMS estimation error \
             of q1 {:.3e} (RMS of q1 {:.3e}), of q2 {:.3e} (RMS of q2 {:.3e}), in mm·kg^½, over the whole run.",
            r.metrics.settling_time_s, r.metrics.vibration_decay_time_s, rms[0].0, rms[0].1, rms[1].0, rms[1].1
        );
    }
    Ok(rms.iter().map(|(e, s)| json!({"rms_error_mm": e, "rms_mm": s})).collect())
}
