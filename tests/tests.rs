//! The one integration-test binary of flexarm. Modules mirror the crates:
//!
//! - `flex_model`: modal data against published values, Rayleigh-Ritz bounds, energy, errors.
//! - `adp`: CAREX, Kleinman closed forms and monotonicity, RADP vs Kleinman, Jiang & Jiang.
#![allow(non_snake_case, missing_docs)]

mod common;
mod adp;
mod flex_model;
