//! `cargo xtask figures [--out DIR] [--quick]`: writes the paper's figures, Table 1 and
//! `summary.json` (default `target/figures/`). `--no-data` skips the CSV and PNG copies.

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut out = std::path::PathBuf::from("target/figures");
    let mut quick = false;
    let mut data_files = true;
    let mut cmd = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = it.next().map(Into::into).unwrap_or_else(|| usage("--out needs a directory")),
            "--quick" => quick = true,
            "--no-data" => data_files = false,
            "figures" => cmd = Some("figures"),
            "sweep" => cmd = Some("sweep"),
            other => usage(&format!("unknown argument `{other}`")),
        }
    }
    if cmd == Some("sweep") {
        match xtask::full_sweep(&out) {
            Ok(s) => eprintln!(
                "sweep: {} runs, {} typed errors, {:.1} % meeting the limits, max gain error {:.3e}, wall time {:.1} s; written under {}",
                s["runs"],
                s["errors"],
                100.0 * s["share_meeting_limits"].as_f64().unwrap_or(f64::NAN),
                s["max_gain_error"].as_f64().unwrap_or(f64::NAN),
                s["wall_time_s"].as_f64().unwrap_or(f64::NAN),
                out.display()
            ),
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        }
        return;
    }
    if cmd != Some("figures") {
        usage("expected the `figures` or `sweep` command");
    }
    let start = std::time::Instant::now();
    match xtask::figures(&out, xtask::FigureOptions { quick, data_files }) {
        Ok(files) => eprintln!("wrote {} files under {} in {:.2} s", files, out.display(), start.elapsed().as_secs_f64()),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}

fn usage(msg: &str) -> ! {
    eprintln!(
        "error: {msg}\nusage: cargo xtask figures [--out DIR] [--quick] [--no-data]\n       cargo xtask sweep [--out DIR]   (the full robustness sweep, 180 runs)\n  --out DIR   output folder (default target/figures)\n  --quick     short horizons (the test suite's mode)\n  --no-data   SVG, tables and summary only (no CSV, no PNG): for docs/figures"
    );
    std::process::exit(2);
}
