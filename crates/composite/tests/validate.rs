//! Scenario validation, key by key: every bound of a one-link and an n-link scenario is refused
//! just past it, with the key's path, and accepted on it (the documented ranges of the
//! scenario reference, `docs/scenarios.md`).
#![allow(missing_docs)]

use composite::chain_spec::ChainSpec;
use composite::spec::ScenarioSpec;
use serde_json::{Value, json};

/// `base` with `patch` merged in, object by object (a non-object value replaces).
fn merged(base: &Value, patch: &Value) -> Value {
    match (base, patch) {
        (Value::Object(a), Value::Object(b)) => {
            let mut out = a.clone();
            for (k, v) in b {
                let next = out.get(k).map_or_else(|| v.clone(), |old| merged(old, v));
                out.insert(k.clone(), next);
            }
            Value::Object(out)
        }
        (_, p) => p.clone(),
    }
}

fn one_link(patch: Value) -> Result<(), String> {
    let s: ScenarioSpec = serde_json::from_value(patch.clone()).map_err(|e| format!("parse: {e}"))?;
    s.validate().map_err(|e| e.path)
}

fn n_link(patch: Value) -> Result<(), String> {
    let base = json!({ "links": [{}, {}], "simulation": { "horizon_s": 4.0, "sample_time_s": 1e-3 } });
    let s: ChainSpec = serde_json::from_value(merged(&base, &patch)).map_err(|e| format!("parse: {e}"))?;
    s.validate().map_err(|e| e.path)
}

#[test]
fn every_one_link_bound_is_refused_past_it_with_its_path() {
    let sp = |t: f64| json!({ "time_s": t, "theta_rad": 1.0 });
    let pl = |t: f64, m: f64, j: f64| json!({ "time_s": t, "payload_kg": m, "payload_inertia_kg_m2": j });
    let cases = [
        (json!({ "arm": { "length_m": -1.0 } }), "arm.length_m"),
        (json!({ "simulation": { "horizon_s": -1.0 } }), "simulation.horizon_s"),
        (json!({ "simulation": { "horizon_s": 0.0 } }), "simulation.horizon_s"),
        (json!({ "simulation": { "sample_time_s": 0.0 } }), "simulation.sample_time_s"),
        (json!({ "simulation": { "sample_time_s": 5e-5 } }), "simulation.sample_time_s"),
        (json!({ "simulation": { "sample_time_s": 0.025 } }), "simulation.sample_time_s"),
        (json!({ "simulation": { "sample_time_s": 0.01, "horizon_s": 0.005 } }), "simulation.sample_time_s"),
        (json!({ "simulation": { "horizon_s": 100_000.1 } }), "simulation.horizon_s"),
        (json!({ "simulation": { "horizon_s": 20.00005 } }), "simulation.horizon_s"),
        (json!({ "simulation": { "record_every": 0 } }), "simulation.record_every"),
        (json!({ "simulation": { "substeps": 0 } }), "simulation.substeps"),
        // Eight modes at 1 ms: the stiffest (3.24e3 rad/s) takes ωh = 3.24 > 2√2 in one RK4 step.
        (json!({ "arm": { "n_modes": 8 }, "simulation": { "sample_time_s": 1e-3, "substeps": 1 } }), "simulation.substeps"),
        (json!({ "truth": { "n_modes": 8 }, "simulation": { "sample_time_s": 1e-3, "substeps": 1 } }), "simulation.substeps"),
        (json!({ "simulation": { "rtol": 0.0 } }), "simulation.rtol"),
        (json!({ "simulation": { "atol": -1.0 } }), "simulation.atol"),
        (json!({ "setpoint": [] }), "setpoint"),
        (json!({ "setpoint": [sp(-1.0)] }), "setpoint[0].time_s"),
        (json!({ "setpoint": [sp(0.0), sp(0.0)] }), "setpoint[1].time_s"),
        (json!({ "setpoint": [sp(0.0), sp(5.0), sp(4.0)] }), "setpoint[2].time_s"),
        (json!({ "setpoint": [sp(0.0), sp(20.0)] }), "setpoint[1].time_s"),
        (json!({ "setpoint": [sp(0.0), sp(5.00005)] }), "setpoint[1].time_s"),
        (json!({ "payload": [pl(0.0, 0.1, 0.0)] }), "payload[0].time_s"),
        (json!({ "payload": [pl(5.0, 0.1, 0.0), pl(5.0, 0.2, 0.0)] }), "payload[1].time_s"),
        (json!({ "payload": [pl(20.0, 0.1, 0.0)] }), "payload[0].time_s"),
        (json!({ "payload": [pl(5.00005, 0.1, 0.0)] }), "payload[0].time_s"),
        (json!({ "payload": [pl(5.0, -0.1, 0.0)] }), "payload[0].payload_kg"),
        (json!({ "payload": [pl(5.0, 0.1, -1e-3)] }), "payload[0].payload_inertia_kg_m2"),
        (json!({ "controller": { "q": [0.0, 1.0] } }), "controller.q[0]"),
        (json!({ "controller": { "q": [1.0, -1.0] } }), "controller.q[1]"),
        (json!({ "controller": { "r": 0.0 } }), "controller.r"),
        (json!({ "controller": { "pd_gains": [0.0, 1.0] } }), "controller.pd_gains[0]"),
        (json!({ "controller": { "pd_gains": [1.0, -1.0] } }), "controller.pd_gains[1]"),
        (json!({ "controller": { "fast": { "bandwidth_hz": 0.0 } } }), "controller.fast.bandwidth_hz"),
        (json!({ "controller": { "fast": { "boundary_width": 0.0 } } }), "controller.fast.boundary_width"),
        (json!({ "controller": { "fast": { "lq_r": 0.0 } } }), "controller.fast.lq_r"),
        (json!({ "controller": { "fast": { "k1": 0.0 } } }), "controller.fast.k1"),
        (json!({ "controller": { "fast": { "k2": -1.0 } } }), "controller.fast.k2"),
        (json!({ "learning": { "k0": [0.0, 1.0] } }), "learning.k0[0]"),
        (json!({ "learning": { "k0": [1.0, -1.0] } }), "learning.k0[1]"),
        (json!({ "learning": { "interval_s": 0.0 } }), "learning.interval_s"),
        (json!({ "learning": { "interval_s": 5e-5, "duration_s": 1.0 } }), "learning.interval_s"),
        (json!({ "learning": { "interval_s": 0.05005 } }), "learning.interval_s"),
        (json!({ "learning": { "duration_s": 100_000.1 } }), "learning.duration_s"),
        (json!({ "learning": { "duration_s": 0.0 } }), "learning.duration_s"),
        (json!({ "learning": { "duration_s": 0.2499 } }), "learning.duration_s"),
        (json!({ "learning": { "rank_tolerance": 0.0 } }), "learning.rank_tolerance"),
        (json!({ "learning": { "rank_tolerance": 1.0 } }), "learning.rank_tolerance"),
        (json!({ "learning": { "max_relative_residual": 0.0 } }), "learning.max_relative_residual"),
        (json!({ "learning": { "tolerance": 0.0 } }), "learning.tolerance"),
        (json!({ "learning": { "max_iterations": 0 } }), "learning.max_iterations"),
        (json!({ "learning": { "exploration": { "amplitude_n_m": -1.0 } } }), "learning.exploration.amplitude_n_m"),
        (json!({ "learning": { "exploration": { "freq_min_rad_s": 0.0 } } }), "learning.exploration.freq_min_rad_s"),
        (json!({ "learning": { "exploration": { "freq_min_rad_s": 0.2, "freq_max_rad_s": 0.1 } } }), "learning.exploration.freq_max_rad_s"),
        (json!({ "learning": { "exploration": { "terms": 0 } } }), "learning.exploration.terms"),
        (json!({ "learning": { "exploration": { "terms": 1001 } } }), "learning.exploration.terms"),
        (json!({ "learning": { "filter": { "cutoff_rad_s": 0.0 } } }), "learning.filter.cutoff_rad_s"),
        (json!({ "learning": { "filter": { "order": 5 } } }), "learning.filter.order"),
        (json!({ "relearning": { "interval_s": 0.0 } }), "relearning.interval_s"),
        (
            json!({ "relearning": { "enabled": true, "interval_s": 5e-5, "window_s": 1.0, "resolve_every_s": 0.1 } }),
            "relearning.interval_s",
        ),
        (json!({ "relearning": { "enabled": true, "interval_s": 0.05005 } }), "relearning.interval_s"),
        (json!({ "relearning": { "window_s": 0.0 } }), "relearning.window_s"),
        (json!({ "relearning": { "window_s": 0.2499 } }), "relearning.window_s"),
        (json!({ "relearning": { "resolve_every_s": 0.0 } }), "relearning.resolve_every_s"),
        (json!({ "relearning": { "resolve_every_s": 0.0499 } }), "relearning.resolve_every_s"),
        (json!({ "relearning": { "guard_after_setpoint_s": -1.0 } }), "relearning.guard_after_setpoint_s"),
        (json!({ "relearning": { "max_relative_change": 0.0 } }), "relearning.max_relative_change"),
        (json!({ "relearning": { "rank_tolerance": 1.0 } }), "relearning.rank_tolerance"),
        (json!({ "relearning": { "rank_tolerance": 0.0 } }), "relearning.rank_tolerance"),
        (json!({ "relearning": { "max_relative_residual": 0.0 } }), "relearning.max_relative_residual"),
        (json!({ "relearning": { "exploration": { "terms": 0 } } }), "relearning.exploration.terms"),
        (json!({ "relearning": { "filter": { "order": 0 } } }), "relearning.filter.order"),
        (json!({ "relearning": { "detection": { "threshold": 0.0 } } }), "relearning.detection.threshold"),
        (json!({ "relearning": { "detection": { "rows": 0 } } }), "relearning.detection.rows"),
        (json!({ "relearning": { "detection": { "min_rows": 4 } } }), "relearning.detection.min_rows"),
        (json!({ "relearning": { "detection": { "boost_amplitude_n_m": -1.0 } } }), "relearning.detection.boost_amplitude_n_m"),
        (json!({ "relearning": { "detection": { "boost_duration_s": -1.0 } } }), "relearning.detection.boost_duration_s"),
        (json!({ "relearning": { "detection": { "boost_ramp_s": -1.0 } } }), "relearning.detection.boost_ramp_s"),
        (json!({ "relearning": { "detection": { "boost_freq_min_rad_s": 0.0 } } }), "relearning.detection.boost_freq_min_rad_s"),
        (json!({ "relearning": { "detection": { "boost_freq_max_rad_s": 0.4 } } }), "relearning.detection.boost_freq_max_rad_s"),
        (json!({ "relearning": { "detection": { "boost_terms": 0 } } }), "relearning.detection.boost_terms"),
        (json!({ "relearning": { "detection": { "boost_terms": 1001 } } }), "relearning.detection.boost_terms"),
        (json!({ "relearning": { "detection": { "min_baseline": 0.0 } } }), "relearning.detection.min_baseline"),
        (json!({ "relearning": { "detection": { "confirm_tolerance": 0.0 } } }), "relearning.detection.confirm_tolerance"),
        (json!({ "relearning": { "detection": { "boost_max_error_rad": 0.0 } } }), "relearning.detection.boost_max_error_rad"),
        (json!({ "relearning": { "enabled": true }, "controller": { "kind": "fuzzy" } }), "relearning.enabled"),
        (json!({ "sensors": { "theta_noise_rad": -1.0 } }), "sensors.theta_noise_rad"),
        (json!({ "sensors": { "tip_noise_m": -1.0 } }), "sensors.tip_noise_m"),
        (json!({ "sensors": { "root_strain_noise_per_m": -1.0 } }), "sensors.root_strain_noise_per_m"),
        (json!({ "sensors": { "measured": "tip" }, "payload": [pl(5.0, 0.1, 0.0)] }), "sensors.measured"),
        (json!({ "sensors": { "measured": "root-strain" }, "setpoint": [sp(0.0), sp(5.0)] }), "sensors.measured"),
        (json!({ "actuator": { "delay_samples": 100_001 } }), "actuator.delay_samples"),
        (json!({ "actuator": { "torque_limit_n_m": 0.0 } }), "actuator.torque_limit_n_m"),
        (json!({ "actuator": { "rate_limit_n_m_s": -1.0 } }), "actuator.rate_limit_n_m_s"),
        (json!({ "disturbance": { "coulomb_n_m": -1.0 } }), "disturbance.coulomb_n_m"),
        (json!({ "disturbance": { "viscous_n_m_s": -1.0 } }), "disturbance.viscous_n_m_s"),
        (json!({ "disturbance": { "coulomb_smoothing_rad_s": 0.0 } }), "disturbance.coulomb_smoothing_rad_s"),
        (json!({ "disturbance": { "torque": { "kind": "step", "amplitude_n_m": 1.0, "time_s": -1.0 } } }), "disturbance.torque.time_s"),
        (
            json!({ "disturbance": { "torque": { "kind": "sine", "amplitude_n_m": 1.0, "frequency_hz": 0.0 } } }),
            "disturbance.torque.frequency_hz",
        ),
        (json!({ "disturbance": { "torque": { "kind": "noise", "rms_n_m": -1.0, "bandwidth_hz": 1.0 } } }), "disturbance.torque.rms_n_m"),
        (
            json!({ "disturbance": { "torque": { "kind": "noise", "rms_n_m": 1.0, "bandwidth_hz": 0.0 } } }),
            "disturbance.torque.bandwidth_hz",
        ),
        (json!({ "truth": { "model": "finite-element", "n_modes": 4 } }), "truth.n_modes"),
        (json!({ "truth": { "model": "finite-element", "elements": 1 } }), "truth.elements"),
        (json!({ "truth": { "model": "finite-element" }, "payload": [pl(5.0, 0.1, 0.0)] }), "truth.model"),
        (json!({ "truth": { "elements": 8 } }), "truth.elements"),
        (json!({ "truth": { "n_modes": 0 } }), "truth.n_modes"),
        (json!({ "truth": { "n_modes": 21 } }), "truth.n_modes"),
    ];
    for (patch, path) in cases {
        assert_eq!(one_link(patch.clone()), Err(path.to_string()), "{patch}");
    }
}

#[test]
fn every_one_link_bound_is_accepted_on_it() {
    let sp = |t: f64| json!({ "time_s": t, "theta_rad": 1.0 });
    let pl = |t: f64| json!({ "time_s": t, "payload_kg": 0.0, "payload_inertia_kg_m2": 0.0 });
    let ok = [
        json!({}),
        json!({ "simulation": { "sample_time_s": 1e-4 } }),
        json!({ "simulation": { "sample_time_s": 0.02 }, "controller": { "kind": "pd" } }),
        json!({ "simulation": { "sample_time_s": 0.02, "horizon_s": 0.02 }, "controller": { "kind": "pd" }, "learning": { "interval_s": 0.004, "duration_s": 0.02 } }),
        json!({ "simulation": { "horizon_s": 100_000.0 } }),
        json!({ "setpoint": [sp(0.0), sp(19.9999)] }),
        json!({ "payload": [pl(1e-4), pl(19.9999)] }),
        json!({ "controller": { "q": [1.0, 0.0] } }),
        json!({ "learning": { "interval_s": 1e-4, "duration_s": 5e-4 } }),
        json!({ "learning": { "duration_s": 0.25 } }),
        // A controller that does not learn takes any interval > 0.
        json!({ "controller": { "kind": "pd" }, "learning": { "interval_s": 5e-5, "duration_s": 1.0 } }),
        json!({ "controller": { "kind": "lqr-composite" }, "learning": { "interval_s": 0.05005 } }),
        json!({ "learning": { "exploration": { "amplitude_n_m": 0.0, "terms": 1000, "freq_min_rad_s": 0.2, "freq_max_rad_s": 0.2 } } }),
        json!({ "learning": { "exploration": { "terms": 1 } } }),
        // Re-learning's sample-time bounds apply only when it is on.
        json!({ "relearning": { "interval_s": 0.05005 } }),
        json!({ "relearning": { "enabled": true, "interval_s": 1e-4, "window_s": 5e-4, "resolve_every_s": 1e-4 } }),
        json!({ "relearning": { "window_s": 0.25, "resolve_every_s": 0.05, "guard_after_setpoint_s": 0.0 } }),
        json!({ "controller": { "kind": "fuzzy" } }),
        json!({ "sensors": { "theta_noise_rad": 0.0, "tip_noise_m": 0.0, "root_strain_noise_per_m": 0.0, "measured": "tip" } }),
        json!({ "truth": { "model": "finite-element", "elements": 2 } }),
        json!({ "truth": { "n_modes": 1 } }),
        json!({ "truth": { "n_modes": 20 } }),
        json!({ "arm": { "n_modes": 8 }, "simulation": { "sample_time_s": 1e-3, "substeps": 2 } }),
        json!({ "arm": { "n_modes": 8 }, "simulation": { "sample_time_s": 1e-3 } }),
        json!({ "arm": { "n_modes": 8 }, "simulation": { "sample_time_s": 1e-3, "substeps": 1, "integrator": "dopri5" } }),
        // The finite-element truth raises the steps to its own stiffest element's need.
        json!({ "arm": { "n_modes": 8 }, "truth": { "model": "finite-element" }, "simulation": { "sample_time_s": 1e-3, "substeps": 1 } }),
        json!({ "relearning": { "detection": { "rows": 1, "min_rows": 5, "boost_amplitude_n_m": 0.0, "boost_duration_s": 0.0, "boost_ramp_s": 0.0, "boost_terms": 1000, "boost_freq_min_rad_s": 0.5, "boost_freq_max_rad_s": 0.5 } } }),
        json!({ "relearning": { "detection": { "boost_terms": 1 } } }),
        json!({ "actuator": { "delay_samples": 100_000, "torque_limit_n_m": 1e-3, "rate_limit_n_m_s": 1e-3 } }),
        json!({ "disturbance": { "coulomb_n_m": 0.0, "viscous_n_m_s": 0.0, "torque": { "kind": "step", "amplitude_n_m": -1.0, "time_s": 0.0 } } }),
        json!({ "disturbance": { "torque": { "kind": "noise", "rms_n_m": 0.0, "bandwidth_hz": 1e-3 } } }),
    ];
    for patch in ok {
        assert_eq!(one_link(patch.clone()), Ok(()), "{patch}");
    }
}

#[test]
fn every_n_link_bound_is_refused_past_it_with_its_path() {
    let sp = |t: f64| json!({ "time_s": t, "theta_rad": [0.5, 0.2] });
    let cases = [
        (json!({ "links": [{ "length_m": -1.0 }, {}] }), "links[0].length_m"),
        (json!({ "links": [{}, { "n_modes": 0 }] }), "links[1].n_modes"),
        (json!({ "tip": { "payload_kg": -1.0 } }), "tip.payload_kg"),
        (json!({ "simulation": { "record_every": 0 } }), "simulation.record_every"),
        (json!({ "setpoint": [sp(0.5)] }), "setpoint[0].time_s"),
        (json!({ "setpoint": [sp(-1.0)] }), "setpoint[0].time_s"),
        (json!({ "setpoint": [sp(0.0), sp(0.0)] }), "setpoint[1].time_s"),
        (json!({ "setpoint": [sp(0.0), sp(4.0)] }), "setpoint[1].time_s"),
        (json!({ "setpoint": [sp(0.0), sp(1.0005)] }), "setpoint[1].time_s"),
        (json!({ "setpoint": [{ "time_s": 0.0, "theta_rad": [0.5] }] }), "setpoint[0].theta_rad"),
        (json!({ "payload": [{ "time_s": 0.0, "payload_kg": 0.1, "payload_inertia_kg_m2": 0.0 }] }), "payload[0].time_s"),
        (json!({ "controller": { "q": [1.0, 1.0, 1.0] } }), "controller.q"),
        (json!({ "controller": { "q": [1.0, 1.0, 0.0, 1.0] } }), "controller.q[2]"),
        (json!({ "controller": { "r": [1.0, 1.0, 1.0] } }), "controller.r"),
        (json!({ "controller": { "r": [1.0, -1.0] } }), "controller.r[1]"),
        (json!({ "controller": { "pd_gains": [1.0, 0.0] } }), "controller.pd_gains[1]"),
        (json!({ "controller": { "pd_gains": [0.0, 1.0] } }), "controller.pd_gains[0]"),
        (json!({ "controller": { "fast": { "lq_r": 0.0 } } }), "controller.fast.lq_r"),
        (json!({ "controller": { "fast": { "torque_bound_n_m": 0.0 } } }), "controller.fast.torque_bound_n_m"),
        (json!({ "controller": { "fast": { "boundary_width": 0.0 } } }), "controller.fast.boundary_width"),
        (json!({ "controller": { "fast": { "k1": 0.0 } } }), "controller.fast.k1"),
        (json!({ "controller": { "fast": { "k2": 0.0 } } }), "controller.fast.k2"),
        (json!({ "learning": { "k0": [1.0, 0.0, 1.0] } }), "learning.k0"),
        (json!({ "learning": { "duration_s": 0.0 } }), "learning.duration_s"),
        (json!({ "learning": { "duration_s": 10_000.001 } }), "learning.duration_s"),
        (json!({ "learning": { "interval_s": 0.0 } }), "learning.interval_s"),
        (json!({ "learning": { "interval_s": 10.001 } }), "learning.interval_s"),
        (json!({ "learning": { "interval_s": 5e-4 } }), "learning.interval_s"),
        (json!({ "learning": { "interval_s": 0.0505 } }), "learning.interval_s"),
        (json!({ "learning": { "rank_tolerance": 0.0 } }), "learning.rank_tolerance"),
        (json!({ "learning": { "rank_tolerance": 1.0 } }), "learning.rank_tolerance"),
        (json!({ "learning": { "tolerance": 0.0 } }), "learning.tolerance"),
        (json!({ "learning": { "max_iterations": 0 } }), "learning.max_iterations"),
        (json!({ "learning": { "exploration": { "amplitude_n_m": -1.0 } } }), "learning.exploration.amplitude_n_m"),
        (json!({ "learning": { "exploration": { "freq_min_rad_s": 0.0 } } }), "learning.exploration.freq_min_rad_s"),
        (json!({ "learning": { "exploration": { "freq_max_rad_s": 0.29 } } }), "learning.exploration.freq_max_rad_s"),
        (json!({ "learning": { "exploration": { "terms": 0 } } }), "learning.exploration.terms"),
        (json!({ "learning": { "exploration": { "terms": 1001 } } }), "learning.exploration.terms"),
        (json!({ "links": [{ "rigid": true }, { "rigid": true }] }), "controller.fast.law"),
        (json!({ "links": [{}, { "n_modes": 8 }], "simulation": { "sample_time_s": 1e-3, "substeps": 1 } }), "simulation.substeps"),
    ];
    for (patch, path) in cases {
        assert_eq!(n_link(patch.clone()), Err(path.to_string()), "{patch}");
    }
}

#[test]
fn every_n_link_bound_is_accepted_on_it() {
    let ok = [
        json!({}),
        json!({ "setpoint": [{ "time_s": 0.0, "theta_rad": [0.5, 0.2] }, { "time_s": 3.999, "theta_rad": [0.0, 0.0] }] }),
        json!({ "controller": { "pd_gains": [1e-3, 1e-3] } }),
        json!({ "learning": { "duration_s": 10_000.0, "interval_s": 1e-3 } }),
        json!({ "learning": { "duration_s": 0.05, "interval_s": 0.05 } }),
        json!({ "learning": { "rank_tolerance": 0.999, "exploration": { "amplitude_n_m": 0.0, "terms": 1000, "freq_max_rad_s": 0.3 } } }),
        json!({ "learning": { "exploration": { "terms": 1 } } }),
        json!({ "links": [{ "rigid": true }, { "rigid": true }], "controller": { "fast": { "law": "none" } } }),
        // One flexible link is enough for a fast law.
        json!({ "links": [{ "rigid": true }, {}] }),
    ];
    for patch in ok {
        assert_eq!(n_link(patch.clone()), Ok(()), "{patch}");
    }
}

#[test]
fn omitted_substeps_are_chosen_from_the_stiffest_mode() {
    use flex_model::{ArmConfig, ArmModel, ArmParams};
    // ⌈ω_max·T/2⌉ RK4 steps a sample, ω_max the truth arm's highest clamped-mass mode.
    let w_max = |n: usize| {
        let m = ArmModel::new(&ArmParams::new(ArmConfig { n_modes: n, ..ArmConfig::default() }).unwrap()).unwrap();
        m.omegas_rad_s().into_iter().fold(0.0, f64::max)
    };
    let s = |v: Value| serde_json::from_value::<ScenarioSpec>(v).unwrap();
    for (n, dt) in [(2, 1e-4), (8, 1e-3), (8, 1e-4), (12, 1e-3), (20, 2e-3)] {
        let spec = s(json!({ "arm": { "n_modes": n }, "simulation": { "sample_time_s": dt } }));
        let want = ((w_max(n) * dt / 2.0).ceil() as usize).max(1);
        assert_eq!(spec.substeps_in_force(), Some(want), "{n} modes at {dt}");
        assert!(w_max(n) * dt / want as f64 <= 2.0);
    }
    assert_eq!(s(json!({ "arm": { "n_modes": 8 }, "simulation": { "sample_time_s": 1e-3 } })).substeps_in_force(), Some(2));
    // A [truth] with more modes sets the count; a given count wins; dopri5 has none.
    assert_eq!(s(json!({ "truth": { "n_modes": 8 }, "simulation": { "sample_time_s": 1e-3 } })).substeps_in_force(), Some(2));
    assert_eq!(s(json!({ "simulation": { "substeps": 5 } })).substeps_in_force(), Some(5));
    assert_eq!(s(json!({ "simulation": { "integrator": "dopri5" } })).substeps_in_force(), None);
    // The run that diverged with one step (issue 29: "simulation diverged at t = 0.428 s")
    // runs, and settles.
    let spec = s(
        json!({ "arm": { "n_modes": 8 }, "controller": { "kind": "lqr-composite" }, "simulation": { "sample_time_s": 1e-3, "horizon_s": 12.0 } }),
    );
    let r = composite::spec::run_scenario(&spec).unwrap();
    assert!(r.metrics.settling_time_s.is_finite(), "{:?}", r.metrics);
    // n links: the links' stiffest clamped mode.
    let chain: ChainSpec =
        serde_json::from_value(json!({ "links": [{}, { "n_modes": 8 }], "simulation": { "sample_time_s": 1e-3 } })).unwrap();
    let model = flex_model::ChainModel::new(&chain.arm()).unwrap();
    let w = model.clamped_omegas_rad_s().into_iter().fold(0.0, f64::max);
    assert_eq!(chain.substeps_in_force(), Some(((w * 1e-3 / 2.0).ceil() as usize).max(1)));
    assert!(chain.substeps_in_force().unwrap() > 1);
}
