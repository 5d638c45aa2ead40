//! The public entry points of every crate, the scenario-file parser and the two JSON examples of
//! adp, driven with arbitrary shapes and values: empty, NaN, ±∞, 0, ±1e±300, ragged rows,
//! mismatched sizes, negative and absurd counts. The property of every target: no panic, and an
//! `Ok` result has only finite numbers. proptest catches a panic as a failure (and shrinks it to
//! a minimal input).
//!
//! Normal run: `CASES` inputs per target (a few thousand in all). Long run (at least 1e5 inputs):
//! `FLEXARM_FUZZ_CASES=8000 cargo test --release --test tests fuzz -- --ignored --nocapture`
//! (8 000 per target over the 15 targets and 400 per JSON example; the counts are printed).

use adp::radp::{DataFilter, FilterState, RadpData, RadpOptions, SinesTracker, SumOfSines, integrand_len, radp, write_integrand};
use adp::{CareOptions, KleinmanOptions, care_with, kleinman, lyap};
use composite::{CompositeController, FastLaw, FuzzyPd, SlowLaw};
use faer::Mat;
use flex_model::sim::{LinearPlant, SimOptions, simulate, simulate_with_integrals};
use flex_model::{ArmConfig, ArmModel, ArmParams, Nonlinearity};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use smc::{PaperLaw, ReachingLaw, SlidingSurface, SuperTwisting, Switching};
use sp_decompose::Decomposition;
use std::cell::Cell;

/// Inputs per target in the normal test run.
const CASES: u32 = 250;
/// Inputs per target of the targets that run what they parse (`fuzz_runs`: a short simulation each).
const RUN_CASES: u32 = 40;

/// The values a user (or a bug upstream) can hand over: the special ones often, ordinary ones too.
pub(super) fn val() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => -3.0f64..3.0,
        1 => Just(0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => Just(1e-300),
        1 => Just(-1.0),
        1 => any::<f64>(),
    ]
}

/// A length: mostly small, sometimes empty, sometimes larger than any shape expects.
fn len() -> impl Strategy<Value = usize> + Clone {
    prop_oneof![4 => 0usize..=4, 1 => 5usize..=9]
}

/// `n` values: all ordinary (so that valid inputs reach the solvers) or each of [`val`].
fn vals(n: impl Strategy<Value = usize> + Clone + 'static) -> BoxedStrategy<Vec<f64>> {
    prop_oneof![n.clone().prop_flat_map(|n| prop::collection::vec(-3.0f64..3.0, n)), n.prop_flat_map(|n| prop::collection::vec(val(), n)),]
        .boxed()
}

/// Corruptions of a valid input: up to three entries set to arbitrary values, maybe a
/// truncation or an extension; none half of the time.
type Edits = (Vec<(usize, f64)>, Option<usize>);

fn edits() -> impl Strategy<Value = Edits> {
    prop_oneof![
        1 => Just((vec![], None)),
        1 => (prop::collection::vec((0usize..10_000, val()), 0..=3), prop::option::of(0usize..10_000)),
    ]
}

fn corrupt(mut v: Vec<f64>, (set, cut): &Edits) -> Vec<f64> {
    let n = v.len().max(1);
    for &(i, x) in set {
        if let Some(e) = v.get_mut(i % n) {
            *e = x;
        }
    }
    match cut {
        Some(c) if c % 3 == 0 => v.truncate(c % n),
        Some(c) if c % 3 == 1 => v.extend(std::iter::repeat_n(0.5, 1 + c % 4)),
        _ => {}
    }
    v
}

fn mat(r: usize, c: usize, v: &[f64]) -> Mat<f64> {
    Mat::from_fn(r, c, |i, j| v.get(i * c + j).copied().unwrap_or(0.5))
}

/// (M + Mᵀ)/2 of a square M, M itself otherwise.
fn sym(m: Mat<f64>) -> Mat<f64> {
    if m.nrows() == m.ncols() { Mat::from_fn(m.nrows(), m.ncols(), |i, j| 0.5 * (m[(i, j)] + m[(j, i)])) } else { m }
}

/// MMᵀ + I/10 of a square M (positive definite for finite M), M itself otherwise.
fn spd(m: Mat<f64>) -> Mat<f64> {
    if m.nrows() == m.ncols() { &m * m.transpose() + Mat::<f64>::identity(m.nrows(), m.nrows()) * 0.1 } else { m }
}

fn finite(m: &Mat<f64>) -> bool {
    (0..m.nrows()).all(|i| (0..m.ncols()).all(|j| m[(i, j)].is_finite()))
}

/// Shapes (rows of A, cols of A, rows of B, cols of B, size of Q, size of R): consistent ones
/// for n ≤ 4, m ≤ 2 half of the time, arbitrary ones otherwise.
fn shapes() -> BoxedStrategy<(usize, usize, usize, usize, usize, usize)> {
    prop_oneof![(1usize..=4, 1usize..=2).prop_map(|(n, m)| (n, n, n, m, n, m)), (len(), len(), len(), len(), len(), len()),].boxed()
}

/// [`drive`], for the other fuzz modules.
pub(super) fn drive_pub<S: Strategy>(
    name: &str,
    cases: u32,
    strategy: S,
    check: impl Fn(S::Value) -> Result<bool, TestCaseError>,
) -> (u64, u64)
where
    S::Value: std::fmt::Debug,
{
    drive(name, cases, strategy, check)
}

/// Runs `cases` inputs of `strategy` through `check`; returns (inputs, Ok results).
fn drive<S: Strategy>(name: &str, cases: u32, strategy: S, check: impl Fn(S::Value) -> Result<bool, TestCaseError>) -> (u64, u64)
where
    S::Value: std::fmt::Debug,
{
    let mut runner = TestRunner::new_with_rng(
        Config { cases, failure_persistence: None, ..Config::default() },
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    );
    let (inputs, oks) = (Cell::new(0u64), Cell::new(0u64));
    let result = runner.run(&strategy, |v| {
        inputs.set(inputs.get() + 1);
        if check(v)? {
            oks.set(oks.get() + 1);
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("fuzz target {name}: {e}");
    }
    (inputs.get(), oks.get())
}

/// Valid learning data of a double integrator (ẋ1 = x2, ẋ2 = u) under u = −K0x + sines, exactly
/// integrated: (states at the boundaries, integrals, sample times, samples, inputs, boundaries).
struct Learning {
    states: Vec<f64>,
    integrals: Vec<f64>,
    times: Vec<f64>,
    samples: Vec<f64>,
    inputs: Vec<f64>,
    boundaries: Vec<usize>,
}

/// x̄ and x⊗u as simulation integrals (exact data).
struct Integrand2;
impl flex_model::sim::Integrand for Integrand2 {
    fn n_integrals(&self) -> usize {
        integrand_len(2, 1)
    }
    fn eval(&self, _t: f64, x: &[f64], u: &[f64], out: &mut [f64]) {
        write_integrand(x, u, out);
    }
}

fn learning_data() -> Learning {
    let plant = LinearPlant::new(&[0.0, 1.0, 0.0, 0.0], &[0.0, 1.0], 2, 1).unwrap();
    let e = SumOfSines::sines(6, 1.0, 0.3, 3.0);
    let mut ctrl = |t: f64, x: &[f64], u: &mut [f64]| {
        let mut ev = [0.0];
        e.eval(t, &mut ev).unwrap();
        u[0] = ev[0] - 1.0 * x[0] - 2.0 * x[1];
    };
    let per = 50;
    let opts = SimOptions { sample_time_s: 1e-3, horizon_s: 6.0, record_every: per, ..Default::default() };
    let traj = simulate_with_integrals(&plant, &mut ctrl, Some(&Integrand2), &[0.5, 0.0], &opts).unwrap();
    let states: Vec<f64> = (0..traj.len()).flat_map(|k| traj.state(k).to_vec()).collect();
    let integrals: Vec<f64> = (0..traj.len()).flat_map(|k| traj.integral(k).to_vec()).collect();
    // The same run sampled at every step, for from_samples.
    let full = simulate(&plant, &mut ctrl, &[0.5, 0.0], &SimOptions { record_every: 1, ..opts }).unwrap();
    let samples: Vec<f64> = (0..full.len()).flat_map(|k| full.state(k).to_vec()).collect();
    let inputs: Vec<f64> = (0..full.len()).map(|k| full.input(k)[0]).collect();
    let boundaries: Vec<usize> = (0..full.len()).step_by(per).collect();
    Learning { states, integrals, times: full.times.clone(), samples, inputs, boundaries }
}

/// Every target with `cases` inputs each; returns per target (name, inputs, Ok results).
fn all_targets(cases: u32) -> Vec<(&'static str, u64, u64)> {
    let mut out = vec![];
    let mut record = |name: &'static str, r: (u64, u64)| out.push((name, r.0, r.1));

    // adp: care with arbitrary shapes and values (Q symmetrised, R made definite when square:
    // a valid problem half of the time).
    record(
        "adp::care",
        drive(
            "adp::care",
            cases,
            (shapes(), vals(60usize..=60), edits(), prop_oneof![Just(1e-4), val()]),
            |((ar, ac, br, bc, qn, rn), v, ed, tw)| {
                let v = corrupt(v, &ed);
                let a = mat(ar, ac, &v);
                let b = mat(br, bc, v.get(16..).unwrap_or(&[]));
                let q = sym(mat(qn, qn, v.get(24..).unwrap_or(&[])));
                let r = spd(mat(rn, rn, v.get(40..).unwrap_or(&[])));
                match care_with(
                    a.as_ref(),
                    b.as_ref(),
                    q.as_ref(),
                    r.as_ref(),
                    &CareOptions { twofold_below: tw, ..CareOptions::default() },
                ) {
                    Ok(s) => {
                        prop_assert!(finite(&s.X) && finite(&s.K) && s.forward_error.is_finite() && s.closed_loop_max_real < 0.0);
                        Ok(true)
                    }
                    Err(_) => Ok(false),
                }
            },
        ),
    );
    record(
        "adp::lyap",
        drive(
            "adp::lyap",
            cases,
            (prop_oneof![(1usize..=5).prop_map(|n| (n, n)).boxed(), (len(), len()).boxed()], vals(60usize..=60), edits()),
            |((an, qn), v, ed)| {
                let v = corrupt(v, &ed);
                match lyap(mat(an, an, &v).as_ref(), sym(mat(qn, qn, v.get(25..).unwrap_or(&[]))).as_ref()) {
                    Ok(s) => {
                        prop_assert!(finite(&s.P) && s.normalised_residual.is_finite(), "{s:?}");
                        Ok(true)
                    }
                    Err(_) => Ok(false),
                }
            },
        ),
    );
    // Kleinman from a stabilising K0 (care's, for a heavier Q) or an arbitrary one.
    record(
        "adp::kleinman",
        drive(
            "adp::kleinman",
            cases,
            (
                (1usize..=3, 1usize..=2, len(), any::<bool>()),
                vals(30usize..=30),
                edits(),
                prop_oneof![Just((1e-9, 50)), (val(), 0usize..=40)],
            ),
            |((n, m, kr, stab), v, ed, (tol, its))| {
                let v = corrupt(v, &ed);
                let (a, b) = (mat(n, n, &v), mat(n, m, v.get(9..).unwrap_or(&[])));
                let (q, r) = (Mat::<f64>::identity(n, n), Mat::<f64>::identity(m, m));
                let k0 = match adp::care(a.as_ref(), b.as_ref(), (&q * 100.0).as_ref(), r.as_ref()) {
                    Ok(c) if stab => c.K,
                    _ => mat(kr, n, v.get(15..).unwrap_or(&[])),
                };
                match kleinman(
                    a.as_ref(),
                    b.as_ref(),
                    q.as_ref(),
                    r.as_ref(),
                    k0.as_ref(),
                    &KleinmanOptions { tolerance: tol, max_iterations: its },
                ) {
                    Ok(res) => {
                        prop_assert!(finite(res.P()) && finite(res.K()));
                        Ok(true)
                    }
                    Err(_) => Ok(false),
                }
            },
        ),
    );
    // RADP on valid data (corrupted half of the time), with valid or arbitrary weights, K0 and
    // options; the data's own constructors on the raw and filtered samples.
    let l = learning_data();
    {
        // The clean data learn: the corrupted ones below start from inputs that work.
        let data = RadpData::from_integrals(2, 1, &l.states, &l.integrals).unwrap();
        let (q, r, k0) =
            (adp::mat_from_row_major(&[1.0, 0.0, 0.0, 0.1], 2, 2), Mat::<f64>::identity(1, 1), adp::mat_from_row_major(&[1.0, 2.0], 1, 2));
        radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &RadpOptions::default()).unwrap();
    }
    let radp_opts = prop_oneof![
        Just(RadpOptions::default()),
        (val(), 0usize..=30, val()).prop_map(|(tol, its, rank)| RadpOptions {
            stop: KleinmanOptions { tolerance: tol, max_iterations: its },
            rank_tolerance: rank,
            max_relative_residual: tol.abs()
        }),
    ];
    let weights = prop_oneof![Just(vec![1.0, 0.1, 1.0, 1.0, 2.0]), prop::collection::vec(val(), 5)];
    record(
        "adp::radp",
        drive("adp::radp", cases, (edits(), edits(), weights, radp_opts, (1usize..=2, 1usize..=2)), |(es, ei, w, opts, (n, m))| {
            let (n, m) = if es.0.is_empty() { (2, 1) } else { (n, m) };
            let Ok(data) = RadpData::from_integrals(n, m, &corrupt(l.states.clone(), &es), &corrupt(l.integrals.clone(), &ei)) else {
                return Ok(false);
            };
            let q = Mat::from_fn(2, 2, |i, j| if i == j { w[i] } else { 0.0 });
            let (r, k0) = (Mat::from_fn(1, 1, |_, _| w[2]), mat(1, 2, &w[3..]));
            match radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &opts) {
                Ok(res) => {
                    prop_assert!(finite(res.K()) && finite(res.P()) && res.condition.is_finite());
                    Ok(true)
                }
                Err(_) => Ok(false),
            }
        }),
    );
    record(
        "adp::RadpData::from_samples",
        drive(
            "adp::RadpData::from_samples",
            cases,
            ((edits(), edits(), edits()), prop::collection::vec(0usize..7000, 0..3), prop_oneof![Just((10.0, 2)), (val(), 0usize..=4)]),
            |((et, ex, eu), extra, (cutoff, order))| {
                let (times, xs, us) = (corrupt(l.times.clone(), &et), corrupt(l.samples.clone(), &ex), corrupt(l.inputs.clone(), &eu));
                let mut bounds = l.boundaries.clone();
                bounds.extend(extra);
                let raw = RadpData::from_samples(2, 1, &times, &xs, &us, &bounds);
                let filt = RadpData::from_filtered_samples(2, 1, &times, &xs, &us, &bounds, DataFilter { cutoff_rad_s: cutoff, order });
                let ok = |d: &RadpData| finite(d.delta_xx()) && finite(d.i_xu()) && finite(&d.i_xx());
                prop_assert!(raw.as_ref().map_or(true, ok) && filt.as_ref().map_or(true, ok));
                Ok(raw.is_ok() || filt.is_ok())
            },
        ),
    );
    record(
        "adp::FilterState",
        drive(
            "adp::FilterState",
            cases,
            (
                prop_oneof![Just((10.0, 2)), (val(), 0usize..=4)],
                1usize..=4,
                (edits(), edits()),
                vals(8usize..=8),
                prop_oneof![Just(1e-3), val()],
            ),
            |((cutoff, order), n, (ex, eu), v, h)| {
                let x0 = v[..n].to_vec();
                let Ok(mut st) = FilterState::new(DataFilter { cutoff_rad_s: cutoff, order }, &x0, &v[4..5]) else { return Ok(false) };
                let (x, u) = (corrupt(v[n..2 * n].to_vec(), &ex), corrupt(v[5..6].to_vec(), &eu));
                let stepped = st.step(h, &x, &u).is_ok();
                prop_assert!(st.state().iter().chain(st.input()).all(|v| v.is_finite()));
                Ok(stepped && st.reset(&x, &u).is_ok())
            },
        ),
    );
    // Exploration signals as a scenario file or a deserialised struct can hand them over.
    record(
        "adp::SumOfSines",
        drive(
            "adp::SumOfSines",
            cases,
            (
                (1usize..=3, 1usize..=6),
                vals(20usize..=20),
                edits(),
                (prop_oneof![Just(0.0), val()], prop_oneof![Just(1), len()], any::<bool>()),
            ),
            |((ch, terms), v, ed, (t, out, ragged))| {
                let v = corrupt(v, &ed);
                let mut s = SumOfSines::seeded(ch, terms, v.first().copied().unwrap_or(0.1), 0.1, 3.0, 7);
                if ragged {
                    s.phases_rad = v.chunks(terms.max(1)).map(|c| c.to_vec()).collect();
                }
                let mut buf = vec![0.0; if out == 1 { ch } else { out }];
                let direct = s.eval(t, &mut buf).is_ok();
                prop_assert!(!direct || buf.iter().all(|v| v.is_finite()) || !t.is_finite() || t.abs() > 1e15);
                let Ok(mut tr) = SinesTracker::new(s) else { return Ok(false) };
                Ok(direct && tr.eval(t, &mut buf).is_ok())
            },
        ),
    );

    // flex-model + sp-decompose: an arm from arbitrary parameters, its decomposition, state maps.
    record(
        "flex_model + sp_decompose",
        drive(
            "flex_model + sp_decompose",
            (cases / 5).max(1),
            (edits(), 0usize..=9, 0usize..=1, vals(prop_oneof![Just(6usize), len()].boxed()), (val(), val())),
            |(ed, n_modes, nl, x, (tau, theta_dot))| {
                let b = ArmConfig::default_arm(0.1);
                let p = corrupt(
                    vec![
                        b.length_m,
                        b.density_kg_per_m,
                        b.flexural_rigidity_n_m2,
                        b.hub_inertia_kg_m2,
                        b.payload_kg,
                        b.payload_inertia_kg_m2,
                        b.damping_ratio,
                    ],
                    &ed,
                );
                let get = |i: usize| p.get(i).copied().unwrap_or(0.3);
                let cfg = ArmConfig {
                    length_m: get(0),
                    density_kg_per_m: get(1),
                    flexural_rigidity_n_m2: get(2),
                    hub_inertia_kg_m2: get(3),
                    payload_kg: get(4),
                    payload_inertia_kg_m2: get(5),
                    damping_ratio: get(6),
                    n_modes: if ed.0.is_empty() { 2 } else { n_modes },
                    nonlinearity: [Nonlinearity::SmallDeflection, Nonlinearity::Full][nl],
                    section: None,
                };
                let Ok(params) = ArmParams::new(cfg) else { return Ok(false) };
                let Ok(model) = ArmModel::new(&params) else { return Ok(false) };
                let Ok(d) = Decomposition::new(&model) else { return Ok(false) };
                prop_assert!(d.epsilon().is_finite() && d.epsilon() > 0.0 && d.slow_gain().is_finite());
                if let Ok(xf) = d.fast_state(&x, tau) {
                    prop_assert!(xf.iter().all(|v| v.is_finite()));
                }
                if let Ok(zs) = d.quasi_steady_z(tau, theta_dot) {
                    prop_assert!(zs.iter().all(|v| v.is_finite()));
                    if let Ok(q) = d.reconstruct_q(&zs, &DVector::from_vec(x.clone())) {
                        prop_assert!(q.iter().all(|v| v.is_finite()));
                    }
                }
                if let Ok(s) = d.slow_state(&x, tau, theta_dot) {
                    prop_assert!(s.iter().all(|v| v.is_finite()));
                }
                let mut dx = vec![0.0; model.n_states()];
                if x.len() == model.n_states() && x.iter().all(|v| v.is_finite() && v.abs() < 10.0) {
                    model.dynamics(&x, 0.3, &mut dx);
                    prop_assert!(dx.iter().all(|v| v.is_finite()));
                }
                Ok(true)
            },
        ),
    );
    record(
        "flex_model::LinearPlant + simulate",
        drive(
            "flex_model::LinearPlant + simulate",
            cases,
            (
                prop_oneof![(1usize..=3, 1usize..=2).boxed(), (len(), len()).boxed()],
                vals(20usize..=20),
                edits(),
                (prop_oneof![Just(1e-2), val()], 0.0f64..40.0),
            ),
            |((n, m), v, ed, (h, t))| {
                let v = corrupt(v, &ed);
                let (a, b) =
                    (v.iter().copied().take(n * n).collect::<Vec<_>>(), v.iter().copied().skip(10).take(n * m).collect::<Vec<_>>());
                let Ok(p) = LinearPlant::new(&a, &b, n, m) else { return Ok(false) };
                // At most 40 samples when h is usable (the simulator accepts up to 1e10: a long run,
                // not a fuzz input).
                let horizon_s = if h.is_finite() && h > 0.0 { h * t.max(1.0) } else { t };
                let opts = SimOptions { sample_time_s: h, horizon_s, ..Default::default() };
                match simulate(&p, &mut |_t: f64, _x: &[f64], u: &mut [f64]| u.iter_mut().for_each(|v| *v = 0.1), &vec![0.1; n], &opts) {
                    Ok(traj) => {
                        prop_assert!(traj.times.iter().all(|v| v.is_finite()) && traj.final_state().iter().all(|v| v.is_finite()));
                        Ok(true)
                    }
                    Err(_) => Ok(false),
                }
            },
        ),
    );

    // smc: surfaces and laws at arbitrary states and parameters; the chattering metric.
    record(
        "smc laws",
        drive(
            "smc laws",
            cases,
            (
                prop_oneof![(1usize..=4).prop_map(|n| (n, n, n, n)).boxed(), (len(), len(), len(), len()).boxed()],
                vals(30usize..=30),
                edits(),
                (prop_oneof![Just((0.5, 0.05, 4.0, 2.0, 1e-3)), (val(), val(), val(), val(), val())]),
            ),
            |((g, a, b, xn), v, ed, (eta, width, k1, k2, dt))| {
                let v = corrupt(v, &ed);
                let take =
                    |skip: usize, k: usize| DVector::from_iterator(k, v.iter().copied().chain(std::iter::repeat(0.5)).skip(skip).take(k));
                let Ok(s) = SlidingSurface::new(
                    take(0, g),
                    DMatrix::from_iterator(a, a, v.iter().copied().chain(std::iter::repeat(0.5)).skip(4).take(a * a)),
                    take(20, b),
                ) else {
                    return Ok(false);
                };
                let x = take(24, xn);
                let f = DVector::from_element(s.G().len(), eta.abs());
                let mut ok = false;
                for sw in [Switching::Sign, Switching::Saturation { width }, Switching::Tanh { width }] {
                    if let Ok(l) = PaperLaw::new(s.clone(), eta, &f, sw)
                        && let Ok(u) = l.control(&x)
                    {
                        prop_assert!(u.is_finite());
                        ok = true;
                    }
                    if let Ok(l) = ReachingLaw::new(s.clone(), eta, sw)
                        && let Ok(u) = l.control(&x)
                    {
                        prop_assert!(u.is_finite());
                        ok = true;
                    }
                }
                if let Ok(mut st) = SuperTwisting::new(s, k1, k2, 0.0) {
                    for _ in 0..3 {
                        if let Ok(u) = st.control(&x, dt) {
                            prop_assert!(u.is_finite());
                            ok = true;
                        }
                    }
                }
                Ok(ok)
            },
        ),
    );
    record(
        "smc::chattering::measure",
        drive("smc::chattering::measure", cases, (vals(0usize..=300), prop_oneof![Just((1e-3, 10.0)), (val(), val())]), |(u, (dt, fc))| {
            match smc::chattering::measure(&u, dt, fc) {
                Ok(c) => {
                    prop_assert!(c.peak.is_finite() && c.total_variation.is_finite() && c.high_frequency_share.is_finite());
                    Ok(true)
                }
                Err(_) => Ok(false),
            }
        }),
    );

    // composite: the controller from arbitrary laws and parameters, at arbitrary states.
    let dec = Decomposition::new(&ArmModel::new(&ArmParams::default_arm(0.1).unwrap()).unwrap()).unwrap();
    let state = prop_oneof![prop::collection::vec(-1.5f64..1.5, 6).boxed(), vals(len()),];
    let params = prop_oneof![Just(vec![1.0, 2.0, 3.0, 5.0]), prop::collection::vec(val(), 4)];
    record(
        "composite::CompositeController",
        drive(
            "composite::CompositeController",
            cases,
            (
                (0usize..8, 0usize..2),
                params,
                state,
                (prop_oneof![Just(0.0), val()], prop_oneof![Just(1.0), val()]),
                prop::option::of((0usize..3, vals(len()), val())),
            ),
            |((law, slow_kind), p, x, (t, setpoint), explore)| {
                let fast = match law {
                    0 => FastLaw::None,
                    1 => FastLaw::PaperLiteral(Switching::Saturation { width: p[0] }),
                    2 => FastLaw::Reaching { bandwidth_hz: p[0] },
                    3 => FastLaw::ReachingTanh { bandwidth_hz: p[1] },
                    4 => FastLaw::ReachingSign,
                    5 => FastLaw::SuperTwisting { k1: p[3], k2: p[1] },
                    6 => FastLaw::LqSurface { bandwidth_hz: p[2] },
                    _ => FastLaw::Lq { r: p[3] },
                };
                let slow = if slow_kind == 0 {
                    SlowLaw::Gain([p[2], p[3]])
                } else {
                    SlowLaw::Fuzzy(FuzzyPd { error_range_rad: p[0], rate_range_rad_s: p[1], output_n_m: p[2] })
                };
                let exploration = explore.map(|(ch, f, a)| SumOfSines {
                    frequencies_rad_s: vec![f.clone(); ch],
                    phases_rad: vec![vec![0.0; f.len()]; ch],
                    amplitude_per_term: a,
                });
                let Ok(mut c) = CompositeController::new(dec.clone(), slow, fast, setpoint, exploration) else { return Ok(false) };
                let mut ok = false;
                for k in 0..3 {
                    if let Ok(sp) = c.evaluate(t + k as f64 * 1e-4, &x) {
                        prop_assert!(sp.slow.is_finite() && sp.fast.is_finite() && sp.s.is_finite(), "{sp:?}");
                        ok = true;
                    }
                    let mut u = vec![0.0; 1 + k % 2];
                    flex_model::sim::Controller::control(&mut c, t, &x, &mut u);
                    prop_assert!(c.take_failure().is_some() || u.iter().all(|v| v.is_finite()));
                }
                Ok(ok)
            },
        ),
    );
    record(
        "composite::relative_gain_error",
        drive("composite::relative_gain_error", cases, vals(4usize..=4), |v| {
            match composite::relative_gain_error([v[0], v[1]], [v[2], v[3]]) {
                Ok(e) => {
                    prop_assert!(e.is_finite());
                    Ok(true)
                }
                Err(_) => Ok(false),
            }
        }),
    );

    // The scenario-file parser: the shipped paper scenario with one key set to an arbitrary value.
    let base = include_str!("../scenarios/paper_m0.1.toml");
    let keys = [
        "payload_kg",
        "horizon_s",
        "sample_time_s",
        "record_every",
        "r",
        "bandwidth_hz",
        "theta_rad",
        "time_s",
        "q",
        "law",
        "switching",
        "kind",
    ];
    let value = prop_oneof![
        val().prop_map(|v| format!("{v:?}")),
        Just("\"x\"".to_string()),
        Just("[]".to_string()),
        Just("[1.0, nan]".to_string()),
        Just("-1".to_string()),
        Just("0".to_string()),
        Just("1e400".to_string()),
        Just("{ a = 1 }".to_string()),
        Just("\"sgn\"".to_string()),
    ];
    record(
        "flexarm::scenario_file",
        drive("flexarm::scenario_file", cases, (0usize..keys.len(), value, any::<bool>()), |(k, value, keep)| {
            let key = keys[k];
            let text: String = base
                .lines()
                .map(|l| {
                    if !keep && l.split('=').next().is_some_and(|lhs| lhs.trim() == key) {
                        format!("{key} = {value}")
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n");
            match flexarm::scenario_file::parse_scenario("fuzz.toml", &text) {
                Ok(spec) => {
                    let sc = spec.scenario();
                    prop_assert!(sc.horizon_s.is_finite() && sc.sample_time_s.is_finite() && sc.arm.payload_kg.is_finite());
                    Ok(true)
                }
                Err(e) => {
                    prop_assert!(e.to_string().contains("fuzz.toml"), "{e}");
                    Ok(false)
                }
            }
        }),
    );
    out
}

/// The JSON examples of adp as a user runs them: arbitrary JSON files; each run must end with
/// JSON whose numbers are finite (exit 0) or a message (exit 1), never a panic (exit 101).
fn json_examples(cases: u32) -> Vec<(&'static str, u64, u64)> {
    let dir = std::env::current_exe().unwrap().parent().unwrap().parent().unwrap().join("examples");
    let bins = [("solve_care", dir.join("solve_care")), ("radp_json", dir.join("radp_json"))];
    if bins.iter().any(|(_, b)| !b.exists()) {
        // `cargo test --workspace` builds adp's examples; a narrower build may not have.
        eprintln!("FUZZ: adp's examples not built ({}), skipped", dir.display());
        return vec![];
    }
    let tmp = std::env::temp_dir().join(format!("flexarm-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let num = prop_oneof![
        3 => (-3.0f64..3.0).prop_map(|v| serde_json::json!(v)),
        1 => Just(serde_json::json!(0)),
        1 => Just(serde_json::json!(1e300)),
        1 => Just(serde_json::json!(-1e300)),
        1 => Just(serde_json::json!("x")),
        1 => Just(serde_json::json!(null)),
    ];
    let matrix = prop::collection::vec(prop::collection::vec(num.clone(), 0..4), 0..4).prop_map(serde_json::Value::from);
    // A valid problem (the double integrator), with one key replaced by an arbitrary value
    // (a number, a matrix, or a ragged one) two times in three.
    let keys = ["A", "B", "Q", "R", "K0", "x0", "interval_s", "n_intervals", "X_ref", "exploration"];
    let replacement = prop_oneof![num.clone(), matrix.clone(), Just(serde_json::json!([[1.0, 2.0], [3.0]]))];
    let case = (prop_oneof![1 => Just(None), 2 => (0usize..keys.len()).prop_map(Some)], replacement);
    let mut out = vec![];
    for (name, bin) in &bins {
        let path = tmp.join(format!("{name}.json"));
        let r = drive(name, cases, case.clone(), |(key, value)| {
            let mut v = serde_json::json!({
                "name": "fuzz",
                "A": [[0.0, 1.0], [0.0, 0.0]], "B": [[0.0], [1.0]], "Q": [[1.0, 0.0], [0.0, 0.1]], "R": [[1.0]],
                "K0": [[1.0, 2.0]], "x0": [0.5, 0.0], "interval_s": 0.05, "n_intervals": 40,
                "X_ref": [[1.0488088481701516, 1.0], [1.0, 1.0488088481701516]],
                "exploration": {"terms_per_channel": 6, "amplitude_per_term": 0.2, "freq_min_rad_s": 0.3, "freq_max_rad_s": 3.0, "seed": 1},
            });
            if let Some(k) = key {
                v[keys[k]] = value;
            }
            std::fs::write(&path, v.to_string()).unwrap();
            let o = std::process::Command::new(bin).arg(&path).output().unwrap();
            let code = o.status.code();
            prop_assert!(code == Some(0) || code == Some(1), "{name}: exit {code:?}: {}", String::from_utf8_lossy(&o.stderr));
            if code == Some(0) {
                // serde_json writes a non-finite f64 as null: an Ok output has none.
                let out: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
                let mut nulls = vec![];
                find_nulls(&out, "", &mut nulls);
                prop_assert!(nulls.is_empty(), "{name}: null at {nulls:?}");
            }
            Ok(code == Some(0))
        });
        out.push((*name, r.0, r.1));
    }
    let _ = std::fs::remove_dir_all(&tmp);
    out
}

fn find_nulls(v: &serde_json::Value, path: &str, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Null => out.push(path.to_string()),
        serde_json::Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| find_nulls(x, &format!("{path}/{i}"), out)),
        serde_json::Value::Object(o) => o.iter().for_each(|(k, x)| find_nulls(x, &format!("{path}/{k}"), out)),
        _ => {}
    }
}

fn report(rows: &[(&str, u64, u64)]) -> u64 {
    let total: u64 = rows.iter().map(|r| r.1).sum();
    for (name, inputs, ok) in rows {
        eprintln!("FUZZ {name}: {inputs} inputs, {ok} Ok, {} typed errors, 0 panics, 0 non-finite Ok", inputs - ok);
    }
    eprintln!("FUZZ total: {total} inputs, 0 panics, 0 non-finite Ok results");
    total
}

#[test]
fn fuzz_public_entry_points() {
    let mut rows = all_targets(CASES);
    rows.extend(json_examples(40));
    rows.extend(super::fuzz_runs::run_targets(RUN_CASES));
    let total = report(&rows);
    // Every target drew its inputs (proptest rejects none here) and some reached an Ok result,
    // so that the property is also tested on results, not only on refusals.
    assert!(total >= 3000, "{total} inputs");
    for (name, inputs, ok) in &rows {
        assert!(*inputs > 0 && *ok > 0 && ok < inputs, "{name}: {ok} Ok of {inputs}: the strategy misses one side");
    }
}

#[test]
#[ignore = "long run: FLEXARM_FUZZ_CASES=8000 cargo test --release --test tests fuzz -- --ignored --nocapture"]
fn fuzz_long_run() {
    let cases = std::env::var("FLEXARM_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(8000);
    let mut rows = all_targets(cases);
    rows.extend(json_examples(cases / 20));
    rows.extend(super::fuzz_runs::run_targets(cases / 20));
    let total = report(&rows);
    assert!(total >= 100_000 || cases < 8000, "{total} inputs");
}
