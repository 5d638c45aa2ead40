//! The n-link arm (`flex_model::chain`) against De Luca & Siciliano's printed modal data, the
//! one-link model (n = 1), a textbook rigid arm, Lagrange's equations by finite differences of
//! M(q), energy conservation and a dense LU solve of the public matrices.

use flex_model::sim::{Integrator, SimOptions, simulate};
use flex_model::{ArmConfig, ArmModel, ArmParams, ChainConfig, ChainModel, LinkConfig, ModelError, TipConfig};
use nalgebra::{DMatrix, DVector};

fn dls() -> ChainModel {
    ChainModel::new(&ChainConfig { links: vec![LinkConfig::default(), LinkConfig::default()], tip: TipConfig::default() }).unwrap()
}

fn three_link() -> ChainModel {
    let mut third = LinkConfig {
        length_m: 0.3,
        density_kg_per_m: 0.15,
        flexural_rigidity_n_m2: Some(0.6),
        joint_inertia_kg_m2: 0.02,
        joint_mass_kg: 0.4,
        ..LinkConfig::default()
    };
    third.n_modes = Some(2);
    let rigid_middle = LinkConfig { rigid: true, joint_inertia_kg_m2: 0.05, joint_mass_kg: 0.6, ..LinkConfig::default() };
    ChainModel::new(&ChainConfig { links: vec![LinkConfig::default(), rigid_middle, third], tip: TipConfig::default() }).unwrap()
}

/// A deterministic "large" state: deflections of a few cm at the tips, rates of rad/s.
fn wild_state(model: &ChainModel, seed: u64) -> Vec<f64> {
    let mut rng = adp::radp::SplitMix64::new(seed);
    let nc = model.n_coords();
    (0..2 * nc)
        .map(|i| {
            let u = 2.0 * rng.next_f64() - 1.0;
            let modal = (i % nc) >= model.n_links();
            match (i < nc, modal) {
                (true, false) => 1.5 * u,
                (true, true) => 0.05 * u,
                (false, false) => 3.0 * u,
                (false, true) => 1.0 * u,
            }
        })
        .collect()
}

#[test]
fn dls_link2_modal_data_match_the_printed_values() {
    // Link 2 of DLS's arm carries only the payload: its clamped-mass modes are DLS's printed ones.
    crate::common::assert_dls_link2(dls().link_model(1).unwrap());
}

#[test]
fn dls_link1_modes_equal_a_one_link_arm_with_dls_tip_body() {
    // DESIGN.md §12: link 1's tip body is m = m_h2 + ρ2L2 + m_p, J = J_h2 + ρ2L2³/3 + J_p + m_pL2².
    let model = dls();
    let (mh2, jh2, rho, l2, mp, jp): (f64, f64, f64, f64, f64, f64) = (1.0, 0.1, 0.2, 0.5, 0.1, 5e-4);
    let (m, j) = (mh2 + rho * l2 + mp, jh2 + rho * l2.powi(3) / 3.0 + jp + mp * l2 * l2);
    let (tm, tj) = model.tip_body(0).expect("link 0");
    assert!((tm - m).abs() < 1e-15 && (tj - j).abs() < 1e-15, "tip body {tm}, {tj} vs {m}, {j}");
    let one = ArmModel::new(
        &ArmParams::new(ArmConfig {
            length_m: 0.5,
            density_kg_per_m: 0.2,
            flexural_rigidity_n_m2: 1.0,
            hub_inertia_kg_m2: 0.1,
            payload_kg: m,
            payload_inertia_kg_m2: j,
            n_modes: 2,
            ..ArmConfig::default_arm(0.0)
        })
        .unwrap(),
    )
    .unwrap();
    let link1 = model.link_model(0).unwrap();
    let (a, b) = (link1.integrals(), one.integrals());
    let hz = |w: &f64| w / (2.0 * std::f64::consts::PI);
    // The same computation on the same inputs: equal to the last bit.
    assert_eq!(link1.omegas_rad_s(), one.omegas_rad_s());
    assert_eq!(a.phi_tip, b.phi_tip);
    assert_eq!(a.int_rho_x_phi, b.int_rho_x_phi);
    eprintln!(
        "DLS link 1 (tip body {m:.6} kg, {j:.6} kg m²): f = {:?} Hz, phi_tip = {:?}, dphi_tip = {:?}, int_rho_phi = {:?}, int_rho_x_phi = {:?}",
        link1.omegas_rad_s().iter().map(hz).collect::<Vec<_>>(),
        a.phi_tip,
        a.dphi_tip,
        a.int_rho_phi,
        a.int_rho_x_phi
    );
}

#[test]
fn one_link_chain_equals_the_one_link_model() {
    for payload in [0.0, 0.1, 0.5] {
        let arm = ArmConfig { payload_inertia_kg_m2: 0.01 * payload, damping_ratio: 0.01, n_modes: 3, ..ArmConfig::default_arm(payload) };
        let one = ArmModel::new(&ArmParams::new(arm.clone()).unwrap()).unwrap();
        let chain = ChainModel::new(&ChainConfig::from_one_link(&arm)).unwrap();
        let x = [0.3, 0.02, -0.004, 0.001, 1.7, 0.4, -0.3, 0.2];
        let (mut d1, mut d2) = ([0.0; 8], [0.0; 8]);
        one.dynamics(&x, 0.7, &mut d1);
        chain.dynamics(&x, &[0.7], &mut d2);
        // Same model, different summation order: a few ulp of the largest acceleration (O(10²)).
        for (a, b) in d1.iter().zip(&d2) {
            assert!((a - b).abs() <= 1e-12 * (1.0 + a.abs()), "m_p {payload}: {d1:?} vs {d2:?}");
        }
        let e1 = one.kinetic_energy(&x).unwrap() + one.potential_energy(&x).unwrap();
        let e2 = chain.kinetic_energy(&x).unwrap() + chain.potential_energy(&x).unwrap();
        assert!((e1 - e2).abs() < 1e-13 * e1, "energy {e1} vs {e2}");
    }
}

/// h = Ṁq̇ − ½∇_q(q̇ᵀMq̇) by central differences of the public M(q) (Lagrange's equations).
fn lagrange_h(model: &ChainModel, x: &[f64]) -> DVector<f64> {
    let nc = model.n_coords();
    let (q, qd) = x.split_at(nc);
    let v = DVector::from_column_slice(qd);
    let step = 1e-5;
    let mut mdot = DMatrix::zeros(nc, nc);
    let mut grad = DVector::zeros(nc);
    for k in 0..nc {
        let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
        qp[k] += step;
        qm[k] -= step;
        let dm = (model.mass_matrix(&qp).unwrap() - model.mass_matrix(&qm).unwrap()) / (2.0 * step);
        grad[k] = 0.5 * v.dot(&(&dm * &v));
        mdot += dm * qd[k];
    }
    mdot * v - grad
}

#[test]
fn nonlinear_terms_are_lagrange_equations_of_the_mass_matrix() {
    for (name, model) in [("DLS 2 links", dls()), ("3 links", three_link())] {
        for seed in 0..4 {
            let x = wild_state(&model, seed);
            let h = model.nonlinear_terms(&x).unwrap();
            let fd = lagrange_h(&model, &x);
            // Central differences with step 1e-5 on M (entries O(1), third derivatives O(1)):
            // truncation ~1e-10·|q̇|², round-off ~1e-16/1e-5·|q̇|²: 1e-8 relative to the largest term.
            let scale = h.amax().max(1.0);
            assert!((&h - &fd).amax() < 1e-8 * scale, "{name} seed {seed}: h {h} vs Lagrange {fd}");
        }
    }
}

#[test]
fn dense_lu_solve_of_the_public_matrices_equals_the_kernel() {
    for (name, model) in [("DLS 2 links", dls()), ("3 links", three_link())] {
        let nc = model.n_coords();
        let k = model.stiffness_matrix();
        let d = model.damping_matrix();
        for seed in 10..14 {
            let x = wild_state(&model, seed);
            let tau: Vec<f64> = (0..model.n_links()).map(|i| 0.5 - 0.3 * i as f64).collect();
            let mut dx = vec![0.0; 2 * nc];
            model.dynamics(&x, &tau, &mut dx);
            let m = model.mass_matrix(&x[..nc]).unwrap();
            let h = model.nonlinear_terms(&x).unwrap();
            let (q, qd) = (DVector::from_column_slice(&x[..nc]), DVector::from_column_slice(&x[nc..]));
            let mut f = -h - &k * q - &d * qd;
            for (i, t) in tau.iter().enumerate() {
                f[i] += t;
            }
            let acc = m.lu().solve(&f).unwrap();
            // Cholesky vs LU of a well-conditioned (κ ≲ 1e4) M: 1e-11 of the largest acceleration.
            let scale = acc.amax().max(1.0);
            for i in 0..nc {
                assert!((dx[nc + i] - acc[i]).abs() < 1e-11 * scale, "{name}: q̈_{i} {} vs LU {}", dx[nc + i], acc[i]);
                assert_eq!(dx[i], x[nc + i]);
            }
        }
    }
}

fn energy(model: &ChainModel, x: &[f64]) -> f64 {
    model.kinetic_energy(x).unwrap() + model.potential_energy(x).unwrap()
}

#[test]
fn energy_is_conserved_for_two_and_three_links() {
    for (name, model) in [("DLS 2 links", dls()), ("3 links", three_link())] {
        let nc = model.n_coords();
        let mut x0 = vec![0.0; 2 * nc];
        // Spinning joints with vibrating links.
        for i in 0..model.n_links() {
            x0[nc + i] = 1.0 - 0.4 * i as f64;
        }
        for i in model.n_links()..nc {
            x0[i] = 2e-3;
        }
        let opts = SimOptions {
            sample_time_s: 1e-3,
            horizon_s: 10.0,
            integrator: Integrator::Rk4 { substeps: 40 },
            record_every: 100,
            ..Default::default()
        };
        let zero = vec![0.0; model.n_links()];
        let traj = simulate(&model, &mut |_t: f64, _x: &[f64], u: &mut [f64]| u.copy_from_slice(&zero), &x0, &opts).unwrap();
        let e0 = energy(&model, &x0);
        let drift = (0..traj.len()).map(|k| (energy(&model, traj.state(k)) - e0).abs() / e0).fold(0.0, f64::max);
        eprintln!("{name}: energy {e0:.6e} J, largest relative drift over 10 s {drift:.2e}");
        // DESIGN target 1e-8. RK4 at 2.5e-5 s (ωh ≈ 0.01 for the stiffest mode, ~60 Hz on link 3):
        // measured 8.3e-14 (2 links) and 2.6e-13 (3 links); at 2.5e-4 s the 3-link arm drifted 1e-3.
        assert!(drift < 1e-8, "{name}: drift {drift:e}");
    }
}

#[test]
fn free_frequencies_fall_with_the_number_of_modes_and_bound_the_converged_ones() {
    let build = |n: usize| {
        let link = LinkConfig { n_modes: Some(n), ..LinkConfig::default() };
        ChainModel::new(&ChainConfig { links: vec![link.clone(), link], tip: TipConfig::default() }).unwrap()
    };
    let reference = build(10).free_frequencies_hz(&[0.0, 0.4]).unwrap();
    let mut previous: Option<Vec<f64>> = None;
    for n in 1..=5 {
        let f = build(n).free_frequencies_hz(&[0.0, 0.4]).unwrap();
        assert_eq!(f.len(), 2 * n);
        for (i, v) in f.iter().enumerate() {
            // Rayleigh-Ritz on nested bases: never below the 10-mode values (to round-off).
            assert!(*v >= reference[i] * (1.0 - 1e-12), "N = {n}: f{i} = {v} below the converged {}", reference[i]);
        }
        if let Some(p) = &previous {
            for i in 0..p.len() {
                assert!(f[i] <= p[i] * (1.0 + 1e-12), "N = {n}: f{i} rose from {} to {}", p[i], f[i]);
            }
        }
        previous = Some(f);
    }
    eprintln!("DLS free frequencies at θ = [0, 0.4] (10 modes per link): {:?} Hz", &reference[..4]);
}

#[test]
fn bad_arms_are_typed_errors() {
    let base = ChainConfig { links: vec![LinkConfig::default(), LinkConfig::default()], tip: TipConfig::default() };
    let err = |cfg: ChainConfig| ChainModel::new(&cfg).unwrap_err();
    assert!(matches!(err(ChainConfig { links: vec![], ..base.clone() }), ModelError::InvalidParameter { name: "links", .. }));
    let mut c = base.clone();
    c.links[1].n_modes = Some(0);
    assert!(matches!(err(c), ModelError::InvalidLinkParameter { link: 1, name: "n_modes", .. }));
    let mut c = base.clone();
    c.links[0].length_m = -0.5;
    assert!(matches!(err(c), ModelError::InvalidLinkParameter { link: 0, name: "length_m", .. }));
    let mut c = base.clone();
    c.links[1].flexural_rigidity_n_m2 = Some(f64::NAN);
    assert!(matches!(err(c), ModelError::InvalidLinkParameter { link: 1, name: "flexural_rigidity_n_m2", .. }));
    let mut c = base.clone();
    c.links[1].rigid = true;
    c.links[1].n_modes = Some(2);
    assert!(matches!(err(c), ModelError::InvalidLinkParameter { link: 1, name: "n_modes", .. }));
    let mut c = base.clone();
    c.tip.payload_kg = -1.0;
    assert!(matches!(err(c), ModelError::InvalidParameter { name: "tip.payload_kg", .. }));
    let model = dls();
    assert!(matches!(model.mass_matrix(&[0.0; 3]), Err(ModelError::ShapeMismatch { .. })));
    assert!(matches!(model.free_frequencies_hz(&[0.0]), Err(ModelError::ShapeMismatch { .. })));
}

#[test]
fn decomposition_of_two_links_schur_identity_and_fast_spectrum() {
    use sp_decompose::ChainDecomposition;
    let model = dls();
    let theta = [0.6, 0.4];
    let dec = ChainDecomposition::new(&model, &theta).unwrap();
    let n = 2;
    let nm = model.n_modes_total();
    // Schur identity: H_θθ − H_θδH_δδ⁻¹H_δθ = M_θθ⁻¹ (two routes: blocks of M⁻¹, inverse of M_θθ).
    let h = dec.H();
    let (htt, htd, hdd) =
        (h.view((0, 0), (n, n)).into_owned(), h.view((0, n), (n, nm)).into_owned(), h.view((n, n), (nm, nm)).into_owned());
    let schur = &htt - &htd * hdd.clone().try_inverse().unwrap() * htd.transpose();
    let direct = model.rigid_mass_matrix(&theta).unwrap().try_inverse().unwrap();
    // Measured 2.4e-12: the Schur route inverts M, then H_δδ again (each κ ≈ 1e2-1e3); 1e-10.
    let gap = (&schur - &direct).amax() / direct.amax();
    eprintln!("Schur identity: relative gap {gap:.2e}");
    assert!(gap < 1e-10, "{schur} vs {direct}");
    let (_, bs) = dec.slow();
    assert!((bs.view((n, 0), (n, n)).into_owned() - &direct).amax() < 1e-12 * direct.amax());
    // eig(A^f) = ±i√ε ω_free: the fast subsystem's frequencies in real time are the free-joint
    // frequencies of the arm linearised at θ_d (a second route: the Schur complement of M in flex-model).
    let (af, _) = dec.fast();
    let mut fast_hz: Vec<f64> = af
        .complex_eigenvalues()
        .iter()
        .filter(|z| z.im > 0.0)
        .map(|z| z.im / dec.epsilon().sqrt() / (2.0 * std::f64::consts::PI))
        .collect();
    fast_hz.sort_by(f64::total_cmp);
    let free = model.free_frequencies_hz(&theta).unwrap();
    for (a, b) in fast_hz.iter().zip(&free) {
        // Two eigensolvers (nalgebra's Schur on a non-symmetric 8×8, symmetric QR): 1e-9 relative.
        assert!((a - b).abs() < 1e-9 * b, "fast {a} Hz vs free {b} Hz");
    }
    eprintln!("DLS at θ = {theta:?}: ε = {:.5} s², fast-subsystem frequencies {fast_hz:?} Hz", dec.epsilon());
    // Shapes are errors.
    assert!(ChainDecomposition::new(&model, &[0.0]).is_err());
    let mut out = [0.0; 4];
    assert!(dec.slow_state_into(&[0.0; 3], &theta, &mut out).is_err());
}

#[test]
fn tikhonov_error_of_two_links_falls_as_epsilon() {
    let cfg = ChainConfig { links: vec![LinkConfig::default(), LinkConfig::default()], tip: TipConfig::default() };
    // A soft joint PD (closed-loop ≈ 1 rad/s, well below the 3 rad/s lowest mode at scale 1).
    let gain = [1.0, 0.0, 1.0, 0.0, 0.0, 0.3, 0.0, 0.3];
    let pts = sp_decompose::chain_tikhonov(&cfg, &gain, &[0.6, 0.4], &[4.0, 16.0, 64.0, 256.0], 4.0).unwrap();
    let eps: Vec<f64> = pts.iter().map(|p| p.epsilon).collect();
    let err: Vec<f64> = pts.iter().map(|p| p.max_theta_error).collect();
    let slope = sp_decompose::chain::loglog_slope_of(&eps, &err).unwrap();
    eprintln!("two-link Tikhonov: ε {eps:?}, max|θ − θ^s| {err:?}, slope {slope:.3}");
    // O(ε) convergence: measured slope 0.89 (the first point, ε = 0.028, is not yet asymptotic;
    // over the last three 0.93); 1 within 0.15 separates O(ε) from O(√ε) (0.5) and O(ε²) (2).
    assert!((slope - 1.0).abs() < 0.15, "slope {slope}");
}

/// The shipped two-link scenario with payload `p` (J_p = 5e-3·p, as `cargo xtask figures`).
fn dls_spec(p: f64) -> composite::chain_spec::ChainSpec {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/two_link_dls.toml")).unwrap();
    match flexarm::scenario_file::parse_any("two_link_dls.toml", &text).unwrap() {
        flexarm::scenario_file::AnyScenario::Chain(s) => {
            let mut s = *s;
            s.tip.payload_kg = p;
            s.tip.payload_inertia_kg_m2 = 5e-3 * p;
            s
        }
        flexarm::scenario_file::AnyScenario::One(_) => panic!("not a chain scenario"),
    }
}

#[test]
fn two_link_radp_learns_the_lqr_gain_at_every_payload() {
    // 4 states, 2 inputs: 10 + 8 = 18 unknowns, learned from the full flexible arm's data.
    let mut errors = vec![];
    for (p, measured) in [(0.0, 5.8e-4), (0.1, 1.69e-3), (0.2, 9.3e-4)] {
        let l = dls_spec(p).learn().unwrap();
        assert_eq!((l.rank, l.required_rank), (18, 18));
        // Issue 15's bound is 2 %; measured 0.06-0.17 % (seeded exploration, exact integrals):
        // held to twice the measured value so that a regression shows.
        assert!(l.gain_error < 2.0 * measured, "m_p {p}: gain error {:.3e} (measured {measured:.2e})", l.gain_error);
        errors.push(100.0 * l.gain_error);
    }
    crate::common::assert_docs_say(&format!(
        "the learned gain is within {} % of the LQR gain of the linearised slow subsystem at 0, 0.1 and 0.2 kg",
        crate::common::range(&errors, 2)
    ));
}

#[test]
fn two_link_composite_settles_and_damps_the_links_without_fast_control_it_does_not() {
    let spec = dls_spec(0.1);
    let r = spec.run().unwrap();
    let m = &r.metrics;
    // Measured at DLS's 0.1 kg (docs/figures/two_link.md): settling 2.76 / 2.38 s, vibration
    // below 1 % of its peak after 2.65 / 2.55 s, overshoot 2.7 / 0.5 %: issue 15's 3 s target
    // (the 0 and 0.2 kg arms miss it on link 2, see docs/two_link.md). Bounds 0.15 s (150
    // recorded samples) above the measured values.
    for i in 0..2 {
        assert!(m.settling_time_s[i] < 2.95, "joint {i}: settling {:?}", m.settling_time_s);
        assert!(m.vibration_decay_time_s[i] < 2.85, "link {i}: vibration decay {:?}", m.vibration_decay_time_s);
        assert!(m.overshoot_percent[i] < 3.5, "joint {i}: overshoot {:?}", m.overshoot_percent);
    }
    let mut slow_only = spec.clone();
    slow_only.controller.kind = composite::chain_spec::ChainKindSpec::SlowOnly;
    let s = slow_only.run().unwrap();
    // Without τ^f no mode is damped: the vibration is still above 1 % at the horizon, and the
    // overshoot is tens of percent (measured 41 / 127 %).
    for i in 0..2 {
        assert!(s.metrics.vibration_decay_time_s[i] >= spec.simulation.horizon_s - 0.01, "{:?}", s.metrics.vibration_decay_time_s);
        assert!(s.metrics.overshoot_percent[i] > 20.0, "{:?}", s.metrics.overshoot_percent);
    }
}

#[test]
fn linear_closed_loop_spectrum_is_stable_with_the_fast_law_and_marginal_without() {
    use composite::chain::{ChainController, ChainFastLaw, chain_linear_closed_loop, chain_lqr_gain};
    let model = dls();
    let sp = [0.6, 0.4];
    let k = chain_lqr_gain(&model, &sp, &[4.0, 4.0, 0.4, 0.4], &[1.0, 1.0]).unwrap();
    let spectrum = |law| {
        let c = ChainController::new(&model, &k, law, &sp, None).unwrap();
        chain_linear_closed_loop(&model, &c).unwrap().complex_eigenvalues().iter().map(|z| z.re).collect::<Vec<_>>()
    };
    // Without τ^f the flexible modes decouple from the ψ-loop exactly (their Re λ = 0 up to
    // round-off of the 12×12 eigensolver, ~1e-12 of |λ| ≤ 184): ψ is the rigid-body coordinate.
    let none = spectrum(ChainFastLaw::None);
    assert!(none.iter().all(|re| *re < 1e-9), "{none:?}");
    assert_eq!(none.iter().filter(|re| re.abs() < 1e-9).count(), 8, "{none:?}");
    // With the default fast law every eigenvalue is in the open left half-plane (measured
    // max Re λ = −0.03, the weakly controllable 101 rad/s mode).
    let fast = spectrum(ChainFastLaw::DEFAULT);
    let max = fast.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    eprintln!("linear closed loop with the default fast law: max Re λ = {max:.4}");
    assert!(max < -0.01, "max Re λ = {max}");
}

#[test]
fn two_link_controller_refuses_bad_shapes() {
    use composite::chain::{ChainController, ChainFastLaw};
    let model = dls();
    assert!(ChainController::new(&model, &[1.0; 4], ChainFastLaw::DEFAULT, &[0.0, 0.0], None).is_err());
    assert!(ChainController::new(&model, &[1.0; 8], ChainFastLaw::DEFAULT, &[0.0], None).is_err());
    assert!(ChainController::new(&model, &[f64::NAN; 8], ChainFastLaw::DEFAULT, &[0.0, 0.0], None).is_err());
    let mut c = ChainController::new(&model, &[1.0; 8], ChainFastLaw::DEFAULT, &[0.0, 0.0], None).unwrap();
    let mut u = [0.0; 2];
    assert!(c.evaluate(0.0, &[0.0; 5], &mut u).is_err());
    assert!(c.evaluate(0.0, &[0.0; 12], &mut [0.0; 3]).is_err());
    assert!(matches!(
        ChainController::new(&model, &[1.0; 8], ChainFastLaw::Lq { r: -1.0 }, &[0.0, 0.0], None),
        Err(composite::CompositeError::InvalidParameter { .. })
    ));
}

/// DESIGN.md §15: sweeps over n-link scenarios, keys into arrays of tables by a 0-based index.
/// A 6-point Monte Carlo of DLS's arm (payload, EI of each link; the shipped 10 s of learning
/// data, a 3 s run to keep the suite short; 3 s of data leave rank 17 of 18), unsharded and in 3 shards merged: byte for byte the same files; the
/// columns are the documented ones; every point learns within 1 % of its own arm's LQR gain
/// (the shipped 200-point sweep, 10 s + 10 s: at most 0.25 %), and the LQR gains differ between
/// points (the drawn values reached the arm).
#[test]
fn a_two_link_monte_carlo_sweep_in_three_shards_merges_to_the_unsharded_files() {
    let dir = std::env::temp_dir().join(format!("flexarm-two-link-sweep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/two_link_dls.toml")).unwrap();
    let base = base.replacen("horizon_s = 10.0", "horizon_s = 3.0", 1);
    std::fs::write(dir.join("dls.toml"), base).unwrap();
    let sweep = dir.join("sweep.toml");
    std::fs::write(
        &sweep,
        "base = \"dls.toml\"\n[monte_carlo]\nsamples = 6\nseed = 1991\n\"tip.payload_kg\" = { uniform = [0.05, 0.2] }\n\
         \"links[0].flexural_rigidity_n_m2\" = { uniform = [0.8, 1.2] }\n\"links[1].flexural_rigidity_n_m2\" = { uniform = [0.8, 1.2] }\n",
    )
    .unwrap();
    let run = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_flexarm")).args(args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    let s = sweep.to_str().unwrap();
    let full = dir.join("full");
    run(&["sweep", s, "--out", full.to_str().unwrap()]);
    let shards: Vec<String> = (1..=3).map(|i| dir.join(format!("s{i}")).to_str().unwrap().to_string()).collect();
    for (i, d) in shards.iter().enumerate() {
        run(&["sweep", s, "--out", d, "--shard", &format!("{}/3", i + 1), "--jobs", "1"]);
    }
    let merged = dir.join("merged");
    let mut args = vec!["merge"];
    args.extend(shards.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap()]);
    run(&args);
    for f in ["sweep.csv", "sweep_summary.json"] {
        assert_eq!(std::fs::read(merged.join(f)).unwrap(), std::fs::read(full.join(f)).unwrap(), "{f}");
    }
    let mut rdr = csv::Reader::from_path(full.join("sweep.csv")).unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header[..5], ["index", "seed", "tip.payload_kg", "links[0].flexural_rigidity_n_m2", "links[1].flexural_rigidity_n_m2"]);
    // The documented columns (docs/two_link.md), spelled out.
    assert_eq!(header[5..9], ["k1_1", "k1_2", "k1_3", "k1_4"]);
    assert_eq!(header[13..14], ["k_lqr1_1"]);
    assert_eq!(header[21..24], ["gain_error", "settling_time_s_1", "settling_time_s_2"]);
    assert_eq!(header[header.len() - 3..], ["torque_total_variation_1", "torque_total_variation_2", "error"]);
    assert_eq!(header.len(), 5 + 8 + 8 + 1 + 2 * 9 + 1);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let rows: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 6);
    let mut k_lqr = vec![];
    for r in &rows {
        assert_eq!(r.get(header.len() - 1), Some(""), "a point failed: {r:?}");
        let e: f64 = r.get(col("gain_error")).unwrap().parse().unwrap();
        // Measured 0.10-0.17 % on these points (the learning is the shipped sweep's).
        assert!(e < 0.01, "gain error {e}");
        assert!(r.get(col("settling_time_s_2")).unwrap().parse::<f64>().unwrap().is_finite(), "{r:?}");
        k_lqr.push(r.get(col("k_lqr1_3")).unwrap().parse::<f64>().unwrap());
    }
    assert!(k_lqr.windows(2).all(|w| w[0] != w[1]), "{k_lqr:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `[truth] n_modes` for n links (DESIGN.md §15: the controller uses its design arm and what it
/// measures): the simulated arm has that many modes per flexible link, the controller reads its
/// deflections through the design's modes. A truth equal to the design gives the design's run
/// to the bit; on DLS's undamped arm a 3-mode truth under the 2-mode design is refused in the
/// learning phase with the plant named (the design's fast law leaves the third mode of each
/// link undamped: the linearised loop has max Re λ = +6e-4 at 253 rad/s, measured), and out of
/// range counts are located errors.
#[test]
fn an_n_link_truth_plant_with_more_modes_is_read_through_the_design_modes() {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/two_link_dls.toml")).unwrap();
    let short = base.replacen("horizon_s = 10.0", "horizon_s = 2.0", 1);
    let parse = |text: &str| match flexarm::scenario_file::parse_any("t.toml", text) {
        Ok(flexarm::scenario_file::AnyScenario::Chain(s)) => Ok(*s),
        Ok(_) => panic!("not an n-link scenario"),
        Err(e) => Err(e.to_string()),
    };
    let plain = parse(&short).unwrap().run().unwrap();
    let same = parse(&format!("{short}\n[truth]\nn_modes = 2\n")).unwrap().run().unwrap();
    assert_eq!(plain.k_learned, same.k_learned);
    assert_eq!(plain.trajectory.theta, same.trajectory.theta);
    // With the links' n_modes omitted (2 by default) too.
    let omitted = short.replace("n_modes = 2\n", "");
    assert!(!omitted.contains("n_modes"));
    let same = parse(&format!("{omitted}\n[truth]\nn_modes = 2\n")).unwrap().run().unwrap();
    assert_eq!(plain.trajectory.theta, same.trajectory.theta);
    // All rigid links have no modes to simulate; 12 modes on each of two links exceed the model.
    let rigid = "[[links]]\nrigid = true\n[[links]]\nrigid = true\n[controller.fast]\nlaw = \"none\"\n[truth]\nn_modes = 3\n";
    assert!(parse(rigid).unwrap_err().contains("truth.n_modes"));
    assert!(parse(&format!("{short}\n[truth]\nn_modes = 12\n")).unwrap_err().contains("truth.n_modes"));
    let three = parse(&format!("{short}\n[truth]\nn_modes = 3\n")).unwrap();
    assert_eq!(three.plant_link_modes(1), 3);
    let err = three.run().unwrap_err().to_string();
    assert!(err.contains("the misfit is in the plant"), "{err}");
    // The spillover, on the linearised loop under the LQR gain and the default fast law.
    let cfg = three.arm();
    let design = flex_model::ChainModel::new(&cfg).unwrap();
    let truth = flex_model::ChainModel::new(&composite::chain::with_link_modes(&cfg, Some(3))).unwrap();
    let k = composite::chain::chain_lqr_gain(&design, &[0.6, 0.4], &three.q(), &three.r()).unwrap();
    let c = composite::chain::ChainController::new(&design, &k, composite::chain::ChainFastLaw::DEFAULT, &[0.6, 0.4], None).unwrap();
    let reading = composite::chain::ChainMeasurement::new(&design, &truth).unwrap();
    let a = composite::chain::chain_linear_closed_loop_measured(&truth, &c, Some(&reading)).unwrap();
    let worst = a.complex_eigenvalues().iter().copied().max_by(|a, b| a.re.total_cmp(&b.re)).unwrap();
    assert!(worst.re > 0.0 && (worst.im.abs() - 253.2).abs() < 1.0, "{worst}");
    // Without the reading, the 2-mode controller cannot take the 3-mode state.
    assert!(composite::chain::chain_linear_closed_loop(&truth, &c).is_err());
    for bad in ["0", "21"] {
        let e = parse(&format!("{short}\n[truth]\nn_modes = {bad}\n")).unwrap_err();
        assert!(e.contains("truth.n_modes"), "{e}");
    }
}
