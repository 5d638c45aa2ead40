//! adp against CAREX (multiprecision references), closed forms, Jiang & Jiang's published
//! iterates, and a second method (model-based Kleinman vs data-driven RADP).

#![allow(non_snake_case, missing_docs)]

mod common;
use adp::radp::{RadpData, RadpOptions, SumOfSines, integrand_len, radp, write_integrand};
use adp::{AdpError, CareOptions, KleinmanOptions, care, care_with, kleinman, lyap, lyap_residual, mat_from_row_major};
use common::{load, mat_f64};
use faer::Mat;
use flex_model::sim::{Integrand, LinearPlant, SimOptions, simulate_with_integrals};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

fn mat(v: &serde_json::Value) -> Mat<f64> {
    let (d, r, c) = mat_f64(v);
    mat_from_row_major(&d, r, c)
}

fn rel(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    (a - b).norm_l2() / b.norm_l2()
}

#[test]
fn carex_cases_match_their_references() {
    let dir = common::data_dir().join("care");
    let mut names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    names.sort();
    assert_eq!(names.len(), 13);
    for name in names {
        let case = load(&format!("care/{name}"));
        let (a, b, q, r, x_ref) = (mat(&case["A"]), mat(&case["B"]), mat(&case["Q"]), mat(&case["R"]), mat(&case["X_ref"]));
        // The case file's own tolerance: max(100·κ·ε, 10× the best double-precision solver's error).
        let tol = case["suggested_tol_X_rel"].as_f64().unwrap();
        let sol = care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap_or_else(|e| panic!("{name}: {e}"));
        let err = rel(&sol.X, &x_ref);
        eprintln!(
            "CAREX {name}: rel err {err:.3e} (tol {tol:.1e}), forward-error estimate {:.1e}, sign its {}, newton {}, twofold {}, cond {:.2e}",
            sol.forward_error, sol.sign_iterations, sol.newton_steps, sol.twofold_steps, sol.subspace_condition
        );
        assert!(err <= tol, "{name}: relative error {err:e} > {tol:e}");
        // max|R_ii|/min|R_ii| of the subspace basis: at least 1.
        assert!(sol.subspace_condition >= 1.0 && sol.subspace_condition.is_finite(), "{name}: {}", sol.subspace_condition);
        // The estimate is of the vectorised 1-norm; ‖E‖_F/‖X‖_F ≤ n·‖vec E‖₁/‖vec X‖₁, so it
        // bounds the Frobenius error measured against the multiprecision reference after that
        // factor. It must also say something: within 1e6 of the error or at the ε level.
        let n = a.nrows() as f64;
        assert!(err <= n * sol.forward_error, "{name}: error {err:e} above n × estimate {:e}", sol.forward_error);
        assert!(sol.closed_loop_max_real < 0.0, "{name}");
    }
}

#[test]
fn twofold_refinement_reaches_the_references_to_working_precision() {
    // With the refinement always on, X converges to the double nearest the true solution
    // whatever the conditioning: the references are multiprecision, so each case must agree to a
    // few ε. 8ε leaves a factor 14 over the largest error measured (1.3e-16, pycontrol).
    let dir = common::data_dir().join("care");
    let always = CareOptions { twofold_below: f64::INFINITY, ..CareOptions::default() };
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        let case = load(&format!("care/{name}"));
        let (a, b, q, r, x_ref) = (mat(&case["A"]), mat(&case["B"]), mat(&case["Q"]), mat(&case["R"]), mat(&case["X_ref"]));
        let sol = care_with(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), &always).unwrap_or_else(|e| panic!("{name}: {e}"));
        let err = rel(&sol.X, &x_ref);
        assert!(sol.twofold_steps >= 1, "{name}");
        assert!(err <= 8.0 * f64::EPSILON, "{name}: relative error {err:e} after {} twofold steps", sol.twofold_steps);
    }
    // The option is checked; off means off.
    let case = load("care/carex_2_4.json");
    let (a, b, q, r) = (mat(&case["A"]), mat(&case["B"]), mat(&case["Q"]), mat(&case["R"]));
    for bad in [-1.0, f64::NAN] {
        let e = care_with(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), &CareOptions { twofold_below: bad, ..CareOptions::default() });
        assert!(matches!(e, Err(AdpError::InvalidParameter { name: "twofold_below", .. })), "{bad}: {e:?}");
    }
    let off =
        care_with(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), &CareOptions { twofold_below: 0.0, ..CareOptions::default() }).unwrap();
    assert_eq!(off.twofold_steps, 0);
    // The forward-error estimate is a measurement only: without it X is the same to the bit and
    // no bound is claimed.
    let on = care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap();
    let bare =
        care_with(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), &CareOptions { estimate_forward_error: false, ..CareOptions::default() })
            .unwrap();
    assert!(bare.X == on.X && bare.forward_error == f64::INFINITY && on.forward_error.is_finite());
}

#[test]
fn lyap_by_residual_and_against_care() {
    // At the CARE solution X, the closed-loop Lyapunov equation with Q + KᵀRK returns X.
    for name in ["carex_1_3.json", "carex_1_5.json", "rand_n10_seed10.json", "carex_3_1.json"] {
        let case = load(&format!("care/{name}"));
        let (a, b, q, r) = (mat(&case["A"]), mat(&case["B"]), mat(&case["Q"]), mat(&case["R"]));
        let sol = care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap();
        let acl = &a - &b * &sol.K;
        let qk = &q + sol.K.transpose() * &r * &sol.K;
        let p = lyap(acl.as_ref(), qk.as_ref()).unwrap();
        // Both are backward stable: agreement to 1e-10 relative (κ of these cases ≲ 1e2).
        assert!(rel(&p.P, &sol.X) < 1e-10, "{name}: {}", rel(&p.P, &sol.X));
        assert!(p.normalised_residual < 1e-14, "{name}: {}", p.normalised_residual);
    }
    // Non-Hurwitz A: the Kronecker path, checked by residual.
    let a = mat_from_row_major(&[1.0, 2.0, 0.0, -3.0], 2, 2);
    let q = mat_from_row_major(&[1.0, 0.0, 0.0, 1.0], 2, 2);
    let p = lyap(a.as_ref(), q.as_ref()).unwrap();
    assert!(lyap_residual(a.as_ref(), q.as_ref(), p.P.as_ref()) < 1e-15);
    // λ_i + λ_j = 0: singular.
    let a = mat_from_row_major(&[1.0, 0.0, 0.0, -1.0], 2, 2);
    assert!(matches!(lyap(a.as_ref(), q.as_ref()), Err(AdpError::Singular { .. })));
}

#[test]
fn care_across_the_small_kernel_boundary() {
    // n = 15, 16 run the sign iteration on the small kernels (2n ≤ 32), n = 17, 18 on faer.
    // Independent checks on both sides: the residual (to 1e-13 normalised, 100× over the
    // ~1e-15 measured) and the closed-loop spectrum recomputed by faer's eigensolver, not ours.
    use faer::linalg::solvers::DenseSolveCore;
    let mut rng = adp::radp::SplitMix64::new(31);
    for n in 15..=18 {
        let m = 2;
        let mut rnd = || rng.next_f64() - 0.5;
        let scale = (12.0 / n as f64).sqrt();
        let a = Mat::from_fn(n, n, |_, _| scale * rnd());
        let b = Mat::from_fn(n, m, |_, _| rnd());
        let (q, r) = (Mat::<f64>::identity(n, n), Mat::<f64>::identity(m, m));
        let sol = care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap();
        assert!(sol.normalised_residual < 1e-13, "n = {n}: {}", sol.normalised_residual);
        let g = &b * r.partial_piv_lu().inverse() * b.transpose();
        let res = a.transpose() * &sol.X + &sol.X * &a - &sol.X * &g * &sol.X + &q;
        let den = q.norm_l2() + 2.0 * a.norm_l2() * sol.X.norm_l2() + sol.X.norm_l2().powi(2) * g.norm_l2();
        assert!(res.norm_l2() / den < 1e-13, "n = {n}: recomputed residual");
        let acl = &a - &b * &sol.K;
        let max_re = acl.eigenvalues().unwrap().iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
        assert!(max_re < 0.0 && (max_re - sol.closed_loop_max_real).abs() < 1e-10, "n = {n}: {max_re} vs {}", sol.closed_loop_max_real);
    }
}

/// (A, B, Q, R, K_0) of the default slow problem.
type Problem = (Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>);

fn slow_problem(b: f64) -> Problem {
    (
        mat_from_row_major(&[0.0, 1.0, 0.0, 0.0], 2, 2),
        mat_from_row_major(&[0.0, b], 2, 1),
        mat_from_row_major(&[1.0, 0.0, 0.0, 0.1], 2, 2),
        mat_from_row_major(&[1.0], 1, 1),
        mat_from_row_major(&[3.0, 5.0], 1, 2),
    )
}

#[test]
fn kleinman_on_the_default_slow_problem_is_newton_for_sqrt_one() {
    // For B = [0; b], K_1 follows Newton's iteration for √(q1/r) = 1 from 3:
    // k ← (k + 1/k)/2 = 3, 1.6667, 1.1333, 1.00784, 1.0000305 (closed form, DESIGN.md §5).
    for b in [1.0 / 2.2411, 1.0 / 2.3411, 1.0 / 2.4411] {
        let (a, bm, q, r, k0) = slow_problem(b);
        let res = kleinman(a.as_ref(), bm.as_ref(), q.as_ref(), r.as_ref(), k0.as_ref(), &KleinmanOptions::default()).unwrap();
        let mut k = 3.0;
        for g in res.gains.iter().take(6) {
            assert!((g[(0, 0)] - k).abs() < 1e-12, "{} vs {k}", g[(0, 0)]);
            k = 0.5 * (k + 1.0 / k);
        }
        let k2 = (0.1f64 + 2.0 / b).sqrt();
        assert!((res.K()[(0, 0)] - 1.0).abs() < 1e-12 && (res.K()[(0, 1)] - k2).abs() < 1e-12);
        let c = care(a.as_ref(), bm.as_ref(), q.as_ref(), r.as_ref()).unwrap();
        assert!(rel(res.P(), &c.X) < 1e-12);
        // One value matrix per iteration, one more gain (K_0), one change per step after the first.
        assert!(res.iterations() >= 5 && res.iterations() == res.values.len() && res.gains.len() == res.values.len() + 1);
        assert_eq!(res.changes.len(), res.values.len() - 1);
    }
    // K_0 = [0, 1] leaves the double integrator's closed loop [[0, 1], [0, −1]] with an
    // eigenvalue exactly 0: not Hurwitz, K_0 is refused before any Lyapunov solve.
    let (a, bm, q, r, _) = slow_problem(1.0);
    let k0 = mat_from_row_major(&[0.0, 1.0], 1, 2);
    let e = kleinman(a.as_ref(), bm.as_ref(), q.as_ref(), r.as_ref(), k0.as_ref(), &KleinmanOptions::default());
    assert!(matches!(e, Err(AdpError::NotStabilising { name: "K0", max_real }) if max_real == 0.0), "{e:?}");
}

/// Seeded random stabilisable systems: Kleinman's P_k decrease monotonically (P_k − P_{k+1} ⪰ 0)
/// and every K_k stabilises; the limit equals `care`.
#[test]
fn kleinman_is_monotone_on_random_systems() {
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    let mut runner = TestRunner::new_with_rng(
        Config { cases: 1000, max_global_rejects: 100_000, ..Config::default() },
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    );
    let strategy = (2usize..=5, 1usize..=2, prop::collection::vec(-2.0f64..2.0, 25 + 10 + 25));
    let (refused, large) = (std::cell::Cell::new(0usize), std::cell::Cell::new(0usize));
    runner
        .run(&strategy, |(n, m, v)| {
            let a = Mat::from_fn(n, n, |i, j| v[i * 5 + j]);
            let b = Mat::from_fn(n, m, |i, j| v[25 + i * 2 + j]);
            let q = Mat::<f64>::identity(n, n);
            let r = Mat::<f64>::identity(m, m);
            // A stabilising K_0 from the CARE with a large Q (a different problem).
            // A care refusal must be the PBH test's (a draw with an uncontrollable unstable mode);
            // such draws are rejected and counted, any other error fails the case.
            let c0 = match care(a.as_ref(), b.as_ref(), (&q * 100.0).as_ref(), r.as_ref()) {
                Ok(c0) => c0,
                Err(AdpError::NotStabilisable { .. }) => {
                    refused.set(refused.get() + 1);
                    return Err(TestCaseError::reject("not stabilisable"));
                }
                Err(e) => return Err(TestCaseError::fail(e.to_string())),
            };
            let c = care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).map_err(|e| TestCaseError::fail(e.to_string()))?;
            // Nearly unstabilisable draws (‖X‖ > 1e4) put the Lyapunov solves at their round-off
            // floor; they are rejected and counted (proptest then draws more, so 1000 cases are
            // accepted).
            if c.X.norm_l2() >= 1e4 {
                large.set(large.get() + 1);
            }
            prop_assume!(c.X.norm_l2() < 1e4);
            // The stopping rule is absolute: scale it to the solution (1e-10·‖X‖).
            let tolerance = 1e-10 * c.X.norm_l2();
            let res = kleinman(
                a.as_ref(),
                b.as_ref(),
                q.as_ref(),
                r.as_ref(),
                c0.K.as_ref(),
                &KleinmanOptions { tolerance, max_iterations: 200 },
            )
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
            for w in res.values.windows(2) {
                let d = &w[0] - &w[1];
                let ev = d.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
                let scale = w[0].norm_l2();
                // Monotone up to round-off of the Lyapunov solves (1e-9 relative).
                prop_assert!(ev.iter().all(|&e| e >= -1e-9 * scale), "not monotone: {:?}", ev);
            }
            for g in &res.gains {
                let acl = &a - &b * g;
                let max = acl.eigenvalues().unwrap().iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
                prop_assert!(max < 0.0);
            }
            prop_assert!(rel(res.P(), &c.X) < 1e-7, "limit {}", rel(res.P(), &c.X));
            Ok(())
        })
        .unwrap();
    // Measured: 0 refused and 24 nearly unstabilisable draws for the 1000 accepted (seeded);
    // more than 5 % rejected would mean the test no longer tests what it says.
    eprintln!("KLEINMAN PROPTEST: 1000 accepted, {} not stabilisable, {} with ‖X‖ ≥ 1e4", refused.get(), large.get());
    assert!(refused.get() + large.get() < 50, "{} + {} rejected", refused.get(), large.get());
}

/// The RADP integrand as simulation integral states.
struct RadpIntegrand {
    n: usize,
    m: usize,
}
impl Integrand for RadpIntegrand {
    fn n_integrals(&self) -> usize {
        integrand_len(self.n, self.m)
    }
    fn eval(&self, _t: f64, x: &[f64], u: &[f64], out: &mut [f64]) {
        write_integrand(x, u, out)
    }
}

/// `count` data intervals of `interval` seconds, simulated at the sample time `dt`.
struct Sampling {
    interval: f64,
    count: usize,
    dt: f64,
}

/// Simulates ẋ = Ax + Bu under u = −K_0x + e with exact integrals and returns the RADP data.
fn collect(a: &Mat<f64>, b: &Mat<f64>, k0: &Mat<f64>, x0: &[f64], e: &SumOfSines, sampling: Sampling) -> RadpData {
    let Sampling { interval, count, dt } = sampling;
    let (n, m) = (a.nrows(), b.ncols());
    let ar: Vec<f64> = (0..n * n).map(|i| a[(i / n, i % n)]).collect();
    let br: Vec<f64> = (0..n * m).map(|i| b[(i / m, i % m)]).collect();
    let plant = LinearPlant::new(&ar, &br, n, m).unwrap();
    let mut ev = vec![0.0; m];
    let mut ctrl = |t: f64, x: &[f64], u: &mut [f64]| {
        e.eval(t, &mut ev).unwrap();
        for j in 0..m {
            u[j] = ev[j] - (0..n).map(|i| k0[(j, i)] * x[i]).sum::<f64>();
        }
    };
    let per = (interval / dt).round() as usize;
    let opts = SimOptions {
        sample_time_s: dt,
        horizon_s: interval * count as f64,
        record_every: per,
        divergence_limit: 1e12,
        ..Default::default()
    };
    let traj = simulate_with_integrals(&plant, &mut ctrl, Some(&RadpIntegrand { n, m }), x0, &opts).unwrap();
    RadpData::from_integrals(n, m, &traj.states, &traj.integrals).unwrap()
}

#[test]
fn radp_on_exact_data_reproduces_kleinman() {
    // Exact integrals of a linear plant: each RADP step solves a consistent system whose
    // solution is the Kleinman step, so the iterates agree to the LS round-off (cond ~1e3-1e4).
    let (a, b, q, r, k0) = slow_problem(1.0 / 2.3411);
    let e = SumOfSines::multisine(10, 1.0, 0.2, 2.2);
    let data = collect(&a, &b, &k0, &[0.5, 0.0], &e, Sampling { interval: 0.05, count: 200, dt: 1e-3 });
    let learned = radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &RadpOptions::default()).unwrap();
    let model =
        kleinman(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), k0.as_ref(), &KleinmanOptions { tolerance: 1e-8, max_iterations: 50 })
            .unwrap();
    assert_eq!(learned.iterates.gains.len(), model.gains.len());
    for (gl, gm) in learned.iterates.gains.iter().zip(&model.gains) {
        assert!((gl - gm).norm_l2() < 1e-10 * gm.norm_l2(), "{gl:?} vs {gm:?}");
    }
    assert_eq!(learned.rank, 5);
}

#[test]
fn radp_names_an_initial_gain_that_does_not_stabilise() {
    // Off-policy: the data come from the stabilising behaviour gain k0; the iteration starts
    // from another gain. With b = 1/J, A − BK = [0 1; −k1/J −k2/J]: K = [−3, 5] has a positive
    // eigenvalue (P_0 indefinite), K = [0, 2] the eigenvalue 0 (λ + λ = 0: Θ_0 singular).
    // Either way the error names K0, not the least-squares matrix.
    let (a, b, q, r, k0) = slow_problem(1.0 / 2.3411);
    let e = SumOfSines::multisine(10, 1.0, 0.2, 2.2);
    let data = collect(&a, &b, &k0, &[0.5, 0.0], &e, Sampling { interval: 0.05, count: 200, dt: 1e-3 });
    for (k, why) in [([-3.0, 5.0], "P_0 is not positive definite"), ([0.0, 2.0], "Θ_0 is singular")] {
        let bad = mat_from_row_major(&k, 1, 2);
        match radp(&data, q.as_ref(), r.as_ref(), bad.as_ref(), &RadpOptions::default()) {
            Err(AdpError::InitialGainNotStabilising { method: "RADP", why: w }) => assert!(w.contains(why), "{k:?}: {w}"),
            other => panic!("{k:?}: {:?}", other.map(|r| r.K().to_owned())),
        }
    }
    // The behaviour gain itself passes its first evaluation.
    assert!(radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &RadpOptions::default()).is_ok());
}

#[test]
fn jiang_book_example_2_2() {
    let ex = load("jiang_book_example_2_2.json");
    let (a, b, q, r, k0) = (mat(&ex["A"]), mat(&ex["B"]), mat(&ex["Q"]), mat(&ex["R"]), mat(&ex["K0"]));
    let x0: Vec<f64> = ex["x0"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let ec = &ex["exploration"];
    let f = |k: &str| ec[k].as_f64().unwrap();
    let e = SumOfSines::seeded(
        2,
        ec["terms_per_channel"].as_u64().unwrap() as usize,
        f("amplitude_per_term"),
        f("freq_min_rad_s"),
        f("freq_max_rad_s"),
        ec["seed"].as_u64().unwrap(),
    );
    let data = collect(
        &a,
        &b,
        &k0,
        &x0,
        &e,
        Sampling { interval: ex["interval_s"].as_f64().unwrap(), count: ex["n_intervals"].as_u64().unwrap() as usize, dt: 1e-4 },
    );
    let opts = RadpOptions { stop: KleinmanOptions { tolerance: 1e-8, max_iterations: 10 }, ..Default::default() };
    let res = radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &opts).unwrap();
    let published = &ex["published_iterates"];
    // Published to 4 decimals for one MATLAB draw of the exploration; iterates are determined
    // by the (exact) data up to the LS round-off at cond ~5e13: 1e-3 relative per DESIGN.md.
    for k in 1..=4 {
        let p = mat(&published[format!("K_{k}")]);
        let err = rel(&res.iterates.gains[k], &p);
        assert!(err < 1e-3, "K_{k}: relative error {err:e}");
    }
    let kopt = mat(&ex["K_opt_scipy"]);
    let err = rel(res.K(), &kopt);
    eprintln!("JIANG final rel err {err:e}, cond {:e}, scaled {:e}, rank {}", res.condition, res.scaled_condition, res.rank);
    assert!(err < 1e-4, "final K: {err:e}");
}

#[test]
fn bad_inputs_are_typed_errors() {
    let (a, b, q, r, k0) = slow_problem(0.5);
    let a3 = Mat::<f64>::zeros(2, 3);
    assert!(matches!(care(a3.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()), Err(AdpError::Shape { name: "A", .. })));
    let b3 = Mat::<f64>::zeros(3, 1);
    assert!(matches!(care(a.as_ref(), b3.as_ref(), q.as_ref(), r.as_ref()), Err(AdpError::Shape { name: "B", .. })));
    let mut an = a.clone();
    an[(0, 1)] = f64::NAN;
    assert!(matches!(care(an.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()), Err(AdpError::NonFinite { name: "A", .. })));
    let qa = mat_from_row_major(&[1.0, 0.5, 0.0, 1.0], 2, 2);
    assert!(matches!(care(a.as_ref(), b.as_ref(), qa.as_ref(), r.as_ref()), Err(AdpError::NotSymmetric { name: "Q", .. })));
    // Kleinman and RADP need Q ⪰ 0 (care accepts a symmetric indefinite Q, see its docs).
    let qi = mat_from_row_major(&[1.0, 0.0, 0.0, -1.0], 2, 2);
    assert!(matches!(
        kleinman(a.as_ref(), b.as_ref(), qi.as_ref(), r.as_ref(), k0.as_ref(), &KleinmanOptions::default()),
        Err(AdpError::NotDefinite { name: "Q", .. })
    ));
    let r0 = mat_from_row_major(&[0.0], 1, 1);
    assert!(matches!(care(a.as_ref(), b.as_ref(), q.as_ref(), r0.as_ref()), Err(AdpError::NotDefinite { name: "R", .. })));
    // Unstabilisable: an unstable mode that B does not reach.
    let au = mat_from_row_major(&[1.0, 0.0, 0.0, -1.0], 2, 2);
    let bu = mat_from_row_major(&[0.0, 1.0], 2, 1);
    assert!(
        matches!(care(au.as_ref(), bu.as_ref(), q.as_ref(), r.as_ref()), Err(AdpError::NotStabilisable { re, .. }) if (re - 1.0).abs() < 1e-12)
    );
    // Non-stabilising K_0.
    let kbad = mat_from_row_major(&[-1.0, 0.0], 1, 2);
    assert!(matches!(
        kleinman(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), kbad.as_ref(), &KleinmanOptions::default()),
        Err(AdpError::NotStabilising { name: "K0", .. })
    ));
    // Tolerances must be > 0 and caps ≥ 1.
    for tolerance in [0.0, -1.0, f64::NAN] {
        let o = KleinmanOptions { tolerance, max_iterations: 10 };
        assert!(matches!(
            kleinman(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), k0.as_ref(), &o),
            Err(AdpError::InvalidParameter { .. })
        ));
    }
    // lyap: an eigenvalue exactly 0 is not Hurwitz; the Kronecker form is then singular (0 + 0 = 0).
    let a0 = mat_from_row_major(&[0.0, 1.0, 0.0, -1.0], 2, 2);
    assert!(matches!(lyap(a0.as_ref(), q.as_ref()), Err(AdpError::Singular { .. })), "{:?}", lyap(a0.as_ref(), q.as_ref()));
    // The residual of a wrong P: P = 0 leaves ‖Q‖/‖Q‖ = 1.
    let stable = mat_from_row_major(&[-1.0, 0.0, 0.0, -2.0], 2, 2);
    assert_eq!(lyap_residual(stable.as_ref(), q.as_ref(), Mat::<f64>::zeros(2, 2).as_ref()), 1.0);
    // Iteration cap.
    let capped =
        kleinman(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), k0.as_ref(), &KleinmanOptions { tolerance: 1e-12, max_iterations: 2 });
    assert!(matches!(capped, Err(AdpError::NotConverged { iterations: 2, .. })));
    // No exploration: u = −K_0x, the rank condition fails (DESIGN.md §9 item 4).
    let silent = SumOfSines::multisine(1, 0.0, 1.0, 1.0);
    let data = collect(&a, &b, &k0, &[0.5, 0.1], &silent, Sampling { interval: 0.05, count: 200, dt: 1e-3 });
    match radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &RadpOptions::default()) {
        // u = −K_0x makes I_xu a combination of I_xx's three columns: rank exactly 3 (a
        // rank test that fails for the wrong reason, e.g. 0 from a degenerate factorisation, fails here).
        Err(AdpError::InsufficientExcitation { rank, required: 5, .. }) => assert_eq!(rank, 3, "rank {rank}"),
        other => panic!("{other:?}"),
    }
    // RADP cap.
    let e = SumOfSines::multisine(10, 1.0, 0.2, 2.2);
    let data = collect(&a, &b, &k0, &[0.5, 0.0], &e, Sampling { interval: 0.05, count: 200, dt: 1e-3 });
    let opts = RadpOptions { stop: KleinmanOptions { tolerance: 1e-14, max_iterations: 3 }, ..Default::default() };
    assert!(matches!(radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &opts), Err(AdpError::NotConverged { method: "RADP", .. })));
    // The rank tolerance is a fraction in (0, 1); the data-fit bound is > 0.
    for tol in [0.0, 1.0, f64::NAN] {
        let opts = RadpOptions { rank_tolerance: tol, ..Default::default() };
        assert!(matches!(
            radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &opts),
            Err(AdpError::InvalidParameter { name: "rank_tolerance", .. })
        ));
    }
    let opts = RadpOptions { max_relative_residual: 0.0, ..Default::default() };
    assert!(matches!(
        radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &opts),
        Err(AdpError::InvalidParameter { name: "max_relative_residual", .. })
    ));
    // Samples beyond the last boundary are read but make no row.
    let d = RadpData::from_samples(1, 1, &[0.0, 0.1, 0.2, 0.3], &[0.0, 1.0, 2.0, 3.0], &[1.0; 4], &[0, 2]).unwrap();
    assert_eq!(d.n_rows(), 1);
    let e = RadpData::from_samples(2, 2, &[0.0, 0.1], &[0.0; 4], &[0.0; 6], &[0, 1]);
    assert!(matches!(e, Err(AdpError::Shape { name: "inputs", expected_rows: 2, found_rows: 3, .. })), "{e:?}");
    // An options file without the data-fit bound means no bound.
    let mut v = serde_json::to_value(RadpOptions::default()).unwrap();
    v.as_object_mut().unwrap().remove("max_relative_residual");
    assert_eq!(serde_json::from_value::<RadpOptions>(v).unwrap().max_relative_residual, f64::INFINITY);
    // Sampled data of the wrong shape name the rows found.
    let e = RadpData::from_samples(2, 1, &[0.0, 0.1, 0.2], &[0.0; 4], &[0.0; 3], &[0, 2]);
    assert!(matches!(e, Err(AdpError::Shape { name: "states", expected_rows: 3, found_rows: 2, .. })), "{e:?}");
    let k_wrong = Mat::<f64>::zeros(2, 2);
    assert!(matches!(
        radp(&data, q.as_ref(), r.as_ref(), k_wrong.as_ref(), &RadpOptions::default()),
        Err(AdpError::Shape { name: "K0", .. })
    ));
}

/// The near-marginal family: A = T·diag([δ 1; −1 δ], [−δ 1; −1 −δ])·T⁻¹ (eigenvalues ±δ ± i)
/// with a unimodular T, one input, Q = CᵀC with C = c·e₁ᵀ, R = 1. For small c the LQR mirrors
/// the unstable pair to ≈ −δ ± i and keeps the stable one: the closed loop lies ≈ δ from the
/// imaginary axis (relative to its spectral radius ≈ 1), the Hamiltonian's eigenvalues too.
fn near_marginal(delta: f64, c: f64) -> (Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>) {
    let a0 = Mat::from_fn(4, 4, |i, j| match (i, j) {
        (0, 0) | (1, 1) => delta,
        (2, 2) | (3, 3) => -delta,
        (0, 1) | (2, 3) => 1.0,
        (1, 0) | (3, 2) => -1.0,
        _ => 0.0,
    });
    // T = I + superdiagonal ones, T⁻¹ = the upper triangle of alternating ±1.
    let t = Mat::from_fn(4, 4, |i, j| if j == i || j == i + 1 { 1.0 } else { 0.0 });
    let tinv = Mat::from_fn(4, 4, |i, j| {
        if j < i {
            0.0
        } else if (j - i) % 2 == 0 {
            1.0
        } else {
            -1.0
        }
    });
    assert!(rel(&(&t * &tinv), &Mat::identity(4, 4)) == 0.0);
    let b = Mat::from_fn(4, 1, |i, _| [1.0, 0.5, -0.25, 1.0][i]);
    let cm = Mat::from_fn(1, 4, |_, j| if j == 0 { c } else { 0.0 });
    (&t * &a0 * &tinv, b, cm.transpose() * &cm, Mat::from_fn(1, 1, |_, _| 1.0))
}

/// A double-double: the unevaluated sum hi + lo.
#[derive(Clone, Copy, Default)]
struct Dd(f64, f64);

impl Dd {
    fn add(self, x: f64) -> Dd {
        // TwoSum (Knuth) of hi and x, then lo added.
        let s = self.0 + x;
        let bb = s - self.0;
        let e = (self.0 - (s - bb)) + (x - bb);
        Dd(s, self.1 + e)
    }
    fn add_prod(self, a: f64, b: f64) -> Dd {
        // TwoProd by the fused multiply-add: a·b = p + e exactly.
        let p = a * b;
        let e = a.mul_add(b, -p);
        let s = self.add(p);
        Dd(s.0, s.1 + e)
    }
    fn value(self) -> f64 {
        self.0 + self.1
    }
}

/// The reference of the second method: Newton's method on the CARE in correction form, with
/// the residual Q + AᵀX + XA − (Xb)(Xb)ᵀ (R = 1) summed in double-double and each correction
/// A_clᵀE + EA_cl = −Res solved by the Kronecker form (an LU of n² × n², independent of adp's
/// sign-function Lyapunov solver). From a stabilising X it converges to the stabilising
/// solution of the stored data; it stops when ‖E‖ ≤ ε‖X‖.
fn twofold_newton_reference(a: &Mat<f64>, b: &Mat<f64>, q: &Mat<f64>, x0: &Mat<f64>) -> Mat<f64> {
    use faer::linalg::solvers::Solve;
    let n = a.nrows();
    let mut x = x0.clone();
    for _ in 0..30 {
        // f = Xb in double-double.
        let f: Vec<Dd> = (0..n).map(|i| (0..n).fold(Dd::default(), |acc, l| acc.add_prod(x[(i, l)], b[(l, 0)]))).collect();
        let res = Mat::from_fn(n, n, |i, j| {
            let mut acc = Dd::default().add(q[(i, j)]);
            for k in 0..n {
                acc = acc.add_prod(a[(k, i)], x[(k, j)]).add_prod(x[(i, k)], a[(k, j)]);
            }
            acc = acc.add_prod(-f[i].0, f[j].0);
            acc.add(-(f[i].0 * f[j].1 + f[i].1 * f[j].0)).value()
        });
        let acl = a - b * (b.transpose() * &x);
        let nn = n * n;
        let mut kron = Mat::<f64>::zeros(nn, nn);
        for j in 0..n {
            for i in 0..n {
                for l in 0..n {
                    kron[(i + j * n, l + j * n)] += acl[(l, i)];
                    kron[(i + j * n, i + l * n)] += acl[(l, j)];
                }
            }
        }
        let rhs = Mat::from_fn(nn, 1, |r, _| -res[(r % n, r / n)]);
        let e = kron.partial_piv_lu().solve(&rhs);
        let e = Mat::from_fn(n, n, |i, j| 0.5 * (e[(i + j * n, 0)] + e[(j + i * n, 0)]));
        x = &x + &e;
        if e.norm_l2() <= f64::EPSILON * x.norm_l2() {
            return x;
        }
    }
    panic!("the reference Newton iteration did not converge");
}

#[test]
fn near_marginal_family_is_solved_to_its_twofold_newton_reference() {
    // δ from 1e-3 to 1e-8 as the issue names them (c = 1e-3), and on to 1e-13 with c = 1e-6,
    // where the sign iteration stagnates at ~ε/δ (δ ≤ 1e-10) and X comes from refining its last
    // iterate. Every case must be solved (SLICOT's sb02md solves such problems), stabilising,
    // with the margin ≈ δ, and agree with the second method to a few ε.
    for (c, deltas) in [(1e-3, &[1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8][..]), (1e-6, &[1e-8, 1e-10, 1e-12, 1e-13][..])] {
        for &delta in deltas {
            let (a, b, q, r) = near_marginal(delta, c);
            let sol = care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap_or_else(|e| panic!("δ = {delta:e}, c = {c:e}: {e}"));
            let radius = sol.closed_loop_eigenvalues.iter().map(|e| e.0.hypot(e.1)).fold(0.0f64, f64::max);
            let margin = -sol.closed_loop_max_real / radius;
            // The reference starts from X perturbed by 1e-2·δ relative (symmetric, seeded):
            // it must converge back by its own corrections, yet stay far from the other
            // solutions of the CARE, which differ in the near-axis modes by O(δ).
            let mut rng = SmallRng::seed_from_u64(7);
            let p = Mat::from_fn(4, 4, |_, _| rng.random_range(-1.0..1.0));
            let x0 = &sol.X + (&p + p.transpose()) * (1e-2 * delta * sol.X.norm_l2() / (&p + p.transpose()).norm_l2());
            let x_ref = twofold_newton_reference(&a, &b, &q, &x0);
            let err = rel(&sol.X, &x_ref);
            eprintln!(
                "near-marginal δ = {delta:.0e}, c = {c:.0e}: margin {margin:.3e}, error {err:.1e}, forward-error estimate {:.1e}, sign {} ({}), newton {}, twofold {}",
                sol.forward_error,
                sol.sign_iterations,
                if sol.sign_converged { "converged" } else { "stagnated" },
                sol.newton_steps,
                sol.twofold_steps
            );
            // The slowest closed-loop pair is the stable block's −δ ± i, moved by less than 1 %.
            assert!((margin / delta - 1.0).abs() < 0.01, "δ = {delta:e}: margin {margin:e}");
            // Refined (the margin below the default twofold_below = 1e-4, or a stagnated sign
            // iteration): a few ε, as on CAREX (8ε: measured ≤ 1.3e-16 on CAREX, see above).
            // Unrefined (δ = 1e-3): the working-precision bound ε/margin = 2.2e-13 (measured 1.2e-14).
            let bound = if sol.twofold_steps > 0 { 8.0 * f64::EPSILON } else { f64::EPSILON / margin };
            assert!(err <= bound, "δ = {delta:e}, c = {c:e}: error {err:e} above {bound:e}");
            assert!(
                sol.forward_error >= err && sol.forward_error < 1e-9,
                "δ = {delta:e}: estimate {:e} vs error {err:e}",
                sol.forward_error
            );
            // After the twofold refinement the estimate is the next correction plus X's own
            // rounding ε: never below ε, even where the measured error is 0.
            assert!(sol.twofold_steps == 0 || sol.forward_error >= f64::EPSILON, "δ = {delta:e}: estimate {:e}", sol.forward_error);
            // Without the twofold refinement the error is ε‖L⁻¹‖‖L‖-sized, and the estimate
            // (then SLICOT's bound) still bounds it.
            if c == 1e-3 && delta <= 1e-6 {
                let off = care_with(
                    a.as_ref(),
                    b.as_ref(),
                    q.as_ref(),
                    r.as_ref(),
                    &CareOptions { twofold_below: 0.0, ..CareOptions::default() },
                )
                .ok();
                // (A stagnated sign iteration is refined whatever the option: skip those.)
                if let Some(off) = off.filter(|o| o.twofold_steps == 0) {
                    let e_off = rel(&off.X, &x_ref);
                    eprintln!("    without twofold: error {e_off:.1e}, estimate {:.1e}", off.forward_error);
                    assert!(
                        e_off > 8.0 * f64::EPSILON && off.forward_error >= e_off,
                        "δ = {delta:e}: {e_off:e} vs {:e}",
                        off.forward_error
                    );
                }
            }
        }
    }
}

/// A seeded n × n A shifted to be Hurwitz (abscissa −0.3), B n × m.
fn stable_system(seed: u64, n: usize, m: usize) -> (Mat<f64>, Mat<f64>) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let a0 = Mat::from_fn(n, n, |_, _| rng.random_range(-0.5..0.5));
    let abscissa = a0.eigenvalues().unwrap().iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
    let a = Mat::from_fn(n, n, |i, j| a0[(i, j)] - if i == j { abscissa + 0.3 } else { 0.0 });
    (a, Mat::from_fn(n, m, |_, _| rng.random_range(-1.0..1.0)))
}

#[test]
fn radp_beyond_the_small_kernels_reproduces_kleinman() {
    // n = 5, m = 1: 20 unknowns and 35 data columns, past the stack least squares (16) and the
    // unblocked QR (24), so faer's QR, rank and SVD paths run. Exact integrals of a linear plant:
    // every RADP step solves a consistent system whose solution is the Kleinman step.
    let n = 5;
    let (a, b) = stable_system(5, n, 1);
    let (q, r, k0) = (Mat::<f64>::identity(n, n), Mat::<f64>::identity(1, 1), Mat::<f64>::zeros(1, n));
    let e = SumOfSines::multisine(30, 2.0, 0.3, 9.0);
    let x0 = [0.5, -0.3, 0.2, 0.1, -0.4];
    let data = collect(&a, &b, &k0, &x0, &e, Sampling { interval: 0.05, count: 600, dt: 1e-3 });
    let learned = radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &RadpOptions::default()).unwrap();
    let model = kleinman(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), k0.as_ref(), &KleinmanOptions::default()).unwrap();
    let err = rel(learned.K(), model.K());
    eprintln!("RADP n = 5: gain error {err:.1e} against Kleinman, rank {}, cond {:.1e}", learned.rank, learned.condition);
    // Measured 8.7e-14 (cond 3.6e3 on RK4-exact integrals); 1e-11 is about 100 times that.
    assert!(err < 1e-11, "{err:e}");
    assert_eq!((learned.rank, learned.required_rank), (20, 20));
    // The excitation ratio min|R_ii|/|R_00| of the rank test: positive when the rank is full.
    assert!(learned.excitation_ratio > 1e-8 && learned.excitation_ratio <= 1.0, "{}", learned.excitation_ratio);
    // The data fit ẋ = Ax + Bu to round-off at every iteration.
    assert!(learned.relative_residuals.iter().all(|v| *v < 1e-9), "{:?}", learned.relative_residuals);
    assert!(learned.condition >= learned.scaled_condition && learned.scaled_condition >= 1.0);
}

#[test]
fn radp_relative_residuals_are_scale_free_and_two_inputs_filtered() {
    // (a) Q, R → 1e6·Q, 1e6·R scales Ξ_k and the residual alike: the relative residuals do not
    // change (to the 1e-6 relative of data at round-off), the absolute ones scale by 1e6.
    let (_, b, q, r, k0) = slow_problem(1.0 / 2.3411);
    let e = SumOfSines::multisine(10, 1.0, 0.2, 2.2);
    // Inconsistent data (trapezoid integrals of samples 1e-2 s apart), so that the residuals are
    // well above round-off.
    let plant = LinearPlant::new(&[0.0, 1.0, 0.0, 0.0], &[0.0, b[(1, 0)]], 2, 1).unwrap();
    let mut ev = [0.0];
    let mut ctrl = |t: f64, x: &[f64], u: &mut [f64]| {
        e.eval(t, &mut ev).unwrap();
        u[0] = ev[0] - k0[(0, 0)] * x[0] - k0[(0, 1)] * x[1];
    };
    let opts = SimOptions { sample_time_s: 1e-2, horizon_s: 10.0, record_every: 1, ..Default::default() };
    let traj = flex_model::sim::simulate(&plant, &mut ctrl, &[0.5, 0.0], &opts).unwrap();
    let boundaries: Vec<usize> = (0..traj.len()).step_by(5).collect();
    let data = RadpData::from_samples(2, 1, &traj.times, &traj.states, &traj.inputs, &boundaries).unwrap();
    let one = radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &RadpOptions::default()).unwrap();
    let big = radp(&data, (&q * 1e6).as_ref(), (&r * 1e6).as_ref(), k0.as_ref(), &RadpOptions::default()).unwrap();
    assert!(one.relative_residuals.iter().all(|v| *v > 1e-6), "{:?}", one.relative_residuals);
    for (x, y) in one.relative_residuals.iter().zip(&big.relative_residuals) {
        assert!((x - y).abs() <= 1e-6 * x, "{x} vs {y}");
    }
    for (x, y) in one.residuals.iter().zip(&big.residuals) {
        assert!((y / x / 1e6 - 1.0).abs() <= 1e-6, "{x} vs {y}");
    }
    // (b) Two inputs through the data filter, from samples: learned K against Kleinman. The
    // trapezoid integrals of samples at 1e-3 s leave an O(h²) misfit; measured 5.9e-5.
    let (a, b) = stable_system(9, 3, 2);
    let (q, r, k0) = (Mat::<f64>::identity(3, 3), Mat::<f64>::identity(2, 2), Mat::<f64>::zeros(2, 3));
    let (n, m) = (3, 2);
    let ar: Vec<f64> = (0..n * n).map(|i| a[(i / n, i % n)]).collect();
    let br: Vec<f64> = (0..n * m).map(|i| b[(i / m, i % m)]).collect();
    let plant = LinearPlant::new(&ar, &br, n, m).unwrap();
    let e = SumOfSines::seeded(m, 12, 0.5, 0.3, 6.0, 3);
    let mut ev = vec![0.0; m];
    let mut ctrl = |t: f64, _x: &[f64], u: &mut [f64]| {
        e.eval(t, &mut ev).unwrap();
        u.copy_from_slice(&ev);
    };
    let opts = SimOptions { sample_time_s: 1e-3, horizon_s: 20.0, record_every: 1, ..Default::default() };
    let traj = flex_model::sim::simulate(&plant, &mut ctrl, &[0.0; 3], &opts).unwrap();
    let boundaries: Vec<usize> = (0..traj.len()).step_by(50).collect();
    let filter = adp::radp::DataFilter { cutoff_rad_s: 30.0, order: 2 };
    let data = RadpData::from_filtered_samples(n, m, &traj.times, &traj.states, &traj.inputs, &boundaries, filter).unwrap();
    assert_eq!((data.n_rows(), data.delta_xx().ncols(), data.i_xu().ncols()), (boundaries.len() - 1, 6, 6));
    let learned = radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &RadpOptions::default()).unwrap();
    let model = kleinman(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), k0.as_ref(), &KleinmanOptions::default()).unwrap();
    let err = rel(learned.K(), model.K());
    eprintln!("RADP n = 3, m = 2, filtered samples: gain error {err:.1e}");
    assert!(err < 1e-4, "{err:e}");
}
