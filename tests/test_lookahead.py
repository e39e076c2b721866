"""qp-lookahead: the posture term of the QP, the goal-posture IK, the plan, and the registry."""

from __future__ import annotations

import numpy as np
import pytest

import redundancy as rd
from redundancy.control import lookahead_kernels as LK
from redundancy.control import qp_kernels as QK
from redundancy.control.criteria import Manipulability
from redundancy.control.kinematic_step import KinematicStep
from redundancy.control.lookahead import LookaheadParameters, LookaheadQP
from redundancy.control.plan import BOX_QP
from redundancy.control.qp import QPLaw, QPParameters, QPProblem
from redundancy.control.reach import ReachSettings, reach
from redundancy.control.registry import CONTROLLERS, make_controller
from redundancy.errors import InputError
from redundancy.reaching import benchmark_robot, sample_trials


@pytest.fixture(scope="module")
def panda() -> rd.Robot:
    return benchmark_robot("panda")


def test_posture_term_is_the_stated_objective(panda: rd.Robot) -> None:
    """qp_velocity with the posture term = the QP library on the written-out objective."""
    rng = np.random.default_rng(3)
    n = 7
    q = np.array([2.5, -0.3, 0.2, -2.9, 0.1, 1.7, 0.3])  # joints 0 and 3 inside their dampers
    J = rng.normal(size=(6, n))
    nu = rng.normal(size=6)
    xi = rng.normal(size=n)
    q_goal = q + rng.normal(scale=0.5, size=n)
    lo, hi = np.asarray(panda.lower, float), np.asarray(panda.upper, float)
    vlim = np.asarray(panda.velocity_limits, float)
    beta0, kw, kp, lam, err = 1.0, 8.0, 4.0, 0.01, 0.7
    gains = QPParameters(damping=lam, gradient_gain=kw, task_weight=beta0)
    base = QK.pack_law(BOX_QP, gains.scalars(), lo, hi, vlim)
    law = QK.with_posture(base, kp, q_goal)
    qd = np.empty(n)
    rows = np.arange(6, dtype=np.int64)
    QK.qp_velocity(q, nu, J, rows, xi, np.zeros((6, n)), law, err, qd)
    # 1/2 b |J qd - nu|^2 + 1/2 lam |qd|^2 - kw xi'qd + 1/2 kp |qd - (q_g - q)|^2
    b = beta0 / err
    P = b * J.T @ J + (lam + kp) * np.eye(n)
    c = -(b * J.T @ nu + kw * xi + kp * (q_goal - q))
    lb, ub = np.empty(n), np.empty(n)
    QK.joint_bounds(q, base, lb, ub)
    assert ub[0] < vlim[0] and lb[3] > -vlim[3]  # the dampers are in the problem
    x = QPProblem(P, c, None, None, None, None, lb, ub).solve("quadprog")
    assert x is not None
    np.testing.assert_allclose(qd, x, atol=1e-8)
    # without the extension the law is the plain QP
    QK.qp_velocity(q, nu, J, rows, xi, np.zeros((6, n)), base, err, qd)
    x0 = QPProblem(P - kp * np.eye(n), c + kp * (q_goal - q), None, None, None, None, lb,
                   ub).solve("quadprog")  # fmt: skip
    assert x0 is not None
    np.testing.assert_allclose(qd, x0, atol=1e-8)


def test_goal_posture_reaches_the_pose_inside_the_margins(panda: rd.Robot) -> None:
    ctrl = LookaheadQP(panda)
    starts, goals, poses = sample_trials(panda, 5, 21)
    margin = ctrl.params.ik_margin
    for q0, pose in zip(starts, poses, strict=True):
        qg = ctrl.goal_posture(q0, pose)
        assert qg is not None
        assert np.all(qg >= panda.lower + margin - 1e-12)
        assert np.all(qg <= panda.upper - margin + 1e-12)
        T = rd.tool_pose(panda, qg)
        assert np.abs(T - pose).max() < 1e-3
    # the path score is the mean of w at the stated points
    q0, qg = starts[0], goals[0]
    k = KinematicStep(panda, Manipulability())  # path_w's own buffers
    got = LK.path_w(q0, qg, poses[0], k.floats, k.ints, k.scratch, 5, 0.0)
    want = np.mean([rd.manipulability(panda, q0 + a * (qg - q0)) for a in np.linspace(0, 1, 5)])
    assert got == pytest.approx(want, rel=1e-12)


def test_the_plan_keeps_the_reactive_law_when_it_arrives(panda: rd.Robot) -> None:
    starts, _, poses = sample_trials(panda, 40, 1)
    ctrl = LookaheadQP(panda)
    reactive = QPLaw(panda, None, ctrl.params.reactive)
    kinds = []
    for i in range(40):
        res = reach(ctrl, starts[i], poses[i])
        kinds.append(ctrl.planned)
        assert res.plan_time > 0
        if ctrl.planned == "reactive":
            assert ctrl.goal_posture_planned is None
            other = reach(reactive, starts[i], poses[i])
            assert other.arrived and res.steps == other.steps
            np.testing.assert_array_equal(res.w, other.w)
        else:
            # the reactive law would not have arrived; the posture plan does, inside the limits
            assert not reach(reactive, starts[i], poses[i]).arrived
            assert res.arrived and res.within_limits
            assert ctrl.goal_posture_planned is not None
    assert 0 < kinds.count("posture") < 40
    assert reach(reactive, starts[0], poses[0]).plan_time == 0.0


def test_without_a_plan_for_the_pose_a_step_is_the_reactive_law(panda: rd.Robot) -> None:
    starts, _, poses = sample_trials(panda, 8, 1)
    ctrl = LookaheadQP(panda)
    reactive = QPLaw(panda, None, ctrl.params.reactive)
    nu = np.array([0.05, -0.02, 0.03, 0.1, 0.0, -0.1])
    for i in (5, 7):  # trials whose plan is a goal posture
        ctrl.prepare(starts[i], poses[i], ReachSettings())
        assert ctrl.planned == "posture"
        plan = ctrl.plan
        ctrl.prepare(starts[i] + 0.1, poses[i], ReachSettings())  # the same goal: kept
        assert ctrl.plan is plan
        planned = ctrl.step(starts[i], poses[i], nu).copy()
        other_pose = poses[i].copy()
        other_pose[0, 3] += 0.01
        free = ctrl.step(starts[i], other_pose, nu).copy()
        np.testing.assert_allclose(free, reactive.step(starts[i], other_pose, nu), atol=1e-12)
        assert np.abs(planned - free).max() > 1e-3


def test_registry_and_simulation(panda: rd.Robot) -> None:
    assert "plans ahead" in CONTROLLERS["qp-lookahead"]
    assert "MMC" in CONTROLLERS["mmc"]
    ctrl = make_controller("qp-lookahead", panda)
    assert isinstance(ctrl, LookaheadQP) and ctrl.plans_ahead and ctrl.name == "qp-lookahead"
    from redundancy.simulation.simulator import simulate
    from redundancy.simulation.trajectory import Line

    q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    res = simulate(ctrl, Line(velocity=(0.0, 0.05, 0.0)), q0, duration=1.0, dt=0.01)
    assert res.completed and res.tracking_error.max() < 1e-3
    with pytest.raises(InputError, match="must be a number"):
        LookaheadParameters(posture_gain=-1.0)
    # a planar arm without joint limits and a 2-row task: both laws build, step and reach
    # (the gains are the Panda's: on this arm w's gradient outweighs the task, and
    # qp-manipulability and mmc miss this goal too)
    arm = rd.get_model("yoshikawa-fig3")
    q0 = np.array([0.3, 0.9, 0.8])
    goal = rd.tool_pose(arm, np.array([0.8, 0.5, -0.4]))
    for name in ("qp-lookahead", "mmc"):
        law = make_controller(name, arm)
        qd = law.velocity(q0, rd.control.Reference.hold(goal))
        assert qd.shape == (3,) and np.all(np.isfinite(qd))
        res = reach(law, q0, goal)
        assert res.outcome in ("arrived", "missed") and np.all(np.isfinite(res.path)), name
