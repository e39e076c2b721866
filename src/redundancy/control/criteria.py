"""Performance criteria p = g(q) for the null-space term of (4.8).

A criterion has a value p(q) and a gradient xi = dp/dq (eq. 4.5). The
controllers keep p large. The built-in criteria (manipulability, reference
posture, joint limits) are evaluated inside the fused control kernel; others
are evaluated in Python and their gradient is added to the kernel's.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..analysis import manipulability, manipulability_gradient
from ..errors import InputError, NumericalError
from ..robot import Robot

__all__ = [
    "Clearance",
    "Combined",
    "Criterion",
    "CustomCriterion",
    "DynamicManipulability",
    "FusedTerms",
    "JointLimitBarrier",
    "JointLimits",
    "Manipulability",
    "ReferencePosture",
    "point_jacobian",
]


@dataclass
class FusedTerms:
    """Weights of the built-in criteria as the fused kernel reads them."""

    c_w: float
    h2: np.ndarray
    q_r: np.ndarray
    c_l: float
    c_b: float = 0.0

    @classmethod
    def zero(cls, n: int) -> FusedTerms:
        return cls(0.0, np.zeros(n), np.zeros(n), 0.0, 0.0)


class Criterion(ABC):
    """A scalar performance criterion p = g(q) to keep large (section 4)."""

    name: str = "criterion"

    @abstractmethod
    def value(self, robot: Robot, q: np.ndarray) -> float:
        """p(q)."""

    @abstractmethod
    def gradient(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        """xi = dp/dq, shape (n,) (eq. 4.5)."""

    def fuse(self, robot: Robot, terms: FusedTerms, weight: float) -> bool:
        """Add this criterion to ``terms`` if the kernel evaluates it; False if not."""
        return False

    def __add__(self, other: Criterion) -> Combined:
        return Combined(((1.0, self), (1.0, other)))

    def __rmul__(self, weight: float) -> Combined:
        return Combined(((float(weight), self),))


class Manipulability(Criterion):
    r"""p = w(q) = sqrt(det(J J^T)) with the analytic gradient (5.2): singularity avoidance.

    .. math::

        p = w(q) = \sqrt{\det J(q) J^T(q)}, \qquad
        \frac{\partial w}{\partial q_l} = w\, \mathrm{tr}\!\left(
        (J J^T)^{-1} J \left(\frac{\partial J}{\partial q_l}\right)^T \right) \qquad (5.2)
    """

    name = "manipulability"

    def value(self, robot: Robot, q: np.ndarray) -> float:
        return float(manipulability(robot, q))

    def gradient(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        return np.asarray(manipulability_gradient(robot, q))

    def fuse(self, robot: Robot, terms: FusedTerms, weight: float) -> bool:
        terms.c_w += weight
        return True


@dataclass(frozen=True, eq=False)
class DynamicManipulability(Criterion):
    """p = w_d(q) = sqrt(det(J (M^T M)^-1 J^T)) (Yoshikawa 1985), or log w_d.

    The dynamic counterpart of :class:`Manipulability`: keeps the arm where
    unit joint torques accelerate the tool well. Its analytic gradient comes
    from :func:`redundancy.dynamics.dynamic_manipulability_and_gradient`. It is
    evaluated in Python (not fused into the control kernel), once per step
    for value and gradient together.

    Attributes:
        torque_limits: normalize joint torques by their effort limits.
        log: use p = log w_d, whose gradient (grad w_d) / w_d points the same
            way but does not scale with the arm's masses (w_d of the Panda is
            about 7e3, of a light wrist arm 1e11): a gain k1 then means the same
            on every robot.

    Raises:
        ModelError: (when evaluated, or by :meth:`check`) the robot has no inertia
            model, or a torque limit is missing.
    """

    torque_limits: bool = False
    log: bool = False
    name: str = field(default="dynamic-manipulability", init=False)
    _memo: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    def check(self, robot: Robot) -> None:
        """Raise the ModelError now if ``robot`` cannot give this criterion."""
        from ..dynamics import require_inertia, torque_scale

        require_inertia(robot)
        torque_scale(robot, self.torque_limits)

    def _evaluate(self, robot: Robot, q: np.ndarray) -> tuple[float, np.ndarray]:
        key = (id(robot), q.tobytes())
        if self._memo.get("key") == key:
            return self._memo["p"], self._memo["xi"]
        from ..dynamics import dynamic_manipulability_and_gradient

        wd, grad = dynamic_manipulability_and_gradient(robot, q, torque_limits=self.torque_limits)
        wd = float(wd)
        if self.log:
            if not wd > 0:
                raise NumericalError(
                    f"log w_d is not defined at q = {q.tolist()}: w_d = {wd} (a singularity)"
                )
            p, xi = math.log(wd), grad / wd
        else:
            p, xi = wd, grad
        self._memo.update(key=key, p=p, xi=xi)
        return p, xi

    def value(self, robot: Robot, q: np.ndarray) -> float:
        return self._evaluate(robot, q)[0]

    def gradient(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        return self._evaluate(robot, q)[1].copy()


@dataclass(frozen=True, eq=False)
class ReferencePosture(Criterion):
    r"""p = -1/2 (q - q_r)^T H2 (q - q_r), H2 = diag(h2) > 0 (eqs. 6.1-6.3).

    .. math:: p = -\tfrac12 (q - q_r)^T H_2 (q - q_r), \qquad \xi = -H_2 (q - q_r)

    Keeps the arm close to a taught posture q_r; xi = -H2 (q - q_r).
    """

    q_ref: npt.ArrayLike
    weights: npt.ArrayLike = 1.0
    name: str = field(default="reference-posture", init=False)

    def _arrays(self, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
        q_r = robot.check_q(self.q_ref, batch=False)
        h2 = np.broadcast_to(np.asarray(self.weights, dtype=float), (robot.n,)).copy()
        if not np.all(np.isfinite(h2)) or np.any(h2 <= 0):
            raise InputError(f"reference-posture weights H2 must be > 0, got {h2.tolist()}")
        return q_r, h2

    def value(self, robot: Robot, q: np.ndarray) -> float:
        q_r, h2 = self._arrays(robot)
        d = q - q_r
        return float(-0.5 * d @ (h2 * d))

    def gradient(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        q_r, h2 = self._arrays(robot)
        return -h2 * (q - q_r)

    def fuse(self, robot: Robot, terms: FusedTerms, weight: float) -> bool:
        if np.any(terms.h2 != 0):
            return False  # a second posture criterion goes through Python
        q_r, h2 = self._arrays(robot)
        terms.h2 = weight * h2
        terms.q_r = q_r
        return True


class JointLimits(Criterion):
    """p = -1/(2n) sum_i ((q_i - a_i) / (q_max,i - q_min,i))^2, a_i the mid-range.

    Liegeois' (1977) distance from the joint limits; joints without finite
    limits do not count.
    """

    name = "joint-limits"

    @staticmethod
    def arrays(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
        """(mid-points, 1 / range^2), zero for unlimited joints."""
        finite = np.isfinite(robot.lower) & np.isfinite(robot.upper)
        lo = np.where(finite, robot.lower, 0.0)
        hi = np.where(finite, robot.upper, 0.0)
        span = np.where(finite, hi - lo, 1.0)
        mid = 0.5 * (hi + lo)
        inv = np.where(finite & (span > 0), 1.0 / span**2, 0.0)
        return mid, inv

    def value(self, robot: Robot, q: np.ndarray) -> float:
        mid, inv = self.arrays(robot)
        return float(-0.5 * np.sum((q - mid) ** 2 * inv) / robot.n)

    def gradient(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        mid, inv = self.arrays(robot)
        return -(q - mid) * inv / robot.n

    def fuse(self, robot: Robot, terms: FusedTerms, weight: float) -> bool:
        terms.c_l += weight
        return True


class JointLimitBarrier(Criterion):
    """p = -sum_i (r_i / 2)^2 / ((q_i - lo_i)(hi_i - q_i)), r_i = hi_i - lo_i.

    Each term is -1 at mid-range and falls without bound at a limit, so the
    gradient pushes harder the closer a joint gets (a barrier, unlike the
    quadratic :class:`JointLimits`). Joints without finite limits do not count.
    """

    name = "joint-limit-barrier"

    @staticmethod
    def _terms(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        mid, inv = JointLimits.arrays(robot)
        h = np.where(inv > 0, 0.25 / np.where(inv > 0, inv, 1.0), 0.0)
        d = q - mid
        gap = np.maximum(h - d * d, 1e-12 * h)
        return h, d, gap

    def value(self, robot: Robot, q: np.ndarray) -> float:
        h, _, gap = self._terms(robot, q)
        mask = h > 0
        return float(-np.sum(h[mask] / gap[mask]))

    def gradient(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        h, d, gap = self._terms(robot, q)
        return np.where(h > 0, -h * 2.0 * d / np.where(h > 0, gap, 1.0) ** 2, 0.0)

    def fuse(self, robot: Robot, terms: FusedTerms, weight: float) -> bool:
        terms.c_b += weight
        return True


@dataclass(frozen=True, eq=False)
class CustomCriterion(Criterion):
    """A user-supplied criterion: ``fn(q) -> p`` and optionally ``gradient(q) -> xi``.

    With no gradient given, xi is computed by central finite differences with
    step ``step`` [rad or m] (2 n evaluations of ``fn`` per control step).
    """

    fn: Callable[[np.ndarray], float]
    grad_fn: Callable[[np.ndarray], npt.ArrayLike] | None = None
    step: float = 1e-6
    name: str = "custom"

    def value(self, robot: Robot, q: np.ndarray) -> float:
        p = float(self.fn(q))
        if not math.isfinite(p):
            raise NumericalError(f"criterion {self.name!r} returned {p} at q = {q.tolist()}")
        return p

    def gradient(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        if self.grad_fn is not None:
            g = np.asarray(self.grad_fn(q), dtype=float).reshape(-1)
            if g.shape != (robot.n,):
                raise InputError(
                    f"gradient of criterion {self.name!r} has shape {g.shape}, expected ({robot.n},)"
                )
        else:
            g = np.empty(robot.n)
            for i in range(robot.n):
                e = np.zeros(robot.n)
                e[i] = self.step
                g[i] = (self.value(robot, q + e) - self.value(robot, q - e)) / (2 * self.step)
        if not np.all(np.isfinite(g)):
            raise NumericalError(
                f"criterion {self.name!r} gradient is not finite at q = {q.tolist()}"
            )
        return g


@dataclass(frozen=True, eq=False)
class Combined(Criterion):
    """A weighted sum of criteria: p = sum_k a_k p_k."""

    terms: Sequence[tuple[float, Criterion]]
    name: str = field(default="combined", init=False)

    def value(self, robot: Robot, q: np.ndarray) -> float:
        return float(sum(a * c.value(robot, q) for a, c in self.terms))

    def gradient(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        return np.sum([a * c.gradient(robot, q) for a, c in self.terms], axis=0)

    def __add__(self, other: Criterion) -> Combined:
        more = other.terms if isinstance(other, Combined) else ((1.0, other),)
        return Combined((*self.terms, *more))

    def __rmul__(self, weight: float) -> Combined:
        return Combined(tuple((weight * a, c) for a, c in self.terms))


def point_jacobian(
    robot: Robot, frames: np.ndarray, J: np.ndarray, frame: int, point: np.ndarray
) -> np.ndarray:
    """Position Jacobian (3, n) of a world point (3,) [m] fixed to geometry frame ``frame``
    (-1 = base): column i is z_i x (p - o_i) for a revolute joint i up to the frame, z_i
    (J's linear column) for a prismatic one, 0 past the frame; ``frames`` (n + 1, 4, 4)
    and ``J`` (6, n) of the same q."""
    Jp = np.zeros((3, robot.n))
    k = min(frame + 1, robot.n)
    if k > 0:
        C = np.cross(J[3:, :k].T, np.asarray(point, dtype=float) - frames[:k, :3, 3])  # (k, 3)
        rev = np.asarray(robot.revolute[:k], dtype=bool)
        Jp[:, :k] = np.where(rev[:, None], C, J[:3, :k].T).T
    return Jp


@dataclass(frozen=True, eq=False)
class Clearance(Criterion):
    r"""Keep the links away from obstacles (after Maciejewski & Klein 1985).

    .. math::

        p = -\tfrac12 \sum_{d_k < d_i} (d_i - d_k)^2, \qquad
        \xi = \sum_{d_k < d_i} (d_i - d_k)\, n_k^T J_{p_k}

    over the link-obstacle pairs k closer than ``influence`` d_i [m], d_k the pair's
    signed distance, n_k the unit normal that increases it and J_{p_k} (3, n) the
    Jacobian of the link's witness point (the nearest point, or the deepest when the
    shapes overlap): the gradient xi (n,) of (4.5) that (4.8) projects, as the
    taught posture's is in (6.3).

    Attributes:
        obstacles: the obstacles (world frame).
        influence: d_i [m], > 0.
        mode: the links' shapes, as :func:`redundancy.geometry.clearance.clearances`
            measures them: ``"capsules"`` (the default, alias ``"fast"``: the enclosing
            link capsules, a compiled kernel for sphere and capsule obstacles, boxes and
            meshes in Python; never above the exact clearance) or ``"exact"`` (each
            link's URDF primitive or mesh hull through coal, the gradient from coal's
            witness points; slower).

    Raises:
        InputError: influence not > 0, an unknown mode, or "exact" without coal.
    """

    obstacles: Sequence[Any]
    influence: float = 0.15
    mode: str = "capsules"
    name: str = field(default="clearance", init=False)
    _memo: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        from ..geometry.clearance import check_mode

        if not (math.isfinite(self.influence) and self.influence > 0):
            raise InputError(f"clearance influence distance must be > 0, got {self.influence}")
        from ..geometry import Obstacle

        bad = [type(ob).__name__ for ob in self.obstacles if not isinstance(ob, Obstacle)]
        if bad:
            raise InputError(
                f"clearance obstacles must be geometry.Obstacle (a name and a shape), got "
                f"{', '.join(bad)}; wrap a shape as Obstacle(name, shape)"
            )
        object.__setattr__(self, "mode", check_mode(self.mode))
        if self.mode == "exact":
            from ..geometry.exact import require

            require()

    def _evaluate(self, robot: Robot, q: np.ndarray) -> tuple[float, np.ndarray]:
        key = (id(robot), q.tobytes())
        if self._memo.get("key") == key:
            return self._memo["p"], self._memo["xi"]
        if not robot.geometry:
            raise InputError(
                f"robot {robot.name!r} has no link geometry for the clearance criterion"
            )
        from ..geometry import kernels as GK
        from ..kinematics import forward_kinematics, jacobian

        frames = forward_kinematics(robot, q)
        J = jacobian(robot, q, full=True)
        if self._memo.get("robot") is not robot:
            geo, gframe = GK.pack_geometry(robot)
            obs = GK.pack_obstacles(self.obstacles) if self.mode == "capsules" else None
            self._memo.update(robot=robot, geo=geo, gframe=gframe, obs=obs)
        obs = self._memo["obs"]
        if obs is not None:
            xi = np.empty(robot.n)
            p = float(GK.clearance_criterion(frames, J, robot.chain.types, np.asarray(robot.base),
                                             self._memo["geo"], self._memo["gframe"], obs,
                                             self.influence, xi))  # fmt: skip
        else:
            p, xi = self._python(robot, frames, J)
        self._memo.update(key=key, p=p, xi=xi)
        return p, xi

    def _python(self, robot: Robot, frames: np.ndarray, J: np.ndarray) -> tuple[float, np.ndarray]:
        from ..geometry.clearance import clearances

        xi = np.zeros(robot.n)
        p = 0.0
        for c in clearances(robot, frames, self.obstacles, self.mode):
            if c.distance < self.influence:
                p -= 0.5 * (self.influence - c.distance) ** 2
                Jp = point_jacobian(robot, frames, J, c.frame, c.point_link)
                xi += (self.influence - c.distance) * (c.normal @ Jp)
        return p, xi

    def value(self, robot: Robot, q: np.ndarray) -> float:
        return self._evaluate(robot, q)[0]

    def gradient(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        return self._evaluate(robot, q)[1].copy()
