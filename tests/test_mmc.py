"""MMC (Haviland & Corke 2020): the QP, its solution's optimality, and the benchmark figures."""

from __future__ import annotations

import numpy as np
import pytest

import redundancy as rd
from redundancy.control import qp_kernels as QK
from redundancy.control.mmc import MMC, MMCParameters, mmc_problem
from redundancy.control.qp import solve_box_qp
from redundancy.control.reach import reach
from redundancy.errors import InputError, NumericalError
from redundancy.reaching import benchmark_robot

P0 = MMCParameters()


def hand_built() -> tuple[np.ndarray, ...]:
    """A 7-joint instance with joint 0 inside its upper damper, joint 3 inside its lower one."""
    J = np.array([
        [0.3, -0.1, 0.2, 0.0, 0.1, 0.05, 0.0],
        [0.1, 0.4, -0.2, 0.3, 0.0, 0.1, 0.02],
        [0.0, 0.2, 0.1, -0.3, 0.2, 0.0, 0.1],
        [0.0, 1.0, 0.0, -1.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.3],
        [1.0, 0.0, 0.2, 0.0, 0.3, 0.1, 1.0],
    ])  # fmt: skip
    nu = np.array([0.4, -0.2, 0.3, 0.5, -0.4, 0.6])
    grad = np.array([0.5, -0.05, 0.01, -0.5, 0.0, -0.02, 0.04])  # pushes joints 0, 3 to limits
    lower = np.full(7, -2.0)
    upper = np.full(7, 2.0)
    q = np.array([1.7, 0.0, 0.3, -1.85, 0.2, -0.1, 0.5])  # 0.3 rad and 0.15 rad from a limit
    return J, nu, grad, q, lower, upper


def test_hand_built_instance_meets_the_kkt_conditions() -> None:
    import qpsolvers

    J, nu, grad, q, lower, upper = hand_built()
    e = 1.3
    pb = mmc_problem(J, nu, grad, q, lower, upper, e, P0)
    # the problem is the published one
    n = 7
    assert np.allclose(pb.P[:n, :n], 0.01 * np.eye(n)) and np.allclose(pb.P[n:, n:], np.eye(6) / e)
    assert np.allclose(pb.c, np.r_[-grad, np.zeros(6)]) and np.allclose(pb.A, np.c_[J, np.eye(6)])
    assert pb.ub[0] == pytest.approx((0.3 - 0.05) / 0.85)
    assert pb.lb[3] == pytest.approx(-(0.15 - 0.05) / 0.85)
    assert np.isinf(np.r_[pb.lb[[0, 1, 2, 4, 5, 6]], pb.ub[1:], pb.lb[n:]]).all()
    for solver in ("daqp", "quadprog"):
        sol = qpsolvers.solve_problem(
            qpsolvers.Problem(pb.P, pb.c, None, None, pb.A, pb.b, pb.lb, pb.ub), solver=solver
        )
        x, y, z = sol.x, sol.y, sol.z_box
        assert sol.found
        # stationarity, primal and dual feasibility, complementary slackness (z > 0 at ub,
        # z < 0 at lb in qpsolvers' convention)
        r = pb.P @ x + pb.c + pb.A.T @ y + z
        assert np.abs(r).max() < 1e-8
        assert np.abs(pb.A @ x - pb.b).max() < 1e-8
        assert np.all(x <= pb.ub + 1e-8) and np.all(x >= pb.lb - 1e-8)
        upper_active = np.clip(z, 0, None)
        lower_active = np.clip(-z, 0, None)
        assert np.abs(upper_active * np.nan_to_num(pb.ub - x, posinf=1.0)).max() < 1e-8
        assert np.abs(lower_active * np.nan_to_num(x - pb.lb, posinf=1.0)).max() < 1e-8
        assert z[0] > 0.1 and z[3] < -0.1  # both dampers bind: the inequalities are exercised
        np.testing.assert_allclose(pb.solve(solver), x, atol=1e-9)
        # the objective is not improved by a feasible step along the null space of [J I]
        N = np.linalg.svd(pb.A)[2][6:]
        for d in N:
            d = d.copy()
            d[[0, 3]] = 0.0  # keep the active bounds
            d -= np.linalg.pinv(pb.A) @ (pb.A @ d)
            if abs(d[0]) < 1e-12 and abs(d[3]) < 1e-12:
                assert pb.objective(x + 1e-3 * d) >= pb.objective(x) - 1e-12


def test_eliminating_the_slack_gives_the_same_step() -> None:
    J, nu, grad, q, lower, upper = hand_built()
    for e in (2.0, 0.3):
        pb = mmc_problem(J, nu, grad, q, lower, upper, e, P0)
        x = pb.solve()
        assert x is not None
        # delta = nu - J q_dot: min 1/2 q_dot'(lambda I + J'J/e) q_dot - (J'nu/e + dw/dq)'q_dot
        H = 0.01 * np.eye(7) + J.T @ J / e
        f = -(J.T @ nu / e + grad)
        qd = solve_box_qp(H, f, np.maximum(pb.lb[:7], -1e6), np.minimum(pb.ub[:7], 1e6))
        np.testing.assert_allclose(x[:7], qd, atol=1e-9)
        np.testing.assert_allclose(x[7:], nu - J @ x[:7], atol=1e-9)  # delta is the slack
    # far from every limit no damper is active: the closed form
    q_mid = np.zeros(7)
    x = mmc_problem(J, nu, grad, q_mid, lower, upper, 2.0, P0).solve()
    H = 0.01 * np.eye(7) + J.T @ J / 2.0
    assert x is not None
    np.testing.assert_allclose(x[:7], np.linalg.solve(H, J.T @ nu / 2.0 + grad), atol=1e-9)


def test_bad_gains_and_an_infeasible_step() -> None:
    with pytest.raises(InputError, match="stop < influence"):
        MMCParameters(influence=0.05, stop=0.05)
    J, nu, grad, _, _, _ = hand_built()
    # a joint range narrower than 2 rho_s: both dampers demand motion away, no solution
    lower, upper = np.full(7, -2.0), np.full(7, 2.0)
    lower[2], upper[2] = -0.02, 0.02
    q = np.zeros(7)
    assert mmc_problem(J, nu, grad, q, lower, upper, 1.0, P0).solve() is None


def test_controller_step_is_the_qp_of_its_state() -> None:
    panda = benchmark_robot("panda")
    ctrl = MMC(panda)
    q = np.array([0.1, -0.3, 0.2, -2.0, 0.1, 1.7, 0.3])
    goal = rd.tool_pose(panda, q + 0.2)
    nu = np.array([0.05, -0.02, 0.03, 0.1, 0.0, -0.1])
    qd = ctrl.step(q, goal, nu).copy()
    J = rd.jacobian(panda, q)
    grad = rd.manipulability_gradient(panda, q)
    e6 = np.empty(6)
    QK.servo_error(rd.tool_pose(panda, q), goal, e6)
    e = float(np.abs(e6).sum())
    x = mmc_problem(J, nu, grad, q, panda.lower, panda.upper, e, P0).solve()
    assert x is not None
    np.testing.assert_allclose(qd, x[:7], atol=1e-9)
    np.testing.assert_allclose(J @ x[:7] + x[7:], nu, atol=1e-9)
    assert ctrl.slack == pytest.approx(np.linalg.norm(x[7:]))
    assert ctrl.info.w == pytest.approx(rd.manipulability(panda, q))
    # the position task: a 3-row slack, the dampers unchanged
    arm = rd.get_model("panda", task="position")
    pos = MMC(arm)
    qd = pos.step(q, goal, nu).copy()
    x = pos.problem(q, goal, nu).solve()
    assert x is not None and x.shape == (10,)
    np.testing.assert_allclose(qd, x[:7], atol=1e-12)
    np.testing.assert_allclose(rd.jacobian(arm, q) @ x[:7] + x[7:], nu[:3], atol=1e-9)


@pytest.mark.slow
def test_mmc_on_seed_0_gives_the_independent_harness_figures() -> None:
    """89.7 % arrived, 0 failed, mean w 0.0943 (harness: numpy + Pinocchio, quadprog)."""
    from redundancy.reaching import reaching_benchmark

    res = reaching_benchmark("panda", trials=2000, seed=0, controllers=["rrmc", "park", "mmc"])
    mmc = res.controllers["mmc"]
    assert mmc.arrived == pytest.approx(0.897, abs=0.01)
    assert mmc.failed == 0.0
    assert mmc.mean_w == pytest.approx(0.0943, rel=0.02)


def test_a_failed_solve_is_a_failed_reach() -> None:
    panda = benchmark_robot("panda")
    from dataclasses import replace

    joints = list(panda.joints)
    joints[2] = replace(joints[2], lower=-0.02, upper=0.02)  # narrower than 2 rho_s
    narrow = replace(panda, joints=tuple(joints))
    ctrl = MMC(narrow)
    q0 = np.array([0.1, -0.3, 0.0, -2.0, 0.1, 1.7, 0.3])
    with pytest.raises(NumericalError, match="no solution"):
        ctrl.step(q0, rd.tool_pose(narrow, q0 + 0.1), np.full(6, 0.1))
    res = reach(ctrl, q0, rd.tool_pose(narrow, q0 + 0.1))
    assert res.outcome == "failed" and res.steps == 0
