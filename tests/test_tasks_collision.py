"""Issue 21's collision limits: velocity dampers on the clearance (tasks/collision.py).

Each row's gradient must be the rate of its pair's distance (checked by central
differences of the measured distance along a random q_dot), and a reach driven into a
table must stop at d_safe and never penetrate, where the same reach without the limit
goes through.
"""

from __future__ import annotations

import numpy as np
import pytest

import redundancy as rd
from redundancy.errors import InputError, NumericalError
from redundancy.geometry import Box, Capsule, Obstacle, Sphere, signed_distance
from redundancy.geometry.clearance import clearance
from redundancy.geometry.selfcollision import srdf_beside
from redundancy.models.urdf import load_urdf
from redundancy.tasks import (
    AccelerationLimit,
    DampingTask,
    FrameTask,
    JointPositionLimit,
    KinematicState,
    ObstacleLimit,
    SelfCollisionLimit,
    VelocityLimit,
    solve_ik,
)
from redundancy.tasks.collision import geometry_frames, point_jacobian
from redundancy.transforms import from_rpy
from robot_data import erd_urdf

PANDA = "panda_description/urdf/panda.urdf"
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


@pytest.fixture(scope="module")
def panda() -> rd.Robot:
    return rd.get_model("panda")


@pytest.fixture(scope="module")
def panda_urdf() -> rd.Robot:
    return load_urdf(erd_urdf(PANDA), tip="panda_link8")


def _nonsingular_q(robot: rd.Robot, rng: np.random.Generator) -> np.ndarray:
    """A random q inside the limits whose tool Jacobian has sigma_min > 0.05."""
    while True:
        q = robot.lower + (0.1 + 0.8 * rng.random(robot.n)) * (robot.upper - robot.lower)
        J = rd.jacobian(robot, q, full=True)
        if np.linalg.svd(J, compute_uv=False)[-1] > 0.05:
            return q


def _rate_errors(limit: ObstacleLimit | SelfCollisionLimit, robot: rd.Robot, q: np.ndarray,
                 qd: np.ndarray, h: float = 1e-6) -> np.ndarray:  # fmt: skip
    """|(d(q + h qd) - d(q - h qd)) / 2h - row . qd| of every row."""
    r0 = limit.rows(KinematicState(robot, q))
    rp = limit.rows(KinematicState(robot, q + h * qd))
    rm = limit.rows(KinematicState(robot, q - h * qd))
    assert len(r0) == len(rp) == len(rm) > 0
    return np.array([abs((a.distance - b.distance) / (2 * h) - r.gradient @ qd)
                     for r, a, b in zip(r0, rp, rm, strict=True)])  # fmt: skip


def _sphere_near_a_link(robot: rd.Robot, q: np.ndarray, rng: np.random.Generator) -> Obstacle:
    frames = geometry_frames(KinematicState(robot, q))
    g = robot.geometry[int(rng.integers(len(robot.geometry)))]
    T = robot.base if g.frame < 0 else frames[g.frame]
    cap = g.capsule.transformed(T)
    t = rng.random()
    c = (1 - t) * np.asarray(cap.a) + t * np.asarray(cap.b) + rng.normal(size=3) * 0.12
    return Obstacle("ball", Sphere(c, rng.uniform(0.03, 0.15)))


@pytest.mark.parametrize("mode", ["capsules", "exact"])
@pytest.mark.parametrize("which", ["catalog", "urdf"])
def test_obstacle_rows_are_the_clearances_rate(
    panda: rd.Robot, panda_urdf: rd.Robot, which: str, mode: str
) -> None:
    if mode == "exact":
        pytest.importorskip("coal")
    robot = panda if which == "catalog" else panda_urdf
    rng = np.random.default_rng(21)
    worst = 0.0
    for _ in range(12):
        q = _nonsingular_q(robot, rng)
        obs = [_sphere_near_a_link(robot, q, rng),
               Obstacle("table", Box(rng.normal(size=3) * 0.3, [0.3, 0.4, 0.05],
                                     from_rpy((0, 0, 0), rng.uniform(-0.3, 0.3, 3))[:3, :3])),
               Obstacle("bar", Capsule(rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.3, 0.04))]  # fmt: skip
        lim = ObstacleLimit(robot, obs, influence=10.0, mode=mode)
        worst = max(worst, float(_rate_errors(lim, robot, q, rng.normal(size=robot.n)).max()))
    assert worst < 1e-6


@pytest.mark.parametrize("mode", ["capsules", "exact"])
def test_self_collision_rows_are_the_pairs_rate(panda_urdf: rd.Robot, mode: str) -> None:
    if mode == "exact":
        pytest.importorskip("coal")
    srdf = srdf_beside(erd_urdf(PANDA))
    assert srdf is not None
    lim = SelfCollisionLimit(panda_urdf, srdf=srdf, influence=10.0, mode=mode)
    assert ("panda_link0", "panda_link1") not in lim.pairs  # adjacent: disabled by the SRDF
    rng = np.random.default_rng(22)
    worst = max(float(_rate_errors(lim, panda_urdf, _nonsingular_q(panda_urdf, rng),
                                   rng.normal(size=7)).max()) for _ in range(6))  # fmt: skip
    assert worst < 1e-6


def test_point_jacobian_of_a_frame_origin_is_its_jacobian_on_a_tree() -> None:
    tiago = load_urdf(erd_urdf("tiago_description/robots/tiago_dual.urdf"),
                      tips=["arm_left_tool_link", "arm_right_tool_link"], collision=False)  # fmt: skip
    rng = np.random.default_rng(3)
    q = tiago.lower + rng.random(tiago.n) * (tiago.upper - tiago.lower)
    names = list(tiago.tips)
    st = KinematicState(tiago, q, names)
    for nm in names:
        f = tiago.frame(nm)
        p = (st.joint_poses[f.joint] @ f.offset)[:3, 3]
        assert np.allclose(p, st.pose(nm)[:3, 3], atol=1e-12)
        assert np.allclose(point_jacobian(st, f.joint, p), st.jacobian(nm)[:3], atol=1e-12)


def _reach(robot: rd.Robot, limit: ObstacleLimit | None, table: Obstacle, steps: int = 220
           ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """A position task driving the tool to a point under the table top, with the joint
    position, velocity and acceleration limits: the clearance at every step and the
    tool's final position."""
    goal = np.array([0.45, 0.0, 0.15])
    tasks = [FrameTask(robot.tips[0], goal, mask="position", gain=0.01), DampingTask(1e-3)]
    limits = [JointPositionLimit(robot), VelocityLimit(robot), AccelerationLimit(robot)]
    limits += [limit] if limit is not None else []
    q, qd, dt = READY.copy(), np.zeros(robot.n), 0.01
    ds = []
    for _ in range(steps):
        qd = solve_ik(robot, q, tasks, limits, dt=dt, qdot_prev=qd)
        q = q + dt * qd
        c = clearance(robot, q, [table], mode="capsules")
        assert c is not None
        ds.append(c.distance)
    return np.array(ds), rd.tool_pose(robot, q)[:3, 3]


def test_a_reach_into_a_table_stops_at_d_safe(panda: rd.Robot) -> None:
    table = Obstacle("table", Box([0.5, 0.0, 0.2], [0.3, 0.4, 0.1]))  # top at z = 0.3 m
    d_safe = 0.02
    free, tip_free = _reach(panda, None, table)
    assert free.min() < -0.05 and tip_free[2] < 0.25  # without the limit: through the top
    lim = ObstacleLimit(panda, [table], d_safe=d_safe, influence=0.1, gain=0.1)
    held, tip = _reach(panda, lim, table)
    assert held.min() > 0.0  # never penetrates
    assert held.min() > d_safe - 1e-4  # nor goes (to first order) below d_safe
    assert abs(held[-1] - d_safe) < 1e-3  # it stops at d_safe, pressing towards the goal
    assert tip[2] > 0.3


def test_collision_limit_inputs_are_checked(panda: rd.Robot) -> None:
    ball = Obstacle("ball", Sphere([0.5, 0.0, 0.5], 0.1))
    with pytest.raises(InputError, match="d_safe"):
        ObstacleLimit(panda, [ball], d_safe=0.2, influence=0.1)
    with pytest.raises(InputError, match="gain"):
        ObstacleLimit(panda, [ball], gain=2.0)
    with pytest.raises(InputError, match="Obstacle"):
        ObstacleLimit(panda, [])
    with pytest.raises(InputError, match="mode"):
        ObstacleLimit(panda, [ball], mode="meshes")
    with pytest.raises(InputError, match="no geometry"):
        SelfCollisionLimit(panda, [("panda_link1", "nowhere")])
    with pytest.raises(InputError, match="no link geometry"):
        ObstacleLimit(panda.with_geometry(()), [ball])


def test_a_link_inside_an_obstacle_is_pushed_out_or_refused(panda: rd.Robot) -> None:
    """Below d_safe the row's bound is negative: the step moves the pair apart."""
    ball = Obstacle("ball", Sphere(rd.tool_pose(panda, READY)[:3, 3], 0.03))
    lim = ObstacleLimit(panda, [ball], d_safe=0.02, influence=0.1, gain=0.5)
    st = KinematicState(panda, READY)
    G, h = lim.constraint(st, 0.01)
    assert (h < 0).any()
    qd = solve_ik(panda, st, [DampingTask(1e-3)], [lim], dt=0.01)
    assert np.all(G @ qd <= h + 1e-9)
    c0 = clearance(panda, READY, [ball], mode="capsules")
    c1 = clearance(panda, READY + 0.01 * qd, [ball], mode="capsules")
    assert c0 is not None and c1 is not None and c1.distance > c0.distance
    # an impossible push against a frozen robot is an infeasible step, said as such
    with pytest.raises(NumericalError, match="infeasible"):
        solve_ik(panda, st, [DampingTask(1e-3)], [lim, VelocityLimit(panda, 1e-9)], dt=0.01)


def test_compiled_capsule_box_equals_coal() -> None:
    """The compiled capsule-box distance against coal's (GJK/EPA), inside and out."""
    pytest.importorskip("coal")
    from redundancy.geometry.exact import _capsule_geometry, _coal, obstacle_shape, pair_distance

    rng = np.random.default_rng(5)
    inside = 0
    for _ in range(400):
        box = Box(rng.normal(size=3) * 0.2, rng.uniform(0.02, 0.3, 3),
                  from_rpy((0, 0, 0), rng.uniform(-3, 3, 3))[:3, :3])  # fmt: skip
        a = rng.normal(size=3) * 0.3
        cap = Capsule(a, a + rng.normal(size=3) * 0.2, rng.uniform(0.01, 0.1))
        ours = signed_distance(cap, box).distance
        g1, T1 = _capsule_geometry(_coal(), cap)
        g2, T2 = obstacle_shape(box)
        assert ours == pytest.approx(pair_distance(g1, T1, g2, T2)[0], abs=1e-6)
        inside += ours < 0
    assert inside > 20


def test_a_fold_into_itself_stops_at_d_safe(panda_urdf: rd.Robot) -> None:
    """A posture task that folds the hand back into link 2 (a posture that analyze reads
    as a self-penetration) goes through without the limit; with SelfCollisionLimit over the
    SRDF's pairs the smallest self-clearance stays at d_safe."""
    from redundancy.tasks import PostureTask

    srdf = srdf_beside(erd_urdf(PANDA))
    folded = np.array([1.87, -0.3, 1.91, -3.04, -0.78, 0.28, 0.88])
    start = np.array([0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    measure = SelfCollisionLimit(panda_urdf, srdf=srdf, influence=10.0)
    d_safe = 0.01

    def run(limit: SelfCollisionLimit | None) -> float:
        q, qd, dt, low = start.copy(), np.zeros(7), 0.01, np.inf
        tasks = [PostureTask(panda_urdf, folded, gain=0.02), DampingTask(1e-3)]
        limits = [JointPositionLimit(panda_urdf), VelocityLimit(panda_urdf)]
        limits += [limit] if limit is not None else []
        for _ in range(200):
            qd = solve_ik(panda_urdf, q, tasks, limits, dt=dt, qdot_prev=qd)
            q = q + dt * qd
            low = min(low, measure.smallest(KinematicState(panda_urdf, q)))
        return low

    assert run(None) < 0
    held = run(SelfCollisionLimit(panda_urdf, srdf=srdf, d_safe=d_safe, influence=0.06))
    assert d_safe - 5e-4 < held < d_safe + 5e-3
