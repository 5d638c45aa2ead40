"""Issue 27: no panic crosses the Python boundary. Seeded arbitrary inputs to the matrix
solvers and to scenario runs: every failure is a flexarm.FlexarmError (a ValueError) with a
message, never a PanicException, a crash or another exception type."""

import math
import random

import numpy as np

import flexarm

SPECIAL = [0.0, -1.0, 1.0, math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, 3.5]


def _value(rng):
    return rng.choice(SPECIAL) if rng.random() < 0.5 else rng.uniform(-3.0, 3.0)


def _matrix(rng, r, c):
    return np.array([[_value(rng) for _ in range(c)] for _ in range(r)], dtype=float).reshape(r, c)


def test_matrix_solvers_raise_only_flexarm_errors():
    rng = random.Random(27)
    counts = {"ok": 0, "error": 0}
    for _ in range(300):
        n, m = rng.randint(0, 4), rng.randint(0, 3)
        shapes = [(n, n), (n, m), (n, n), (m, m)]
        if rng.random() < 0.3:
            shapes = [(rng.randint(0, 4), rng.randint(0, 4)) for _ in shapes]
        a, b, q, r = (_matrix(rng, *s) for s in shapes)
        for call in (
            lambda: flexarm.care(a, b, q, r).X,
            lambda: flexarm.dare(a, b, q, r).X,
            lambda: flexarm.lyap(a, q).P,
        ):
            try:
                x = call()
                counts["ok"] += 1
                assert np.all(np.isfinite(x))
            except flexarm.FlexarmError as e:
                assert str(e), "an error without a message"
                counts["error"] += 1
    print(f"PY FUZZ solvers: {counts}")
    assert counts["ok"] > 0 and counts["error"] > 0


KEYS = [
    ("arm", "payload_kg"),
    ("arm", "n_modes"),
    ("arm", "flexural_rigidity_n_m2"),
    ("simulation", "sample_time_s"),
    ("simulation", "record_every"),
    ("controller", "r"),
    ("controller", "kind"),
    ("actuator", "delay_samples"),
    ("disturbance", "coulomb_n_m"),
    ("sensors", "measured"),
]


def test_scenario_runs_raise_only_flexarm_errors():
    rng = random.Random(2027)
    counts = {"ok": 0, "error": 0}
    for _ in range(40):
        scenario = {
            "name": "py fuzz",
            "simulation": {"horizon_s": 0.2, "record_every": 100},
            "controller": {"kind": "lqr-composite"},
        }
        table, key = rng.choice(KEYS)
        value = rng.choice([_value(rng), rng.randint(-2, 50), "x", "tip", "pd", [1.0, math.nan], True])
        scenario.setdefault(table, {})[key] = value
        try:
            out = flexarm.run(scenario)
            counts["ok"] += 1
            # NaN (written as null) only where the definition allows it: never settled.
            for k, v in out["metrics"].items():
                assert (v is None and k == "settling_time_s") or math.isfinite(v), (k, v)
            assert isinstance(out["warnings"], list)
        except flexarm.FlexarmError as e:
            assert str(e)
            counts["error"] += 1
    print(f"PY FUZZ scenarios: {counts}")
    assert counts["ok"] > 0 and counts["error"] > 0
