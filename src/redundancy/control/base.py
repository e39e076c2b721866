"""What every controller shares: the reference it tracks and the options of every law."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import InputError, ModelError, NumericalError, ShapeError
from ..parsing import parse_number
from ..robot import Robot
from . import kernels as CK
from .settings import ReachSettings

if TYPE_CHECKING:
    from .compositions import Composition
    from .plan import CompiledPlan

__all__ = ["ControlInfo", "Controller", "Damping", "RateLimit", "Reference"]


def positive_number(value: object, what: str) -> float:
    """``value`` as a float when it is a finite number > 0; else an InputError naming ``what``."""
    try:  # text by the strict rule (float() reads "1_0" as 10)
        x = parse_number(value, what) if isinstance(value, str) else float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = math.nan
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"{what} must be a positive number, got {value!r}")
    return x


@dataclass(frozen=True, eq=False)
class Reference:
    """The desired tool motion at one instant.

    Attributes:
        pose: (4, 4) desired tool pose r*(t) (only the task's components count).
        velocity: (6,) desired tool velocity r_dot*(t) [m/s, rad/s], base frame.
    """

    pose: np.ndarray
    velocity: np.ndarray

    def __post_init__(self) -> None:
        for name, shape in (("pose", (4, 4)), ("velocity", (6,))):
            try:
                value = np.array(getattr(self, name), dtype=float)
            except (TypeError, ValueError) as exc:
                raise InputError(f"reference {name} must be numbers: {exc}") from None
            if value.shape != shape:
                raise InputError(
                    f"reference {name} must have shape {shape}, got {value.shape}"
                    + (" (a 4 x 4 homogeneous transform)" if name == "pose" else " [m/s, rad/s]")
                )
            if not np.all(np.isfinite(value)):
                raise InputError(f"reference {name} must be finite, got {value.tolist()}")
            object.__setattr__(self, name, value)

    @classmethod
    def hold(cls, pose: npt.ArrayLike) -> Reference:
        """Stay at ``pose``: zero desired velocity."""
        return cls(np.asarray(pose, dtype=float), np.zeros(6))


@dataclass(frozen=True)
class Damping:
    """Damped least squares that switches on only near a singularity.

    lambda^2 = max_damping^2 (1 - (sigma_min / threshold)^2) when the smallest
    singular value sigma_min of the task Jacobian falls below ``threshold``,
    else 0 (Nakamura & Hanafusa 1986; the smooth form of Maciejewski & Klein
    1988). J# = J^T (J J^T + lambda^2 I)^-1 replaces J^+ in every term.
    """

    threshold: float = 0.04
    max_damping: float = 0.04

    def __post_init__(self) -> None:
        if not (self.threshold > 0 and self.max_damping > 0):
            raise InputError(
                f"damping threshold and max_damping must be > 0, got {self.threshold}, "
                f"{self.max_damping}"
            )


@dataclass(frozen=True)
class RateLimit:
    """The paper's limit on k1 (section 4): ||q_dot_0|| <= k3 q_dot_H.

    k1 <= k3 q_dot_H / sqrt(xi^T (I - J^+ J) xi); q_dot_H defaults to the
    smallest of the robot's joint velocity limits.
    """

    k3: float = 0.5
    qdot_h: float | None = None

    def __post_init__(self) -> None:
        if not 0 < self.k3 <= 1:
            raise InputError(f"k3 must be in (0, 1], got {self.k3}")
        if self.qdot_h is not None and not self.qdot_h > 0:
            raise InputError(f"q_dot_H must be > 0, got {self.qdot_h}")

    def cap(self, robot: Robot) -> float:
        """k3 q_dot_H [rad/s]."""
        qh = self.qdot_h
        if qh is None:
            finite = robot.velocity_limits[np.isfinite(robot.velocity_limits)]
            if finite.size == 0:
                raise ModelError(
                    f"robot {robot.name!r} has no joint velocity limits; give RateLimit(qdot_h=...)"
                )
            qh = float(finite.min())
        return self.k3 * qh


@dataclass(frozen=True)
class ControlInfo:
    """What the last control step computed besides q_dot.

    Attributes:
        w: manipulability of the task Jacobian.
        p: criterion value (w for the manipulability criterion; 0 for (5.3)).
        k1: gain used after the rate limit.
        null_speed: ||q_dot_0|| of the null-space term [rad/s].
        sigma_min: smallest singular value (NaN unless damping is on).
        damping: lambda^2 used.
    """

    w: float
    p: float
    k1: float
    null_speed: float
    sigma_min: float = math.nan
    damping: float = 0.0


class Controller(ABC):
    """A redundancy-resolution law: maps (q, r*(t), r_dot*(t)) to a joint velocity q_dot.

    Every law has two entry points:

    * :meth:`velocity` checks q and the reference once, calls :meth:`step`, checks
      the result and returns a copy: the entry point for users.
    * :meth:`step` is the unchecked one-call step for loops that have already
      validated their inputs (float64, C-contiguous); its result may be a buffer that
      the next call overwrites.

    A law with a compiled form also hands out :attr:`plan`, the public
    :class:`~redundancy.control.plan.CompiledPlan` that numba loops step with
    :func:`~redundancy.control.plan.plan_step` (the simulator, the reaching
    benchmark, a user's own loop). Laws without one return ``None``.
    """

    name: str = "controller"
    robot: Robot
    plans_ahead: bool = False
    """True for a law that plans once per goal in :meth:`prepare` (its name says so)."""
    composition: Composition | None = None
    """The law's definition as tasks and limits: every controller the registry makes
    (:func:`~redundancy.control.make_controller`) is built from it by
    :meth:`~redundancy.control.compositions.Composition.law` and holds it here; None for a
    law built directly from its class."""

    @abstractmethod
    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        """Unchecked q_dot (n,) [rad/s or m/s] for q (n,), desired tool pose (4, 4) and
        velocity (6,) [m/s, rad/s] at time t [s]."""

    @property
    @abstractmethod
    def info(self) -> ControlInfo:
        """Details of the last step."""

    @property
    def plan(self) -> CompiledPlan | None:
        """The compiled form of this law, or None when it has none."""
        return None

    # -- the acceleration bound -------------------------------------------------
    # |q_dot - q_dot_prev| <= a_max dt on every step. A compiled law keeps the bound in its
    # float buffer (the ``acc_*`` fields of PLAN_FLOATS, read by plan_step and by the
    # fused step); a law stepped in Python keeps it in ``_acc_own`` [on, dv (n), prev (n)].

    def _acceleration_buffer(self) -> np.ndarray | None:
        """The float buffer (``PLAN_FLOATS``) whose ``acc_*`` fields the law's compiled step
        reads, or None for a law stepped in Python."""
        return None

    def _acceleration_views(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(on (1,), dv (n,), prev (n,)): writeable views of the law's acceleration bound."""
        n = self.robot.n
        fb = self._acceleration_buffer()
        if fb is not None:
            return CK.acceleration_views(fb, n, self.robot.m)
        own: np.ndarray | None = self.__dict__.get("_acc_own")
        if own is None:
            own = np.zeros(1 + 2 * n)
            own[1 : 1 + n] = math.inf
            self._acc_own = own
        return own[:1], own[1 : 1 + n], own[1 + n :]

    def limit_acceleration(
        self,
        limits: npt.ArrayLike | None,
        dt: float | None = None,
        qdot_prev: npt.ArrayLike | None = None,
    ) -> None:
        """Bound every step's change of q_dot: |q_dot_i - q_dot_prev_i| <= a_max_i dt.

        The QP laws make it part of their box (intersected with the joint rate bounds;
        where the two do not meet, the acceleration bound wins, since it is physical: the
        joint brakes as hard as allowed, see :func:`~redundancy.control.qp_kernels.acceleration_box`).
        The closed-form laws (pseudo-inverse, gradient projection, priorities) scale the
        change q_dot - q_dot_prev uniformly, so that the worst joint meets its bound and
        the direction of the change is kept. After each step q_dot_prev is that step's
        q_dot; the stepping loops (:func:`~redundancy.control.reach.reach`,
        :func:`~redundancy.simulation.simulate`) set the bound and start from rest.

        Args:
            limits: a_max (n,) or one value [rad/s^2 or m/s^2], inf for a joint without
                one (e.g. ``robot.acceleration_limits``); None turns the bound off.
            dt: the loop's step [s] (> 0; needed when ``limits`` is given).
            qdot_prev: (n,) q_dot before the first step [rad/s or m/s]; default rest (0).

        Raises:
            InputError: limits not 1 or n numbers > 0, dt not > 0, or a bad qdot_prev.
        """
        on, dv, _ = self._acceleration_views()
        if limits is None:
            on[0] = 0.0
            dv[:] = math.inf
            self._acc_limits: np.ndarray | None = None
            self._acc_dt = math.nan
            self.reset_motion(qdot_prev)
            return
        n = self.robot.n
        try:
            a = np.array(limits, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"acceleration limits must be numbers, got {limits!r}") from None
        if a.size == 1:
            a = np.full(n, a[0])
        if a.shape != (n,) or np.any(np.isnan(a)) or np.any(a <= 0):
            raise InputError(
                f"acceleration limits need 1 or n = {n} numbers > 0 (inf for none) "
                f"[rad/s^2 or m/s^2], got {np.asarray(limits).tolist()}"
            )
        step = positive_number(dt, "acceleration-limit time step dt") if dt is not None else None
        if step is None or not math.isfinite(step):
            raise InputError(f"acceleration limits need the loop's time step dt > 0, got {dt!r}")
        self.reset_motion(qdot_prev)
        dv[:] = a * step
        on[0] = 1.0 if bool(np.any(np.isfinite(a))) else 0.0
        self._acc_limits = a
        self._acc_dt = step

    @property
    def acceleration_limits(self) -> np.ndarray | None:
        """a_max (n,) [rad/s^2 or m/s^2] of the bound on, or None when it is off."""
        a: np.ndarray | None = self.__dict__.get("_acc_limits")
        return None if a is None else a.copy()

    @property
    def acceleration_limited(self) -> bool:
        """Whether the acceleration bound is on (some joint has a finite a_max)."""
        return bool(self._acceleration_views()[0][0] != 0.0)

    def reset_motion(self, qdot_prev: npt.ArrayLike | None = None) -> None:
        """Set q_dot_prev, the q_dot the next step's acceleration bound is against:
        ``qdot_prev`` (n,) [rad/s or m/s], or rest (0) by default."""
        prev = self._acceleration_views()[2]
        if qdot_prev is None:
            prev[:] = 0.0
            return
        try:
            v = np.array(qdot_prev, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"q_dot_prev must be numbers, got {qdot_prev!r}") from None
        if v.shape != prev.shape or not np.all(np.isfinite(v)):
            raise InputError(
                f"q_dot_prev must be n = {prev.shape[0]} finite numbers [rad/s or m/s], "
                f"got {np.asarray(qdot_prev).tolist()}"
            )
        prev[:] = v

    @property
    def qdot_prev(self) -> np.ndarray:
        """(n,) the q_dot the next step's acceleration bound is against (a copy)."""
        return self._acceleration_views()[2].copy()

    def _limit_change(self, qdot: np.ndarray) -> np.ndarray:
        """The bound of a closed-form law stepped in Python: q_dot (n,) scaled in place
        (:func:`~redundancy.control.kernels.scale_change`) when on; it becomes q_dot_prev."""
        on, dv, prev = self._acceleration_views()
        if on[0] != 0.0:
            CK.scale_change(qdot, prev, dv)
            prev[:] = qdot
        return qdot

    def _acceleration_box(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """The bound of a QP law stepped in Python: its box lo, hi (n,) intersected in place
        (:func:`~redundancy.control.qp_kernels.acceleration_box`) when on."""
        on, dv, prev = self._acceleration_views()
        if on[0] != 0.0:
            from .qp_kernels import acceleration_box

            acceleration_box(lo, hi, prev, dv)

    def _step_done(self, qdot: np.ndarray) -> None:
        """After a QP law's step in Python: q_dot_prev becomes q_dot when the bound is on."""
        on, _, prev = self._acceleration_views()
        if on[0] != 0.0:
            prev[:] = qdot

    def prepare(self, q0: np.ndarray, goal: np.ndarray, settings: ReachSettings) -> None:
        """Called by :func:`~redundancy.control.reach.reach` before its loop with the start
        q0 (n,), the goal pose (4, 4) and the servo's settings: a law that plans ahead
        (``qp-lookahead``, with :attr:`plans_ahead` True) plans here, and reach reports
        the time it took. The default plans nothing: each step of a reactive law sees
        only the state and the goal.
        """
        return None

    # -- pickling -------------------------------------------------------------
    #: attributes that are views into another attribute's buffer (the kernels write the
    #: buffer, the views read it): not pickled, since a pickled view comes back as a copy
    #: that nothing writes, but rebuilt by :meth:`_bind` after unpickling
    _VIEWS: tuple[str, ...] = ()

    def _bind(self) -> None:  # noqa: B027 (a hook: laws without views have nothing to bind)
        """(Re)build the attributes named in ``_VIEWS``."""

    def __getstate__(self) -> dict[str, object]:
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._bind()

    def velocity(self, q: npt.ArrayLike, reference: Reference, t: float = 0.0) -> np.ndarray:
        """Joint velocity q_dot (n,) [rad/s or m/s] for joint values q at time t [s].

        Raises:
            InputError: q is not n finite numbers.
            NumericalError: the law's q_dot is not finite.
        """
        Q = self.robot.check_q(q, batch=False)
        qdot = self.step(
            Q,
            np.ascontiguousarray(reference.pose, dtype=float),
            np.ascontiguousarray(reference.velocity, dtype=float),
            t,
        )
        if not np.all(np.isfinite(qdot)):
            raise NumericalError(
                f"{self.name}: joint velocity is not finite at q = {Q.tolist()} "
                f"(w = {self.info.w:.3g})"
            )
        return np.array(qdot, dtype=float)


def check_step_inputs(n: int, q: object, pose: object, velocity: object) -> None:
    """The size and dtype checks of the fast path, in Python: ShapeError unless q is an
    (n,), pose a (4, 4) and velocity a (6,) float64 array.

    Laws stepped in Python call it first; compiled laws make the same checks inside
    their kernel and call this only to word the refusal of an argument numba could not
    type (a list, a 2-D q).
    """
    for name, a, shape in (("q", q, (n,)), ("pose", pose, (4, 4)), ("velocity", velocity, (6,))):
        if not isinstance(a, np.ndarray) or a.dtype != np.float64:
            got = f"a {a.dtype} array" if isinstance(a, np.ndarray) else type(a).__name__
            raise ShapeError(
                f"step: {name} must be a float64 array of shape {shape}, got {got} "
                "(Controller.velocity takes any numbers)"
            )
        if a.shape != shape:
            raise ShapeError(f"step: {name} must have shape {shape}, got {a.shape}")


def gains6(robot: Robot, h1: float | npt.ArrayLike | None) -> np.ndarray:
    """Feedback gains of (6.4) per Jacobian row: H1 = diag(h1) over the task."""
    out = np.zeros(6)
    if h1 is None:
        return out
    try:
        g = np.asarray(h1, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"feedback gains H1 must be numbers, got {h1!r}") from None
    if g.size == 1:
        g = np.full(robot.m, g[0])
    if g.shape != (robot.m,):
        raise InputError(f"feedback gains H1 need 1 or m = {robot.m} values, got {g.size}")
    if not np.all(np.isfinite(g)) or np.any(g <= 0):
        raise InputError(f"feedback gains H1 must be > 0, got {g.tolist()}")
    out[list(robot.task.rows)] = g
    return out
