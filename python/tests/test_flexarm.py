"""Tests of the Python bindings (DESIGN.md §14): the solvers against scipy and the CAREX
references, bad inputs, the scenario pipeline against the `flexarm` binary, pickling and
multiprocessing. Run: `pytest python/tests -s` (the -s shows the comparison tables)."""

import json
import math
import multiprocessing
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import timeit
from pathlib import Path

import numpy as np
import pytest

import flexarm

ROOT = Path(__file__).resolve().parents[2]
CAREX = sorted((ROOT / "tests" / "data" / "care").glob("*.json"))
QUICK = "name = \"quick\"\n[simulation]\nhorizon_s = 3.0\nrecord_every = 500\n[learning]\nduration_s = 4.0\n"


def carex(path):
    d = json.loads(path.read_text())
    return d, [np.array(d[k], dtype=float) for k in ("A", "B", "Q", "R")]


def best_time(f, number):
    return min(timeit.repeat(f, number=number, repeat=5)) / number


def test_care_matches_carex_references_and_scipy():
    scipy_linalg = pytest.importorskip("scipy.linalg")
    try:
        import control  # noqa: F401  (python-control, where installed)
    except ImportError:
        control = None
    print("\ncase          n  flexarm err  scipy err   t_flexarm    t_scipy     scipy/flexarm" + ("  control err" if control else ""))
    for path in CAREX:
        d, (A, B, Q, R) = carex(path)
        xref = np.array(d["X_ref"], dtype=float)
        tol = d["suggested_tol_X_rel"]
        r = flexarm.care(A, B, Q, R)
        err = np.linalg.norm(r.X - xref) / np.linalg.norm(xref)
        # The suggested tolerance of each case (its condition times the working precision, from
        # the reference file): the same bound the Rust tests hold care to.
        assert err <= tol, f"{path.name}: {err} > {tol}"
        assert r.closed_loop_max_real < 0
        n = A.shape[0]
        number = 200 if n <= 10 else 5
        # Timed as scipy solves: without the condition estimate (scipy computes none).
        t_ours = best_time(lambda: flexarm.care(A, B, Q, R, rcond=False), number)
        try:
            xs = scipy_linalg.solve_continuous_are(A, B, Q, R)
            serr = np.linalg.norm(xs - xref) / np.linalg.norm(xref)
            t_scipy = best_time(lambda: scipy_linalg.solve_continuous_are(A, B, Q, R), number)
            ratio = t_scipy / t_ours
        except Exception as e:  # scipy refuses some near-marginal cases
            serr, t_scipy, ratio = float("nan"), float("nan"), float("nan")
            print(f"  scipy failed on {path.name}: {e}")
        line = f"{path.stem:12s} {n:3d}  {err:10.2e}  {serr:10.2e}  {t_ours * 1e6:9.1f} µs {t_scipy * 1e6:9.1f} µs  {ratio:8.1f}×"
        if control is not None:
            try:
                xc, _, _ = control.care(A, B, Q, R)
                line += f"  {np.linalg.norm(np.asarray(xc) - xref) / np.linalg.norm(xref):10.2e}"
            except Exception as e:
                line += f"  failed ({e})"
        print(line)


def test_call_overhead_at_n_2_is_measured():
    # Reported, not asserted (speed is measured, never a test condition): the Python wrapper's
    # cost per call over the Rust solve, on the default slow problem.
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1 / 2.2411]])
    Q, R = np.diag([1.0, 0.1]), np.eye(1)
    per_call = best_time(lambda: flexarm.care(A, B, Q, R, rcond=False), 20000)
    rust = min(flexarm._native._care_seconds_per_call(A, B, Q, R, 20000) for _ in range(5))
    print(f"\ncare n = 2: {per_call * 1e6:.2f} µs from Python, {rust * 1e6:.2f} µs in Rust, overhead {(per_call - rust) * 1e6:.2f} µs")
    assert per_call > 0 and rust > 0


def test_solvers_agree_with_closed_forms_and_each_other():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [0.5]])
    Q, R = np.diag([1.0, 0.1]), np.eye(1)
    # DESIGN.md §5: K = [√(q1/r), √(q2/r + 2√(q1/r)/b)] for B = [0; b].
    K = flexarm.care(A, B, Q, R).K
    assert np.allclose(K, [[1.0, math.sqrt(0.1 + 2.0 / 0.5)]], rtol=1e-12)
    k = flexarm.kleinman(A, B, Q, R, [[3.0, 5.0]])
    assert np.allclose(k.K, K, rtol=1e-9) and k.iterations >= 1
    Acl = A - B @ K
    P = flexarm.lyap(Acl, Q + K.T @ R @ K).P
    assert np.allclose(P, flexarm.care(A, B, Q, R).X, rtol=1e-10)
    assert np.allclose(Acl.T @ P + P @ Acl + Q + K.T @ R @ K, 0, atol=1e-12)


def _double_integrator_samples():
    """The slow double integrator sampled at 1 ms under u = −K0x + e (sum of sines), K0 = [3, 5]."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [0.5]])
    K0 = np.array([[3.0, 5.0]])
    h, T = 1e-3, 20.0
    t = np.arange(0.0, T + h / 2, h)
    x = np.zeros((t.size, 2))
    u = np.zeros((t.size, 1))
    x[0] = [0.2, 0.0]
    for i in range(t.size):
        e = sum(0.1 * math.sin(w * t[i]) for w in np.linspace(0.3, 3.0, 8))
        u[i] = -K0 @ x[i] + e
        if i + 1 < t.size:
            f = lambda z: A @ z + B[:, 0] * u[i, 0]
            k1 = f(x[i]); k2 = f(x[i] + h / 2 * k1); k3 = f(x[i] + h / 2 * k2); k4 = f(x[i] + h * k3)
            x[i + 1] = x[i] + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return t, x, u


@pytest.mark.parametrize("K0, why", [
    # A − BK0 = [0 1; 1.5 −2.5]: eigenvalues 0.5 and −3, P_0 indefinite.
    ([[-3.0, 5.0]], "P_0 is not positive definite"),
    # A − BK0 = [0 1; −1.5 2.5]: eigenvalues 1 and 1.5, P_0 negative definite. (K0 = [0, 2],
    # eigenvalues 0 and −1, makes Θ_0 singular only for exact integrals, the Rust test's data;
    # the trapezoidal integrals of samples here lift it off singular.)
    ([[3.0, -5.0]], "P_0 is not positive definite"),
])
def test_radp_names_a_destabilising_K0(K0, why):
    # Off-policy: the data come from the stabilising behaviour gain [3, 5]; the K0 handed to
    # the iteration is another one, which does not stabilise. The error names K0, not Θ_k.
    t, x, u = _double_integrator_samples()
    with pytest.raises(flexarm.FlexarmError, match="the initial gain K0 does not stabilise") as e:
        flexarm.radp(t, x, u, list(range(0, t.size, 50)), np.diag([1.0, 0.1]), np.eye(1), np.array(K0))
    assert why in str(e.value)


def test_radp_learns_the_lqr_gain_from_samples():
    # The slow double integrator sampled at 1 ms under u = −K0x + e (sum of sines): RADP from the
    # samples alone (trapezoidal integrals, O(h²)) lands within 1e-3 of the CARE gain.
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [0.5]])
    Q, R = np.diag([1.0, 0.1]), np.eye(1)
    t, x, u = _double_integrator_samples()
    r = flexarm.radp(t, x, u, list(range(0, t.size, 50)), Q, R, np.array([[3.0, 5.0]]))
    assert r.rank == r.required_rank == 5
    K = flexarm.care(A, B, Q, R).K
    assert np.linalg.norm(r.K - K) / np.linalg.norm(K) < 1e-3

BAD = [
    ("non-square A", lambda: flexarm.care([[0, 1, 2], [0, 0, 1]], [[0], [1]], np.eye(2), [[1]])),
    ("B rows", lambda: flexarm.care(np.zeros((2, 2)), [[1.0]], np.eye(2), [[1]])),
    ("NaN in Q", lambda: flexarm.care([[0, 1], [0, 0]], [[0], [1]], [[np.nan, 0], [0, 1]], [[1]])),
    ("inf in A", lambda: flexarm.care([[0, np.inf], [0, 0]], [[0], [1]], np.eye(2), [[1]])),
    ("1-D B", lambda: flexarm.care([[0, 1], [0, 0]], [0, 1], np.eye(2), [[1]])),
    ("3-D A", lambda: flexarm.care(np.zeros((2, 2, 2)), [[0], [1]], np.eye(2), [[1]])),
    ("ragged list", lambda: flexarm.care([[0, 1], [0]], [[0], [1]], np.eye(2), [[1]])),
    ("strings", lambda: flexarm.care([["a", "b"], ["c", "d"]], [[0], [1]], np.eye(2), [[1]])),
    ("empty", lambda: flexarm.care(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)), [[1]])),
    ("R not positive", lambda: flexarm.care([[0, 1], [0, 0]], [[0], [1]], np.eye(2), [[-1]])),
    ("unstabilisable", lambda: flexarm.care([[1, 0], [0, 1]], [[1], [0]], np.eye(2), [[1]])),
    ("lyap unstable", lambda: flexarm.lyap([[1e300, 0], [0, 1]], np.eye(2))),
    ("kleinman K0 not stabilising", lambda: flexarm.kleinman([[0, 1], [0, 0]], [[0], [1]], np.eye(2), [[1]], [[-1, -1]])),
    ("radp mismatched rows", lambda: flexarm.radp([0, 1, 2], np.zeros((2, 2)), np.zeros((3, 1)), [0, 2], np.eye(2), [[1]], [[1, 1]])),
    ("scenario wrong type", lambda: flexarm.run(42)),
    ("scenario unknown key", lambda: flexarm.check({"arm": {"colour": "red"}})),
    ("scenario bad value", lambda: flexarm.check("[arm]\nlength_m = -1.0\n")),
    ("scenario missing file", lambda: flexarm.check("no_such_file.toml")),
    ("sweep bad shard", lambda: flexarm.sweep("[scenario]\n[grid]\n\"arm.payload_kg\" = [0.0]\n", shard=(3, 2))),
    ("sweep bad jobs", lambda: flexarm.sweep("[scenario]\n[grid]\n\"arm.payload_kg\" = [0.0]\n", jobs=0)),
    ("negative boundaries", lambda: flexarm.radp([0, 1, 2], np.zeros((3, 2)), np.zeros((3, 1)), [-1, 2], np.eye(2), [[1]], [[1, 1]])),
    ("negative max_iterations", lambda: flexarm.kleinman([[0, 1], [0, 0]], [[0], [1]], np.eye(2), [[1]], [[1, 1]], max_iterations=-1)),
    ("dict with NaN", lambda: flexarm.check({"arm": {"length_m": float("nan")}})),
    ("too long pair", lambda: flexarm.check({"controller": {"q": [1.0, 2.0, 3.0]}})),
]


def test_complex_arrays_and_non_finite_dict_values_are_named():
    # numpy would cast a complex array to real with only a ComplexWarning.
    with pytest.raises(flexarm.FlexarmError, match=r"^A: expected real numbers, found a complex array \(largest \|imaginary part\| 0.5\)"):
        flexarm.care(np.array([[0, 1 + 0.5j], [0, 0]]), [[0], [1]], np.eye(2), [[1]])
    with pytest.raises(flexarm.FlexarmError, match=r"^times: expected real numbers"):
        flexarm.radp(np.array([0, 1, 2], dtype=complex), np.zeros((3, 2)), np.zeros((3, 1)), [0, 2], np.eye(2), [[1]], [[1, 1]])
    # The key of a NaN or an infinity, not json's "Out of range float values are not JSON compliant".
    with pytest.raises(flexarm.FlexarmError, match=r"^scenario dict: arm\.length_m: found nan, expected a finite number"):
        flexarm.check({"arm": {"length_m": float("nan")}})
    with pytest.raises(flexarm.FlexarmError, match=r"^scenario dict: controller\.q\[1\]: found inf"):
        flexarm.check({"controller": {"q": [1.0, np.inf]}})


@pytest.mark.parametrize("name,call", BAD, ids=[b[0] for b in BAD])
def test_bad_inputs_raise_flexarm_error(name, call):
    with pytest.raises(flexarm.FlexarmError) as e:
        call()
    assert isinstance(e.value, ValueError)
    assert str(e.value), name


def test_any_memory_order_and_integer_arrays_work():
    A = np.array([[0, 1], [-2, -3]])  # integers
    B = np.array([[0], [1]])
    Q = np.eye(2)
    R = [[1]]  # a list of lists
    ref = flexarm.care(A.astype(float), B.astype(float), Q, np.eye(1)).X
    for a in (A, np.asfortranarray(A.astype(float)), A.astype(float)[:, ::1], np.ascontiguousarray(A.T.astype(float)).T):
        assert np.array_equal(flexarm.care(a, B, Q, R).X, ref)
    # A strided view (every other row and column of a larger array).
    big = np.zeros((4, 4))
    big[::2, ::2] = A
    assert np.array_equal(flexarm.care(big[::2, ::2], B, Q, R).X, ref)


def binary():
    env = os.environ.get("FLEXARM_BIN")
    for p in ([Path(env)] if env else []) + [ROOT / "target" / "release" / "flexarm", ROOT / "target" / "debug" / "flexarm"]:
        if p.is_file():
            return p
    if os.environ.get("FLEXARM_REQUIRE_BIN"):
        pytest.fail("the flexarm binary is missing (set FLEXARM_BIN)")
    pytest.skip("the flexarm binary is not built (cargo build --bin flexarm)")


def test_run_equals_the_command_line_on_the_same_file(tmp_path):
    exe = binary()
    scenario = tmp_path / "quick.toml"
    scenario.write_text(QUICK + "[[payload]]\ntime_s = 1.5\npayload_kg = 0.2\n[relearning]\nenabled = true\nwindow_s = 1.0\nresolve_every_s = 0.5\n")
    out = tmp_path / "out"
    subprocess.run([str(exe), "run", str(scenario), "--out", str(out)], check=True, capture_output=True)
    py = flexarm.run(scenario)
    import csv
    with open(out / "trajectory.csv") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    assert header == list(py["trajectory"].keys())
    for j, name in enumerate(header):
        cli = np.array([float(r[j]) if r[j] != "" else np.nan for r in body])
        # Same code, same inputs: bit for bit (the CSV holds each number's shortest round-trip text).
        assert np.array_equal(cli, py["trajectory"][name], equal_nan=True), name
    summary = json.loads((out / "summary.json").read_text())
    for key in ("metrics", "k_learned", "k_lqr", "gain_error", "learning", "relearn_events", "scenario"):
        plain = json.dumps(py[key], sort_keys=True, default=lambda a: a.tolist())
        assert json.dumps(summary[key], sort_keys=True) == plain, key


def test_results_and_configurations_pickle():
    r = flexarm.run(QUICK)
    back = pickle.loads(pickle.dumps(r))
    assert back["metrics"] == r["metrics"]
    assert all(np.array_equal(back["trajectory"][k], v, equal_nan=True) for k, v in r["trajectory"].items())
    c = flexarm.check(QUICK)
    assert pickle.loads(pickle.dumps(c)) == c
    # The resolved dict is itself a scenario: it resolves to itself.
    assert flexarm.check(c) == c
    s = flexarm.care([[0, 1], [0, 0]], [[0], [1]], np.eye(2), [[1]])
    s2 = pickle.loads(pickle.dumps(s))
    assert np.array_equal(s2.X, s.X) and np.array_equal(s2.closed_loop_eigenvalues, s.closed_loop_eigenvalues)


def metrics_of(payload):
    return flexarm.run({"arm": {"payload_kg": payload}, "simulation": {"horizon_s": 3.0, "record_every": 500}, "learning": {"duration_s": 4.0}})["metrics"]


def test_a_multiprocessing_pool_sweep_equals_the_serial_sweep():
    payloads = [0.0, 0.1, 0.2, 0.3]
    serial = [metrics_of(p) for p in payloads]
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        parallel = pool.map(metrics_of, payloads)
    assert parallel == serial
    # And flexarm.sweep (rayon inside, GIL released) on the same grid gives the same numbers.
    sw = flexarm.sweep(
        "[scenario]\n[scenario.simulation]\nhorizon_s = 3.0\nrecord_every = 500\n[scenario.learning]\nduration_s = 4.0\n"
        "[grid]\n\"arm.payload_kg\" = [0.0, 0.1, 0.2, 0.3]\n"
    )
    cols = sw["columns"]
    for i, m in enumerate(serial):
        for k, v in m.items():
            assert cols[k][i] == v or (math.isnan(cols[k][i]) and v is None), (i, k)
    assert sw["summary"]["points"] == 4 and sw["summary"]["errors"] == 0


def test_the_gil_is_released_during_a_run():
    # While one thread is inside the Rust call, Python code in another keeps running: the main
    # thread stamps its loop iterations, the worker stamps the call's entry and exit, and many
    # stamps must fall in the middle 60 % of the call (with the GIL held, none could: the
    # interpreter cannot switch threads while a C call holds it).
    span = {}
    done = threading.Event()

    def work():
        span["enter"] = time.perf_counter()
        flexarm.run(QUICK.replace("horizon_s = 3.0", "horizon_s = 8.0"))
        span["exit"] = time.perf_counter()
        done.set()

    stamps = []
    th = threading.Thread(target=work)
    th.start()
    while not done.is_set():
        stamps.append(time.perf_counter())
    th.join()
    a, b = span["enter"], span["exit"]
    inside = sum(1 for t in stamps if a + 0.2 * (b - a) < t < b - 0.2 * (b - a))
    assert b - a > 0.02, "the call was too short to test"
    assert inside > 1000, (inside, b - a)


def test_errors_pickle():
    with pytest.raises(flexarm.FlexarmError) as e:
        flexarm.check("[arm]\nlength_m = -1.0\n")
    back = pickle.loads(pickle.dumps(e.value))
    assert isinstance(back, flexarm.FlexarmError) and str(back) == str(e.value)


def test_results_are_numpy_arrays():
    r = flexarm.learn(QUICK)
    assert isinstance(r["k_learned"], np.ndarray) and r["k_learned"].shape == (2,)
    m = flexarm.modes(QUICK)
    assert isinstance(m["free_frequencies_hz"], np.ndarray)
    assert isinstance(m["links"][0]["phi_tip"], np.ndarray)


def test_two_link_scenario_from_python():
    """A [[links]] scenario goes through modes, check, learn and run like a one-link one."""
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[2] / "scenarios" / "two_link_dls.toml"
    m = flexarm.modes(path)
    assert len(m["links"]) == 2
    # DLS's printed link-2 frequencies, 2.18 and 15.91 Hz.
    assert abs(m["links"][1]["frequencies_hz"][0] - 2.18) < 0.005
    assert abs(m["links"][1]["frequencies_hz"][1] - 15.91) < 0.005
    text = path.read_text().replace("horizon_s = 10.0", "horizon_s = 1.0")
    r = flexarm.run(text)
    assert len(r["k_learned"]) == 2 and len(r["k_learned"][0]) == 4
    assert r["gain_error"] < 0.02
    assert r["trajectory"]["theta2_rad"].shape == r["trajectory"]["t_s"].shape
    with pytest.raises(flexarm.FlexarmError, match=r"links\[1\]\.n_modes"):
        flexarm.check({"links": [{}, {"n_modes": 0}]})


def test_a_two_link_sweep_equals_the_command_line_and_its_shards(tmp_path):
    # DESIGN.md §15: an n-link Monte Carlo sweep through Python (payload and each link's EI of
    # De Luca & Siciliano's arm, keys into [[links]] by a 0-based index): the same sweep.csv as
    # `flexarm sweep` byte for byte, and its 3 shards together the unsharded rows.
    exe = binary()
    base = (ROOT / "scenarios" / "two_link_dls.toml").read_text().replace("horizon_s = 10.0", "horizon_s = 2.0", 1)
    (tmp_path / "dls.toml").write_text(base)
    sweep_file = tmp_path / "sweep.toml"
    sweep_file.write_text(
        'base = "dls.toml"\n[monte_carlo]\nsamples = 3\nseed = 1991\n"tip.payload_kg" = { uniform = [0.05, 0.2] }\n'
        '"links[0].flexural_rigidity_n_m2" = { uniform = [0.8, 1.2] }\n"links[1].flexural_rigidity_n_m2" = { uniform = [0.8, 1.2] }\n'
    )
    out = tmp_path / "out"
    subprocess.run([str(exe), "sweep", str(sweep_file), "--out", str(out)], check=True, capture_output=True)
    py = flexarm.sweep(sweep_file)
    assert py["csv"].encode() == (out / "sweep.csv").read_bytes()
    assert py["header"][5:8] == ["k1_1", "k1_2", "k1_3"] and "vibration_decay_time_s_2" in py["header"]
    assert py["summary"]["errors"] == 0
    rows = {}
    for i in (1, 2, 3):
        part = flexarm.sweep(sweep_file, shard=(i, 3))
        for line in part["csv"].splitlines()[1:]:
            rows[int(line.split(",")[0])] = line
    assert [rows[k] for k in sorted(rows)] == py["csv"].splitlines()[1:]
