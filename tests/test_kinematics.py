"""Forward kinematics, Jacobian and Hessian against finite differences and identities."""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import redundancy as rd
from conftest import central_difference, random_robot
from redundancy.kinematics.views import view2, view2_readonly, view3, view3_readonly
from redundancy.transforms import is_rigid

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


def _angular_velocity_columns(robot: rd.Robot, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """omega_i from (dR/dq_i) R^T, by central differences."""
    R = rd.tool_pose(robot, q)[:3, :3]
    cols = []
    for i in range(q.size):
        e = np.zeros_like(q)
        e[i] = h
        dR = (rd.tool_pose(robot, q + e)[:3, :3] - rd.tool_pose(robot, q - e)[:3, :3]) / (2 * h)
        W = dR @ R.T
        cols.append([W[2, 1], W[0, 2], W[1, 0]])
    return np.array(cols).T


@settings(max_examples=60, deadline=None)
@given(seed=SEEDS)
def test_jacobian_matches_finite_differences(seed: int) -> None:
    robot = random_robot(seed)
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, robot.n)
    J = rd.jacobian(robot, q, full=True)
    Jv = central_difference(lambda x: rd.tool_pose(robot, x)[:3, 3], q)
    np.testing.assert_allclose(J[:3], Jv, atol=1e-7)
    np.testing.assert_allclose(J[3:], _angular_velocity_columns(robot, q), atol=1e-7)
    np.testing.assert_array_equal(rd.jacobian(robot, q), J[list(robot.task.rows)])


@settings(max_examples=60, deadline=None)
@given(seed=SEEDS)
def test_hessian_matches_finite_differences(seed: int) -> None:
    robot = random_robot(seed)
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, robot.n)
    H = rd.hessian(robot, q, full=True)
    fd = central_difference(lambda x: rd.jacobian(robot, x, full=True), q)  # (6, n, n_l)
    np.testing.assert_allclose(H, np.moveaxis(fd, -1, 0), atol=1e-7)
    # the linear part is a second derivative of position: symmetric in (i, l)
    np.testing.assert_allclose(H[:, :3, :], np.transpose(H[:, :3, :], (2, 1, 0)), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(seed=SEEDS)
def test_gradient_matches_finite_differences_every_task_and_tool(seed: int) -> None:
    robot = random_robot(seed)
    q = np.random.default_rng(seed + 1).uniform(-np.pi, np.pi, robot.n)
    s = rd.singular_values(robot, q)
    if s[-1] < 1e-3 * s[0]:
        return  # too close to a singularity for finite differences to be an oracle
    w, g = rd.manipulability_and_gradient(robot, q)
    # h = 1e-5 balances truncation against the rounding of w, which grows with cond(J)^2
    fd = central_difference(lambda x: rd.manipulability(robot, x), q, h=1e-5)
    np.testing.assert_allclose(g, fd, atol=1e-7 * max(1.0, w), rtol=1e-5)
    np.testing.assert_allclose(w, np.prod(s), rtol=1e-10)


def test_position_task_with_tool_offset_gradient() -> None:
    """The case peers get wrong: position-only task, tool point off the last axis."""
    panda = rd.get_model("panda")
    offset = np.eye(4)
    offset[:3, 3] = (0.05, -0.03, 0.2)
    robot = panda.with_tool(panda.tool @ offset).with_task("position")
    q = np.array([0.3, -0.4, 0.2, -1.9, 0.1, 1.7, 0.6])
    g = rd.manipulability_gradient(robot, q)
    fd = central_difference(lambda x: rd.manipulability(robot, x), q)
    np.testing.assert_allclose(g, fd, atol=1e-9)
    # the last joint moves the tool point when it is off-axis, so its gradient is not zero
    assert abs(g[6]) > 1e-4


def test_pose_gradient_vanishes_for_first_and_last_joint() -> None:
    """For the 6-D task, w is invariant to joint 1 (vertical base axis) and the last joint."""
    rng = np.random.default_rng(3)
    for name in ("panda", "iiwa14"):
        robot = rd.get_model(name)
        for _ in range(10):
            q = rng.uniform(robot.lower * 0.8, robot.upper * 0.8)
            g = rd.manipulability_gradient(robot, q)
            assert abs(g[0]) < 1e-12 and abs(g[-1]) < 1e-12
            assert np.max(np.abs(g[1:-1])) > 1e-4


def test_prismatic_only_chain_has_constant_jacobian() -> None:
    joints = tuple(
        rd.Joint(name=f"p{i}", type=rd.JointType.PRISMATIC, axis=ax)
        for i, ax in enumerate(np.eye(3))
    )
    robot = rd.Robot(name="cartesian", joints=joints, task=rd.Task.parse("position"))
    q = np.array([0.1, -0.2, 0.3])
    np.testing.assert_allclose(rd.tool_pose(robot, q)[:3, 3], q)
    np.testing.assert_allclose(rd.jacobian(robot, q), np.eye(3))
    np.testing.assert_allclose(rd.hessian(robot, q), 0.0)
    assert rd.manipulability(robot, q) == pytest.approx(1.0)
    np.testing.assert_allclose(rd.manipulability_gradient(robot, q), 0.0)


@pytest.mark.slow
def test_frames_are_rigid_and_batch_matches_single(rng: np.random.Generator) -> None:
    robot = rd.get_model("panda")
    Q = rng.uniform(robot.lower, robot.upper, size=(37, robot.n))
    F = rd.forward_kinematics(robot, Q)
    J = rd.jacobian(robot, Q)
    H = rd.hessian(robot, Q)
    W, G = rd.manipulability_and_gradient(robot, Q)
    assert F.shape == (37, 8, 4, 4) and J.shape == (37, 6, 7) and H.shape == (37, 7, 6, 7)
    for k in (0, 17, 36):
        assert all(is_rigid(T) for T in F[k])
        np.testing.assert_array_equal(F[k], rd.forward_kinematics(robot, Q[k]))
        np.testing.assert_array_equal(J[k], rd.jacobian(robot, Q[k]))
        np.testing.assert_array_equal(H[k], rd.hessian(robot, Q[k]))
        assert W[k] == rd.manipulability(robot, Q[k])
        np.testing.assert_allclose(G[k], rd.manipulability_gradient(robot, Q[k]), rtol=0, atol=0)


def test_planar_jacobian_is_equation_2_13(rng: np.random.Generator) -> None:
    arm = rd.get_model("yoshikawa-fig2")
    l1, l2, l3 = 0.432, 0.432, 0.15
    for q in rng.uniform(-np.pi, np.pi, size=(20, 3)):
        c1, c12, c123 = np.cos(q[0]), np.cos(q[0] + q[1]), np.cos(q.sum())
        s1, s12, s123 = np.sin(q[0]), np.sin(q[0] + q[1]), np.sin(q.sum())
        J = np.array(
            [
                [l1 * c1 + l2 * c12 + l3 * c123, l2 * c12 + l3 * c123, l3 * c123],
                [-l1 * s1 - l2 * s12 - l3 * s123, -l2 * s12 - l3 * s123, -l3 * s123],
            ]
        )
        np.testing.assert_allclose(rd.jacobian(arm, q), J, atol=1e-14)
        x = l1 * s1 + l2 * s12 + l3 * s123
        y = 0.67 + l1 * c1 + l2 * c12 + l3 * c123
        np.testing.assert_allclose(rd.manipulation_vector(arm, q), [x, y], atol=1e-14)


def test_manipulation_vector_needs_position_task() -> None:
    with pytest.raises(rd.InputError, match="rotational"):
        rd.manipulation_vector(rd.get_model("panda"), np.zeros(7))


@nb.njit(cache=False)
def _carve(buf, o2, r, c, o3, a, b, d):  # type: ignore[no-untyped-def]
    x = view2(buf, o2, (r, c))
    y = view3(buf, o3, (a, b, d))
    x[r - 1, c - 1] = -1.0  # writes through to buf
    return x.copy(), y.copy()


@settings(max_examples=30, deadline=None)
@given(
    st.integers(0, 5), st.integers(1, 4), st.integers(1, 5),
    st.integers(0, 5), st.integers(1, 3), st.integers(1, 3), st.integers(1, 4),
)  # fmt: skip
def test_packed_views_are_the_reshaped_slices(
    o2: int, r: int, c: int, o3: int, a: int, b: int, d: int
) -> None:
    buf = np.arange(80.0)
    ref = buf.copy()
    x, y = _carve(buf, o2, r, c, o3, a, b, d)
    ref[o2 + r * c - 1] = -1.0
    np.testing.assert_array_equal(buf, ref)
    np.testing.assert_array_equal(x, ref[o2 : o2 + r * c].reshape(r, c))
    np.testing.assert_array_equal(y, ref[o3 : o3 + a * b * d].reshape(a, b, d))


@nb.njit(cache=False)
def _carve_readonly(buf):  # type: ignore[no-untyped-def]
    return view2_readonly(buf, 2, (3, 4)).sum(), view3_readonly(buf, 1, (2, 2, 2))[1, 0, 1]


@pytest.mark.skipif(bool(nb.config.DISABLE_JIT), reason="checks the compiled views")
def test_readonly_views_read_the_same_values() -> None:
    buf = np.arange(30.0)
    total, x = _carve_readonly(buf)
    assert total == buf[2:14].sum() and x == buf[1:9].reshape(2, 2, 2)[1, 0, 1]
    assert _carve_readonly.nopython_signatures  # compiled, not object mode
