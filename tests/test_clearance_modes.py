"""Issue 22: every law and criterion that uses clearance takes either mode.

``clearance_mode="capsules"`` (alias ``"fast"``: the enclosing capsules, compiled) or
``"exact"`` (the links' URDF primitives and mesh hulls through coal). The exact mode's
gradients and Jacobians come from coal's witness points: checked here against central
differences of the measured distance at seeded random non-singular postures. The rows
of the task limits (ObstacleLimit, SelfCollisionLimit) are checked the same way in
tests/test_tasks_collision.py, the exact distance against the meshes' hulls in
tests/test_collision.py.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import redundancy as rd
from redundancy.cli.main import main
from redundancy.control import LAWS, LawOptions, QPLaw, QPParameters
from redundancy.control.criteria import Clearance
from redundancy.errors import InputError
from redundancy.geometry import Obstacle, Sphere
from redundancy.geometry.clearance import check_mode, clearance, clearances
from redundancy.kinematics import forward_kinematics
from redundancy.models import load_urdf
from redundancy.simulation.trajectory import Line
from robot_data import erd_urdf

coal = pytest.importorskip("coal")

PANDA = "panda_description/urdf/panda.urdf"
#: the laws that use clearance: the clearance criterion's and the QP laws' obstacle rows
USERS = {"clearance", "qp-manipulability", "qp-joint-limits", "qp-dynamic-manipulability"}


@pytest.fixture(scope="module")
def urdf_panda() -> rd.Robot:
    return load_urdf(erd_urdf(PANDA), tip="panda_link8")


def _nonsingular_q(robot: rd.Robot, rng: np.random.Generator) -> np.ndarray:
    """A random q inside the limits whose tool Jacobian has sigma_min > 0.05."""
    while True:
        q = robot.lower + (0.1 + 0.8 * rng.random(robot.n)) * (robot.upper - robot.lower)
        if np.linalg.svd(rd.jacobian(robot, q, full=True), compute_uv=False)[-1] > 0.05:
            return q


def _ball_near(robot: rd.Robot, q: np.ndarray, rng: np.random.Generator) -> Obstacle:
    """A sphere within about 10 cm of a random link capsule at q (a smooth obstacle: the
    distance to it is differentiable wherever it is positive)."""
    frames = forward_kinematics(robot, q)
    g = robot.geometry[int(rng.integers(len(robot.geometry)))]
    cap = g.capsule.transformed(np.asarray(robot.base) if g.frame < 0 else frames[g.frame])
    t = rng.random()
    c = (1 - t) * np.asarray(cap.a) + t * np.asarray(cap.b)
    u = rng.normal(size=3)
    c = c + u / np.linalg.norm(u) * (cap.radius + rng.uniform(0.05, 0.15))
    return Obstacle("ball", Sphere(c, rng.uniform(0.02, 0.05)))


def test_mode_names() -> None:
    assert check_mode("exact") == "exact"
    assert check_mode("capsules") == "capsules"
    assert check_mode("fast") == "capsules"
    assert check_mode(" Fast ") == "capsules"
    with pytest.raises(InputError, match="exact, capsules, fast"):
        check_mode("mesh")
    with pytest.raises(InputError, match="clearance mode"):
        Clearance([], 0.1, "hull")


@pytest.mark.parametrize("mode", ["capsules", "exact"])
def test_criterion_gradient_is_the_finite_difference(urdf_panda: rd.Robot, mode: str) -> None:
    """xi = dp/dq of the clearance criterion at 10 seeded random non-singular postures,
    a sphere within the influence of some link (the exact mode's xi from coal's
    witness points)."""
    rng = np.random.default_rng(2201)
    h = 1e-6
    checked = 0
    for _ in range(10):
        q = _nonsingular_q(urdf_panda, rng)
        ball = [_ball_near(urdf_panda, q, rng)]
        crit = Clearance(ball, 0.3, mode)
        xi = crit.gradient(urdf_panda, q)
        fd = np.array([(Clearance(ball, 0.3, mode).value(urdf_panda, q + h * e)
                        - Clearance(ball, 0.3, mode).value(urdf_panda, q - h * e)) / (2 * h)
                       for e in np.eye(urdf_panda.n)])  # fmt: skip
        assert crit.value(urdf_panda, q) < 0  # some pair is within the influence
        np.testing.assert_allclose(xi, fd, atol=1e-6 * max(1.0, float(np.abs(fd).max())))
        checked += 1
    assert checked == 10


def test_exact_criterion_is_the_pairs_coal_distances(urdf_panda: rd.Robot) -> None:
    """p = -1/2 sum (d_i - d_k)^2 over the pairs within d_i, with d_k coal's own signed
    distance between each link element's hull (or primitive) and the sphere, computed
    here from coal directly (to 1e-6 m in d)."""
    rng = np.random.default_rng(2202)
    for _ in range(8):
        q = _nonsingular_q(urdf_panda, rng)
        ob = _ball_near(urdf_panda, q, rng)
        ball = ob.shape
        assert isinstance(ball, Sphere)
        frames = forward_kinematics(urdf_panda, q)
        ds = []
        for g in urdf_panda.geometry:
            assert g.exact is not None  # every element of the URDF Panda has its shape
            F = np.asarray(urdf_panda.base) if g.frame < 0 else frames[g.frame]
            ex = g.exact
            if ex.kind == "convex":
                v = coal.StdVec_Vec3s()
                for p in np.asarray(ex.vertices):
                    v.append(p)
                shape, T = coal.Convex.convexHull(v, False, ""), F
            else:
                assert ex.kind == "box"
                shape, T = coal.Box(*(2.0 * np.asarray(ex.size))), F @ ex.pose
            req = coal.DistanceRequest()
            req.enable_signed_distance = True
            res = coal.DistanceResult()
            ds.append(coal.distance(shape, coal.Transform3s(T[:3, :3].copy(), T[:3, 3].copy()),
                                    coal.Sphere(ball.radius),
                                    coal.Transform3s(np.eye(3), np.asarray(ball.center)),
                                    req, res))  # fmt: skip
        ours = [c.distance for c in clearances(urdf_panda, frames, [ob], "exact")]
        np.testing.assert_allclose(ours, ds, atol=1e-6)
        d = np.array(ds)
        want = -0.5 * float(np.sum((0.3 - d[d < 0.3]) ** 2))
        assert Clearance([ob], 0.3, "exact").value(urdf_panda, q) == pytest.approx(want, abs=1e-6)


def test_catalog_modes_agree() -> None:
    """A catalog model's shapes are its capsules: the exact mode (coal on the capsules)
    gives the compiled capsule kernel's value and gradient."""
    robot = rd.get_model("panda")
    rng = np.random.default_rng(2203)
    for _ in range(8):
        q = _nonsingular_q(robot, rng)
        ball = [_ball_near(robot, q, rng)]
        fast, exact = Clearance(ball, 0.3, "fast"), Clearance(ball, 0.3, "exact")
        assert fast.mode == "capsules"
        assert exact.value(robot, q) == pytest.approx(fast.value(robot, q), abs=1e-9)
        np.testing.assert_allclose(exact.gradient(robot, q), fast.gradient(robot, q), atol=1e-7)


@pytest.mark.parametrize("mode", ["capsules", "exact"])
def test_qp_obstacle_rows_are_the_clearances_rate(urdf_panda: rd.Robot, mode: str) -> None:
    """Each obstacle row G_k of the QP law is -d_dot_k / q_dot: G_k . qd equals minus the
    central difference of the pair's distance along a random qd (exact: the Jacobian at
    coal's witness point), and h_k is xi_o (d_k - d_s) / (d_i - d_s)."""
    params = QPParameters(obstacle_influence=10.0)
    rng = np.random.default_rng(2204)
    h = 1e-6
    for _ in range(6):
        q = _nonsingular_q(urdf_panda, rng)
        obs = [_ball_near(urdf_panda, q, rng), _ball_near(urdf_panda, q, rng)]
        law = QPLaw(urdf_panda, params=params, obstacles=obs, clearance_mode=mode)
        assert law.clearance_mode == mode
        prob = law.problem(q, rd.tool_pose(urdf_panda, q), np.zeros(6))
        assert prob.G is not None and prob.h is not None
        qd = rng.normal(size=urdf_panda.n)

        def dist(x: np.ndarray, obs: list[Obstacle] = obs) -> np.ndarray:
            return np.array([c.distance for c in
                             clearances(urdf_panda, forward_kinematics(urdf_panda, x), obs, mode)])  # fmt: skip

        d0 = dist(q)
        assert prob.G.shape == (len(d0), urdf_panda.n)  # every pair is within 10 m
        rate = (dist(q + h * qd) - dist(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(prob.G @ qd, -rate, atol=1e-6)
        want_h = params.obstacle_gain * (d0 - params.obstacle_stop) / (
            params.obstacle_influence - params.obstacle_stop)  # fmt: skip
        np.testing.assert_allclose(prob.h, want_h, atol=1e-12)


def test_the_laws_that_use_clearance_take_the_mode(urdf_panda: rd.Robot) -> None:
    ball = [Obstacle("ball", Sphere((0.45, 0.1, 0.45), 0.08))]
    takes = {name for name, spec in LAWS.items() if spec.takes("clearance_mode")}
    assert takes == USERS
    law = rd.make_controller("clearance", urdf_panda, obstacles=ball, clearance_mode="exact")
    assert law.criterion.mode == "exact"  # type: ignore[attr-defined]
    qp = rd.make_controller("qp-manipulability", urdf_panda, obstacles=ball,
                            clearance_mode="exact")  # fmt: skip
    assert isinstance(qp, QPLaw) and qp.clearance_mode == "exact"
    for name in sorted(set(LAWS) - USERS):
        with pytest.raises(InputError, match=f"law {name!r} does not take clearance_mode"):
            LAWS[name].make(urdf_panda, LawOptions(clearance_mode="exact"))
    # the default under either of its names is not an option set
    rd.make_controller("pseudoinverse", urdf_panda, clearance_mode="fast")
    rd.make_controller("pseudoinverse", urdf_panda, clearance_mode="capsules")
    with pytest.raises(InputError, match="clearance mode must be one of"):
        rd.make_controller("clearance", urdf_panda, obstacles=ball, clearance_mode="hull")


def test_simulator_records_the_modes_clearance(urdf_panda: rd.Robot) -> None:
    """The recorded clearance is the mode's: exact equals clearance(..., "exact") at the
    recorded postures, the capsules' is never above it, and the run says which."""
    ball = [Obstacle("ball", Sphere((0.5, 0.15, 0.45), 0.06))]
    q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    law = rd.make_controller("pseudoinverse", urdf_panda)
    line = Line(np.array([0.0, 0.1, 0.0]), duration=0.5)
    runs = {m: rd.simulate(law, line, q0, obstacles=ball, dt=0.01, clearance_mode=m)
            for m in ("exact", "fast")}  # fmt: skip
    ex, cap = runs["exact"], runs["fast"]
    assert ex.meta["clearance_mode"] == "exact" and cap.meta["clearance_mode"] == "capsules"
    assert ex.summary()["clearance_mode"] == "exact"
    np.testing.assert_allclose(ex.q, cap.q, atol=0)  # the mode does not touch the law
    want = [clearance(urdf_panda, q, ball, "exact").distance for q in ex.q]  # type: ignore[union-attr]
    np.testing.assert_allclose(ex.clearance, want, atol=1e-9)
    assert np.all(cap.clearance <= ex.clearance + 1e-9)
    assert float(np.median(ex.clearance - cap.clearance)) > 1e-3  # the capsules are coarser


def _json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict[str, object]:
    code = main(list(argv))
    out = capsys.readouterr()
    assert code == 0, out.err
    data: dict[str, object] = json.loads(out.out)
    return data


def test_simulate_clearance_mode_flag(capsys: pytest.CaptureFixture[str]) -> None:
    """simulate --clearance-mode goes to the law that uses clearance and to the record;
    on the catalog Panda (its shapes are capsules) both modes read the same."""
    fast = _json(capsys, "simulate", "yoshikawa-fig8", "--controller", "clearance",
                 "--duration", "2", "--json")  # fmt: skip
    exact = _json(capsys, "simulate", "yoshikawa-fig8", "--controller", "clearance",
                  "--duration", "2", "--clearance-mode", "exact", "--json")  # fmt: skip
    sf, se = fast["summary"], exact["summary"]
    assert isinstance(sf, dict) and isinstance(se, dict)
    assert sf["clearance_mode"] == "capsules" and se["clearance_mode"] == "exact"
    assert se["min_clearance"] == pytest.approx(sf["min_clearance"], abs=1e-6)
    # a law without clearance: the flag sets the recorded clearance's shapes only
    pinv = _json(capsys, "simulate", "yoshikawa-fig8", "--controller", "pseudoinverse",
                 "--duration", "0.5", "--clearance-mode", "exact", "--json")  # fmt: skip
    assert pinv["summary"]["clearance_mode"] == "exact"  # type: ignore[index]
    assert main(["simulate", "yoshikawa-fig8", "--clearance-mode", "exact", "--physics",
                 "mujoco"]) == 2  # fmt: skip
    assert "does not apply with --physics" in capsys.readouterr().err


def test_reach_clearance_mode_goes_to_the_law(capsys: pytest.CaptureFixture[str]) -> None:
    urdf = ["--urdf", erd_urdf(PANDA), "--tip", "panda_link8"]
    common = [*urdf, "--q0", "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4", "--goal", "0.45,0.2,0.5",
              "--obstacle", "sphere:0.55,0.0,0.35,0.05", "--max-steps", "40", "--json"]  # fmt: skip
    d = _json(capsys, "reach", *common, "--controller", "qp-manipulability",
              "--clearance-mode", "exact")  # fmt: skip
    assert d["law_clearance_mode"] == "exact" and d["clearance_mode"] == "exact"
    d = _json(capsys, "reach", *common, "--controller", "qp-manipulability")
    assert d["law_clearance_mode"] == "capsules"  # the laws' default without the flag
    d = _json(capsys, "reach", *common, "--controller", "pseudoinverse",
              "--clearance-mode", "fast")  # fmt: skip
    assert "law_clearance_mode" not in d and d["clearance_mode"] == "capsules"
