"""The one stepping loop (issue 21): its stop conditions, and the compiled loops giving
the same runs as the Python loop, trial by trial."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from redundancy.control import make_controller, reach
from redundancy.control.loop import (
    ARRIVED,
    AT_LIMIT,
    ERROR,
    FAILED,
    INTEGRATORS,
    MISSED,
    NONFINITE,
    SPEED,
    STALLED,
    STOPPED,
    Stall,
    run_loop,
)
from redundancy.errors import InputError, NumericalError
from redundancy.reaching.protocol import PROTOCOL, benchmark_robot, sample_trials
from redundancy.simulation import METHODS


def _constant(v: np.ndarray):  # type: ignore[no-untyped-def]
    def step(t: float, q: np.ndarray, prev: np.ndarray) -> np.ndarray:
        return v

    return step


def _never(k: int, t: float, q: np.ndarray, qd: np.ndarray | None) -> int | None:
    return None


def test_euler_integrates_and_runs_out_of_time() -> None:
    v = np.array([1.0, -2.0])
    seen: list[tuple[int, float]] = []

    def observe(k: int, t: float, q: np.ndarray, qd: np.ndarray | None) -> int | None:
        seen.append((k, t))
        return None

    end = run_loop(np.zeros(2), _constant(v), observe, dt=0.1, steps=5)
    assert end.outcome == MISSED and end.steps == 5
    np.testing.assert_allclose(end.q, 0.5 * v, rtol=0, atol=1e-15)
    assert [k for k, _ in seen] == [0, 1, 2, 3, 4, 5]
    assert seen[3][1] == pytest.approx(0.3)
    np.testing.assert_array_equal(end.qdot, v)


def test_rk4_is_exact_on_a_linear_rate() -> None:
    """q_dot = -q: RK4's one-step factor is the Taylor series of e^{-dt} to 4th order."""

    def step(t: float, q: np.ndarray, prev: np.ndarray) -> np.ndarray:
        return -q

    dt = 0.1
    end = run_loop(np.ones(1), step, _never, dt=dt, steps=10, integrator="rk4")
    g = 1 - dt + dt**2 / 2 - dt**3 / 6 + dt**4 / 24
    assert end.q[0] == pytest.approx(g**10, rel=1e-14)
    assert abs(end.q[0] - math.exp(-1.0)) < 1e-6


def test_arrival_ends_before_the_step() -> None:
    calls: list[float] = []

    def step(t: float, q: np.ndarray, prev: np.ndarray) -> np.ndarray:
        calls.append(t)
        return np.ones(1)

    def observe(k: int, t: float, q: np.ndarray, qd: np.ndarray | None) -> int | None:
        return ARRIVED if q[0] >= 0.3 - 1e-12 else None

    end = run_loop(np.zeros(1), step, observe, dt=0.1, steps=100)
    assert end.outcome == ARRIVED and end.steps == 3
    assert len(calls) == 3  # no step at the configuration that arrived


def test_step_first_records_qdot_and_stops_on_observe() -> None:
    got: list[np.ndarray | None] = []

    def observe(k: int, t: float, q: np.ndarray, qd: np.ndarray | None) -> int | None:
        got.append(None if qd is None else qd.copy())
        return STOPPED if k == 2 else None

    end = run_loop(np.zeros(1), _constant(np.full(1, 2.0)), observe, dt=0.5, steps=9,
                   step_first=True)  # fmt: skip
    assert end.outcome == STOPPED and end.steps == 2
    assert all(g is not None and g[0] == 2.0 for g in got)
    got.clear()
    end = run_loop(np.zeros(1), _constant(np.full(1, 2.0)), _never_record(got), dt=0.5,
                   steps=2, step_first=True, step_at_end=False)  # fmt: skip
    assert end.outcome == MISSED and got[-1] is None and got[0] is not None


def _never_record(got: list[np.ndarray | None]):  # type: ignore[no-untyped-def]
    def observe(k: int, t: float, q: np.ndarray, qd: np.ndarray | None) -> int | None:
        got.append(qd)
        return None

    return observe


def test_qdot_prev_is_the_last_step() -> None:
    prevs: list[np.ndarray] = []

    def step(t: float, q: np.ndarray, prev: np.ndarray) -> np.ndarray:
        prevs.append(prev.copy())
        return np.array([t])

    run_loop(np.zeros(1), step, _never, dt=1.0, steps=3, qdot_prev=[7.0])
    assert [p[0] for p in prevs] == [7.0, 0.0, 1.0]
    prevs.clear()
    run_loop(np.zeros(1), step, _never, dt=1.0, steps=2, integrator="rk4")
    # the first stage of step k is against q_dot_{k-1}, the later ones against the first:
    # step 0 (t = 0): rest, then its q_dot 0; step 1 (t = 1): 0, then its q_dot 1
    assert [p[0] for p in prevs] == [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0]


def test_failures() -> None:
    end = run_loop(np.zeros(1), _constant(np.array([np.nan])), _never, dt=0.1, steps=3)
    assert (end.outcome, end.steps, end.reason) == (FAILED, 0, NONFINITE)
    end = run_loop(np.zeros(1), _constant(np.array([5.0])), _never, dt=0.1, steps=3,
                   max_speed=4.0)  # fmt: skip
    assert (end.outcome, end.reason) == (FAILED, SPEED)

    def bad(t: float, q: np.ndarray, prev: np.ndarray) -> np.ndarray:
        if t > 0.15:
            raise NumericalError("no step here")
        return np.ones(1)

    end = run_loop(np.zeros(1), bad, _never, dt=0.1, steps=5)
    assert (end.outcome, end.steps, end.reason, end.message) == (FAILED, 2, ERROR, "no step here")
    with pytest.raises(NumericalError):
        run_loop(np.zeros(1), bad, _never, dt=0.1, steps=5, catch=())


def test_limits_clamp_and_fail_on_checked_joints() -> None:
    lo, hi = np.array([-1.0, -1.0]), np.array([0.25, 0.25])
    v = np.array([1.0, 1.0])
    end = run_loop(np.zeros(2), _constant(v), _never, dt=0.1, steps=10, lower=lo, upper=hi)
    assert end.outcome == MISSED
    np.testing.assert_array_equal(end.q, hi)  # clamped, not failed: no joint checked
    end = run_loop(np.zeros(2), _constant(v), _never, dt=0.1, steps=10, lower=lo, upper=hi,
                   checked=np.array([False, True]), stop_at_limit=True)  # fmt: skip
    assert (end.outcome, end.steps, end.reason) == (FAILED, 3, AT_LIMIT)
    np.testing.assert_array_equal(end.q, hi)


def test_bad_arguments_are_refused() -> None:
    assert set(METHODS) == set(INTEGRATORS)  # simulate's methods are the loop's updates
    with pytest.raises(InputError, match="euler, rk4"):
        run_loop(np.zeros(1), _constant(np.ones(1)), _never, dt=0.1, steps=1, integrator="rk2")
    with pytest.raises(InputError, match="dt must be > 0"):
        run_loop(np.zeros(1), _constant(np.ones(1)), _never, dt=0.0, steps=1)
    with pytest.raises(InputError, match="both joint limits"):
        run_loop(np.zeros(1), _constant(np.ones(1)), _never, dt=0.1, steps=1, lower=np.zeros(1))


@pytest.mark.parametrize("law", ["rrmc", "park", "qp-manipulability", "qp-lookahead"])
def test_reach_python_loop_equals_the_compiled_one(law: str) -> None:
    """The compiled servo loop and run_loop step the same law to the same trials."""
    robot = benchmark_robot("panda")
    ctrl = make_controller(law, robot)
    assert ctrl.plan is not None
    starts, _, poses = sample_trials(robot, 24, 0)
    s = PROTOCOL.settings()
    outcomes = set()
    for q0, T in zip(starts, poses, strict=True):
        a = reach(ctrl, q0, T, s)
        b = reach(ctrl, q0, T, s, compiled=False)
        assert (a.outcome, a.steps, a.within_limits) == (b.outcome, b.steps, b.within_limits)
        np.testing.assert_allclose(b.path, a.path, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.w, a.w, rtol=0, atol=1e-12, equal_nan=True)
        outcomes.add(a.outcome)
    assert "arrived" in outcomes


def test_reach_python_loop_equals_the_compiled_one_under_acceleration_limits() -> None:
    robot = benchmark_robot("panda")
    ctrl = make_controller("qp-manipulability", robot)
    starts, _, poses = sample_trials(robot, 6, 1)
    s = replace(PROTOCOL.settings(), acceleration_limits=tuple(robot.acceleration_limits))
    for q0, T in zip(starts, poses, strict=True):
        a = reach(ctrl, q0, T, s)
        b = reach(ctrl, q0, T, s, compiled=False)
        assert a.acceleration_limits and b.acceleration_limits
        assert (a.outcome, a.steps) == (b.outcome, b.steps)
        np.testing.assert_allclose(b.path, a.path, rtol=0, atol=1e-12)
        assert a.qdot_final is not None and b.qdot_final is not None
        np.testing.assert_allclose(b.qdot_final, a.qdot_final, rtol=0, atol=1e-12)


class _Lagging:
    """A plant that moves half of what it is told (and NaN once told to)."""

    def __init__(self) -> None:
        self.q = np.zeros(1)
        self.started: list[float] = []

    def start(self, q0: np.ndarray) -> None:
        self.q = q0.copy()
        self.started.append(float(q0[0]))

    def advance(self, qdot: np.ndarray, dt: float) -> np.ndarray:
        self.q = self.q + 0.5 * dt * qdot if qdot[0] < 10 else np.full(1, np.nan)
        return self.q


def test_a_plant_is_the_state_update() -> None:
    plant = _Lagging()
    qs: list[float] = []

    def observe(k: int, t: float, q: np.ndarray, qd: np.ndarray | None) -> int | None:
        qs.append(float(q[0]))
        return None

    end = run_loop(np.full(1, 1.0), _constant(np.ones(1)), observe, dt=0.1, steps=4,
                   integrator=plant)  # fmt: skip
    assert plant.started == [1.0] and end.outcome == MISSED
    np.testing.assert_allclose(qs, [1.0, 1.05, 1.1, 1.15, 1.2], rtol=0, atol=1e-15)
    end = run_loop(np.zeros(1), _constant(np.full(1, 20.0)), _never, dt=0.1, steps=4,
                   integrator=_Lagging())  # fmt: skip
    assert (end.outcome, end.steps, end.reason) == (FAILED, 0, ERROR)
    assert "not finite" in end.message


def test_a_run_stalls_when_its_error_stops_falling() -> None:
    """The error halves to 1 then stays: no fall of more than 0.01 for 5 steps stalls."""
    stall = Stall(5, 0.01)

    def step(t: float, q: np.ndarray, prev: np.ndarray) -> np.ndarray:
        return -(q - 1.0) * 5.0  # dt 0.1: q - 1 halves each step

    def observe(k: int, t: float, q: np.ndarray, qd: np.ndarray | None) -> int | None:
        return STALLED if stall.see(k, float(q[0]), q) else None

    end = run_loop(np.full(1, 2.0), step, observe, dt=0.1, steps=100)
    # errors 1 + 2^-k, each falling 2^-k from the last: the last fall above 0.01 is at
    # k = 6 (2^-6 = 0.0156; 2^-7 = 0.0078), so the run stalls 5 steps later
    assert end.outcome == STALLED and end.steps == 6 + 5
    assert stall.best_step == 6 and stall.best == pytest.approx(1 + 2.0**-11, abs=1e-15)
    assert stall.best_q is not None and stall.best_q[0] == stall.best
    stall.reset()
    assert stall.best == math.inf and not stall.see(0, 3.0)
    with pytest.raises(InputError, match="stall steps"):
        Stall(0, 0.1)
    with pytest.raises(InputError, match="stall gain"):
        Stall(3, -1.0)
