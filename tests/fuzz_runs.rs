//! Fuzz targets that run what they parse (issue 27): one-link and n-link scenarios with one key
//! of any table set to an arbitrary value, run on a short horizon — the n-link model,
//! controller, learning and run, the observer (`sensors.measured`), the finite-element and
//! more-mode truth plants, re-learning with a payload schedule, actuator, friction and
//! disturbance tables — and sweeps with arbitrary grid values. The property: no panic; a parse
//! error is located in the file; a run is a typed error or a result whose numbers are checked
//! (the learned gain finite and positive, finite metrics where the definitions promise them,
//! each recorded series as long as the time axis).

use super::fuzz::{drive_pub as drive, val};
use proptest::prelude::*;

/// A short one-link scenario with every table present (learning, re-learning with a grasp,
/// sensors, actuator, disturbance), so that a fuzzed key lands in a table that is used; its
/// controller is the LQR composite (no learning phase: cheap), which `controller.kind` fuzzes
/// into the learning kinds.
const ONE: &str = r#"
name = "fuzz one"
[arm]
payload_kg = 0.0
[[payload]]
time_s = 0.3
payload_kg = 0.1
[[setpoint]]
time_s = 0.0
theta_rad = 1.0
[simulation]
horizon_s = 0.6
record_every = 50
[controller]
kind = "lqr-composite"
[learning]
duration_s = 4.0
interval_s = 0.05
[relearning]
enabled = true
window_s = 0.25
interval_s = 0.05
resolve_every_s = 0.1
[sensors]
theta_noise_rad = 0.0
[actuator]
delay_samples = 0
[disturbance]
coulomb_n_m = 0.0
"#;

/// A short single-step one-link scenario, where the observer and the truth plants run (they
/// are refused with schedules): the tip sensor through the observer, a finite-element truth.
const SINGLE: &str = r#"
name = "fuzz single"
[simulation]
horizon_s = 0.4
record_every = 50
[controller]
kind = "lqr-composite"
[sensors]
measured = "tip"
tip_noise_m = 1e-5
[truth]
model = "finite-element"
elements = 6
"#;

const SINGLE_KEYS: &[&str] = &[
    "sensors.measured",
    "sensors.tip_noise_m",
    "sensors.root_strain_noise_per_m",
    "sensors.theta_noise_rad",
    "sensors.encoder_counts_per_rev",
    "truth.model",
    "truth.elements",
    "truth.n_modes",
    "arm.n_modes",
    "arm.payload_kg",
    "arm.damping_ratio",
    "controller.fast.law",
    "actuator.torque_limit_n_m",
    "disturbance.coulomb_n_m",
];

/// A short two-link scenario (De Luca & Siciliano's arm; the LQR composite, which
/// `controller.kind` fuzzes into the others).
const TWO: &str = r#"
name = "fuzz two"
[[links]]
[[links]]
[tip]
payload_kg = 0.1
[[setpoint]]
time_s = 0.0
theta_rad = [0.6, 0.4]
[simulation]
horizon_s = 0.3
record_every = 50
[controller]
kind = "lqr-composite"
[learning]
duration_s = 3.0
interval_s = 0.05
"#;

const ONE_KEYS: &[&str] = &[
    "arm.payload_kg",
    "arm.flexural_rigidity_n_m2",
    "arm.hub_inertia_kg_m2",
    "arm.n_modes",
    "arm.damping_ratio",
    "arm.nonlinearity",
    "payload[0].time_s",
    "payload[0].payload_kg",
    "setpoint[0].theta_rad",
    "simulation.sample_time_s",
    "simulation.integrator",
    "simulation.substeps",
    "controller.kind",
    "controller.r",
    "controller.fast.law",
    "controller.fast.switching",
    "learning.k0",
    "learning.duration_s",
    "learning.exploration.amplitude_n_m",
    "learning.max_relative_residual",
    "learning.filter.enabled",
    "relearning.enabled",
    "relearning.window_s",
    "relearning.max_relative_residual",
    "relearning.slow_coordinate",
    "sensors.theta_noise_rad",
    "sensors.encoder_counts_per_rev",
    "sensors.measured",
    "actuator.delay_samples",
    "actuator.torque_limit_n_m",
    "actuator.rate_limit_n_m_s",
    "disturbance.coulomb_n_m",
    "disturbance.viscous_n_m_s",
    "truth.model",
    "truth.n_modes",
    "truth.elements",
];

const TWO_KEYS: &[&str] = &[
    "links[0].length_m",
    "links[1].flexural_rigidity_n_m2",
    "links[0].n_modes",
    "links[1].rigid",
    "links[0].joint_inertia_kg_m2",
    "tip.payload_kg",
    "setpoint[0].theta_rad",
    "simulation.sample_time_s",
    "simulation.horizon_s",
    "controller.kind",
    "controller.q",
    "controller.r",
    "controller.pd_gains",
    "controller.fast.law",
    "learning.duration_s",
    "learning.k0",
];

/// Arbitrary TOML values: numbers of every kind, strings, arrays (of the right length too).
fn toml_value() -> BoxedStrategy<toml::Value> {
    prop_oneof![
        // Plausible values often, so that runs are reached, not only refusals.
        5 => (0.05f64..2.0).prop_map(toml::Value::Float),
        4 => val().prop_map(toml::Value::Float),
        2 => (-3i64..100_000).prop_map(toml::Value::Integer),
        1 => Just(toml::Value::Integer(i64::MAX)),
        1 => Just(toml::Value::Boolean(true)),
        1 => prop_oneof![Just("x"), Just("sgn"), Just("tip"), Just("root-strain"), Just("finite-element"), Just("pd"), Just("dopri5"), Just("lq"), Just("hub"), Just("paper"), Just("none")]
            .prop_map(|s| toml::Value::String(s.to_string())),
        2 => proptest::collection::vec(val(), 0..5).prop_map(|v| toml::Value::Array(v.into_iter().map(toml::Value::Float).collect())),
    ]
    .boxed()
}

/// `text` with `path` (dotted, with [i] indices) set to `value`; None if the path does not fit.
fn with_key(text: &str, path: &str, value: toml::Value) -> Option<String> {
    let mut root: toml::Value = toml::from_str(text).ok()?;
    let mut cur = &mut root;
    let parts: Vec<&str> = path.split('.').collect();
    for (i, p) in parts.iter().enumerate() {
        let (name, index) = match p.split_once('[') {
            Some((n, rest)) => (n, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (*p, None),
        };
        let last = i + 1 == parts.len();
        let table = cur.as_table_mut()?;
        if last && index.is_none() {
            table.insert(name.to_string(), value);
            return toml::to_string(&root).ok();
        }
        let entry = table.entry(name.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match index {
            Some(k) => entry.as_array_mut()?.get_mut(k)?,
            None => entry,
        };
    }
    None
}

fn finite_or_nan_ok(name: &str, v: f64) -> Result<(), TestCaseError> {
    // Settling may be NaN (never settled, by definition); nothing else may be.
    prop_assert!(v.is_finite() || (v.is_nan() && name == "settling_time_s"), "{name} = {v}");
    Ok(())
}

/// Every run target with `cases` inputs each.
pub(super) fn run_targets(cases: u32) -> Vec<(&'static str, u64, u64)> {
    let mut out = vec![];
    out.push({
        let r = drive("scenario::run (one link, every table)", cases, (0..ONE_KEYS.len(), toml_value()), |(k, v)| {
            let Some(text) = with_key(ONE, ONE_KEYS[k], v) else { return Ok(false) };
            one_link_case(&text)
        });
        ("scenario::run (one link, every table)", r.0, r.1)
    });
    out.push({
        let r = drive("scenario::run (observer, truth plants)", cases, (0..SINGLE_KEYS.len(), toml_value()), |(k, v)| {
            let Some(text) = with_key(SINGLE, SINGLE_KEYS[k], v) else { return Ok(false) };
            one_link_case(&text)
        });
        ("scenario::run (observer, truth plants)", r.0, r.1)
    });
    out.push({
        let r = drive("chain_spec::run (two links)", cases, (0..TWO_KEYS.len(), toml_value()), |(k, v)| {
            let Some(text) = with_key(TWO, TWO_KEYS[k], v) else { return Ok(false) };
            match flexarm::scenario_file::parse_any("fuzz.toml", &text) {
                Err(e) => {
                    prop_assert!(e.to_string().starts_with("fuzz.toml"), "{e}");
                    Ok(false)
                }
                Ok(flexarm::scenario_file::AnyScenario::One(_)) => Ok(false),
                Ok(flexarm::scenario_file::AnyScenario::Chain(spec)) => match spec.run() {
                    Err(e) => {
                        prop_assert!(!e.to_string().is_empty());
                        Ok(false)
                    }
                    Ok(r) => {
                        let n = spec.n();
                        prop_assert!(r.metrics.peak_torque_n_m.len() == n && r.metrics.peak_torque_n_m.iter().all(|v| v.is_finite()));
                        prop_assert!(r.metrics.overshoot_percent.iter().all(|v| v.is_finite()));
                        if let Some(k) = &r.k_learned {
                            prop_assert!(k.iter().flatten().all(|v| v.is_finite()));
                        }
                        let len = r.trajectory.times.len();
                        prop_assert!(r.trajectory.theta.iter().all(|s| s.len() == len && s.iter().all(|v| v.is_finite())));
                        Ok(true)
                    }
                },
            }
        });
        ("chain_spec::run (two links)", r.0, r.1)
    });
    out.push({
        // Sweeps: a grid over one key with arbitrary values; every point is its row, run or refused.
        let r = drive("sweep::parse_sweep + run_point", cases / 5 + 1, (0..ONE_KEYS.len(), proptest::collection::vec(toml_value(), 1..3)), |(k, vals)| {
            let arr = toml::Value::Array(vals);
            let text = format!("[scenario]\nname = \"s\"\n[scenario.simulation]\nhorizon_s = 0.05\nrecord_every = 50\n[scenario.controller]\nkind = \"lqr-composite\"\n[grid]\n\"{}\" = {}\n", ONE_KEYS[k], arr);
            let none = |_: &str| -> Result<flexarm::scenario_file::AnyScenario, flexarm::scenario_file::FileError> { unreachable!("inline base") };
            match flexarm::sweep::parse_sweep("sweep.toml", &text, &none) {
                Err(e) => {
                    prop_assert!(e.to_string().starts_with("sweep.toml"), "{e}");
                    Ok(false)
                }
                Ok(sw) => {
                    let width = 2 + sw.keys().len() + sw.metric_columns().len();
                    for i in 0..sw.len() {
                        let row = flexarm::sweep::run_point(&sw.point(i));
                        prop_assert_eq!(row.len(), width);
                        prop_assert!(!row.last().is_some_and(|e| e.contains("internal error")), "{row:?}");
                    }
                    Ok(true)
                }
            }
        });
        ("sweep::parse_sweep + run_point", r.0, r.1)
    });
    out
}

/// One one-link case: parse, run, check (module docs).
fn one_link_case(text: &str) -> Result<bool, TestCaseError> {
    match flexarm::scenario_file::parse_any("fuzz.toml", text) {
        Err(e) => {
            prop_assert!(e.to_string().starts_with("fuzz.toml"), "{e}");
            Ok(false)
        }
        Ok(flexarm::scenario_file::AnyScenario::Chain(_)) => Ok(false),
        Ok(flexarm::scenario_file::AnyScenario::One(spec)) => match composite::spec::run_scenario(&spec) {
            Err(e) => {
                prop_assert!(!e.to_string().is_empty());
                Ok(false)
            }
            Ok(r) => {
                if let Some(k) = r.k_learned {
                    prop_assert!(k.iter().all(|v| v.is_finite() && *v > 0.0), "learned {k:?}");
                    prop_assert!(r.gain_error.is_some_and(f64::is_finite));
                }
                for (name, v) in r.metrics.named() {
                    finite_or_nan_ok(name, v)?;
                }
                let n = r.trajectory.times.len();
                prop_assert!(n >= 2 && r.trajectory.theta.len() == n && r.trajectory.torque.len() == n);
                prop_assert!(r.trajectory.theta.iter().chain(&r.trajectory.torque).all(|v| v.is_finite()));
                prop_assert!(r.relearn_events.iter().all(|e| serde_json::to_value(e).is_ok()));
                Ok(true)
            }
        },
    }
}
