//! Scenario files and the `flexarm` command line (DESIGN.md §11): shipped scenarios, located
//! errors, `check` round trips, the trajectory header, exit codes, shards and merge.

use composite::spec::{ScenarioSpec, free_frequencies_hz, run_scenario};
use flexarm::scenario_file::{parse_scenario, to_toml};
use flexarm::sweep::{parse_sweep, run_point};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn flexarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flexarm")).args(args).output().expect("the flexarm binary runs")
}

fn shipped(name: &str) -> ScenarioSpec {
    let path = root().join("scenarios").join(name);
    parse_scenario(name, &std::fs::read_to_string(&path).unwrap()).unwrap_or_else(|e| panic!("{e}"))
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexarm-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const SHIPPED: [&str; 6] =
    ["paper_m0.toml", "paper_m0.1.toml", "paper_m0.2.toml", "grasp_release.toml", "heavy_payload.toml", "steel_ruler.toml"];

#[test]
fn every_shipped_scenario_runs_and_tracks() {
    for name in SHIPPED {
        let mut spec = shipped(name);
        // Quick: the full learning phase, a shorter control run where no schedule needs the
        // horizon (the schedules of grasp_release run as shipped), coarser records.
        if !spec.has_schedule() {
            spec.simulation.horizon_s = 12.0;
        }
        spec.simulation.record_every = 200;
        let r = run_scenario(&spec).unwrap_or_else(|e| panic!("{name}: {e}"));
        let m = r.metrics;
        // Every shipped arm tracks: measured settling 2.52-9.72 s, overshoot 3.19-4.18 % (at these
        // records); 10.5 s is 8 % above the slowest (heavy payload, 9.72 s), 4.6 % is 10 % above
        // the largest overshoot.
        if spec.has_schedule() {
            // Each step of the schedule settles before the next (measured 8.88-9.04 s after each
            // step of grasp_release, 3.96-4.18 % overshoot).
            assert_eq!(r.steps.len(), spec.setpoint.len(), "{name}");
            for st in &r.steps {
                assert!(st.settling_time_s.is_finite() && st.settling_time_s < 10.5 && st.overshoot_percent < 4.6, "{name}: {st:?}");
            }
        } else {
            assert!(m.settling_time_s.is_finite() && m.settling_time_s < 10.5, "{name}: settling {}", m.settling_time_s);
            assert!(m.overshoot_percent < 4.6, "{name}: overshoot {}", m.overshoot_percent);
        }
        // Learned gains: measured errors 3.4e-4 … 5.5e-3 on the default arm (the heavy payload the
        // largest), 3.24e-2 on the ruler (its first mode at 1 Hz lies closer to the exploration
        // band); bounds 1.5× those.
        let err = r.gain_error.unwrap();
        let bound = if name == "steel_ruler.toml" { 0.05 } else { 8.5e-3 };
        assert!(err < bound, "{name}: gain error {err}");
        let t = &r.trajectory;
        for series in [&t.theta, &t.theta_d, &t.tip, &t.torque, &t.torque_slow, &t.torque_fast, &t.sliding, &t.payload_kg] {
            assert_eq!(series.len(), t.times.len(), "{name}");
            assert!(series.iter().all(|v| v.is_finite()), "{name}: a non-finite recorded value");
        }
        // τ = τ^s + τ^f at every recorded sample (held input; no limits on the default plant).
        for k in 0..t.times.len() {
            assert!(
                (t.torque[k] - t.torque_slow[k] - t.torque_fast[k]).abs() <= 1e-12 * (1.0 + t.torque[k].abs()),
                "{name} at {k} of {}: {} vs {} + {}",
                t.times.len(),
                t.torque[k],
                t.torque_slow[k],
                t.torque_fast[k]
            );
        }
    }
}

#[test]
fn paper_scenarios_reproduce_table_1() {
    // The README's Table 1 (relative errors 3.394e-4, 8.842e-4, 1.651e-3): the scenario files
    // define the same runs as `cargo xtask figures`, so the same numbers, to the printed digits.
    // And the README's Table 1 and docs/figures/table1.md hold exactly the rows these runs give
    // (formatted as `cargo xtask figures` formats them): neither can drift from the code.
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let committed = std::fs::read_to_string(root().join("docs/figures/table1.md")).unwrap();
    for (name, p, expected) in
        [("paper_m0.toml", "0", 3.394e-4), ("paper_m0.1.toml", "0.1", 8.842e-4), ("paper_m0.2.toml", "0.2", 1.651e-3)]
    {
        let l = composite::spec::learn_scenario(&shipped(name)).unwrap();
        assert!((l.relative_error - expected).abs() < 5e-7, "{name}: {} vs {expected}", l.relative_error);
        assert_eq!(l.radp.rank, l.radp.required_rank);
        let (k, q) = (l.k_learned, l.k_lqr);
        let row = format!(
            "| {p} | [{:.4}, {:.4}] | [{:.4}, {:.4}] | {:.3e} | {} | {} | {:.1} |",
            k[0],
            k[1],
            q[0],
            q[1],
            l.relative_error,
            l.radp.iterates.iterations(),
            l.radp.rank,
            l.radp.condition
        );
        assert!(
            committed.contains(&row),
            "docs/figures/table1.md lacks `{row}`: regenerate with `cargo xtask figures --studies --out docs/figures --no-data`"
        );
        assert!(readme.contains(&row), "README.md's Table 1 lacks `{row}`");
    }
}

#[test]
fn check_round_trips_every_shipped_scenario() {
    for name in SHIPPED.into_iter().chain(["multi_step.toml", "payload_ramp.toml", "grasp_release_noisy.toml"]) {
        let spec = shipped(name);
        let text = to_toml(&spec).unwrap();
        let again = parse_scenario("resolved.toml", &text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert_eq!(again, spec, "{name}");
    }
    // And through the binary: check's output, read back, prints the same text.
    let dir = temp_dir("check");
    let out = flexarm(&["check", root().join("scenarios/steel_ruler.toml").to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let first = dir.join("resolved.toml");
    std::fs::write(&first, &out.stdout).unwrap();
    let out2 = flexarm(&["check", first.to_str().unwrap()]);
    assert_eq!(out2.stdout, out.stdout);
    assert_eq!(parse_scenario("x", &String::from_utf8(out.stdout).unwrap()).unwrap(), shipped("steel_ruler.toml"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_empty_scenario_is_the_default_arm() {
    let spec = parse_scenario("empty.toml", "").unwrap();
    assert_eq!(spec, ScenarioSpec::default());
    assert_eq!(spec.arm, flex_model::ArmConfig::default_arm(0.0));
}

/// (file text, the exact `FILE:LINE:COLUMN: key.path:` prefix of the message).
const BAD: &[(&str, &str)] = &[
    ("[arm]\nlength_m = -1.0\n", "bad.toml:2:12: arm.length_m: found -1, expected"),
    ("[arm]\nlenght_m = 1.0\n", "bad.toml:2:1: arm.lenght_m: found unknown key `lenght_m`"),
    ("[arm]\nlength_m = \"long\"\n", "bad.toml:2:12: arm.length_m: found string \"long\", expected f64"),
    ("[arm]\nn_modes = 0\n", "bad.toml:2:11: arm.n_modes: found 0, expected"),
    ("[arm]\nn_modes = 2.5\n", "bad.toml:2:11: arm.n_modes: found floating point `2.5`"),
    ("[arm]\nnonlinearity = \"cubic\"\n", "bad.toml:2:16: arm.nonlinearity: found `cubic`, expected one of"),
    ("[arm]\ndensity_kg_per_m = nan\n", "bad.toml:2:20: arm.density_kg_per_m: found nan, expected"),
    ("[arm]\npayload_kg = -0.1\n", "bad.toml:2:14: arm.payload_kg: found -0.1, expected"),
    (
        "[[setpoint]]\ntime_s = 0.0\ntheta_rad = 1.0\n\n[[setpoint]]\ntime_s = 0.0\ntheta_rad = 2.0\n",
        "bad.toml:6:10: setpoint[1].time_s: found 0, expected a time after",
    ),
    ("[[setpoint]]\ntime_s = 30.0\ntheta_rad = 1.0\n", "bad.toml:2:10: setpoint[0].time_s: found 30, expected a time inside the horizon"),
    ("[[setpoint]]\ntheta_rad = 1.0\n", "bad.toml:1:1: setpoint[0]: found no `time_s`"),
    ("[[setpoint]]\ntime_s = 0.0\ntheta_rad = inf\n", "bad.toml:3:13: setpoint[0].theta_rad: found inf, expected a finite angle"),
    ("[[payload]]\ntime_s = 25.0\npayload_kg = 0.2\n", "bad.toml:2:10: payload[0].time_s: found 25, expected a time inside the horizon"),
    (
        "[[payload]]\ntime_s = 5.0\npayload_kg = 0.2\n[[payload]]\ntime_s = 4.0\npayload_kg = 0.0\n",
        "bad.toml:5:10: payload[1].time_s: found 4, expected a time after",
    ),
    ("[[payload]]\ntime_s = 5.0\npayload_kg = -1\n", "bad.toml:3:14: payload[0].payload_kg: found -1, expected"),
    ("foo = 1\n", "bad.toml:1:1: foo: found unknown key `foo`"),
    ("[controller]\nkind = \"magic\"\n", "bad.toml:2:8: controller.kind: found `magic`, expected one of"),
    ("[controller]\nr = 0.0\n", "bad.toml:2:5: controller.r: found 0, expected a finite value > 0"),
    ("[controller]\nq = [1.0]\n", "bad.toml:2:5: controller.q: found"),
    ("[controller.fast]\nbandwidth = 2\n", "bad.toml:2:1: controller.fast.bandwidth: found unknown key `bandwidth`"),
    ("[controller.fast]\nswitching = \"smooth\"\n", "bad.toml:2:13: controller.fast.switching: found `smooth`, expected one of"),
    ("[simulation]\nsample_time_s = 0.0\n", "bad.toml:2:17: simulation.sample_time_s: found 0, expected a finite value > 0"),
    ("[simulation]\nintegrator = \"euler\"\n", "bad.toml:2:14: simulation.integrator: found `euler`, expected `rk4` or `dopri5`"),
    ("[simulation]\nrecord_every = 0\n", "bad.toml:2:16: simulation.record_every: found 0, expected an integer >= 1"),
    ("[learning]\nk0 = [3.0, -5.0]\n", "bad.toml:2:12: learning.k0[1]: found -5, expected a finite gain > 0"),
    ("[learning]\ninterval_s = 5.0\n", "bad.toml:1:1: learning.duration_s: found 10, expected at least 5 intervals"),
    ("[learning.exploration]\nterms = 0\n", "bad.toml:2:9: learning.exploration.terms: found 0, expected an integer in 1..=1000"),
    ("[relearning]\nenabled = \"yes\"\n", "bad.toml:2:11: relearning.enabled: found string \"yes\", expected a boolean"),
    ("[relearning]\nwindow_s = 0.1\n", "bad.toml:2:12: relearning.window_s: found 0.1, expected at least 5 intervals"),
    (
        "[controller]\nkind = \"fuzzy\"\n[relearning]\nenabled = true\n",
        "bad.toml:4:11: relearning.enabled: found true, expected false for kind = \"fuzzy\"",
    ),
    ("[sensors]\ntheta_noise_rad = -1e-4\n", "bad.toml:2:19: sensors.theta_noise_rad: found -0.0001, expected"),
    (
        "[sensors]\nmeasured = \"tip\"\ntip_noise_m = -1e-3\n",
        "bad.toml:3:15: sensors.tip_noise_m: found -0.001, expected a finite value >= 0",
    ),
    (
        "[truth]\nmodel = \"finite-element\"\nn_modes = 6\n",
        "bad.toml:3:11: truth.n_modes: found 6, expected no `n_modes` key with the finite-element truth",
    ),
    ("[truth]\nn_modes = 40\n", "bad.toml:2:11: truth.n_modes: found 40, expected an integer in 1..=20"),
    ("[[links]]\nlength_m = -0.5\n", "bad.toml:2:12: links[0].length_m: found -0.5, expected a finite value > 0"),
    ("[actuator]\ntorque_limit_n_m = -1\n", "bad.toml:2:20: actuator.torque_limit_n_m: found -1, expected a finite limit > 0"),
    (
        "[disturbance]\ntorque = { kind = \"wobble\" }\n",
        "bad.toml:2:19: disturbance.torque.kind: found `wobble`, expected one of `step`, `sine`, `noise`",
    ),
    ("[disturbance]\ntorque = { kind = \"step\", amplitude_n_m = 0.1 }\n", "bad.toml:2:10: disturbance.torque: found no `time_s`"),
    ("[disturbance]\ncoulomb_n_m = -0.1\n", "bad.toml:2:15: disturbance.coulomb_n_m: found -0.1, expected a finite value >= 0"),
    ("[arm\nx = 1\n", "bad.toml:1:5: toml: found a syntax error"),
    ("[controller]\nq = [1.0, 2.0, 3.0]\n", "bad.toml:2:5: controller.q: found an array of 3, expected an array of 2 numbers"),
    ("[learning]\nk0 = [3.0, 5.0, 7.0]\n", "bad.toml:2:6: learning.k0: found an array of 3"),
    ("[simulation]\nhorizon_s = 1.00005\n", "bad.toml:2:13: simulation.horizon_s: found 1.00005, expected a whole number of sample times"),
    (
        "[[payload]]\ntime_s = 5.00005\npayload_kg = 0.1\n",
        "bad.toml:2:10: payload[0].time_s: found 5.00005, expected a whole number of sample times",
    ),
    ("[learning]\nduration_s = 1e12\n", "bad.toml:2:14: learning.duration_s: found 1000000000000, expected at most 1e9 sample times"),
];

#[test]
fn bad_scenarios_name_their_line_column_and_key() {
    assert!(BAD.len() >= 20);
    for (text, expected) in BAD {
        // parse_any: the file kind (one link or [[links]]) is chosen by the file, as `flexarm` does.
        let err = flexarm::scenario_file::parse_any("bad.toml", text).expect_err(text).to_string();
        assert!(err.starts_with(expected), "for\n{text}\n  got: {err}\n want: {expected}…");
        assert!(err.contains("expected"), "{err}");
    }
}

#[test]
fn exit_codes_follow_the_design() {
    let dir = temp_dir("exit");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[arm]\nlength_m = -1.0\n").unwrap();
    let out = flexarm(&["run", bad.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(msg.starts_with(&format!("{}:2:12: arm.length_m: found -1, expected", bad.display())), "{msg}");
    // No exploration: the data cannot satisfy the rank condition, a run-time error (exit 1).
    let silent = dir.join("silent.toml");
    std::fs::write(&silent, "[learning.exploration]\namplitude_n_m = 0.0\n").unwrap();
    let out = flexarm(&["learn", silent.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("rank"), "{}", String::from_utf8_lossy(&out.stderr));
    for args in [
        vec!["frobnicate"],
        vec!["run"],
        vec!["run", "a.toml", "b.toml"],
        vec!["sweep", "x.toml", "--shard", "4/3"],
        vec!["check", "--jobs", "2", "x.toml"],
    ] {
        assert_eq!(flexarm(&args).status.code(), Some(2), "{args:?}");
    }
    assert_eq!(flexarm(&["check", dir.join("missing.toml").to_str().unwrap()]).status.code(), Some(2));
    for cmd in ["run", "learn", "modes", "sweep", "merge", "check"] {
        let out = flexarm(&[cmd, "--help"]);
        assert!(out.status.success());
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(help.contains(&format!("flexarm {cmd}")) && help.contains("reads"), "{cmd}: {help}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn quick_file(dir: &Path) -> PathBuf {
    let f = dir.join("quick.toml");
    std::fs::write(&f, "name = \"quick\"\n[simulation]\nhorizon_s = 3.0\nrecord_every = 500\n[learning]\nduration_s = 4.0\n").unwrap();
    f
}

#[test]
fn run_writes_the_files_of_the_design_and_refuses_to_overwrite() {
    let dir = temp_dir("run");
    let file = quick_file(&dir);
    let out_dir = dir.join("out");
    let out = flexarm(&["run", file.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["summary.json", "trajectory.csv", "theta.svg", "tip.svg", "torque.svg", "gain.svg"] {
        assert!(out_dir.join(f).exists(), "{f}");
    }
    let mut rdr = csv::Reader::from_path(out_dir.join("trajectory.csv")).unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header.join(","), "t_s,theta_rad,theta_d_rad,q1,q2,tip_m,tau_n_m,tau_s_n_m,tau_f_n_m,s,payload_kg,k1,k2");
    let rows: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
    // 3 s at 1e-4 s, every 500th sample: 60 records and the last one.
    assert_eq!(rows.len(), 61);
    assert!(rows.iter().all(|r| r.len() == header.len() && r.iter().all(|c| c.parse::<f64>().is_ok_and(f64::is_finite))));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap();
    for key in ["scenario", "metrics", "k_learned", "k_lqr", "gain_error", "learning", "relearn_events"] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["scenario"]["name"], "quick");
    assert_eq!(summary["learning"]["rank"], summary["learning"]["required_rank"]);
    // Again without --force: refused, exit 2, the files untouched.
    let before = std::fs::read(out_dir.join("trajectory.csv")).unwrap();
    let again = flexarm(&["run", file.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    assert_eq!(std::fs::read(out_dir.join("trajectory.csv")).unwrap(), before);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn merged_shards_equal_the_unsharded_sweep_byte_for_byte() {
    let dir = temp_dir("shards");
    quick_file(&dir);
    let sweep = dir.join("sweep.toml");
    std::fs::write(
        &sweep,
        "base = \"quick.toml\"\n[monte_carlo]\nsamples = 7\nseed = 11\n\"arm.payload_kg\" = { uniform = [0.0, 0.3] }\n\"sensors.theta_noise_rad\" = { choice = [0.0, 1e-5] }\n",
    )
    .unwrap();
    let s = sweep.to_str().unwrap();
    let full = dir.join("full");
    let out = flexarm(&["sweep", s, "--out", full.to_str().unwrap(), "--jobs", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut shards = vec![];
    for i in 1..=3 {
        let d = dir.join(format!("shard{i}"));
        let out = flexarm(&["sweep", s, "--out", d.to_str().unwrap(), "--shard", &format!("{i}/3"), "--jobs", "1"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        shards.push(d.to_str().unwrap().to_string());
    }
    let merged = dir.join("merged");
    // An incomplete merge is refused.
    let partial = flexarm(&["merge", &shards[0], &shards[1], "--out", merged.to_str().unwrap()]);
    assert_eq!(partial.status.code(), Some(1));
    let mut args: Vec<&str> = vec!["merge"];
    args.extend(shards.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap()]);
    let out = flexarm(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["sweep.csv", "sweep_summary.json"] {
        assert_eq!(std::fs::read(merged.join(f)).unwrap(), std::fs::read(full.join(f)).unwrap(), "{f}");
    }
    let mut rdr = csv::Reader::from_path(full.join("sweep.csv")).unwrap();
    let width = rdr.headers().unwrap().len();
    let rows: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 7);
    assert!(rows.iter().all(|r| r.len() == width && r.get(width - 1) == Some("")), "a point failed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shipped_sweeps_parse_and_their_first_points_run() {
    let dir = root().join("scenarios");
    let load = |rel: &str| {
        let p = dir.join(rel);
        flexarm::scenario_file::parse_any(rel, &std::fs::read_to_string(p).unwrap())
    };
    for name in ["grid_sweep.toml", "monte_carlo.toml"] {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let sw = parse_sweep(name, &text, &load).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(sw.len(), if name == "grid_sweep.toml" { 20 } else { 1000 });
        // Seeds from the sweep seed and the index only: a second parse of the file gives the
        // same point 3, and different points get different seeds.
        let again = parse_sweep(name, &text, &load).unwrap();
        assert_eq!(sw.point(3).values, again.point(3).values);
        assert_eq!(sw.point(3).seed, flexarm::sweep::point_seed(sw.seed, 3));
        assert_ne!(sw.point(3).seed, sw.point(4).seed);
        let mut p = sw.point(1);
        if let Ok(flexarm::scenario_file::AnyScenario::One(s)) = p.scenario.as_mut() {
            s.simulation.horizon_s = 2.0;
            s.simulation.record_every = 1000;
        }
        let row = run_point(&p);
        assert_eq!(row.last().map(String::as_str), Some(""), "{name}: {row:?}");
    }
    // A grid value that makes no valid scenario is located in the sweep file.
    let bad = "base = \"paper_m0.toml\"\n[grid]\n\"arm.payload_kg\" = [0.0, -0.5]\n";
    let err = parse_sweep("bad_sweep.toml", bad, &load).unwrap_err().to_string();
    assert!(err.starts_with("bad_sweep.toml:3:26: grid.\"arm.payload_kg\"[1]: "), "{err}");
    let unknown = "base = \"paper_m0.toml\"\n[grid]\n\"arm.colour\" = [1.0]\n";
    assert!(parse_sweep("u.toml", unknown, &load).unwrap_err().to_string().contains("colour"));
    // Monte Carlo keys are checked at parse time too: an unknown key, and a uniform draw for an
    // integer key, are located errors.
    for (text, want) in [
        (
            "base = \"paper_m0.toml\"\n[monte_carlo]\nsamples = 3\n\"arm.colour\" = { uniform = [1, 4] }\n",
            "mc.toml:4:16: monte_carlo.\"arm.colour\": ",
        ),
        (
            "base = \"paper_m0.toml\"\n[monte_carlo]\nsamples = 3\n\"arm.n_modes\" = { uniform = [1, 4] }\n",
            "mc.toml:4:17: monte_carlo.\"arm.n_modes\": ",
        ),
    ] {
        let err = parse_sweep("mc.toml", text, &load).unwrap_err().to_string();
        assert!(err.starts_with(want), "{err}");
    }
    // Grid values valid only together are accepted; combinations that are invalid are refused.
    let together =
        "[scenario]\n[grid]\n\"learning.interval_s\" = [0.2]\n\"simulation.sample_time_s\" = [0.02]\n\"simulation.horizon_s\" = [2.0]\n";
    assert!(parse_sweep("g.toml", together, &load).is_ok(), "{:?}", parse_sweep("g.toml", together, &load).err());
    // 0.02 s against a given learning interval of 0.05 s: not a whole number of samples (an
    // omitted interval is derived on the grid, 0.06 s).
    let clash = "[scenario]\n[scenario.learning]\ninterval_s = 0.05\n[grid]\n\"simulation.sample_time_s\" = [0.02]\n";
    assert!(parse_sweep("g.toml", clash, &load).unwrap_err().to_string().contains("learning.interval_s"));
}

#[test]
fn free_frequencies_approach_the_exact_euler_bernoulli_values_from_above() {
    // DESIGN.md §13: the default arm at 0 kg has exact free-hub frequencies 3.401792 and
    // 20.49294 Hz. Assumed modes are a Rayleigh-Ritz discretisation: each frequency lies above
    // the exact one and falls with N. Measured: N = 2 gives 3.4017924 and 20.492939 Hz (the
    // clamped-mass modes of a 2.06 kg m² hub are nearly the free ones); 1e-6 relative is the
    // references' printed precision.
    let mut last = [f64::INFINITY; 2];
    for n in [2, 4, 8] {
        let model =
            flex_model::ArmModel::new(&flex_model::ArmParams::new(flex_model::ArmConfig { n_modes: n, ..Default::default() }).unwrap())
                .unwrap();
        let f = free_frequencies_hz(&model).unwrap();
        for (i, exact) in [3.401792, 20.49294].into_iter().enumerate() {
            assert!((f[i] - exact).abs() / exact < 1e-6, "N = {n}, mode {i}: {} vs {exact}", f[i]);
            assert!(f[i] <= last[i] * (1.0 + 1e-12), "N = {n}: mode {i} rose");
            last[i] = f[i];
        }
    }
    let out = flexarm(&["modes", root().join("scenarios/paper_m0.toml").to_str().unwrap()]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["frequencies_hz", "lambda", "phi_tip", "dphi_tip", "int_rho_phi", "int_rho_x_phi"] {
        assert_eq!(v["links"][0][key].as_array().map(Vec::len), Some(2), "{key}");
    }
    assert!((v["free_frequencies_hz"][0].as_f64().unwrap() - 3.401792).abs() < 1e-5);
    // The default arm's heavy hub makes two modes converged: changes under 1 %, no warning.
    let change = v["free_frequencies_change"].as_array().unwrap();
    assert_eq!(change.len(), 2);
    assert!(change.iter().all(|d| d.as_f64().unwrap().abs() < 0.01), "{change:?}");
    assert!(v["warnings"].as_array().unwrap().is_empty());
    // A light hub: the second free frequency moves by 6.5 % with two more modes, warned on stderr.
    let dir = temp_dir("modes_light");
    let file = dir.join("light.toml");
    std::fs::write(
        &file,
        "[arm]\nlength_m = 0.96\ndensity_kg_per_m = 0.10125\nflexural_rigidity_n_m2 = 0.485156\nhub_inertia_kg_m2 = 3e-4\n",
    )
    .unwrap();
    let out = flexarm(&["modes", file.to_str().unwrap()]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("warning: ") && err.contains("free frequency 2") && err.contains("raise arm.n_modes"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["warnings"].as_array().unwrap().len(), 1);
    let d = v["free_frequencies_change"][1].as_f64().unwrap();
    crate::common::assert_docs_say(&format!("the second free frequency changes by {:.1} % with two more modes (warned)", 100.0 * d));
}

#[test]
fn a_two_mode_design_runs_on_an_eight_mode_truth() {
    // The controller designed on [arm] (2 modes) measures the projection of the 8-mode truth's
    // deflection; measured: the same settling (8.86 s) and learned gain (3.394e-4) as on the
    // 2-mode plant, vibration below 1 % after 1.96 s. With a grasp at 6 s and re-learning.
    let spec = parse_scenario(
        "truth.toml",
        "[truth]\nn_modes = 8\n[simulation]\nhorizon_s = 12.0\nrecord_every = 200\n[[payload]]\ntime_s = 6.0\npayload_kg = 0.2\n",
    )
    .unwrap();
    let r = run_scenario(&spec).unwrap();
    assert_eq!(r.trajectory.q.len(), 8);
    assert!(r.gain_error.unwrap() < 1e-3, "{:?}", r.gain_error);
    let m = r.metrics;
    assert!(m.settling_time_s < 10.0 && m.overshoot_percent < 6.0, "{m:?}");
    assert!(r.trajectory.tip.iter().all(|v| v.abs() < 0.05), "the tip stays within 5 cm");
}

#[test]
fn imperfect_plants_limit_the_torque_and_refuse_a_broken_learning_phase() {
    // A 0.5 N m torque limit: the applied torque never exceeds it (measured peak 0.500 N m),
    // the commanded parts may; the arm still settles (measured 9.10 s).
    let spec =
        parse_scenario("limit.toml", "[actuator]\ntorque_limit_n_m = 0.5\n[simulation]\nhorizon_s = 12.0\nrecord_every = 200\n").unwrap();
    let r = run_scenario(&spec).unwrap();
    assert!(r.metrics.peak_torque_n_m <= 0.5 + 1e-15, "{}", r.metrics.peak_torque_n_m);
    assert!(r.trajectory.torque_slow.iter().zip(&r.trajectory.torque_fast).any(|(s, f)| (s + f).abs() > 0.5), "the limit was active");
    assert!(r.metrics.settling_time_s < 10.0);
    // 0.05 N m of Coulomb friction at the hub is not in ẋ = Ax + Bu: the RADP iterates lose
    // definiteness (measured at k = 6, λ_min(P_6) = −0.20) and the learning phase is refused
    // instead of handing an indefinite "optimal" gain (it was K = [−0.40, 0.09]) to the run.
    let spec = parse_scenario("friction.toml", "[disturbance]\ncoulomb_n_m = 0.05\n").unwrap();
    let refused = run_scenario(&spec).err().map(|e| e.to_string()).unwrap_or_default();
    // Every learning setting is the arm's own, so the advice points at the plant.
    assert!(refused.contains("; to change: the settings are the arm's own; the misfit is in the plant"), "{refused}");
    match run_scenario(&spec).map_err(|e| e.cause().clone()) {
        Err(composite::CompositeError::Adp(adp::AdpError::PolicyIteration { iteration, min_eigenvalue, .. })) => {
            assert!(iteration >= 1 && min_eigenvalue < 0.0, "{iteration} {min_eigenvalue}");
        }
        other => panic!("expected a policy-iteration error, got {:?}", other.map(|r| r.k_learned)),
    }
    // Viscous friction is linear: RADP learns the LQR gain of the arm *with* it, 8 % from the
    // frictionless LQR gain K_2 (measured 1.9505 against 2.1406), and the iterates stay monotone.
    let spec = parse_scenario("viscous.toml", "[disturbance]\nviscous_n_m_s = 0.2\n").unwrap();
    let l = composite::spec::learn_scenario(&spec).unwrap();
    assert!(l.k_learned[1] < l.k_lqr[1] * 0.95 && l.k_learned[1] > l.k_lqr[1] * 0.85, "{:?}", l.k_learned);
    // A second method: the CARE of the slow subsystem with the friction, A^s = [0 1; 0 −b/J_t],
    // B^s = [0; 1/J_t]. The learned gain matches it as closely as the frictionless one matches
    // its own LQR gain (3.4e-4, Table 1); 2e-3 allows the friction's coupling to the modes.
    let jt = flex_model::ArmParams::default_arm(0.0).unwrap().total_inertia_kg_m2();
    let a = adp::mat_from_row_major(&[0.0, 1.0, 0.0, -0.2 / jt], 2, 2);
    let b = adp::mat_from_row_major(&[0.0, 1.0 / jt], 2, 1);
    let q = adp::mat_from_row_major(&[1.0, 0.0, 0.0, 0.1], 2, 2);
    let r = adp::mat_from_row_major(&[1.0], 1, 1);
    let k = adp::care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap().K;
    let exact = [k[(0, 0)], k[(0, 1)]];
    let err = composite::relative_gain_error(l.k_learned, exact).unwrap();
    assert!(err < 2e-3, "learned {:?} vs the CARE with friction {exact:?}: {err}", l.k_learned);
}

#[test]
fn two_link_scenarios_through_the_binary() {
    let dir = temp_dir("two-link");
    let file = root().join("scenarios/two_link_dls.toml");
    // modes: two links, DLS's link-2 clamped frequencies (printed 2.18 and 15.91 Hz), link 1
    // with its tip body, and the four free frequencies of the whole arm (at θ = 0).
    let out = flexarm(&["modes", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let links = v["links"].as_array().unwrap();
    assert_eq!(links.len(), 2);
    let f2: Vec<f64> = links[1]["frequencies_hz"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!((f2[0] - 2.18).abs() < 0.005 && (f2[1] - 15.91).abs() < 0.005, "{f2:?}");
    assert!((links[0]["tip_body_kg"].as_f64().unwrap() - 1.2).abs() < 1e-12);
    assert_eq!(v["free_frequencies_hz"].as_array().unwrap().len(), 4);
    // check round-trips; run writes the n-link header.
    let checked = flexarm(&["check", file.to_str().unwrap()]);
    assert!(checked.status.success());
    let again = dir.join("checked.toml");
    std::fs::write(&again, &checked.stdout).unwrap();
    let twice = flexarm(&["check", again.to_str().unwrap()]);
    assert_eq!(twice.stdout, checked.stdout);
    let short = dir.join("short.toml");
    let text = std::fs::read_to_string(&file).unwrap().replace("horizon_s = 10.0", "horizon_s = 1.0");
    std::fs::write(&short, text).unwrap();
    let run_dir = dir.join("run");
    let r = flexarm(&["run", short.to_str().unwrap(), "--out", run_dir.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let csv = std::fs::read_to_string(run_dir.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("t_s,theta1_rad,theta2_rad,theta1_d_rad,theta2_d_rad,q1_1,q1_2,q2_1,q2_2,tip1_m,tip2_m"), "{header}");
    let width = header.split(',').count();
    assert!(csv.lines().all(|l| l.split(',').count() == width));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(run_dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["k_learned"].as_array().unwrap().len(), 2);
    assert!(summary["gain_error"].as_f64().unwrap() < 0.02);
    // learn prints the 2 × 4 gain and 18 as the required rank.
    let l = flexarm(&["learn", short.to_str().unwrap()]);
    let lv: serde_json::Value = serde_json::from_slice(&l.stdout).unwrap();
    assert_eq!(lv["required_rank"], 18);
}

#[test]
fn bad_two_link_files_are_located_errors() {
    let dir = temp_dir("two-link-bad");
    let cases: [(&str, &str, &str); 8] = [
        ("links = []\n", "links", "between 1 and 6 links"),
        ("[[links]]\n[[links]]\nn_modes = 0\n", "links[1].n_modes", "1..=20 modes on a flexible link"),
        ("[[links]]\nrigid = true\nn_modes = 2\n", "links[0].n_modes", "rigid = true"),
        ("[[links]]\nlength_m = -0.5\n", "links[0].length_m", "> 0"),
        ("[[links]]\n[[links]]\n[[setpoint]]\ntime_s = 0.0\ntheta_rad = [0.1]\n", "setpoint[0].theta_rad", "one angle per link (2)"),
        ("[[links]]\n[tip]\npayload_kg = -1.0\n", "tip.payload_kg", ">= 0"),
        ("[[links]]\n[controller]\nq = [1.0, 2.0, 3.0]\n", "controller.q", "2 numbers"),
        ("[[links]]\n[arm]\nlength_m = 1.0\n", "arm", "n-link scenario"),
    ];
    for (i, (text, path, expected)) in cases.iter().enumerate() {
        let f = dir.join(format!("bad{i}.toml"));
        std::fs::write(&f, text).unwrap();
        let out = flexarm(&["check", f.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(&format!(": {path}: ")) && err.contains(expected), "{text}: {err}");
        // FILE:LINE:COLUMN
        assert!(err.starts_with(&format!("{}:", f.display())), "{err}");
    }
}

#[test]
fn the_run_line_times_each_step_from_its_own_start() {
    // Two steps (0 → 0.5 rad at 0 s, → 0.2 rad at 12 s): the line shows each step's settling,
    // not the whole run's from t = 0 (issue 29: "settling 11.91 s" for a step that took 1.3 s).
    let spec = parse_scenario(
        "two_steps.toml",
        "[controller]\nkind = \"lqr-composite\"\n[simulation]\nhorizon_s = 24.0\nsample_time_s = 1e-3\nrecord_every = 10\n\
         [[setpoint]]\ntime_s = 0.0\ntheta_rad = 0.5\n[[setpoint]]\ntime_s = 12.0\ntheta_rad = 0.2\n",
    )
    .unwrap();
    let r = run_scenario(&spec).unwrap();
    assert_eq!(r.steps.len(), 2);
    let line = flexarm::report::run_line("two steps", &r, "out/x");
    let s = &r.steps;
    let want = format!(
        "settling {:.2} / {:.2} s, overshoot {:.2} / {:.2} %, vibration < 1 % after {:.2} / {:.2} s (steps at 0.00 / 12.00 s)",
        s[0].settling_time_s,
        s[1].settling_time_s,
        s[0].overshoot_percent,
        s[1].overshoot_percent,
        s[0].vibration_decay_time_s,
        s[1].vibration_decay_time_s
    );
    assert!(line.starts_with("two steps: ") && line.contains(&want), "{line}\n{want}");
    assert!(s[1].settling_time_s < 12.0, "{:?}", s[1]);
    assert!(line.ends_with("; written under out/x"), "{line}");
    // One step: its own numbers, no step list.
    let one = parse_scenario("one.toml", "[controller]\nkind = \"lqr-composite\"\n[simulation]\nhorizon_s = 12.0\nsample_time_s = 1e-3\n")
        .unwrap();
    let r = run_scenario(&one).unwrap();
    let line = flexarm::report::run_line("one", &r, "o");
    assert!(line.contains(&format!("settling {:.2} s,", r.steps[0].settling_time_s)) && !line.contains("steps at"), "{line}");
}

#[test]
fn an_arm_by_material_and_section_reads_back_and_shows_its_beam() {
    let dir = temp_dir("section");
    let file = dir.join("strip.toml");
    // A 25 × 1.5 mm aluminium strip: ρA = 2700·0.025·0.0015 = 0.10125 kg/m, EI = 69e9·0.025·0.0015³/12.
    let text = "[arm]\nlength_m = 0.96\nyoungs_modulus_pa = 69e9\nmaterial_density_kg_m3 = 2700.0\nwidth_m = 0.025\nthickness_m = 0.0015\nhub_inertia_kg_m2 = 0.02\n";
    std::fs::write(&file, text).unwrap();
    let spec = parse_scenario("strip.toml", text).unwrap();
    assert!((spec.arm.density_kg_per_m - 0.10125).abs() < 1e-15);
    assert!((spec.arm.flexural_rigidity_n_m2 - 69e9 * 0.025 * 0.0015f64.powi(3) / 12.0).abs() < 1e-15);
    let out = flexarm(&["check", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let shown = String::from_utf8(out.stdout.clone()).unwrap();
    assert!(shown.contains("youngs_modulus_pa = 69000000000.0") && shown.contains("thickness_m = 0.0015"), "{shown}");
    assert!(shown.contains("# from the material and section: density_kg_per_m = 0.10125"), "{shown}");
    // Read back: the same scenario, and the same text.
    assert_eq!(parse_scenario("again.toml", &shown).unwrap(), spec);
    let again = dir.join("again.toml");
    std::fs::write(&again, &shown).unwrap();
    assert_eq!(flexarm(&["check", again.to_str().unwrap()]).stdout, out.stdout);
    // Both forms, or half a section: exit 2, located at the table, naming the keys.
    let both = dir.join("both.toml");
    std::fs::write(&both, format!("{text}density_kg_per_m = 0.1\n")).unwrap();
    let out = flexarm(&["check", both.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("both.toml:") && err.contains("given twice") && err.contains("density_kg_per_m"), "{err}");
    let half = dir.join("half.toml");
    std::fs::write(&half, "[arm]\nwidth_m = 0.02\n").unwrap();
    let out = flexarm(&["check", half.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("add youngs_modulus_pa, material_density_kg_m3, thickness_m"));
    // A bad value of the section is named by its key.
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, text.replace("width_m = 0.025", "width_m = -0.025")).unwrap();
    let out = flexarm(&["check", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("arm.width_m: found -0.025"), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unstable_closed_loop_exits_1_after_writing_its_outputs_unless_asked_to_keep_going() {
    // The super-twisting law of DESIGN.md §6 with k2 = 5e-3 on the default arm drifts away
    // (measured: |θ − θ_d| grows from 2.4 to 3.0 rad over the last 10 s, 296 % overshoot).
    let dir = temp_dir("unstable");
    let text = "[controller]\nkind = \"lqr-composite\"\n[controller.fast]\nlaw = \"super-twisting\"\nk2 = 5e-3\n[simulation]\nrecord_every = 200\n";
    for (keep, code) in [("false", 1), ("true", 0)] {
        let file = dir.join(format!("st_{keep}.toml"));
        std::fs::write(&file, format!("{text}keep_going = {keep}\n")).unwrap();
        let out = dir.join(format!("out_{keep}"));
        let o = flexarm(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{stderr}");
        assert!(stderr.contains("the closed loop is unstable"), "{stderr}");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert!(s["closed_loop_failure"].as_str().unwrap().starts_with("the closed loop is unstable"));
    }
}

#[test]
fn a_refused_learning_phase_names_the_keys_to_change_and_the_arms_values() {
    // The light strip (scenarios/light_strip.toml) at 0.02 kg with the default arm's learning
    // settings written out: refused, and the advice names each given key with the value derived
    // from the arm (which learns it to 0.05 %, the README table).
    let text = std::fs::read_to_string(root().join("scenarios/light_strip.toml")).unwrap()
        + "[learning]\nk0 = [3.0, 5.0]\nduration_s = 10.0\n[learning.exploration]\nfreq_min_rad_s = 0.2\nfreq_max_rad_s = 2.2\n";
    let spec = parse_scenario("old.toml", &text).unwrap();
    let e = composite::spec::learn_scenario(&spec).unwrap_err().to_string();
    // The values by hand from the README's rules: J = 0.01 + 0.135·0.96³/3 = 0.04981 kg m²,
    // ω_s = 4.4805 rad/s, ω_1 = 11.135 rad/s; m = ω_1/(16√3·ω_s) = 0.0897; K_0 = [3m²,
    // 5√(J/2.2411)·m] = [0.0241, 0.0668]; t = ω_1/19.8 = 0.5624: 10/t = 17.8 s, 2.2t = 1.24.
    for tip in [
        "learning.k0 = [3, 5] to about [0.0241, 0.0668]",
        "learning.duration_s = 10 to about 17.8",
        "learning.exploration.freq_max_rad_s = 2.2 to about 1.24 (at most ω_1/9 = 1.24 rad/s",
        // 0.2·t = 0.1125: the given 0.2 is 1.78 times it.
        "learning.exploration.freq_min_rad_s = 0.2 to about 0.112",
    ] {
        assert!(e.contains(tip), "«{tip}» not in: {e}");
    }
}

#[test]
fn a_learning_filter_with_ideal_sensors_is_reported_unused() {
    let dir = temp_dir("filter");
    for (text, warned) in [
        ("[learning.filter]\ncutoff_rad_s = 5.0\n", true),
        ("[learning.filter]\ncutoff_rad_s = 5.0\n[sensors]\ntheta_noise_rad = 1e-4\n", false),
        ("[learning]\nduration_s = 8.0\n", false),
    ] {
        let f = dir.join("f.toml");
        std::fs::write(&f, text).unwrap();
        let o = flexarm(&["check", f.to_str().unwrap()]);
        assert!(o.status.success());
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(stderr.contains("[learning.filter] is not used: with ideal sensors"), warned, "{text}: {stderr}");
    }
}

#[test]
fn a_diverging_run_says_whether_the_integrator_or_the_loop_diverged() {
    // k_d = 1e5 on the default arm (J_t = 2.24 kg m²): k_d·T/J = 4.5 at T = 1e-4 s, beyond the
    // sampled loop's stability (2); RK4 is within its limit (ωh = 0.013), so the advice names
    // the PD gains, not the integrator.
    let spec = parse_scenario("dv.toml", "[controller]\nkind = \"pd\"\npd_gains = [2.0, 1e5]\n[simulation]\nhorizon_s = 2.0\n").unwrap();
    let e = run_scenario(&spec).unwrap_err();
    assert!(matches!(e.cause(), composite::CompositeError::Model(flex_model::ModelError::Diverged { .. })), "{e:?}");
    let m = e.to_string();
    assert!(m.contains("; to change: the integrator is within its limit (ωh = 0.0129 per RK4 step at simulation.substeps = 1): the closed loop itself diverges; check controller.pd_gains"), "{m}");
}
