#![allow(non_snake_case, missing_docs)]

//! sp-decompose against identities (Schur complement, spectra) and Tikhonov's theorem.

use flex_model::sim::{LinearPlant, SimOptions, simulate};
use flex_model::{ArmConfig, ArmModel, ArmParams, Nonlinearity};
use nalgebra::{DMatrix, DVector};
use sp_decompose::{DecomposeError, Decomposition, TikhonovOptions, tikhonov, tikhonov_sweep};

fn arm(payload: f64) -> ArmModel {
    ArmModel::new(&ArmParams::default_arm(payload).unwrap()).unwrap()
}

#[test]
fn slow_input_gain_is_one_over_total_inertia() {
    // Schur-complement identity: exact up to the 3×3 inversion's round-off (1e-12 relative).
    for payload in [0.0, 0.1, 0.2, 1.0] {
        let m = arm(payload);
        let d = Decomposition::new(&m).unwrap();
        let jt = m.total_inertia_kg_m2();
        // J_t from the model's inertia formula (hub + beam + payload), b^s from the Schur
        // complement of the mass matrix: two computations of one physical quantity.
        assert!((d.slow_gain() * jt - 1.0).abs() < 1e-12);
        assert!((d.slow().B[(1, 0)] * jt - 1.0).abs() < 1e-12 && d.slow().B[(0, 0)] == 0.0);
    }
}

#[test]
fn slow_subsystem_response_is_the_rigid_arm() {
    // Constant torque τ on the rigid arm: θ = τt²/(2J_t), exact under RK4 (polynomial of degree 2).
    let m = arm(0.2);
    let d = Decomposition::new(&m).unwrap();
    let s = d.slow();
    let p = LinearPlant::from_matrices(&s.A, &s.B).unwrap();
    let traj = simulate(
        &p,
        &mut |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 0.7,
        &[0.0, 0.0],
        &SimOptions { horizon_s: 3.0, sample_time_s: 1e-3, ..Default::default() },
    )
    .unwrap();
    let t: f64 = 3.0;
    let exact = 0.7 * t * t / (2.0 * m.total_inertia_kg_m2());
    assert!((traj.final_state()[0] - exact).abs() < 1e-12 * exact.max(1.0));
}

#[test]
fn fast_frequencies_equal_the_free_hub_frequencies() {
    // eig(A^f) = ±i√eig(H22 D̃) in fast time; ×1/√ε in seconds they must equal the nonzero
    // natural frequencies of the full model linearised at rest, from det(K − ω²M) = 0 computed
    // here by a Cholesky-based symmetric eigensolve (a second method). 1e-9 relative.
    for (payload, n) in [(0.0, 2), (0.2, 2), (0.1, 5)] {
        let m = ArmModel::new(&ArmParams::new(ArmConfig { n_modes: n, ..ArmConfig::default_arm(payload) }).unwrap()).unwrap();
        let d = Decomposition::new(&m).unwrap();
        let mut fast: Vec<f64> =
            d.fast().A.complex_eigenvalues().iter().filter(|z| z.im > 0.0).map(|z| z.im / d.epsilon().sqrt()).collect();
        fast.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let mass = m.mass_matrix(&vec![0.0; n]).unwrap();
        let linv = mass.cholesky().unwrap().l().try_inverse().unwrap();
        let sym = &linv * m.stiffness_matrix() * linv.transpose();
        let mut ev: Vec<f64> = ((&sym + sym.transpose()) * 0.5).symmetric_eigenvalues().iter().copied().collect();
        ev.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let full: Vec<f64> = ev[1..].iter().map(|e| e.sqrt()).collect();
        assert_eq!(fast.len(), n);
        for (f, g) in fast.iter().zip(&full) {
            assert!((f / g - 1.0).abs() < 1e-9, "{f} vs {g}");
        }
    }
}

#[test]
fn quasi_steady_deflection_is_the_static_one() {
    // z^s with S = 0 is the static deflection under the hub acceleration τ/J_t, from the modal
    // equations alone: ω_i² q_i = −m_i τ/J_t (m_i the modal coupling). A second method for the
    // quasi-steady state that the fast state is measured from.
    let m =
        ArmModel::new(&ArmParams::new(ArmConfig { nonlinearity: Nonlinearity::SmallDeflection, ..ArmConfig::default_arm(0.1) }).unwrap())
            .unwrap();
    let d = Decomposition::new(&m).unwrap();
    let zs = d.quasi_steady_z(0.8, 0.5).unwrap();
    let qs = &zs * d.epsilon();
    let jt = m.total_inertia_kg_m2();
    for i in 0..2 {
        let expected = -m.coupling()[i] * 0.8 / jt / m.omegas_rad_s()[i].powi(2);
        assert!((qs[i] - expected).abs() < 1e-12 * expected.abs().max(1e-12));
    }
    // On that manifold at rest (q = εz^s, q̇ = 0) the fast state is zero to rounding.
    let x = [0.3, qs[0], qs[1], 0.0, 0.0, 0.0];
    let xf = d.fast_state(&x, 0.8).unwrap();
    let zs0 = d.quasi_steady_z(0.8, 0.0).unwrap();
    assert!(xf.iter().all(|v| v.abs() <= 1e-12 * zs0.norm()), "{xf:?}");
}

#[test]
fn tikhonov_error_falls_with_epsilon_at_slope_near_one() {
    let opts = TikhonovOptions { horizon_s: 4.0, record_every: 20, ..Default::default() };
    let sweep = tikhonov_sweep(&ArmConfig::default_arm(0.1), &[0.25, 0.5, 1.0, 2.0, 4.0, 8.0], &opts).unwrap();
    eprintln!("TIKHONOV {sweep:?}");
    assert!(sweep.epsilons[0] / sweep.epsilons[5] > 30.0);
    // What theory guarantees: the error falls as ε falls, O(ε): a slope near one. The band
    // [0.7, 1.5] admits the pre-asymptotic bend at the stiff end without accepting O(√ε) or O(ε²).
    for w in sweep.theta_errors.windows(2) {
        assert!(w[1] < w[0], "θ error does not fall with ε: {:?}", sweep.theta_errors);
    }
    assert!((0.7..=1.5).contains(&sweep.theta_slope), "slope {}", sweep.theta_slope);
}

#[test]
fn tikhonov_reconstruction_is_relatively_accurate() {
    let r = tikhonov(&arm(0.0), &TikhonovOptions::default()).unwrap();
    eprintln!("TIKH default: θ err {:e}, q err {:e}, rel {:e}", r.max_theta_error, r.max_q_error, r.max_q_relative_error);
    // The relative q error is O(√ε)-small on the default arm (ε ≈ 2.4e-3): below 20 %.
    assert!(r.max_q_relative_error < 0.2, "{}", r.max_q_relative_error);
    assert!(r.max_theta_error < 0.05);
}

#[test]
fn bad_inputs_are_typed_errors() {
    let mass = DMatrix::<f64>::identity(1, 1);
    assert!(matches!(Decomposition::from_matrices(&mass, &DVector::zeros(0), &DMatrix::zeros(0, 0)), Err(DecomposeError::NoModes)));
    // Singular H22: a mass matrix whose H has a zero mode block (M = [[1, 1], [1, 1]] is itself singular).
    let mass = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
    assert!(matches!(
        Decomposition::from_matrices(&mass, &DVector::from_element(1, 4.0), &DMatrix::zeros(1, 1)),
        Err(DecomposeError::Singular { .. })
    ));
    let mass = DMatrix::<f64>::identity(2, 2);
    for bad in [0.0, f64::NAN, -1.0, f64::INFINITY] {
        let r = Decomposition::from_matrices(&mass, &DVector::from_element(1, bad), &DMatrix::zeros(1, 1));
        assert!(matches!(r, Err(DecomposeError::InvalidEpsilon { .. })), "{bad}: {r:?}");
    }
    let d = Decomposition::new(&arm(0.0)).unwrap();
    assert!(matches!(d.fast_state(&[0.0; 3], 0.0), Err(DecomposeError::Shape { name: "x", .. })));
}

#[test]
fn quasi_steady_closed_form_matches_a_general_solve() {
    // The N ≤ 2 closed form and the N > 2 elimination against nalgebra's LU of D̃ − εθ̇²N
    // (a second method), at a hub rate where the centrifugal term matters. 1e-12 relative.
    for n in [1usize, 2, 5] {
        let m = ArmModel::new(&ArmParams::new(ArmConfig { n_modes: n, ..ArmConfig::default_arm(0.2) }).unwrap()).unwrap();
        let d = Decomposition::new(&m).unwrap();
        let (ts, thd) = (0.8, 3.0);
        let z = d.quasi_steady_z(ts, thd).unwrap();
        let eps = d.epsilon();
        let op = DMatrix::from_diagonal(&d.d_tilde()) - m.centrifugal_matrix() * (eps * thd * thd);
        let h = d.H();
        let h22 = h.view((1, 1), (n, n)).into_owned();
        let h21 = h.view((1, 0), (n, 1)).into_owned();
        let rhs = h22.lu().solve(&h21).unwrap() * ts;
        let reference = op.lu().solve(&rhs).unwrap();
        for i in 0..n {
            assert!((z[i] - reference[(i, 0)]).abs() < 1e-12 * reference.norm(), "N {n}: {z:?} vs {reference:?}");
        }
    }
}

#[test]
fn the_rigid_body_coupling_is_the_coupling_over_the_total_inertia() {
    // c = M_θθ⁻¹M_θq = m/J_t for one link (the model's coupling vector and its inertia formula):
    // 1e-14 relative.
    for payload in [0.0, 0.3] {
        let m = arm(payload);
        let d = Decomposition::new(&m).unwrap();
        let jt = m.total_inertia_kg_m2();
        for (c, mi) in d.rigid_body_coupling().iter().zip(m.coupling()) {
            assert!((c * jt - mi).abs() < 1e-14 * mi.abs().max(1.0), "{c} vs {}", mi / jt);
        }
    }
}

#[test]
fn quasi_steady_with_a_payload_inertia_matches_a_general_solve() {
    // With a payload inertia J_p the centrifugal matrix N = ∫ρφφᵀ + m_pφ_Lφ_Lᵀ is not the identity
    // (the modes are orthonormal with J_pφ'_Lφ'_Lᵀ included), so its off-diagonal terms reach
    // the closed form (N = 2) and the elimination (N = 5). Against nalgebra's LU, 1e-12 relative;
    // at a hub rate where εθ̇²N_00 = 0.9 the first pivot is small and the elimination pivots.
    for n in [2usize, 5] {
        let cfg = ArmConfig { n_modes: n, payload_inertia_kg_m2: 0.05, ..ArmConfig::default_arm(0.2) };
        let m = ArmModel::new(&ArmParams::new(cfg).unwrap()).unwrap();
        let nmat = m.centrifugal_matrix();
        assert!(nmat[(0, 1)].abs() > 1e-3, "N is diagonal: {nmat}");
        let d = Decomposition::new(&m).unwrap();
        let eps = d.epsilon();
        for thd in [3.0, (0.9 / (eps * nmat[(0, 0)])).sqrt()] {
            let ts = 0.8;
            let z = d.quasi_steady_z(ts, thd).unwrap();
            let op = DMatrix::from_diagonal(&d.d_tilde()) - &nmat * (eps * thd * thd);
            let h = d.H();
            let rhs = h.view((1, 1), (n, n)).into_owned().lu().solve(&h.view((1, 0), (n, 1)).into_owned()).unwrap() * ts;
            let reference = op.lu().solve(&rhs).unwrap();
            for i in 0..n {
                assert!((z[i] - reference[(i, 0)]).abs() < 1e-12 * reference.norm(), "N {n}, θ̇ {thd}: {z:?} vs {reference:?}");
            }
        }
    }
}

#[test]
fn fast_state_and_reconstruction_invert_each_other() {
    // x^f = [q/ε − z^s; q̇/√ε] and q = ε(z^s + z^f) are inverse maps (eq. (9) at the state's own
    // z^s): q back to 1e-14 relative; and x^f's rate part is q̇/√ε (ż in fast time).
    let m = arm(0.1);
    let d = Decomposition::new(&m).unwrap();
    let eps = d.epsilon();
    let x = [0.2, 0.011, -0.004, 0.3, 0.05, -0.07];
    let (ts, thd) = (0.6, x[3]);
    let xf = d.fast_state(&x, ts).unwrap();
    let zs = d.quasi_steady_z(ts, thd).unwrap();
    for i in 0..2 {
        assert!((xf[2 + i] - x[4 + i] / eps.sqrt()).abs() < 1e-14 * (x[4 + i] / eps.sqrt()).abs(), "ż_{i}");
    }
    let q = d.reconstruct_q(&zs, &xf).unwrap();
    for i in 0..2 {
        assert!((q[i] - x[1 + i]).abs() < 1e-14 * x[1 + i].abs().max(1e-3), "q_{i}: {} vs {}", q[i], x[1 + i]);
    }
}

#[test]
fn tikhonov_reads_its_sample_time_and_needs_two_scales() {
    // The sample time is the option's: a 1e-3 s run records 10× fewer samples than a 1e-4 s one
    // over the same horizon (record_every fixed), and its errors differ.
    let base = TikhonovOptions { horizon_s: 1.0, record_every: 10, ..Default::default() };
    let fine = tikhonov(&arm(0.1), &base).unwrap();
    let coarse = tikhonov(&arm(0.1), &TikhonovOptions { sample_time_s: 1e-3, ..base }).unwrap();
    assert!(fine.max_theta_error != coarse.max_theta_error, "{} {}", fine.max_theta_error, coarse.max_theta_error);
    assert_eq!(fine.times.len(), 10 * (coarse.times.len() - 1) + 1);
    // Two scales make a slope; one does not.
    assert!(tikhonov_sweep(&ArmConfig::default_arm(0.1), &[1.0, 2.0], &base).is_ok());
    assert!(tikhonov_sweep(&ArmConfig::default_arm(0.1), &[1.0], &base).is_err());
}
