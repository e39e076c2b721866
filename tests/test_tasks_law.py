"""tasks-manipulability: the law composed of the tasks package (control/tasks_law.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from redundancy.control.qp import QPParameters
from redundancy.control.reach import reach
from redundancy.control.registry import LAWS, make_controller
from redundancy.control.tasks_law import TasksManipulability, TasksParameters
from redundancy.errors import InputError, ModelError, ShapeError
from redundancy.kinematics import jacobian
from redundancy.models import get_model
from redundancy.reaching.protocol import (
    DEFAULT_LAWS,
    PROTOCOL,
    benchmark_robot,
    names_or_default,
    sample_trials,
)
from redundancy.tasks import JointPositionLimit, KinematicState

NAME = "tasks-manipulability"


@pytest.fixture(scope="module", params=["panda", "ur5", "iiwa14"])
def robot(request: pytest.FixtureRequest):  # type: ignore[no-untyped-def]
    return benchmark_robot(request.param)


def test_registered_but_not_in_the_default_table() -> None:
    assert NAME in LAWS
    assert NAME not in DEFAULT_LAWS
    assert NAME not in names_or_default(None)


def test_compiled_path_is_used(robot) -> None:  # type: ignore[no-untyped-def]
    law = make_controller(NAME, robot)
    assert isinstance(law, TasksManipulability)
    assert law.solver.compiled and law.solver.reason is None


def test_frame_task_alone_follows_nu(robot) -> None:  # type: ignore[no-untyped-def]
    """Without the manipulability task and inside the limits, J q_dot = nu (damping 1e-9)."""
    law = TasksManipulability(robot, TasksParameters(gradient_gain=0.0, damping=1e-9))
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    q = np.ascontiguousarray(lo + 0.45 * (hi - lo))
    nu = np.array([0.02, -0.01, 0.015, 0.03, -0.02, 0.01])
    qd = law.step(q, np.eye(4), nu)
    J = jacobian(robot, q)
    np.testing.assert_allclose(J @ qd, nu, rtol=0, atol=2e-4 * np.linalg.norm(nu))


def test_compiled_step_equals_the_library_step(robot) -> None:  # type: ignore[no-untyped-def]
    law = make_controller(NAME, robot)
    starts, _, _ = sample_trials(robot, 3, 7)
    nu = np.array([0.1, 0.05, -0.08, 0.2, -0.1, 0.05])
    for q in starts:
        qd = np.array(law.step(np.ascontiguousarray(q), np.eye(4), nu))
        # the same target through the task object, then qpsolvers' daqp
        law.frame_task.set_target(np.array(law.frame_task.target))
        ref = law.solver.solve_state(KinematicState(robot, q, law.solver.frames))
        np.testing.assert_allclose(qd, ref, atol=1e-6 * max(1.0, np.abs(ref).max()))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.1, 20.0))
def test_step_respects_velocity_limits_and_dampers(seed: int, scale: float) -> None:
    robot = benchmark_robot("iiwa14")
    law = make_controller(NAME, robot)
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    q = rng.uniform(lo + 0.02, hi - 0.02)
    nu = scale * rng.normal(size=6)
    qd = np.array(law.step(q, np.eye(4), nu))
    vmax = np.asarray(robot.velocity_limits)
    assert np.all(np.isfinite(qd))
    assert np.all(np.abs(qd) <= vmax + 1e-9)
    dlo, dhi = JointPositionLimit(robot, influence=0.3).damper_bounds(q)
    assert np.all(qd >= dlo - 1e-9) and np.all(qd <= dhi + 1e-9)


def test_reaches_protocol_trials_within_limits() -> None:
    robot = benchmark_robot("ur5")
    law = make_controller(NAME, robot)
    starts, _, poses = sample_trials(robot, 8, 3)
    results = [reach(law, starts[i], poses[i], PROTOCOL.settings()) for i in range(8)]
    assert sum(r.arrived for r in results) >= 6
    assert all(r.outcome != "failed" and r.within_limits for r in results)
    arrived = [r for r in results if r.arrived]
    assert all(r.position_error + r.rotation_error < 0.5 for r in arrived)


@pytest.mark.parametrize(
    "options",
    [{"feedback": 1.0}, {"qp": QPParameters()}, {"k1": 2.0}, {"obstacles": [object()]}],
)
def test_options_it_does_not_read_are_refused(options: dict[str, object]) -> None:
    robot = benchmark_robot("panda")
    with pytest.raises(InputError):
        make_controller(NAME, robot, **options)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "bad",
    [
        {"damping": 0.0},
        {"task_weight": -1.0},
        {"gradient_gain": float("nan")},
        {"influence": 0.1, "stop": 0.2},
        {"log": "yes"},
        {"dt": 0.0},
        {"damper_gain": True},
    ],
)
def test_bad_parameters_are_refused(bad: dict[str, object]) -> None:
    with pytest.raises(InputError):
        TasksParameters(**bad)  # type: ignore[arg-type]


def test_bad_step_input_is_a_shape_error() -> None:
    robot = benchmark_robot("panda")
    law = make_controller(NAME, robot)
    with pytest.raises(ShapeError):
        law.step(np.zeros(6), np.eye(4), np.zeros(6))
    with pytest.raises(ShapeError):
        law.step(np.zeros(7), np.eye(4), [0.0] * 6)  # type: ignore[arg-type]


_SCRIPT = """
import json, numpy as np
from redundancy.control.registry import make_controller
from redundancy.reaching.protocol import benchmark_robot
r = benchmark_robot("panda")
law = make_controller("tasks-manipulability", r)
q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
print(json.dumps(law.step(q, np.eye(4), np.array([0.1, 0, 0.05, 0, 0.1, 0])).tolist()))
"""


def test_same_step_with_numba_disabled() -> None:
    out = []
    for flag in ("0", "1"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": flag}
        res = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True,
                             text=True, timeout=600, check=True)  # fmt: skip
        out.append(np.array(json.loads(res.stdout.strip().splitlines()[-1])))
    np.testing.assert_allclose(out[0], out[1], rtol=1e-9, atol=1e-12)


def test_a_robot_without_velocity_limits_is_refused() -> None:
    """The criterion's pull runs the self-motion at the velocity bounds, so the law needs
    the robot's own: a planar arm of the paper (none published) is refused by name."""
    with pytest.raises(ModelError, match="has none on"):
        make_controller(NAME, get_model("yoshikawa-fig3"))


def test_the_acceleration_bound_holds_on_the_law() -> None:
    """Like every law, tasks-manipulability honours limit_acceleration: from rest each
    step's change of q_dot stays within a_max dt, and the bound off changes nothing."""
    panda = get_model("panda")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    free = make_controller(NAME, panda)
    law = make_controller(NAME, panda)
    law.limit_acceleration(panda.acceleration_limits, 0.01)
    nu = np.array([0.3, -0.2, 0.1, 0.0, 0.2, 0.0])
    prev = np.zeros(7)
    for _ in range(20):
        qd = law.step(q, np.eye(4), nu).copy()
        assert np.all(np.abs(qd - prev) <= panda.acceleration_limits * 0.01 * (1 + 1e-12))
        prev = qd
        q = q + 0.01 * qd
    assert np.max(np.abs(free.step(q, np.eye(4), nu))) > np.max(np.abs(qd))  # it was binding
    law.limit_acceleration(None)
    np.testing.assert_array_equal(law.step(q, np.eye(4), nu), free.step(q, np.eye(4), nu))
