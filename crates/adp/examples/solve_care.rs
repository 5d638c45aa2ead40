//! `cargo run --release -p adp --example solve_care -- CASE.json`
//!
//! Reads a CARE case in the format of `tests/data/care/*.json` (row-major A, B, Q, R; optional
//! X_ref) and prints, as JSON, X, K, the relative and normalised residuals, the closed-loop
//! maximum real part, the error against X_ref when given, and the solve time.
#![allow(clippy::print_stdout, missing_docs)]

use adp::{care, mat_from_row_major};
use serde_json::{Value, json};

fn matrix(v: &Value, name: &str) -> Result<faer::Mat<f64>, String> {
    let rows = v[name].as_array().ok_or(format!("`{name}` missing or not a list of rows"))?;
    let r = rows.len();
    let c = rows.first().and_then(|x| x.as_array()).map_or(0, |x| x.len());
    let mut data = Vec::with_capacity(r * c);
    for (i, row) in rows.iter().enumerate() {
        let row = row.as_array().ok_or(format!("`{name}` row {i} is not a list"))?;
        if row.len() != c {
            return Err(format!("`{name}` row {i} has {} entries, expected {c}", row.len()));
        }
        for x in row {
            data.push(x.as_f64().ok_or(format!("`{name}` row {i} has a non-number"))?);
        }
    }
    Ok(mat_from_row_major(&data, r, c))
}

fn to_rows(m: &faer::Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect()
}

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: solve_care CASE.json");
        std::process::exit(2);
    };
    let run = || -> Result<Value, String> {
        let text = std::fs::read_to_string(&path).map_err(|e| format!("{path}: {e}"))?;
        let case: Value = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
        let (a, b, q, r) = (matrix(&case, "A")?, matrix(&case, "B")?, matrix(&case, "Q")?, matrix(&case, "R")?);
        let start = std::time::Instant::now();
        let sol = care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).map_err(|e| e.to_string())?;
        let seconds = start.elapsed().as_secs_f64();
        let err = matrix(&case, "X_ref").ok().map(|x| (&sol.X - &x).norm_l2() / x.norm_l2());
        Ok(json!({
            "name": case["name"],
            "X": to_rows(&sol.X),
            "K": to_rows(&sol.K),
            "relative_residual": sol.relative_residual,
            "normalised_residual": sol.normalised_residual,
            "closed_loop_max_real": sol.closed_loop_max_real,
            "subspace_condition": sol.subspace_condition,
            "relative_error_vs_X_ref": err,
            "solve_time_s": seconds,
        }))
    };
    match run() {
        Ok(v) => println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default()),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
