//! `cargo xtask figures [--out DIR] [--quick]`: writes the paper's figures, Table 1 and
//! `summary.json` (default `target/figures/`).

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut out = std::path::PathBuf::from("target/figures");
    let mut quick = false;
    let mut cmd = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = it.next().map(Into::into).unwrap_or_else(|| usage("--out needs a directory")),
            "--quick" => quick = true,
            "figures" => cmd = Some("figures"),
            other => usage(&format!("unknown argument `{other}`")),
        }
    }
    if cmd != Some("figures") {
        usage("expected the `figures` command");
    }
    let start = std::time::Instant::now();
    match xtask::figures(&out, quick) {
        Ok(files) => eprintln!("wrote {} files under {} in {:.2} s", files, out.display(), start.elapsed().as_secs_f64()),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}

fn usage(msg: &str) -> ! {
    eprintln!("error: {msg}\nusage: cargo xtask figures [--out DIR] [--quick]");
    std::process::exit(2);
}
