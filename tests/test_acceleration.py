"""Acceleration limits on every law: |q_dot - q_dot_prev| <= a_max dt (issue 21)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from redundancy.cli.main import main
from redundancy.control import ReachSettings, make_controller, reach
from redundancy.control import qp_kernels as QK
from redundancy.control.priority import PriorityStack, TaskLevel
from redundancy.control.qp import QPLaw
from redundancy.control.task_priority import JointSubset
from redundancy.errors import InputError
from redundancy.kinematics import forward_kinematics
from redundancy.models import get_model
from redundancy.models.catalog import PANDA_ACCELERATION_LIMITS
from redundancy.simulation import simulate, task_line
from redundancy.tasks import acceleration_limits

Q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
LIBFRANKA = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
LAWS = ["pseudoinverse", "manipulability", "park", "qp-manipulability", "mmc", "qp-lookahead"]


@pytest.fixture(scope="module")
def panda():  # type: ignore[no-untyped-def]
    return get_model("panda")


def test_the_catalog_panda_carries_libfrankas_limits_and_tasks_read_them(panda) -> None:  # type: ignore[no-untyped-def]
    np.testing.assert_array_equal(panda.acceleration_limits, LIBFRANKA)
    assert panda.has_acceleration_limits
    assert "libfranka" in panda.source
    np.testing.assert_array_equal(acceleration_limits(panda), PANDA_ACCELERATION_LIMITS)
    # a robot given its own limits: the tasks module reads those
    own = panda.with_acceleration_limits([1.0, 2, 3, 4, 5, 6, 7])
    np.testing.assert_array_equal(acceleration_limits(own), [1, 2, 3, 4, 5, 6, 7])
    assert not get_model("yoshikawa-fig3").has_acceleration_limits
    three = get_model("yoshikawa-fig3").with_acceleration_limits(4.0)
    np.testing.assert_array_equal(three.acceleration_limits, [4.0, 4.0, 4.0])
    for bad in ([1.0, 2.0], -1.0, "x", [np.nan] * 7):
        with pytest.raises(InputError):
            panda.with_acceleration_limits(bad)


def _path(law, robot, steps: int, dt: float):  # type: ignore[no-untyped-def]
    """q_dot of a servo towards a goal 0.2 m away, each step's q integrated by Euler."""
    T0 = forward_kinematics(robot, Q0)[-1]
    goal = T0.copy()
    goal[:3, 3] += [0.1, 0.15, -0.05]
    q = Q0.copy()
    out = []
    for _ in range(steps):
        T = forward_kinematics(robot, q)[-1]
        nu = np.zeros(6)
        nu[:3] = 2.0 * (goal[:3, 3] - T[:3, 3])
        qd = law.step(q, goal, nu).copy()
        out.append(qd)
        q = q + dt * qd
    return np.array(out)


@pytest.mark.parametrize("name", LAWS)
def test_every_law_honours_the_bound_from_rest(panda, name: str) -> None:  # type: ignore[no-untyped-def]
    dt = 0.01
    a = panda.acceleration_limits
    free = make_controller(name, panda, q_ref=Q0)
    law = make_controller(name, panda, q_ref=Q0)
    law.limit_acceleration(a, dt)
    assert law.acceleration_limited
    unbounded = _path(free, panda, 1, dt)[0]
    qd = _path(law, panda, 40, dt)
    change = np.abs(np.diff(np.vstack([np.zeros(7), qd]), axis=0))
    assert np.all(change <= a * dt + 1e-9)
    # the first step of a reactive law from rest: the free step needs more than the bound
    # allows, so some joint sits at its bound
    assert np.max(np.abs(unbounded) / (a * dt)) > 1.0
    assert np.isclose(np.max(np.abs(qd[0]) / (a * dt)), 1.0)
    np.testing.assert_array_equal(law.qdot_prev, qd[-1])


@pytest.mark.parametrize("name", ["pseudoinverse", "manipulability", "park"])
def test_a_closed_form_law_scales_the_change_uniformly(panda, name: str) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(3)
    prev = rng.uniform(-0.3, 0.3, 7)
    free = make_controller(name, panda)
    law = make_controller(name, panda)
    law.limit_acceleration(panda.acceleration_limits, 0.01, qdot_prev=prev)
    T = forward_kinematics(panda, Q0)[-1]
    v = np.array([0.3, -0.2, 0.1, 0.0, 0.2, 0.0])
    d_free = free.step(Q0, T, v).copy() - prev
    d = law.step(Q0, T, v).copy() - prev
    s = np.min(panda.acceleration_limits * 0.01 / np.abs(d_free))
    assert s < 1.0
    np.testing.assert_allclose(d, s * d_free, rtol=1e-12, atol=1e-15)


def test_the_bound_off_gives_the_same_numbers(panda) -> None:  # type: ignore[no-untyped-def]
    for name in LAWS:
        a = make_controller(name, panda)
        b = make_controller(name, panda)
        b.limit_acceleration(panda.acceleration_limits, 0.01)
        _path(b, panda, 3, 0.01)
        b.limit_acceleration(None)
        assert not b.acceleration_limited and b.acceleration_limits is None
        np.testing.assert_array_equal(_path(a, panda, 5, 0.01), _path(b, panda, 5, 0.01))


def test_the_compiled_qp_and_the_library_qp_agree_under_the_bound(panda) -> None:  # type: ignore[no-untyped-def]
    fast = QPLaw(panda)
    lib = QPLaw(panda, compiled=False)
    assert fast.plan is not None and lib.plan is None
    for law in (fast, lib):
        law.limit_acceleration(panda.acceleration_limits, 0.01)
    np.testing.assert_allclose(_path(fast, panda, 30, 0.01), _path(lib, panda, 30, 0.01),
                               atol=1e-7)  # fmt: skip


def test_a_priority_stack_is_bounded_too(panda) -> None:  # type: ignore[no-untyped-def]
    law = PriorityStack(panda, [TaskLevel(JointSubset((6,)))])
    law.limit_acceleration(panda.acceleration_limits, 0.01)
    qd = _path(law, panda, 10, 0.01)
    change = np.abs(np.diff(np.vstack([np.zeros(7), qd]), axis=0))
    assert np.all(change <= panda.acceleration_limits * 0.01 + 1e-9)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-3, 3), min_size=4, max_size=4),
    st.lists(st.floats(0, 2), min_size=2, max_size=2),
    st.floats(0.01, 1),
)
def test_the_acceleration_box(lo_hi: list[float], width: list[float], dv: float) -> None:
    prev = np.array([lo_hi[0], lo_hi[1]])
    lo = np.array([lo_hi[2], lo_hi[3]])
    hi = lo + np.array(width)
    d = np.full(2, dv)
    lo2, hi2 = lo.copy(), hi.copy()
    QK.acceleration_box(lo2, hi2, prev, d)
    assert np.all(lo2 <= hi2)
    # the result always lies in the acceleration box: that bound wins
    assert np.all(lo2 >= prev - d - 1e-15) and np.all(hi2 <= prev + d + 1e-15)
    for i in range(2):
        if max(lo[i], prev[i] - dv) <= min(hi[i], prev[i] + dv):  # they meet: the intersection
            assert (lo2[i], hi2[i]) == (max(lo[i], prev[i] - dv), min(hi[i], prev[i] + dv))
        else:  # they do not: pinned to the end of the acceleration box nearest the rate box
            end = prev[i] - dv if hi[i] < prev[i] - dv else prev[i] + dv
            assert lo2[i] == hi2[i] == end


@pytest.mark.parametrize("name", ["qp-manipulability", "qp-lookahead", "park"])
def test_reach_bounds_every_step_with_the_settings_limits(panda, name: str) -> None:  # type: ignore[no-untyped-def]
    law = make_controller(name, panda)
    T = forward_kinematics(panda, Q0)[-1].copy()
    T[:3, 3] += [0.1, 0.1, 0.1]
    s = ReachSettings(dt=0.01, max_steps=300, acceleration_limits=tuple(LIBFRANKA))
    res = reach(law, Q0, T, s)
    assert res.acceleration_limits and res.as_dict()["acceleration_limits"] is True
    qd = np.diff(res.path, axis=0) / s.dt  # no step reached a limit: q_dot is the path's rate
    change = np.abs(np.diff(np.vstack([np.zeros(7), qd]), axis=0))
    assert np.all(change <= np.array(LIBFRANKA) * s.dt + 1e-6)
    free = reach(law, Q0, T, ReachSettings(dt=0.01, max_steps=300))
    assert not free.acceleration_limits and not law.acceleration_limited
    qf = np.diff(free.path, axis=0) / s.dt
    assert np.max(np.abs(qf[0]) / (np.array(LIBFRANKA) * s.dt)) > 1.0  # it did need the bound


def test_simulate_bounds_the_recorded_rates_under_rk4(panda) -> None:  # type: ignore[no-untyped-def]
    law = make_controller("manipulability", panda)
    line = task_line(panda.task, [0.0, 0.1, 0.0, 0.0, 0.0, 0.0], 1.0)
    res = simulate(law, line, Q0, dt=0.01, acceleration_limits=panda.acceleration_limits)
    assert res.meta["acceleration_limits"] is True
    change = np.abs(np.diff(np.vstack([np.zeros(7), res.qdot]), axis=0))
    assert np.all(change <= panda.acceleration_limits * 0.01 + 1e-9)
    assert "acceleration_limits" not in simulate(law, line, Q0, dt=0.01).meta


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_acceptance_simulate_panda_from_rest(capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 21: the README's qp-manipulability line on the Panda, acceleration limits on by
    default: from rest, every step's |dq_dot| / dt within the limits, the tool on the line
    to 1 mm after 0.5 s."""
    code, out, _ = _cli(capsys, "simulate", "panda", "--q0", "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4",
                        "--controller", "qp-manipulability", "--velocity", "0,0.05,0,0,0,0",
                        "--duration", "4", "--json")  # fmt: skip
    assert code == 0
    d = json.loads(out)
    assert d["acceleration_limits"] is True
    s = d["series"]
    t, qd, err = np.array(s["t"]), np.array(s["qdot"]), np.array(s["tracking_error"])
    dt = 0.01
    np.testing.assert_allclose(np.diff(t), dt, atol=1e-12)  # the series holds every step
    change = np.abs(np.diff(np.vstack([np.zeros(7), qd]), axis=0)) / dt
    assert np.all(change <= np.array(LIBFRANKA) + 1e-9)
    assert np.max(change / LIBFRANKA) > 0.99  # the bound was active
    assert float(np.max(err[t >= 0.5])) < 1e-3


def test_cli_flags(capsys: pytest.CaptureFixture[str]) -> None:
    base = ("simulate", "panda", "--q0", "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4", "--controller",
            "pseudoinverse", "--velocity", "0,0.05,0,0,0,0", "--duration", "0.2", "--json")  # fmt: skip
    code, out, _ = _cli(capsys, *base, "--no-acceleration-limits")
    assert code == 0 and json.loads(out)["acceleration_limits"] is False
    code, _, err = _cli(capsys, "simulate", "yoshikawa-fig3", "--q0", "1,1,1", "--velocity",
                        "0,-0.1", "--duration", "0.1", "--acceleration-limits")  # fmt: skip
    assert code == 2 and err.startswith("redundancy: error:") and "acceleration" in err
    code, out, _ = _cli(capsys, "reach", "panda", "--q0", "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4",
                        "--goal", "0.4,0.2,0.5", "--json")  # fmt: skip
    assert code == 0 and json.loads(out)["acceleration_limits"] is True
    code, out, _ = _cli(capsys, "reach", "panda", "--q0", "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4",
                        "--goal", "0.4,0.2,0.5", "--json", "--no-acceleration-limits")  # fmt: skip
    assert code == 0 and json.loads(out)["acceleration_limits"] is False


def test_the_reaching_protocol_runs_without_the_bound_unless_asked() -> None:
    from redundancy.reaching import Protocol, reaching_benchmark

    off = reaching_benchmark("panda", 4, 0, ["park"])
    on = reaching_benchmark("panda", 4, 0, ["park"], Protocol(acceleration_limits=True))
    assert off.as_json()["acceleration_limits"] is False
    assert on.as_json()["acceleration_limits"] is True
    # the protocol's dt = 0.05 s: park's first step from rest is bounded, so the runs differ
    assert not np.array_equal(off.records["park"].w, on.records["park"].w, equal_nan=True)
    with pytest.raises(InputError, match="peers"):
        reaching_benchmark("panda", 2, 0, ["park"], Protocol(acceleration_limits=True),
                           peers=["mink"])  # fmt: skip
    with pytest.raises(InputError):
        Protocol(acceleration_limits=True).settings(get_model("yoshikawa-fig3"))
