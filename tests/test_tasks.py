"""Tasks and limits (issue 21): one step's kinematic state, tasks, limits, one QP.

The QP's solution is checked against closed forms on random problems (a frame task
with damping is the damped pseudo-inverse), the limits against their inequalities
(and against the unconstrained step that breaks them), and a loop on TIAGo dual moves
both hands, or one hand while the other holds its pose.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import redundancy as rd
from redundancy.errors import InputError, ModelError, NumericalError
from redundancy.models.urdf import load_urdf
from redundancy.tasks import (
    PANDA_ACCELERATION_LIMITS,
    AccelerationLimit,
    DampingTask,
    DynamicManipulabilityTask,
    FrameTask,
    JointPositionLimit,
    JointTask,
    KinematicState,
    Limit,
    ManipulabilityTask,
    PostureTask,
    Task,
    VelocityLimit,
    acceleration_limits,
    build_qp,
    solve_ik,
)
from redundancy.tasks.frame import inverse_left_jacobian, rotation_log
from robot_data import erd_urdf

TIAGO = "tiago_description/robots/tiago_dual.urdf"
HANDS = ("arm_left_tool_link", "arm_right_tool_link")
ARM = [0.2, 0.3, -0.4, 1.5, 0.3, 0.2, 0.1]


@pytest.fixture(scope="module")
def panda() -> rd.Robot:
    return rd.get_model("panda")


@pytest.fixture(scope="module")
def tiago() -> rd.Robot:
    return load_urdf(erd_urdf(TIAGO), tips=list(HANDS), collision=False)


def _tiago_q0() -> np.ndarray:
    return np.array([0.2, *ARM, *ARM])


def _random_q(robot: rd.Robot, rng: np.random.Generator) -> np.ndarray:
    lo, hi = robot.lower, robot.upper
    return lo + (0.1 + 0.8 * rng.random(robot.n)) * (hi - lo)


def _rot(rng: np.random.Generator, angle: float) -> np.ndarray:
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


# --- the state ---------------------------------------------------------------------


def test_state_equals_frame_functions_on_a_tree(tiago: rd.Robot) -> None:
    q = _tiago_q0()
    s = KinematicState(tiago, q, [HANDS[0], "torso_lift_link", HANDS[1], HANDS[0]])
    assert s.frames == (HANDS[0], "torso_lift_link", HANDS[1])
    T, J = rd.frame_jacobians(tiago, q, list(HANDS))
    for k, f in enumerate(HANDS):
        np.testing.assert_array_equal(s.pose(f), T[k])
        np.testing.assert_array_equal(s.jacobian(f), J[k])
    stack = [(HANDS[0], "position"), (HANDS[1], "position")]
    w, g = s.manipulability_and_gradient(stack)
    w_ref, g_ref = rd.stack_manipulability_and_gradient(tiago, q, stack)
    assert w == pytest.approx(w_ref, rel=1e-14) and w > 0
    np.testing.assert_allclose(g, g_ref, atol=1e-14)
    assert s.manipulability_and_gradient(stack)[1] is g  # computed once


def test_state_refuses_frames_it_did_not_compute(panda: rd.Robot) -> None:
    s = KinematicState(panda, np.zeros(7), ["tool"])
    with pytest.raises(InputError, match="not computed"):
        s.jacobian("panda_link3")
    with pytest.raises(InputError, match="frame"):
        KinematicState(panda, np.zeros(7), ["no_such_frame"])
    with pytest.raises(InputError, match="qdot_prev"):
        KinematicState(panda, np.zeros(7), qdot_prev=np.ones(3))


# --- the frame task's error and Jacobian --------------------------------------------


def test_rotation_log_and_its_rate() -> None:
    rng = np.random.default_rng(3)
    for angle in (1e-8, 0.3, 2.0, math.pi - 1e-3):
        R = _rot(rng, angle)
        phi = rotation_log(R)
        assert np.linalg.norm(phi) == pytest.approx(angle, abs=1e-9)
        th = np.linalg.norm(phi)
        if th > 1e-6:
            K = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]]) / th
            R2 = np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K
            np.testing.assert_allclose(R2, R, atol=1e-9)
    # d log(exp([w] t) R) / dt at t = 0 is J_l^{-1}(log R) w
    R = _rot(rng, 1.2)
    w = rng.normal(size=3)
    h = 1e-6
    Rw = _rot_vec(w * h)
    num = (rotation_log(Rw @ R) - rotation_log(Rw.T @ R)) / (2 * h)
    np.testing.assert_allclose(num, inverse_left_jacobian(rotation_log(R)) @ w, atol=1e-7)


def _rot_vec(v: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(v))
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / th
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


@pytest.mark.parametrize("mask", ["pose", "position", "x,y,rz"])
def test_frame_task_jacobian_is_the_errors_derivative(panda: rd.Robot, mask: str) -> None:
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = _random_q(panda, rng)
        T = rd.frame_pose(panda, q, "tool").copy()
        T[:3, :3] = _rot(rng, 0.8) @ T[:3, :3]
        T[:3, 3] += rng.normal(scale=0.1, size=3)
        task = FrameTask("tool", T, mask=mask)
        J = task.jacobian(KinematicState(panda, q, ["tool"]))
        h = 1e-6
        num = np.empty_like(J)
        for j in range(panda.n):
            dq = np.zeros(panda.n)
            dq[j] = h
            ep = task.error(KinematicState(panda, q + dq, ["tool"]))
            em = task.error(KinematicState(panda, q - dq, ["tool"]))
            num[:, j] = (ep - em) / (2 * h)
        np.testing.assert_allclose(J, num, atol=1e-7)


# --- the QP against closed forms -------------------------------------------------------


@pytest.mark.parametrize("robot_name", ["panda", "tiago"])
def test_frame_task_with_damping_is_the_damped_pseudo_inverse(
    robot_name: str, panda: rd.Robot, tiago: rd.Robot
) -> None:
    robot = panda if robot_name == "panda" else tiago
    frame = "tool" if robot_name == "panda" else HANDS[1]
    rng = np.random.default_rng(11)
    dt = 0.01
    for _ in range(20):
        q = _random_q(robot, rng)
        T = rd.frame_pose(robot, q, frame).copy()
        T[:3, :3] = _rot(rng, 0.3) @ T[:3, :3]
        T[:3, 3] += rng.normal(scale=0.05, size=3)
        gain, lam = float(rng.uniform(0.1, 1)), float(10 ** rng.uniform(-4, -1))
        task = FrameTask(frame, T, gain=gain)
        s = KinematicState(robot, q, [frame])
        x = solve_ik(robot, q, [task, DampingTask(lam)], dt=dt, damping=0.0)
        J, v = task.jacobian(s), -(gain / dt) * task.error(s)
        ref = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(6), v)
        assert np.abs(x - ref).max() <= 1e-8 * max(1.0, np.abs(ref).max())


def test_weighted_frame_and_posture_tasks_are_the_normal_equations(panda: rd.Robot) -> None:
    rng = np.random.default_rng(12)
    dt = 0.02
    for _ in range(20):
        q = _random_q(panda, rng)
        T = rd.frame_pose(panda, q, "tool").copy()
        T[:3, 3] += rng.normal(scale=0.05, size=3)
        W = rng.uniform(0.1, 2.0, size=6)
        qstar = _random_q(panda, rng)
        mu = rng.uniform(1e-3, 1e-1, size=7)
        ft = FrameTask("tool", T, gain=0.5, weight=W)
        pt = PostureTask(panda, qstar, gain=0.2, weight=mu)
        jt = JointTask(panda, "panda_joint4", -1.5, gain=0.3, weight=0.7)
        x = solve_ik(panda, q, [ft, pt, jt], dt=dt, damping=0.0)
        s = KinematicState(panda, q, ["tool"])
        J = ft.jacobian(s)
        e4 = np.zeros(7)
        e4[3] = 1.0
        A = J.T @ np.diag(W) @ J + np.diag(mu) + 0.7 * np.outer(e4, e4)
        b = (J.T @ (W * (-(0.5 / dt) * ft.error(s))) + mu * (-(0.2 / dt) * (q - qstar))
             + 0.7 * e4 * (-(0.3 / dt) * (q[3] + 1.5)))  # fmt: skip
        ref = np.linalg.solve(A, b)
        assert np.abs(x - ref).max() <= 1e-8 * max(1.0, np.abs(ref).max())


@pytest.mark.parametrize("log", [False, True])
def test_manipulability_task_climbs_the_stacks_gradient(tiago: rd.Robot, log: bool) -> None:
    q = _tiago_q0()
    stack = [(HANDS[0], "position"), (HANDS[1], "position")]
    lam, k = 0.05, 2.0
    x = solve_ik(tiago, q, [ManipulabilityTask(stack, weight=k, log=log), DampingTask(lam)],
                 damping=0.0)  # fmt: skip
    w, g = rd.stack_manipulability_and_gradient(tiago, q, stack)
    ref = (k / lam) * (g / w if log else g)
    np.testing.assert_allclose(x, ref, rtol=1e-8, atol=1e-12)
    # a small step along it raises w
    w1 = rd.stack_manipulability(tiago, q + 1e-3 * x / np.linalg.norm(x), stack)
    assert w1 > w


@pytest.fixture(scope="module")
def panda_urdf() -> rd.Robot:
    return load_urdf(erd_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8")


@pytest.mark.parametrize("log", [False, True])
def test_dynamic_manipulability_task_climbs_w_d(panda_urdf: rd.Robot, log: bool) -> None:
    """With a damping lambda alone, the step is (k / lambda) grad(w_d) (or grad(log w_d));
    the gradient matches central differences of the task's value at seeded random
    postures, and a small step along it raises w_d."""
    from redundancy.dynamics import dynamic_manipulability, dynamic_manipulability_and_gradient

    rng = np.random.default_rng(21)
    lam, k = 0.05, 0.3
    task = DynamicManipulabilityTask(weight=k, log=log)
    for _ in range(4):
        q = _random_q(panda_urdf, rng)
        x = solve_ik(panda_urdf, q, [task, DampingTask(lam)], damping=0.0)
        w, g = dynamic_manipulability_and_gradient(panda_urdf, q)
        ref = (k / lam) * (g / w if log else g)
        np.testing.assert_allclose(x, ref, rtol=1e-8, atol=1e-12)
        h = 1e-6
        fd = np.array([
            (task.value(KinematicState(panda_urdf, q + h * e))
             - task.value(KinematicState(panda_urdf, q - h * e))) / (2 * h)
            for e in np.eye(panda_urdf.n)
        ])  # fmt: skip
        _, grad = task.value_and_gradient(KinematicState(panda_urdf, q))
        np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
        step = 1e-3 * x / np.linalg.norm(x)
        assert dynamic_manipulability(panda_urdf, q + step) > float(w)


def test_dynamic_manipulability_task_with_a_frame_task(panda_urdf: rd.Robot) -> None:
    """Beside a frame task that holds the tool, the w_d task moves the arm in its
    self-motion: the tool stays put to first order and w_d rises."""
    from redundancy.dynamics import dynamic_manipulability

    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    hold = FrameTask(panda_urdf.tips[0], rd.tool_pose(panda_urdf, q), weight=1e3)
    x = solve_ik(panda_urdf, q, [hold, DynamicManipulabilityTask(weight=0.1), DampingTask(1e-2)])
    J = rd.jacobian(panda_urdf, q)
    assert np.linalg.norm(J @ x) < 1e-2 * np.linalg.norm(x)
    assert dynamic_manipulability(panda_urdf, q + 1e-3 * x / np.linalg.norm(x)) > \
        dynamic_manipulability(panda_urdf, q)  # fmt: skip


def test_dynamic_manipulability_task_refuses(panda: rd.Robot, tiago: rd.Robot) -> None:
    """A robot without inertia, a tree, a singular posture under log w_d, a bad weight:
    each is one clear error."""
    with pytest.raises(InputError, match="weight"):
        DynamicManipulabilityTask(weight=-1.0)
    task = [DynamicManipulabilityTask(), DampingTask(0.1)]
    ur5 = rd.get_model("ur5")
    with pytest.raises(ModelError, match="no inertial data"):
        solve_ik(ur5, np.full(ur5.n, 0.3), task)
    with pytest.raises(NumericalError, match="log w_d is undefined"):
        solve_ik(panda, np.zeros(panda.n), task)  # stretched out: w_d = 0
    with pytest.raises(ModelError, match="is a tree"):
        solve_ik(tiago, _tiago_q0(), task)


# --- limits ------------------------------------------------------------------------------


def test_limits_hold_where_the_free_step_breaks_them(panda: rd.Robot) -> None:
    rng = np.random.default_rng(21)
    dt = 0.01
    active = 0
    for _ in range(30):
        q = _random_q(panda, rng)
        q[3] = panda.upper[3] - rng.uniform(0.05, 0.3)  # near a limit
        T = rd.frame_pose(panda, q, "tool").copy()
        T[:3, 3] += rng.normal(scale=0.3, size=3)
        qprev = rng.uniform(-0.05, 0.05, size=7)  # feasible against the dampers
        tasks: list[Task] = [FrameTask("tool", T), DampingTask(1e-3)]
        limits: list[Limit] = [JointPositionLimit(panda), VelocityLimit(panda),
                               AccelerationLimit(panda)]  # fmt: skip
        x = solve_ik(panda, q, tasks, limits, dt=dt, qdot_prev=qprev)
        free = solve_ik(panda, q, tasks, dt=dt)
        s = KinematicState(panda, q, qdot_prev=qprev)
        broken = False
        for lim in limits:
            G, h = lim.constraint(s, dt)
            assert np.all(G @ x <= h + 1e-9)
            broken |= bool(np.any(G @ free > h + 1e-6))
        active += broken
        assert np.all(np.abs(x) <= panda.velocity_limits + 1e-9)
        assert np.all(np.abs(x - qprev) <= PANDA_ACCELERATION_LIMITS * dt + 1e-9)
    assert active >= 25  # the problems are hard: the limits did something


def test_joint_dampers_stop_short_of_the_limit(panda: rd.Robot) -> None:
    lim = JointPositionLimit(panda, influence=0.5, stop=0.01, gain=2.0)
    q = np.array([0.0, 0.0, 0.0, -1.5, 0.0, 1.6, 0.0])
    q[0] = panda.upper[0] - 0.01  # at the stop: may not move up
    q[1] = panda.lower[1] + 0.26  # half-way into the influence
    lo, hi = lim.damper_bounds(q)
    assert hi[0] == pytest.approx(0.0, abs=1e-12)
    assert lo[1] == pytest.approx(-2.0 * 0.25 / 0.49)
    assert np.isinf(lo[0]) and np.isinf(hi[2])
    T = rd.frame_pose(panda, q, "tool").copy()
    T[:3, 3] += [0.3, 0.3, 0.3]
    for _ in range(3):
        x = solve_ik(panda, q, [PostureTask(panda, panda.upper), DampingTask(1e-3)], [lim])
        assert x[0] <= 1e-9


def test_acceleration_limits_are_documented_for_the_panda_only(
    panda: rd.Robot, tiago: rd.Robot
) -> None:
    np.testing.assert_array_equal(acceleration_limits(panda), [15, 7.5, 10, 12.5, 15, 20, 20])
    with pytest.raises(InputError, match="no documented acceleration limits"):
        AccelerationLimit(tiago)
    with pytest.raises(InputError, match="15 numbers > 0"):
        AccelerationLimit(tiago, a_max=np.ones(3))
    assert AccelerationLimit(tiago, a_max=5.0).a_max.shape == (15,)


def test_infeasible_and_non_finite_steps_raise(panda: rd.Robot) -> None:
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    fast = 2.0 * panda.velocity_limits  # from faster than allowed, with little acceleration
    with pytest.raises(NumericalError, match=r"infeasible: joint 'panda_joint1'.*Acceleration"):
        solve_ik(panda, q, [DampingTask()], [VelocityLimit(panda), AccelerationLimit(panda)],
                 qdot_prev=fast)  # fmt: skip

    class Cut(Limit):  # two half-spaces that do not meet: x_0 + x_1 <= -1 and >= 1
        def constraint(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
            G = np.zeros((2, state.n))
            G[0, :2], G[1, :2] = 1.0, -1.0
            return G, np.array([-1.0, -1.0])

    with pytest.raises(NumericalError, match="infeasible"):
        solve_ik(panda, q, [DampingTask()], [Cut()])

    class Broken(Task):
        def error(self, state: KinematicState) -> np.ndarray:
            return np.array([np.nan])

        def jacobian(self, state: KinematicState) -> np.ndarray:
            return np.ones((1, state.n))

    with pytest.raises(NumericalError, match="not finite"):
        solve_ik(panda, q, [Broken(), DampingTask()])
    with pytest.raises(InputError, match="dt"):
        solve_ik(panda, q, [DampingTask()], dt=0.0)
    with pytest.raises(InputError, match="qdot_prev to the KinematicState"):
        solve_ik(panda, KinematicState(panda, q), [DampingTask()], qdot_prev=np.zeros(7))
    with pytest.raises(InputError, match="not installed"):
        solve_ik(panda, q, [DampingTask()], solver="no-such-solver")
    with pytest.raises(InputError, match="gain"):
        FrameTask("tool", np.eye(4), gain=1.5)
    with pytest.raises(InputError, match="position mask"):
        FrameTask("tool", np.zeros(3))


def test_a_users_own_task_and_limit(panda: rd.Robot) -> None:
    """A height task (the tool's z to 0.5 m) and a limit (joint 1 may not turn negative)."""

    class Height(Task):
        frames = ("tool",)

        def error(self, state: KinematicState) -> np.ndarray:
            return np.array([state.pose("tool")[2, 3] - 0.5])

        def jacobian(self, state: KinematicState) -> np.ndarray:
            return state.jacobian("tool")[2:3]

    class Joint1Forward(Limit):
        def constraint(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
            G = np.zeros((1, state.n))
            G[0, 0] = -1.0
            return G, np.zeros(1)

    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    dt = 0.01
    for _ in range(300):
        x = solve_ik(panda, q, [Height(), DampingTask(1e-4)], [Joint1Forward()], dt=dt)
        assert x[0] >= -1e-9
        q = q + x * dt
    assert rd.frame_pose(panda, q, "tool")[2, 3] == pytest.approx(0.5, abs=1e-6)
    st = KinematicState(panda, q, ["tool"])
    qp = build_qp(st, [Height()], [Joint1Forward()], dt, damping=0.0)
    H, c, G, h = qp.H, qp.c, qp.G, qp.h
    Jz = st.jacobian("tool")[2]
    np.testing.assert_allclose(H, np.outer(Jz, Jz), atol=1e-15)
    np.testing.assert_allclose(c, Jz * (st.pose("tool")[2, 3] - 0.5) / dt, atol=1e-12)
    assert G is not None and h is not None and G[0, 0] == -1.0 and h[0] == 0.0


# --- two hands on TIAGo dual -----------------------------------------------------------


def _run(
    tiago: rd.Robot, targets: dict[str, np.ndarray], steps: int = 600, dt: float = 0.01
) -> tuple[np.ndarray, float, dict[str, float]]:
    """The loop: returns the final q, the largest drift of a held hand, the final errors."""
    q = _tiago_q0()
    limits: list[Limit] = [JointPositionLimit(tiago), VelocityLimit(tiago),
                           AccelerationLimit(tiago, a_max=10.0)]  # fmt: skip
    tasks: list[Task] = [FrameTask(f, T, gain=0.1) for f, T in targets.items()]
    tasks.append(DampingTask(1e-4))
    start = {f: rd.frame_pose(tiago, q, f) for f in targets}
    held = [f for f in targets if np.array_equal(targets[f], start[f])]
    drift = 0.0
    qdot = np.zeros(tiago.n)
    for _ in range(steps):
        qdot = solve_ik(tiago, q, tasks, limits, dt=dt, qdot_prev=qdot)
        assert np.all(np.abs(qdot) <= tiago.velocity_limits + 1e-9)
        q = q + qdot * dt
        assert np.all(q >= tiago.lower) and np.all(q <= tiago.upper)
        for f in held:
            drift = max(drift, float(np.linalg.norm(rd.frame_pose(tiago, q, f)[:3, 3]
                                                    - start[f][:3, 3])))  # fmt: skip
    errs = {}
    for f, T in targets.items():
        P = rd.frame_pose(tiago, q, f)
        errs[f] = float(np.linalg.norm(P[:3, 3] - T[:3, 3]))
        errs[f + ":rot"] = float(np.linalg.norm(rotation_log(P[:3, :3] @ T[:3, :3].T)))
    return q, drift, errs


def test_tiago_dual_moves_both_hands_15_cm(tiago: rd.Robot) -> None:
    q0 = _tiago_q0()
    targets = {}
    for f, d in zip(HANDS, ([0.1, 0.05, 0.1], [0.1, -0.1, -0.05]), strict=True):
        T = rd.frame_pose(tiago, q0, f).copy()
        d = np.array(d) * 0.15 / np.linalg.norm(d)
        T[:3, 3] += d
        targets[f] = T
    _, _, errs = _run(tiago, targets)
    for f in HANDS:
        assert errs[f] < 1e-3 and errs[f + ":rot"] < 1e-3, errs


def test_tiago_dual_holds_the_left_hand_while_the_right_moves(tiago: rd.Robot) -> None:
    q0 = _tiago_q0()
    right = rd.frame_pose(tiago, q0, HANDS[1]).copy()
    right[:3, 3] += np.array([0.1, -0.1, 0.05]) * 0.15 / np.linalg.norm([0.1, -0.1, 0.05])
    targets = {HANDS[0]: rd.frame_pose(tiago, q0, HANDS[0]), HANDS[1]: right}
    _, drift, errs = _run(tiago, targets)
    assert errs[HANDS[1]] < 1e-3
    assert drift < 1e-3, drift


@pytest.mark.parametrize("mask", ["pose", "position", "x,y,rz", "rx,ry,rz"])
@pytest.mark.parametrize("angle", [0.0, 0.7, math.pi - 1e-7])
def test_compiled_frame_terms_equal_the_generic_ones(
    panda: rd.Robot, mask: str, angle: float
) -> None:
    rng = np.random.default_rng(31)
    for _ in range(5):
        q = _random_q(panda, rng)
        T = rd.frame_pose(panda, q, "tool").copy()
        T[:3, :3] = _rot(rng, angle) @ T[:3, :3]
        T[:3, 3] += rng.normal(scale=0.1, size=3)
        k = len(rd.task.Task.parse(mask).rows)
        task = FrameTask("tool", T, mask=mask, gain=0.3, weight=rng.uniform(0.5, 2, size=k))
        s = KinematicState(panda, q, ["tool"])
        H_ref, c_ref = Task.qp_terms(task, s, 0.01)
        H, c = np.zeros((7, 7)), np.zeros(7)
        task.add_terms(s, 0.01, H, c)
        assert H_ref is not None
        np.testing.assert_allclose(H, H_ref, atol=1e-12)
        np.testing.assert_allclose(c, c_ref, rtol=1e-10, atol=1e-10)


# --- reach --goal FRAME=... -------------------------------------------------------------


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    from redundancy.cli.main import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_reach_moves_both_hands_of_tiago_dual(
    tiago: rd.Robot, capsys: pytest.CaptureFixture[str]
) -> None:
    q0 = _tiago_q0()
    goals, points = [], {}
    for f, d in zip(HANDS, ([0.1, 0.05, 0.1], [0.1, -0.1, -0.05]), strict=True):
        p = rd.frame_pose(tiago, q0, f)[:3, 3] + np.array(d) * 0.15 / np.linalg.norm(d)
        points[f] = p
        goals += ["--goal", f"{f}=" + ",".join(f"{v:.17g}" for v in p)]
    code, out, _ = _cli(capsys, "reach", "--urdf", erd_urdf(TIAGO), "--tips", ",".join(HANDS),
                        "--q0", ",".join(f"{v:g}" for v in q0), *goals, "--json")  # fmt: skip
    assert code == 0
    res = json.loads(out)
    assert res["arrived"] is True and res["within_limits"] is True
    assert set(res["frames"]) == set(HANDS)
    for f in HANDS:
        fr = res["frames"][f]
        assert fr["arrived"] is True
        assert fr["position_error"] + fr["rotation_error"] < 1e-3
        # the reported error is the final pose's
        T = rd.frame_pose(tiago, np.array(res["q_final"]), f)
        assert np.linalg.norm(T[:3, 3] - points[f]) == pytest.approx(fr["position_error"],
                                                                     abs=1e-12)  # fmt: skip


def test_reach_frame_goals_refuse_what_they_do_not_read(
    capsys: pytest.CaptureFixture[str],
) -> None:
    q0 = "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4"
    code, _, err = _cli(capsys, "reach", "panda", "--q0", q0, "--goal", "tool=0.4,0.1,0.5",
                        "--controller", "rrmc")  # fmt: skip
    assert code == 2 and "--controller does not apply" in err
    code, _, err = _cli(capsys, "reach", "panda", "--q0", q0, "--goal", "tool=0.4,0.1,0.5",
                        "--goal", "0.4,0.1,0.5")  # fmt: skip
    assert code == 2 and "every --goal" in err
    code, _, err = _cli(capsys, "reach", "panda", "--q0", q0, "--goal", "hand=0.4,0.1,0.5")
    assert code == 2 and "hand" in err
    code, out, _ = _cli(capsys, "reach", "panda", "--q0", q0, "--goal", "tool=0.4,0.1,0.5,3.14159,0,0",
                        "--json")  # fmt: skip
    res = json.loads(out)
    assert code == 0 and res["acceleration_limits"] is True and res["frames"]["tool"]["arrived"]


@pytest.mark.parametrize("mask", ["pose", "position", "x,ry,rz"])
def test_relative_frame_task_jacobian_is_the_errors_derivative(tiago: rd.Robot, mask: str) -> None:
    """The right hand held in the left hand's frame: both hands' motion enters."""
    rng = np.random.default_rng(41)
    for _ in range(3):
        q = _random_q(tiago, rng)
        rel = np.eye(4)
        rel[:3, :3] = _rot(rng, 0.6)
        rel[:3, 3] = rng.normal(scale=0.2, size=3)
        task = FrameTask(HANDS[1], rel, mask=mask, relative_to=HANDS[0])
        frames = list(task.frames)
        J = task.jacobian(KinematicState(tiago, q, frames))
        assert np.abs(J[:, 1:8]).max() > 1e-3  # the left arm moves the target
        h = 1e-6
        num = np.empty_like(J)
        for j in range(tiago.n):
            dq = np.zeros(tiago.n)
            dq[j] = h
            ep = task.error(KinematicState(tiago, q + dq, frames))
            em = task.error(KinematicState(tiago, q - dq, frames))
            num[:, j] = (ep - em) / (2 * h)
        np.testing.assert_allclose(J, num, atol=1e-7)


def test_a_hand_held_relative_to_the_other_follows_it(tiago: rd.Robot) -> None:
    """Move the left hand 10 cm; the right hand, held in the left's frame, keeps its
    relative pose (to 1 mm) while both move."""
    q = _tiago_q0()
    TL, TR = rd.frame_pose(tiago, q, HANDS[0]), rd.frame_pose(tiago, q, HANDS[1])
    rel = np.linalg.inv(TL) @ TR
    goal = TL.copy()
    goal[:3, 3] += [0.0, 0.0, 0.1]
    tasks: list[Task] = [FrameTask(HANDS[0], goal, gain=0.1),
                         FrameTask(HANDS[1], rel, gain=0.5, relative_to=HANDS[0]),
                         DampingTask(1e-4)]  # fmt: skip
    limits: list[Limit] = [JointPositionLimit(tiago), VelocityLimit(tiago)]
    worst = 0.0
    for _ in range(300):
        q = q + 0.01 * solve_ik(tiago, q, tasks, limits, dt=0.01)
        now = np.linalg.inv(rd.frame_pose(tiago, q, HANDS[0])) @ rd.frame_pose(tiago, q, HANDS[1])
        worst = max(worst, float(np.linalg.norm(now[:3, 3] - rel[:3, 3])))
    assert np.linalg.norm(rd.frame_pose(tiago, q, HANDS[0])[:3, 3] - goal[:3, 3]) < 1e-3
    assert worst < 1e-3, worst


def test_damping_and_posture_weights_per_joint(panda: rd.Robot) -> None:
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    lam = np.linspace(0.1, 0.7, 7)
    target = q + 0.1
    x = solve_ik(panda, q, [PostureTask(panda, target, gain=0.5, weight=lam),
                            DampingTask(lam)], dt=0.1, damping=0.0)  # fmt: skip
    # each joint alone: (w + w) x = w (0.5 / 0.1) (target - q)  ->  x = 2.5 (target - q)
    np.testing.assert_allclose(x, 2.5 * (target - q), rtol=1e-12)
    with pytest.raises(InputError, match="damping task: 3 weights for 7 joints"):
        solve_ik(panda, q, [DampingTask(np.ones(3))])
