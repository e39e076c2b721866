"""Issue 22: collision geometry a user can trust.

The oracle is built here straight from example-robot-data's Panda URDF, independently
of the project's loader: yourdfpy's own forward kinematics, the collision meshes read
with trimesh and taken as their convex hulls, the fingers' boxes, and coal's signed
distance. The project's clearance must never be above it.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np
import pytest

from redundancy.cli.main import main
from redundancy.errors import InputError
from redundancy.geometry import Box, Capsule, Obstacle, Sphere, signed_distance
from redundancy.geometry.clearance import clearance, clearances, frame_pose
from redundancy.geometry.links import enclosing_capsule
from redundancy.geometry.selfcollision import (
    collision_pairs,
    disabled_pairs,
    self_clearance,
    srdf_beside,
)
from redundancy.geometry.spec import parse_obstacle
from redundancy.kinematics import forward_kinematics
from redundancy.models import get_model, load_urdf
from redundancy.transforms import from_rpy
from robot_data import erd_urdf

coal = pytest.importorskip("coal")
trimesh = pytest.importorskip("trimesh")
yourdfpy = pytest.importorskip("yourdfpy")

PANDA = "panda_description/urdf/panda.urdf"
#: random postures of the "never optimistic" test (the issue asks for 1,000: the default)
SAMPLES = int(os.environ.get("REDUNDANCY_COLLISION_SAMPLES", "1000"))
HAND = ("panda_hand", "panda_leftfinger", "panda_rightfinger")


class MeshOracle:
    """The true signed distance from the Panda's collision hulls to a sphere."""

    def __init__(self) -> None:
        p = erd_urdf(PANDA)
        self.urdf = yourdfpy.URDF.load(p, build_scene_graph=True, load_meshes=False,
                                       load_collision_meshes=False)  # fmt: skip
        self.shapes: list[tuple[str, np.ndarray, Any, np.ndarray]] = []
        for name, link in self.urdf.link_map.items():
            for col in link.collisions:
                g = col.geometry
                origin = np.eye(4) if col.origin is None else np.asarray(col.origin)
                if g.mesh is not None:
                    f = yourdfpy.filename_handler_magic(g.mesh.filename, dir=os.path.dirname(p))
                    hull = trimesh.load(f, force="mesh").convex_hull
                    verts = np.asarray(hull.vertices, dtype=float)
                    v = coal.StdVec_Vec3s()
                    for x in verts:
                        v.append(x)
                    self.shapes.append((name, origin, coal.Convex.convexHull(v, False, ""), verts))
                elif g.box is not None:
                    h = 0.5 * np.asarray(g.box.size, dtype=float)
                    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1)
                                        for z in (-1, 1)]) * h  # fmt: skip
                    self.shapes.append((name, origin, coal.Box(*g.box.size), corners))

    def poses(self, q: np.ndarray) -> list[np.ndarray]:
        cfg = {f"panda_joint{i + 1}": float(q[i]) for i in range(7)}
        cfg.update(panda_finger_joint1=0.0, panda_finger_joint2=0.0)
        self.urdf.update_cfg(cfg)
        return [self.urdf.get_transform(nm, "panda_link0") @ o for nm, o, _, _ in self.shapes]

    def distance(self, q: np.ndarray, center: np.ndarray, radius: float) -> float:
        s, ts = coal.Sphere(radius), coal.Transform3s(np.eye(3), center)
        best = np.inf
        for (_, _, g, _), T in zip(self.shapes, self.poses(q), strict=True):
            req = coal.DistanceRequest()
            req.enable_signed_distance = True
            req.gjk_tolerance = 1e-9
            res = coal.DistanceResult()
            tf = coal.Transform3s(T[:3, :3].copy(), T[:3, 3].copy())
            best = min(best, coal.distance(g, tf, s, ts, req, res))
        return float(best)


@pytest.fixture(scope="module")
def oracle() -> MeshOracle:
    return MeshOracle()


@pytest.fixture(scope="module")
def urdf_panda():  # type: ignore[no-untyped-def]
    return load_urdf(erd_urdf(PANDA), tip="panda_link8")


def _within(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each point to segment a-b."""
    ab = b - a
    L2 = float(ab @ ab)
    t = np.clip((points - a) @ ab / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(points))
    return np.linalg.norm(points - (a + np.outer(t, ab)), axis=1)


def test_catalog_panda_capsules_enclose_the_mesh_hulls(oracle: MeshOracle) -> None:
    """Every hull vertex (and finger-box corner) lies inside a capsule on its link's frame.
    Rigid per link: checked once in the link frames, which the catalog shares with the
    URDF (checked at random q below)."""
    robot = get_model("panda")
    zero = np.zeros(7)
    frames = forward_kinematics(robot, zero)
    for (name, _, _, verts), T in zip(oracle.shapes, oracle.poses(zero), strict=True):
        world = verts @ T[:3, :3].T + T[:3, 3]
        frame = -1 if name == "panda_link0" else (6 if name in HAND else int(name[-1]) - 1)
        F = np.asarray(robot.base) if frame < 0 else frames[frame]
        local = (world - F[:3, 3]) @ F[:3, :3]
        caps = [g.capsule for g in robot.geometry if g.frame == frame]
        worst = np.min([_within(local, np.asarray(c.a), np.asarray(c.b)) - c.radius
                        for c in caps], axis=0)  # fmt: skip
        assert worst.max() <= 1e-9, f"{name}: a vertex {worst.max():.4f} m outside"


def test_catalog_frames_are_the_urdf_link_frames(oracle: MeshOracle) -> None:
    robot = get_model("panda")
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-2.5, 2.5, 7)
        frames = forward_kinematics(robot, q)
        oracle.poses(q)
        for i in range(7):
            T = oracle.urdf.get_transform(f"panda_link{i + 1}", "panda_link0")
            np.testing.assert_allclose(frames[i], T, atol=1e-9)


def test_urdf_tip_link8_carries_the_hand_and_fingers(urdf_panda) -> None:  # type: ignore[no-untyped-def]
    names = {g.name for g in urdf_panda.geometry}
    assert set(HAND) <= names
    for g in urdf_panda.geometry:
        assert g.exact is not None
        P = g.exact.points()
        d = _within(P, np.asarray(g.capsule.a), np.asarray(g.capsule.b)) - g.capsule.radius
        assert d.max() <= 1e-9, f"{g.name}: its capsule misses the shape by {d.max()} m"
        if g.name.startswith("panda_link") and g.name != "panda_link0":
            assert g.exact.kind == "convex"


def test_enclosing_capsule_encloses_random_clouds() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        P = rng.normal(size=(50, 3)) * rng.uniform(0.01, 0.3, 3)
        c = enclosing_capsule(P)
        d = _within(P, np.asarray(c.a), np.asarray(c.b))
        assert d.max() <= c.radius + 1e-12
        # and it is tight: some point touches the surface
        assert d.max() >= c.radius - 1e-9


def _placements(robot, n: int, seed: int):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    lo = np.array([j.lower for j in robot.joints])
    hi = np.array([j.upper for j in robot.joints])
    for _ in range(n):
        q = rng.uniform(lo, hi)
        F = forward_kinematics(robot, q)
        li = int(rng.integers(-1, 7))
        base = np.eye(4) if li < 0 else F[li]
        d = rng.normal(size=3)
        center = base[:3, 3] + d / np.linalg.norm(d) * 0.4 * rng.uniform() ** (1 / 3)
        yield q, center, float(rng.uniform(0.03, 0.15))


def test_never_optimistic_on_the_panda(oracle: MeshOracle, urdf_panda) -> None:  # type: ignore[no-untyped-def]
    """The issue's 'what must hold', at SAMPLES random q within the limits."""
    cat = get_model("panda")
    rows = []
    for q, c, r in _placements(cat, SAMPLES, seed=22):
        ob = [Obstacle("ball", Sphere(c, r))]
        truth = oracle.distance(q, c, r)
        got = [clearance(cat, q, ob, "capsules"), clearance(cat, q, ob, "exact"),
               clearance(urdf_panda, q, ob, "capsules"), clearance(urdf_panda, q, ob, "exact")]  # fmt: skip
        rows.append([truth, *(g.distance for g in got if g is not None)])
    A = np.array(rows)
    truth, reported = A[:, :1], A[:, 1:]
    assert np.all(reported <= truth + 1e-6), (reported - truth).max(axis=0)
    inside = truth[:, 0] < 0
    assert inside.sum() > 10  # the placements do reach into the links
    assert np.all(reported[inside] < 0)
    np.testing.assert_allclose(A[:, 4], A[:, 0], atol=1e-6)  # URDF exact = the hulls
    shortfall = np.median(truth - reported, axis=0)
    assert shortfall[0] <= 0.015 and shortfall[2] <= 0.015, shortfall


def _analyze(argv: list[str], capsys: pytest.CaptureFixture[str]) -> dict[str, Any]:
    code = main(["analyze", *argv, "--json"])
    assert code == 0
    out: dict[str, Any] = json.loads(capsys.readouterr().out)
    return out


def test_analyze_json_clearance_is_never_optimistic(oracle: MeshOracle, capsys) -> None:  # type: ignore[no-untyped-def]
    """The issue's wording: `analyze --obstacle ... --json`'s clearance, on the catalog
    Panda and the URDF Panda with --tip panda_link8 (a few placements: the CLI is slow)."""
    cat = get_model("panda")
    urdf = ["--urdf", erd_urdf(PANDA), "--tip", "panda_link8"]
    for q, c, r in _placements(cat, 8, seed=5):
        truth = oracle.distance(q, c, r)
        args = ["--q", ",".join(repr(float(x)) for x in q),
                "--obstacle", "sphere:" + ",".join(repr(float(x)) for x in (*c, r))]  # fmt: skip
        d_cat = _analyze(["panda", *args], capsys)
        assert d_cat["clearance_mode"] == "capsules"
        assert d_cat["clearance"] <= truth + 1e-6
        d_ex = _analyze([*urdf, *args], capsys)
        assert d_ex["clearance_mode"] == "exact"
        assert d_ex["clearance"] == pytest.approx(truth, abs=1e-6)
        assert d_ex["nearest_link"] in {g.name for g in load_urdf(erd_urdf(PANDA),
                                                                   tip="panda_link8").geometry}  # fmt: skip
        d_cap = _analyze([*urdf, *args, "--clearance-mode", "capsules"], capsys)
        assert d_cap["clearance"] <= d_ex["clearance"] + 1e-9
    data = _analyze(["panda", "--q", "0,0,0,-1.5,0,1.5,0"], capsys)
    assert data["clearance"] is None and data["clearance_mode"] is None


@pytest.mark.parametrize(
    "spec",
    ["sphere:1,2,3,-1", "sphere:1,2,nan,1", "sphere:1,2,3,inf", "cone:1,2,3", "box:1,2,3,1,1",
     "box:0,0,0,1,0,1", "sphere:1,2,3,4,5", "sphere", "capsule:0,0,0,1,1,1,0", "sphere:1,2,x,1",
     "box:0,0,0,1,1,1,0,nan,0"],
)  # fmt: skip
def test_bad_obstacle_specs_get_one_error_line(spec: str, capsys) -> None:  # type: ignore[no-untyped-def]
    code = main(["analyze", "panda", "--q", "0,0,0,-1.5,0,1.5,0", "--obstacle", spec])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("redundancy: error: ") and err.count("\n") == 1, err


def test_obstacle_specs_build_the_shapes() -> None:
    s = parse_obstacle("sphere: 0.1, 0.2, 0.3, 0.05").shape
    assert isinstance(s, Sphere) and s.radius == 0.05
    np.testing.assert_allclose(np.asarray(s.center), [0.1, 0.2, 0.3])
    b = parse_obstacle("box:1,2,3,0.2,0.4,0.6,0,0,1.5707963267948966").shape
    assert isinstance(b, Box)
    np.testing.assert_allclose(np.asarray(b.half_extents), [0.1, 0.2, 0.3])
    np.testing.assert_allclose(np.asarray(b.rotation)[:, 0], [0, 1, 0], atol=1e-12)
    c = parse_obstacle("capsule:0,0,0,0,0,1,0.1").shape
    assert isinstance(c, Capsule) and c.length == pytest.approx(1.0)


def test_compiled_python_and_coal_capsules_agree() -> None:
    """The three ways of measuring the catalog capsules give one number: the compiled
    kernel, the Python closed forms (spheres, capsules, boxes) and coal."""
    robot = get_model("panda")
    rng = np.random.default_rng(8)
    for _ in range(30):
        q = rng.uniform(robot.lower, robot.upper)
        frames = forward_kinematics(robot, q)
        c = rng.uniform(-0.6, 0.6, 3) + np.array([0, 0, 0.5])
        R = from_rpy((0, 0, 0), rng.uniform(-3, 3, 3))[:3, :3]
        for ob in (Obstacle("s", Sphere(c, rng.uniform(0.03, 0.15))),
                   Obstacle("c", Capsule(c, c + rng.normal(size=3) * 0.2, 0.05)),
                   Obstacle("b", Box(c, rng.uniform(0.02, 0.2, 3), R))):  # fmt: skip
            fast = clearances(robot, frames, [ob], "capsules")
            ref = [signed_distance(g.capsule.transformed(frame_pose(robot, frames, g.frame)),
                                   ob.shape).distance for g in robot.geometry]  # fmt: skip
            exact = clearances(robot, frames, [ob], "exact")
            got = np.array([x.distance for x in fast])
            np.testing.assert_allclose(got, ref, atol=1e-6)
            np.testing.assert_allclose([x.distance for x in exact], ref, atol=1e-6)


def test_exact_witness_points_lie_on_the_shapes(urdf_panda) -> None:  # type: ignore[no-untyped-def]
    """The witness points are the distance apart (their gap is the separating normal)."""
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(urdf_panda.lower, urdf_panda.upper)
        ob = Obstacle("b", Sphere(rng.uniform(-0.5, 0.5, 3) + np.array([0, 0, 0.5]), 0.05))
        c = clearance(urdf_panda, q, [ob], "exact")
        assert c is not None
        gap = float(np.linalg.norm(c.point_link - c.point_obstacle))
        assert gap == pytest.approx(abs(c.distance), abs=1e-6)
        center = np.asarray(ob.shape.center)  # type: ignore[union-attr]
        assert np.linalg.norm(c.point_obstacle - center) == pytest.approx(0.05, abs=1e-6)


def test_unknown_mode_is_refused() -> None:
    with pytest.raises(InputError, match="clearance mode"):
        clearance(get_model("panda"), np.zeros(7), [Obstacle("s", Sphere((1, 0, 0), 0.1))], "mesh")


def test_simulate_measures_obstacles_from_the_command_line(capsys) -> None:  # type: ignore[no-untyped-def]
    """A model run with --obstacle reports the run's smallest capsule clearance, which
    matches the clearance of the postures it passed through."""
    spec = "sphere:0.5,0.1,0.5,0.05"
    code = main(["simulate", "panda", "--q0", "0,0,0,-1.5,0,1.5,0", "--velocity",
                 "0,0.05,0,0,0,0", "--duration", "1", "--obstacle", spec, "--json"])  # fmt: skip
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    robot = get_model("panda")
    ob = [parse_obstacle(spec)]
    qs = np.asarray(data["series"]["q"])
    per = [c.distance for q in qs if (c := clearance(robot, q, ob, "capsules")) is not None]
    # the series is 100 Hz, the run's own steps may fall between its samples
    assert data["summary"]["min_clearance"] <= min(per) + 1e-9
    assert data["summary"]["min_clearance"] == pytest.approx(min(per), abs=2e-3)
    code = main(["simulate", "yoshikawa-fig8", "--obstacle", "box:0,0,0,1,1"])
    assert code == 2


def test_simulate_gives_the_command_lines_obstacles_to_the_law(capsys) -> None:  # type: ignore[no-untyped-def]
    """Before: a model run measured --obstacle but did not give it to the law: the
    clearance law said it "needs obstacles", and qp-manipulability drove the fingers into
    a ball beside the tool's path as the pseudo-inverse law does. Now the law keeps clear
    of it, and a law that cannot keep clearance says so."""
    args = ["simulate", "panda", "--q0", "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4", "--velocity",
            "0,0.05,0,0,0,0", "--duration", "3", "--obstacle", "sphere:0.3,0.3,0.5,0.05",
            "--json"]  # fmt: skip
    least = {}
    for law in ("pseudoinverse", "qp-manipulability", "clearance"):
        assert main([*args, "--controller", law]) == 0, law
        least[law] = json.loads(capsys.readouterr().out)["summary"]["min_clearance"]
    assert least["pseudoinverse"] < 0  # the fingers go into the ball
    assert least["qp-manipulability"] > 0.015  # its clearance rows stop them 2 cm short
    assert main([*args, "--controller", "tasks-manipulability"]) == 2
    assert "takes no obstacles" in capsys.readouterr().err


def test_self_clearance_is_coal_over_the_srdf_pairs(oracle: MeshOracle, urdf_panda) -> None:  # type: ignore[no-untyped-def]
    """At 100 random q, the self-clearance equals the meshes' hulls' minimum over the
    pairs the SRDF leaves enabled (the oracle's own shapes and poses)."""
    srdf = srdf_beside(erd_urdf(PANDA))
    assert srdf is not None
    off = disabled_pairs(srdf)
    assert frozenset(("panda_link0", "panda_link1")) in off
    pairs = collision_pairs(urdf_panda, off)
    names = {nm for nm, _, _, _ in oracle.shapes}
    want = {frozenset((a, b)) for a in names for b in names if a != b} - off
    assert {frozenset(p) for p in pairs} == want
    rng = np.random.default_rng(11)
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = 1e-9
    for _ in range(100):
        q = rng.uniform(urdf_panda.lower, urdf_panda.upper)
        poses = oracle.poses(q)
        best = np.inf
        for i, (na, _, ga, _) in enumerate(oracle.shapes):
            for j, (nb, _, gb, _) in enumerate(oracle.shapes):
                if j <= i or frozenset((na, nb)) not in want:
                    continue
                Ta, Tb = poses[i], poses[j]
                res = coal.DistanceResult()
                d = coal.distance(ga, coal.Transform3s(Ta[:3, :3].copy(), Ta[:3, 3].copy()),
                                  gb, coal.Transform3s(Tb[:3, :3].copy(), Tb[:3, 3].copy()),
                                  req, res)  # fmt: skip
                best = min(best, d)
        sc = self_clearance(urdf_panda, q, pairs)
        assert sc is not None
        assert sc.distance == pytest.approx(best, abs=1e-6)


def test_a_folded_posture_is_a_negative_self_clearance(urdf_panda, capsys) -> None:  # type: ignore[no-untyped-def]
    """The hand folded back into link 2 (found by a random search within the limits)."""
    q = [1.87, -0.3, 1.91, -3.04, -0.78, 0.28, 0.88]
    sc = self_clearance(urdf_panda, q, [("panda_link2", "panda_hand")])
    assert sc is not None and sc.distance < -0.01
    code = main(["analyze", "--urdf", erd_urdf(PANDA), "--tip", "panda_link8", "--q",
                 ",".join(map(str, q)), "--self-collision", "--json"])  # fmt: skip
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["self_clearance"] <= sc.distance + 1e-9
    assert data["self_collision_pairs"].startswith("SRDF")
    # a posture at rest is clear of itself
    rest = [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0]
    rest_sc = self_clearance(urdf_panda, rest, collision_pairs(urdf_panda, disabled_pairs(
        srdf_beside(erd_urdf(PANDA)) or "")))  # fmt: skip
    assert rest_sc is not None and rest_sc.distance > 0


def test_srdf_needs_self_collision_and_a_readable_file(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    q = "0,0,0,-1.5,0,1.5,0"
    assert main(["analyze", "panda", "--q", q, "--srdf", "x.srdf"]) == 2
    bad = tmp_path / "bad.srdf"
    bad.write_text("<robot><disable_collisions link1=")
    assert main(["analyze", "panda", "--q", q, "--self-collision", "--srdf", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("redundancy: error: ") == 2 and err.count("\n") == 2, err


# -- scenes from a file, mesh obstacles, reach --obstacle (the rest of issue 22 item 4) --


def _scene(tmp_path: Any, obstacles: list[Any]) -> str:
    p = tmp_path / "scene.json"
    p.write_text(json.dumps({"obstacles": obstacles}))
    return str(p)


def test_a_mesh_obstacle_measures_as_its_box(tmp_path: Any) -> None:
    """A box written as an STL mesh (placed by xyz and rpy) gives the clearance of the same
    box given as a box, in both modes, on the catalog and the URDF Panda."""
    from redundancy.geometry.scene import load_scene

    trimesh.creation.box(extents=[0.2, 0.3, 0.1]).export(tmp_path / "blk.stl")
    rpy = [0.1, -0.2, 0.3]
    scene = _scene(tmp_path, [{"type": "mesh", "name": "blk", "file": "blk.stl",
                               "xyz": [0.4, 0.2, 0.5], "rpy": rpy}])  # fmt: skip
    (mesh,) = load_scene(scene)
    assert mesh.name == "blk" and mesh.shape.faces.shape[1] == 3
    box = Obstacle("blk", Box([0.4, 0.2, 0.5], [0.1, 0.15, 0.05], from_rpy((0, 0, 0), rpy)[:3, :3]))
    rng = np.random.default_rng(8)
    for robot in (get_model("panda"), load_urdf(erd_urdf(PANDA), tip="panda_link8")):
        for _ in range(10):
            q = robot.lower + rng.random(robot.n) * (robot.upper - robot.lower)
            for mode in ("capsules", "exact"):
                a, b = clearance(robot, q, [mesh], mode), clearance(robot, q, [box], mode)
                assert a is not None and b is not None
                assert a.distance == pytest.approx(b.distance, abs=1e-6)


def test_a_scene_file_gives_the_obstacles_of_its_specs(tmp_path: Any, capsys) -> None:  # type: ignore[no-untyped-def]
    """Every type of entry, and a spec string, equal the --obstacle specs they write."""
    from redundancy.geometry.scene import load_scene

    scene = _scene(tmp_path, [
        {"type": "sphere", "name": "ball", "center": [0.5, 0.1, 0.5], "radius": 0.05},
        {"type": "box", "center": [0.5, 0, 0.2], "size": [0.6, 0.8, 0.2], "rpy": [0, 0, 0.4]},
        {"type": "capsule", "a": [0.2, 0.2, 0.8], "b": [0.4, 0.2, 0.8], "radius": 0.03},
        "sphere:0.3,-0.3,0.6,0.05",
    ])  # fmt: skip
    obs = load_scene(scene)
    assert [o.name for o in obs] == ["ball", "scene2", "scene3", "scene4"]
    specs = ["sphere:0.5,0.1,0.5,0.05", "box:0.5,0,0.2,0.6,0.8,0.2,0,0,0.4",
             "capsule:0.2,0.2,0.8,0.4,0.2,0.8,0.03", "sphere:0.3,-0.3,0.6,0.05"]  # fmt: skip
    q = "0,-0.785,0,-2.356,0,1.571,0.785"
    for ob, spec in zip(obs, specs, strict=True):
        one = _scene(tmp_path, [{"type": "sphere", "center": [9, 9, 9], "radius": 0.1}])
        with_file = _analyze(["panda", "--q", q, "--scene", one, "--obstacle", spec], capsys)
        alone = _analyze(["panda", "--q", q, "--obstacle", spec], capsys)
        assert with_file["clearance"] == pytest.approx(alone["clearance"], abs=1e-12)
        c = clearance(get_model("panda"), [float(x) for x in q.split(",")], [ob], "capsules")
        assert c is not None and c.distance == pytest.approx(alone["clearance"], abs=1e-12)


@pytest.mark.parametrize(
    "content",
    [
        '{"obstacles": [{"type": "sphere", "center": [0, 0, 1], "radius": 0.1, "colour": 1}]}',
        '{"obstacles": [{"type": "cone", "center": [0, 0, 1]}]}',
        '{"obstacles": [{"type": "sphere", "center": [0, 0], "radius": 0.1}]}',
        '{"obstacles": [{"type": "sphere", "center": [0, 0, 1], "radius": -0.1}]}',
        '{"obstacles": [{"type": "sphere", "center": [0, NaN, 1], "radius": 0.1}]}',
        '{"obstacles": [{"type": "box", "center": [0, 0, 1]}]}',
        '{"obstacles": [{"type": "mesh", "file": "nowhere.stl"}]}',
        '{"obstacles": [{"type": "mesh", "file": "junk.stl"}]}',
        '{"obstacles": ["sphere:1,2,3"]}',
        '{"obstacle": []}',
        '{"obstacles": [{"type": "sphere", "name": "a", "center": [0, 0, 1], "radius": 0.1},'
        ' {"type": "sphere", "name": "a", "center": [0, 0, 2], "radius": 0.1}]}',
        "not json",
        None,
    ],
)
def test_bad_scene_files_get_one_error_line(tmp_path: Any, content: str | None, capsys) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "junk.stl").write_text("solid junk\nendsolid junk\n")
    path = tmp_path / "scene.json"
    if content is not None:
        path.write_text(content)
    for cmd in (["analyze", "panda", "--q", "0,0,0,-1.5,0,1.5,0"],
                ["reach", "panda", "--q0", "0,0,0,-1.5,0,1.5,0", "--goal", "0.4,0,0.5"],
                ["view", "panda", "--port", "0"]):  # fmt: skip
        code = main([*cmd, "--scene", str(path)])
        err = capsys.readouterr().err
        assert code == 2
        assert err.startswith("redundancy: error: ") and err.count("\n") == 1, err


def test_reach_with_obstacles_keeps_d_safe_or_reports_the_path(capsys) -> None:  # type: ignore[no-untyped-def]
    """reach --goal FRAME=... --obstacle: the ObstacleLimit holds the links d_safe from a
    table the goal lies under; a law's reach reports the smallest clearance of its path."""
    q0 = "0,-0.785,0,-2.356,0,1.571,0.785"
    table = "box:0.5,0,0.2,0.6,0.8,0.2"
    assert main(["reach", "panda", "--q0", q0, "--goal", "tool=0.45,0,0.15", "--obstacle", table,
                 "--d-safe", "0.03", "--max-steps", "150", "--json"]) == 0  # fmt: skip
    data = json.loads(capsys.readouterr().out)
    assert data["outcome"] == "missed" and data["clearance_mode"] == "capsules"
    assert 0.03 - 1e-3 < data["clearance"] <= 0.03 + 1e-3
    assert main(["reach", "panda", "--q0", q0, "--goal", "0.45,0,0.15", "--obstacle", table,
                 "--controller", "rrmc", "--max-steps", "60", "--json"]) == 0  # fmt: skip
    data = json.loads(capsys.readouterr().out)
    robot = get_model("panda")
    ob = [parse_obstacle(table)]
    assert data["clearance"] < 0  # rrmc does not know about obstacles: it goes through
    assert data["nearest_obstacle"] == "obstacle1"
    final = clearance(robot, data["q_final"], ob, "capsules")
    assert final is not None and data["clearance"] <= final.distance + 1e-12
    assert main(["reach", "panda", "--q0", q0, "--goal", "0.45,0,0.15", "--d-safe", "0.1"]) == 2
    assert "--d-safe goes with" in capsys.readouterr().err


def test_catalog_ur5_capsules_enclose_the_mesh_hulls() -> None:
    """The catalog UR5's capsules enclose the convex hulls of example-robot-data's UR5
    collision meshes, carried into the DH frames (the URDF's base turned by pi about z),
    at random q: every hull vertex lies within its capsule."""
    urdf = load_urdf(erd_urdf("ur_description/urdf/ur5_robot.urdf"))
    cat = get_model("ur5")
    by_name = {g.name: g for g in cat.geometry}
    assert set(by_name) == {g.name for g in urdf.geometry}
    Rz = np.diag([-1.0, -1.0, 1.0, 1.0])
    rng = np.random.default_rng(11)
    worst = -np.inf
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        Fu, Fc = forward_kinematics(urdf, q), forward_kinematics(cat, q)
        assert np.allclose(Rz @ Fu[-1][:, 3], Fc[-1][:, 3], atol=1e-9)  # the same tool point
        for g in urdf.geometry:
            assert g.exact is not None
            Tu = frame_pose(urdf, Fu, g.frame)
            P = (Rz[:3, :3] @ (g.exact.points() @ Tu[:3, :3].T + Tu[:3, 3]).T).T
            c = by_name[g.name]
            cap = c.capsule.transformed(frame_pose(cat, Fc, c.frame))
            a, b = np.asarray(cap.a), np.asarray(cap.b)
            ab = b - a
            t = np.clip((P - a) @ ab / max(float(ab @ ab), 1e-24), 0.0, 1.0)
            out = np.linalg.norm(P - (a + np.outer(t, ab)), axis=1) - cap.radius
            worst = max(worst, float(out.max()))
    assert worst <= 1e-9


def test_the_viewer_draws_mesh_and_turned_box_obstacles() -> None:
    """RobotScene.build_obstacles: a mesh obstacle as its hull's triangles, a box turned
    as its rotation (a recording stand-in for viser's scene)."""
    from types import SimpleNamespace

    from redundancy.geometry import Mesh
    from redundancy.viewer.scene import RobotScene

    calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = []

    class Scene:
        def __getattr__(self, name: str) -> Any:
            def add(*args: Any, **kw: Any) -> object:
                calls.append((name, args, kw))
                return object()

            return add

    hull = trimesh.creation.box(extents=[0.1, 0.2, 0.3])
    R = from_rpy((0, 0, 0), (0.0, 0.0, np.pi / 2))[:3, :3]
    obs = [Obstacle("m", Mesh(hull.vertices, hull.faces)),
           Obstacle("b", Box([0.5, 0, 0.2], [0.1, 0.2, 0.05], R))]  # fmt: skip
    RobotScene(SimpleNamespace(scene=Scene()), get_model("panda"), obs).build_obstacles()
    (mesh_call,) = [c for c in calls if c[0] == "add_mesh_simple"]
    assert mesh_call[1][1].shape == (8, 3) and mesh_call[1][2].shape == (12, 3)
    (box_call,) = [c for c in calls if c[0] == "add_box"]
    w = box_call[2]["wxyz"]
    assert np.allclose(np.abs(w), [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-12)


def test_catalog_iiwa14_capsules_enclose_the_mesh_hulls() -> None:
    """The catalog iiwa14's capsules enclose the convex hulls of rtb-data's LBR iiwa 14
    R820 collision meshes (example-robot-data has no iiwa; rtb-data comes with
    roboticstoolbox-python), placed by that URDF's own kinematics at 50 random q within
    the limits: every hull vertex lies within its link's capsule."""
    rtbdata = pytest.importorskip("rtbdata")
    root = os.path.join(os.path.dirname(rtbdata.__file__), "xacro", "kuka_description",
                        "kuka_lbr_iiwa")  # fmt: skip
    urdf = yourdfpy.URDF.load(os.path.join(root, "urdf", "lbr_iiwa_14_r820.urdf"),
                              build_scene_graph=True, load_meshes=False,
                              load_collision_meshes=False)  # fmt: skip
    hulls = {}
    for name, link in urdf.link_map.items():
        for col in link.collisions:
            assert col.geometry.mesh is not None
            rel = col.geometry.mesh.filename.replace("package://kuka_lbr_iiwa_support/", "")
            hull = trimesh.load(os.path.join(root, rel), force="mesh").convex_hull
            origin = np.eye(4) if col.origin is None else np.asarray(col.origin)
            hulls[name] = np.asarray(hull.vertices) @ origin[:3, :3].T + origin[:3, 3]
    assert set(hulls) == {"base_link", *(f"link_{i}" for i in range(1, 8))}
    cat = get_model("iiwa14")
    caps = {g.name: g for g in cat.geometry}
    own = {"base_link": "base", **{f"link_{i}": f"link{i}" for i in range(1, 8)}}
    rng = np.random.default_rng(14)
    worst = -np.inf
    for _ in range(50):
        q = rng.uniform(cat.lower, cat.upper)
        urdf.update_cfg({f"joint_a{i + 1}": float(q[i]) for i in range(7)})
        F = forward_kinematics(cat, q)
        tool = urdf.get_transform("tool0", "base_link")
        assert np.allclose(tool[:3, 3], F[-1][:3, 3], atol=1e-3)  # the same arm, to 1 mm
        for name, verts in hulls.items():
            T = urdf.get_transform(name, "base_link")
            P = verts @ T[:3, :3].T + T[:3, 3]
            g = caps[own[name]]
            cap = g.capsule.transformed(frame_pose(cat, F, g.frame))
            out = _within(P, np.asarray(cap.a), np.asarray(cap.b)) - cap.radius
            worst = max(worst, float(out.max()))
    assert worst <= 1e-9, f"a hull vertex {worst:.4f} m outside its capsule"
