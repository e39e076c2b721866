"""Control laws: identities of (4.2)/(4.9), the fused step against numpy, options."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import redundancy as rd
from conftest import random_robot
from redundancy.control import (
    CustomCriterion,
    Damping,
    GradientProjection,
    JointLimits,
    JointSubset,
    LinkPoint,
    Manipulability,
    PseudoInverse,
    RateLimit,
    Reference,
    ReferencePosture,
    TaskPriority,
    make_controller,
    null_space_projector,
    pseudo_inverse,
)

SEEDS = st.integers(0, 2**32 - 1)


def _redundant_robot(seed: int) -> rd.Robot:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 8))
    m = int(rng.integers(1, n))
    comps = tuple(sorted(rng.choice(6, size=min(m, 6), replace=False)))
    task = ",".join(("x", "y", "z", "rx", "ry", "rz")[c] for c in comps)
    return random_robot(seed, n=n, task=task)


@settings(max_examples=60, deadline=None)
@given(seed=SEEDS)
@example(seed=225473)  # rank 1 everywhere: a coordinate axis lies in the row space (was 1/0)
def test_projector_identities_and_monotone_criterion(seed: int) -> None:
    robot = _redundant_robot(seed)
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, robot.n)
    J = rd.jacobian(robot, q)
    N = null_space_projector(robot, q)
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-10)  # J (I - J+ J) = 0
    np.testing.assert_allclose(N @ N, N, atol=1e-10)  # idempotent
    np.testing.assert_allclose(N, N.T, atol=1e-12)  # symmetric
    xi = rd.manipulability_gradient(robot, q)
    assert xi @ N @ xi >= -1e-14  # (4.9): the null-space term never lowers p
    # and along the self-motion q_dot_0 = N xi, w really does not decrease
    qd0 = N @ xi
    if np.linalg.norm(qd0) > 1e-6:
        h = 1e-6 / np.linalg.norm(qd0)
        dp = (rd.manipulability(robot, q + h * qd0) - rd.manipulability(robot, q - h * qd0)) / (
            2 * h
        )
        assert dp >= -1e-8
        assert dp == pytest.approx(xi @ qd0, rel=1e-3, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(seed=SEEDS)
def test_fused_step_equals_equation_4_8(seed: int) -> None:
    robot = _redundant_robot(seed)
    rng = np.random.default_rng(seed + 7)
    q = rng.uniform(-np.pi, np.pi, robot.n)
    s = rd.singular_values(robot, q)
    if s[-1] < 1e-3:
        return
    v = rng.normal(size=6)
    ref = Reference(np.eye(4), v)
    q_r = rng.uniform(-1, 1, robot.n)
    crit = 2.0 * Manipulability() + ReferencePosture(q_r, 0.3)
    ctrl = GradientProjection(robot, crit, k1=1.7)
    qdot = ctrl.velocity(q, ref)
    Jp = pseudo_inverse(robot, q)
    N = null_space_projector(robot, q)
    xi = 2.0 * rd.manipulability_gradient(robot, q) - 0.3 * (q - q_r)
    expected = Jp @ v[list(robot.task.rows)] + 1.7 * N @ xi
    np.testing.assert_allclose(qdot, expected, atol=1e-8 * max(1.0, np.abs(expected).max()))
    assert ctrl.info.p == pytest.approx(crit.value(robot, q), rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(
        ctrl.info.null_speed, np.linalg.norm(1.7 * N @ xi), rtol=1e-7, atol=1e-12
    )


def test_python_criteria_equal_fused_ones() -> None:
    panda = rd.get_model("panda")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    ref = Reference(rd.tool_pose(panda, q), np.array([0.05, 0.0, -0.02, 0.0, 0.1, 0.0]))
    jl = JointLimits()
    custom = CustomCriterion(lambda x: jl.value(panda, x), name="limits-by-differences")
    custom_g = CustomCriterion(lambda x: jl.value(panda, x), lambda x: jl.gradient(panda, x))
    fused = GradientProjection(panda, jl, k1=2.0).velocity(q, ref)
    np.testing.assert_allclose(
        GradientProjection(panda, custom, k1=2.0).velocity(q, ref), fused, atol=1e-8
    )
    np.testing.assert_allclose(
        GradientProjection(panda, custom_g, k1=2.0).velocity(q, ref), fused, atol=1e-13
    )


def test_feedback_reduces_the_task_error() -> None:
    """(6.4): with r_dot* = 0 and an offset target, J q_dot = -H1 e."""
    panda = rd.get_model("panda")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    T = rd.tool_pose(panda, q).copy()
    T[:3, 3] += (0.01, -0.02, 0.005)
    ctrl = PseudoInverse(panda, feedback=3.0)
    qdot = ctrl.velocity(q, Reference.hold(T))
    v = rd.jacobian(panda, q) @ qdot
    np.testing.assert_allclose(v[:3], 3.0 * np.array([0.01, -0.02, 0.005]), atol=1e-12)
    np.testing.assert_allclose(v[3:], 0.0, atol=1e-12)


def test_damping_bounds_the_joint_rate_at_a_singularity() -> None:
    arm = rd.get_model("yoshikawa-fig3")
    q = np.array([0.0, 1e-7, 0.0])  # stretched straight up: y cannot move
    ref = Reference(np.eye(4), np.array([0.0, 0.01, 0, 0, 0, 0]))
    plain = PseudoInverse(arm).velocity(q, ref)
    damped = PseudoInverse(arm, damping=Damping(threshold=0.04, max_damping=0.04)).velocity(q, ref)
    assert np.linalg.norm(plain) > 1e3
    assert np.linalg.norm(damped) < 0.01 / (2 * 0.04) + 1e-9  # |v| / (2 lambda)
    # far from singularities the damped law is the plain one
    q2 = np.radians([-20.0, 120.0, 40.0])
    np.testing.assert_array_equal(
        PseudoInverse(arm, damping=Damping()).velocity(q2, ref),
        PseudoInverse(arm).velocity(q2, ref),
    )


def test_rate_limit_formula() -> None:
    arm = rd.get_model("yoshikawa-fig3")
    q = np.radians([-90.0, 175.0, 0.0])
    ref = Reference(np.eye(4), np.zeros(6))
    free = GradientProjection(arm, Manipulability(), k1=50.0)
    capped = GradientProjection(
        arm, Manipulability(), k1=50.0, rate_limit=RateLimit(k3=0.5, qdot_h=1.0)
    )
    free.velocity(q, ref)
    qd = capped.velocity(q, ref)
    assert free.info.null_speed > 0.5
    assert np.linalg.norm(qd) == pytest.approx(0.5)  # r_dot* = 0: q_dot = q_dot_0
    xi = rd.manipulability_gradient(arm, q)
    N = null_space_projector(arm, q)
    assert capped.info.k1 == pytest.approx(0.5 / np.sqrt(xi @ N @ xi))


def test_task_priority_keeps_the_first_task_exactly() -> None:
    panda = rd.get_model("panda", task="position")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    elbow = LinkPoint(frame=3, components=(2,))  # the elbow's height
    v1 = np.array([0.05, -0.02, 0.01, 0, 0, 0])
    ctrl = TaskPriority(panda, elbow, lambda t: ([0.0], [0.05]),
                        criterion=JointLimits(), k1=1.0)  # fmt: skip
    qdot = ctrl.velocity(q, Reference(np.eye(4), v1))
    np.testing.assert_allclose(rd.jacobian(panda, q) @ qdot, v1[:3], atol=1e-12)
    # the elbow point's Jacobian is right (finite differences of its position)
    F = rd.forward_kinematics(panda, q)
    J2 = elbow.jacobian(panda, F, rd.jacobian(panda, q, full=True))
    h = 1e-6
    fd = np.stack([(rd.forward_kinematics(panda, q + h * e)[3, 2, 3]
                    - rd.forward_kinematics(panda, q - h * e)[3, 2, 3]) / (2 * h) for e in np.eye(7)])  # fmt: skip
    np.testing.assert_allclose(J2[0], fd, atol=1e-8)
    # the secondary task gets what is left: here the elbow can rise at 0.05 m/s
    np.testing.assert_allclose(J2 @ qdot, [0.05], atol=1e-9)


def test_task_priority_with_joint_subset() -> None:
    arm = rd.get_model("yoshikawa-fig3")
    q = np.radians([-30.0, 120.0, 40.0])
    ctrl = TaskPriority(arm, JointSubset([0]), lambda t: ([0.0], [0.2]))
    qdot = ctrl.velocity(q, Reference(np.eye(4), np.array([0.01, 0.0, 0, 0, 0, 0])))
    np.testing.assert_allclose(rd.jacobian(arm, q) @ qdot, [0.01, 0.0], atol=1e-12)
    assert qdot[0] == pytest.approx(0.2)


def test_bad_gains_and_names() -> None:
    arm = rd.get_model("yoshikawa-fig3")
    with pytest.raises(rd.InputError, match="k1"):
        GradientProjection(arm, Manipulability(), k1=0.0)
    with pytest.raises(rd.InputError, match="H1"):
        PseudoInverse(arm, feedback=[1.0, -2.0])
    with pytest.raises(rd.InputError, match="H1"):
        PseudoInverse(arm, feedback=[1.0, 2.0, 3.0])
    with pytest.raises(rd.InputError, match="H2"):
        GradientProjection(arm, ReferencePosture(np.zeros(3), -1.0), k1=1.0)
    with pytest.raises(rd.InputError, match="k3"):
        RateLimit(k3=1.5)
    with pytest.raises(rd.ModelError, match="velocity limits"):
        GradientProjection(arm, Manipulability(), 1.0, rate_limit=RateLimit(k3=0.5))
    with pytest.raises(rd.InputError, match="known controllers: pseudoinverse"):
        make_controller("nope", arm)
    with pytest.raises(rd.InputError, match="damping"):
        Damping(threshold=0.0)


@pytest.mark.parametrize(
    "pose, velocity, message",
    [
        (np.eye(3), np.zeros(6), "pose must have shape (4, 4)"),
        (np.eye(4), np.zeros(3), "velocity must have shape (6,)"),
        (np.full((4, 4), np.nan), np.zeros(6), "pose must be finite"),
        ("x", np.zeros(6), "pose must be numbers"),
    ],
)
def test_reference_is_checked_where_it_is_made(
    pose: object, velocity: object, message: str
) -> None:
    with pytest.raises(rd.InputError, match=re.escape(message)):
        rd.Reference(pose, velocity)  # type: ignore[arg-type]


@pytest.mark.parametrize("k1", ["a", None, -1.0, 0.0, float("inf")])
def test_gain_must_be_a_positive_number(k1: object) -> None:
    with pytest.raises(rd.InputError, match="k1 must be a positive number"):
        rd.GradientProjection(rd.get_model("panda"), rd.Manipulability(), k1=k1)  # type: ignore[arg-type]
