//! `cargo run --release -p adp --example radp_json -- PROBLEM.json`
//!
//! Reads a problem in the format of `tests/data/jiang_book_example_2_2.json` (plant A, B, weights
//! Q, R, K0, x0, `interval_s`, `n_intervals`, and an `exploration` block: sum of sines with a seed,
//! a count per channel, an amplitude and a frequency range), simulates the plant under
//! u = −K_0x + e with the RADP integrals carried exactly, learns by RADP, and prints every
//! iterate, the final P and K, rank and condition as JSON.
#![allow(clippy::print_stdout, missing_docs)]

use adp::KleinmanOptions;
use adp::radp::{RadpData, RadpOptions, SumOfSines, integrand_len, radp, write_integrand};
use common::{matrix, rows, run_main, to_rows, vector};
use flex_model::sim::{Integrand, LinearPlant, SimOptions, simulate_with_integrals};
use serde_json::{Value, json};

mod common;

struct Radp(usize, usize);
impl Integrand for Radp {
    fn n_integrals(&self) -> usize {
        integrand_len(self.0, self.1)
    }
    fn eval(&self, _t: f64, x: &[f64], u: &[f64], out: &mut [f64]) {
        write_integrand(x, u, out)
    }
}

fn main() {
    run_main("radp_json PROBLEM.json", |p| {
        let (a, n, _) = rows(p, "A")?;
        let (b, _, m) = rows(p, "B")?;
        let (q, r, k0) = (matrix(p, "Q")?, matrix(p, "R")?, matrix(p, "K0")?);
        if (k0.nrows(), k0.ncols()) != (m, n) {
            return Err(format!("`K0` is {} × {}, expected {m} × {n} (inputs × states)", k0.nrows(), k0.ncols()));
        }
        let x0 = vector(p, "x0")?;
        let num = |v: &Value, k: &str| v[k].as_f64().ok_or(format!("`{k}` missing"));
        let interval = num(p, "interval_s")?;
        let count = p["n_intervals"].as_u64().ok_or("`n_intervals` missing")? as usize;
        let ex = &p["exploration"];
        let e = SumOfSines::seeded(
            m,
            ex["terms_per_channel"].as_u64().ok_or("`terms_per_channel` missing")? as usize,
            num(ex, "amplitude_per_term")?,
            num(ex, "freq_min_rad_s")?,
            num(ex, "freq_max_rad_s")?,
            ex["seed"].as_u64().unwrap_or(0),
        );
        e.validate().map_err(|e| e.to_string())?;
        let plant = LinearPlant::new(&a, &b, n, m).map_err(|e| e.to_string())?;
        let mut ev = vec![0.0; m];
        let mut ctrl = |t: f64, x: &[f64], u: &mut [f64]| {
            // Validated above, with one entry of `ev` per channel; t is the simulator's (finite).
            e.eval(t, &mut ev).expect("a validated signal with m channels");
            for j in 0..m {
                u[j] = ev[j] - (0..n).map(|i| k0[(j, i)] * x[i]).sum::<f64>();
            }
        };
        let dt = (interval / 100.0).min(1e-4);
        let per = (interval / dt).round() as usize;
        let opts = SimOptions {
            sample_time_s: dt,
            horizon_s: interval * count as f64,
            record_every: per,
            divergence_limit: 1e12,
            ..Default::default()
        };
        let traj = simulate_with_integrals(&plant, &mut ctrl, Some(&Radp(n, m)), &x0, &opts).map_err(|e| e.to_string())?;
        let data = RadpData::from_integrals(n, m, &traj.states, &traj.integrals).map_err(|e| e.to_string())?;
        let options = RadpOptions { stop: KleinmanOptions { tolerance: 1e-8, max_iterations: 20 }, ..Default::default() };
        let start = std::time::Instant::now();
        let res = radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &options).map_err(|e| e.to_string())?;
        let seconds = start.elapsed().as_secs_f64();
        Ok(json!({
            "gains": res.iterates.gains.iter().map(to_rows).collect::<Vec<_>>(),
            "values": res.iterates.values.iter().map(to_rows).collect::<Vec<_>>(),
            "P": to_rows(res.P()),
            "K": to_rows(res.K()),
            "rank": res.rank,
            "required_rank": res.required_rank,
            "condition": res.condition,
            "scaled_condition": res.scaled_condition,
            "excitation_ratio": res.excitation_ratio,
            "residuals": res.residuals,
            "rows": res.n_rows,
            "solve_time_s": seconds,
        }))
    });
}
