"""Type stubs of the Rust extension `flexarm._native` (use the wrappers in `flexarm`)."""

from typing import Any, Optional, Tuple

import numpy as np
import numpy.typing as npt

class FlexarmError(ValueError):
    """Bad input, or a result that failed its checks (the typed error's message)."""

def care(
    A: npt.NDArray[np.float64],
    B: npt.NDArray[np.float64],
    Q: npt.NDArray[np.float64],
    R: npt.NDArray[np.float64],
    e: Optional[npt.NDArray[np.float64]] = None,
    s: Optional[npt.NDArray[np.float64]] = None,
    condition: bool = True,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float, float, int, int, int, float, float]:
    """Generalised CARE AᵀXE + EᵀXA − (EᵀXB + S)R⁻¹(BᵀXE + Sᵀ) + Q = 0: the fields of CareResult, in order."""

def dare(
    A: npt.NDArray[np.float64],
    B: npt.NDArray[np.float64],
    Q: npt.NDArray[np.float64],
    R: npt.NDArray[np.float64],
    e: Optional[npt.NDArray[np.float64]] = None,
    s: Optional[npt.NDArray[np.float64]] = None,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float, float, float, int, int]:
    """Generalised DARE AᵀXA − EᵀXE − (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ) + Q = 0: the fields of DareResult, in order."""

def _care_seconds_per_call(
    A: npt.NDArray[np.float64], B: npt.NDArray[np.float64], Q: npt.NDArray[np.float64], R: npt.NDArray[np.float64], repeats: int
) -> float: ...
def lyap(A: npt.NDArray[np.float64], Q: npt.NDArray[np.float64]) -> dict:
    """AᵀP + PA + Q = 0: P, normalised_residual, iterations."""

def kleinman(
    A: npt.NDArray[np.float64],
    B: npt.NDArray[np.float64],
    Q: npt.NDArray[np.float64],
    R: npt.NDArray[np.float64],
    K0: npt.NDArray[np.float64],
    tolerance: float = ...,
    max_iterations: int = ...,
) -> dict:
    """Kleinman's iteration (19)-(20): K, P, gains, values, changes, iterations."""

def radp(
    times: npt.NDArray[np.float64],
    states: npt.NDArray[np.float64],
    inputs: npt.NDArray[np.float64],
    boundaries: list[int],
    Q: npt.NDArray[np.float64],
    R: npt.NDArray[np.float64],
    K0: npt.NDArray[np.float64],
    tolerance: float = ...,
    max_iterations: int = ...,
    rank_tolerance: float = ...,
) -> dict:
    """Off-policy RADP (Jiang & Jiang 2012) on sampled data."""

def check(text: str, file: str = ..., is_json: bool = ...) -> dict[str, Any]: ...
def check_toml(text: str, file: str = ..., is_json: bool = ...) -> str: ...
def modes(text: str, file: str = ..., is_json: bool = ...) -> dict[str, Any]: ...
def learn(text: str, file: str = ..., is_json: bool = ...) -> dict[str, Any]: ...
def run(text: str, file: str = ..., is_json: bool = ...) -> dict[str, Any]: ...
def sweep(
    text: str,
    file: str = ...,
    base_dir: str = ...,
    jobs: Optional[int] = ...,
    shard: Optional[Tuple[int, int]] = ...,
    is_json: bool = ...,
) -> dict[str, Any]: ...
