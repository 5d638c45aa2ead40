//! The one integration-test binary of flexarm. Modules mirror the crates (adp's own tests, CAREX,
//! Kleinman, RADP vs Kleinman and Jiang & Jiang, live in `crates/adp/tests/` so that a mutant of
//! adp is judged by rebuilding adp alone; likewise sp-decompose's Schur identity, spectra, state maps and
//! Tikhonov slopes in `crates/sp-decompose/tests/`, and composite's own in
//! `crates/composite/tests/`):
//!
//! - `flex_model`: modal data against published values, Rayleigh-Ritz bounds, energy, errors.
//! - `composite`: learned gains vs LQR, closed-loop limits, the paper's variant failing.
//! - `smc`: the literal law cancelling τ^s, spectra, reaching, chattering, errors.
//! - `varying`: grasp/release with online re-learning, typed errors.
//! - `fuzz`: every public entry point and the JSON examples on arbitrary shapes and values;
//!   `fuzz_runs`: scenarios (one link with every table, the observer and truth plants, two
//!   links) and sweeps with one key set arbitrarily, run and their results checked.
//! - `cli`: scenario files and the `flexarm` binary (located errors, shards, outputs).
//! - `robustness`: issue 27's cases through the binary (no panic, no hang, no exhausted memory,
//!   nothing computed lost), the command line and `merge` fuzzed as processes, resumed sweeps.
//! - `observer`, `fe_beam`, `two_link`: the observer, the finite-element truth, two links.
//! - `own_arm`: three arms unlike the default on settings derived from the arm (the README table).
#![allow(non_snake_case, missing_docs)]

mod cli;
mod common;
mod composite;
mod fe_beam;
mod flex_model;
mod fuzz;
mod fuzz_runs;
mod keys;
mod observer;
mod own_arm;
mod readme;
mod robustness;
mod smc;
mod two_link;
mod varying;
