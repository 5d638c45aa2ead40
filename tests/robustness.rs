//! Issue 27: nothing a user types crashes, hangs or exhausts memory; nothing computed is lost.
//! Each test below failed (a panic, exit 101, an abort, a hang or a silent value) before its fix.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn flexarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flexarm")).args(args).output().expect("the flexarm binary runs")
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexarm-robust-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let f = dir.join(name);
    std::fs::write(&f, text).unwrap();
    f.to_str().unwrap().to_string()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A quick one-link run whose re-learning meets a solver error: it must write `summary.json`
/// (the decision's tagged enum once had newtype variants serde cannot write: exit 101).
#[test]
fn a_relearning_run_with_a_long_actuator_delay_writes_its_summary() {
    let dir = temp_dir("delay");
    let f = write(
        &dir,
        "delay.toml",
        "name = \"delay\"\n[[payload]]\ntime_s = 4.0\npayload_kg = 0.2\n[simulation]\nhorizon_s = 8.0\nrecord_every = 100\n\
         [learning]\nduration_s = 4.0\n[relearning]\nenabled = true\nwindow_s = 2.0\nresolve_every_s = 0.5\n[actuator]\ndelay_samples = 200\n",
    );
    let out_dir = dir.join("out");
    let o = flexarm(&["run", &f, "--out", out_dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap();
    let events = s["relearn_events"].as_array().expect("events");
    assert!(!events.is_empty());
    assert!(events.iter().all(|e| e["decision"]["decision"].is_string()), "{events:?}");
    assert!(s["warnings"].is_array());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Grids whose combinations overflow (16 keys × 16 values wrapped to 0 points in release), or
/// are above the cap, are refused before anything runs; so are Monte Carlo sample counts.
#[test]
fn sweeps_above_the_point_cap_are_refused() {
    let dir = temp_dir("cap");
    // 16 distinct keys of 16 values each: 16^16 = 2^64 combinations.
    let distinct = [
        "arm.payload_kg",
        "arm.flexural_rigidity_n_m2",
        "arm.hub_inertia_kg_m2",
        "arm.damping_ratio",
        "controller.r",
        "learning.duration_s",
        "sensors.theta_noise_rad",
        "arm.length_m",
        "arm.density_kg_per_m",
        "arm.payload_inertia_kg_m2",
        "learning.initial_error_rad",
        "controller.fast.bandwidth_hz",
        "relearning.window_s",
        "relearning.max_relative_change",
        "learning.exploration.seed",
        "sensors.seed",
    ];
    let mut text = String::from("[scenario]\nname = \"big\"\n[grid]\n");
    for k in distinct {
        let vals: Vec<String> =
            (0..16).map(|v| if k.ends_with("seed") { v.to_string() } else { format!("{:?}", 1.0 + 0.01 * v as f64) }).collect();
        text.push_str(&format!("\"{k}\" = [{}]\n", vals.join(", ")));
    }
    let f = write(&dir, "grid.toml", &text);
    let o = flexarm(&["sweep", &f, "--out", dir.join("o").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("18446744073709551616 combinations"), "{}", stderr(&o));
    let f = write(&dir, "mc.toml", "[scenario]\n[monte_carlo]\nsamples = 1000000000000\n\"arm.payload_kg\" = { uniform = [0.0, 0.5] }\n");
    let o = flexarm(&["sweep", &f, "--out", dir.join("o").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("monte_carlo.samples"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sample time far below a controller's period (2.5e-8 s passed `check`, then ran without end),
/// and schedule times and intervals between two samples, are located errors.
#[test]
fn sample_times_and_schedule_times_off_the_grid_are_located_errors() {
    let dir = temp_dir("grid");
    let cases = [
        ("[simulation]\nsample_time_s = 2.5e-8\n", "simulation.sample_time_s"),
        ("[simulation]\nsample_time_s = 0.05\n", "simulation.sample_time_s"),
        ("[[setpoint]]\ntime_s = 0.0\ntheta_rad = 1.0\n[[setpoint]]\ntime_s = 5.00005\ntheta_rad = 0.5\n", "setpoint[1].time_s"),
        ("[learning]\ninterval_s = 0.05005\n", "learning.interval_s"),
        ("[relearning]\nenabled = true\ninterval_s = 0.05005\n", "relearning.interval_s"),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let f = write(&dir, &format!("c{i}.toml"), text);
        for cmd in ["check", "run"] {
            let o = flexarm(&[cmd, &f, "--out", dir.join("o").to_str().unwrap()][..if cmd == "check" { 2 } else { 4 }]);
            assert_eq!(o.status.code(), Some(2), "{text}: {}", stderr(&o));
            assert!(stderr(&o).contains(key), "{text}: {}", stderr(&o));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run whose memory estimate is above the limit is refused before it starts, with what to
/// change (a 1e5 s horizon at 1e-4 s aborted at 6.4 GB).
#[test]
fn runs_above_the_memory_budget_are_refused_before_they_start() {
    let dir = temp_dir("budget");
    let f = write(&dir, "long.toml", "[simulation]\nhorizon_s = 100000.0\nrecord_every = 1000\n");
    let o = flexarm(&["run", &f, "--out", dir.join("o").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("GiB of memory") && e.contains("simulation.horizon_s") && e.contains("--max-memory"), "{e}");
    // The limit is the user's: the default arm's 10 s run needs about 0.1 GiB, so 1M refuses it.
    let f = write(&dir, "short.toml", "[simulation]\nhorizon_s = 2.0\n[learning]\nduration_s = 2.0\n");
    let o = flexarm(&["run", &f, "--out", dir.join("o").to_str().unwrap(), "--max-memory", "1M"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = flexarm(&["run", &f, "--out", dir.join("o").to_str().unwrap(), "--max-memory", "lots"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-memory: found `lots`"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A two-link PD law with an absurd gain drives M(q) indefinite: a run-time error, never a panic.
#[test]
fn an_absurd_two_link_gain_is_an_error_not_a_panic() {
    let dir = temp_dir("pd");
    let f = write(
        &dir,
        "pd.toml",
        "[[links]]\n[[links]]\n[[setpoint]]\ntime_s = 0.0\ntheta_rad = [0.6, 0.4]\n[simulation]\nhorizon_s = 0.5\nrecord_every = 100\n\
         [controller]\nkind = \"pd\"\npd_gains = [1e300, 1.0]\n[controller.fast]\nlaw = \"none\"\n",
    );
    let o = flexarm(&["run", &f, "--out", dir.join("o").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    // Without a fast law the simulation diverges at the first sample, within RK4's limit: the
    // closed loop's keys are named.
    assert!(stderr(&o).contains("the closed loop itself diverges; check controller.pd_gains"), "{}", stderr(&o));
    // With the default fast law, designed with the slow gain's action on the fast subsystem,
    // the design fails first (the PBH test of a 1e300 matrix): the gain is named, in 3 digits.
    let f = write(
        &dir,
        "pd_fast.toml",
        "[[links]]\n[[links]]\n[[setpoint]]\ntime_s = 0.0\ntheta_rad = [0.6, 0.4]\n[simulation]\nhorizon_s = 0.5\nrecord_every = 100\n\
         [controller]\nkind = \"pd\"\npd_gains = [1e300, 1.0]\n",
    );
    let o = flexarm(&["run", &f, "--out", dir.join("o2").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("to change: controller.pd_gains = [1e300, 1]: lower them, or check controller.fast"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two links whose PD law has almost no damping (k_d = 1e-3, no fast law, undamped links):
/// joint 1 swings at about its first amplitude over the second half of a 10 s run, 10/ω_s =
/// 5.8 s after the step on the DLS arm. `flexarm run` writes its outputs, names the joint and
/// exits 1; with `keep_going` it warns and exits 0. The shipped two-link scenario settles and is
/// not flagged.
#[test]
fn a_two_link_limit_cycle_exits_one_unless_keep_going() {
    let dir = temp_dir("chain-lc");
    let body = "[[links]]\n[[links]]\n[[setpoint]]\ntime_s = 0.0\ntheta_rad = [0.6, 0.4]\n[simulation]\nhorizon_s = 10.0\n\
                record_every = 100\n{}[controller]\nkind = \"pd\"\npd_gains = [1.0, 0.001]\n[controller.fast]\nlaw = \"none\"\n";
    let f = write(&dir, "lc.toml", &body.replace("{}", ""));
    let out_dir = dir.join("o");
    let o = flexarm(&["run", &f, "--out", out_dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("joint 1: the closed loop limit-cycles"), "{}", stderr(&o));
    // The run line prints one value per joint, as the one-link line prints its steps.
    assert!(stderr(&o).contains("n-link arm: settling NaN / NaN s, overshoot 109.55 / 92.73 %"), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap();
    assert!(s["closed_loop_failure"].as_str().is_some_and(|f| f.starts_with("joint 1: the closed loop limit-cycles")), "{s}");
    let f = write(&dir, "lc_keep.toml", &body.replace("{}", "keep_going = true\n"));
    let o = flexarm(&["run", &f, "--out", dir.join("o2").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: n-link arm: joint 1: the closed loop limit-cycles"), "{}", stderr(&o));
    // Judged only 10/ω_s = 5.8 s after the step: a 5 s run of the same loop is only warned about.
    let f = write(&dir, "lc_short.toml", &body.replace("{}", "").replace("horizon_s = 10.0", "horizon_s = 5.0"));
    let o = flexarm(&["run", &f, "--out", dir.join("o4").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("does not settle") && !stderr(&o).contains("limit-cycles"), "{}", stderr(&o));
    let o = flexarm(&["run", "scenarios/two_link_dls.toml", "--out", dir.join("o3").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("o3/summary.json")).unwrap()).unwrap();
    assert!(s["closed_loop_failure"].is_null(), "{s}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A refused two-link learning phase names the key to change, with its value: too few data rows
/// for the 18 unknowns, an iteration cap, a K_0 that does not hold the arm.
#[test]
fn a_refused_two_link_learning_names_the_key() {
    let dir = temp_dir("chain-learn");
    let base = std::fs::read_to_string("scenarios/two_link_dls.toml").unwrap();
    let cases = [
        (
            "duration_s = 10.0",
            "duration_s = 0.3",
            "learning.duration_s = 0.3 gives 6 data rows of learning.interval_s = 0.05 (rank 6, 18 needed): at least 1.8 s",
        ),
        (
            "duration_s = 10.0",
            "duration_s = 10.0\nmax_iterations = 2",
            "to change: learning.max_iterations = 2 (raise it) or learning.tolerance = 1e-8",
        ),
        (
            "duration_s = 10.0",
            "duration_s = 10.0\nk0 = [-1.0, 0, 0, 0, 0, 0, 0, 0]",
            "to change: learning.k0: give a gain that holds the arm",
        ),
        // The data-fit bound of one link, for n links: the arm's data leave 3.9e-5 at 0.1 kg.
        (
            "duration_s = 10.0",
            "duration_s = 10.0\nmax_relative_residual = 1e-6",
            "to change: learning.max_relative_residual = 1e-6: the data's misfit 3.89e-5 is below the default bound 1.5e-2",
        ),
    ];
    for (i, (from, to, says)) in cases.iter().enumerate() {
        assert!(base.contains(from));
        let f = write(&dir, &format!("c{i}.toml"), &base.replacen(from, to, 1));
        let o = flexarm(&["learn", &f]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains(says), "{to}: {}", stderr(&o));
    }
    // One link: the iteration cap too.
    let f = write(&dir, "one.toml", "[learning]\nmax_iterations = 2\n");
    let o = flexarm(&["learn", &f]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("to change: learning.max_iterations = 2 (raise it) or learning.tolerance = 1e-8"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run that never settles says so: a warning on stderr and in `summary.json`.
#[test]
fn a_run_that_does_not_settle_warns() {
    let dir = temp_dir("settle");
    // 0.5 s is far too short for the default arm to settle after a 1 rad step.
    let f = write(&dir, "short.toml", "[simulation]\nhorizon_s = 0.5\nrecord_every = 10\n[controller]\nkind = \"lqr-composite\"\n");
    let out_dir = dir.join("o");
    let o = flexarm(&["run", &f, "--out", out_dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning:") && stderr(&o).contains("does not settle"), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap();
    let w = s["warnings"].as_array().expect("warnings");
    assert!(w.iter().any(|w| w.as_str().is_some_and(|w| w.contains("does not settle"))), "{w:?}");
    // A run that settles has none.
    let f = write(&dir, "long.toml", "[simulation]\nhorizon_s = 12.0\nrecord_every = 100\n[controller]\nkind = \"lqr-composite\"\n");
    let o = flexarm(&["run", &f, "--out", out_dir.to_str().unwrap(), "--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["warnings"].as_array().map(Vec::len), Some(0), "{}", s["warnings"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A cheap sweep of `points` points (no learning phase, 0.05 s runs).
fn cheap_sweep(dir: &Path, points: usize) -> String {
    write(
        dir,
        "sweep.toml",
        &format!(
            "[scenario]\nname = \"cheap\"\n[scenario.simulation]\nhorizon_s = 0.05\nrecord_every = 50\n[scenario.controller]\nkind = \"lqr-composite\"\n\
             [monte_carlo]\nsamples = {points}\nseed = 5\n\"arm.payload_kg\" = {{ uniform = [0.0, 0.5] }}\n\"sensors.theta_noise_rad\" = {{ choice = [0.0, 1e-5] }}\n"
        ),
    )
}

/// An interrupted sweep keeps every finished row, and `--resume` completes it to files byte for
/// byte those of an uninterrupted run (killed with SIGKILL once a third of the rows are in).
#[test]
fn an_interrupted_sweep_resumes_to_the_uninterrupted_files() {
    let dir = temp_dir("resume");
    let points = 300;
    let f = cheap_sweep(&dir, points);
    let full = dir.join("full");
    let o = flexarm(&["sweep", &f, "--out", full.to_str().unwrap(), "--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!full.join("sweep.progress.csv").exists(), "the progress file is removed at the end");
    let cut = dir.join("cut");
    let mut child = Command::new(env!("CARGO_BIN_EXE_flexarm"))
        .args(["sweep", &f, "--out", cut.to_str().unwrap(), "--jobs", "2"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let progress = cut.join("sweep.progress.csv");
    let lines = |p: &Path| std::fs::read_to_string(p).map_or(0, |t| t.lines().count());
    let start = std::time::Instant::now();
    while lines(&progress) < 2 + points / 3 && start.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    let _ = child.wait();
    let mut e = String::new();
    if let Some(mut s) = child.stderr.take() {
        let _ = s.read_to_string(&mut e);
    }
    let kept = lines(&progress).saturating_sub(2);
    assert!(kept >= points / 3 && kept < points, "rows kept {kept} of {points}: {e}");
    assert!(!cut.join("sweep.csv").exists());
    // Without --resume the folder's progress file is not overwritten silently.
    let o = flexarm(&["sweep", &f, "--out", cut.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = flexarm(&["sweep", &f, "--out", cut.to_str().unwrap(), "--jobs", "2", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("resumed"), "{}", stderr(&o));
    for name in ["sweep.csv", "sweep_summary.json"] {
        assert_eq!(std::fs::read(cut.join(name)).unwrap(), std::fs::read(full.join(name)).unwrap(), "{name}");
    }
    // A finished sweep has nothing to resume: refused, its files untouched.
    let before = std::fs::read(cut.join("sweep.csv")).unwrap();
    let o = flexarm(&["sweep", &f, "--out", cut.to_str().unwrap(), "--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("nothing to resume"), "{}", stderr(&o));
    assert_eq!(std::fs::read(cut.join("sweep.csv")).unwrap(), before);
    // A progress file of another sweep is refused.
    let other = dir.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("sweep.progress.csv"), "# flexarm sweep progress: sweep_id 0, shard 1/1\nindex\n").unwrap();
    let o = flexarm(&["sweep", &f, "--out", other.to_str().unwrap(), "--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The command line as a process, fuzzed: seeded random commands, options and files (a cheap
/// valid scenario with bytes flipped, cut or duplicated; sweep files; missing files; folders).
/// Every invocation must end within 60 s with exit 0, 1 or 2, never 101 (a panic) or a signal
/// (an abort, a core dump), and say what went wrong on a non-zero exit.
#[test]
fn the_command_line_never_crashes_on_arbitrary_input() {
    let dir = temp_dir("clifuzz");
    let base = "name = \"f\"\n[simulation]\nhorizon_s = 0.2\nrecord_every = 100\n[controller]\nkind = \"lqr-composite\"\n[[setpoint]]\ntime_s = 0.0\ntheta_rad = 1.0\n";
    let sweep = "[scenario]\n[scenario.simulation]\nhorizon_s = 0.05\n[scenario.controller]\nkind = \"lqr-composite\"\n[monte_carlo]\nsamples = 3\n\"arm.payload_kg\" = { uniform = [0.0, 0.5] }\n";
    let mut rng = adp::radp::SplitMix64::new(27);
    let cases = std::env::var("FLEXARM_CLI_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(60usize);
    let mut codes = [0usize; 3];
    for case in 0..cases {
        let pick = |rng: &mut adp::radp::SplitMix64, n: usize| (rng.next_f64() * n as f64) as usize % n;
        // A learning phase that cannot learn (no exploration): a run-time error, exit 1.
        let unlearnable = "[learning]\nduration_s = 1.0\n[learning.exploration]\namplitude_n_m = 0.0\n";
        let source = [sweep, base, base, unlearnable][pick(&mut rng, 4)];
        let mut bytes = source.as_bytes().to_vec();
        for _ in 0..pick(&mut rng, 6).saturating_sub(3) {
            let at = pick(&mut rng, bytes.len().max(1));
            match pick(&mut rng, 4) {
                0 => bytes[at] = b"=[]{}\".,0-9e\n#x"[pick(&mut rng, 15)],
                1 => bytes.truncate(at),
                2 => {
                    let piece = bytes[at..].to_vec();
                    bytes.extend_from_slice(&piece);
                }
                _ => bytes.insert(at, [0xff, b'\n', b'1', b'-'][pick(&mut rng, 4)]),
            }
        }
        let file = dir.join(format!("c{case}.toml"));
        std::fs::write(&file, &bytes).unwrap();
        let file = file.to_str().unwrap().to_string();
        let out = dir.join(format!("o{case}")).to_str().unwrap().to_string();
        let cmd = if source == sweep && pick(&mut rng, 2) == 0 {
            "sweep"
        } else {
            ["run", "learn", "modes", "check", "sweep", "merge", "bogus", "run", "learn"][pick(&mut rng, 9)]
        };
        let mut args: Vec<String> = vec![cmd.into()];
        if pick(&mut rng, 8) != 0 {
            args.push(if pick(&mut rng, 10) == 0 { "/no/such/file.toml".into() } else { file.clone() });
        }
        for _ in 0..pick(&mut rng, 4).saturating_sub(2) {
            let opts: [&[&str]; 9] = [
                &["--out", &out],
                &["--force"],
                &["--jobs", "0"],
                &["--jobs", "1"],
                &["--shard", "2/1"],
                &["--shard", "1/2"],
                &["--max-memory", "1K"],
                &["--resume"],
                &["--what"],
            ];
            args.extend(opts[pick(&mut rng, opts.len())].iter().map(|s| s.to_string()));
        }
        if cmd != "check" && cmd != "learn" && cmd != "modes" && !args.iter().any(|a| a == "--out") {
            args.extend(["--out".to_string(), out.clone()]);
        }
        let mut child =
            Command::new(env!("CARGO_BIN_EXE_flexarm")).args(&args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        let start = std::time::Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            assert!(start.elapsed().as_secs() < 60, "flexarm {args:?} did not end within 60 s");
            std::thread::sleep(std::time::Duration::from_millis(2));
        };
        let mut e = String::new();
        child.stderr.take().unwrap().read_to_string(&mut e).unwrap();
        let code = status.code();
        assert!(matches!(code, Some(0..=2)), "flexarm {args:?}: exit {code:?} (a panic is 101, a signal none): {e}");
        assert!(!e.contains("panicked"), "flexarm {args:?}: {e}");
        if code != Some(0) {
            assert!(!e.trim().is_empty(), "flexarm {args:?}: exit {code:?} without a message");
        }
        codes[code.unwrap_or(0) as usize] += 1;
    }
    // The seeded cases reach every exit code (measured with 60 cases: see the closing counts).
    eprintln!("CLI FUZZ {cases} invocations: exit 0 {}, exit 1 {}, exit 2 {}", codes[0], codes[1], codes[2]);
    assert!(codes.iter().all(|&c| c > 0), "{codes:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `merge` on shards whose files were damaged (bytes flipped, rows cut or repeated, a summary
/// edited): a merged output only from a complete, consistent set, otherwise exit 1 or 2 with a
/// message; never a panic.
#[test]
fn merge_refuses_damaged_shards_without_crashing() {
    let dir = temp_dir("mergefuzz");
    let f = cheap_sweep(&dir, 6);
    let mut shards = vec![];
    for i in 1..=2 {
        let d = dir.join(format!("s{i}"));
        let o = flexarm(&["sweep", &f, "--out", d.to_str().unwrap(), "--shard", &format!("{i}/2"), "--jobs", "1"]);
        assert!(o.status.success(), "{}", stderr(&o));
        shards.push(d);
    }
    let full = dir.join("full");
    let o = flexarm(&["sweep", &f, "--out", full.to_str().unwrap(), "--jobs", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let originals: Vec<(Vec<u8>, Vec<u8>)> = shards
        .iter()
        .map(|d| (std::fs::read(d.join("sweep.csv")).unwrap(), std::fs::read(d.join("sweep_summary.json")).unwrap()))
        .collect();
    let mut rng = adp::radp::SplitMix64::new(99);
    let mut codes = [0usize; 3];
    for case in 0..40 {
        let pick = |rng: &mut adp::radp::SplitMix64, n: usize| (rng.next_f64() * n as f64) as usize % n;
        for (d, (csv, json)) in shards.iter().zip(&originals) {
            std::fs::write(d.join("sweep.csv"), csv).unwrap();
            std::fs::write(d.join("sweep_summary.json"), json).unwrap();
        }
        let victim = &shards[pick(&mut rng, 2)];
        let name = ["sweep.csv", "sweep_summary.json"][pick(&mut rng, 2)];
        let mut bytes = std::fs::read(victim.join(name)).unwrap();
        if case > 0 {
            let at = pick(&mut rng, bytes.len());
            match pick(&mut rng, 4) {
                0 => bytes[at] = b",\"\n9x{}:-"[pick(&mut rng, 9)],
                1 => bytes.truncate(at),
                2 => {
                    let piece = bytes[at..].to_vec();
                    bytes.extend_from_slice(&piece);
                }
                _ => bytes.insert(at, b'\n'),
            }
        }
        std::fs::write(victim.join(name), &bytes).unwrap();
        let out = dir.join(format!("m{case}"));
        let o = flexarm(&["merge", shards[0].to_str().unwrap(), shards[1].to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let code = o.status.code();
        assert!(matches!(code, Some(0..=2)), "case {case}: exit {code:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "case {case}: {}", stderr(&o));
        if code == Some(0) {
            // Whatever merge accepts is the complete sweep (a damage that leaves every cell's
            // meaning, such as a blank line, may pass).
            let merged = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
            let rows = merged.lines().count();
            assert_eq!(rows, 7, "case {case}: {merged}");
        } else {
            assert!(!stderr(&o).trim().is_empty());
        }
        codes[code.unwrap_or(0) as usize] += 1;
    }
    assert!(codes[0] > 0 && codes[1] + codes[2] > 0, "{codes:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
