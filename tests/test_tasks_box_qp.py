"""The compiled IK step's box QP (:func:`redundancy.tasks.kernels.box_qp_pdas`).

Its first solve (every variable free) runs a faster factor-and-solve that only picks the
first active sets; the x it returns is always the one solved on the final sets. On random
strictly convex box QPs (n from 1 to 15, TIAGo dual's size) the solution satisfies the
KKT conditions, equals the unconstrained minimiser where no bound is active and daqp's
through qpsolvers where some are.
"""

from __future__ import annotations

import numpy as np
import pytest

from redundancy.tasks import kernels as K

BIG = 1e30


def _problem(seed: int, n: int, width: float) -> tuple[np.ndarray, ...]:
    """H (n, n) symmetric positive definite (a tasks' H: J^T W J + posture), f, lo, hi."""
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(min(n, 12), n))
    H = J.T @ J + 1e-3 * np.eye(n)
    H = 0.5 * (H + H.T)
    f = rng.normal(scale=2.0, size=n)
    hi = rng.uniform(0.1, 1.0, n) * width
    lo = -rng.uniform(0.1, 1.0, n) * width
    return H, f, lo, hi


def _kkt_residual(H: np.ndarray, f: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  x: np.ndarray) -> float:  # fmt: skip
    """max violation of: lo <= x <= hi, and mu = Hx + f is 0 where x is free, >= 0 at
    lo, <= 0 at hi (the KKT conditions of min 1/2 x'Hx + f'x on the box)."""
    mu = H @ x + f
    scale = max(1.0, float(np.abs(f).max()))
    worst = max(float(np.max(lo - x)), float(np.max(x - hi)), 0.0)
    at_lo = np.isclose(x, lo, rtol=0, atol=1e-12)
    at_hi = np.isclose(x, hi, rtol=0, atol=1e-12)
    free = ~(at_lo | at_hi)
    if free.any():
        worst = max(worst, float(np.abs(mu[free]).max()) / scale)
    if at_lo.any():
        worst = max(worst, float(np.max(-mu[at_lo])) / scale)
    if at_hi.any():
        worst = max(worst, float(np.max(mu[at_hi])) / scale)
    return worst


@pytest.mark.parametrize("n", [1, 2, 3, 7, 15])
def test_box_qp_meets_the_kkt_conditions_and_daqp(n: int) -> None:
    import qpsolvers

    several = 0
    for seed in range(60):
        H, f, lo, hi = _problem(seed, n, width=float(np.random.default_rng(seed).uniform(0.05, 3)))
        x = np.empty(n)
        solves = K.box_qp_pdas(H, f, lo, hi, x)
        assert solves != 0
        several += int(abs(solves) >= 2)
        assert _kkt_residual(H, f, lo, hi, x) < 1e-9
        sol = qpsolvers.solve_qp(H, f, lb=lo, ub=hi, solver="daqp")
        assert sol is not None
        y = np.asarray(sol, dtype=float)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-8 * max(1.0, float(np.abs(y).max())))
    assert several >= 20, several  # the first sets were not the last: the path was taken


@pytest.mark.parametrize("n", [1, 4, 15])
def test_box_qp_with_no_bound_active_is_the_unconstrained_minimiser(n: int) -> None:
    for seed in range(30):
        H, f, _, _ = _problem(seed, n, width=1.0)
        x = np.empty(n)
        assert K.box_qp_pdas(H, f, np.full(n, -BIG), np.full(n, BIG), x) == 1
        y = np.linalg.solve(H, -f)
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12 * max(1.0, float(np.abs(y).max())))


def test_box_qp_gives_the_same_bits_whichever_first_sets() -> None:
    """Moving a bound that is inactive at the solution, far enough that the first
    (unconstrained) solve no longer crosses it, changes the path but not the answer: the
    x returned is solved on the final sets, to the last bit (where the active-set method
    ends by itself, not by its fallback)."""
    n = 15
    checked = 0
    for seed in range(100):
        H, f, lo, hi = _problem(seed, n, width=0.5)
        H += 5.0 * np.eye(n)  # well conditioned: the active-set method ends by itself
        x = np.empty(n)
        if K.box_qp_pdas(H, f, lo, hi, x) < 0:
            continue  # ended by the fallback (from its last point: path-dependent)
        free_u = np.linalg.solve(H, -f)
        inactive = (x > lo + 1e-9) & (x < hi - 1e-9)
        crossed = inactive & ((free_u < lo) | (free_u > hi))  # first sets hold it, last not
        if not crossed.any():
            continue
        lo2, hi2 = lo.copy(), hi.copy()
        lo2[crossed] = np.minimum(lo[crossed], free_u[crossed] - 1.0)
        hi2[crossed] = np.maximum(hi[crossed], free_u[crossed] + 1.0)
        x2 = np.empty(n)
        if K.box_qp_pdas(H, f, lo2, hi2, x2) < 0:
            continue
        assert np.array_equal(x, x2), np.abs(x - x2).max()
        checked += 1
    assert checked >= 5, checked


@pytest.mark.parametrize("n", [3, 7, 15])
def test_box_qp_from_any_start_ends_on_the_same_bits(n: int) -> None:
    """The start sets (a servo's previous step's) change the path, not the answer: from
    random starts and from the final sets themselves, x is the cold start's to the last
    bit wherever both end by themselves; the final sets are handed back, and from them
    one solve ends it."""
    rng = np.random.default_rng(n)
    checked = 0
    for seed in range(40):
        H, f, lo, hi = _problem(seed, n, width=float(rng.uniform(0.05, 1.0)))
        H += 5.0 * np.eye(n)  # well conditioned: the active-set method ends by itself
        x = np.empty(n)
        if K.box_qp_pdas(H, f, lo, hi, x) < 0:
            continue  # ended by the fallback (from its last point: path-dependent)
        final = np.where(np.isclose(x, lo, rtol=0, atol=0), -1,
                         np.where(np.isclose(x, hi, rtol=0, atol=0), 1, 0))  # fmt: skip
        starts = [rng.integers(-1, 2, size=n) for _ in range(3)] + [final.copy()]
        for start in starts:
            warm = np.ascontiguousarray(start, dtype=np.int64)
            y = np.empty(n)
            solves = K.box_qp_pdas_work(H, f, lo, hi, y, np.empty((4, n), dtype=np.int64),
                                        np.empty((n, n)), np.empty(n), np.empty(n), warm)  # fmt: skip
            if solves < 0:
                assert not warm.any()  # the fallback: the next start is cold
                continue
            assert np.array_equal(x, y), np.abs(x - y).max()
            np.testing.assert_array_equal(warm, final)
            if start is starts[-1]:
                assert solves == 1
            checked += 1
    assert checked >= 20, checked


def test_box_qp_start_at_an_infinite_bound_is_free() -> None:
    H, f, _, _ = _problem(3, 5, width=1.0)
    lo, hi = np.full(5, -BIG), np.full(5, BIG)
    x = np.empty(5)
    warm = np.array([1, -1, 1, -1, 1], dtype=np.int64)  # every bound infinite
    assert K.box_qp_pdas_work(H, f, lo, hi, x, np.empty((4, 5), dtype=np.int64),
                              np.empty((5, 5)), np.empty(5), np.empty(5), warm) == 1  # fmt: skip
    np.testing.assert_allclose(x, np.linalg.solve(H, -f), rtol=1e-9, atol=1e-12)
    assert not warm.any()
