//! Criterion benches, one module per crate: `cargo bench`.
#![allow(missing_docs, non_snake_case)]

use adp::radp::{RadpData, RadpOptions, SplitMix64, integrand_len, radp, write_integrand};
use adp::{CareOptions, care, care_with, lyap};
use composite::{ControllerKind, FastLaw, LearningOptions, Scenario, SlowLaw, learn, run};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::Mat;
use flex_model::sim::{SimOptions, simulate};
use flex_model::{ArmModel, ArmParams, ChainConfig, ChainModel};
use std::hint::black_box;

fn flex_model_benches(c: &mut Criterion) {
    let m = ArmModel::new(&ArmParams::default_arm(0.1).unwrap()).unwrap();
    let x = [0.1, 1e-3, -1e-4, 0.5, 0.01, 0.0];
    let mut dx = [0.0; 6];
    c.bench_function("flex_model/dynamics", |b| b.iter(|| m.dynamics(black_box(&x), black_box(0.3), &mut dx)));
    let opts = SimOptions { horizon_s: 10.0, sample_time_s: 1e-4, record_every: 100, ..Default::default() };
    c.bench_function("flex_model/simulate_10s_at_1e-4", |b| {
        b.iter(|| simulate(&m, &mut |_t: f64, x: &[f64], u: &mut [f64]| u[0] = -(x[0] - 1.0) - 2.14 * x[3], &[0.0; 6], &opts).unwrap())
    });
    // De Luca & Siciliano's two-link arm, 2 + 2 modes (12 states): one evaluation of the
    // closed-form dynamics, and 10 s under a joint PD at the 1e-4 s sample time it needs.
    let dls = ChainModel::new(&ChainConfig::de_luca_siciliano(0.1)).unwrap();
    let x = [0.3, -0.2, 0.01, -2e-3, 1e-3, 1e-4, 0.5, -0.4, 0.05, 0.01, -0.02, 0.003];
    let mut dx = [0.0; 12];
    c.bench_function("flex_model/two_link_dynamics", |b| b.iter(|| dls.dynamics(black_box(&x), black_box(&[0.3, -0.1]), &mut dx)));
    c.bench_function("flex_model/two_link_simulate_10s_at_1e-4", |b| {
        b.iter(|| {
            simulate(
                &dls,
                &mut |_t: f64, x: &[f64], u: &mut [f64]| {
                    u[0] = -(x[0] - 0.6) - x[6];
                    u[1] = -(x[1] - 0.4) - x[7];
                },
                &[0.0; 12],
                &opts,
            )
            .unwrap()
        })
    });
}

/// Seeded synthetic RADP data (rows × n) from a splitmix sequence: a generic dense problem.
fn synthetic_data(n: usize, m: usize, rows: usize) -> RadpData {
    let mut rng = SplitMix64::new(7);
    let mut rnd = || rng.next_f64() - 0.5;
    let w = integrand_len(n, m);
    let mut states = vec![];
    let mut ints = vec![0.0; w];
    let mut all_ints = vec![];
    let mut g = vec![0.0; w];
    for _ in 0..=rows {
        let x: Vec<f64> = (0..n).map(|_| rnd()).collect();
        let u: Vec<f64> = (0..m).map(|_| rnd()).collect();
        write_integrand(&x, &u, &mut g);
        for (a, b) in ints.iter_mut().zip(&g) {
            *a += 0.01 * b;
        }
        states.extend_from_slice(&x);
        all_ints.extend_from_slice(&ints);
    }
    RadpData::from_integrals(n, m, &states, &all_ints).unwrap()
}

/// (A, B, Q, R) of every case file in `tests/data/care`, by file stem, in name order.
fn carex_cases() -> Vec<(String, [Mat<f64>; 4])> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/care");
    let mut paths: Vec<_> = std::fs::read_dir(&dir).expect("tests/data/care").map(|e| e.expect("entry").path()).collect();
    paths.sort();
    let mat = |v: &serde_json::Value| {
        let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).expect("a list of rows");
        Mat::from_fn(rows.len(), rows.first().map_or(0, Vec::len), |i, j| rows[i][j])
    };
    paths
        .iter()
        .map(|p| {
            let case: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p).expect("case file")).expect("JSON");
            let name = p.file_stem().expect("stem").to_string_lossy().into_owned();
            (name, [mat(&case["A"]), mat(&case["B"]), mat(&case["Q"]), mat(&case["R"])])
        })
        .collect()
}

fn adp_benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("adp/radp_solve");
    for (n, m, rows) in [(2, 1, 200), (6, 2, 100), (10, 1, 200), (20, 1, 400)] {
        let data = synthetic_data(n, m, rows);
        let q = Mat::<f64>::identity(n, n);
        let r = Mat::<f64>::identity(m, m);
        let k0 = Mat::<f64>::zeros(m, n);
        // Two iterations is a fixed amount of work on synthetic data (no convergence expected).
        let opts = RadpOptions { stop: adp::KleinmanOptions { tolerance: 1e300, max_iterations: 2 }, ..Default::default() };
        g.bench_with_input(BenchmarkId::from_parameter(format!("n{n}_m{m}_rows{rows}")), &data, |b, d| {
            b.iter(|| radp(d, q.as_ref(), r.as_ref(), k0.as_ref(), &opts).ok())
        });
    }
    g.finish();
    let mut g = c.benchmark_group("adp/care");
    g.sample_size(10);
    for n in [2usize, 10, 50, 100, 200] {
        // Seeded dense random (A, B) with spectral radius ~1 and m = max(1, n/10) inputs: generic,
        // hence controllable, with unstable open-loop modes (like CAREX's rand_n10 case).
        let m = (n / 10).max(1);
        let mut rng = SplitMix64::new(11 + n as u64);
        let mut rnd = || rng.next_f64() - 0.5;
        let scale = (12.0 / n as f64).sqrt();
        let a = Mat::from_fn(n, n, |_, _| scale * rnd());
        let b = Mat::from_fn(n, m, |_, _| rnd());
        let q = Mat::<f64>::identity(n, n);
        let r = Mat::<f64>::identity(m, m);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |bch, _| {
            bch.iter(|| care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap())
        });
        // Without the forward-error estimate (the work SLICOT's sb02md does, which reports none).
        let bare = CareOptions { estimate_forward_error: false, ..CareOptions::default() };
        g.bench_with_input(BenchmarkId::new("no_error_estimate", n), &n, |bch, _| {
            bch.iter(|| care_with(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), &bare).unwrap())
        });
        if n <= 50 {
            // The price of the twofold-precision refinement when forced on (by default it runs
            // only near the imaginary axis, which these problems are not).
            let always = CareOptions { twofold_below: f64::INFINITY, ..CareOptions::default() };
            g.bench_with_input(BenchmarkId::new("twofold_always", n), &n, |bch, _| {
                bch.iter(|| care_with(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), &always).unwrap())
            });
        }
    }
    g.finish();
    // The DARE beside the CARE, on the same seeded (A, B) (spectral radius ~1: unstable modes
    // as a discrete plant), and the generalised forms (E = I + 0.1·noise, S small) of both.
    let mut g = c.benchmark_group("adp/dare");
    g.sample_size(10);
    for n in [2usize, 10, 50, 100, 200] {
        let m = (n / 10).max(1);
        let mut rng = SplitMix64::new(11 + n as u64);
        let mut rnd = || rng.next_f64() - 0.5;
        let scale = (12.0 / n as f64).sqrt();
        let a = Mat::from_fn(n, n, |_, _| scale * rnd());
        let b = Mat::from_fn(n, m, |_, _| rnd());
        let e = Mat::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 } + 0.1 * rnd() / (n as f64).sqrt());
        let s = Mat::from_fn(n, m, |_, _| 0.01 * rnd());
        let q = Mat::<f64>::identity(n, n);
        let r = Mat::<f64>::identity(m, m);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |bch, _| {
            bch.iter(|| adp::dare(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap())
        });
        let bare = adp::DareOptions { estimate_forward_error: false, estimate_condition: false, ..Default::default() };
        g.bench_with_input(BenchmarkId::new("no_estimates", n), &n, |bch, _| {
            bch.iter(|| adp::dare_with(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), None, None, &bare).unwrap())
        });
        if n <= 100 {
            let opts = adp::DareOptions::default();
            g.bench_with_input(BenchmarkId::new("general_e_s", n), &n, |bch, _| {
                bch.iter(|| {
                    adp::dare_with(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), Some(e.as_ref()), Some(s.as_ref()), &opts).unwrap()
                })
            });
            let copts = CareOptions::default();
            g.bench_with_input(BenchmarkId::new("care_general_e_s", n), &n, |bch, _| {
                bch.iter(|| {
                    adp::care_general(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), Some(e.as_ref()), Some(s.as_ref()), &copts).unwrap()
                })
            });
        }
    }
    g.finish();
    // The CAREX cases of tests/data/care (the problems `crates/adp/tests/adp.rs` holds against
    // their multiprecision references): tests and benches share them.
    let mut g = c.benchmark_group("adp/care_carex");
    g.sample_size(20);
    for (name, [a, b, q, r]) in carex_cases() {
        g.bench_function(&name, |bch| bch.iter(|| care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap()));
    }
    g.finish();
    let mut g = c.benchmark_group("adp/lyap");
    g.sample_size(10);
    for n in [2usize, 10, 50, 100, 200] {
        let a = Mat::from_fn(n, n, |i, j| {
            if i == j {
                -1.0 - (i % 4) as f64
            } else if i + 1 == j {
                0.5
            } else {
                0.0
            }
        });
        let q = Mat::<f64>::identity(n, n);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |bch, _| bch.iter(|| lyap(a.as_ref(), q.as_ref()).unwrap()));
    }
    g.finish();
}

/// Both sides of each size cut-off of adp's kernels (`adp::cutoffs`): the kernel used up to the
/// cut-off against the faer routine used beyond it, at sizes up to the cut-off (the kernels'
/// stack buffers end there), on seeded dense data. README.md gives the measured figures.
fn cutoff_benches(c: &mut Criterion) {
    use adp::cutoffs as cut;
    let mut g = c.benchmark_group("adp/cutoffs");
    g.sample_size(20);
    let data = |len: usize, seed: u64| {
        let mut rng = SplitMix64::new(seed);
        (0..len).map(|_| rng.next_f64() - 0.5).collect::<Vec<f64>>()
    };
    for n in [8, 16, 24, cut::MAX_SMALL] {
        // Diagonally shifted so that the LU is well conditioned.
        let mut z = data(n * n, 3 + n as u64);
        for i in 0..n {
            z[i + i * n] += n as f64;
        }
        let b = data(n * n, 5 + n as u64);
        g.bench_with_input(BenchmarkId::new("inverse/kernel", n), &n, |bch, &n| bch.iter(|| cut::inverse_kernel(black_box(&z), n)));
        g.bench_with_input(BenchmarkId::new("inverse/faer", n), &n, |bch, &n| bch.iter(|| cut::inverse_faer(black_box(&z), n)));
        g.bench_with_input(BenchmarkId::new("product/kernel", n), &n, |bch, &n| bch.iter(|| cut::product_kernel(black_box(&z), &b, n)));
        g.bench_with_input(BenchmarkId::new("product/faer", n), &n, |bch, &n| bch.iter(|| cut::product_faer(black_box(&z), &b, n)));
        g.bench_with_input(BenchmarkId::new("eigenvalues/kernel", n), &n, |bch, &n| bch.iter(|| cut::eigenvalues_kernel(black_box(&b), n)));
        g.bench_with_input(BenchmarkId::new("eigenvalues/faer", n), &n, |bch, &n| bch.iter(|| cut::eigenvalues_faer(black_box(&b), n)));
    }
    // The product's crossover lies below the square kernels' sizes: measured from n = 2.
    for n in [2, 3, 4, 6] {
        let (a, b) = (data(n * n, 13 + n as u64), data(n * n, 17 + n as u64));
        g.bench_with_input(BenchmarkId::new("product/kernel", n), &n, |bch, &n| bch.iter(|| cut::product_kernel(black_box(&a), &b, n)));
        g.bench_with_input(BenchmarkId::new("product/faer", n), &n, |bch, &n| bch.iter(|| cut::product_faer(black_box(&a), &b, n)));
    }
    // RADP's data matrices: 200 rows, 2s + nm columns (15 for n = 3, 24 for n = 4, m = 1).
    for cols in [6, 15, cut::MAX_UNBLOCKED_QR_COLS] {
        let a = data(200 * cols, 7 + cols as u64);
        g.bench_with_input(BenchmarkId::new("r_factor/kernel", cols), &cols, |bch, &c| {
            bch.iter(|| cut::r_factor_kernel(black_box(&a), 200, c))
        });
        g.bench_with_input(BenchmarkId::new("r_factor/faer", cols), &cols, |bch, &c| {
            bch.iter(|| cut::r_factor_faer(black_box(&a), 200, c))
        });
    }
    // RADP's step least squares: cd rows (the R factor's), `cols` unknowns.
    for cols in [5, 10, cut::MAX_COLS] {
        let rows = 2 * cols;
        let (a, b) = (data(rows * cols, 9 + cols as u64), data(rows, 11 + cols as u64));
        g.bench_with_input(BenchmarkId::new("lstsq/kernel", cols), &cols, |bch, &c| {
            bch.iter(|| cut::lstsq_kernel(black_box(&a), &b, 2 * c, c))
        });
        g.bench_with_input(BenchmarkId::new("lstsq/faer", cols), &cols, |bch, &c| {
            bch.iter(|| cut::lstsq_faer(black_box(&a), &b, 2 * c, c))
        });
    }
    g.finish();
}

fn composite_benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("composite");
    g.sample_size(10);
    // The yardstick of `learn_and_control_m0.1` (issue 13's target: within 3× of it): the same
    // arm simulated bare for the same 30 s (10 s learning + 20 s control) at the scenario's
    // sample time, integrator and recording interval, under a joint PD and nothing else.
    {
        let sc = Scenario::paper(0.1);
        let m = ArmModel::new(&ArmParams::new(sc.arm.clone()).unwrap()).unwrap();
        let opts = SimOptions {
            horizon_s: 30.0,
            sample_time_s: sc.sample_time_s,
            record_every: sc.record_every,
            integrator: sc.integrator,
            ..Default::default()
        };
        let x0 = vec![0.0; m.n_states()];
        g.bench_function("bare_simulation_30s_m0.1", |b| {
            b.iter(|| {
                simulate(&m, &mut |_t: f64, x: &[f64], u: &mut [f64]| u[0] = -(x[0] - 1.0) - 2.14 * x[m.n_states() / 2], &x0, &opts)
                    .unwrap()
            })
        });
    }
    g.bench_function("learn_and_control_m0.1", |b| {
        b.iter(|| {
            let sc = Scenario::paper(0.1);
            let l = learn(&sc, &LearningOptions::default()).unwrap();
            run(&sc, &ControllerKind::Composite { slow: SlowLaw::Gain(l.k_learned), fast: FastLaw::DEFAULT }).unwrap()
        })
    });
    // The learning phase of a scenario file with 1e-4 rad θ noise (filtered data), through
    // `learn_scenario` (what `flexarm learn` runs): with an imperfect plant the data-model bias
    // is measured on a second, ideal learning run of the design arm.
    {
        let mut spec = composite::spec::ScenarioSpec::default();
        spec.arm.payload_kg = 0.1;
        spec.sensors.theta_noise_rad = 1e-4;
        g.bench_function("learn_scenario_theta_noise_m0.1", |b| b.iter(|| composite::spec::learn_scenario(black_box(&spec)).unwrap()));
    }
    // The grasp/release run (60 s at 1e-4 s), with the re-learning controller and with its
    // gain fixed (the same controller, re-learning off): the difference is what the data rows,
    // the filter, the detector and the re-solves cost.
    let sc = composite::VaryingScenario::grasp_release();
    let k0 = [1.0, 2.14];
    for (name, enabled) in [("grasp_release_60s_relearning", true), ("grasp_release_60s_fixed_gain", false)] {
        let options = composite::RelearnOptions { enabled, ..composite::RelearnOptions::default() };
        g.bench_function(name, |b| b.iter(|| composite::run_varying(&sc, k0, FastLaw::DEFAULT, &options).unwrap()));
    }
    g.finish();
}

/// The chattering metrics of one run's full-rate torque (20 s at 1e-4 s: 200 000 samples, the
/// default arm's first mode at 4.4 Hz), by the zero-padded FFT of the kept samples and streamed
/// into the low bins as the run goes (`Streaming`, 16 bytes a bin instead of 24 a sample).
fn smc_benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("smc/chattering_200k");
    let (n, dt, f1) = (200_000usize, 1e-4, 4.4);
    let u: Vec<f64> = (0..n).map(|j| (j as f64 * dt * 3.0).sin() + 0.1 * (j as f64 * dt * 700.0).sin().signum()).collect();
    g.bench_function("fft_of_kept_samples", |b| b.iter(|| smc::chattering::measure(black_box(&u), dt, f1).unwrap()));
    g.bench_function("streamed", |b| {
        b.iter(|| {
            let mut s = smc::chattering::Streaming::new(n, dt, f1).unwrap();
            for &x in black_box(&u) {
                s.push(x);
            }
            s.finish().unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, flex_model_benches, adp_benches, cutoff_benches, smc_benches, composite_benches);
criterion_main!(benches);
