#![doc = include_str!("../README.md")]
//!
//! ## In detail
//!
//! Model-based and data-driven optimal control for linear systems ẋ = Ax + Bu with cost
//! ∫xᵀQx + uᵀRu (the paper's section 3.1, eqs. (12)-(29); DESIGN.md §5), on faer:
//!
//! - [`lyap()`]: AᵀP + PA + Q = 0;
//! - [`care()`]: the stabilising solution of AᵀX + XA − XBR⁻¹BᵀX + Q = 0 (eq. (14)), refined
//!   near the imaginary axis with a residual in twice the working precision ([`care_with`] and
//!   [`CareOptions`] set when);
//! - [`care_general`]: the CARE with a descriptor E and a cross term S (scipy's conventions);
//! - [`dare()`], [`dare_with`]: the discrete-time equation, with E and S, by structured doubling
//!   and Newton (Hewer) refinement, with forward-error and reciprocal-condition estimates;
//! - [`hewer()`]: Hewer's iteration, the discrete-time Kleinman, from a Schur-stabilising K_0;
//! - [`kleinman()`]: Kleinman's iteration (19)-(20) from a stabilising K_0;
//! - [`radp`]: the data-driven off-policy RADP of Jiang & Jiang (Automatica 48 (2012)
//!   2699-2704), which learns the same iterates from trajectory data with no knowledge of A, B,
//!   solved by column-pivoted QR (never the normal equations (28) of the paper).
//!
//! `adp` knows nothing of flexible arms. Matrices are faer [`faer::Mat`]; gains are m×n with
//! u = −Kx.
//!
//! Errata of the paper handled here (DESIGN.md §9): the factor 2 on the off-diagonal entries of
//! P̂ (eq. (27)); I_xu must integrate the *total* applied input; zero exploration makes the
//! data rank-deficient ([`AdpError::InsufficientExcitation`]); the normal equations (28).

#![allow(non_snake_case)]

mod care;
mod check;
mod condition;
#[cfg(feature = "bench-internals")]
#[doc(hidden)]
pub mod cutoffs;
mod dare;
mod error;
mod general;
mod kernels;
mod kleinman;
mod lyap;
pub mod radp;
mod sign;

pub use care::{CareOptions, CareSolution, RESIDUAL_BOUND_PER_N_EPS, care, care_with};
pub use dare::{DARE_RESIDUAL_BOUND_PER_N_EPS, DareOptions, DareSolution, dare, dare_with};
pub use error::AdpError;
pub use general::care_general;
pub use kleinman::{KleinmanOptions, KleinmanResult, hewer, kleinman};
pub use lyap::{LyapSolution, MAX_KRONECKER_N, lyap, lyap_residual};

/// Converts a row-major slice to a faer matrix.
///
/// # Panics
/// If `data.len() != rows * cols` (an internal invariant: callers pass sizes they computed).
#[track_caller]
pub fn mat_from_row_major(data: &[f64], rows: usize, cols: usize) -> faer::Mat<f64> {
    assert_eq!(data.len(), rows * cols, "row-major data length");
    faer::Mat::from_fn(rows, cols, |i, j| data[i * cols + j])
}
