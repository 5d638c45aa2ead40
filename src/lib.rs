//! # flexarm
//!
//! Learning control of flexible manipulators with varying loads: the composite RADP +
//! sliding-mode method of *Learning Control for Flexible Manipulators with Varying Loads*
//! (Electronics 2022, 11(6), 956), with the paper's errors corrected (see DESIGN.md §9).
//!
//! This facade re-exports the layered crates:
//! [`flex_model`] → [`sp_decompose`] → [`adp`] (slow) / [`smc`] (fast) → [`composite`],
//! and holds the front end that the `flexarm` binary and `cargo xtask` share: scenario and
//! sweep files ([`scenario_file`], [`sweep`]) and plots ([`plot`]). Unlike the five library
//! crates, the front end writes files.

pub use adp;
pub use composite;
pub use flex_model;
pub use smc;
pub use sp_decompose;

pub mod plot;
pub mod report;
pub mod scenario_file;
pub mod sweep;

/// A progress bar of `len` steps on an interactive stderr, hidden otherwise (a pipe or a CI log
/// gets no control characters): the one bar of the `flexarm` binary and `cargo xtask`.
pub fn progress_bar(len: u64) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    let bar = indicatif::ProgressBar::new(len);
    if std::io::stderr().is_terminal() {
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} points, {per_sec}, eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
    } else {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar
}
