//! `flexarm._native`: the Rust side of the Python package (DESIGN.md §14).
//!
//! Every function takes float64 numpy arrays (the Python wrapper converts lists, integer
//! arrays and any memory order with `numpy.asarray`), checks shapes through the typed errors of
//! the crates, releases the GIL while it computes, and returns plain dicts of numpy arrays and
//! numbers (which pickle). Every error is a `flexarm.FlexarmError` (a `ValueError`) carrying
//! the typed error's message.

use composite::spec::{learn_scenario, modes as spec_modes, run_scenario};
use faer::Mat;
use flexarm::scenario_file::AnyScenario;
use numpy::{Complex64, IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

pyo3::create_exception!(_native, FlexarmError, PyValueError, "A flexarm error: bad input or a result that failed its checks.");

fn err(e: impl std::fmt::Display) -> PyErr {
    FlexarmError::new_err(e.to_string())
}

/// Runs `f` with its panics caught: a panic (a bug of flexarm) becomes a `FlexarmError` that
/// says so and names the call, never a `PanicException` across the boundary.
fn caught<T, E: std::fmt::Display>(call: &str, f: impl FnOnce() -> Result<T, E>) -> Result<T, String> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(|e| e.to_string()),
        Err(p) => {
            let what = p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned()).unwrap_or_default();
            Err(format!("internal error (a bug of flexarm, please report it) in flexarm.{call}: {what}"))
        }
    }
}

/// A numpy matrix as a faer matrix (any strides).
fn mat(a: &PyReadonlyArray2<'_, f64>) -> Mat<f64> {
    let v = a.as_array();
    Mat::from_fn(v.nrows(), v.ncols(), |i, j| v[[i, j]])
}

fn to_np<'py>(py: Python<'py>, m: &Mat<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (r, c) = (m.nrows(), m.ncols());
    Ok(numpy::ndarray::Array2::from_shape_fn((r, c), |(i, j)| m[(i, j)]).into_pyarray(py))
}

fn vec_np<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// An optional float64 matrix argument as a faer matrix.
fn opt_mat(a: &Option<PyReadonlyArray2<'_, f64>>) -> Option<Mat<f64>> {
    a.as_ref().map(mat)
}

/// The stabilising solution of the generalised CARE AᵀXE + EᵀXA − (EᵀXB + S)R⁻¹(BᵀXE + Sᵀ) + Q = 0
/// (E = I, S = 0 when omitted; scipy's conventions), as the tuple of the fields of
/// `flexarm.CareResult` (a tuple, not a dict: this is the per-call cost that small problems
/// feel). `condition` estimates the reciprocal condition number (NaN without).
#[pyfunction]
#[pyo3(signature = (a, b, q, r, e=None, s=None, condition=true))]
#[allow(clippy::too_many_arguments)]
fn care<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    e: Option<PyReadonlyArray2<'py, f64>>,
    s: Option<PyReadonlyArray2<'py, f64>>,
    condition: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    let (a, b, q, r, e, s) = (mat(&a), mat(&b), mat(&q), mat(&r), opt_mat(&e), opt_mat(&s));
    let opts = adp::CareOptions { estimate_condition: condition, ..Default::default() };
    let sol = py
        .detach(|| {
            caught("care", || {
                adp::care_general(
                    a.as_ref(),
                    b.as_ref(),
                    q.as_ref(),
                    r.as_ref(),
                    e.as_ref().map(|m| m.as_ref()),
                    s.as_ref().map(|m| m.as_ref()),
                    &opts,
                )
            })
        })
        .map_err(err)?;
    let eig: Vec<Complex64> = sol.closed_loop_eigenvalues.iter().map(|&(re, im)| Complex64::new(re, im)).collect();
    (
        to_np(py, &sol.X)?,
        to_np(py, &sol.K)?,
        PyArray1::from_vec(py, eig),
        sol.closed_loop_max_real,
        sol.relative_residual,
        sol.normalised_residual,
        sol.subspace_condition,
        sol.sign_iterations,
        sol.newton_steps,
        sol.twofold_steps,
        sol.forward_error,
        sol.rcond,
    )
        .into_pyobject(py)
}

/// The stabilising solution of the generalised DARE AᵀXA − EᵀXE − (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ)
/// + Q = 0 (E = I, S = 0 when omitted; scipy's conventions), as the tuple of the fields of
/// `flexarm.DareResult`.
#[pyfunction]
#[pyo3(signature = (a, b, q, r, e=None, s=None))]
#[allow(clippy::too_many_arguments)]
fn dare<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    e: Option<PyReadonlyArray2<'py, f64>>,
    s: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let (a, b, q, r, e, s) = (mat(&a), mat(&b), mat(&q), mat(&r), opt_mat(&e), opt_mat(&s));
    let sol = py
        .detach(|| {
            caught("dare", || {
                adp::dare_with(
                    a.as_ref(),
                    b.as_ref(),
                    q.as_ref(),
                    r.as_ref(),
                    e.as_ref().map(|m| m.as_ref()),
                    s.as_ref().map(|m| m.as_ref()),
                    &adp::DareOptions::default(),
                )
            })
        })
        .map_err(err)?;
    let eig: Vec<Complex64> = sol.closed_loop_eigenvalues.iter().map(|&(re, im)| Complex64::new(re, im)).collect();
    (
        to_np(py, &sol.X)?,
        to_np(py, &sol.K)?,
        PyArray1::from_vec(py, eig),
        sol.closed_loop_spectral_radius,
        sol.relative_residual,
        sol.normalised_residual,
        sol.forward_error,
        sol.rcond,
        sol.doublings,
        sol.newton_steps,
    )
        .into_pyobject(py)
}

/// Seconds per call of the Rust `care` alone (as Python's `care(…, rcond=False)` calls it)
/// over `repeats` calls (for the overhead measurement).
#[pyfunction]
fn _care_seconds_per_call(
    py: Python<'_>,
    a: PyReadonlyArray2<'_, f64>,
    b: PyReadonlyArray2<'_, f64>,
    q: PyReadonlyArray2<'_, f64>,
    r: PyReadonlyArray2<'_, f64>,
    repeats: usize,
) -> PyResult<f64> {
    let (a, b, q, r) = (mat(&a), mat(&b), mat(&q), mat(&r));
    let opts = adp::CareOptions::default();
    py.detach(|| {
        let start = std::time::Instant::now();
        for _ in 0..repeats.max(1) {
            std::hint::black_box(adp::care_general(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), None, None, &opts))?;
        }
        Ok(start.elapsed().as_secs_f64() / repeats.max(1) as f64)
    })
    .map_err(|e: adp::AdpError| err(e))
}

/// The Lyapunov equation AᵀP + PA + Q = 0.
#[pyfunction]
fn lyap<'py>(py: Python<'py>, a: PyReadonlyArray2<'py, f64>, q: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyDict>> {
    let (a, q) = (mat(&a), mat(&q));
    let s = py.detach(|| caught("lyap", || adp::lyap(a.as_ref(), q.as_ref()))).map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("P", to_np(py, &s.P)?)?;
    d.set_item("normalised_residual", s.normalised_residual)?;
    d.set_item("iterations", s.iterations)?;
    Ok(d)
}

fn iterates<'py>(py: Python<'py>, d: &Bound<'py, PyDict>, it: &adp::KleinmanResult) -> PyResult<()> {
    let gains = PyList::empty(py);
    for k in &it.gains {
        gains.append(to_np(py, k)?)?;
    }
    let values = PyList::empty(py);
    for p in &it.values {
        values.append(to_np(py, p)?)?;
    }
    d.set_item("K", to_np(py, it.gains.last().ok_or_else(|| err("no iterate"))?)?)?;
    d.set_item("P", to_np(py, it.values.last().ok_or_else(|| err("no value matrix"))?)?)?;
    d.set_item("gains", gains)?;
    d.set_item("values", values)?;
    d.set_item("changes", vec_np(py, &it.changes))?;
    d.set_item("iterations", it.iterations())?;
    Ok(())
}

/// Kleinman's iteration (19)-(20) from a stabilising K0.
#[pyfunction]
#[pyo3(signature = (a, b, q, r, k0, tolerance=1e-10, max_iterations=50))]
fn kleinman<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    k0: PyReadonlyArray2<'py, f64>,
    tolerance: f64,
    max_iterations: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let (a, b, q, r, k0) = (mat(&a), mat(&b), mat(&q), mat(&r), mat(&k0));
    let options = adp::KleinmanOptions { tolerance, max_iterations };
    let res = py
        .detach(|| caught("kleinman", || adp::kleinman(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), k0.as_ref(), &options)))
        .map_err(err)?;
    let d = PyDict::new(py);
    iterates(py, &d, &res)?;
    Ok(d)
}

/// Data-driven RADP (Jiang & Jiang 2012) on sampled data: times (l,), states (l, n), inputs
/// (l, m) with the input held from each sample to the next (ZOH), interval boundaries as
/// sample indices.
#[pyfunction]
#[pyo3(signature = (times, states, inputs, boundaries, q, r, k0, tolerance=1e-10, max_iterations=50, rank_tolerance=1e-10))]
fn radp<'py>(
    py: Python<'py>,
    times: PyReadonlyArray1<'py, f64>,
    states: PyReadonlyArray2<'py, f64>,
    inputs: PyReadonlyArray2<'py, f64>,
    boundaries: Vec<usize>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    k0: PyReadonlyArray2<'py, f64>,
    tolerance: f64,
    max_iterations: usize,
    rank_tolerance: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let t: Vec<f64> = times.as_array().iter().copied().collect();
    let (x, u) = (states.as_array(), inputs.as_array());
    let (n, m) = (x.ncols(), u.ncols());
    if x.nrows() != t.len() || u.nrows() != t.len() {
        return Err(err(format!("states and inputs: expected {} rows (one per time), found {} and {}", t.len(), x.nrows(), u.nrows())));
    }
    let xs: Vec<f64> = x.rows().into_iter().flat_map(|r| r.to_vec()).collect();
    let us: Vec<f64> = u.rows().into_iter().flat_map(|r| r.to_vec()).collect();
    let (q, r, k0) = (mat(&q), mat(&r), mat(&k0));
    let options = adp::radp::RadpOptions { stop: adp::KleinmanOptions { tolerance, max_iterations }, rank_tolerance, ..Default::default() };
    let res = py
        .detach(|| {
            caught("radp", || {
                let data = adp::radp::RadpData::from_samples(n, m, &t, &xs, &us, &boundaries)?;
                adp::radp::radp(&data, q.as_ref(), r.as_ref(), k0.as_ref(), &options)
            })
        })
        .map_err(err)?;
    let d = PyDict::new(py);
    iterates(py, &d, &res.iterates)?;
    d.set_item("rank", res.rank)?;
    d.set_item("required_rank", res.required_rank)?;
    d.set_item("condition", res.condition)?;
    d.set_item("scaled_condition", res.scaled_condition)?;
    d.set_item("excitation_ratio", res.excitation_ratio)?;
    d.set_item("residuals", vec_np(py, &res.residuals))?;
    d.set_item("rows", res.n_rows)?;
    Ok(d)
}

/// A scenario of either kind (one link, or `[[links]]`) from TOML text or a dict's JSON dump.
fn any_from(text: &str, file: &str, is_json: bool) -> PyResult<AnyScenario> {
    if is_json {
        let v: serde_json::Value = serde_json::from_str(text).map_err(err)?;
        flexarm::scenario_file::parse_any("<dict>", &toml_text(&v)?).map_err(err)
    } else {
        flexarm::scenario_file::parse_any(file, text).map_err(err)
    }
}

fn toml_text(v: &serde_json::Value) -> PyResult<String> {
    let t: toml::Value = serde_json::from_value(v.clone()).map_err(|e| err(format!("scenario dict: {e}")))?;
    toml::to_string(&t).map_err(|e| err(format!("scenario dict: {e}")))
}

fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        serde_json::Value::Null => py.None().into_bound(py),
        serde_json::Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        serde_json::Value::Number(n) => match (n.as_u64(), n.as_i64(), n.as_f64()) {
            (Some(u), _, _) => u.into_pyobject(py)?.into_any(),
            (_, Some(i), _) => i.into_pyobject(py)?.into_any(),
            (_, _, Some(f)) => f.into_pyobject(py)?.into_any(),
            _ => py.None().into_bound(py),
        },
        serde_json::Value::String(s) => s.into_pyobject(py)?.into_any(),
        serde_json::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(json_to_py(py, x)?)?;
            }
            l.into_any()
        }
        serde_json::Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// The resolved scenario (every default filled) as a dict.
#[pyfunction]
#[pyo3(signature = (text, file="<scenario>", is_json=false))]
fn check<'py>(py: Python<'py>, text: &str, file: &str, is_json: bool) -> PyResult<Bound<'py, PyAny>> {
    let v = match any_from(text, file, is_json)? {
        AnyScenario::One(spec) => serde_json::to_value(&spec).map_err(err)?,
        AnyScenario::Chain(spec) => {
            let text = flexarm::scenario_file::chain_to_toml(&spec).map_err(err)?;
            let t: toml::Value = toml::from_str(&text).map_err(err)?;
            serde_json::to_value(t).map_err(err)?
        }
    };
    json_to_py(py, &v)
}

/// The resolved scenario as TOML text.
#[pyfunction]
#[pyo3(signature = (text, file="<scenario>", is_json=false))]
fn check_toml(text: &str, file: &str, is_json: bool) -> PyResult<String> {
    match any_from(text, file, is_json)? {
        AnyScenario::One(spec) => flexarm::scenario_file::to_toml(&spec).map_err(err),
        AnyScenario::Chain(spec) => flexarm::scenario_file::chain_to_toml(&spec).map_err(err),
    }
}

/// `flexarm modes`.
#[pyfunction]
#[pyo3(signature = (text, file="<scenario>", is_json=false))]
fn modes<'py>(py: Python<'py>, text: &str, file: &str, is_json: bool) -> PyResult<Bound<'py, PyAny>> {
    let m = match any_from(text, file, is_json)? {
        AnyScenario::One(spec) => py.detach(|| caught("modes", || spec_modes(&spec, spec.truth.n_modes.is_some()))),
        AnyScenario::Chain(spec) => py.detach(|| caught("modes", || spec.modes())),
    }
    .map_err(err)?;
    json_to_py(py, &serde_json::to_value(&m).map_err(err)?)
}

/// `flexarm learn`.
#[pyfunction]
#[pyo3(signature = (text, file="<scenario>", is_json=false))]
fn learn<'py>(py: Python<'py>, text: &str, file: &str, is_json: bool) -> PyResult<Bound<'py, PyAny>> {
    match any_from(text, file, is_json)? {
        AnyScenario::One(spec) => {
            let l = py.detach(|| caught("learn", || learn_scenario(&spec))).map_err(err)?;
            json_to_py(py, &flexarm::report::learn_json(&spec, &l))
        }
        AnyScenario::Chain(spec) => {
            let l = py.detach(|| caught("learn", || spec.learn())).map_err(err)?;
            json_to_py(py, &serde_json::to_value(&l).map_err(err)?)
        }
    }
}

/// `flexarm run`: the summary dict with the trajectory's columns as numpy arrays.
#[pyfunction]
#[pyo3(signature = (text, file="<scenario>", is_json=false))]
fn run<'py>(py: Python<'py>, text: &str, file: &str, is_json: bool) -> PyResult<Bound<'py, PyAny>> {
    let spec = match any_from(text, file, is_json)? {
        AnyScenario::One(spec) => spec,
        AnyScenario::Chain(spec) => {
            let r = py.detach(|| caught("run", || spec.run())).map_err(err)?;
            let out = json_to_py(py, &flexarm::report::chain_summary(&spec, &r))?;
            let traj = PyDict::new(py);
            let gain = flexarm::report::chain_gain_in_force(&spec, &r);
            for (name, col) in flexarm::report::chain_trajectory_columns(&r, &spec, &gain) {
                traj.set_item(name, vec_np(py, &col))?;
            }
            out.set_item("trajectory", traj)?;
            return Ok(out);
        }
    };
    let r = py.detach(|| caught("run", || run_scenario(&spec))).map_err(err)?;
    let out = json_to_py(py, &flexarm::report::run_summary(&spec, &r))?;
    let traj = PyDict::new(py);
    for (name, col) in flexarm::report::trajectory_columns(&r) {
        traj.set_item(name, vec_np(py, &col))?;
    }
    out.set_item("trajectory", traj)?;
    Ok(out)
}

/// `flexarm sweep` (all cores, or `jobs`; one shard with `shard = (I, N)`): the rows of
/// `sweep.csv` as columns (numbers as floats, NaN for an empty cell; the error column as text)
/// and the summary of `sweep_summary.json`.
#[pyfunction]
#[pyo3(signature = (text, file="<sweep>", base_dir=".", jobs=None, shard=None, is_json=false))]
fn sweep<'py>(
    py: Python<'py>,
    text: &str,
    file: &str,
    base_dir: &str,
    jobs: Option<usize>,
    shard: Option<(usize, usize)>,
    is_json: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let converted;
    let text = if is_json {
        converted = toml_text(&serde_json::from_str(text).map_err(err)?)?;
        converted.as_str()
    } else {
        text
    };
    let dir = std::path::PathBuf::from(base_dir);
    let load = |rel: &str| flexarm::scenario_file::load_any(&dir.join(rel));
    let sw = flexarm::sweep::parse_sweep(file, text, &load).map_err(err)?;
    let (i, n) = shard.unwrap_or((1, 1));
    if !(n >= 1 && (1..=n).contains(&i)) {
        return Err(err(format!("shard: found ({i}, {n}), expected (I, N) with 1 <= I <= N")));
    }
    if jobs == Some(0) {
        return Err(err("jobs: found 0, expected an integer >= 1"));
    }
    let rows = py.detach(|| {
        caught("sweep", || -> Result<Vec<Vec<String>>, String> {
            use rayon::prelude::*;
            let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs.unwrap_or(0)).build().map_err(|e| e.to_string())?;
            let idx: Vec<usize> = (0..sw.len()).filter(|k| k % n == i - 1).collect();
            Ok(pool.install(|| idx.par_iter().map(|&k| flexarm::sweep::run_point(&sw.point(k))).collect()))
        })
    });
    let rows = rows.map_err(err)?;
    let mut header = vec!["index".to_string(), "seed".into()];
    header.extend(sw.keys());
    header.extend(sw.metric_columns());
    let summary = flexarm::report::sweep_summary(&sw.name, sw.len(), &header, &rows, shard);
    let cols = PyDict::new(py);
    for (c, name) in header.iter().enumerate() {
        if name == "error" {
            let l = PyList::empty(py);
            for r in &rows {
                l.append(&r[c])?;
            }
            cols.set_item(name, l)?;
        } else {
            let v: Vec<f64> = rows.iter().map(|r| r[c].parse::<f64>().unwrap_or(f64::NAN)).collect();
            cols.set_item(name, vec_np(py, &v))?;
        }
    }
    let out = PyDict::new(py);
    let csv = String::from_utf8(flexarm::report::sweep_csv(&header, &rows).map_err(err)?).map_err(err)?;
    out.set_item("columns", cols)?;
    out.set_item("header", header)?;
    out.set_item("csv", csv)?;
    out.set_item("summary", json_to_py(py, &summary)?)?;
    Ok(out.into_any())
}

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("FlexarmError", m.py().get_type::<FlexarmError>())?;
    m.add_function(wrap_pyfunction!(care, m)?)?;
    m.add_function(wrap_pyfunction!(dare, m)?)?;
    m.add_function(wrap_pyfunction!(_care_seconds_per_call, m)?)?;
    m.add_function(wrap_pyfunction!(lyap, m)?)?;
    m.add_function(wrap_pyfunction!(kleinman, m)?)?;
    m.add_function(wrap_pyfunction!(radp, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(check_toml, m)?)?;
    m.add_function(wrap_pyfunction!(modes, m)?)?;
    m.add_function(wrap_pyfunction!(learn, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    Ok(())
}
