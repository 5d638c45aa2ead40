//! The n-link composite controller held against references outside its code: the
//! finite-difference Jacobian of the nonlinear arm under the controller (for the linearised
//! closed loop), the double integrator's closed-form LQR gain (a rigid one-link chain), the
//! Kleinman fixed point of a gain (Lyapunov solve by dense LU, for the n-link LQR gain) and
//! RADP learning on exact data.
#![allow(non_snake_case, missing_docs)]

use composite::chain::{
    ChainController, ChainFastLaw, ChainLearning, chain_fast_gain, chain_learn, chain_linear_closed_loop, chain_lqr_gain,
    fast_with_slow_action, relative_gain_error_of,
};
use flex_model::{ChainConfig, ChainModel, LinkConfig, TipConfig};
use nalgebra::DMatrix;
use sp_decompose::ChainDecomposition;

mod common;
use common::lyapunov;

/// Two flexible links of different lengths and mode counts (so that a link's offsets, lengths
/// or modes taken from the other link show).
fn uneven_two_link() -> ChainModel {
    let l1 = LinkConfig { n_modes: Some(2), ..LinkConfig::default() };
    let l2 = LinkConfig { n_modes: Some(3), length_m: 0.4, flexural_rigidity_n_m2: Some(0.8), ..LinkConfig::default() };
    ChainModel::new(&ChainConfig { links: vec![l1, l2], tip: TipConfig::default() }).unwrap()
}

/// A rigid base link and two flexible ones (one and two modes).
fn three_link() -> ChainModel {
    let rigid = LinkConfig { rigid: true, ..LinkConfig::default() };
    let f1 = LinkConfig { n_modes: Some(1), length_m: 0.4, ..LinkConfig::default() };
    let f2 = LinkConfig { n_modes: Some(2), length_m: 0.3, density_kg_per_m: 0.15, ..LinkConfig::default() };
    ChainModel::new(&ChainConfig { links: vec![rigid, f1, f2], tip: TipConfig { payload_kg: 0.05, payload_inertia_kg_m2: 2e-4 } }).unwrap()
}

/// ∂f/∂x of ẋ = f(x, u(x)) by central differences, u the controller's law.
fn closed_loop_jacobian(model: &ChainModel, c: &mut ChainController, x0: &[f64]) -> DMatrix<f64> {
    let (ns, n) = (x0.len(), model.n_links());
    let h = 1e-6;
    let mut a = DMatrix::zeros(ns, ns);
    let mut f = |x: &[f64]| {
        let mut u = vec![0.0; n];
        c.evaluate(0.0, x, &mut u).unwrap();
        let mut dx = vec![0.0; ns];
        model.dynamics(x, &u, &mut dx);
        dx
    };
    for j in 0..ns {
        let (mut xp, mut xm) = (x0.to_vec(), x0.to_vec());
        xp[j] += h;
        xm[j] -= h;
        let (p, m) = (f(&xp), f(&xm));
        for i in 0..ns {
            a[(i, j)] = (p[i] - m[i]) / (2.0 * h);
        }
    }
    a
}

fn rest_at(model: &ChainModel, sp: &[f64]) -> Vec<f64> {
    let mut x = vec![0.0; model.n_states()];
    x[..sp.len()].copy_from_slice(sp);
    x
}

#[test]
fn the_linearised_closed_loop_is_the_jacobian_of_the_arm_under_the_controller() {
    let laws = [
        ChainFastLaw::None,
        ChainFastLaw::Lq { r: 0.3 },
        ChainFastLaw::DEFAULT,
        ChainFastLaw::Reaching { r: 0.2, torque_bound_n_m: 2.0, boundary_width: 0.5, switching: 1 },
    ];
    for (model, sp) in [(uneven_two_link(), vec![0.6, -0.4]), (three_link(), vec![0.2, 0.5, -0.3])] {
        let n = model.n_links();
        let mut q = vec![4.0; n];
        q.extend((0..n).map(|i| 0.4 + 0.1 * i as f64));
        let r: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * i as f64).collect();
        let k = chain_lqr_gain(&model, &sp, &q, &r).unwrap();
        for law in laws {
            let mut c = ChainController::new(&model, &k, law, &sp, None).unwrap();
            let a = chain_linear_closed_loop(&model, &c).unwrap();
            let fd = closed_loop_jacobian(&model, &mut c, &rest_at(&model, &sp));
            // Central differences at h = 1e-6: truncation O(h²) and rounding ~1e-16·|f|/h; the
            // arm at rest has no first-order nonlinear term (h(q, q̇) is quadratic in q̇, and the
            // accelerations vanish at the equilibrium), so the two agree to the differencing
            // error: measured ≤ 1.1e-12 relative for the linear laws and sat. The tanh law's
            // cubic term (tanh s = s − s³/3, |S|/Φ ≈ 1e-3 at these steps, S carrying 1/ε) adds
            // 2.5e-6 (three links) and 6.3e-6 (two links).
            let tol = if matches!(law, ChainFastLaw::Reaching { switching: 1, .. }) { 1e-4 } else { 1e-10 };
            let err = (&a - &fd).norm() / a.norm();
            assert!(err < tol, "{n} links, {law:?}: |A - A_fd|/|A| = {err:e}");
            // The fast law acts: without it the closed loop differs.
            if law != ChainFastLaw::None {
                let c0 = ChainController::new(&model, &k, ChainFastLaw::None, &sp, None).unwrap();
                let a0 = chain_linear_closed_loop(&model, &c0).unwrap();
                assert!((&a - &a0).norm() > 1e-3 * a.norm(), "{law:?} does not change the loop");
            }
        }
    }
}

#[test]
fn the_slow_lqr_gain_of_a_rigid_link_is_the_double_integrators() {
    // One rigid link: J θ̈ = τ with J = J_h + ρL³/3 + m_pL² + J_p. For ẋ = [[0, 1], [0, 0]]x +
    // [0, 1/J]u the CARE gives K = [√(q₁/r), √((q₂ + 2J√(q₁r))/r)] in closed form.
    let link = LinkConfig { rigid: true, ..LinkConfig::default() };
    let tip = TipConfig { payload_kg: 0.3, payload_inertia_kg_m2: 1e-3 };
    let model = ChainModel::new(&ChainConfig { links: vec![link.clone()], tip }).unwrap();
    let j = link.joint_inertia_kg_m2 + link.density_kg_per_m * link.length_m.powi(3) / 3.0 + 0.3 * link.length_m.powi(2) + 1e-3;
    for (q1, q2, r) in [(10.0f64, 1.0f64, 1.0f64), (3.0, 0.2, 0.5), (1.0, 5.0, 4.0)] {
        let k = chain_lqr_gain(&model, &[0.7], &[q1, q2], &[r]).unwrap();
        let expected = [(q1 / r).sqrt(), ((q2 + 2.0 * j * (q1 * r).sqrt()) / r).sqrt()];
        // The CARE solver's residual is checked at 1e-10 relative; measured agreement 1e-15.
        for (got, want) in k.iter().zip(expected) {
            assert!((got - want).abs() < 1e-9 * want, "q = ({q1}, {q2}), r = {r}: {k:?} against {expected:?}");
        }
    }
}

#[test]
fn the_n_link_lqr_gain_is_the_kleinman_fixed_point_of_the_slow_subsystem() {
    // K is the LQR gain iff P of the Lyapunov equation (A − BK)ᵀP + P(A − BK) + Q + KᵀRK = 0
    // gives back K = R⁻¹BᵀP: checked with a dense LU solve, independent of the CARE solver.
    for (model, sp) in [(uneven_two_link(), vec![0.6, -0.4]), (three_link(), vec![0.2, 0.5, -0.3])] {
        let n = model.n_links();
        let q: Vec<f64> = (0..2 * n).map(|i| 1.0 + i as f64).collect();
        let r: Vec<f64> = (0..n).map(|i| 0.5 + i as f64).collect();
        let k = chain_lqr_gain(&model, &sp, &q, &r).unwrap();
        let dec = ChainDecomposition::new(&model, &sp).unwrap();
        let (a, b) = dec.slow();
        let km = DMatrix::from_row_slice(n, 2 * n, &k);
        let (qm, rm) = (DMatrix::from_diagonal(&q.clone().into()), DMatrix::from_diagonal(&r.clone().into()));
        let w = &qm + km.transpose() * &rm * &km;
        let p = lyapunov(&(a - b * &km), &w);
        let k_again = rm.try_inverse().unwrap() * b.transpose() * &p;
        // Both solves are backward stable on these 4×4 and 6×6 problems: measured 1e-14.
        let err = (&k_again - &km).norm() / km.norm();
        assert!(err < 1e-10, "{n} links: K from P differs by {err:e}\n{km}{k_again}");
    }
}

#[test]
fn the_fast_subsystem_carries_the_slow_laws_fast_time_action() {
    // A' = A^f − B^f[K_pCε, K_dC/√ε] on the lower block rows (DESIGN.md §12), written out entry by
    // entry here; K = 0 leaves A^f.
    let model = uneven_two_link();
    let sp = [0.3, 0.2];
    let dec = ChainDecomposition::new(&model, &sp).unwrap();
    let (af, bf) = dec.fast();
    let (n, nm) = (2, dec.n_modes());
    assert_eq!(fast_with_slow_action(&dec, &[0.0; 8]), *af);
    let k = [1.0, -0.5, 2.0, 0.3, 0.2, 1.5, -0.4, 0.8];
    let a = fast_with_slow_action(&dec, &k);
    let (c, eps) = (dec.rigid_coupling(), dec.epsilon());
    for i in 0..2 * nm {
        for j in 0..2 * nm {
            let mut want = af[(i, j)];
            if i >= nm {
                for p in 0..n {
                    for l in 0..n {
                        let (kp, kd) = (k[p * 2 * n + l], k[p * 2 * n + n + l]);
                        if j < nm {
                            want -= bf[(i, p)] * kp * c[(l, j)] * eps;
                        } else {
                            want -= bf[(i, p)] * kd * c[(l, j - nm)] / eps.sqrt();
                        }
                    }
                }
            }
            // Sums of a few products of O(1e2) numbers: 1e-12 relative.
            assert!((a[(i, j)] - want).abs() <= 1e-12 * want.abs().max(1.0), "A'[{i}][{j}] = {} against {want}", a[(i, j)]);
        }
    }
    // K_f is the LQ gain of (A', B^f): the same fixed-point check as the slow gain, Q_f = I, R_f = r I.
    let r = 0.15;
    let kf = chain_fast_gain(&dec, &k, r).unwrap();
    let w = DMatrix::identity(2 * nm, 2 * nm) + kf.transpose() * &kf * r;
    let p = lyapunov(&(&a - bf * &kf), &w);
    let again = bf.transpose() * &p / r;
    let err = (&again - &kf).norm() / kf.norm();
    assert!(err < 1e-9, "K_f from P differs by {err:e}");
    assert!(chain_fast_gain(&dec, &k, 0.0).unwrap_err().to_string().contains("controller.fast.lq_r"));
    assert!(chain_fast_gain(&dec, &k, f64::NAN).is_err());
}

#[test]
fn a_rigid_link_learns_the_double_integrators_gain_from_exact_data() {
    // No fast subsystem and the integrals carried exactly: RADP's Kleinman iteration converges to
    // the closed-form LQR gain of J θ̈ = τ.
    let link = LinkConfig { rigid: true, ..LinkConfig::default() };
    let tip = TipConfig { payload_kg: 0.2, payload_inertia_kg_m2: 5e-4 };
    let model = ChainModel::new(&ChainConfig { links: vec![link.clone()], tip }).unwrap();
    let j = link.joint_inertia_kg_m2 + link.density_kg_per_m * link.length_m.powi(3) / 3.0 + 0.2 * link.length_m.powi(2) + 5e-4;
    let mut opts = ChainLearning::default_for(1);
    opts.fast = ChainFastLaw::None;
    opts.sample_time_s = 1e-3;
    let (q1, q2, r): (f64, f64, f64) = (10.0, 1.0, 1.0);
    let res = chain_learn(&model, &[0.4], &opts).unwrap();
    let expected = [(q1 / r).sqrt(), ((q2 + 2.0 * j * (q1 * r).sqrt()) / r).sqrt()];
    let err = relative_gain_error_of(&res.k_learned, &expected).unwrap();
    // RK4 at 1 ms on a double integrator driven by a ZOH input is exact up to rounding; the
    // Kleinman iteration stops at its 1e-9 tolerance: measured 2e-10.
    assert!(err < 1e-7, "{:?} against {expected:?}: {err:e}", res.k_learned);
    assert!(relative_gain_error_of(&res.k_lqr, &expected).unwrap() < 1e-9, "{:?}", res.k_lqr);
    assert!((res.relative_error - relative_gain_error_of(&res.k_learned, &res.k_lqr).unwrap()).abs() < 1e-15);
    // The iteration starts from K_0 = [1, 1] and the data have full rank.
    let g0 = &res.radp.iterates.gains[0];
    assert_eq!((g0[(0, 0)], g0[(0, 1)]), (1.0, 1.0));
    assert!(res.radp.iterates.gains.len() >= 3, "{}", res.radp.iterates.gains.len());
    assert_eq!(res.radp.rank, res.radp.required_rank);
    // 10 s of data in 0.05 s rows.
    assert_eq!(res.radp.n_rows, 200);
    // A row interval below the sample time, or longer than the data, is refused by name.
    for (interval, duration) in [(1e-4, 10.0), (0.5, 0.2), (0.0, 10.0)] {
        let bad = ChainLearning { interval_s: interval, duration_s: duration, ..opts.clone() };
        let e = chain_learn(&model, &[0.4], &bad).unwrap_err().to_string();
        assert!(e.contains("interval_s"), "{interval}, {duration}: {e}");
    }
    let bad = ChainLearning { interval_s: 0.0, sample_time_s: 0.0, ..opts.clone() };
    assert!(chain_learn(&model, &[0.4], &bad).unwrap_err().to_string().contains("interval_s"));
    let e = chain_learn(&model, &[0.4, 0.1], &opts).unwrap_err().to_string();
    assert!(e.contains("setpoint"), "{e}");
}

#[test]
fn the_controller_logs_every_kth_evaluation_and_moves_its_setpoint() {
    let model = uneven_two_link();
    let sp = [0.3, 0.2];
    let k = chain_lqr_gain(&model, &sp, &[4.0, 4.0, 0.4, 0.4], &[1.0, 1.0]).unwrap();
    let mut c = ChainController::new(&model, &k, ChainFastLaw::Lq { r: 0.2 }, &sp, None).unwrap();
    c.start_log(3);
    let mut splits = vec![];
    let ns = model.n_states();
    for step in 0..7 {
        let x: Vec<f64> = (0..ns).map(|i| 1e-3 * ((i * 7 + step * 3) % 11) as f64).collect();
        let mut u = [0.0; 2];
        c.evaluate(step as f64 * 1e-3, &x, &mut u).unwrap();
        let s = c.last_split().clone();
        for i in 0..2 {
            assert_eq!(u[i], s.slow[i] + s.fast[i]);
            // The LQ law's torque is −S.
            assert_eq!(s.fast[i], -s.s[i]);
        }
        splits.push(s);
    }
    let log = c.take_log();
    // Evaluations 0, 3 and 6, each [τ^s, τ^f, S, w^f] of 2 numbers.
    assert_eq!(log.len(), 3 * 8);
    for (row, k) in log.chunks(8).zip([0, 3, 6]) {
        let s = &splits[k];
        let want: Vec<f64> = s.slow.iter().chain(&s.fast).chain(&s.s).chain(&s.tip_fast).copied().collect();
        assert_eq!(row, want.as_slice(), "logged row of evaluation {k}");
    }
    assert!(c.take_log().is_empty());
    // A new setpoint is linearised there.
    c.set_setpoint(&model, &[0.5, -0.1]).unwrap();
    assert_eq!(c.decomposition().theta(), &[0.5, -0.1]);
    let fresh = ChainController::new(&model, &k, ChainFastLaw::Lq { r: 0.2 }, &[0.5, -0.1], None).unwrap();
    assert_eq!(chain_linear_closed_loop(&model, &c).unwrap(), chain_linear_closed_loop(&model, &fresh).unwrap());
    assert!(c.set_setpoint(&model, &[0.5]).is_err());
}

#[test]
fn the_fast_part_of_the_tip_deflection_is_the_modes_less_their_quasi_steady_part() {
    // At rest at the setpoint with the deflection δ of one mode, τ^s = −K x^s and
    // w^f = φ(L)ᵀ(δ − z^sε) where z^s = qs τ^s: checked against the decomposition's own maps.
    let model = uneven_two_link();
    let sp = [0.3, 0.2];
    let k = chain_lqr_gain(&model, &sp, &[4.0, 4.0, 0.4, 0.4], &[1.0, 1.0]).unwrap();
    let mut c = ChainController::new(&model, &k, ChainFastLaw::None, &sp, None).unwrap();
    let dec = c.decomposition().clone();
    let mut x = rest_at(&model, &sp);
    // q occupies x[2..7]: link 1's two modes, then link 2's three.
    x[2] = 1e-3;
    x[6] = -2e-3;
    let mut u = [0.0; 2];
    c.evaluate(0.0, &x, &mut u).unwrap();
    let split = c.last_split().clone();
    let mut xs = [0.0; 4];
    dec.slow_state_into(&x, &sp, &mut xs).unwrap();
    for i in 0..2 {
        let want = -(0..4).map(|j| k[i * 4 + j] * xs[j]).sum::<f64>();
        assert!((split.slow[i] - want).abs() < 1e-15, "τ^s_{i}");
    }
    let zs = dec.quasi_steady_map() * nalgebra::DVector::from_column_slice(&split.slow);
    let eps = dec.epsilon();
    for (i, (o, nm)) in [(0usize, 2usize), (2, 3)].into_iter().enumerate() {
        let phi = &model.link_model(i).unwrap().integrals().phi_tip;
        let want: f64 = (0..nm).map(|j| phi[j] * (x[2 + o + j] - eps * zs[o + j])).sum();
        assert!((split.tip_fast[i] - want).abs() < 1e-12 * want.abs().max(1e-9), "w^f_{i}: {} against {want}", split.tip_fast[i]);
        assert!(want.abs() > 1e-6);
    }
    assert!(split.fast.iter().chain(&split.s).all(|v| *v == 0.0));
}

#[test]
fn the_chain_run_records_each_sample_once_across_its_segments() {
    use composite::chain::{ChainControl, chain_run};
    use flex_model::sim::Integrator;
    let cfg = ChainConfig { links: vec![LinkConfig::default(), LinkConfig::default()], tip: TipConfig::default() };
    let model = ChainModel::new(&cfg).unwrap();
    let k = chain_lqr_gain(&model, &[0.6, 0.4], &[4.0, 4.0, 0.4, 0.4], &[1.0, 1.0]).unwrap();
    let control = |integrator: Integrator| ChainControl {
        gain: k.clone(),
        fast: ChainFastLaw::DEFAULT,
        setpoints: vec![(0.0, vec![0.6, 0.4]), (0.5, vec![0.3, 0.1])],
        payloads: vec![(0.8, 0.3, 1.5e-3)],
        sample_time_s: 5e-3,
        horizon_s: 1.2,
        integrator,
        record_every: 4,
        truth_modes: None,
    };
    let (_, t) = chain_run(&cfg, &control(Integrator::Rk4 { substeps: 1 })).unwrap();
    // 240 samples recorded every 4th: 0, 0.02, …, 1.2 s, each once (the segments at 0.5 and
    // 0.8 s end on a sample that the next one starts with).
    assert_eq!(t.times.len(), 61);
    for (j, tk) in t.times.iter().enumerate() {
        assert!((tk - 0.02 * j as f64).abs() < 1e-9, "sample {j} at {tk}");
    }
    for series in t.theta.iter().chain(&t.tip).chain(&t.torque).chain(&t.tip_fast).chain(&t.q) {
        assert_eq!(series.len(), 61);
    }
    // The schedules as recorded: θ_d switches at 0.5 s, the payload at 0.8 s.
    for (j, tk) in t.times.iter().enumerate() {
        let want = if *tk < 0.5 - 1e-9 { [0.6, 0.4] } else { [0.3, 0.1] };
        assert_eq!([t.theta_d[0][j], t.theta_d[1][j]], want, "θ_d at {tk}");
        assert_eq!(t.payload_kg[j], if *tk < 0.8 - 1e-9 { 0.1 } else { 0.3 }, "payload at {tk}");
    }
    // The control's integrator is the one run: RK4 with 8 substeps of the 5 ms sample lies
    // closer to 32 substeps than a single step does (the arm's 16 Hz mode at 5 ms).
    let (_, fine) = chain_run(&cfg, &control(Integrator::Rk4 { substeps: 32 })).unwrap();
    let (_, mid) = chain_run(&cfg, &control(Integrator::Rk4 { substeps: 8 })).unwrap();
    let dist = |a: &[Vec<f64>], b: &[Vec<f64>]| a.iter().flatten().zip(b.iter().flatten()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let (d1, d8) = (dist(&t.q, &fine.q), dist(&mid.q, &fine.q));
    assert!(d8 < 0.5 * d1 && d1 > 0.0, "one substep {d1:e}, eight {d8:e}");
}

#[test]
fn an_n_link_scenario_resolves_to_the_options_it_names() {
    use composite::chain_spec::ChainSpec;
    use flex_model::sim::Integrator;
    let spec: ChainSpec = serde_json::from_value(serde_json::json!({
        "links": [{}, { "n_modes": 3 }],
        "setpoint": [{ "time_s": 0.0, "theta_rad": [0.2, -0.1] }, { "time_s": 1.0, "theta_rad": [0.4, 0.3] }],
        "payload": [{ "time_s": 1.5, "payload_kg": 0.3, "payload_inertia_kg_m2": 2e-3 }],
        "simulation": { "horizon_s": 3.0, "sample_time_s": 1e-3, "record_every": 7, "integrator": "dopri5", "rtol": 1e-7, "atol": 1e-9 },
        "controller": { "kind": "pd", "q": [1.0, 2.0, 3.0, 4.0], "r": [5.0, 6.0], "pd_gains": [2.5, 0.7],
            "fast": { "law": "super-twisting", "lq_r": 0.3, "k1": 0.4, "k2": 0.6 } },
        "learning": { "k0": [1.0, 0.0, 2.0, 0.0, 0.0, 1.0, 0.0, 2.0], "duration_s": 4.0, "interval_s": 0.02,
            "rank_tolerance": 1e-4, "tolerance": 1e-7, "max_iterations": 12,
            "exploration": { "amplitude_n_m": 0.08, "freq_min_rad_s": 0.4, "freq_max_rad_s": 2.5, "terms": 4, "seed": 9 } }
    }))
    .unwrap();
    spec.validate().unwrap();
    let o = spec.learning_options();
    assert_eq!(o.k0, vec![1.0, 0.0, 2.0, 0.0, 0.0, 1.0, 0.0, 2.0]);
    assert_eq!((o.q.clone(), o.r.clone()), (vec![1.0, 2.0, 3.0, 4.0], vec![5.0, 6.0]));
    assert_eq!((o.duration_s, o.interval_s, o.sample_time_s), (4.0, 0.02, 1e-3));
    // The amplitude is the total over the terms: 0.08 N m in 4 sines of 0.02 N m, per joint.
    assert_eq!(o.exploration, adp::radp::SumOfSines::seeded(2, 4, 0.02, 0.4, 2.5, 9));
    assert_eq!(o.fast, ChainFastLaw::SuperTwisting { r: 0.3, k1: 0.4, k2: 0.6 });
    assert_eq!((o.radp.rank_tolerance, o.radp.stop.tolerance, o.radp.stop.max_iterations), (1e-4, 1e-7, 12));
    assert_eq!(o.integrator, Integrator::DormandPrince { rtol: 1e-7, atol: 1e-9 });
    let c = spec.control(vec![0.5; 8], ChainFastLaw::None);
    assert_eq!(c.setpoints, vec![(0.0, vec![0.2, -0.1]), (1.0, vec![0.4, 0.3])]);
    assert_eq!(c.payloads, vec![(1.5, 0.3, 2e-3)]);
    assert_eq!((c.sample_time_s, c.horizon_s, c.record_every), (1e-3, 3.0, 7));
    assert_eq!(c.integrator, Integrator::DormandPrince { rtol: 1e-7, atol: 1e-9 });
    // Each switching kind and law maps to its own.
    for (law, want) in [
        (serde_json::json!({ "law": "none" }), ChainFastLaw::None),
        (serde_json::json!({ "law": "lq", "lq_r": 0.2 }), ChainFastLaw::Lq { r: 0.2 }),
        (
            serde_json::json!({ "law": "reaching", "switching": "tanh", "lq_r": 0.1, "torque_bound_n_m": 2.0, "boundary_width": 0.3 }),
            ChainFastLaw::Reaching { r: 0.1, torque_bound_n_m: 2.0, boundary_width: 0.3, switching: 1 },
        ),
        (
            serde_json::json!({ "law": "reaching", "switching": "sgn" }),
            ChainFastLaw::Reaching { r: 0.15, torque_bound_n_m: 1.0, boundary_width: 0.7, switching: 2 },
        ),
        (serde_json::json!({}), ChainFastLaw::DEFAULT),
    ] {
        let f: composite::chain_spec::ChainFastSpec = serde_json::from_value(law.clone()).unwrap();
        assert_eq!(f.law(), want, "{law}");
    }
    // Defaults: the documented setpoint, weights and the n-link name.
    let three: ChainSpec = serde_json::from_value(serde_json::json!({ "links": [{}, {}, {}] })).unwrap();
    assert_eq!(three.setpoints(), vec![(0.0, vec![0.6, 0.4, 0.2])]);
    assert_eq!(three.q(), vec![4.0, 4.0, 4.0, 0.4, 0.4, 0.4]);
    assert_eq!(three.r(), vec![1.0; 3]);
    assert_eq!(three.n(), 3);
}

#[test]
fn a_pd_run_applies_its_gains_per_joint_and_the_modes_are_the_models() {
    use composite::chain_spec::ChainSpec;
    let spec: ChainSpec = serde_json::from_value(serde_json::json!({
        "links": [{}, { "rigid": true }],
        "setpoint": [{ "time_s": 0.0, "theta_rad": [0.3, -0.2] }],
        "simulation": { "horizon_s": 0.5, "sample_time_s": 1e-3, "record_every": 5 },
        "controller": { "kind": "pd", "pd_gains": [2.5, 0.7], "fast": { "law": "none" } }
    }))
    .unwrap();
    let r = spec.run().unwrap();
    // From rest at θ = 0 (ψ = 0, ψ̇ = 0): τ^s_i(0) = −k_p(0 − θ_d,i).
    assert!((r.trajectory.torque_slow[0][0] - 2.5 * 0.3).abs() < 1e-15, "{:?}", r.trajectory.torque_slow[0][0]);
    assert!((r.trajectory.torque_slow[1][0] + 2.5 * 0.2).abs() < 1e-15);
    assert!(r.k_learned.is_none() && r.gain_error.is_none() && r.learning.is_none());
    // k_lqr in rows of 2n, the LQR gain of the first setpoint.
    let model = ChainModel::new(&spec.arm()).unwrap();
    let k = chain_lqr_gain(&model, &[0.3, -0.2], &spec.q(), &spec.r()).unwrap();
    assert_eq!(r.k_lqr, vec![k[..4].to_vec(), k[4..].to_vec()]);
    // The modes report: each flexible link's clamped-mass frequencies and shapes, none for a
    // rigid link, and the whole arm's free frequencies at θ = 0.
    let m = spec.modes().unwrap();
    let link = model.link_model(0).unwrap();
    let hz: Vec<f64> = link.omegas_rad_s().iter().map(|w| w / (2.0 * std::f64::consts::PI)).collect();
    assert_eq!(m.links[0].frequencies_hz, hz);
    assert_eq!(m.links[0].phi_tip, link.integrals().phi_tip);
    assert_eq!(m.links[0].lambda, link.modes().iter().map(|x| x.lambda()).collect::<Vec<_>>());
    assert_eq!(m.links[0].tip_body_kg, Some(model.tip_body(0).unwrap().0));
    assert!(m.links[1].frequencies_hz.is_empty() && m.links[1].phi_tip.is_empty());
    assert_eq!(m.links[1].tip_body_inertia_kg_m2, Some(model.tip_body(1).unwrap().1));
    assert_eq!(m.free_frequencies_hz, model.free_frequencies_hz(&[0.0, 0.0]).unwrap());
    assert!(m.truth_free_frequencies_hz.is_none());
}

#[test]
fn the_chain_run_refuses_schedules_it_cannot_run() {
    use composite::chain::{ChainControl, chain_run};
    use flex_model::sim::Integrator;
    let cfg = ChainConfig { links: vec![LinkConfig::default(), LinkConfig::default()], tip: TipConfig::default() };
    let base = ChainControl {
        gain: vec![1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0],
        fast: ChainFastLaw::None,
        setpoints: vec![(0.0, vec![0.1, 0.1])],
        payloads: vec![],
        sample_time_s: 1e-3,
        horizon_s: 0.5,
        integrator: Integrator::Rk4 { substeps: 1 },
        record_every: 10,
        truth_modes: None,
    };
    assert!(chain_run(&cfg, &base).is_ok());
    let cases: Vec<(ChainControl, &str)> = vec![
        (ChainControl { horizon_s: 0.0, ..base.clone() }, "horizon_s"),
        (ChainControl { horizon_s: f64::NAN, ..base.clone() }, "horizon_s"),
        (ChainControl { setpoints: vec![], ..base.clone() }, "setpoint"),
        (ChainControl { setpoints: vec![(0.0, vec![0.1])], ..base.clone() }, "setpoint (length)"),
        (ChainControl { setpoints: vec![(0.0, vec![0.1, f64::INFINITY])], ..base.clone() }, "setpoint"),
        (ChainControl { setpoints: vec![(-0.1, vec![0.1, 0.1])], ..base.clone() }, "setpoint time_s"),
        (ChainControl { setpoints: vec![(0.0, vec![0.1, 0.1]), (0.0, vec![0.2, 0.2])], ..base.clone() }, "setpoint time_s"),
        (ChainControl { setpoints: vec![(0.0, vec![0.1, 0.1]), (0.5, vec![0.2, 0.2])], ..base.clone() }, "setpoint time_s"),
        (ChainControl { payloads: vec![(0.0, 0.1, 0.0)], ..base.clone() }, "payload time_s"),
        (ChainControl { payloads: vec![(0.5, 0.1, 0.0)], ..base.clone() }, "payload time_s"),
        (ChainControl { payloads: vec![(0.3, 0.1, 0.0), (0.2, 0.1, 0.0)], ..base.clone() }, "payload time_s"),
        (ChainControl { payloads: vec![(0.2, -0.1, 0.0)], ..base.clone() }, "payload"),
        (ChainControl { payloads: vec![(0.2, 0.1, -1e-3)], ..base.clone() }, "payload"),
        (ChainControl { payloads: vec![(0.2, f64::NAN, 0.0)], ..base.clone() }, "payload"),
        (ChainControl { payloads: vec![(0.2, 0.1, f64::INFINITY)], ..base.clone() }, "payload"),
        (ChainControl { gain: vec![1.0; 7], ..base.clone() }, "gain"),
    ];
    for (c, name) in cases {
        match chain_run(&cfg, &c) {
            Err(composite::CompositeError::InvalidParameter { name: got, .. }) => assert_eq!(got, name, "{c:?}"),
            other => panic!("{name}: {other:?}"),
        }
    }
    // A payload's error value is the bad entry: the mass if it is bad, else the inertia.
    let e = chain_run(&cfg, &ChainControl { payloads: vec![(0.2, 0.1, -7.0)], ..base.clone() }).unwrap_err().to_string();
    assert!(e.contains("-7"), "{e}");
    // A controller that fails inside the run (a gain that overflows the torque) is reported as
    // its own error, not as the simulator's divergence.
    let huge =
        ChainControl { gain: vec![1e308, 0.0, 1e308, 0.0, 0.0, 1e308, 0.0, 1e308], fast: ChainFastLaw::Lq { r: 1.0 }, ..base.clone() };
    let e = chain_run(&cfg, &huge).unwrap_err();
    assert!(!matches!(e, composite::CompositeError::Model(flex_model::ModelError::Diverged { .. })), "{e:?}");
}

#[test]
fn the_gain_error_is_the_frobenius_ratio() {
    // ‖(−1, 0, 1)‖/‖(2, 2, 2)‖ = √2/√12.
    let e = relative_gain_error_of(&[1.0, 2.0, 3.0], &[2.0, 2.0, 2.0]).unwrap();
    assert!((e - (2.0f64 / 12.0).sqrt()).abs() < 1e-15, "{e}");
    assert!(relative_gain_error_of(&[1.0], &[1.0, 2.0]).is_err());
    assert!(relative_gain_error_of(&[1.0, 2.0], &[0.0, 0.0]).is_err());
    assert!(relative_gain_error_of(&[f64::NAN, 2.0], &[1.0, 0.0]).is_err());
}

#[test]
fn three_rigid_links_learn_their_lqr_gain_and_three_flexible_ones_split_their_torque() {
    // Three rigid links: the integrals are exact, but the arm is not linear (M(θ) and the
    // Coriolis terms vary over the exploration's motion), so RADP lands near the LQR gain of the
    // linearisation (itself checked as the Kleinman fixed point above), entry by entry in the
    // n × 2n layout.
    let rigid = LinkConfig { rigid: true, ..LinkConfig::default() };
    let cfg = ChainConfig { links: vec![rigid.clone(), rigid.clone(), rigid], tip: TipConfig::default() };
    let model = ChainModel::new(&cfg).unwrap();
    let sp = [0.3, -0.2, 0.4];
    let mut opts = ChainLearning::default_for(3);
    opts.fast = ChainFastLaw::None;
    opts.sample_time_s = 1e-3;
    // 20 s of 0.05 s rows; 12 small sines a joint for the 39 unknowns.
    opts.exploration = adp::radp::SumOfSines::seeded(3, 12, 0.001, 0.3, 3.0, 11);
    opts.duration_s = 20.0;
    // Sines this small (chosen to keep the nonlinearity's bias small) leave the smallest scaled
    // pivot of [I_xx, I_xu] below the default rank tolerance 1e-3 (rank 38 of 39 there); the
    // data are exact, so a numerical tolerance is the right one here.
    opts.radp.rank_tolerance = 1e-6;
    let res = chain_learn(&model, &sp, &opts).unwrap();
    let k = chain_lqr_gain(&model, &sp, &opts.q, &opts.r).unwrap();
    assert_eq!(res.k_learned.len(), 18);
    let err = relative_gain_error_of(&res.k_learned, &k).unwrap();
    // Measured 3.2e-3 at 1e-3 N m a sine, 1.1e-2 at 3e-3: first order in the motion, as a
    // nonlinearity's bias is (an indexing error would be O(1)).
    assert!(err < 1e-2, "{err:e}: {:?} against {k:?}", res.k_learned);
    assert_eq!(res.k_lqr, k);
    // Three flexible links under the LQ fast law: at every record τ = τ^s + τ^f and τ^f = −S,
    // joint by joint.
    use composite::chain::{ChainControl, chain_run};
    let flex = ChainConfig {
        links: vec![LinkConfig::default(), LinkConfig { n_modes: Some(1), ..LinkConfig::default() }, LinkConfig::default()],
        tip: TipConfig::default(),
    };
    let fm = ChainModel::new(&flex).unwrap();
    let q = [4.0, 4.0, 4.0, 0.4, 0.4, 0.4];
    let gain = chain_lqr_gain(&fm, &sp, &q, &[1.0; 3]).unwrap();
    let control = ChainControl {
        gain,
        fast: ChainFastLaw::Lq { r: 0.3 },
        setpoints: vec![(0.0, sp.to_vec())],
        payloads: vec![],
        sample_time_s: 1e-4,
        horizon_s: 0.3,
        integrator: flex_model::sim::Integrator::Rk4 { substeps: 1 },
        record_every: 50,
        truth_modes: None,
    };
    let (_, t) = chain_run(&flex, &control).unwrap();
    for i in 0..3 {
        for k in 0..t.times.len() {
            assert_eq!(t.torque[i][k], t.torque_slow[i][k] + t.torque_fast[i][k]);
            assert_eq!(t.torque_fast[i][k], -t.sliding[i][k], "joint {i}, record {k}");
        }
        assert!(t.torque_fast[i].iter().any(|v| v.abs() > 1e-6), "joint {i}: no fast torque");
    }
}

#[test]
fn the_n_link_super_twisting_state_integrates_the_elapsed_sample() {
    // u = D(−k1|S|^½ sgn S + v), v advanced after each evaluation by −k2 sgn(S)·Δt of the sample
    // that ended at it: at a fixed state the third torque differs from the second by the
    // integral over the first step, so twice the step gives twice the difference.
    let model = uneven_two_link();
    let sp = [0.3, 0.2];
    let k = chain_lqr_gain(&model, &sp, &[4.0, 4.0, 0.4, 0.4], &[1.0, 1.0]).unwrap();
    let law = ChainFastLaw::SuperTwisting { r: 0.2, k1: 0.5, k2: 0.8 };
    let mut x = rest_at(&model, &sp);
    x[2] = 1e-3;
    x[9] = -2e-2;
    let third_minus_second = |step: f64| {
        let mut c = ChainController::new(&model, &k, law, &sp, None).unwrap();
        let mut u = [0.0; 2];
        let mut fast = vec![];
        for j in 0..3 {
            c.evaluate(j as f64 * step, &x, &mut u).unwrap();
            fast.push(c.last_split().fast.clone());
        }
        // The first two evaluations see v = 0: the same torque.
        assert_eq!(fast[0], fast[1]);
        [fast[2][0] - fast[1][0], fast[2][1] - fast[1][1]]
    };
    let (a, b) = (third_minus_second(0.01), third_minus_second(0.02));
    for i in 0..2 {
        assert!(a[i].abs() > 1e-9, "{a:?}");
        // Linear in the step: rounding only.
        assert!((b[i] - 2.0 * a[i]).abs() <= 1e-12 * a[i].abs().max(1e-9), "{a:?} {b:?}");
    }
}

#[test]
fn an_n_link_scenario_without_a_name_is_the_n_link_arm() {
    let s: composite::chain_spec::ChainSpec = serde_json::from_value(serde_json::json!({ "links": [{}] })).unwrap();
    assert_eq!(s.name, "n-link arm");
}
