//! Shared helpers of the integration tests: reference data loading.

use serde_json::Value;
use std::path::PathBuf;

/// Loads `tests/data/<name>` as JSON.
pub fn load(name: &str) -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// A JSON array of numbers as a Vec.
pub fn vec_f64(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// A JSON list of rows as a row-major Vec plus (rows, cols).
pub fn mat_f64(v: &Value) -> (Vec<f64>, usize, usize) {
    let rows = v.as_array().unwrap();
    let r = rows.len();
    let c = rows.first().map_or(0, |row| row.as_array().unwrap().len());
    (rows.iter().flat_map(vec_f64).collect(), r, c)
}
