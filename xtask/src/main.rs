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
            other => usage(&format!("unknown argument `{other}`")),
        }
    }
    if cmd != Some("figures") {
        usage("expected the `figures` command");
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
        "error: {msg}\nusage: cargo xtask figures [--out DIR] [--quick] [--no-data]\n  --out DIR   output folder (default target/figures)\n  --quick     short horizons (the test suite's mode)\n  --no-data   SVG, tables and summary only (no CSV, no PNG): for docs/figures"
    );
    std::process::exit(2);
}
