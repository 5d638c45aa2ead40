//! The finite-element arm (`flex_model::fe`) against the exact free-hub Euler-Bernoulli
//! frequencies (the determinant of `flex_model::exact_free_hub_frequencies`, derived
//! independently of both models), DESIGN.md §13's printed values, the assumed-modes model, energy
//! conservation and the projection onto the design's modes.

use crate::flex_model::exact_free_hub_frequencies;
use flex_model::sim::{Integrator, SimOptions, simulate};
use flex_model::{ArmConfig, ArmModel, ArmParams, FeArm, ModelError};

fn fe(cfg: &ArmConfig, elements: usize) -> FeArm {
    FeArm::new(&ArmParams::new(cfg.clone()).unwrap(), elements).unwrap()
}

#[test]
fn fe_free_hub_frequencies_converge_at_the_fourth_order_to_the_exact_ones() {
    let cfg = ArmConfig::default_arm(0.0);
    let exact: Vec<f64> = exact_free_hub_frequencies(&cfg, 2).iter().map(|w| w / (2.0 * std::f64::consts::PI)).collect();
    // DESIGN.md §13 prints 3.401792 and 20.49294 Hz (7 digits): the determinant root agrees to
    // half a unit of the last printed digit.
    assert!((exact[0] - 3.401792).abs() < 5e-7 && (exact[1] - 20.49294).abs() < 5e-5, "{exact:?}");
    let elements = [4usize, 8, 16, 32];
    let mut errs = vec![vec![]; 2];
    for &e in &elements {
        let f = fe(&cfg, e).free_frequencies_hz(2).unwrap();
        for i in 0..2 {
            // Rayleigh-Ritz: the conforming elements bound the exact frequencies from above.
            assert!(f[i] >= exact[i] * (1.0 - 1e-12), "E = {e}: f{i} = {} below {}", f[i], exact[i]);
            errs[i].push((f[i] - exact[i]) / exact[i]);
        }
    }
    for (i, err) in errs.iter().enumerate() {
        let slopes: Vec<f64> = err.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        eprintln!("FE mode {}: relative errors {err:?} for E = {elements:?}, orders {slopes:?}", i + 1);
        // Hermite cubics with a consistent mass: eigenvalue (and frequency) error O(h⁴); measured
        // orders 3.97-3.99 (mode 1) and 3.87-3.98 (mode 2) over E = 4 … 32 (at E = 2 mode 2 is
        // not yet asymptotic: 2.86). ±0.2 separates h⁴ from h³ and h⁵.
        for s in &slopes {
            assert!((s - 4.0).abs() < 0.2, "mode {}: order {s} (errors {err:?})", i + 1);
        }
    }
    // 20 elements (the minimum): measured 5.4e-8 and 2.1e-6 relative; bounds 2× those.
    let f = fe(&cfg, 20).free_frequencies_hz(2).unwrap();
    for (i, bound) in [(0, 1.1e-7), (1, 4.2e-6)] {
        assert!((f[i] - exact[i]).abs() < bound * exact[i], "E = 20: {f:?} vs {exact:?}");
    }
}

#[test]
fn fe_agrees_with_the_assumed_modes_model_with_payload() {
    // A heavy payload with rotary inertia: the two discretisations of the same Lagrangian agree on
    // the clamped and the free-hub frequencies (assumed modes with 12 modes, FE with 40 elements:
    // both converged to < 1e-7 on the first three).
    let cfg = ArmConfig { payload_inertia_kg_m2: 0.004, n_modes: 12, ..ArmConfig::default_arm(0.5) };
    let am = ArmModel::new(&ArmParams::new(cfg.clone()).unwrap()).unwrap();
    let f = fe(&cfg, 40);
    let clamped = f.clamped_frequencies_hz(3).unwrap();
    for i in 0..3 {
        let w = am.omegas_rad_s()[i] / (2.0 * std::f64::consts::PI);
        assert!((clamped[i] - w).abs() < 1e-6 * w, "clamped mode {i}: FE {} vs modes {w}", clamped[i]);
    }
    let exact: Vec<f64> = exact_free_hub_frequencies(&cfg, 3).iter().map(|w| w / (2.0 * std::f64::consts::PI)).collect();
    let free = f.free_frequencies_hz(3).unwrap();
    for i in 0..3 {
        assert!((free[i] - exact[i]).abs() < 1e-6 * exact[i], "free mode {i}: FE {} vs exact {}", free[i], exact[i]);
    }
}

#[test]
fn fe_conserves_energy() {
    let cfg = ArmConfig { payload_inertia_kg_m2: 1e-3, ..ArmConfig::default_arm(0.1) };
    let f = fe(&cfg, 20);
    let n = f.n_states();
    // θ̇ = 1 rad/s and a smooth deflection: the first clamped mode's nodal values, 2 mm at the tip
    // (a single-node kink would put its energy in the FE's highest modes, which any explicit
    // integrator dissipates: 52 % of it in 0.2 s at ωh = 2.5, measured).
    let am = ArmModel::new(&ArmParams::new(cfg.clone()).unwrap()).unwrap();
    let mode = &am.modes()[0];
    let scale = 2e-3 / mode.eval(cfg.length_m).phi;
    let mut x0 = vec![0.0; n];
    for j in 1..=20 {
        let v = mode.eval(j as f64 * cfg.length_m / 20.0);
        x0[2 * j - 1] = scale * v.phi;
        x0[2 * j] = scale * v.d1;
    }
    x0[n / 2] = 1.0;
    let sample = 1e-3;
    let opts = SimOptions {
        sample_time_s: sample,
        horizon_s: 2.0,
        integrator: Integrator::Rk4 { substeps: 4 * f.rk4_substeps(sample) },
        record_every: 50,
        ..Default::default()
    };
    let traj = simulate(&f, &mut |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 0.0, &x0, &opts).unwrap();
    let e = |x: &[f64]| f.kinetic_energy(x).unwrap() + f.potential_energy(x).unwrap();
    let e0 = e(&x0);
    let drift = (0..traj.len()).map(|k| (e(traj.state(k)) - e0).abs() / e0).fold(0.0, f64::max);
    eprintln!("FE (20 elements): energy drift over 2 s {drift:.2e}, {} RK4 steps per ms", 4 * f.rk4_substeps(sample));
    // RK4 at ωh ≤ 0.63 on the stiffest FE mode, smooth data: measured 4.9e-14 relative.
    assert!(drift < 1e-11, "drift {drift:e}");
}

#[test]
fn projection_recovers_a_design_mode_from_its_nodal_values() {
    let cfg = ArmConfig { payload_inertia_kg_m2: 2e-3, ..ArmConfig::default_arm(0.2) };
    let design = ArmModel::new(&ArmParams::new(cfg.clone()).unwrap()).unwrap();
    let elements = 30;
    let f = fe(&cfg, elements);
    let p = f.projection_onto(&design).unwrap();
    let n = 2 * elements;
    let l = cfg.length_m;
    for (k, mode) in design.modes().iter().enumerate() {
        // Nodal deflections and slopes of mode k: the Hermite interpolant is within O(h⁴) of it.
        let u: Vec<f64> = (1..=elements)
            .flat_map(|j| {
                let v = mode.eval(j as f64 * l / elements as f64);
                [v.phi, v.d1]
            })
            .collect();
        for i in 0..design.n_modes() {
            let q: f64 = (0..n).map(|j| p[i * n + j] * u[j]).sum();
            let want = if i == k { 1.0 } else { 0.0 };
            // Interpolation error of a mode with λ ≈ 4.7 on h = L/30: ~(λh/L)⁴/384 ≈ 1e-6.
            assert!((q - want).abs() < 1e-5, "mode {k} onto {i}: {q}");
        }
    }
}

#[test]
fn fe_refuses_bad_element_counts_and_shapes() {
    let params = ArmParams::default_arm(0.1).unwrap();
    for e in [0, 1, 101] {
        assert!(matches!(FeArm::new(&params, e), Err(ModelError::InvalidParameter { name: "truth.elements", .. })));
    }
    let f = FeArm::new(&params, 4).unwrap();
    assert!(matches!(f.tip_deflection(&[0.0; 3]), Err(ModelError::ShapeMismatch { .. })));
}

fn truth_spec(payload: f64, truth: &str) -> composite::spec::ScenarioSpec {
    let text =
        format!("name = \"truth\"\n[arm]\npayload_kg = {payload}\n[truth]\n{truth}\n[simulation]\nhorizon_s = 12.0\nrecord_every = 100\n");
    flexarm::scenario_file::parse_scenario("truth.toml", &text).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_two_mode_design_holds_on_the_eight_mode_and_finite_element_truths() {
    // DESIGN.md §13 / issue 17: learned and designed on the 2-mode arm, judged on an 8-mode
    // assumed-modes truth and on the 20-element FE truth. Measured over 0-0.5 kg (20 s runs):
    // settling 8.86-9.71 s, vibration below 1 % of its peak after 1.82-2.19 s on both truths
    // (the slow exploration and the 1 Hz fast law barely excite modes 3+: the FE and 2-mode
    // tips differ by 2.6e-7 m on a 2.9e-3 m peak at 0.1 kg). Bounds: the 5 s for the
    // vibration, the 12 s horizon for settling.
    let cases: [(f64, &str); 5] = [
        (0.0, "n_modes = 8"),
        (0.25, "n_modes = 8"),
        (0.5, "n_modes = 8"),
        (0.0, "model = \"finite-element\""),
        (0.5, "model = \"finite-element\""),
    ];
    for (p, truth) in cases {
        let r = composite::spec::run_scenario(&truth_spec(p, truth)).unwrap_or_else(|e| panic!("{p} kg, {truth}: {e}"));
        let m = r.metrics;
        assert!(m.settling_time_s.is_finite() && m.settling_time_s < 12.0, "{p} kg, {truth}: settling {}", m.settling_time_s);
        assert!(m.vibration_decay_time_s < 5.0, "{p} kg, {truth}: vibration {}", m.vibration_decay_time_s);
        assert!(r.gain_error.unwrap() < 0.01, "{p} kg, {truth}: gain error {:?}", r.gain_error);
    }
}

#[test]
fn finite_element_truth_keys_are_checked() {
    for (truth, path, expected) in [
        ("model = \"finite-element\"\nn_modes = 6", "truth.n_modes", "no `n_modes` key with the finite-element truth"),
        ("model = \"finite-element\"\nelements = 1", "truth.elements", "2..=100"),
        ("elements = 20", "truth.elements", "no `elements` key with the assumed-modes truth"),
    ] {
        let text = format!("[truth]\n{truth}\n");
        let err = flexarm::scenario_file::parse_scenario("t.toml", &text).unwrap_err().to_string();
        assert!(err.contains(path) && err.contains(expected), "{truth}: {err}");
    }
    let text = "[truth]\nmodel = \"finite-element\"\n[[payload]]\ntime_s = 5.0\npayload_kg = 0.2\n";
    let err = flexarm::scenario_file::parse_scenario("t.toml", text).unwrap_err().to_string();
    assert!(err.contains("truth.model") && err.contains("single steps"), "{err}");
}
