//! The one integration-test binary of flexarm. Modules mirror the crates:
//!
//! - `flex_model`: modal data against published values, Rayleigh-Ritz bounds, energy, errors.
//! - `adp`: CAREX, Kleinman closed forms and monotonicity, RADP vs Kleinman, Jiang & Jiang.
//! - `sp_decompose`: Schur identity, spectra, state maps, Tikhonov slopes.
//! - `composite`: learned gains vs LQR, closed-loop limits, the paper's variant failing.
#![allow(non_snake_case, missing_docs)]

mod common;
mod composite;
mod adp;
mod flex_model;
mod sp_decompose;
