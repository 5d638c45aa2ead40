#![doc = include_str!("../README.md")]
//!
//! ## In detail
//!
//! Sliding-mode control for a fast subsystem dx/dξ = A x + B u + f_d (the paper's section 3.2,
//! eqs. (30)-(34); DESIGN.md §6). `smc` knows nothing of flexible arms.
//!
//! - [`SlidingSurface`]: s = Gx (G a row vector);
//! - [`Switching`]: sgn, sat(s/Φ), tanh(s/Φ);
//! - [`PaperLaw`]: the literal law (32), u = −(GB)⁻¹[GAx + (η + G·F) sw(s)], kept for comparison;
//! - [`ReachingLaw`]: the corrected default, u = −(GB)⁻¹(η + G·F) sw(s) (no GAx term, so it
//!   vanishes on the slow manifold x = 0 and does not cancel the slow control);
//! - [`SuperTwisting`]: a chattering-free second-order law with Levant's gain condition checked;
//! - [`chattering`]: total variation, peak and high-frequency power share of a control signal.
//!
//! Errata (DESIGN.md §9 items 6, 7, 9): eq. (32) cancels τ^s in the composite loop because x^f
//! contains z^s ∝ τ^s; the paper's G = [0 0 0.5 1] weights velocities only, so its sliding
//! motion has zero eigenvalues; the Lyapunov function of (33) should be V = ½s²; G and F are
//! reused symbols (here: `sliding vector` and `disturbance bound`).

#![allow(non_snake_case)]

pub mod chattering;
mod error;
mod laws;
pub mod multi;

pub use error::SmcError;
pub use laws::{PaperLaw, ReachingLaw, SlidingSurface, SuperTwisting, Switching, sliding_motion_eigenvalues};
pub use multi::{MultiReachingLaw, MultiSuperTwisting, MultiSurface};
