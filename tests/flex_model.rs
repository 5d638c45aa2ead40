//! flex-model against numbers nobody on the project wrote (`tests/data/modal_anchors.json`),
//! against a second method (the exact free-hub beam equation), and against conservation laws.

use crate::common::{load, vec_f64};
use flex_model::modes::{characteristic, characteristic_roots};
use flex_model::sim::{Integrator, SimOptions, simulate};
use flex_model::{ArmConfig, ArmModel, ArmParams, ModelError, Nonlinearity};
use nalgebra::{DMatrix, Matrix4};

fn model(cfg: ArmConfig) -> ArmModel {
    ArmModel::new(&ArmParams::new(cfg).unwrap()).unwrap()
}

#[test]
fn cantilever_roots_match_blevins() {
    // Published to 8 decimals: agreement to 1e-8 is the printed precision.
    let anchors = load("modal_anchors.json");
    let reference = vec_f64(&anchors["cantilever_roots_lambda"]);
    let roots = characteristic_roots(reference.len(), 0.0, 0.0).unwrap();
    for (r, e) in roots.iter().zip(&reference) {
        assert!((r - e).abs() < 1e-8, "{r} vs {e}");
    }
}

#[test]
fn tip_mass_roots_match_published() {
    let anchors = load("modal_anchors.json");
    let reference = vec_f64(&anchors["tip_mass_mu1_roots_lambda"]);
    let roots = characteristic_roots(reference.len(), 1.0, 0.0).unwrap();
    for (r, e) in roots.iter().zip(&reference) {
        assert!((r - e).abs() < 1e-8, "{r} vs {e}");
    }
}

#[test]
fn free_hub_frequencies_converge_to_cantilever_as_hub_inertia_grows() {
    // J_h → ∞ clamps the hub: the free-hub N-mode model must reproduce the cantilever roots.
    // With J_h/J_link = 1e10 the hub correction to ω² is ~1e-10 relative.
    let anchors = load("modal_anchors.json");
    let reference = vec_f64(&anchors["cantilever_roots_lambda"]);
    let cfg = ArmConfig { hub_inertia_kg_m2: 1e9, payload_kg: 0.0, n_modes: 4, ..ArmConfig::default_arm(0.0) };
    let scale = (cfg.flexural_rigidity_n_m2 / cfg.density_kg_per_m).sqrt() / cfg.length_m.powi(2);
    let freqs = free_hub_model_frequencies(&model(cfg));
    for (w, l) in freqs.iter().zip(&reference) {
        let lam = (w / scale).sqrt();
        assert!((lam - l).abs() < 1e-7, "{lam} vs {l}");
    }
}

#[test]
fn de_luca_siciliano_link2() {
    let anchors = load("modal_anchors.json");
    let ds = &anchors["de_luca_siciliano_link2"];
    let f = |k: &str| ds[k].as_f64().unwrap();
    let cfg = ArmConfig {
        length_m: f("length_m"),
        density_kg_per_m: f("rho_kg_per_m"),
        flexural_rigidity_n_m2: f("EI_N_m2"),
        hub_inertia_kg_m2: 1.0,
        payload_kg: f("payload_kg"),
        payload_inertia_kg_m2: f("payload_inertia_kg_m2"),
        n_modes: 2,
        damping_ratio: 0.0,
        nonlinearity: Nonlinearity::Full,
        section: None,
    };
    crate::common::assert_dls_link2(&model(cfg));
}

#[test]
fn modes_are_orthonormal() {
    // Mass- and stiffness-orthonormality to 1e-12 (quadrature converged to round-off; entries are
    // O(1) for the mass and O(ω²) for the stiffness, whence the relative check on the latter).
    for (mp, jp, n) in [(0.0, 0.0, 2), (0.2, 0.0, 2), (54.0, 0.0, 10), (0.5, 0.05, 10), (0.0, 0.0, 20)] {
        let m = model(ArmConfig { payload_kg: mp, payload_inertia_kg_m2: jp, n_modes: n, ..ArmConfig::default_arm(0.0) });
        let ints = m.integrals();
        let w2 = m.omegas_rad_s().iter().map(|w| w * w).collect::<Vec<_>>();
        for a in 0..n {
            for b in 0..n {
                let id = if a == b { 1.0 } else { 0.0 };
                assert!((ints.mass[(a, b)] - id).abs() < 1e-12, "mass ({a},{b}) = {} (m_p {mp})", ints.mass[(a, b)]);
                let scale = w2[a].max(w2[b]);
                assert!((ints.stiffness[(a, b)] - id * w2[a]).abs() < 1e-12 * scale, "stiffness ({a},{b}) (m_p {mp})");
            }
        }
    }
}

/// Roots of the clamped-pinned beam, tan λ = tanh λ: the μ → ∞ limits of the clamped-mass roots.
fn clamped_pinned_root(k: usize) -> f64 {
    let mut x = (k as f64 + 0.25) * std::f64::consts::PI;
    for _ in 0..50 {
        let f = x.tan() - x.tanh();
        let d = 1.0 / x.cos().powi(2) - 1.0 / x.cosh().powi(2);
        x -= f / d;
    }
    x
}

#[test]
fn roots_are_never_skipped_or_duplicated() {
    // Interlacing (an independent check): adding tip mass lowers every clamped-free root
    // λ_k(0) towards the clamped-pinned root of one index lower, so
    // pinned_{k-1} < λ_k(μ) ≤ λ_k(0). With 10 roots per case, a skipped or duplicated root
    // violates it. The characteristic function must also change sign at each root.
    let free = characteristic_roots(10, 0.0, 0.0).unwrap();
    for mu in [0.0, 1e-8, 1e-3, 0.1, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0] {
        let roots = characteristic_roots(10, mu, 0.0).unwrap();
        for k in 0..10 {
            assert!(roots[k] <= free[k] + 1e-12, "μ {mu}: λ_{k} = {} above clamped-free {}", roots[k], free[k]);
            if k > 0 {
                assert!(roots[k] > clamped_pinned_root(k), "μ {mu}: λ_{k} = {} below pinned", roots[k]);
            }
            let h = 1e-7 * roots[k];
            assert!(characteristic(roots[k] - h, mu, 0.0) * characteristic(roots[k] + h, mu, 0.0) < 0.0);
        }
    }
    // With payload inertia too: a second, 100× finer scan must find exactly the same roots
    // (a skipped root would appear, a duplicated one would not), all below the clamped-free ones.
    for (mu, j) in [(1.0, 0.1), (100.0, 1.0), (0.0, 10.0), (50.0, 50.0), (100.0, 100.0)] {
        let roots = characteristic_roots(10, mu, j).unwrap();
        let fine = fine_scan(mu, j, roots[9] + 1e-3);
        assert_eq!(fine.len(), 10, "μ {mu} j {j}: fine scan {fine:?} vs {roots:?}");
        for k in 0..10 {
            assert!(roots[k] <= free[k] + 1e-12);
            assert!((roots[k] - fine[k]).abs() < 1e-4, "μ {mu} j {j}: {roots:?} vs {fine:?}");
        }
    }
}

/// Sign changes of the characteristic function on a 1e-4 grid up to `lambda_max`.
fn fine_scan(mu: f64, j: f64, lambda_max: f64) -> Vec<f64> {
    let mut out = vec![];
    let mut a = 1e-6;
    while a < lambda_max {
        let b = a + 1e-4;
        if characteristic(a, mu, j).signum() != characteristic(b, mu, j).signum() {
            out.push(0.5 * (a + b));
        }
        a = b;
    }
    out
}

/// Free-hub natural frequencies of the N-mode model: the nonzero ω of det(K − ω²M) = 0.
fn free_hub_model_frequencies(m: &ArmModel) -> Vec<f64> {
    let n = m.n_modes();
    let mass = m.mass_matrix(&vec![0.0; n]).unwrap();
    let chol = mass.clone().cholesky().unwrap();
    let linv = chol.l().try_inverse().unwrap();
    let k = m.stiffness_matrix();
    let sym = &linv * k * linv.transpose();
    let sym = (&sym + sym.transpose()) * 0.5;
    let mut ev: Vec<f64> = sym.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(|a, b| a.partial_cmp(b).unwrap());
    ev.iter().skip(1).map(|e| e.max(0.0).sqrt()).collect()
}

/// Exact free-hub (hub of inertia J_h free to rotate) Euler-Bernoulli frequencies.
///
/// Total displacement Y = a cosh λξ + b sinh λξ + c cos λξ + d sin λξ with
/// Y(0) = 0, hub balance EIY''(0) = −J_hω²Y'(0), tip moment EIY''(L) = J_pω²Y'(L),
/// tip shear EIY'''(L) = −m_pω²Y(L); h = J_h/(ρL³). Derived here independently of the model.
pub(crate) fn exact_free_hub_frequencies(cfg: &ArmConfig, count: usize) -> Vec<f64> {
    let (l, rho, ei) = (cfg.length_m, cfg.density_kg_per_m, cfg.flexural_rigidity_n_m2);
    let h = cfg.hub_inertia_kg_m2 / (rho * l.powi(3));
    let mu = cfg.payload_kg / (rho * l);
    let j = cfg.payload_inertia_kg_m2 / (rho * l.powi(3));
    let det = |lam: f64| {
        let (s, c) = lam.sin_cos();
        let (sh, ch) = (lam.sinh(), lam.cosh());
        let l3 = lam.powi(3);
        let m = Matrix4::new(
            1.0,
            0.0,
            1.0,
            0.0,
            1.0,
            h * l3,
            -1.0,
            h * l3,
            (ch - j * l3 * sh) / ch,
            (sh - j * l3 * ch) / ch,
            (-c + j * l3 * s) / ch,
            (-s - j * l3 * c) / ch,
            (sh + mu * lam * ch) / ch,
            (ch + mu * lam * sh) / ch,
            (s + mu * lam * c) / ch,
            (-c + mu * lam * s) / ch,
        );
        m.determinant() / (1.0 + h * l3)
    };
    let mut out = vec![];
    let mut a = 0.05;
    while out.len() < count {
        let b = a + 0.001;
        if det(a).signum() != det(b).signum() {
            let (mut lo, mut hi) = (a, b);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if det(mid).signum() == det(lo).signum() { lo = mid } else { hi = mid }
            }
            let lam = 0.5 * (lo + hi);
            out.push(lam * lam * (ei / rho).sqrt() / (l * l));
        }
        a = b;
    }
    out
}

#[test]
fn rayleigh_ritz_bounds_the_exact_free_hub_frequencies() {
    // Assumed modes span a subspace of the admissible functions: the N-mode frequencies are
    // upper bounds of the exact ones (Rayleigh-Ritz) and decrease monotonically with N.
    for payload in [0.0, 0.1, 0.2] {
        let base = ArmConfig::default_arm(payload);
        let exact = exact_free_hub_frequencies(&base, 3);
        let mut previous: Option<Vec<f64>> = None;
        for n in 3..=8 {
            let f = free_hub_model_frequencies(&model(ArmConfig { n_modes: n, ..base.clone() }));
            for k in 0..3 {
                // 1e-9 relative slack for the eigen-solver's round-off.
                assert!(f[k] >= exact[k] * (1.0 - 1e-9), "m_p {payload}, N {n}: ω_{k} = {} below exact {}", f[k], exact[k]);
                if let Some(p) = &previous {
                    assert!(f[k] <= p[k] * (1.0 + 1e-12), "N {n}: not decreasing");
                }
            }
            previous = Some(f);
        }
        // And they converge: with 8 modes the first frequency is within 0.1 % of the exact one.
        let f8 = previous.unwrap();
        assert!((f8[0] / exact[0] - 1.0) < 1e-3, "{} vs {}", f8[0], exact[0]);
    }
}

#[test]
fn schur_complement_gives_one_over_total_inertia() {
    // G = H11 − H12 H22⁻¹ H21 with H = M⁻¹ is the inverse of the Schur complement of H22, i.e.
    // 1/M11·... = 1/J_t identically; 1e-12 relative covers the two 3×3 inversions.
    for payload in [0.0, 0.1, 0.2, 5.0] {
        let m = model(ArmConfig::default_arm(payload));
        let h = m.mass_matrix(&[0.0, 0.0]).unwrap().try_inverse().unwrap();
        let h22 = h.view((1, 1), (2, 2)).into_owned();
        let g = h[(0, 0)] - (h.view((0, 1), (1, 2)) * h22.try_inverse().unwrap() * h.view((1, 0), (2, 1)))[(0, 0)];
        let jt = m.total_inertia_kg_m2();
        assert!((g * jt - 1.0).abs() < 1e-12, "payload {payload}: G J_t = {}", g * jt);
    }
    let jt0 = model(ArmConfig::default_arm(0.0)).total_inertia_kg_m2();
    assert!((jt0 - 2.2411).abs() < 1e-12, "{jt0}");
}

fn energy_drift(nl: Nonlinearity) -> f64 {
    let m = model(ArmConfig { nonlinearity: nl, ..ArmConfig::default_arm(0.1) });
    let x0 = [0.0, 2e-3, -3e-4, 1.0, 0.05, 0.0];
    let opts = SimOptions { sample_time_s: 1e-4, horizon_s: 10.0, record_every: 100, ..Default::default() };
    let traj = simulate(&m, &mut |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 0.0, &x0, &opts).unwrap();
    let e = |x: &[f64]| m.kinetic_energy(x).unwrap() + m.potential_energy(x).unwrap();
    let e0 = e(&x0);
    (0..traj.len()).map(|k| ((e(traj.state(k)) - e0) / e0).abs()).fold(0.0, f64::max)
}

#[test]
fn energy_is_conserved_by_the_lagrangian_models() {
    // RK4 at ω_2·h ≈ 0.013 has an energy error ~(ωh)^4/... ≪ 1e-8 over 1e5 steps.
    for nl in [Nonlinearity::SmallDeflection, Nonlinearity::Full] {
        let drift = energy_drift(nl);
        assert!(drift < 1e-8, "{nl:?}: relative energy drift {drift}");
    }
    // The paper's truncation is not Lagrangian; its drift is far larger (measured, see crate docs).
    let paper = energy_drift(Nonlinearity::Paper);
    assert!(paper > 1e3 * energy_drift(Nonlinearity::Full), "paper drift {paper}");
}

#[test]
fn adaptive_and_fixed_step_agree_on_the_arm() {
    // A second method: Dormand-Prince at 1e-11 against RK4 at 1e-4 s under a chirp-like torque;
    // both are accurate to ≪ 1e-8 here, so they must agree to 1e-8.
    let m = model(ArmConfig::default_arm(0.2));
    let mut torque = |t: f64, _x: &[f64], u: &mut [f64]| u[0] = (3.0 * t * t).sin();
    let rk = simulate(&m, &mut torque, &[0.0; 6], &SimOptions { horizon_s: 2.0, ..Default::default() }).unwrap();
    let dp = simulate(
        &m,
        &mut torque,
        &[0.0; 6],
        &SimOptions { horizon_s: 2.0, integrator: Integrator::DormandPrince { rtol: 1e-11, atol: 1e-13 }, ..Default::default() },
    )
    .unwrap();
    for (a, b) in rk.final_state().iter().zip(dp.final_state()) {
        assert!((a - b).abs() < 1e-8, "{a} vs {b}");
    }
}

#[test]
fn bad_arm_parameters_are_typed_errors() {
    let base = ArmConfig::default_arm(0.0);
    type Setter = fn(&mut ArmConfig, f64);
    let positive: [(&str, Setter); 4] = [
        ("length_m", |c, v| c.length_m = v),
        ("density_kg_per_m", |c, v| c.density_kg_per_m = v),
        ("flexural_rigidity_n_m2", |c, v| c.flexural_rigidity_n_m2 = v),
        ("hub_inertia_kg_m2", |c, v| c.hub_inertia_kg_m2 = v),
    ];
    for (name, set) in positive {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let mut c = base.clone();
            set(&mut c, bad);
            match ArmParams::new(c) {
                Err(ModelError::InvalidParameter { name: n, value, .. }) => {
                    assert_eq!(n, name);
                    assert!(value.to_bits() == bad.to_bits());
                }
                other => panic!("{name} = {bad}: {other:?}"),
            }
        }
    }
    for (name, cfg) in [
        ("payload_kg", ArmConfig { payload_kg: -0.1, ..base.clone() }),
        ("payload_inertia_kg_m2", ArmConfig { payload_inertia_kg_m2: -1e-3, ..base.clone() }),
        ("n_modes", ArmConfig { n_modes: 0, ..base.clone() }),
        ("n_modes", ArmConfig { n_modes: 21, ..base.clone() }),
        ("damping_ratio", ArmConfig { damping_ratio: f64::NAN, ..base.clone() }),
    ] {
        let err = ArmParams::new(cfg).unwrap_err();
        assert!(matches!(err, ModelError::InvalidParameter { name: n, .. } if n == name), "{err}");
        assert!(err.to_string().contains(name));
    }
    let m = model(base);
    assert!(matches!(m.mass_matrix(&[0.0]), Err(ModelError::ShapeMismatch { name: "q", expected: 2, found: 1 })));
    assert!(matches!(m.kinetic_energy(&[0.0; 3]), Err(ModelError::ShapeMismatch { .. })));
}

#[test]
fn simulation_divergence_is_reported() {
    // Positive feedback on θ̇ makes the arm run away: an error naming time and state.
    let m = model(ArmConfig::default_arm(0.0));
    let opts = SimOptions { horizon_s: 50.0, divergence_limit: 1e3, ..Default::default() };
    let err =
        simulate(&m, &mut |_t: f64, x: &[f64], u: &mut [f64]| u[0] = 50.0 * x[3], &[0.0, 0.0, 0.0, 0.1, 0.0, 0.0], &opts).unwrap_err();
    match err {
        ModelError::Diverged { time_s, state, .. } => assert!(time_s > 0.0 && time_s < 50.0 && state.len() == 6),
        e => panic!("{e}"),
    }
    let _unused: DMatrix<f64> = DMatrix::zeros(1, 1);
}

#[test]
fn deflection_projection_across_a_payload_change() {
    // Onto the same model: the identity (orthonormal modes), to quadrature round-off.
    let a = model(ArmConfig { n_modes: 4, ..ArmConfig::default_arm(0.0) });
    let q = [1e-3, -2e-4, 5e-5, 1e-5];
    let same = a.project_deflection(&a, &q).unwrap();
    for (x, y) in same.iter().zip(&q) {
        assert!((x - y).abs() < 1e-15, "{same:?}");
    }
    // Onto the modes of another payload: the field is preserved up to the truncation of the new
    // basis, which converges as modes are added (algebraically: the old free-end shape does not
    // meet the new tip-mass shear condition). Measured tip errors: ~1e-6 relative at 10 modes;
    // asserted: monotone decrease with N and below 1e-5 at N = 10.
    let from = model(ArmConfig::default_arm(0.0));
    let q = [1e-3, -2e-4];
    let w_from = from.deflection_at(1.0, &q).unwrap();
    let mut last = f64::INFINITY;
    for n in [3, 5, 10] {
        let to = model(ArmConfig { n_modes: n, ..ArmConfig::default_arm(0.2) });
        let p = to.project_deflection(&from, &q).unwrap();
        let err = ((to.deflection_at(1.0, &p).unwrap() - w_from) / w_from).abs();
        assert!(err < last, "N {n}: {err} not below {last}");
        last = err;
    }
    assert!(last < 1e-5, "{last}");
    let to = model(ArmConfig { n_modes: 10, ..ArmConfig::default_arm(0.2) });
    let other = model(ArmConfig { length_m: 2.0, ..ArmConfig::default_arm(0.0) });
    assert!(matches!(other.project_deflection(&from, &q), Err(ModelError::InvalidParameter { .. })));
    assert!(matches!(to.project_deflection(&from, &[0.0; 3]), Err(ModelError::ShapeMismatch { .. })));
}

#[test]
fn dynamics_equals_a_dense_solve_of_model_1() {
    // Second method: M(q)[θ̈; q̈] = [τ; 0] − K[θ; q] − C[θ̇; q̇] − S(x) assembled from the public
    // M, K, S of model (1) and solved by nalgebra's LU, against the simulator's kernels (the
    // fixed-size ones for N ≤ 4, the general one beyond), every nonlinearity, with damping and a
    // payload inertia. States are large (|q| ~ 0.05, |θ̇| ~ 2) so that every term matters.
    // 1e-12 relative to the largest acceleration: both sides are a few roundings of well
    // conditioned (cond M ≲ 10) sums of O(1) terms.
    let mut seed = 0x5eed_u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for n in 1..=6 {
        for nl in [Nonlinearity::SmallDeflection, Nonlinearity::Paper, Nonlinearity::Full] {
            let cfg =
                ArmConfig { n_modes: n, nonlinearity: nl, damping_ratio: 0.02, payload_inertia_kg_m2: 1e-3, ..ArmConfig::default_arm(0.2) };
            let m = model(cfg);
            for _ in 0..5 {
                let x: Vec<f64> = (0..2 * (n + 1)).map(|i| if i == n + 1 { 4.0 * rnd() } else { 0.1 * rnd() }).collect();
                let tau = 3.0 * rnd();
                let mut dx = vec![0.0; 2 * (n + 1)];
                m.dynamics(&x, tau, &mut dx);
                let mass = m.mass_matrix(&x[1..=n]).unwrap();
                let stiff = m.stiffness_matrix();
                let s = m.nonlinear_terms(&x).unwrap();
                let pos = nalgebra::DVector::from_column_slice(&x[..=n]);
                let vel = nalgebra::DVector::from_column_slice(&x[n + 1..]);
                let mut damp = DMatrix::zeros(n + 1, n + 1);
                for (i, w) in m.omegas_rad_s().iter().enumerate() {
                    damp[(i + 1, i + 1)] = 2.0 * 0.02 * w;
                }
                let mut rhs = -(&stiff * &pos) - &damp * &vel - s;
                rhs[0] += tau;
                let acc = mass.lu().solve(&rhs).unwrap();
                let scale = acc.amax();
                for i in 0..=n {
                    assert_eq!(dx[i], x[n + 1 + i], "N {n} {nl:?}: velocity row {i}");
                    let e = (dx[n + 1 + i] - acc[i]).abs();
                    assert!(e <= 1e-12 * scale, "N {n} {nl:?}: acceleration {i}: {} vs {} (scale {scale})", dx[n + 1 + i], acc[i]);
                }
            }
        }
    }
}
