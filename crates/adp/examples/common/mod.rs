//! What the JSON examples share: strict readers of row-major matrices and vectors, the JSON
//! form of a matrix, and the command-line shell (one file argument, JSON out, typed exit codes).
//! Each example uses a subset of it.
#![allow(dead_code)]

use adp::mat_from_row_major;
use serde_json::Value;

/// The row-major matrix `v[name]` (a list of equal-length rows of numbers): data, rows, columns.
pub fn rows(v: &Value, name: &str) -> Result<(Vec<f64>, usize, usize), String> {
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
    Ok((data, r, c))
}

/// [`rows`] as a faer matrix.
pub fn matrix(v: &Value, name: &str) -> Result<faer::Mat<f64>, String> {
    let (data, r, c) = rows(v, name)?;
    Ok(mat_from_row_major(&data, r, c))
}

/// The list of numbers `v[name]`.
pub fn vector(v: &Value, name: &str) -> Result<Vec<f64>, String> {
    let list = v[name].as_array().ok_or(format!("`{name}` missing or not a list"))?;
    list.iter().enumerate().map(|(i, x)| x.as_f64().ok_or(format!("`{name}` entry {i} is not a number"))).collect()
}

/// A matrix as a JSON list of rows.
pub fn to_rows(m: &faer::Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect()
}

/// Reads the JSON file named by the first argument, runs `work` on it and prints its result as
/// JSON; exits 2 on a missing argument and 1 on any error (printed to stderr).
pub fn run_main(usage: &str, work: impl FnOnce(&Value) -> Result<Value, String>) {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: {usage}");
        std::process::exit(2);
    };
    let result = std::fs::read_to_string(&path)
        .map_err(|e| format!("{path}: {e}"))
        .and_then(|text| serde_json::from_str::<Value>(&text).map_err(|e| format!("{path}: {e}")))
        .and_then(|input| work(&input));
    match result {
        Ok(v) => println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default()),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
