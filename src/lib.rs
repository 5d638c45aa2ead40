//! # flexarm
//!
//! Learning control of flexible manipulators with varying loads: the composite RADP +
//! sliding-mode method of *Learning Control for Flexible Manipulators with Varying Loads*
//! (Electronics 2022, 11(6), 956), with the paper's errors corrected (see DESIGN.md §9).
//!
//! This facade re-exports the layered crates:
//! [`flex_model`] → [`sp_decompose`] → [`adp`] (slow) / [`smc`] (fast) → [`composite`].

pub use adp;
pub use composite;
pub use flex_model;
pub use smc;
pub use sp_decompose;
