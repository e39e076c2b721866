"""Strict priorities (issue 21): rd.tasks.solve_hierarchy, by lexicographic QPs and by
null-space projection.

The bar of the issue: three levels, with level 2 made singular: level 1 is exact; level
2 is exact where compatible (and otherwise the least-squares optimum over what level 1
leaves); level 3 gets only what is left. The two methods agree on equality-only
problems to 1e-9. Each level's optimum is checked against an independent computation
(least squares over an explicit null-space basis; with limits, qpsolvers' QP with the
higher levels as equality constraints).
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import redundancy as rd
from redundancy.errors import InputError, NumericalError
from redundancy.models.urdf import load_urdf
from redundancy.tasks import (
    DampingTask,
    FrameTask,
    JointPositionLimit,
    KinematicState,
    Limit,
    ManipulabilityTask,
    PostureTask,
    Task,
    VelocityLimit,
    solve_hierarchy,
)
from robot_data import erd_urdf

TIAGO = "tiago_description/robots/tiago_dual.urdf"
HANDS = ("arm_left_tool_link", "arm_right_tool_link")
ARM = [0.2, 0.3, -0.4, 1.5, 0.3, 0.2, 0.1]
Q_PANDA = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
DT = 0.01


class Linear(Task):
    """A task with a fixed Jacobian J (k, n) and error e (k,): rows A = J, b = -(gain/dt) e."""

    def __init__(self, J: np.ndarray, e: np.ndarray, gain: float = 1.0) -> None:
        self.J, self.e, self.gain = J, e, gain

    def error(self, state: KinematicState) -> np.ndarray:
        return self.e

    def jacobian(self, state: KinematicState) -> np.ndarray:
        return self.J


@pytest.fixture(scope="module")
def panda() -> rd.Robot:
    return rd.get_model("panda")


@pytest.fixture(scope="module")
def tiago() -> rd.Robot:
    return load_urdf(erd_urdf(TIAGO), tips=list(HANDS), collision=False)


def _of_rank(rng: np.random.Generator, m: int, r: int, n: int) -> np.ndarray:
    """A random (m, n) matrix of rank r, singular values in [0.3, 3]."""
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (U[:, :r] * rng.uniform(0.3, 3.0, size=r)) @ V[:, :r].T


def _null(A: np.ndarray) -> np.ndarray:
    """An orthonormal basis (n, n - rank) of the null space of A."""
    _, s, Vt = np.linalg.svd(A)
    r = int(np.count_nonzero(s > 1e-10 * s[0])) if s.size else 0
    return Vt[r:].T


def _rows(task: Linear) -> tuple[np.ndarray, np.ndarray]:
    return task.J, -(task.gain / DT) * task.e


def _lstsq_over(A: np.ndarray, b: np.ndarray, x0: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """argmin |A (x0 + Z z) - b| (min |z|): the optimum of a level over x0 + span Z."""
    z = np.linalg.lstsq(A @ Z, b - A @ x0, rcond=None)[0]
    return x0 + Z @ z


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(seed=st.integers(0, 2**32 - 1), m1=st.integers(1, 3), m2=st.integers(2, 4),
       m3=st.integers(1, 5), compatible=st.booleans(), damped=st.booleans())  # fmt: skip
def test_three_levels_with_a_singular_second(
    panda: rd.Robot, seed: int, m1: int, m2: int, m3: int, compatible: bool, damped: bool
) -> None:
    rng = np.random.default_rng(seed)
    n = panda.n
    J1 = _of_rank(rng, m1, m1, n)
    J2 = _of_rank(rng, m2, m2 - 1, n)  # level 2 is singular: one row too many
    J3 = _of_rank(rng, m3, m3, n)
    t1 = Linear(J1, rng.normal(size=m1))
    N1 = _null(J1)
    x1 = np.linalg.lstsq(J1, _rows(t1)[1], rcond=None)[0]
    if compatible:
        # a level-2 target that some x keeping level 1 meets exactly
        b2 = J2 @ (x1 + N1 @ rng.normal(size=N1.shape[1]))
        e2 = -b2 * DT
    else:
        e2 = rng.normal(size=m2)
    t2 = Linear(J2, e2)
    t3 = Linear(J3, rng.normal(size=m3), gain=0.5)
    levels = [[t1], [t2], [t3]]
    damping = 1e-3 if damped else 0.0
    x_qp = solve_hierarchy(panda, Q_PANDA, levels, dt=DT, method="qp", damping=damping)
    x_ns = solve_hierarchy(panda, Q_PANDA, levels, dt=DT, method="nullspace", damping=damping)
    # a projected level can be ill-conditioned (an algorithmic singularity): x may be large
    scale = max(1.0, float(np.abs(x_ns).max()))
    np.testing.assert_allclose(x_qp, x_ns, rtol=0, atol=1e-9 * scale)
    # inside limits far from binding, the QP solver runs every level: the same answer
    wide = VelocityLimit(panda, 1e6)
    x_lim = solve_hierarchy(panda, Q_PANDA, levels, [wide], dt=DT, damping=damping)
    np.testing.assert_allclose(x_lim, x_ns, rtol=0, atol=1e-9 * scale)
    if damped:
        return
    A1, b1 = _rows(t1)
    A2, b2 = _rows(t2)
    A3, b3 = _rows(t3)
    for x in (x_qp, x_ns):
        # level 1 is exact
        np.testing.assert_allclose(A1 @ x, b1, rtol=0, atol=1e-9 * max(scale, np.abs(b1).max()))
        # level 2: the optimum over what level 1 leaves, exact where compatible
        x2 = _lstsq_over(A2, b2, x1, N1)
        res2 = np.linalg.norm(A2 @ x - b2)
        assert res2 == pytest.approx(np.linalg.norm(A2 @ x2 - b2), abs=1e-8 * scale)
        if compatible:
            assert res2 < 1e-8 * scale
        else:
            assert res2 > 1e-3  # a random target of a rank-deficient level is not met
        # level 3 gets only what is left: levels 1 and 2 as without it
        np.testing.assert_allclose(A2 @ x, A2 @ x2, rtol=0, atol=1e-8 * scale)
        N12 = _null(np.concatenate([A1, A2]))
        x3 = _lstsq_over(A3, b3, x2, N12)
        assert np.linalg.norm(A3 @ x - b3) == pytest.approx(np.linalg.norm(A3 @ x3 - b3),
                                                           abs=1e-8 * scale)  # fmt: skip
        # and what the three levels leave free is not used: the smallest |x|
        np.testing.assert_allclose(
            _null(np.concatenate([A1, A2, A3])).T @ x, 0.0, atol=1e-9 * scale
        )


def _qp_value(
    A: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray,
    Aeq: np.ndarray | None = None, beq: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:  # fmt: skip
    """min |A x - b|^2 s.t. lb <= x <= ub and Aeq x = beq, by qpsolvers (one QP)."""
    n = A.shape[1]
    x = qpsolvers.solve_qp(A.T @ A + 1e-10 * np.eye(n), -A.T @ b, None, None, Aeq, beq, lb, ub,
                           solver="quadprog")  # fmt: skip
    assert x is not None
    return float(np.linalg.norm(A @ x - b) ** 2), x


def _kkt_residual(
    g: np.ndarray, x: np.ndarray, vmax: np.ndarray, Z: np.ndarray, slack: float = 1e-7
) -> float:
    """How far x is from optimal for a cost of gradient g over x + span Z under
    |x| <= vmax: min over mu >= 0 of |Z^T (g + G_act^T mu)|, relative to |g| (KKT, by
    NNLS)."""
    from scipy.optimize import nnls

    n = x.shape[0]
    rows = [np.eye(n)[i] for i in range(n) if x[i] >= vmax[i] - slack]
    rows += [-np.eye(n)[i] for i in range(n) if x[i] <= -vmax[i] + slack]
    ref = max(1.0, float(np.linalg.norm(g)))
    if not rows:
        return float(np.linalg.norm(Z.T @ g)) / ref
    Ga = np.array(rows)
    _, res = nnls(Z.T @ Ga.T, -(Z.T @ g))
    return float(res) / ref


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(seed=st.integers(0, 2**32 - 1))
def test_lexicographic_optimum_under_limits(panda: rd.Robot, seed: int) -> None:
    """With velocity bounds that bind: the bounds hold; level 1 reaches the optimum of one
    QP over the bounds (qpsolvers, independently); and each level meets the optimality
    (KKT) conditions of its cost over what the levels above leave (an explicit null-space
    basis of their rows, the singular level 2 by its row space), with multipliers >= 0
    on the active bounds. (A QP holding the levels above as equalities is no reference
    here: with two bounds active in the two directions left to level 3, easing the
    bounds by 1e-8 changes its optimum by 1e-3.)"""
    rng = np.random.default_rng(seed)
    n = panda.n
    J1 = _of_rank(rng, 3, 3, n)
    J2 = _of_rank(rng, 3, 2, n)  # singular
    J3 = _of_rank(rng, 4, 4, n)
    t1 = Linear(J1, rng.normal(scale=0.01, size=3))
    t2 = Linear(J2, rng.normal(scale=0.05, size=3))
    t3 = Linear(J3, rng.normal(scale=0.05, size=4))
    vmax = rng.uniform(0.5, 2.0, size=n)
    x = solve_hierarchy(panda, Q_PANDA, [[t1], [t2], [t3]], [VelocityLimit(panda, vmax)], dt=DT)
    assert np.all(np.abs(x) <= vmax + 1e-9)
    A1, b1 = _rows(t1)
    A2, b2 = _rows(t2)
    A3, b3 = _rows(t3)
    f1, _ = _qp_value(A1, b1, -vmax, vmax)
    assert float(np.linalg.norm(A1 @ x - b1) ** 2) == pytest.approx(f1, abs=1e-7 * (1 + f1))
    R2 = np.linalg.svd(A2)[2][:2]  # level 2's row space (rank 2)
    Z3 = _null(np.concatenate([A1, R2]))
    for A, b, Z in ((A1, b1, np.eye(n)), (A2, b2, _null(A1)), (A3, b3, Z3)):
        assert _kkt_residual(A.T @ (A @ x - b), x, vmax, Z) < 1e-5


def _tiago_q() -> np.ndarray:
    return np.array([0.2, *ARM, *ARM])


@settings(
    max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(seed=st.integers(0, 2**32 - 1))
def test_real_frames_panda_qp_equals_nullspace(panda: rd.Robot, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = panda.lower + (0.2 + 0.6 * rng.random(panda.n)) * (panda.upper - panda.lower)
    T = rd.frame_pose(panda, q, "tool").copy()
    T[:3, 3] += rng.normal(scale=0.05, size=3)
    levels = [FrameTask("tool", T, mask="position", gain=0.5),
              FrameTask("tool", T, mask="rx,ry,rz", gain=0.5),
              PostureTask(panda, np.zeros(panda.n), gain=0.1)]  # fmt: skip
    x_qp = solve_hierarchy(panda, q, levels, dt=DT)
    x_ns = solve_hierarchy(panda, q, levels, dt=DT, method="nullspace")
    np.testing.assert_allclose(x_qp, x_ns, rtol=0, atol=1e-9 * max(1.0, np.abs(x_ns).max()))
    # level 1 exact: the tool's linear velocity removes half the position error per step
    J = rd.frame_jacobian(panda, q, "tool")
    err = rd.frame_pose(panda, q, "tool")[:3, 3] - T[:3, 3]
    np.testing.assert_allclose(J[:3] @ x_qp, -0.5 / DT * err, atol=1e-9)


def test_real_frames_tiago_dual_two_hands_by_priority(tiago: rd.Robot) -> None:
    """Left hand's pose first, right hand's position second, posture third: both methods
    agree; the left hand is exact, and the right hand, if it cannot be met, does not
    move the left."""
    q = _tiago_q()
    left = rd.frame_pose(tiago, q, HANDS[0]).copy()
    left[:3, 3] += [0.02, 0.0, 0.01]
    right = rd.frame_pose(tiago, q, HANDS[1])[:3, 3] + [0.05, -0.05, 0.02]
    levels = [[FrameTask(HANDS[0], left, gain=0.5)],
              [FrameTask(HANDS[1], right, mask="position", gain=0.5)],
              [PostureTask(tiago, q, gain=0.1)]]  # fmt: skip
    x_qp = solve_hierarchy(tiago, q, levels, dt=DT)
    x_ns = solve_hierarchy(tiago, q, levels, dt=DT, method="nullspace")
    np.testing.assert_allclose(x_qp, x_ns, rtol=0, atol=1e-9 * max(1.0, np.abs(x_ns).max()))
    s = KinematicState(tiago, q, list(HANDS))
    lt = levels[0][0]
    np.testing.assert_allclose(lt.jacobian(s) @ x_qp, -0.5 / DT * lt.error(s), atol=1e-9)
    rt = levels[1][0]
    np.testing.assert_allclose(rt.jacobian(s) @ x_qp, -0.5 / DT * rt.error(s), atol=1e-8)
    # under the joint and velocity limits the left hand stays exact when it can be
    lim = [JointPositionLimit(tiago), VelocityLimit(tiago)]
    small = [[FrameTask(HANDS[0], left, gain=0.05)], *levels[1:]]
    x = solve_hierarchy(tiago, q, small, lim, dt=DT)
    np.testing.assert_allclose(small[0][0].jacobian(s) @ x, -0.05 / DT * small[0][0].error(s),
                               atol=1e-7)  # fmt: skip
    assert np.all(np.abs(x) <= tiago.velocity_limits + 1e-9)


def test_a_criterion_last_level_keeps_the_levels_above(tiago: rd.Robot) -> None:
    """Manipulability of both hands (with a damping) below two frame tasks: the frame
    tasks are met as without it, and w of the stack does not fall."""
    q = _tiago_q()
    left = rd.frame_pose(tiago, q, HANDS[0])[:3, 3]
    right = rd.frame_pose(tiago, q, HANDS[1])[:3, 3] + [0.0, 0.0, 0.03]
    top = [FrameTask(HANDS[0], left, mask="position", gain=0.5),
           FrameTask(HANDS[1], right, mask="position", gain=0.5)]  # fmt: skip
    stack = [(HANDS[0], "position"), (HANDS[1], "position")]
    with_w = solve_hierarchy(tiago, q, [top, [ManipulabilityTask(stack, weight=1.0),
                                              DampingTask(1.0)]], dt=DT)  # fmt: skip
    without = solve_hierarchy(tiago, q, [top], dt=DT)
    s = KinematicState(tiago, q, list(HANDS))
    for t in top:
        np.testing.assert_allclose(t.jacobian(s) @ with_w, t.jacobian(s) @ without, atol=1e-9)
    _, grad = rd.stack_manipulability_and_gradient(tiago, q, stack)
    # the null-space motion climbs w: its rate is grad . (x - x_min_norm) > 0
    assert grad @ (with_w - without) > 0
    assert not np.allclose(with_w, without)


def test_hierarchy_refuses_what_it_cannot_solve(panda: rd.Robot) -> None:
    t = Linear(np.eye(3, 7), np.ones(3))
    with pytest.raises(InputError, match="unknown hierarchy method"):
        solve_hierarchy(panda, Q_PANDA, [[t]], method="stack")
    with pytest.raises(InputError, match="non-empty list of levels"):
        solve_hierarchy(panda, Q_PANDA, [])
    with pytest.raises(InputError, match="level 2 must be"):
        solve_hierarchy(panda, Q_PANDA, [[t], []])
    with pytest.raises(InputError, match="level 1: tasks must be Task"):
        solve_hierarchy(panda, Q_PANDA, [[t, "posture"]])  # type: ignore[list-item]
    with pytest.raises(InputError, match="takes no limits"):
        solve_hierarchy(panda, Q_PANDA, [[t]], [VelocityLimit(panda)], method="nullspace")
    with pytest.raises(InputError, match="criterion"):
        solve_hierarchy(panda, Q_PANDA, [[t], [ManipulabilityTask("tool")]], method="nullspace")
    with pytest.raises(InputError, match="damping"):
        solve_hierarchy(panda, Q_PANDA, [[t]], damping=-1.0)
    with pytest.raises(InputError, match="rank_tolerance"):
        solve_hierarchy(panda, Q_PANDA, [[t]], rank_tolerance=0.0)
    with pytest.raises(InputError, match="dt"):
        solve_hierarchy(panda, Q_PANDA, [[t]], dt=0.0)
    with pytest.raises(InputError, match="not installed"):
        solve_hierarchy(panda, Q_PANDA, [[t]], solver="nope")
    with pytest.raises(InputError, match="Jacobian has shape"):
        solve_hierarchy(panda, Q_PANDA, [[Linear(np.eye(3, 6), np.ones(3))]])

    class Contradiction(Limit):
        """x_1 <= -1 and -x_1 <= -1: no q_dot meets both."""

        def constraint(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
            G = np.zeros((2, state.n))
            G[0, 0], G[1, 0] = 1.0, -1.0
            return G, -np.ones(2)

    with pytest.raises(NumericalError, match="level 1"):
        solve_hierarchy(panda, Q_PANDA, [[t]], [Contradiction()])


def test_a_moving_target_is_met_with_its_feedforward(tiago: rd.Robot) -> None:
    """A FrameTrackTask at level 1 is the residual J x + (alpha/dt) e - f: met exactly by
    both methods, with the posture below it."""
    from redundancy.tasks import FrameTrackTask

    q = _tiago_q()
    T = rd.frame_pose(tiago, q, HANDS[1]).copy()
    T[:3, 3] += [0.01, 0.0, -0.01]
    track = FrameTrackTask(HANDS[1], T, [0.05, 0.0, 0.02, 0.0, 0.1, 0.0], gain=0.2)
    levels = [[track], [PostureTask(tiago, q, gain=0.1)]]
    x_qp = solve_hierarchy(tiago, q, levels, dt=DT)
    x_ns = solve_hierarchy(tiago, q, levels, dt=DT, method="nullspace")
    np.testing.assert_allclose(x_qp, x_ns, rtol=0, atol=1e-9 * max(1.0, np.abs(x_ns).max()))
    s = KinematicState(tiago, q, [HANDS[1]])
    np.testing.assert_allclose(track.jacobian(s) @ x_qp,
                               -0.2 / DT * track.error(s) + track.feedforward(s), atol=1e-9)  # fmt: skip


def test_an_unbounded_criterion_level_is_refused(panda: rd.Robot) -> None:
    """w alone has no curvature: with nothing to bound it the step is refused; with a
    damping in the level, or velocity limits, it is solved."""
    t = Linear(np.eye(3, 7), 1e-3 * np.ones(3))  # 0.1 rad/s: inside the limits
    w = ManipulabilityTask("tool")
    with pytest.raises(InputError, match="add a DampingTask"):
        solve_hierarchy(panda, Q_PANDA, [[t], [w]])
    x = solve_hierarchy(panda, Q_PANDA, [[t], [w, DampingTask(1.0)]])
    x_lim = solve_hierarchy(panda, Q_PANDA, [[t], [w]], [VelocityLimit(panda)])
    for v in (x, x_lim):
        np.testing.assert_allclose(v[:3], -1e-3 * np.ones(3) / DT, atol=1e-9)  # level 1 exact
    assert np.all(np.abs(x_lim) <= panda.velocity_limits + 1e-9)
