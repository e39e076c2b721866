"""Section 2: the measure of manipulability, its ellipsoid and self-motion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import redundancy as rd
from conftest import central_difference, random_robot

FIG2 = {  # Yoshikawa 1984, Figure 2 caption [deg] and printed w
    "a": ((-34.1, 155.9, 28.2), 0.082),
    "b": ((-20.1, 146.4, 53.7), 0.101),
    "c": ((-4.7, 138.8, 75.9), 0.110),
}


@pytest.mark.parametrize("label", sorted(FIG2))
def test_figure2_postures(label: str) -> None:
    arm = rd.get_model("yoshikawa-fig2")
    deg, w_paper = FIG2[label]
    q = np.radians(deg)
    assert rd.manipulability(arm, q) == pytest.approx(w_paper, abs=5e-4)
    np.testing.assert_allclose(rd.manipulation_vector(arm, q), [0.200, 0.670], atol=1e-3)


def test_figure2_ordering_c_is_best() -> None:
    arm = rd.get_model("yoshikawa-fig2")
    w = [rd.manipulability(arm, np.radians(FIG2[k][0])) for k in "abc"]
    assert w[0] < w[1] < w[2]


def test_self_motion_range_of_figure2() -> None:
    arm = rd.get_model("yoshikawa-fig2")
    sm = rd.self_motion(arm, [0.2, 0.67])
    assert sm.w_min == pytest.approx(0.051, abs=5e-4)
    assert sm.w_max == pytest.approx(0.110, abs=5e-4)
    for b in sm.branches:  # every traced posture keeps the end point
        np.testing.assert_allclose(
            rd.manipulation_vector(arm, b.q), np.tile([0.2, 0.67], (len(b.q), 1)), atol=1e-9
        )
    np.testing.assert_allclose(rd.manipulation_vector(arm, sm.q_best), [0.2, 0.67], atol=1e-9)
    assert rd.manipulability(arm, sm.q_best) == pytest.approx(sm.w_max, rel=1e-12)


@pytest.mark.slow
def test_self_motion_agrees_with_closed_form_planar_parametrization() -> None:
    """Independent check: end angle phi sweeps the circle, 2R inverse kinematics for the wrist."""
    arm = rd.get_model("yoshikawa-fig2")
    l0, l1, l2, l3 = 0.67, 0.432, 0.432, 0.15
    x, y = 0.2, 0.67
    ws = []
    for phi in np.linspace(0, 2 * np.pi, 20001):
        wx, wy = x - l3 * np.sin(phi), y - l0 - l3 * np.cos(phi)
        c2 = (wx**2 + wy**2 - l1**2 - l2**2) / (2 * l1 * l2)
        if abs(c2) > 1:
            continue
        for s in (1, -1):
            t2 = s * np.arccos(c2)
            # angles from the vertical: x = l1 s1 + l2 s12, y' = l1 c1 + l2 c12
            t1 = np.arctan2(wx, wy) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
            ws.append(rd.manipulability(arm, [t1, t2, phi - t1 - t2]))
    sm = rd.self_motion(arm, [x, y])
    assert sm.w_min == pytest.approx(min(ws), abs=2e-6)
    assert sm.w_max == pytest.approx(max(ws), abs=2e-6)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_w_is_product_of_singular_values_and_det_when_square(seed: int) -> None:
    robot = random_robot(seed)
    q = np.random.default_rng(seed).uniform(-3, 3, robot.n)
    J = rd.jacobian(robot, q)
    w = rd.manipulability(robot, q)
    assert w == pytest.approx(np.prod(np.linalg.svd(J, compute_uv=False)), rel=1e-9, abs=1e-14)
    assert w == pytest.approx(math.sqrt(max(np.linalg.det(J @ J.T), 0.0)), rel=1e-6, abs=1e-7)
    if robot.m == robot.n:
        assert w == pytest.approx(abs(np.linalg.det(J)), rel=1e-9, abs=1e-14)  # eq. 2.12


def test_analysis_ellipsoid_axes_and_volume() -> None:
    arm = rd.get_model("yoshikawa-fig2")
    q = np.radians(FIG2["c"][0])
    a = rd.analyze(arm, q)
    J = rd.jacobian(arm, q)
    # each semi-axis sigma_i u_i is reached by a unit joint velocity: J v_i = sigma_i u_i
    _, _, Vt = np.linalg.svd(J)
    for i in range(2):
        assert np.linalg.norm(a.axes[i]) == pytest.approx(a.singular_values[i])
        np.testing.assert_allclose(np.abs(J @ Vt[i]), np.abs(a.axes[i]), atol=1e-12)
    assert a.volume == pytest.approx(math.pi * a.w)  # d_2 = pi
    assert a.condition_number == pytest.approx(a.singular_values[0] / a.singular_values[1])
    assert a.sigma_min == a.singular_values[-1]


@pytest.mark.parametrize(
    "m, expected",
    [
        (1, 2.0),
        (2, math.pi),
        (3, 4 * math.pi / 3),
        (4, math.pi**2 / 2),
        (5, 8 * math.pi**2 / 15),
        (6, math.pi**3 / 6),
    ],
)
def test_unit_ball_volume(m: int, expected: float) -> None:
    assert rd.unit_ball_volume(m) == pytest.approx(expected)


def test_singular_configuration_gives_zero_and_finite_gradient() -> None:
    arm = rd.get_model("yoshikawa-fig3")
    for q in ([0.0, 0.0, 0.0], [0.3, np.pi, 0.0], [0.0, 1e-9, 0.0], [0.1, 0.0, 1e-12]):
        a = rd.analyze(arm, q)
        assert a.w == pytest.approx(0.0, abs=1e-8)
        assert np.all(np.isfinite(a.gradient))
        assert a.condition_number > 1e6
    panda = rd.get_model("panda")
    a = rd.analyze(panda, np.zeros(7))  # stretched upright: singular for the pose task
    assert a.w < 1e-12 and np.all(np.isfinite(a.gradient)) and a.condition_number == math.inf


def test_gradient_near_singularity_matches_finite_differences() -> None:
    """Both the Cholesky path and the SVD path (taken closer in) agree with differences."""
    arm = rd.get_model("yoshikawa-fig3")
    for t in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
        q = np.array([0.2, t, 0.4])
        g = rd.manipulability_gradient(arm, q)
        fd = central_difference(lambda x: rd.manipulability(arm, x), q, h=min(1e-6, t / 3))
        np.testing.assert_allclose(g, fd, atol=5e-8)


def test_self_motion_errors() -> None:
    arm = rd.get_model("yoshikawa-fig2")
    with pytest.raises(rd.WorkspaceError, match="outside the workspace"):
        rd.self_motion(arm, [3.0, 0.67])
    with pytest.raises(rd.InputError, match="2 finite numbers"):
        rd.self_motion(arm, [0.2])
    with pytest.raises(rd.InputError, match="redundancy 1"):
        rd.self_motion(rd.get_model("panda", task="position"), [0.2, 0.1, 0.5])
    with pytest.raises(rd.InputError, match="position task"):
        rd.self_motion(rd.get_model("panda"), [0.2, 0.1, 0.5])
    with pytest.raises(rd.InputError, match="finite"):
        rd.self_motion(arm, [np.nan, 0.5])


@pytest.mark.slow
def test_batch_ellipsoids_match_numpy_svd() -> None:
    panda = rd.get_model("panda")
    Q = np.random.default_rng(8).uniform(panda.lower, panda.upper, size=(200, 7))
    S, U = rd.ellipsoid_axes(panda, Q)
    J = rd.jacobian(panda, Q)
    U2, S2, _ = np.linalg.svd(J, full_matrices=False)
    np.testing.assert_allclose(S, S2, atol=1e-12)
    np.testing.assert_allclose(
        np.abs(np.einsum("kaj,kaj->kj", U, U2)), 1.0, atol=1e-9
    )  # same axes up to sign
    np.testing.assert_allclose(rd.singular_values(panda, Q), S2, atol=1e-12)
    np.testing.assert_allclose(
        np.prod(S, axis=1), rd.manipulability(panda, Q), rtol=1e-9, atol=1e-14
    )
