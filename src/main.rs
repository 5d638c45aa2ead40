//! `flexarm`: run scenario files from the shell (DESIGN.md §11).
//!
//! Exit codes: 0 done; 1 a run-time error (the typed error's message); 2 a usage or
//! scenario-file error (`FILE:LINE:COLUMN: key.path: found …, expected …`).
#![allow(clippy::print_stdout)] // a command-line tool: its results go to stdout

use composite::chain_spec::{ChainRun, ChainSpec};
use composite::spec::{ScenarioRun, ScenarioSpec, learn_scenario_with_limit, modes, run_scenario_with_limit};
use flexarm::plot::{self, Figure, Series};
use flexarm::report;
use flexarm::scenario_file::{self, AnyScenario, FileError};
use flexarm::sweep::{self, Sweep};
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const HELP: &str = "\
flexarm: learning control of a flexible arm with a varying payload (RADP + sliding mode),
run from scenario files (TOML; every omitted key takes the default arm's value).

usage: flexarm COMMAND [ARGS]

commands:
  run FILE.toml [--out DIR] [--force] [--max-memory SIZE]
        learning phase (if the controller learns), then the control run; writes
        DIR/summary.json, DIR/trajectory.csv and DIR/{theta,tip,torque,gain}.svg
        (default DIR: out/<file stem>)
  learn FILE.toml [--max-memory SIZE]
        the learning phase only; JSON on stdout (k_learned, k_lqr, gain_error,
        data_model_bias, warnings, iterations, rank, required_rank, condition,
        every iterate)
  modes FILE.toml
        the arm's clamped-mass modal data and free frequencies; JSON on stdout
  sweep FILE.toml [--out DIR] [--shard I/N] [--jobs J] [--force] [--resume] [--max-memory SIZE]
        a [grid] or [monte_carlo] over scenario keys, in parallel; writes
        DIR/sweep.csv and DIR/sweep_summary.json (default DIR: out/<file stem>);
        finished rows go to DIR/sweep.progress.csv as they come, and --resume
        completes an interrupted sweep from it
  merge DIR... --out DIR [--force]
        joins the sweep.csv/sweep_summary.json of shards into one unsharded sweep
  check FILE.toml
        validates a scenario and prints it resolved (all defaults filled) as TOML

options:
  --max-memory SIZE  refuse a run or sweep whose memory estimate is above SIZE
                     (default 2G; K, M, G, T)
  -h, --help      this text (or `flexarm COMMAND --help`)
  -V, --version   the version

exit codes: 0 done; 1 run-time error; 2 usage or scenario-file error
            (FILE:LINE:COLUMN: key.path: found ..., expected ...)";

/// Why a command stopped.
enum Failure {
    /// Exit 2: a usage or file error.
    Usage(String),
    /// Exit 1: a run-time error.
    Run(String),
}

impl From<FileError> for Failure {
    fn from(e: FileError) -> Self {
        Failure::Usage(e.to_string())
    }
}

type Outcome = Result<(), Failure>;

/// The message and place of a panic, kept by the hook for `main` to report.
static PANIC: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

/// Runs the command with every panic caught: a panic is a bug of flexarm, reported as an
/// internal error with its place and the command (exit 1), never a crash or an abort.
fn dispatch_caught() -> Outcome {
    std::panic::set_hook(Box::new(|info| {
        let what = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".into());
        let at = info.location().map_or(String::new(), |l| format!(" at {}:{}", l.file(), l.line()));
        if let Ok(mut slot) = PANIC.lock() {
            slot.get_or_insert(format!("{what}{at}"));
        }
    }));
    match std::panic::catch_unwind(dispatch) {
        Ok(outcome) => outcome,
        Err(_) => {
            let what = PANIC.lock().ok().and_then(|mut s| s.take()).unwrap_or_else(|| "a panic".into());
            let command: Vec<String> = std::env::args().skip(1).collect();
            Err(Failure::Run(format!(
                "internal error (a bug of flexarm, please report it): {what}; command: flexarm {}",
                command.join(" ")
            )))
        }
    }
}

fn main() -> ExitCode {
    let code = match dispatch_caught() {
        Ok(()) => 0,
        Err(Failure::Usage(m)) => {
            eprintln!("{m}");
            2
        }
        Err(Failure::Run(m)) => {
            eprintln!("error: {m}");
            1
        }
    };
    ExitCode::from(code)
}

fn usage(m: impl std::fmt::Display) -> Failure {
    Failure::Usage(format!("error: {m}\n(see `flexarm --help`)"))
}

/// Parsed arguments of one command.
#[derive(Default)]
struct Args {
    files: Vec<PathBuf>,
    out: Option<PathBuf>,
    force: bool,
    shard: Option<(usize, usize)>,
    jobs: Option<usize>,
    help: bool,
    resume: bool,
    max_memory: Option<u64>,
}

fn parse_args(parser: &mut lexopt::Parser, allowed: &[&str]) -> Result<Args, Failure> {
    use lexopt::prelude::*;
    let mut a = Args::default();
    while let Some(arg) = parser.next().map_err(usage)? {
        let name = match &arg {
            Long(l) => format!("--{l}"),
            Short(s) => format!("-{s}"),
            Value(_) => String::new(),
        };
        if !name.is_empty() && name != "--help" && name != "-h" && !allowed.contains(&name.as_str()) {
            return Err(usage(format!("unknown option `{name}` for this command")));
        }
        match arg {
            Long("help") | Short('h') => a.help = true,
            Long("out") => a.out = Some(parser.value().map_err(usage)?.into()),
            Long("force") => a.force = true,
            Long("resume") => a.resume = true,
            Long("max-memory") => {
                let v: String = parser.value().map_err(usage)?.string().map_err(usage)?;
                a.max_memory = Some(
                    parse_bytes(&v)
                        .ok_or_else(|| usage(format!("--max-memory: found `{v}`, expected a size such as 2G, 512M or 1500000000")))?,
                );
            }
            Long("jobs") => {
                let v: String = parser.value().map_err(usage)?.string().map_err(usage)?;
                match v.parse::<usize>() {
                    Ok(j) if j >= 1 => a.jobs = Some(j),
                    _ => return Err(usage(format!("--jobs: found `{v}`, expected an integer >= 1"))),
                }
            }
            Long("shard") => {
                let v: String = parser.value().map_err(usage)?.string().map_err(usage)?;
                let parsed = v.split_once('/').and_then(|(i, n)| Some((i.parse::<usize>().ok()?, n.parse::<usize>().ok()?)));
                match parsed {
                    Some((i, n)) if n >= 1 && (1..=n).contains(&i) => a.shard = Some((i, n)),
                    _ => return Err(usage(format!("--shard: found `{v}`, expected I/N with 1 <= I <= N (1-based)"))),
                }
            }
            Value(v) => a.files.push(v.into()),
            other => return Err(usage(other.unexpected())),
        }
    }
    Ok(a)
}

/// The default memory limit of a run or sweep (`--max-memory`).
const DEFAULT_MAX_MEMORY: u64 = composite::budget::DEFAULT_MAX_MEMORY_BYTES;

/// A size in bytes: an integer, or a number with K, M, G or T (powers of 1024; an optional B,
/// iB, any case).
fn parse_bytes(v: &str) -> Option<u64> {
    let t = v.trim().to_ascii_uppercase();
    let t = t.strip_suffix("IB").or_else(|| t.strip_suffix('B')).unwrap_or(&t);
    let (num, scale) = match t.chars().last()? {
        'K' => (&t[..t.len() - 1], 1u64 << 10),
        'M' => (&t[..t.len() - 1], 1 << 20),
        'G' => (&t[..t.len() - 1], 1 << 30),
        'T' => (&t[..t.len() - 1], 1 << 40),
        _ => (t, 1),
    };
    let x: f64 = num.trim().parse().ok()?;
    (x.is_finite() && x > 0.0 && x * (scale as f64) < 1.8e19).then_some((x * scale as f64) as u64)
}

/// The memory limit of this command (`--max-memory`, default 2 GiB).
fn limit(args: &Args) -> u64 {
    args.max_memory.unwrap_or(DEFAULT_MAX_MEMORY)
}

/// Refuses a run or sweep whose memory estimate is above the limit, saying what to change (the
/// library's own message, [`composite::CompositeError::ResourceLimit`]), as a usage error.
fn budget(r: &composite::budget::Resources, args: &Args) -> Outcome {
    r.check(limit(args)).map_err(|e| Failure::Usage(format!("error: {e}")))
}

const SUB_HELP: &[(&str, &str)] = &[
    (
        "run",
        "flexarm run FILE.toml [--out DIR] [--force] [--max-memory SIZE]\n  reads FILE.toml; runs the learning phase if the controller learns (kind = composite, slow-only,\n  literal), then the control run; writes DIR/summary.json, DIR/trajectory.csv (header\n  t_s,theta_rad,theta_d_rad,q1..qN,tip_m,tau_n_m,tau_s_n_m,tau_f_n_m,s,payload_kg,k1,k2) and\n  DIR/theta.svg, tip.svg, torque.svg, gain.svg (no gain.svg for the fuzzy law). DIR defaults to\n  out/<file stem>; existing files are kept unless --force. A run whose memory estimate is above\n  --max-memory (default 2G) is refused before it starts; what it did not reach (settling, the\n  vibration's decay) is printed as a warning and listed under `warnings` in summary.json. An unstable or\n  limit-cycling closed loop (`closed_loop_failure` in summary.json) exits 1 after the outputs are\n  written, unless `[simulation] keep_going = true`.",
    ),
    (
        "learn",
        "flexarm learn FILE.toml\n  reads FILE.toml; runs the learning phase on the arm at t = 0 and prints JSON on stdout:\n  k_learned, k_lqr, gain_error, data_model_bias (the gain error of the same settings on exact,\n  noise-free data of the design arm), warnings, iterations, rank, required_rank, condition, iterates.",
    ),
    (
        "modes",
        "flexarm modes FILE.toml\n  reads FILE.toml; prints JSON on stdout: links (frequencies_hz, lambda, phi_tip, dphi_tip,\n  int_rho_phi, int_rho_x_phi), free_frequencies_hz, truth_free_frequencies_hz with a\n  [truth] table that sets n_modes, free_frequencies_change (each free frequency's relative\n  change with two more modes per link) and warnings (on stderr too) for any that moves by more\n  than 1 %: raise n_modes there.",
    ),
    (
        "sweep",
        "flexarm sweep FILE.toml [--out DIR] [--shard I/N] [--jobs J] [--force] [--resume] [--max-memory SIZE]\n  reads a sweep file (base = \"scenario.toml\" or an inline [scenario]; [grid] with\n  \"dotted.key\" = [values] or [monte_carlo] with samples, seed and per-key { uniform = [lo, hi] },\n  { normal = [mean, sd] } or { choice = [...] }); runs the points in parallel (J threads,\n  default all cores; a progress bar on a terminal); writes DIR/sweep.csv and\n  DIR/sweep_summary.json. --shard I/N runs the points whose index = I-1 (mod N). Each finished\n  row is appended to DIR/sweep.progress.csv at once; after an interruption (Ctrl-C, a kill, a\n  crash) --resume runs only the missing points and writes the same files as an uninterrupted\n  run. At most 1000000 points; refused before it starts if J concurrent points would need more\n  memory than --max-memory (default 2G).",
    ),
    (
        "merge",
        "flexarm merge DIR... --out DIR [--force]\n  reads DIR/sweep.csv and DIR/sweep_summary.json of every shard; writes the same two files as\n  the unsharded sweep (rows sorted by index; every point must be present exactly once).",
    ),
    (
        "check",
        "flexarm check FILE.toml\n  reads FILE.toml, validates it and prints the resolved scenario (every default filled) as TOML\n  on stdout, the settings derived from the arm (and the RK4 substeps) as comments; reading that\n  output back gives the same scenario.",
    ),
];

fn dispatch() -> Outcome {
    use lexopt::prelude::*;
    let mut parser = lexopt::Parser::from_env();
    let cmd = match parser.next().map_err(usage)? {
        None => return Err(Failure::Usage(HELP.to_string())),
        Some(Long("help") | Short('h')) => {
            println!("{HELP}");
            return Ok(());
        }
        Some(Long("version") | Short('V')) => {
            println!("flexarm {}", env!("CARGO_PKG_VERSION"));
            return Ok(());
        }
        Some(Value(v)) => v.string().map_err(usage)?,
        Some(other) => return Err(usage(other.unexpected())),
    };
    let allowed: &[&str] = match cmd.as_str() {
        "run" => &["--out", "--force", "--max-memory"],
        "sweep" => &["--out", "--shard", "--jobs", "--force", "--resume", "--max-memory"],
        "merge" => &["--out", "--force"],
        "learn" => &["--max-memory"],
        "modes" | "check" => &[],
        "help" => {
            println!("{HELP}");
            return Ok(());
        }
        other => return Err(usage(format!("unknown command `{other}`; expected run, learn, modes, sweep, merge or check"))),
    };
    let args = parse_args(&mut parser, allowed)?;
    if args.help {
        let text = SUB_HELP.iter().find(|(c, _)| *c == cmd).map_or(HELP, |(_, t)| t);
        println!("{text}");
        return Ok(());
    }
    if cmd == "merge" {
        return merge(&args);
    }
    let file = match args.files.as_slice() {
        [f] => f.clone(),
        [] => return Err(usage(format!("`{cmd}` needs a FILE.toml"))),
        _ => return Err(usage(format!("`{cmd}` takes one FILE.toml, found {}", args.files.len()))),
    };
    match cmd.as_str() {
        "run" => run(&file, &args),
        "learn" => learn(&file, &args),
        "modes" => modes_cmd(&file),
        "check" => check(&file),
        "sweep" => sweep_cmd(&file, &args),
        _ => unreachable!("the command list above is exhaustive"),
    }
}

fn read(path: &Path) -> Result<String, Failure> {
    std::fs::read_to_string(path).map_err(|e| Failure::Usage(format!("{}: cannot read: {e}", path.display())))
}

fn load(path: &Path) -> Result<AnyScenario, Failure> {
    let text = read(path)?;
    let any = scenario_file::parse_any(&path.display().to_string(), &text)?;
    if let AnyScenario::One(spec) = &any {
        for w in scenario_file::unused_keys(&text, spec) {
            eprintln!("warning: {}: {w}", path.display());
        }
    }
    Ok(any)
}

fn stdout_json(v: &Value) -> Outcome {
    let text = serde_json::to_string_pretty(v).map_err(|e| Failure::Run(e.to_string()))?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}").map_err(|e| Failure::Run(format!("stdout: {e}")))
}

fn check(file: &Path) -> Outcome {
    let text = match load(file)? {
        AnyScenario::One(spec) => scenario_file::to_toml(&spec).map_err(Failure::Run)?,
        AnyScenario::Chain(spec) => scenario_file::chain_to_toml(&spec).map_err(Failure::Run)?,
    };
    let mut out = std::io::stdout().lock();
    write!(out, "{text}").map_err(|e| Failure::Run(format!("stdout: {e}")))
}

fn learn(file: &Path, args: &Args) -> Outcome {
    match load(file)? {
        AnyScenario::One(spec) => {
            budget(&spec.learning_resources(), args)?;
            let l = learn_scenario_with_limit(&spec, limit(args)).map_err(|e| Failure::Run(e.to_string()))?;
            if let Some(w) = spec.data_model_bias_warning(l.data_model_bias) {
                eprintln!("warning: {}: {w}", spec.name);
            }
            stdout_json(&report::learn_json(&spec, &l))
        }
        AnyScenario::Chain(spec) => {
            budget(&spec.learning_resources(), args)?;
            let l = spec.learn_with_limit(limit(args)).map_err(|e| Failure::Run(e.to_string()))?;
            stdout_json(&serde_json::to_value(&l).map_err(|e| Failure::Run(e.to_string()))?)
        }
    }
}

fn modes_cmd(file: &Path) -> Outcome {
    let m = match load(file)? {
        AnyScenario::One(spec) => modes(&spec, spec.truth.n_modes.is_some()),
        AnyScenario::Chain(spec) => spec.modes(),
    }
    .map_err(|e| Failure::Run(e.to_string()))?;
    for w in &m.warnings {
        eprintln!("warning: {}: {w}", file.display());
    }
    stdout_json(&serde_json::to_value(&m).map_err(|e| Failure::Run(e.to_string()))?)
}

fn default_out(file: &Path) -> PathBuf {
    Path::new("out").join(file.file_stem().unwrap_or_default())
}

/// Refuses an output folder that is a file, or that holds any of `files`, without `force`
/// (the folder is created when the first file is written, after the run succeeded).
fn prepare_out(dir: &Path, files: &[&str], force: bool) -> Outcome {
    if dir.exists() && !dir.is_dir() {
        return Err(usage(format!("--out {}: exists and is not a folder", dir.display())));
    }
    if !force && let Some(f) = files.iter().map(|f| dir.join(f)).find(|p| p.exists()) {
        return Err(usage(format!("{} exists; pass --force to overwrite", f.display())));
    }
    Ok(())
}

fn write_file(path: &Path, bytes: &[u8]) -> Outcome {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Failure::Run(format!("{}: cannot create: {e}", dir.display())))?;
    }
    std::fs::write(path, bytes).map_err(|e| Failure::Run(format!("{}: {e}", path.display())))
}

fn run(file: &Path, args: &Args) -> Outcome {
    let spec = match load(file)? {
        AnyScenario::One(spec) => spec,
        AnyScenario::Chain(spec) => return run_chain(file, &spec, args),
    };
    let out = args.out.clone().unwrap_or_else(|| default_out(file));
    let files = ["summary.json", "trajectory.csv", "theta.svg", "tip.svg", "torque.svg", "gain.svg"];
    prepare_out(&out, &files, args.force)?;
    budget(&spec.resources(), args)?;
    let r = run_scenario_with_limit(&spec, limit(args)).map_err(|e| Failure::Run(e.to_string()))?;
    let summary = report::run_summary(&spec, &r);
    write_file(&out.join("summary.json"), serde_json::to_string_pretty(&summary).map_err(|e| Failure::Run(e.to_string()))?.as_bytes())?;
    write_file(&out.join("trajectory.csv"), &report::trajectory_csv(&r).map_err(Failure::Run)?)?;
    plots(&out, &spec, &r).map_err(Failure::Run)?;
    for w in &r.warnings {
        eprintln!("warning: {}: {w}", spec.name);
    }
    eprintln!("{}", report::run_line(&spec.name, &r, &out.display().to_string()));
    closed_loop_outcome(&spec.name, r.closed_loop_failure.as_deref(), spec.simulation.keep_going, &out)
}

fn run_chain(file: &Path, spec: &ChainSpec, args: &Args) -> Outcome {
    let out = args.out.clone().unwrap_or_else(|| default_out(file));
    let files = ["summary.json", "trajectory.csv", "theta.svg", "tip.svg", "torque.svg"];
    prepare_out(&out, &files, args.force)?;
    budget(&spec.resources(), args)?;
    let r = spec.run_with_limit(limit(args)).map_err(|e| Failure::Run(e.to_string()))?;
    let summary = report::chain_summary(spec, &r);
    write_file(&out.join("summary.json"), serde_json::to_string_pretty(&summary).map_err(|e| Failure::Run(e.to_string()))?.as_bytes())?;
    let gain = report::chain_gain_in_force(spec, &r);
    let cols = report::chain_trajectory_columns(&r, spec, &gain);
    write_file(&out.join("trajectory.csv"), &report::columns_csv(&cols).map_err(Failure::Run)?)?;
    chain_plots(&out, spec, &r).map_err(Failure::Run)?;
    for w in &r.warnings {
        eprintln!("warning: {}: {w}", spec.name);
    }
    let m = &r.metrics;
    // One value per joint (per link for the vibration), as the one-link line prints its steps.
    let per = |v: &[f64], digits: usize| v.iter().map(|x| format!("{x:.digits$}")).collect::<Vec<_>>().join(" / ");
    eprintln!(
        "{}: settling {} s, overshoot {} %, vibration < 1 % after {} s, peak torque {} N m{}; written under {}",
        spec.name,
        per(&m.settling_time_s, 2),
        per(&m.overshoot_percent, 2),
        per(&m.vibration_decay_time_s, 2),
        per(&m.peak_torque_n_m, 3),
        r.gain_error.map_or(String::new(), |e| format!(", learned-gain error {e:.3e}")),
        out.display()
    );
    closed_loop_outcome(&spec.name, r.closed_loop_failure.as_deref(), spec.simulation.keep_going, &out)
}

/// Exit 1 on an unstable or limit-cycling closed loop (after the outputs are written) unless
/// `simulation.keep_going`, which makes it a warning.
fn closed_loop_outcome(name: &str, failure: Option<&str>, keep_going: bool, out: &Path) -> Outcome {
    match failure {
        Some(f) if !keep_going => Err(Failure::Run(format!(
            "{name}: {f}; the outputs are written under {} (set simulation.keep_going = true to exit 0)",
            out.display()
        ))),
        Some(f) => {
            eprintln!("warning: {name}: {f} (simulation.keep_going = true)");
            Ok(())
        }
        None => Ok(()),
    }
}

fn chain_plots(out: &Path, spec: &ChainSpec, r: &ChainRun) -> Result<(), String> {
    plot::register_font();
    plot::set_data_files(false);
    let t = &r.trajectory;
    let name = &spec.name;
    let mut events: Vec<(f64, String)> = spec.payload.iter().map(|p| (p.time_s, format!("m_p → {} kg", p.payload_kg))).collect();
    events.extend(spec.setpoints().iter().filter(|s| s.0 > 0.0).map(|s| (s.0, format!("θ_d → {:?}", s.1))));
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = spec.n();
    let labels: Vec<(String, String)> = (0..n).map(|i| (format!("θ{}", i + 1), format!("θ{}_d", i + 1))).collect();
    let mut series = vec![];
    for i in 0..n {
        series.push(Series { label: labels[i].0.clone(), x: &t.times, y: &t.theta[i] });
        series.push(Series { label: labels[i].1.clone(), x: &t.times, y: &t.theta_d[i] });
    }
    Figure::new(&format!("{name}: joint angles and setpoints"), "t [s]", "θ [rad]")
        .lines(&series)
        .events(&events)
        .draw(&out.join("theta.svg"))?;
    let tips: Vec<Vec<f64>> = t.tip.iter().map(|w| w.iter().map(|v| 1e3 * v).collect()).collect();
    let series: Vec<Series> = (0..n).map(|i| Series { label: format!("w{}(L{})", i + 1, i + 1), x: &t.times, y: &tips[i] }).collect();
    Figure::new(&format!("{name}: tip deflections"), "t [s]", "w [mm]").lines(&series).events(&events).draw(&out.join("tip.svg"))?;
    let mut series = vec![];
    for i in 0..n {
        series.push(Series { label: format!("τ{}", i + 1), x: &t.times, y: &t.torque[i] });
        series.push(Series { label: format!("τ{}ᶠ", i + 1), x: &t.times, y: &t.torque_fast[i] });
    }
    Figure::new(&format!("{name}: joint torques"), "t [s]", "torque [N m]").lines(&series).events(&events).draw(&out.join("torque.svg"))?;
    Ok(())
}

fn plots(out: &Path, spec: &ScenarioSpec, r: &ScenarioRun) -> Result<(), String> {
    plot::register_font();
    plot::set_data_files(false);
    let t = &r.trajectory;
    let name = &spec.name;
    // Payload changes and setpoint steps as labelled vertical markers.
    let mut events: Vec<(f64, String)> = spec.payload.iter().map(|p| (p.time_s, format!("m_p → {} kg", p.payload_kg))).collect();
    events.extend(spec.setpoint.iter().filter(|s| s.time_s > 0.0).map(|s| (s.time_s, format!("θ_d → {}", s.theta_rad))));
    events.extend(r.detections.iter().map(|t| (*t, "change detected".to_string())));
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    Figure::new(&format!("{name}: θ and θ_d"), "t [s]", "θ [rad]")
        .lines(&[Series { label: "θ".into(), x: &t.times, y: &t.theta }, Series { label: "θ_d".into(), x: &t.times, y: &t.theta_d }])
        .events(&events)
        .draw(&out.join("theta.svg"))?;
    let tip_mm: Vec<f64> = t.tip.iter().map(|v| 1e3 * v).collect();
    Figure::new(&format!("{name}: tip deflection"), "t [s]", "w(L) [mm]")
        .lines(&[Series { label: "w(L)".into(), x: &t.times, y: &tip_mm }])
        .events(&events)
        .draw(&out.join("tip.svg"))?;
    Figure::new(&format!("{name}: hub torque"), "t [s]", "torque [N m]")
        .lines(&[
            Series { label: "τ".into(), x: &t.times, y: &t.torque },
            Series { label: "τˢ".into(), x: &t.times, y: &t.torque_slow },
            Series { label: "τᶠ".into(), x: &t.times, y: &t.torque_fast },
        ])
        .events(&events)
        .draw(&out.join("torque.svg"))?;
    let gain_path = out.join("gain.svg");
    if t.gain.iter().all(Option::is_some) {
        let k1: Vec<f64> = t.gain.iter().map(|g| g.map_or(f64::NAN, |g| g[0])).collect();
        let k2: Vec<f64> = t.gain.iter().map(|g| g.map_or(f64::NAN, |g| g[1])).collect();
        // The LQR gain of the payload in force, for comparison (one CARE per distinct payload).
        // A reference that cannot be computed is an error, never a NaN curve.
        let mut cache: Vec<(f64, [f64; 2])> = vec![];
        let mut lqr = |p: f64| -> Result<[f64; 2], String> {
            if let Some((_, k)) = cache.iter().find(|(q, _)| *q == p) {
                return Ok(*k);
            }
            let arm = flex_model::ArmConfig { payload_kg: p, ..spec.arm.clone() };
            let k = composite::lqr_gain(&arm, spec.controller.weights())
                .map_err(|e| format!("gain.svg: the LQR reference at the payload {p} kg: {e}"))?;
            cache.push((p, k));
            Ok(k)
        };
        let lqr_k: Vec<[f64; 2]> = t.payload_kg.iter().map(|&p| lqr(p)).collect::<Result<_, _>>()?;
        let l1: Vec<f64> = lqr_k.iter().map(|k| k[0]).collect();
        let l2: Vec<f64> = lqr_k.iter().map(|k| k[1]).collect();
        Figure::new(&format!("{name}: slow gain in force vs the LQR gain of the payload in force"), "t [s]", "gain")
            .lines(&[
                Series { label: "K1 in force".into(), x: &t.times, y: &k1 },
                Series { label: "K2 in force".into(), x: &t.times, y: &k2 },
            ])
            .reference(Series { label: "K1 LQR".into(), x: &t.times, y: &l1 }, 0)
            .reference(Series { label: "K2 LQR".into(), x: &t.times, y: &l2 }, 1)
            .events(&events)
            .draw(&gain_path)?;
    } else if gain_path.exists() {
        std::fs::remove_file(&gain_path).map_err(|e| format!("{}: {e}", gain_path.display()))?;
    }
    Ok(())
}

fn sweep_cmd(file: &Path, args: &Args) -> Outcome {
    use rayon::prelude::*;
    let text = read(file)?;
    let dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
    let load_base = |rel: &str| scenario_file::load_any(&dir.join(rel));
    let sw = sweep::parse_sweep(&file.display().to_string(), &text, &load_base)?;
    let out = args.out.clone().unwrap_or_else(|| default_out(file));
    let (shard, of) = args.shard.unwrap_or((1, 1));
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    budget(&sw.budget(of, jobs), args)?;
    let header = sweep_header(&sw);
    let progress = out.join(PROGRESS_FILE);
    // Rows finished by an interrupted run of the same sweep (with --resume), kept as they are.
    let done: Vec<Vec<String>> = if args.resume {
        if !out.is_dir() {
            return Err(usage(format!("--resume: {} is not a folder of an interrupted sweep", out.display())));
        }
        if !progress.exists() && out.join("sweep.csv").exists() {
            return Err(usage(format!(
                "--resume: {} holds a finished sweep (sweep.csv, no {PROGRESS_FILE}): nothing to resume; pass --force to run it again",
                out.display()
            )));
        }
        read_progress(&progress, &sw.id(), args.shard, &header)?
    } else {
        prepare_out(&out, &["sweep.csv", "sweep_summary.json", PROGRESS_FILE], args.force)?;
        vec![]
    };
    let finished: std::collections::HashSet<usize> = done.iter().filter_map(|r| r[0].parse().ok()).collect();
    let indices: Vec<usize> = (0..sw.len()).filter(|i| i % of == shard - 1 && !finished.contains(i)).collect();
    let writer = std::sync::Mutex::new(open_progress(&progress, &sw.id(), args.shard, &header, args.resume)?);
    let bar = flexarm::progress_bar(indices.len() as u64);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build().map_err(|e| Failure::Run(e.to_string()))?;
    let start = std::time::Instant::now();
    // Each finished row is appended to the progress file at once (flushed), so that an
    // interrupted sweep keeps every row it finished; a point that panics is its row's error.
    let new_rows: Vec<Result<Vec<String>, String>> = pool.install(|| {
        indices
            .par_iter()
            .map(|&i| {
                let row = sweep::run_point(&sw.point(i));
                let written = writer.lock().map_err(|_| "progress file lock".to_string()).and_then(|mut w| {
                    w.write_record(&row)
                        .and_then(|()| w.flush().map_err(csv::Error::from))
                        .map_err(|e| format!("{}: {e}", progress.display()))
                });
                bar.inc(1);
                written.map(|()| row)
            })
            .collect()
    });
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let mut rows = done;
    for r in new_rows {
        rows.push(r.map_err(Failure::Run)?);
    }
    rows.sort_by_key(|r| r[0].parse::<usize>().unwrap_or(usize::MAX));
    write_sweep(&out, &sw.name, &sw.id(), sw.len(), &header, &rows, args.shard)?;
    std::fs::remove_file(&progress).map_err(|e| Failure::Run(format!("{}: {e}", progress.display())))?;
    let errors = rows.iter().filter(|r| r.last().is_some_and(|e| !e.is_empty())).count();
    eprintln!(
        "sweep {}: {} of {} points{}{} in {:.1} s ({:.1} points/s), {} with errors; written under {}",
        sw.name,
        rows.len(),
        sw.len(),
        args.shard.map_or(String::new(), |(i, n)| format!(" (shard {i}/{n})")),
        if finished.is_empty() { String::new() } else { format!(", {} resumed", finished.len()) },
        wall,
        indices.len() as f64 / wall.max(1e-9),
        errors,
        out.display()
    );
    Ok(())
}

/// The rows of a sweep as they finish, in the order they finish; removed once `sweep.csv` and
/// `sweep_summary.json` are written. `--resume` reads it back.
const PROGRESS_FILE: &str = "sweep.progress.csv";

/// The progress file's first line: which sweep (and shard) its rows belong to.
fn progress_tag(id: &str, shard: Option<(usize, usize)>) -> String {
    let (i, n) = shard.unwrap_or((1, 1));
    format!("# flexarm sweep progress: sweep_id {id}, shard {i}/{n}")
}

/// Opens the progress file: a new one with its tag and header, or (resuming) the old one for
/// appending, cut after its last whole row (a run killed while writing leaves half a row).
fn open_progress(
    path: &Path,
    id: &str,
    shard: Option<(usize, usize)>,
    header: &[String],
    resume: bool,
) -> Result<csv::Writer<std::fs::File>, Failure> {
    let fail = |e: std::io::Error| Failure::Run(format!("{}: {e}", path.display()));
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(fail)?;
    }
    if resume && path.exists() {
        let bytes = std::fs::read(path).map_err(fail)?;
        let keep = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |k| k + 1);
        let f = std::fs::OpenOptions::new().write(true).open(path).map_err(fail)?;
        f.set_len(keep as u64).map_err(fail)?;
        let f = std::fs::OpenOptions::new().append(true).open(path).map_err(fail)?;
        return Ok(csv::WriterBuilder::new().has_headers(false).from_writer(f));
    }
    let mut f = std::fs::File::create(path).map_err(fail)?;
    writeln!(f, "{}", progress_tag(id, shard)).map_err(fail)?;
    let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(f);
    w.write_record(header)
        .and_then(|()| w.flush().map_err(csv::Error::from))
        .map_err(|e| Failure::Run(format!("{}: {e}", path.display())))?;
    Ok(w)
}

/// The whole rows of an interrupted run of this sweep (same id, shard and header); none if it
/// never started one.
fn read_progress(path: &Path, id: &str, shard: Option<(usize, usize)>, header: &[String]) -> Result<Vec<Vec<String>>, Failure> {
    if !path.exists() {
        return Ok(vec![]);
    }
    let text = read(path)?;
    let tag = progress_tag(id, shard);
    let (first, rest) = text.split_once('\n').unwrap_or((text.as_str(), ""));
    if first != tag {
        return Err(Failure::Usage(format!(
            "{}: found `{first}`, expected `{tag}`: --resume completes the same sweep file and shard that wrote it",
            path.display()
        )));
    }
    // Only whole rows: up to the last newline.
    let whole = &rest[..rest.rfind('\n').map_or(0, |k| k + 1)];
    let mut rdr = csv::ReaderBuilder::new().has_headers(true).from_reader(whole.as_bytes());
    let h: Vec<String> = rdr.headers().map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?.iter().map(String::from).collect();
    if h != header {
        return Err(Failure::Usage(format!("{}: header differs from this sweep's", path.display())));
    }
    let mut rows = vec![];
    let mut seen = std::collections::HashSet::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?;
        let row: Vec<String> = rec.iter().map(String::from).collect();
        if row.len() != header.len() {
            return Err(Failure::Usage(format!("{}: a row of {} cells, expected {}", path.display(), row.len(), header.len())));
        }
        if let Some(i) = row[0].parse::<usize>().ok().filter(|i| seen.insert(*i)) {
            let _ = i;
            rows.push(row);
        }
    }
    Ok(rows)
}

fn sweep_header(sw: &Sweep) -> Vec<String> {
    let mut h = vec!["index".to_string(), "seed".into()];
    h.extend(sw.keys());
    h.extend(sw.metric_columns());
    h
}

/// Writes `sweep.csv` and `sweep_summary.json`.
fn write_sweep(
    out: &Path,
    name: &str,
    id: &str,
    points: usize,
    header: &[String],
    rows: &[Vec<String>],
    shard: Option<(usize, usize)>,
) -> Outcome {
    let mut summary = report::sweep_summary(name, points, header, rows, shard);
    summary["sweep_id"] = Value::String(id.to_string());
    write_file(&out.join("sweep.csv"), &report::sweep_csv(header, rows).map_err(Failure::Run)?)?;
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Failure::Run(e.to_string()))?;
    write_file(&out.join("sweep_summary.json"), format!("{text}\n").as_bytes())
}

fn merge(args: &Args) -> Outcome {
    let Some(out) = args.out.clone() else { return Err(usage("`merge` needs --out DIR")) };
    if args.files.is_empty() {
        return Err(usage("`merge` needs the shard folders: flexarm merge DIR... --out DIR"));
    }
    let mut header: Option<Vec<String>> = None;
    let mut meta: Option<(String, usize)> = None;
    let mut rows: Vec<(usize, Vec<String>)> = vec![];
    for dir in &args.files {
        let summary_path = dir.join("sweep_summary.json");
        let s: Value = serde_json::from_str(&read(&summary_path)?)
            .map_err(|e| Failure::Usage(format!("{}: not a sweep summary: {e}", summary_path.display())))?;
        let field = |key: &str| -> Result<&str, Failure> {
            s[key]
                .as_str()
                .ok_or_else(|| Failure::Usage(format!("{}: no `{key}` (a string), not a flexarm sweep summary", summary_path.display())))
        };
        let name = format!("{}\u{0}{}", field("name")?, field("sweep_id")?);
        let points = s["points"].as_u64().ok_or_else(|| Failure::Usage(format!("{}: no `points`", summary_path.display())))? as usize;
        match &meta {
            None => meta = Some((name, points)),
            Some(m) if *m != (name.clone(), points) => {
                return Err(Failure::Usage(format!(
                    "{}: sweep `{name}` of {points} points, expected the same sweep as the first shard (`{}` of {} points)",
                    summary_path.display(),
                    m.0,
                    m.1
                )));
            }
            Some(_) => {}
        }
        let csv_path = dir.join("sweep.csv");
        let mut rdr = csv::Reader::from_path(&csv_path).map_err(|e| Failure::Usage(format!("{}: {e}", csv_path.display())))?;
        let h: Vec<String> =
            rdr.headers().map_err(|e| Failure::Usage(format!("{}: {e}", csv_path.display())))?.iter().map(String::from).collect();
        match &header {
            None => header = Some(h),
            Some(first) if *first != h => {
                return Err(Failure::Usage(format!("{}: header differs from the first shard's", csv_path.display())));
            }
            Some(_) => {}
        }
        for rec in rdr.records() {
            let rec = rec.map_err(|e| Failure::Usage(format!("{}: {e}", csv_path.display())))?;
            let idx = rec
                .get(0)
                .and_then(|v| v.parse::<usize>().ok())
                .ok_or_else(|| Failure::Usage(format!("{}: a row without an index", csv_path.display())))?;
            rows.push((idx, rec.iter().map(String::from).collect()));
        }
    }
    let (Some(header), Some((name, points))) = (header, meta) else { return Err(usage("no shard read")) };
    if header.len() < 2 || header[..2] != ["index", "seed"] || sweep::metric_start(&header).is_none() {
        return Err(Failure::Usage(format!("{}: not the header of a flexarm sweep.csv", args.files[0].join("sweep.csv").display())));
    }
    if rows.iter().any(|r| r.1.len() != header.len()) {
        return Err(Failure::Usage("a row of a shard's sweep.csv does not have the header's width".into()));
    }
    rows.sort_by_key(|r| r.0);
    if let Some(w) = rows.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(Failure::Run(format!("point {} appears in two shards", w[0].0)));
    }
    // Sorted and distinct: complete exactly when the k-th row has index k.
    if let Some(k) =
        (0..rows.len().min(points)).find(|&k| rows[k].0 != k).or_else(|| (rows.len() != points).then_some(rows.len().min(points)))
    {
        return Err(Failure::Run(format!(
            "{} rows for {points} points, point {k} missing or out of range: merge every shard of one sweep",
            rows.len()
        )));
    }
    prepare_out(&out, &["sweep.csv", "sweep_summary.json"], args.force)?;
    let rows: Vec<Vec<String>> = rows.into_iter().map(|r| r.1).collect();
    let (name, id) = name.split_once('\u{0}').unwrap_or((name.as_str(), ""));
    write_sweep(&out, name, id, points, &header, &rows, None)?;
    eprintln!("merged {} shards, {points} points, under {}", args.files.len(), out.display());
    Ok(())
}
