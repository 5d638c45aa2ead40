//! The one integration-test binary of flexarm. Modules mirror the crates (adp's own tests, CAREX,
//! Kleinman, RADP vs Kleinman and Jiang & Jiang, live in `crates/adp/tests/` so that a mutant of
//! adp is judged by rebuilding adp alone):
//!
//! - `flex_model`: modal data against published values, Rayleigh-Ritz bounds, energy, errors.
//! - `sp_decompose`: Schur identity, spectra, state maps, Tikhonov slopes.
//! - `composite`: learned gains vs LQR, closed-loop limits, the paper's variant failing.
//! - `smc`: the literal law cancelling τ^s, spectra, reaching, chattering, errors.
//! - `varying`: grasp/release with online re-learning, typed errors.
//! - `fuzz`: every public entry point and the JSON examples on arbitrary shapes and values.
//! - `cli`: scenario files and the `flexarm` binary (located errors, shards, outputs).
#![allow(non_snake_case, missing_docs)]

mod cli;
mod common;
mod composite;
mod fe_beam;
mod flex_model;
mod fuzz;
mod observer;
mod readme;
mod smc;
mod sp_decompose;
mod two_link;
mod varying;
