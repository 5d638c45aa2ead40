"""flexarm: learning control of a flexible manipulator with a varying payload, from numpy.

The solvers of the Rust crate ``adp`` on float64 numpy arrays:

- :func:`care` -- the stabilising solution of the continuous-time algebraic Riccati equation
  AᵀX + XA − XBR⁻¹BᵀX + Q = 0 (the paper's eq. (14)), by the matrix sign function with Newton
  refinement;
- :func:`lyap` -- the Lyapunov equation AᵀP + PA + Q = 0;
- :func:`kleinman` -- Kleinman's policy iteration (the paper's eqs. (19)-(20));
- :func:`radp` -- the data-driven off-policy RADP of Jiang & Jiang (2012) (the paper's eqs.
  (21)-(29)), solved by column-pivoted QR, never the normal equations (28);

and the scenario pipeline of the ``flexarm`` command line (DESIGN.md §11): :func:`modes`,
:func:`learn`, :func:`run`, :func:`sweep`, :func:`check`, on a scenario given as TOML text, a
path, or a dict with the keys of the scenario files. Results are dicts of numpy arrays and
numbers (and small dataclasses for the solvers), all of which pickle, so they travel through
``multiprocessing``, Ray and Dask. Every error is a :class:`FlexarmError` (a ``ValueError``)
with the typed error's message. The GIL is released during every solve and run.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Tuple, Union

import numpy as np

from . import _native
from ._native import FlexarmError

# Pickle finds the exception here (errors raised in multiprocessing workers travel back).
FlexarmError.__module__ = "flexarm"

__all__ = [
    "FlexarmError",
    "CareResult",
    "DareResult",
    "LyapResult",
    "KleinmanResult",
    "RadpResult",
    "care",
    "dare",
    "lyap",
    "kleinman",
    "radp",
    "check",
    "check_toml",
    "modes",
    "learn",
    "run",
    "sweep",
]

Scenario = Union[str, "os.PathLike[str]", Mapping[str, Any]]


def _real(name: str, x: Any) -> None:
    """Refuses complex input: the solvers are real, and numpy's cast would drop the imaginary
    part with only a warning."""
    try:
        complex_input = np.iscomplexobj(x)
    except (TypeError, ValueError):
        return  # not an array of numbers at all: the float conversion says so
    if complex_input:
        imag = float(np.max(np.abs(np.imag(np.asarray(x))), initial=0.0))
        raise FlexarmError(
            f"{name}: expected real numbers, found a complex array (largest |imaginary part| {imag:g}); "
            "pass its .real if the imaginary part is meant to be zero"
        )


def _mat(name: str, x: Any) -> np.ndarray:
    """A float64 2-D array (lists, integer arrays and any memory order accepted; complex refused)."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.ndim == 2:
        return x
    _real(name, x)
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise FlexarmError(f"{name}: expected a 2-D array of numbers ({e})") from None
    if a.ndim != 2:
        raise FlexarmError(f"{name}: expected a 2-D array, found {a.ndim}-D with shape {a.shape}")
    return a


def _vec(name: str, x: Any) -> np.ndarray:
    _real(name, x)
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise FlexarmError(f"{name}: expected a 1-D array of numbers ({e})") from None
    if a.ndim != 1:
        raise FlexarmError(f"{name}: expected a 1-D array, found {a.ndim}-D with shape {a.shape}")
    return a


@dataclass(slots=True)
class CareResult:
    """The stabilising CARE solution: X = Xᵀ ⪰ 0, K = R⁻¹BᵀX (u = −Kx), the spectrum of A − BK."""

    X: np.ndarray
    K: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    closed_loop_max_real: float
    relative_residual: float
    normalised_residual: float
    subspace_condition: float
    sign_iterations: int
    newton_steps: int
    twofold_steps: int
    forward_error: float
    rcond: float


@dataclass(slots=True)
class DareResult:
    """The stabilising DARE solution: X = Xᵀ, K = (R + BᵀXB)⁻¹(BᵀXA + Sᵀ) (u = −Kx), the
    generalised spectrum of (A − BK, E) inside the unit circle, residuals and estimates."""

    X: np.ndarray
    K: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    closed_loop_spectral_radius: float
    relative_residual: float
    normalised_residual: float
    forward_error: float
    rcond: float
    doublings: int
    newton_steps: int


@dataclass
class LyapResult:
    """P solving AᵀP + PA + Q = 0, with its normalised residual."""

    P: np.ndarray
    normalised_residual: float
    iterations: int


@dataclass
class KleinmanResult:
    """Kleinman's iterates: K_0 … K_{k+1}, P_0 … P_k, the changes ‖P_j − P_{j−1}‖_F."""

    K: np.ndarray
    P: np.ndarray
    gains: list
    values: list
    changes: np.ndarray
    iterations: int


@dataclass
class RadpResult(KleinmanResult):
    """RADP's iterates with the rank test and the condition of the least squares."""

    rank: int = 0
    required_rank: int = 0
    condition: float = float("nan")
    scaled_condition: float = float("nan")
    excitation_ratio: float = float("nan")
    residuals: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rows: int = 0


def _count(name: str, v: Any) -> None:
    if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1):
        raise FlexarmError(f"{name}: found {v!r}, expected an integer >= 1")


def _opt(name: str, x: Any) -> Optional[np.ndarray]:
    return None if x is None else _mat(name, x)


def care(A: Any, B: Any, Q: Any, R: Any, e: Any = None, s: Any = None, *, rcond: bool = True) -> CareResult:
    """Solve AᵀXE + EᵀXA − (EᵀXB + S)R⁻¹(BᵀXE + Sᵀ) + Q = 0 for its stabilising X (eq. (14)
    with E = I, S = 0 when omitted: scipy's ``solve_continuous_are(a, b, q, r, e, s)``).

    The result carries the residuals, the forward-error estimate and the reciprocal condition
    estimate ``rcond`` (about 15 Lyapunov solves, several times the solve itself: ``rcond=False``
    skips it and reports NaN). Raises FlexarmError on wrong shapes, non-finite entries, a
    singular E, an unstabilisable pair or a solution that fails its residual and stability checks.
    """
    args = (_mat("A", A), _mat("B", B), _mat("Q", Q), _mat("R", R), _opt("e", e), _opt("s", s), bool(rcond))
    return CareResult(*_native.care(*args))


def dare(A: Any, B: Any, Q: Any, R: Any, e: Any = None, s: Any = None) -> DareResult:
    """Solve AᵀXA − EᵀXE − (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ) + Q = 0 for its stabilising X
    (E = I, S = 0 when omitted: scipy's ``solve_discrete_are(a, b, q, r, e, s)``).

    Structured doubling with Newton (Hewer) refinement; the result carries the residuals, the
    forward-error estimate and ``rcond``. Raises FlexarmError as ``care`` does.
    """
    return DareResult(*_native.dare(_mat("A", A), _mat("B", B), _mat("Q", Q), _mat("R", R), _opt("e", e), _opt("s", s)))


def lyap(A: Any, Q: Any) -> LyapResult:
    """Solve the Lyapunov equation AᵀP + PA + Q = 0."""
    return LyapResult(**_native.lyap(_mat("A", A), _mat("Q", Q)))


def kleinman(A: Any, B: Any, Q: Any, R: Any, K0: Any, tolerance: float = 1e-10, max_iterations: int = 50) -> KleinmanResult:
    """Kleinman's iteration (19)-(20): (A − BK_k)ᵀP_k + P_k(A − BK_k) + Q + K_kᵀRK_k = 0, K_{k+1} = R⁻¹BᵀP_k."""
    _count("max_iterations", max_iterations)
    d = _native.kleinman(_mat("A", A), _mat("B", B), _mat("Q", Q), _mat("R", R), _mat("K0", K0), float(tolerance), max_iterations)
    return KleinmanResult(**d)


def radp(
    times: Any,
    states: Any,
    inputs: Any,
    boundaries: Any,
    Q: Any,
    R: Any,
    K0: Any,
    tolerance: float = 1e-10,
    max_iterations: int = 50,
    rank_tolerance: float = 1e-10,
) -> RadpResult:
    """Learn the LQR gain from data by off-policy RADP (Jiang & Jiang 2012; eqs. (21)-(29)).

    times (l,), states (l, n) and inputs (l, m) are samples, the input held from each sample to
    the next; boundaries are the sample indices of the interval ends (increasing). The integrals
    are formed by the trapezoidal rule; A and B are never used.
    """
    _count("max_iterations", max_iterations)
    raw = np.asarray(boundaries).ravel()
    if raw.size and not (np.issubdtype(raw.dtype, np.integer) and (raw >= 0).all()):
        raise FlexarmError(f"boundaries: expected non-negative integer sample indices, found {raw[:5]!r}")
    b = [int(i) for i in raw]
    d = _native.radp(
        _vec("times", times), _mat("states", states), _mat("inputs", inputs), b,
        _mat("Q", Q), _mat("R", R), _mat("K0", K0), tolerance, max_iterations, rank_tolerance,
    )
    return RadpResult(**d)


def _json_default(v: Any) -> Any:
    """numpy scalars and arrays in a scenario dict."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"{type(v).__name__} is not a scenario value")


def _non_finite_key(v: Any, path: str = "") -> Optional[Tuple[str, float]]:
    """The dotted key path (array entries as [i]) and value of the first NaN or infinity in a
    scenario dict, if any."""
    if isinstance(v, Mapping):
        for k, x in v.items():
            found = _non_finite_key(x, f"{path}.{k}" if path else str(k))
            if found:
                return found
    elif isinstance(v, (list, tuple, np.ndarray)):
        for i, x in enumerate(v):
            found = _non_finite_key(x, f"{path}[{i}]")
            if found:
                return found
    elif isinstance(v, (float, np.floating)) and not np.isfinite(v):
        return path, float(v)
    return None


def _scenario_args(scenario: Scenario) -> Tuple[str, str, bool]:
    """(text, file name for messages, is_json): a dict, a path (os.PathLike, or a one-line string
    ending in .toml), or TOML text."""
    if isinstance(scenario, Mapping):
        bad = _non_finite_key(scenario)
        if bad:
            raise FlexarmError(f"scenario dict: {bad[0]}: found {bad[1]}, expected a finite number")
        try:
            return json.dumps(dict(scenario), default=_json_default, allow_nan=False), "<dict>", True
        except (TypeError, ValueError) as e:
            raise FlexarmError(f"scenario dict: {e} (values must be numbers, strings, booleans, lists and tables; no NaN)") from None
    if isinstance(scenario, os.PathLike):
        p = Path(scenario)
        return _read(p), str(p), False
    if isinstance(scenario, str):
        looks_like_path = "\n" not in scenario and scenario.strip().endswith(".toml")
        if looks_like_path:
            p = Path(scenario)
            if not p.is_file():
                raise FlexarmError(f"{scenario}: no such scenario file (give TOML text, a path or a dict)")
            return _read(p), str(p), False
        return scenario, "<toml>", False
    raise FlexarmError(f"scenario: expected TOML text, a path or a dict, found {type(scenario).__name__}")


def _read(p: Path) -> str:
    try:
        return p.read_text()
    except OSError as e:
        raise FlexarmError(f"{p}: cannot read: {e}") from None


def _arrays(v: Any, key: str = "") -> Any:
    """Lists of numbers (and rectangular lists of them) as numpy arrays, recursively; the
    resolved `scenario` stays plain data (so it can be passed back as a scenario)."""
    if key == "scenario":
        return v
    if isinstance(v, dict):
        return {k: _arrays(x, k) for k, x in v.items()}
    if isinstance(v, list) and v:
        num = lambda x: isinstance(x, (int, float)) and not isinstance(x, bool)
        if all(num(x) for x in v):
            return np.asarray(v, dtype=np.float64)
        if all(isinstance(x, list) and x and all(num(y) for y in x) for x in v) and len({len(x) for x in v}) == 1:
            return np.asarray(v, dtype=np.float64)
        return [_arrays(x) for x in v]
    return v


def check(scenario: Scenario) -> dict:
    """The resolved scenario (every default filled) as a dict, as ``flexarm check`` prints it."""
    return _native.check(*_scenario_args(scenario))


def check_toml(scenario: Scenario) -> str:
    """The resolved scenario as TOML text (``flexarm check``)."""
    return _native.check_toml(*_scenario_args(scenario))


def modes(scenario: Scenario) -> dict:
    """Per link the clamped-mass modes (unit modal mass), and the free-joint frequencies (``flexarm modes``)."""
    return _arrays(_native.modes(*_scenario_args(scenario)))


def learn(scenario: Scenario) -> dict:
    """The learning phase (``flexarm learn``): k_learned, k_lqr, gain_error, data_model_bias (the gain error of the same
    settings on exact, noise-free data of the design arm; one link), warnings, iterations, rank, required_rank, condition,
    iterates."""
    return _arrays(_native.learn(*_scenario_args(scenario)))


def run(scenario: Scenario) -> dict:
    """Learning (if the controller learns) and the control run (``flexarm run``).

    The keys of ``summary.json`` (scenario, metrics, k_learned, k_lqr, gain_error, learning,
    relearn_events, …) and ``trajectory``: the columns of ``trajectory.csv`` as numpy arrays.
    """
    return _arrays(_native.run(*_scenario_args(scenario)))


def sweep(sweep_file: Scenario, jobs: Optional[int] = None, shard: Optional[Tuple[int, int]] = None) -> dict:
    """A ``[grid]`` or ``[monte_carlo]`` sweep (``flexarm sweep``) on all cores (or ``jobs``).

    Returns ``columns`` (the columns of ``sweep.csv``), ``header``, ``csv`` (the file's text) and
    ``summary`` (``sweep_summary.json``). A ``base = "…"`` path is relative to the sweep file
    (to the current folder for TOML text or a dict).
    """
    text, name, is_json = _scenario_args(sweep_file)
    base_dir = str(Path(name).parent) if not name.startswith("<") else "."
    if jobs is not None and not (isinstance(jobs, int) and jobs >= 1):
        raise FlexarmError(f"jobs: found {jobs!r}, expected an integer >= 1")
    if shard is not None and not (len(shard) == 2 and all(isinstance(x, int) and x >= 1 for x in shard)):
        raise FlexarmError(f"shard: found {shard!r}, expected (I, N) with 1 <= I <= N")
    out = _native.sweep(text, name, base_dir, jobs, shard, is_json)
    out["summary"] = _arrays(out["summary"])
    return out
