#![allow(non_snake_case, missing_docs)]

//! The n-link split (`sp_decompose::chain`) against independent computations from the model's
//! own matrices (M(q), K) with nalgebra's dense solvers, and its Tikhonov check.

use flex_model::sim::{SimOptions, simulate};
use flex_model::{ChainConfig, ChainModel};
use nalgebra::{DMatrix, DVector};
use sp_decompose::chain::{ChainDecomposition, chain_tikhonov, loglog_slope_of};

fn dls() -> ChainModel {
    ChainModel::new(&ChainConfig::de_luca_siciliano(0.1)).unwrap()
}

/// M(q) at (θ_d, δ = 0) and its blocks (joints first).
fn blocks(model: &ChainModel, theta: &[f64]) -> (DMatrix<f64>, usize, usize) {
    let n = model.n_links();
    let nm = model.n_modes_total();
    let mut q = vec![0.0; n + nm];
    q[..n].copy_from_slice(theta);
    (model.mass_matrix(&q).unwrap(), n, nm)
}

/// A state with every entry distinct and non-zero (so that a wrong index or sign shows).
fn state(len: usize) -> Vec<f64> {
    (0..len).map(|i| 0.1 + 0.37 * i as f64 - 0.05 * (i * i) as f64).collect()
}

#[test]
fn epsilon_and_the_setpoint_are_the_models() {
    let model = dls();
    let theta = [0.6, -0.4];
    let d = ChainDecomposition::new(&model, &theta).unwrap();
    // ε = 1/min ω², the lowest clamped-mass frequency of any link (DLS: 0.48 Hz, ε ≈ 0.11 s²).
    let w_min = model.clamped_omegas_rad_s().into_iter().fold(f64::INFINITY, f64::min);
    assert!((d.epsilon() * w_min * w_min - 1.0).abs() < 1e-14, "{}", d.epsilon());
    assert!(d.epsilon() > 0.05 && d.epsilon() < 0.2, "{}", d.epsilon());
    assert_eq!(d.theta(), &theta);
    assert_eq!((d.n_links(), d.n_modes()), (2, 4));
}

#[test]
fn the_slow_state_is_the_rigid_body_coordinate() {
    // ψ = θ + M_θθ⁻¹M_θδ δ, ψ̇ likewise, from M by an LU solve (a second method to the
    // decomposition's Cholesky); 1e-12 relative (a 2 × 2 solve).
    let model = dls();
    let theta = [0.6, -0.4];
    let d = ChainDecomposition::new(&model, &theta).unwrap();
    let (m, n, nm) = blocks(&model, &theta);
    let c = m.view((0, 0), (n, n)).into_owned().lu().solve(&m.view((0, n), (n, nm)).into_owned()).unwrap();
    let x = state(2 * (n + nm));
    let theta_d = [0.3, 0.2];
    let mut out = vec![0.0; 2 * n];
    d.slow_state_into(&x, &theta_d, &mut out).unwrap();
    for i in 0..n {
        let delta = DVector::from_column_slice(&x[n..n + nm]);
        let rate = DVector::from_column_slice(&x[2 * n + nm..]);
        let psi = x[i] - theta_d[i] + (c.row(i) * &delta)[0];
        let psi_dot = x[n + nm + i] + (c.row(i) * &rate)[0];
        assert!((out[i] - psi).abs() < 1e-12 * psi.abs().max(1.0), "ψ_{i}: {} vs {psi}", out[i]);
        assert!((out[n + i] - psi_dot).abs() < 1e-12 * psi_dot.abs().max(1.0), "ψ̇_{i}: {} vs {psi_dot}", out[n + i]);
    }
    assert!(d.slow_state_into(&x[1..], &theta_d, &mut out).is_err());
}

#[test]
fn the_fast_state_removes_the_quasi_steady_deflection() {
    // x^f = [δ/ε − z^s(τ^s); √ε δ̇] with z^s = D̃⁻¹H_δδ⁻¹H_δθτ^s, H = M⁻¹ by LU, D̃ = εK_δ:
    // an independent evaluation of the same formula; 1e-10 relative (H from a 6 × 6 inverse).
    let model = dls();
    let theta = [0.6, -0.4];
    let d = ChainDecomposition::new(&model, &theta).unwrap();
    let (m, n, nm) = blocks(&model, &theta);
    let h = m.lu().try_inverse().unwrap();
    let k = model.stiffness_matrix();
    let eps = d.epsilon();
    let tau = [0.7, -0.3];
    let rhs = h.view((n, 0), (nm, n)).into_owned() * DVector::from_column_slice(&tau);
    let zs_unscaled = h.view((n, n), (nm, nm)).into_owned().lu().solve(&rhs).unwrap();
    let x = state(2 * (n + nm));
    let mut out = vec![0.0; 2 * nm];
    d.fast_state_into(&x, &tau, &mut out).unwrap();
    for i in 0..nm {
        let zs = zs_unscaled[i] / (eps * k[(n + i, n + i)]);
        let want = x[n + i] / eps - zs;
        let want_rate = eps.sqrt() * x[2 * n + nm + i];
        assert!((out[i] - want).abs() < 1e-10 * want.abs().max(1.0), "z_{i}: {} vs {want}", out[i]);
        assert!((out[nm + i] - want_rate).abs() < 1e-12 * want_rate.abs().max(1.0), "ż_{i}");
        assert!((d.quasi_steady_map() * DVector::from_column_slice(&tau))[i] - zs < 1e-10 * zs.abs().max(1.0));
    }
    assert!(d.fast_state_into(&x, &tau[..1], &mut out).is_err());
}

#[test]
fn chain_tikhonov_errors_fall_with_epsilon_and_match_a_direct_simulation() {
    let config = ChainConfig::de_luca_siciliano(0.1);
    // A soft joint PD law (closed loop near 1 rad/s, below the lowest mode), rows unlike each
    // other so that a wrong gain index shows.
    let gain = [1.0, 0.1, 1.0, 0.05, 0.05, 0.3, 0.1, 0.3];
    let theta_d = [0.4, 0.2];
    let scales = [16.0, 64.0, 256.0];
    let horizon = 2.0;
    let points = chain_tikhonov(&config, &gain, &theta_d, &scales, horizon).unwrap();
    let base_eps = ChainDecomposition::new(&dls(), &theta_d).unwrap().epsilon();
    for p in &points {
        // ε ∝ 1/EI exactly (clamped-mass frequencies ∝ √EI): 1e-12 relative.
        assert!((p.epsilon * p.rigidity_scale / base_eps - 1.0).abs() < 1e-12, "{p:?}");
    }
    // Tikhonov: O(ε). Measured slope on these scales 0.91 (errors 5.2e-3, 1.5e-3, 4.2e-4);
    // 1 within 0.25 separates O(ε) from O(√ε) (0.5) and O(ε²) (2).
    let eps: Vec<f64> = points.iter().map(|p| p.epsilon).collect();
    let err: Vec<f64> = points.iter().map(|p| p.max_theta_error).collect();
    let slope = loglog_slope_of(&eps, &err).unwrap();
    assert!((slope - 1.0).abs() < 0.25, "slope {slope}, errors {err:?}");
    // The first point against a direct simulation of both arms under the same law (the
    // function's plumbing: gain layout, horizon, sample time, the scaled EI). Same integrator
    // and steps: equal to round-off.
    let n = 2;
    let law = |nc: usize| {
        move |_t: f64, x: &[f64], u: &mut [f64]| {
            for i in 0..n {
                let v: f64 = (0..n).map(|j| gain[i * 2 * n + j] * (x[j] - theta_d[j]) + gain[i * 2 * n + n + j] * x[nc + j]).sum();
                u[i] = -v;
            }
        }
    };
    let mut rigid = config.clone();
    for l in &mut rigid.links {
        l.rigid = true;
        l.n_modes = None;
        l.flexural_rigidity_n_m2 = None;
    }
    let slow = ChainModel::new(&rigid).unwrap();
    let opts = SimOptions { sample_time_s: 1e-4, horizon_s: horizon, record_every: 10, ..Default::default() };
    let st = simulate(&slow, &mut law(n), &[0.0; 4], &opts).unwrap();
    let mut cfg = config.clone();
    for l in &mut cfg.links {
        l.flexural_rigidity_n_m2 = Some(l.rigidity() * scales[0]);
    }
    let full = ChainModel::new(&cfg).unwrap();
    let nc = full.n_coords();
    let o = SimOptions { integrator: flex_model::sim::Integrator::Rk4 { substeps: 4 }, ..opts };
    let ft = simulate(&full, &mut law(nc), &vec![0.0; 2 * nc], &o).unwrap();
    assert_eq!(ft.len(), st.len());
    let direct =
        (0..ft.len()).flat_map(|k| (0..n).map(move |i| (k, i))).map(|(k, i)| (ft.state(k)[i] - st.state(k)[i]).abs()).fold(0.0, f64::max);
    assert!((points[0].max_theta_error - direct).abs() <= 1e-12 * direct, "{} vs {direct}", points[0].max_theta_error);
    // Bad scales are refused as such (not by the model they would make).
    for bad in [-1.0, 0.0, f64::INFINITY, f64::NAN] {
        let r = chain_tikhonov(&config, &gain, &theta_d, &[bad], horizon);
        assert!(matches!(r, Err(sp_decompose::DecomposeError::InvalidParameter { name: "scales", .. })), "{bad}: {r:?}");
    }
    // The horizon is the caller's: over 0.02 s the error is still growing (the largest error of
    // the 2 s run is later), so a shorter run reports less.
    let short = chain_tikhonov(&config, &gain, &theta_d, &scales[..1], 0.02).unwrap();
    assert!(short[0].max_theta_error < 0.5 * points[0].max_theta_error, "{} vs {}", short[0].max_theta_error, points[0].max_theta_error);
}

#[test]
fn loglog_slopes_are_exact_on_power_laws() {
    let x = [1.0, 2.0, 4.0, 8.0];
    let y: Vec<f64> = x.iter().map(|v: &f64| 3.0 * v.powf(1.5)).collect();
    assert!((loglog_slope_of(&x, &y).unwrap() - 1.5).abs() < 1e-14);
    assert_eq!(loglog_slope_of(&[2.0, 2.0], &[1.0, 3.0]), None);
    assert_eq!(loglog_slope_of(&[1.0], &[1.0]), None);
    assert_eq!(loglog_slope_of(&[1.0, 2.0], &[1.0, -1.0]), None);
    // Two x values 1e-6 apart in log (sxx = 5e-13 < 1e-12): no spread, no slope.
    assert_eq!(loglog_slope_of(&[1.0, 1.000001], &[1.0, 2.0]), None);
}
