//! The one integration-test binary of flexarm. Modules mirror the crates:
//!
//! - `flex_model`: modal data against published values, Rayleigh-Ritz bounds, energy, errors.
#![allow(non_snake_case, missing_docs)]

mod common;
mod flex_model;
