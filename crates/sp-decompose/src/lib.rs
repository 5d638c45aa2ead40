#![doc = include_str!("../README.md")]
//!
//! ## In detail
//!
//! Singular-perturbation decomposition of the flexible arm (the paper's section 2, eqs. (2)-(9),
//! (11), (30); DESIGN.md §4): ε = 1/min eig(D), the slow (rigid) subsystem (A^s, B^s), the
//! quasi-steady deflection z^s of eq. (4), the fast (boundary-layer) subsystem (A^f, B^f) in fast
//! time ξ = t/√ε, the maps between the full state and (x^s, x^f), and the Tikhonov checks of
//! eq. (9).
//!
//! Erratum (DESIGN.md §9 item 8): eq. (9) states q = ε(z^s + z^f) + O(ε), which says little since
//! q itself is O(ε); [`tikhonov`] reports the error relative to max|q| as well.

#![allow(non_snake_case)]

pub mod chain;
mod decomposition;
mod error;
mod tikhonov;

pub use chain::{ChainDecomposition, ChainTikhonovPoint, chain_tikhonov};
pub use decomposition::{Decomposition, FastSubsystem, SlowSubsystem};
pub use error::DecomposeError;
pub use tikhonov::{TikhonovOptions, TikhonovReport, TikhonovSweep, tikhonov, tikhonov_sweep};
