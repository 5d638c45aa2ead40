//! `cargo run --release -p adp --example solve_care -- CASE.json`
//!
//! Reads a CARE case in the format of `tests/data/care/*.json` (row-major A, B, Q, R; optional
//! X_ref) and prints, as JSON, X, K, the relative and normalised residuals, the closed-loop
//! maximum real part, the error against X_ref when given, and the solve time.
#![allow(clippy::print_stdout, missing_docs)]

mod common;

use adp::care;
use common::{matrix, run_main, to_rows};
use serde_json::json;

fn main() {
    run_main("solve_care CASE.json", |case| {
        let (a, b, q, r) = (matrix(case, "A")?, matrix(case, "B")?, matrix(case, "Q")?, matrix(case, "R")?);
        let start = std::time::Instant::now();
        let sol = care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).map_err(|e| e.to_string())?;
        let seconds = start.elapsed().as_secs_f64();
        // X_ref is optional; when given it must be n × n.
        let err = match case.get("X_ref") {
            None => None,
            Some(_) => {
                let x = matrix(case, "X_ref")?;
                if (x.nrows(), x.ncols()) != (sol.X.nrows(), sol.X.ncols()) {
                    return Err(format!("`X_ref` is {} × {}, expected {n} × {n}", x.nrows(), x.ncols(), n = sol.X.nrows()));
                }
                if !(x.norm_l2() > 0.0) {
                    return Err("`X_ref` is zero: no relative error".into());
                }
                Some((&sol.X - &x).norm_l2() / x.norm_l2())
            }
        };
        Ok(json!({
            "name": case["name"],
            "X": to_rows(&sol.X),
            "K": to_rows(&sol.K),
            "relative_residual": sol.relative_residual,
            "normalised_residual": sol.normalised_residual,
            "closed_loop_max_real": sol.closed_loop_max_real,
            "subspace_condition": sol.subspace_condition,
            "forward_error_estimate": sol.forward_error,
            "sign_converged": sol.sign_converged,
            "sign_iterations": sol.sign_iterations,
            "newton_steps": sol.newton_steps,
            "twofold_steps": sol.twofold_steps,
            "relative_error_vs_X_ref": err,
            "solve_time_s": seconds,
        }))
    });
}
