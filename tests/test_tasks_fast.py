"""The compiled IK step (issue 21): IKSolver's fast path against the QP library.

On hypothesis-random problems (catalog arms and TIAGo dual's two arms, random q,
targets, masks, weights, relative frame tasks, limits active and inactive) the compiled
step's solution and objective equal daqp's and quadprog's through qpsolvers to 1e-8.
A term with no compiled form (a user's own) falls back to the library; targets set after the solver is
built are seen by its next step; bad input is refused.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import redundancy as rd
from redundancy.errors import InputError, NumericalError, ShapeError
from redundancy.models.urdf import load_urdf
from redundancy.tasks import (
    AccelerationLimit,
    DampingTask,
    FrameTask,
    IKSolver,
    JointPositionLimit,
    JointTask,
    KinematicState,
    Limit,
    ManipulabilityTask,
    PostureTask,
    Task,
    VelocityLimit,
    build_qp,
)
from redundancy.transforms import translation
from robot_data import erd_urdf

TIAGO = "tiago_description/robots/tiago_dual.urdf"
HANDS = ("arm_left_tool_link", "arm_right_tool_link")
MASKS = ("pose", "position", "x,y,rz", "rx,ry,rz", "z", "x,z,ry,rz")
BACKENDS = ("daqp", "quadprog")

_ROBOTS: dict[str, rd.Robot] = {}


def _robot(name: str) -> rd.Robot:
    if name not in _ROBOTS:
        _ROBOTS[name] = (
            load_urdf(erd_urdf(TIAGO), tips=list(HANDS), collision=False)
            if name == "tiago_dual"
            else rd.get_model(name)
        )
    return _ROBOTS[name]


def _rot(rng: np.random.Generator, angle: float) -> np.ndarray:
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _problem(
    name: str, seed: int
) -> tuple[rd.Robot, np.ndarray, np.ndarray, list[Task], list[Limit], float]:
    """A random step: tasks, limits, q, qdot_prev and dt (the limits active or not)."""
    robot = _robot(name)
    rng = np.random.default_rng(seed)
    n = robot.n
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    q = lo + (0.02 + 0.96 * rng.random(n)) * (hi - lo)  # near the limits at times
    dt = float(rng.choice([0.001, 0.01, 0.05]))
    frames = list(HANDS) if name == "tiago_dual" else [robot.frame_names[-1]]
    tasks: list[Task] = []
    for k, f in enumerate(frames):
        mask = str(rng.choice(MASKS))
        k_rows = len(rd.task.Task.parse(mask).rows)
        weight = (
            float(rng.uniform(0.1, 10.0)) if rng.random() < 0.5 else rng.uniform(0.1, 10, k_rows)
        )
        relative = k == 1 and rng.random() < 0.5
        T = rd.frame_pose(robot, q, f)
        if relative:
            T = np.linalg.inv(rd.frame_pose(robot, q, frames[0])) @ T
        goal = np.eye(4)
        goal[:3, :3] = _rot(rng, float(rng.uniform(0, 0.8))) @ T[:3, :3]
        goal[:3, 3] = T[:3, 3] + rng.uniform(-0.15, 0.15, 3)
        tasks.append(FrameTask(f, goal, mask=mask, gain=float(rng.uniform(0.05, 1.0)),
                               weight=weight, relative_to=frames[0] if relative else None))  # fmt: skip
    posture = q + rng.uniform(-0.3, 0.3, n)
    pw = float(rng.uniform(1e-3, 1e-1)) if rng.random() < 0.5 else rng.uniform(1e-3, 1e-1, n)
    tasks.append(PostureTask(robot, posture, gain=float(rng.uniform(0.1, 1.0)), weight=pw))
    if rng.random() < 0.5:
        tasks.append(JointTask(robot, int(rng.integers(n)), float(rng.uniform(-1, 1)),
                               gain=float(rng.uniform(0.1, 1.0)), weight=float(rng.uniform(0.1, 2))))  # fmt: skip
    if rng.random() < 0.5:
        tasks.append(DampingTask(float(rng.uniform(1e-4, 1e-2))))
    if rng.random() < 0.4:  # a manipulability criterion: one hand's or both hands' positions
        stack = [(f, str(rng.choice(["pose", "position"]))) for f in frames] \
            if name == "tiago_dual" else frames[0]  # fmt: skip
        if name == "tiago_dual" and rng.random() < 0.5:
            stack = [(f, "position") for f in frames]
        tasks.append(ManipulabilityTask(stack, weight=float(rng.uniform(0.01, 1.0)),
                                        log=bool(rng.random() < 0.5)))  # fmt: skip
    limits: list[Limit] = []
    if rng.random() < 0.8:
        limits.append(JointPositionLimit(robot, influence=float(rng.uniform(0.2, 1.0)),
                                         stop=0.01, gain=float(rng.uniform(0.5, 3.0))))  # fmt: skip
    if rng.random() < 0.8:
        limits.append(VelocityLimit(robot, rng.uniform(0.2, 2.5, n)))
    qdot_prev = rng.uniform(-0.5, 0.5, n)
    if rng.random() < 0.5:
        limits.append(AccelerationLimit(robot, rng.uniform(5.0, 100.0, n)))
    rng.shuffle(limits)  # type: ignore[arg-type]
    return robot, q, qdot_prev, tasks, limits, dt


def _objective(robot: rd.Robot, q: np.ndarray, qdot_prev: np.ndarray, tasks: list[Task],
               limits: list[Limit], dt: float, x: np.ndarray) -> float:  # fmt: skip
    frames = [f for t in tasks for f in t.frames]
    qp = build_qp(KinematicState(robot, q, frames, qdot_prev=qdot_prev), tasks, limits, dt)
    return qp.objective(x)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(["panda", "iiwa14", "ur5", "puma560", "tiago_dual"]),
    seed=st.integers(0, 2**31 - 1),
    backend=st.sampled_from(BACKENDS),
)
def test_compiled_step_equals_the_qp_library(name: str, seed: int, backend: str) -> None:
    robot, q, qdot_prev, tasks, limits, dt = _problem(name, seed)
    fast = IKSolver(robot, tasks, limits, dt=dt)
    slow = IKSolver(robot, tasks, limits, dt=dt, solver=backend)
    assert fast.compiled and not slow.compiled
    try:
        y = slow.solve(q, qdot_prev)
    except NumericalError:  # the limits cross: the compiled path says so too
        with pytest.raises(NumericalError, match=r"infeasible|must have q_dot"):
            fast.solve(q, qdot_prev)
        return
    x = fast.solve(q, qdot_prev)
    scale = max(1.0, float(np.abs(y).max()))
    np.testing.assert_allclose(x, y, rtol=0, atol=1e-8 * scale)
    fx = _objective(robot, q, qdot_prev, tasks, limits, dt, x)
    fy = _objective(robot, q, qdot_prev, tasks, limits, dt, y)
    assert abs(fx - fy) <= 1e-8 * max(1.0, abs(fy))


def test_some_random_problems_have_active_bounds() -> None:
    """The random problems above do exercise the box: some solutions sit on a bound."""
    active = 0
    for seed in range(40):
        robot, q, qdot_prev, tasks, limits, dt = _problem("panda", seed)
        ik = IKSolver(robot, tasks, limits, dt=dt)
        try:
            x = ik.solve(q, qdot_prev)
        except NumericalError:
            continue
        st_ = KinematicState(robot, q, ik.frames, qdot_prev=qdot_prev)
        qp = build_qp(st_, tasks, limits, dt)
        active += int(np.any(np.isclose(x, qp.lb, atol=1e-9) | np.isclose(x, qp.ub, atol=1e-9)))
    assert active >= 10, active


class _UserTask(Task):
    """A user's task with no compiled form: joint 0 to 0.3."""

    def error(self, state: KinematicState) -> np.ndarray:
        return np.array([state.q[0] - 0.3])

    def jacobian(self, state: KinematicState) -> np.ndarray:
        J = np.zeros((1, state.n))
        J[0, 0] = 1.0
        return J


class _Subclass(FrameTask):
    """A subclass of a built-in task is the user's code: no compiled form assumed."""


def test_a_term_with_no_compiled_form_falls_back() -> None:
    robot, q, qdot_prev, tasks, limits, dt = _problem("panda", 7)
    f = robot.frame_names[-1]
    T = rd.frame_pose(robot, q, f)
    for extra, name in ((_UserTask(), "_UserTask"), (_Subclass(f, T), "_Subclass")):
        ik = IKSolver(robot, [*tasks, extra], limits, dt=dt)
        assert not ik.compiled and name in str(ik.reason)
        x = ik.solve(q, qdot_prev)
        ref = IKSolver(robot, [*tasks, extra], limits, dt=dt, solver="quadprog").solve(q, qdot_prev)
        np.testing.assert_allclose(x, ref, atol=1e-8)
        with pytest.raises(InputError, match=f"no compiled path.*{name}"):
            IKSolver(robot, [*tasks, extra], limits, dt=dt, solver="compiled")


def test_targets_set_later_are_seen_by_the_next_step() -> None:
    robot = _robot("tiago_dual")
    q = np.array([0.2, *[0.2, 0.3, -0.4, 1.5, 0.3, 0.2, 0.1] * 2])
    rng = np.random.default_rng(1)
    left = FrameTask(HANDS[0], rd.frame_pose(robot, q, HANDS[0]))
    right = FrameTask(HANDS[1], np.eye(4), relative_to=HANDS[0])
    posture = PostureTask(robot, q, weight=1e-2)
    joint = JointTask(robot, 0, 0.1)
    tasks: list[Task] = [left, right, posture, joint]
    limits: list[Limit] = [JointPositionLimit(robot), VelocityLimit(robot)]
    ik = IKSolver(robot, tasks, limits, dt=0.01)
    first = ik.solve(q)
    T = rd.frame_pose(robot, q, HANDS[0]).copy()
    T[:3, :3] = _rot(rng, 0.3) @ T[:3, :3]
    T[:3, 3] += [0.05, -0.02, 0.03]
    left.set_target(T)
    right.target = np.linalg.inv(rd.frame_pose(robot, q, HANDS[0])) @ rd.frame_pose(
        robot, q, HANDS[1]
    )
    posture.set_target(q + 0.1)
    joint.target = -0.2
    second = ik.solve(q)
    fresh = IKSolver(robot, tasks, limits, dt=0.01).solve(q)
    ref = IKSolver(robot, tasks, limits, dt=0.01, solver="daqp").solve(q)
    assert np.abs(second - first).max() > 1e-3
    np.testing.assert_allclose(second, fresh, rtol=0, atol=1e-13)
    np.testing.assert_allclose(second, ref, rtol=0, atol=1e-8)


def test_a_solver_that_is_gone_is_forgotten_by_its_tasks() -> None:
    robot = _robot("panda")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    task = PostureTask(robot, q)
    for _ in range(5):
        IKSolver(robot, [task], dt=0.01).solve(q)
    keep = IKSolver(robot, [task], dt=0.01)
    task.set_target(q + 0.1)
    assert task._target_views is not None and len(task._target_views) == 1
    np.testing.assert_allclose(keep.solve(q), 0.1 / 0.01 * np.ones(7), rtol=1e-9)


def test_a_task_bound_to_a_solver_still_pickles() -> None:
    import pickle

    robot = _robot("panda")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    frame, posture = FrameTask("tool", rd.frame_pose(robot, q, "tool")), PostureTask(robot, q)
    ik = IKSolver(robot, [frame, posture], dt=0.01)
    for task in (frame, posture):
        copy = pickle.loads(pickle.dumps(task))
        np.testing.assert_array_equal(copy.target, task.target)
        copy.set_target(task.target + 0.0)  # unbound: reaches no solver
    T = frame.target.copy()
    T[0, 3] += 0.01
    pickle.loads(pickle.dumps(frame)).set_target(T)
    np.testing.assert_array_equal(ik._views[0], frame.target)  # the original's solver unmoved
    with pytest.raises(InputError, match="posture of robot 'panda' is 7 finite joint values"):
        posture.set_target(np.zeros(6))


def test_bad_input_is_refused_without_reading_out_of_bounds() -> None:
    robot = _robot("panda")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    ik = IKSolver(robot, [FrameTask("tool", rd.frame_pose(robot, q, "tool")),
                          PostureTask(robot, q, weight=1e-3)],
                  [JointPositionLimit(robot), AccelerationLimit(robot)], dt=0.01)  # fmt: skip
    assert ik.compiled
    with pytest.raises(ShapeError, match="q values: 6 given, 7 expected"):
        ik.solve(q[:6])
    with pytest.raises(ShapeError, match="q values: 9 given, 7 expected"):
        ik.solve(np.zeros(9))
    with pytest.raises(ShapeError, match="q_dot_prev values: 3 given, 7 expected"):
        ik.solve(q, np.zeros(3))
    with pytest.raises(ShapeError):
        ik.solve(np.zeros((7, 1)))
    bad = q.copy()
    bad[2] = np.nan
    with pytest.raises(InputError, match=r"NaN|finite"):
        ik.solve(bad)
    # an acceleration bound against a damper: the message names the joint
    near = q.copy()
    near[3] = robot.lower[3] + 0.005  # inside the damper's stop distance: it pushes away
    with pytest.raises(NumericalError, match="panda_joint4"):
        ik.solve(near, np.full(7, -1.0))
    with pytest.raises(InputError, match="no_such_frame"):
        IKSolver(robot, [FrameTask("no_such_frame", np.eye(4))])
    with pytest.raises(InputError, match="not installed or not known"):
        IKSolver(robot, [DampingTask()], solver="nope")
    assert not IKSolver(robot, [DampingTask()], damping=0.0).compiled
    # terms built for another robot
    tiago = _robot("tiago_dual")
    with pytest.raises(InputError, match="joint task on joint 12 in a step of robot 'panda'"):
        IKSolver(robot, [JointTask(tiago, 12, 0.0)])
    with pytest.raises(InputError, match="posture task of 15 joints"):
        IKSolver(robot, [PostureTask(tiago, np.zeros(15))])
    with pytest.raises(InputError, match="VelocityLimit of 15 joints"):
        IKSolver(robot, [DampingTask()], [VelocityLimit(tiago)])


def test_the_compiled_step_runs_without_jit() -> None:
    code = (
        "import numpy as np, redundancy as rd\n"
        "from redundancy.tasks import *\n"
        "r = rd.get_model('panda')\n"
        "q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])\n"
        "T = rd.frame_pose(r, q, 'tool').copy(); T[:3, 3] += [0.1, 0.05, -0.05]\n"
        "rel = np.linalg.inv(rd.frame_pose(r, q, 'link4')) @ T\n"
        "ts = [FrameTask('tool', T, mask='x,y,z,rz'), PostureTask(r, q, weight=1e-3),\n"
        "      FrameTask('link6', rel, mask='position', relative_to='link4', weight=0.5),\n"
        "      JointTask(r, 2, 0.1), DampingTask(1e-3),\n"
        "      ManipulabilityTask('tool', weight=0.1, log=True)]\n"
        "ls = [JointPositionLimit(r), VelocityLimit(r, 0.5), AccelerationLimit(r)]\n"
        "a = IKSolver(r, ts, ls, dt=0.01); assert a.compiled\n"
        "qd = np.full(7, 0.3)\n"
        "x = a.solve(q, qd); y = IKSolver(r, ts, ls, dt=0.01, solver='daqp').solve(q, qd)\n"
        "assert np.abs(x - y).max() < 1e-8, (x, y)\n"
        "assert np.isclose(np.abs(x).max(), 0.5)\n"
        "print('ok')\n"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_the_peers_of_the_step_benchmark_are_in_the_bench_extra() -> None:
    import re
    import tomllib

    root = Path(__file__).resolve().parents[1]
    extras = tomllib.loads((root / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    bench = {re.split(r"[<>=\[; ]", r, maxsplit=1)[0] for r in extras["bench"]}
    assert {"mink", "pin-pink", "mujoco"} <= bench
    assert "placo" not in bench  # its pinned Pinocchio: the `peers` extra, on its own


@pytest.mark.parametrize("name", ["panda", "tiago_dual"])
def test_the_step_benchmark_builds_the_same_robot_for_each_peer(name: str) -> None:
    """benchmarks/tasks_step.py's MuJoCo model (for mink) and reduced Pinocchio model (for
    pink) of the URDF give our FK to 1e-12 at random q (the benchmark refuses otherwise),
    and one step of each runs."""
    pytest.importorskip("mink")
    pytest.importorskip("pink")
    root = str(Path(__file__).resolve().parents[1])  # the benchmarks package
    if root not in sys.path:
        sys.path.insert(0, root)
    from benchmarks import tasks_step as B

    suffix, frames = B.PROBLEMS[name]
    path = erd_urdf(suffix)
    robot = (load_urdf(path, tip=frames[0], collision=False) if len(frames) == 1
             else load_urdf(path, tips=list(frames), collision=False))  # fmt: skip
    rng = np.random.default_rng(5)
    for _ in range(3):
        lo, hi = robot.lower, robot.upper
        q = lo + (0.1 + 0.8 * rng.random(robot.n)) * (hi - lo)
        goals = B._goals(robot, q, frames)
        qs = B.trajectory(robot, q, frames, goals, steps=4)
        ours = B._poses(robot, qs, frames)
        for step in (B._mink(robot, qs, frames, goals, ours),
                     B._pink(robot, str(path), qs, frames, goals, ours), B._ours(robot, qs, frames, goals)):  # fmt: skip
            assert np.all(np.isfinite(step()))
    # a model that differs at any state is refused, naming the frame
    bad = [[T.copy() for T in pose] for pose in ours]
    bad[-1][-1][0, 3] += 1e-9
    with pytest.raises(SystemExit, match=f"mink's pose of {frames[-1]}"):
        B._mink(robot, qs, frames, goals, bad)


def test_the_step_benchmark_trajectory_is_our_solvers_and_each_repeat_starts_cold() -> None:
    """benchmarks/tasks_step.py's states are q_{k+1} = q_k + dt q_dot_k of our solver from
    q0 toward the goals (the first is q0, the steps move), and its timed sequence,
    reset at each call, gives the same last q_dot on every call and the one a fresh
    solver gives along the states."""
    root = str(Path(__file__).resolve().parents[1])  # the benchmarks package
    if root not in sys.path:
        sys.path.insert(0, root)
    from benchmarks import tasks_step as B

    suffix, frames = B.PROBLEMS["panda"]
    robot = load_urdf(erd_urdf(suffix), tip=frames[0], collision=False)
    q0 = B._config(robot)
    goals = B._goals(robot, q0, frames)
    qs = B.trajectory(robot, q0, frames, goals, steps=12)
    assert qs.shape == (12, robot.n)
    np.testing.assert_array_equal(qs[0], q0)
    assert np.all(np.abs(np.diff(qs, axis=0)).max(axis=1) > 0)  # every step moves
    assert np.all(qs >= robot.lower) and np.all(qs <= robot.upper)
    ik = B._solver(robot, q0, frames, goals)
    for k in range(11):  # the states are the solver's own Euler steps
        np.testing.assert_allclose(qs[k + 1], qs[k] + B.DT * ik.solve(qs[k]), atol=1e-15)
    last = ik.solve(qs[-1])
    run = B._ours(robot, qs, frames, goals)
    np.testing.assert_allclose(run(), last, atol=1e-12)
    np.testing.assert_allclose(run(), last, atol=1e-12)  # the second call reset too
    np.testing.assert_allclose(B._ours(robot, qs, frames, goals, cold=True)(), last, atol=1e-9)


def test_set_target_fast_check_refuses_what_the_general_check_refuses() -> None:
    """A (4, 4) float64 target takes one compiled check (tasks.kernels.pose_defect); it
    accepts the poses and refuses the non-finite ones and the non-rotations as before."""
    from scipy.spatial.transform import Rotation

    from redundancy.tasks import FrameTask
    from redundancy.tasks import kernels as K

    rng = np.random.default_rng(5)
    task = FrameTask("tool", np.eye(4))
    for R in Rotation.random(20, random_state=3).as_matrix():
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, rng.normal(size=3)
        task.set_target(T)
        np.testing.assert_array_equal(task.target, T)
        assert K.pose_defect(T) == pytest.approx(np.abs(R.T @ R - np.eye(3)).max(), abs=1e-15)
    bad = {"finite": np.full((4, 4), np.nan), "rotation": np.diag([1.0, 1.0, -1.0, 1.0])}
    bad["scaled"] = 2.0 * np.eye(4)
    for what, T in bad.items():
        with pytest.raises(rd.InputError, match=r"finite|rotation"):
            task.set_target(T)
        assert K.pose_defect(T) > 1e-6, what


def _twist_problem(seed: int) -> tuple[rd.Robot, np.ndarray, np.ndarray, np.ndarray]:
    """TIAGo dual at a random q: (robot, q, both hands' poses (2, 4, 4), twists (2, 6))."""
    from redundancy.kinematics.tree import frame_jacobians

    robot = _robot("tiago_dual")
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.lower + 0.1, robot.upper - 0.1)
    T, _ = frame_jacobians(robot, q, list(HANDS))
    return robot, q, np.ascontiguousarray(T), rng.normal(scale=0.5, size=(2, 6))


def _twist_solver(robot: rd.Robot) -> tuple[IKSolver, list[FrameTask]]:
    hands = [FrameTask(h, np.eye(4)) for h in HANDS]
    tasks: list[Task] = [*hands, DampingTask(1e-3)]
    limits: list[Limit] = [JointPositionLimit(robot), VelocityLimit(robot)]
    return IKSolver(robot, tasks, limits, dt=0.01), hands


@pytest.mark.parametrize("seed", range(6))
def test_solve_twists_is_set_target_then_solve_to_the_last_bit(seed: int) -> None:
    from redundancy.tasks.frame import rotation_log
    from redundancy.tasks.kernels import twist_targets

    robot, q, T, V = _twist_problem(seed)
    ik, hands = _twist_solver(robot)
    ref, ref_hands = _twist_solver(robot)
    targets = np.empty((2, 4, 4))
    twist_targets(T, V, 0.01, targets)
    for task, G in zip(ref_hands, targets, strict=True):
        task.set_target(G)
    want = ref.solve(q)
    got = ik.solve_twists(q, T, V)
    np.testing.assert_array_equal(got, want)
    for task, G in zip(hands, targets, strict=True):
        np.testing.assert_array_equal(task.target, G)
        assert not task.target.flags.writeable
    # the targets command the twists: p* = p + dt v, R* = exp(dt omega) R
    np.testing.assert_allclose(targets[:, :3, 3], T[:, :3, 3] + 0.01 * V[:, :3], atol=1e-15)
    for h in range(2):
        phi = rotation_log(targets[h, :3, :3] @ T[h, :3, :3].T)
        np.testing.assert_allclose(phi, 0.01 * V[h, 3:], rtol=1e-9, atol=1e-15)
    # the library path of the same solver takes the same targets
    lib = ik.solve_state(KinematicState(robot, q, ik.frames))
    np.testing.assert_allclose(got, lib, rtol=0, atol=1e-8)


def test_solve_twists_then_set_target_then_solve_twists() -> None:
    robot, q, T, V = _twist_problem(7)
    ik, hands = _twist_solver(robot)
    first = ik.solve_twists(q, T, V)
    kept = hands[0].target.copy()
    G = np.array(hands[0].target)
    G[0, 3] += 0.02
    hands[0].set_target(G)  # the task's own target again, into the solver's record
    np.testing.assert_array_equal(hands[0].target, G)
    moved = ik.solve(q)
    assert np.abs(moved - first).max() > 1e-3
    again = ik.solve_twists(q, T, V)
    np.testing.assert_array_equal(again, first)
    np.testing.assert_array_equal(hands[0].target, kept)


def test_solve_twists_refuses_bad_twists_and_poses_and_sets_nothing() -> None:
    robot, q, T, V = _twist_problem(8)
    ik, hands = _twist_solver(robot)
    first = ik.solve_twists(q, T, V)
    before = [np.array(h.target) for h in hands]
    bad = V.copy()
    bad[1, 4] = np.nan
    with pytest.raises(InputError, match=r"target 1 .*arm_right_tool_link"):
        ik.solve_twists(q, T, bad)
    flipped = T.copy()
    flipped[0, :3, 0] *= -1.0  # a reflection
    with pytest.raises(InputError, match=r"target 0 .*arm_left_tool_link"):
        ik.solve_twists(q, flipped, V)
    for task, G in zip(hands, before, strict=True):
        np.testing.assert_array_equal(task.target, G)
    np.testing.assert_array_equal(ik.solve(q), first)  # the records kept them too
    with pytest.raises(InputError, match=r"shape \(2, 6\)"):
        ik.solve_twists(q, T, V[:, :3])
    with pytest.raises(InputError, match=r"shape \(2, 4, 4\)"):
        ik.solve_twists(q, T[:1], V)
    with pytest.raises(ShapeError):
        ik.solve_twists(q[:-1], T, V)


def test_solve_twists_on_the_library_path_and_after_pickling() -> None:
    import pickle

    robot, q, T, V = _twist_problem(9)
    ik, _ = _twist_solver(robot)
    want = ik.solve_twists(q, T, V)
    lib = IKSolver(robot, list(ik.tasks), list(ik.limits), dt=0.01, solver="daqp")
    assert not lib.compiled
    np.testing.assert_allclose(lib.solve_twists(q, T, V), want, rtol=0, atol=1e-8)
    copy = pickle.loads(pickle.dumps(ik))
    np.testing.assert_array_equal(copy.solve_twists(q, T, V), want)
    np.testing.assert_array_equal(copy.frame_tasks[1].target, ik.frame_tasks[1].target)


def test_a_step_is_the_same_whatever_steps_came_before() -> None:
    """The box QP starts from the previous step's active sets: along a path of states
    (saturated: most joints at a velocity bound), each step equals a new solver's first
    step at that state, to the last bit, and after reset() as well."""
    robot = _robot("panda")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    goal = FrameTask("tool", rd.frame_pose(robot, q, "tool") @ translation(0.1, 0.05, -0.05))
    terms = [goal, PostureTask(robot, q, weight=1e-3)]
    lims = [JointPositionLimit(robot), VelocityLimit(robot)]
    ik = IKSolver(robot, terms, lims, dt=0.01)
    rng = np.random.default_rng(0)
    states = [q + rng.normal(scale=0.05, size=robot.n) for _ in range(12)]
    held = 0
    for k, qk in enumerate([*states, states[0], *states[::-1]]):
        got = ik.solve(qk)
        held += int(np.count_nonzero(ik._ints[ik._warm]))  # the next step's start
        want = IKSolver(robot, terms, lims, dt=0.01).solve(qk)
        np.testing.assert_array_equal(got, want)
        if k % 5 == 4:
            ik.reset()
            assert not ik._ints[ik._warm].any()
    assert held > 0  # some steps did start with joints at a bound


def test_each_step_returns_a_new_array() -> None:
    """A q_dot the caller keeps is not written by the next step (solve or solve_twists)."""
    robot, q, T, V = _twist_problem(3)
    ik, _ = _twist_solver(robot)
    first = ik.solve_twists(q, T, V)
    kept = first.copy()
    second = ik.solve_twists(q, T, -V)
    third = ik.solve(q + 0.01)
    assert first is not second and second is not third
    np.testing.assert_array_equal(first, kept)
    assert np.abs(second - first).max() > 1e-6


@pytest.mark.parametrize("seed", range(6))
def test_a_step_from_rest_is_the_step_with_zero_previous_rates(seed: int) -> None:
    """solve(q) (the kernel from rest, its entry point called without numba's dispatch)
    gives the bits of solve(q, zeros), for any q layout, and refuses what solve refuses."""
    robot, q, _, tasks, limits, dt = _problem("panda", seed)
    limits = [*limits, AccelerationLimit(robot, np.full(robot.n, 10.0))]  # reads q_dot_prev
    ik = IKSolver(robot, tasks, limits, dt=dt)
    assert ik.compiled
    a = ik.solve(q)
    ik.reset()
    b = ik.solve(q, np.zeros(robot.n))
    assert np.array_equal(a, b)
    assert np.abs(a).max() <= 10.0 * dt + 1e-12  # |q_dot - 0| <= a_max dt, from rest
    strided = np.repeat(q, 2)[::2]  # not contiguous: copied before the entry point
    assert not strided.flags.c_contiguous
    ik.reset()
    assert np.array_equal(ik.solve(strided), a)
    ik.reset()
    assert np.array_equal(ik.solve(list(q)), a)
    bad = q.copy()
    bad[3] = math.nan
    with pytest.raises(InputError, match="finite"):
        ik.solve(bad)
    with pytest.raises(ShapeError, match="q values"):
        ik.solve(q[:-1])
    with pytest.raises(ShapeError, match="q dimensions"):
        ik.solve(q.reshape(-1, 1))
