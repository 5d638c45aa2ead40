//! Reference-data loading for adp's own tests. The data sit in the workspace's `tests/data/`
//! (one copy, shared with the root tests and the benches; their sources are named in
//! `tests/data/README.md`).

use serde_json::Value;
use std::path::PathBuf;

/// The workspace's `tests/data/`.
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data")
}

/// Loads `tests/data/<name>` as JSON.
pub fn load(name: &str) -> Value {
    let path = data_dir().join(name);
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
