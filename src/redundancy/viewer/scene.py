"""The 3-D scene of the viewer: nodes made once, then moved with the posture.

Links are capsules (thick lines with a sphere at each joint) fixed to their
frames; the fixed base geometry is drawn as a grey pedestal on a base plate;
a URDF's visual meshes follow their frames; the ellipsoid at the tool is a
unit sphere (or, for a planar arm, a unit disc in the plane with an outline)
whose scale and rotation are its principal axes. Moving the arm updates only
node poses and scales, so a drag sends a few numbers per node, not meshes.

The nodes are made by :meth:`RobotScene.build`, which the viewer calls when
the first browser connects (its panel first); :meth:`RobotScene.update`
before that only records the posture, which ``build`` then draws.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..geometry.clearance import clearances
from ..geometry.shapes import Capsule, Mesh, Obstacle, Sphere
from ..robot import Robot
from .ellipsoids import EllipsoidShape

__all__ = ["LIMIT_COLOR", "LINK_COLOR", "NEAR_LIMIT", "PEDESTAL_COLOR", "RobotScene", "wxyz"]

LINK_COLOR = (90, 140, 220)
JOINT_COLOR = (70, 110, 190)
PEDESTAL_COLOR = (110, 110, 118)
PLATE_COLOR = (80, 80, 86)
#: the ring of a joint within :data:`NEAR_LIMIT` of its range from a limit
LIMIT_COLOR = (230, 60, 40)
#: a joint this fraction of its range (or nearer) from a limit is marked on the arm
NEAR_LIMIT = 0.05
ELLIPSOID_OPACITY = 0.3  # the wrist stays visible through a 3-D ellipsoid
ELLIPSE_OPACITY = 0.75  # a planar ellipse lies over the links' plane


def wxyz(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of a rotation matrix (3, 3)."""
    t = R[0, 0] + R[1, 1] + R[2, 2]
    if t > 0.0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        k = int(np.argmax(np.diag(R)))
        i, j = (k + 1) % 3, (k + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + R[k, k] - R[i, i] - R[j, j], 1e-300))
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (R[j, i] - R[i, j]) / s
        q[1 + k] = 0.25 * s
        q[1 + i] = (R[i, k] + R[k, i]) / s
        q[1 + j] = (R[j, k] + R[k, j]) / s
    out = np.array(q)
    return out / np.linalg.norm(out)


def _unit_sphere(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere vertices (V, 3) and faces (F, 3): a subdivided icosahedron."""
    t = (1 + 5**0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t),
         (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]  # fmt: skip
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]  # fmt: skip
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int, cache: dict[tuple[int, int], int] = cache) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(verts, dtype=np.float32), np.array(faces, dtype=np.uint32)


def _unit_circle(k: int = 64) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, k + 1)
    return np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)


def _unit_disc(k: int = 64) -> tuple[np.ndarray, np.ndarray]:
    ring = _unit_circle(k)[:-1]
    verts = np.vstack([np.zeros((1, 3)), ring]).astype(np.float32)
    faces = np.array([(0, 1 + i, 1 + (i + 1) % k) for i in range(k)], dtype=np.uint32)
    return verts, faces


def _segments(path: np.ndarray) -> np.ndarray:
    return np.stack([path[:-1], path[1:]], axis=1).astype(np.float32)


def _darker(color: tuple[int, int, int], f: float = 0.6) -> tuple[int, int, int]:
    return (int(color[0] * f), int(color[1] * f), int(color[2] * f))


def _clearance_color(d: float) -> tuple[int, int, int]:
    if d <= 0:
        return (220, 40, 40)
    if d < 0.05:
        return (240, 160, 40)
    return (60, 170, 90)


#: a base capsule whose axis is more than this from the base's z is not drawn as an
#: upright pedestal [rad]
PEDESTAL_TILT = math.radians(20.0)


def _tilt(a: np.ndarray, b: np.ndarray) -> float:
    """The angle of the segment a -> b (3,) from the z axis [rad] (0 for a point)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    L = float(np.linalg.norm(d))
    return 0.0 if L < 1e-12 else math.acos(min(1.0, abs(float(d[2])) / L))


def _box_frame(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(centre (3,), rotation (3, 3), length) of a box whose local z runs from a to b."""
    d = b - a
    L = float(np.linalg.norm(d))
    z = d / L if L > 1e-12 else np.array([0.0, 0.0, 1.0])
    x = np.cross([0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    return 0.5 * (a + b), R, L


#: the collision geometry's colours, by mode, and their opacity
COLLISION_COLORS = {"capsules": (240, 150, 30), "exact": (150, 60, 200)}
COLLISION_OPACITY = 0.4


def _placed(verts: np.ndarray, faces: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(verts, dtype=float) @ T[:3, :3].T + T[:3, 3]
    return v.astype(np.float32), np.asarray(faces, dtype=np.uint32)


def _capsule_mesh(cap: Capsule) -> tuple[np.ndarray, np.ndarray]:
    """A capsule's surface (vertices (V, 3) in its frame [m], faces (F, 3))."""
    import trimesh

    a, b = np.asarray(cap.a, float), np.asarray(cap.b, float)
    c, R, length = _box_frame(a, b)
    m = trimesh.creation.capsule(height=max(length, 1e-9), radius=float(cap.radius),
                                 count=[16, 16])  # fmt: skip
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, c
    return _placed(m.vertices, m.faces, T)


def _exact_mesh(g: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """The URDF's collision shape of a link geometry as a surface in its frame (a
    primitive, or a mesh's convex hull); None where it has none."""
    import trimesh

    ex = g.exact
    if ex is None:
        return None
    pose = np.asarray(ex.pose, dtype=float)
    try:
        if ex.kind == "sphere":
            m = trimesh.creation.icosphere(subdivisions=2, radius=float(ex.size[0]))
        elif ex.kind == "box":
            m = trimesh.creation.box(extents=2.0 * np.asarray(ex.size, dtype=float))
        elif ex.kind == "cylinder":
            m = trimesh.creation.cylinder(radius=float(ex.size[0]), height=float(ex.size[1]),
                                          sections=24)  # fmt: skip
        elif ex.kind == "convex":
            m = trimesh.convex.convex_hull(np.asarray(ex.vertices, dtype=float).reshape(-1, 3))
            pose = np.eye(4)
        else:
            return None
    except Exception:  # a hull qhull refuses (flat or tiny): the capsule still shows it
        return None
    return _placed(m.vertices, m.faces, pose)


#: a visual mesh's colour when neither its file nor its URDF gives one
VISUAL_COLOR = (210, 210, 215)


def _rgb(color: Any) -> tuple[int, int, int] | None:
    """An RGB(A) colour of 0-255 integers as (r, g, b); None if it is not one."""
    try:
        c = np.asarray(color, dtype=float).ravel()
    except (TypeError, ValueError):
        return None
    if c.size < 3 or not np.all(np.isfinite(c[:3])):
        return None
    r, g, b = np.clip(np.round(c[:3]), 0, 255).astype(int)
    return (int(r), int(g), int(b))


def coloured_parts(vm: Any) -> list[tuple[np.ndarray, np.ndarray, tuple[int, int, int], float]]:
    """A URDF visual mesh ``vm`` as (vertices (V, 3) float32 in its frame [m], faces (F, 3)
    uint32, colour (r, g, b), opacity) per colour, as a robot viewer draws it (RViz,
    MeshCat): the URDF's ``<material>`` colour where the visual has one (``vm.rgba``), else
    each part in its mesh file's own material (a COLLADA file's), else a light grey.
    An unreadable file gives no part."""
    import trimesh

    try:
        loaded = trimesh.load(vm.path)
    except Exception:  # an unreadable visual mesh: the capsules still show the link
        return []
    meshes = loaded.dump() if isinstance(loaded, trimesh.Scene) else [loaded]
    urdf = getattr(vm, "rgba", None)
    groups: dict[tuple[int, int, int], tuple[list[np.ndarray], list[np.ndarray], int]] = {}
    opacity = 1.0
    for mesh in meshes:
        verts = np.asarray(getattr(mesh, "vertices", ()), dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(getattr(mesh, "faces", ()), dtype=np.int64).reshape(-1, 3)
        if not len(verts) or not len(faces):
            continue
        color: tuple[int, int, int] | None = None
        if urdf is not None:
            color = _rgb(255.0 * np.asarray(urdf))
            opacity = float(urdf[3])
        else:
            vis = getattr(mesh, "visual", None)
            try:
                if getattr(vis, "kind", None) == "texture":
                    color = _rgb(vis.material.main_color)  # type: ignore[union-attr]
                elif getattr(vis, "kind", None) in ("vertex", "face"):
                    color = _rgb(vis.main_color)  # type: ignore[union-attr]
            except Exception:  # a material trimesh cannot read: the default colour
                color = None
        key = color or VISUAL_COLOR
        vs, fs, count = groups.get(key, ([], [], 0))
        vs.append(verts)
        fs.append(faces + count)
        groups[key] = (vs, fs, count + len(verts))
    out = []
    for key, (vs, fs, _) in groups.items():
        verts = np.concatenate(vs) * np.asarray(vm.scale)
        verts = verts @ vm.origin[:3, :3].T + vm.origin[:3, 3]
        out.append((verts.astype(np.float32), np.concatenate(fs).astype(np.uint32), key,
                    min(max(opacity, 0.05), 1.0)))  # fmt: skip
    return out


#: colours of the named frames' ellipsoids (``view --frame``), in turn
FRAME_COLORS: tuple[tuple[int, int, int], ...] = (
    (30, 120, 220), (220, 50, 50), (40, 160, 60), (200, 140, 0), (150, 60, 200),
)  # fmt: skip


class RobotScene:
    """The scene nodes of one robot in a viser server."""

    def __init__(self, server: Any, robot: Robot, obstacles: Sequence[Obstacle] = ()) -> None:
        self.server = server
        self.robot = robot
        self.obstacles = tuple(obstacles)
        self.scene = server.scene
        self._links: list[tuple[int, Any, Any]] = []
        self._visuals: list[tuple[Any, Any]] = []
        self._visual_colors: list[tuple[tuple[int, int, int], ...]] = []
        #: the pedestal boxes drawn for the fixed base geometry (none under a base mesh)
        self.pedestals: list[Any] = []
        # the collision geometry shown (COLLISION_MODES), its nodes by mode: (frame, node)
        self._collision_mode = "off"
        self._collision: dict[str, list[tuple[int, Any]]] = {}
        self._obstacles: list[Any] = []
        self._ellipsoid: Any = None
        self._outline: Any = None
        self._axes_lines: Any = None
        self._color: tuple[int, int, int] = (0, 0, 0)
        self._built = False
        self._last: tuple[np.ndarray, EllipsoidShape, float, tuple[int, int, int]] | None = None
        # named frames' ellipsoids: (name, mesh, outline) and their last placement
        self._frame_nodes: list[tuple[str, Any, Any]] = []
        self._frame_last: list[tuple[np.ndarray, EllipsoidShape, float]] | None = None
        # a red sphere at each joint, shown while that joint is near a limit
        self._limit_nodes: list[Any] = []
        self._near = np.zeros(robot.n, dtype=bool)

    @property
    def visual_handles(self) -> list[tuple[Any, Any]]:
        """(visual mesh, scene handle) of every visual mesh read."""
        return list(self._visuals)

    @property
    def ellipsoid_color(self) -> tuple[int, int, int]:
        """The colour the ellipsoid is drawn in now (or will be, before :meth:`build`)."""
        return self._color

    @property
    def built(self) -> bool:
        """Whether the nodes have been made (:meth:`build`)."""
        return self._built

    # -- made once ---------------------------------------------------------------
    def build(self, color: tuple[int, int, int], with_capsules: bool) -> None:
        """Make the pedestal, the link capsules (if asked), the ellipsoid in ``color`` and
        the obstacles, at the posture of the last :meth:`update` (once; again a no-op)."""
        if self._built:
            return
        self.build_links(with_capsules=with_capsules)
        self.build_limit_marks()
        self.build_ellipsoid(color)
        self.build_obstacles()
        self._built = True
        if self._last is not None:
            self.update(*self._last)
        if self._frame_last is not None:
            self.update_frames(self._frame_last)
        if self._collision_mode != "off":  # chosen before the scene was made
            self.show_collision(self._collision_mode)

    def set_frames(self, names: Sequence[str]) -> None:
        """The named frames that get an ellipsoid of their own (velocity, position rows),
        each in its colour of :data:`FRAME_COLORS` (made now, or at :meth:`build`)."""
        self._frame_names = tuple(names)

    def frame_color(self, k: int) -> tuple[int, int, int]:
        """The colour of the k-th named frame's ellipsoid."""
        return FRAME_COLORS[k % len(FRAME_COLORS)]

    def _build_frames(self) -> None:
        sc = self.scene
        v, f = _unit_sphere()
        rings = [_unit_circle()[:, perm] for perm in ([0, 1, 2], [0, 2, 1], [2, 0, 1])]
        for k, name in enumerate(getattr(self, "_frame_names", ())):
            color = self.frame_color(k)
            mesh = sc.add_mesh_simple(f"/frames/{k}", v, f, color=color,
                                      opacity=ELLIPSOID_OPACITY, side="double",
                                      cast_shadow=False)  # fmt: skip
            outline = sc.add_line_segments(f"/frames/{k}_outline",
                                           np.concatenate([_segments(r) for r in rings]),
                                           _darker(color), thickness=1.5,
                                           thickness_units="screen")  # fmt: skip
            self._frame_nodes.append((name, mesh, outline))

    def update_frames(self, placed: Sequence[tuple[np.ndarray, EllipsoidShape, float]]) -> None:
        """Move the named frames' ellipsoids: per frame (its world position (3,), its shape,
        the drawing scale) in the order of :meth:`set_frames` (before :meth:`build`, only
        remember them)."""
        self._frame_last = list(placed)
        if not self._built:
            return
        if not self._frame_nodes:
            self._build_frames()
        for (_, mesh, outline), (p, shape, scale) in zip(self._frame_nodes, placed, strict=True):
            axes = np.maximum(scale * shape.semi_axes, 1e-5)
            quat = wxyz(shape.R)
            for node in (mesh, outline):
                node.position = p
                node.wxyz = quat
                node.scale = (float(axes[0]), float(axes[1]), float(axes[2]))

    def build_links(self, with_capsules: bool) -> None:
        """The pedestal (fixed base geometry) and, if asked, the moving link capsules."""
        sc = self.scene
        base_mesh = any(vm.frame < 0 for vm in self.robot.visuals)
        for i, g in enumerate(self.robot.geometry):
            a, b = np.asarray(g.capsule.a, float), np.asarray(g.capsule.b, float)
            r = float(g.capsule.radius)
            if g.frame < 0 and base_mesh:  # the base's own mesh is drawn (no slab over it)
                continue
            if g.frame < 0 and not self.robot.planar and _tilt(a, b) > PEDESTAL_TILT:
                # a base capsule fitted along a link that is not upright (the catalog
                # Panda's link 0): drawn as that capsule, grey, not as a tilted slab
                B = np.asarray(self.robot.base)
                ends = np.stack([a, b]) @ B[:3, :3].T + B[:3, 3]
                self.pedestals.append(sc.add_line_segments(
                    f"/base/pedestal{i}", ends[None].astype(np.float32), PEDESTAL_COLOR,
                    thickness=2 * r))  # fmt: skip
                for k, end in enumerate(ends):
                    sc.add_icosphere(f"/base/pedestal{i}_end{k}", radius=r,
                                     color=PEDESTAL_COLOR, position=end)  # fmt: skip
                continue
            if g.frame < 0:  # fixed to the base: a pedestal on a plate, not a link
                c, R, length = _box_frame(a, b)
                B = np.asarray(self.robot.base)
                quat = wxyz(B[:3, :3] @ R)
                self.pedestals.append(sc.add_box(f"/base/pedestal{i}", color=PEDESTAL_COLOR,
                           dimensions=(2.4 * r, 2.4 * r, max(length, 1e-3)),
                           position=B[:3, :3] @ c + B[:3, 3], wxyz=quat))  # fmt: skip
                foot = a - 0.75 * r * R[:, 2]  # the plate under the pedestal's foot
                sc.add_box(f"/base/plate{i}", color=PLATE_COLOR,
                           dimensions=(4.5 * r, 4.5 * r, 1.5 * r),
                           position=B[:3, :3] @ foot + B[:3, 3], wxyz=quat)  # fmt: skip
                continue
            if not with_capsules:
                continue
            link = sc.add_line_segments(f"/robot/link{i}", np.stack([a, b])[None].astype(np.float32),
                                        LINK_COLOR, thickness=2 * r)  # fmt: skip
            joint = sc.add_icosphere(f"/robot/joint{i}", radius=r, color=JOINT_COLOR)
            self._links.append((g.frame, link, (joint, a)))

    def build_limit_marks(self) -> None:
        """A red sphere at each joint, hidden until the joint comes near a limit."""
        moving = [g for g in self.robot.geometry if g.frame >= 0]
        common = float(np.median([g.capsule.radius for g in moving])) if moving else 0.03
        for k in range(self.robot.n):  # a little larger than the link at the joint
            own = [float(g.capsule.radius) for g in moving if g.frame == k]
            r = 1.2 * min(max(own, default=common), 1.5 * common)
            self._limit_nodes.append(self.scene.add_icosphere(
                f"/robot/limit{k}", radius=r, color=LIMIT_COLOR, subdivisions=2,
                opacity=0.8, visible=bool(self._near[k])))  # fmt: skip

    def set_near_limits(self, near: npt.ArrayLike) -> None:
        """Mark the joints ``near`` (n,) bool as near a limit (the rest unmarked)."""
        new = np.asarray(near, dtype=bool).copy()
        for k, node in enumerate(self._limit_nodes):
            if new[k] != self._near[k]:
                node.visible = bool(new[k])
        self._near = new

    @property
    def near_limits(self) -> np.ndarray:
        """(n,) bool: the joints marked as near a limit."""
        return self._near.copy()

    def build_visuals(self) -> int:
        """Add the URDF's visual meshes, each in its own colours (see :func:`coloured_parts`)
        under a frame node that follows its link; the number that could be read."""
        if not self.robot.visuals:
            return 0
        for k, vm in enumerate(self.robot.visuals):
            parts = coloured_parts(vm)
            if not parts:  # an unreadable visual mesh
                continue
            name = f"/visual/{k}_{vm.name}"
            handle = self.scene.add_frame(name, show_axes=False)
            for j, (verts, faces, color, opacity) in enumerate(parts):
                self.scene.add_mesh_simple(f"{name}/{j}", verts, faces, color=color,
                                           opacity=opacity)  # fmt: skip
            self._visuals.append((vm, handle))
            self._visual_colors.append(tuple(p[2] for p in parts))
        return len(self._visuals)

    @property
    def visual_colors(self) -> list[tuple[tuple[int, int, int], ...]]:
        """The colours each visual mesh read is drawn in (one per part), as ``visual_handles``."""
        return list(self._visual_colors)

    def build_ellipsoid(self, color: tuple[int, int, int]) -> None:
        """The ellipsoid nodes: a unit sphere (3-D) or a unit disc with its outline (planar)."""
        sc = self.scene
        self._color = color
        if self.robot.planar:
            v, f = _unit_disc()
            self._ellipsoid = sc.add_mesh_simple("/ellipsoid", v, f, color=color,
                                                 opacity=ELLIPSE_OPACITY,
                                                 side="double", cast_shadow=False)  # fmt: skip
            self._outline = sc.add_line_segments("/ellipsoid_outline", _segments(_unit_circle()),
                                                 _darker(color), thickness=3.0,
                                                 thickness_units="screen")  # fmt: skip
        else:
            v, f = _unit_sphere()
            self._ellipsoid = sc.add_mesh_simple("/ellipsoid", v, f, color=color,
                                                 opacity=ELLIPSOID_OPACITY, side="double",
                                                 cast_shadow=False)  # fmt: skip
            rings = [_unit_circle()[:, perm] for perm in ([0, 1, 2], [0, 2, 1], [2, 0, 1])]
            self._outline = sc.add_line_segments("/ellipsoid_outline",
                                                 np.concatenate([_segments(r) for r in rings]),
                                                 _darker(color), thickness=1.5,
                                                 thickness_units="screen")  # fmt: skip
        axes = np.array([[[-1, 0, 0], [1, 0, 0]], [[0, -1, 0], [0, 1, 0]], [[0, 0, -1], [0, 0, 1]]])
        self._axes_lines = sc.add_line_segments("/ellipsoid_axes", axes.astype(np.float32),
                                                _darker(color, 0.45), thickness=1.5,
                                                thickness_units="screen")  # fmt: skip

    def build_obstacles(self) -> None:
        sc = self.scene
        for k, ob in enumerate(self.obstacles):
            sh = ob.shape
            col = (60, 170, 90)
            if isinstance(sh, Sphere):
                h = sc.add_icosphere(f"/obstacles/{k}", radius=sh.radius, color=col,
                                     position=np.asarray(sh.center))  # fmt: skip
            elif isinstance(sh, Capsule):
                h = sc.add_line_segments(f"/obstacles/{k}", np.stack([sh.a, sh.b])[None], col,
                                         thickness=2 * sh.radius)  # fmt: skip
            elif isinstance(sh, Mesh):
                h = sc.add_mesh_simple(f"/obstacles/{k}", np.asarray(sh.vertices, np.float32),
                                       np.asarray(sh.faces, np.uint32), color=col)  # fmt: skip
            else:
                h = sc.add_box(f"/obstacles/{k}", color=col, dimensions=2 * np.asarray(sh.half_extents),
                               position=np.asarray(sh.center),
                               wxyz=wxyz(np.asarray(sh.rotation)))  # fmt: skip
            self._obstacles.append((ob, h))

    # -- collision geometry (robot.geometry) -------------------------------------------
    def collision_modes(self) -> tuple[str, ...]:
        """The collision geometry this robot can show: "off", "capsules" (the fast path's
        shapes, robot.geometry) and, where the URDF gives them, "exact" (its primitives
        and meshes' convex hulls, which the capsules enclose)."""
        if not self.robot.geometry:
            return ("off",)
        exact = any(g.exact is not None for g in self.robot.geometry)
        return ("off", "capsules", "exact") if exact else ("off", "capsules")

    @property
    def collision_mode(self) -> str:
        """The collision geometry shown ("off", "capsules" or "exact")."""
        return self._collision_mode

    def collision_nodes(self, mode: str) -> list[tuple[int, Any]]:
        """(frame, scene handle) of each shape of ``mode`` made so far (each handle a frame
        node that follows its link, the shape's mesh below it)."""
        return list(self._collision.get(mode, ()))

    def show_collision(self, mode: str) -> None:
        """Show the collision geometry ``mode`` (one of :meth:`collision_modes`), hide the
        other; the nodes are made the first time a mode is shown.

        Raises:
            InputError: ``mode`` is not one of :meth:`collision_modes`.
        """
        modes = self.collision_modes()
        if mode not in modes:
            raise InputError(f"collision geometry {mode!r}: valid: {', '.join(modes)}")
        if mode != "off" and mode not in self._collision and self._built:
            self._collision[mode] = self._build_collision(mode)
        for m, nodes in self._collision.items():
            for _, node in nodes:
                node.visible = m == mode
        self._collision_mode = mode
        if self._last is not None and self._built:
            self._place_collision(self._last[0])

    def _build_collision(self, mode: str) -> list[tuple[int, Any]]:
        sc = self.scene
        out = []
        color = COLLISION_COLORS[mode]
        for i, g in enumerate(self.robot.geometry):
            mesh = _capsule_mesh(g.capsule) if mode == "capsules" else _exact_mesh(g)
            if mesh is None:
                continue
            verts, faces = mesh
            name = f"/collision/{mode}/{i}"
            node = sc.add_frame(name, show_axes=False)
            sc.add_mesh_simple(f"{name}/shape", verts, faces, color=color,
                               opacity=COLLISION_OPACITY, side="double",
                               cast_shadow=False)  # fmt: skip
            out.append((g.frame, node))
        return out

    def _place_collision(self, frames: np.ndarray) -> None:
        nodes = self._collision.get(self._collision_mode, ())
        base = np.asarray(self.robot.base)
        for frame, node in nodes:
            F = base if frame < 0 else frames[frame]
            node.position = F[:3, 3]
            node.wxyz = wxyz(F[:3, :3])

    # -- moved with the posture ------------------------------------------------------
    def update(self, frames: np.ndarray, shape: EllipsoidShape, scale: float,
               color: tuple[int, int, int]) -> None:  # fmt: skip
        """Move every node to the frames (n + 1, 4, 4) and reshape the ellipsoid (before
        :meth:`build`, only remember them)."""
        r = self.robot
        self._last = (frames, shape, scale, color)
        if not self._built:
            self._color = color
            return
        base = np.asarray(r.base)
        for frame, link, (joint, a) in self._links:
            F = base if frame < 0 else frames[frame]
            q = wxyz(F[:3, :3])
            link.position, link.wxyz = F[:3, 3], q
            joint.position = F[:3, :3] @ a + F[:3, 3]
        for k, node in enumerate(self._limit_nodes):
            node.position = frames[k, :3, 3]
        for vm, handle in self._visuals:
            F = base if vm.frame < 0 else frames[vm.frame]
            handle.position = F[:3, 3]
            handle.wxyz = wxyz(F[:3, :3])
        self._place_collision(frames)
        tool = frames[-1, :3, 3]
        axes = np.maximum(scale * shape.semi_axes, 1e-5)
        # a planar ellipse just over the links' plane, towards the camera
        lift = np.array([0.0, 0.0, 0.003]) if shape.flat else np.zeros(3)
        quat = wxyz(shape.R)
        for node in (self._ellipsoid, self._outline, self._axes_lines):
            node.position = tool + lift
            node.wxyz = quat
            node.scale = (float(axes[0]), float(axes[1]), float(axes[2]))
        if color != self._color:
            self._color = color
            self._ellipsoid.color = color
            for node, f in ((self._outline, 0.6), (self._axes_lines, 0.45)):
                node.colors = np.broadcast_to(np.array(_darker(color, f), dtype=np.uint8),
                                              np.shape(node.points)).copy()  # fmt: skip
        for ob, h in self._obstacles:
            d = min((c.distance for c in clearances(r, frames, [ob])), default=np.inf)
            h.color = _clearance_color(float(d))
