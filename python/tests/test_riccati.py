"""The Riccati family (DESIGN.md §19) against scipy on seeded problems: the DARE and the
generalised CARE and DARE with a descriptor E and a cross term S, semidefinite Q. flexarm's
residual must be no worse than scipy's on the same problem (up to a factor 10 of round-off
noise), and the two solutions must agree to the accuracy their conditioning allows."""

import numpy as np
import pytest

import flexarm

scipy_linalg = pytest.importorskip("scipy.linalg")
EPS = np.finfo(float).eps


def dare_residual(A, B, Q, R, X, E=None, S=None):
    n, m = B.shape
    E = np.eye(n) if E is None else E
    S = np.zeros((n, m)) if S is None else S
    L = A.T @ X @ B + S
    axa, exe, cross = A.T @ X @ A, E.T @ X @ E, L @ np.linalg.solve(R + B.T @ X @ B, L.T)
    res = axa - exe - cross + Q
    # Against the sizes of the equation's terms (the measure flexarm's own check uses).
    scale = sum(np.linalg.norm(t) for t in (Q, axa, exe, cross))
    return np.linalg.norm(res) / scale


def care_residual(A, B, Q, R, X, E=None, S=None):
    n, m = B.shape
    E = np.eye(n) if E is None else E
    S = np.zeros((n, m)) if S is None else S
    L = E.T @ X @ B + S
    axe, cross = A.T @ X @ E, L @ np.linalg.solve(R, L.T)
    res = axe + axe.T - cross + Q
    return np.linalg.norm(res) / (np.linalg.norm(Q) + 2 * np.linalg.norm(axe) + np.linalg.norm(cross))


def problem(rng, n, m, general):
    # Spectral radius about 1.5: unstable, as plants to be stabilised are, but not the
    # hopeless single-input control of twenty modes at |λ| = 5 (where scipy fails too).
    A = 1.5 * rng.standard_normal((n, n)) / np.sqrt(n)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((max(n - 1, 1), n))
    Q = C.T @ C  # semidefinite (rank n − 1)
    R = np.eye(m) * 2.0
    E = np.eye(n) + 0.2 * rng.standard_normal((n, n)) if general else None
    S = 0.05 * rng.standard_normal((n, m)) if general else None
    return A, B, Q, R, E, S


@pytest.mark.parametrize("general", [False, True])
def test_dare_against_scipy(general):
    rng = np.random.default_rng(2024)
    worst, scipy_failed = 0.0, []
    for n in [2, 3, 5, 10, 20]:
        for m in [1, 2]:
            A, B, Q, R, E, S = problem(rng, n, m, general)
            ours = flexarm.dare(A, B, Q, R, e=E, s=S)
            r_ours = dare_residual(A, B, Q, R, ours.X, E, S)
            assert r_ours <= 1e3 * n * EPS, f"n {n} m {m}: residual {r_ours:e}"
            assert ours.closed_loop_spectral_radius < 1 and 0 < ours.rcond <= 1
            try:
                theirs = scipy_linalg.solve_discrete_are(A, B, Q, R, e=E, s=S)
            except np.linalg.LinAlgError as e:
                # scipy refuses (its QZ deflating subspace), flexarm solved and verified it.
                scipy_failed.append(f"n {n} m {m}: {e}")
                continue
            r_theirs = dare_residual(A, B, Q, R, theirs, E, S)
            # No worse than scipy's residual, up to 10× (both at round-off: ~1e-16 … 1e-14).
            assert r_ours <= 10 * max(r_theirs, 1e-16), f"n {n} m {m}: {r_ours:e} vs scipy {r_theirs:e}"
            # The two stabilising solutions agree to what the conditioning allows.
            diff = np.linalg.norm(ours.X - theirs) / np.linalg.norm(theirs)
            assert diff <= max(1e3, 1.0 / ours.rcond) * 1e-14, f"n {n} m {m}: {diff:e}, rcond {ours.rcond:e}"
            worst = max(worst, r_ours / max(r_theirs, 1e-16))
    print(f"\nDARE (general={general}): worst residual ratio flexarm/scipy {worst:.2f}; scipy refused {len(scipy_failed)}: {scipy_failed}")


@pytest.mark.parametrize("general", [False, True])
def test_generalised_care_against_scipy(general):
    rng = np.random.default_rng(7)
    worst, scipy_failed, refused = 0.0, [], []
    for n in [2, 3, 5, 10, 20]:
        for m in [1, 2]:
            A, B, Q, R, E, S = problem(rng, n, m, general)
            try:
                theirs = scipy_linalg.solve_continuous_are(A, B, Q, R, e=E, s=S)
                r_theirs = care_residual(A, B, Q, R, theirs, E, S)
            except np.linalg.LinAlgError as e:
                theirs, r_theirs = None, float("nan")
                scipy_failed.append(f"n {n} m {m}: {e}")
            try:
                ours = flexarm.care(A, B, Q, R, e=E, s=S)
            except flexarm.FlexarmError as e:
                # Verified or refused: a refusal only where scipy's residual is not at round-off
                # either (the problem is beyond what the working precision resolves).
                assert theirs is None or r_theirs > 1e3 * n * EPS, f"n {n} m {m}: refused ({e}), scipy {r_theirs:e}"
                refused.append(f"n {n} m {m} (scipy residual {r_theirs:.1e})")
                continue
            r_ours = care_residual(A, B, Q, R, ours.X, E, S)
            assert ours.closed_loop_max_real < 0 and 0 < ours.rcond <= 1
            if theirs is None:
                assert r_ours <= 1e3 * n * EPS, f"n {n} m {m}: residual {r_ours:e} (scipy refused)"
                continue
            # No worse than scipy's residual, up to 10× (measured: at most 6× on the two
            # n = 20 problems, whose rcond is 3e-14 and 5e-8; elsewhere below scipy's).
            assert r_ours <= 10 * max(r_theirs, 1e-16), f"n {n} m {m}: {r_ours:e} vs scipy {r_theirs:e}"
            diff = np.linalg.norm(ours.X - theirs) / np.linalg.norm(theirs)
            assert diff <= max(1e3, 1.0 / ours.rcond) * 1e-14, f"n {n} m {m}: {diff:e}, rcond {ours.rcond:e}"
            worst = max(worst, r_ours / max(r_theirs, 1e-16))
    print(f"\nCARE (general={general}): worst residual ratio flexarm/scipy {worst:.2f}; scipy refused {scipy_failed}; flexarm refused {refused}")


def test_riccati_refusals_raise_flexarm_errors():
    with pytest.raises(flexarm.FlexarmError):
        flexarm.dare(np.eye(2) * 2, np.array([[0.0], [0.0]]), np.eye(2), np.eye(1))
    with pytest.raises(flexarm.FlexarmError, match="singular"):
        flexarm.dare(np.eye(1), np.eye(1), np.eye(1), np.eye(1), e=np.zeros((1, 1)))
    with pytest.raises(flexarm.FlexarmError):
        flexarm.care(np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(1), s=np.ones((3, 1)))
