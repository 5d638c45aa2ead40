//! The commands of `cargo xtask` (DESIGN.md §8), one file each, and the only place besides the
//! `flexarm` binary that writes files:
//!
//! - [`figures`](mod@figures) (`figures.rs`): the paper's figures, Table 1, the varying-load, two-link and
//!   imperfect-plant figures ([`two_link`], [`imperfect`]) and `summary.json`;
//! - [`sweep`] (`sweep.rs`): the robustness sweep over payload, stiffness, hub inertia and noise;
//! - [`output`]: what a command wrote, counted from its folder.

use composite::spec::ScenarioSpec;

pub mod figures;
pub mod imperfect;
pub mod output;
#[cfg(test)]
mod svg_check;
pub mod sweep;
pub mod two_link;

pub use figures::{FigureOptions, VARYING, figures, varying_comparison};
pub use sweep::{SweepRow, full_sweep, run_sweep, write_sweep};
fn e<E: std::fmt::Display>(err: E) -> String {
    err.to_string()
}

/// The shipped scenario files the paper's runs are defined by (read at compile time, so that
/// `cargo xtask figures` works from any folder).
const SCENARIOS: [(&str, &str); 7] = [
    ("paper_m0.toml", include_str!("../../scenarios/paper_m0.toml")),
    ("paper_m0.1.toml", include_str!("../../scenarios/paper_m0.1.toml")),
    ("paper_m0.2.toml", include_str!("../../scenarios/paper_m0.2.toml")),
    ("grasp_release.toml", include_str!("../../scenarios/grasp_release.toml")),
    ("grasp_release_noisy.toml", include_str!("../../scenarios/grasp_release_noisy.toml")),
    ("multi_step.toml", include_str!("../../scenarios/multi_step.toml")),
    ("payload_ramp.toml", include_str!("../../scenarios/payload_ramp.toml")),
];

/// A shipped scenario by file name.
fn shipped(name: &str) -> Result<ScenarioSpec, String> {
    let (file, text) = SCENARIOS.iter().find(|(f, _)| *f == name).ok_or_else(|| format!("no shipped scenario {name}"))?;
    flexarm::scenario_file::parse_scenario(&format!("scenarios/{file}"), text).map_err(e)
}

/// The paper's scenario of payload `p` (scenarios/paper_m{p}.toml).
fn paper(p: f64) -> Result<ScenarioSpec, String> {
    let spec = shipped(&format!("paper_m{p}.toml"))?;
    if spec.arm.payload_kg != p {
        return Err(format!("scenarios/paper_m{p}.toml has payload_kg = {}", spec.arm.payload_kg));
    }
    Ok(spec)
}
