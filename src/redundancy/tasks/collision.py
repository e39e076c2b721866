"""Collision limits: velocity dampers on the clearance to obstacles and between links.

Each pair (a link and an obstacle, or two links) whose signed distance d [m] is below
``influence`` gives one row of ``G q_dot <= h``::

    -n^T J_p q_dot <= gain (d - d_safe) / dt

n the pair's witness normal (the unit direction in which moving the link's witness
point p raises d), J_p (3, n) the Jacobian of the link's material point at p (for two
links, J_pa - J_pb). The row's left side is minus the rate of d, so in one step d falls
by at most ``gain`` (d - d_safe): to first order the clearance approaches ``d_safe``
geometrically and never crosses it (the velocity damper of Faverjon & Tournassoud, in
the form mink's ``CollisionAvoidanceLimit`` uses). Below ``d_safe`` the row pushes the
pair apart. The Jacobians are built from the step's :class:`KinematicState` (its joint
poses, on chains and trees alike).

Shapes (``mode``): ``"capsules"`` (alias ``"fast"``; the default: the enclosing link
capsules, never above the exact clearance, the compiled path for spheres and capsules)
or ``"exact"`` (the links' URDF primitives and mesh hulls, through coal, with coal's
witness points for the rows' Jacobians).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, NumericalError
from ..geometry.clearance import Clearance, check_mode, clearances
from ..geometry.distance import separating_normal, signed_distance
from ..geometry.shapes import Capsule, Mesh, Obstacle, Sphere
from .base import Limit, positive
from .state import KinematicState

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = [
    "CollisionRow",
    "ObstacleLimit",
    "SelfCollisionLimit",
    "geometry_frames",
    "point_jacobian",
]


@dataclass(frozen=True, eq=False)
class CollisionRow:
    """One pair's signed distance d [m] and its rate's gradient: d_dot = gradient . q_dot.

    Attributes:
        distance: the pair's signed distance [m] (negative: penetration).
        gradient: (n,) n^T J_p (or n^T (J_pa - J_pb) for two links).
        link: the (first) link's name; other: the obstacle's or the other link's name.
    """

    distance: float
    gradient: np.ndarray
    link: str
    other: str


def geometry_frames(state: KinematicState) -> np.ndarray:
    """The world poses (n + 1, 4, 4) of the geometry frames of the state's robot: joint
    i's frame after its motion, then the tool frame (the last joint's frame times the
    robot's tool), as :func:`redundancy.kinematics.forward_kinematics` gives them."""
    robot = state.robot
    P = state.joint_poses
    out = np.empty((P.shape[0] + 1, 4, 4))
    out[:-1] = P
    out[-1] = P[-1] @ np.asarray(robot.tool)
    return out


def _joint_axes(state: KinematicState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World joint axes Z (n, 3), origins O (n, 3) and a revolute mask (n,) of a state."""
    robot = state.robot
    P = state.joint_poses
    Z = np.einsum("nij,nj->ni", P[:, :3, :3], robot.tree.axes)
    return Z, P[:, :3, 3], np.asarray(robot.revolute)


def point_jacobian(
    state: KinematicState,
    frame: int,
    point: np.ndarray,
    axes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """(3, n) Jacobian of the world point ``point`` (3,) [m] fixed to geometry frame
    ``frame`` (-1 base, i joint i, n the tool frame): its velocity is J q_dot.
    ``axes``: the state's :func:`_joint_axes`, when already computed."""
    robot = state.robot
    n = state.n
    J = np.zeros((3, n))
    if frame < 0:
        return J
    Z, origins, rev = _joint_axes(state) if axes is None else axes
    moves = np.zeros(n, dtype=bool)
    moves[list(robot.ancestors(min(frame, n - 1)))] = True
    r = np.asarray(point, dtype=float) - origins
    C = np.empty_like(Z)
    C[:, 0] = Z[:, 1] * r[:, 2] - Z[:, 2] * r[:, 1]
    C[:, 1] = Z[:, 2] * r[:, 0] - Z[:, 0] * r[:, 2]
    C[:, 2] = Z[:, 0] * r[:, 1] - Z[:, 1] * r[:, 0]
    cols = np.where(rev[:, None], C, Z)
    J[:, moves] = cols[moves].T
    return J


def _check_distances(d_safe: float, influence: float, gain: float, what: str) -> None:
    if not isinstance(d_safe, int | float) or not np.isfinite(d_safe):
        raise InputError(f"{what} d_safe must be a finite distance [m], got {d_safe!r}")
    positive(influence, f"{what} influence")
    if not d_safe < influence:
        raise InputError(f"{what} d_safe ({d_safe!r} m) must be below influence "
                         f"({influence!r} m)")  # fmt: skip
    if not isinstance(gain, int | float) or not 0 < gain <= 1:
        raise InputError(f"{what} gain must be a number in (0, 1], got {gain!r}")


def _check_mode(mode: str, robot: Robot) -> str:
    mode = check_mode(mode)
    if not robot.geometry:
        raise InputError(f"robot {robot.name!r} has no link geometry to keep clear")
    if mode == "exact":
        from ..geometry.exact import require

        require()  # the InputError that says how to install coal
    return mode


def _capsule_capsule(
    ca: Capsule, Ta: np.ndarray, cb: Capsule, Tb: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Signed distance [m] of two link capsules placed at Ta, Tb (4, 4), and the witness
    point (3,) on each (the compiled segment kernel of the clearance path)."""
    from ..geometry.kernels import segment_params

    a0 = Ta[:3, :3] @ np.asarray(ca.a) + Ta[:3, 3]
    a1 = Ta[:3, :3] @ np.asarray(ca.b) + Ta[:3, 3]
    b0 = Tb[:3, :3] @ np.asarray(cb.a) + Tb[:3, 3]
    b1 = Tb[:3, :3] @ np.asarray(cb.b) + Tb[:3, 3]
    s, t = segment_params(a0, a1, b0, b1)
    pa = a0 + s * (a1 - a0)
    pb = b0 + t * (b1 - b0)
    u = pa - pb
    dist = float(np.linalg.norm(u))
    nrm = u / dist if dist > 1e-15 else np.array([0.0, 0.0, 1.0])
    return dist - ca.radius - cb.radius, pa - ca.radius * nrm, pb + cb.radius * nrm


class _DamperLimit(Limit):
    d_safe: float
    influence: float
    gain: float

    def rows(self, state: KinematicState) -> list[CollisionRow]:
        raise NotImplementedError

    def constraint(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
        rows = self.rows(state)
        n = state.n
        G = np.array([-r.gradient for r in rows]).reshape(-1, n)
        h = np.array([self.gain * (r.distance - self.d_safe) / dt for r in rows])
        if not (np.isfinite(G).all() and np.isfinite(h).all()):
            raise NumericalError(f"{type(self).__name__}: a clearance row is not finite")
        return G, h

    def smallest(self, state: KinematicState) -> float:
        """The smallest signed distance [m] of the pairs within influence (inf: none)."""
        return min((r.distance for r in self.rows(state)), default=float("inf"))


class ObstacleLimit(_DamperLimit):
    """Keep every link ``d_safe`` [m] from the obstacles (a velocity damper per link and
    obstacle within ``influence`` [m]; see the module).

    Args:
        robot: a robot with link geometry (chain or tree).
        obstacles: the obstacles (world frame, static).
        d_safe: the clearance the links stop at [m] (< influence).
        influence: pairs farther than this get no row [m].
        gain: in (0, 1], the fraction of (d - d_safe) that one step may close (default
            0.1: at dt = 0.01 s the approach decays at 10/s, which the Panda's
            acceleration limits can follow from about 0.5 m/s; a larger gain with
            acceleration limits can make a fast approach's step infeasible).
        mode: "capsules" (default; alias "fast") or "exact" (coal).

    Raises:
        InputError: no obstacles or no link geometry, bad numbers, an unknown mode, or
            "exact" without coal.
    """

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Obstacle],
        *,
        d_safe: float = 0.02,
        influence: float = 0.15,
        gain: float = 0.1,
        mode: str = "capsules",
    ) -> None:
        obs = list(obstacles)
        if not obs or not all(isinstance(o, Obstacle) for o in obs):
            raise InputError("ObstacleLimit needs one or more Obstacle objects")
        _check_distances(d_safe, influence, gain, "obstacle limit")
        self.robot = robot
        self.obstacles = tuple(obs)
        self.d_safe, self.influence, self.gain = float(d_safe), float(influence), float(gain)
        self.mode = _check_mode(mode, robot)

    def rows(self, state: KinematicState) -> list[CollisionRow]:
        """The link-obstacle pairs within influence at the state."""
        if state.robot is not self.robot:
            raise InputError("the state was computed for another robot than the limit's")
        frames = geometry_frames(state)
        axes = _joint_axes(state)
        out = []
        for c in clearances(self.robot, frames, self.obstacles, self.mode):
            if not c.distance < self.influence:
                continue
            nrm = c.normal
            if not nrm.any():
                continue  # witness points coincide (touching): no defined direction
            g = nrm @ point_jacobian(state, c.frame, c.point_link, axes)
            out.append(CollisionRow(c.distance, g, c.link, c.obstacle))
            if self.mode == "capsules" and not isinstance(self.obstacles[c.obstacle_index].shape,
                                                          Sphere):  # fmt: skip
                out += self._end_rows(state, frames, c, axes)
        return out

    def _end_rows(
        self,
        state: KinematicState,
        frames: np.ndarray,
        c: Clearance,
        axes: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> list[CollisionRow]:
        """Rows for the two end spheres of a link capsule against a box or capsule
        obstacle: where the capsule lies flat on a face (a hand over a table) its witness
        point is not unique, and one witness's rate misses how fast an end closes in."""
        from ..geometry.clearance import frame_pose

        g = self.robot.geometry[c.link_index]
        cap = g.capsule.transformed(frame_pose(self.robot, frames, g.frame))
        out = []
        shape = self.obstacles[c.obstacle_index].shape
        for end in (cap.a, cap.b):
            if isinstance(shape, Mesh):
                from ..geometry.exact import obstacle_shape, pair_distance, sphere_shape

                d, pa, pb = pair_distance(
                    *sphere_shape(np.asarray(end), cap.radius), *obstacle_shape(shape)
                )
            else:
                p = signed_distance(Sphere(end, cap.radius), shape)
                d, pa, pb = p.distance, p.point_a, p.point_b
            nrm = separating_normal(pa, pb, d)
            if d < self.influence and nrm.any():
                grad = nrm @ point_jacobian(state, g.frame, pa, axes)
                out.append(CollisionRow(d, grad, c.link, c.obstacle))
        return out


class SelfCollisionLimit(_DamperLimit):
    """Keep pairs of the robot's own links ``d_safe`` [m] apart (a velocity damper per
    pair of collision elements within ``influence`` [m]; see the module).

    The pairs are those of :func:`redundancy.geometry.selfcollision.collision_pairs`:
    every pair that the SRDF (``srdf``) leaves enabled, else every pair of links on
    frames that are neither the same nor adjacent; or give ``pairs`` (link names).

    Args:
        robot: a robot with link geometry.
        pairs: (link_a, link_b) names to check; default from the SRDF or adjacency.
        srdf: an SRDF file whose ``<disable_collisions>`` pairs are left out.
        d_safe, influence, gain, mode: as for :class:`ObstacleLimit` (defaults 5 mm,
            5 cm, 0.1 and "capsules").

    Raises:
        InputError: bad numbers, pairs naming links without geometry, an unknown mode.
        ModelError: an unreadable SRDF.
    """

    def __init__(
        self,
        robot: Robot,
        pairs: Sequence[tuple[str, str]] | None = None,
        *,
        srdf: str | Path | None = None,
        d_safe: float = 0.005,
        influence: float = 0.05,
        gain: float = 0.1,
        mode: str = "capsules",
    ) -> None:
        from ..geometry.selfcollision import collision_pairs, disabled_pairs

        _check_distances(d_safe, influence, gain, "self-collision limit")
        self.robot = robot
        self.mode = _check_mode(mode, robot)
        self.d_safe, self.influence, self.gain = float(d_safe), float(influence), float(gain)
        if pairs is None:
            pairs = collision_pairs(robot, disabled_pairs(srdf) if srdf is not None else None)
        elif srdf is not None:
            raise InputError("give pairs or srdf to SelfCollisionLimit, not both")
        elements: dict[str, list[int]] = {}
        for k, g in enumerate(robot.geometry):
            elements.setdefault(g.name, []).append(k)
        self._pairs: list[tuple[int, int]] = []
        for a, b in pairs:
            for nm in (a, b):
                if nm not in elements:
                    raise InputError(f"self-collision pair names {nm!r}, which has no geometry; "
                                     f"links with geometry: {', '.join(elements)}")  # fmt: skip
            self._pairs += [(i, j) for i in elements[a] for j in elements[b]]
        self.pairs: tuple[tuple[str, str], ...] = tuple((a, b) for a, b in pairs)

    def _distance(self, frames: np.ndarray, i: int, j: int) -> tuple[float, np.ndarray, np.ndarray]:
        from ..geometry.clearance import frame_pose

        robot = self.robot
        ga, gb = robot.geometry[i], robot.geometry[j]
        Ta, Tb = frame_pose(robot, frames, ga.frame), frame_pose(robot, frames, gb.frame)
        if self.mode == "capsules":
            return _capsule_capsule(ga.capsule, Ta, gb.capsule, Tb)
        from ..geometry.exact import coal_shape, pair_distance

        sa, la = coal_shape(ga)
        sb, lb = coal_shape(gb)
        return pair_distance(sa, Ta @ la, sb, Tb @ lb)

    def rows(self, state: KinematicState) -> list[CollisionRow]:
        """The pairs of collision elements within influence at the state."""
        if state.robot is not self.robot:
            raise InputError("the state was computed for another robot than the limit's")
        frames = geometry_frames(state)
        axes = _joint_axes(state)
        out = []
        for i, j in self._pairs:
            d, pa, pb = self._distance(frames, i, j)
            if not d < self.influence:
                continue
            nrm = separating_normal(pa, pb, d)
            if not nrm.any():
                continue
            ga, gb = self.robot.geometry[i], self.robot.geometry[j]
            g = nrm @ (point_jacobian(state, ga.frame, pa, axes)
                       - point_jacobian(state, gb.frame, pb, axes))  # fmt: skip
            out.append(CollisionRow(d, g, ga.name, gb.name))
        return out
