//! `cargo xtask COMMAND [OPTIONS]`, one command per file of the library:
//!
//! - `figures [--out DIR] [--quick] [--no-data] [--studies]`: the paper's figures, Table 1 and
//!   `summary.json` (default `target/figures/`); `--no-data` skips the CSV and PNG copies;
//!   `--studies` adds the imperfect-plant study and the full robustness sweep;
//! - `sweep [--out DIR] [--quick]`: the robustness sweep (`--quick`: its 4 corners).

use std::path::PathBuf;

const USAGE: &str = "usage: cargo xtask figures [--out DIR] [--quick] [--no-data] [--studies]
       cargo xtask sweep [--out DIR] [--quick]
  --out DIR   output folder (default target/figures)
  --quick     short horizons (figures: the test suite's mode; sweep: the 4 corners of the plane)
  --no-data   figures only: SVG, tables and summary (no CSV, no PNG), as in docs/figures
  --studies   figures only: also the imperfect-plant study and the full robustness sweep (~3 min)";

#[derive(Debug)]
enum Command {
    Figures,
    Sweep,
}

#[derive(Debug)]
struct Args {
    command: Command,
    out: PathBuf,
    quick: bool,
    data_files: bool,
    studies: bool,
}

fn parse() -> Result<Args, lexopt::Error> {
    use lexopt::prelude::*;
    let mut parser = lexopt::Parser::from_env();
    let (mut command, mut out, mut quick, mut data_files, mut studies) = (None, PathBuf::from("target/figures"), false, true, false);
    while let Some(arg) = parser.next()? {
        match arg {
            Long("out") => out = parser.value()?.into(),
            Long("quick") => quick = true,
            Long("no-data") => data_files = false,
            Long("studies") => studies = true,
            Long("help") | Short('h') => {
                eprintln!("{USAGE}");
                std::process::exit(0);
            }
            Value(v) if command.is_none() => {
                command = Some(match v.to_string_lossy().as_ref() {
                    "figures" => Command::Figures,
                    "sweep" => Command::Sweep,
                    other => return Err(format!("unknown command `{other}` (expected `figures` or `sweep`)").into()),
                })
            }
            _ => return Err(arg.unexpected()),
        }
    }
    let command = command.ok_or_else(|| lexopt::Error::from("expected the `figures` or `sweep` command"))?;
    if matches!(command, Command::Sweep) && (!data_files || studies) {
        return Err("`--no-data` and `--studies` apply to `figures` only".into());
    }
    Ok(Args { command, out, quick, data_files, studies })
}

fn main() {
    let args = parse().unwrap_or_else(|err| {
        eprintln!("error: {err}\n{USAGE}");
        std::process::exit(2);
    });
    let start = std::time::Instant::now();
    let result = match args.command {
        Command::Sweep => xtask::full_sweep(&args.out, args.quick).map(|s| {
            eprintln!(
                "sweep: {} runs, {} typed errors, {:.1} % meeting the limits, max gain error {:.3e}, wall time {:.1} s; written under {}",
                s["runs"],
                s["errors"],
                100.0 * s["share_meeting_limits"].as_f64().unwrap_or(f64::NAN),
                s["max_gain_error"].as_f64().unwrap_or(f64::NAN),
                s["wall_time_s"].as_f64().unwrap_or(f64::NAN),
                args.out.display()
            )
        }),
        Command::Figures => {
            xtask::figures(&args.out, xtask::FigureOptions { quick: args.quick, data_files: args.data_files, studies: args.studies })
                .map(|files| eprintln!("wrote {files} files under {} in {:.2} s", args.out.display(), start.elapsed().as_secs_f64()))
        }
    };
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
