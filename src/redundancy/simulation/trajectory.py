"""Desired tool trajectories r*(t): positions [m] and velocities [m/s] in the base frame.

A trajectory gives the tool point's desired position and velocity; the
desired orientation (for tasks with rotational components) is held at the
initial one. Positions are 3-D; planar arms move in the x-y plane (z = 0).
"""

from __future__ import annotations

import csv
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..parsing import parse_table
from ..task import Task

__all__ = [
    "Circle",
    "FunctionTrajectory",
    "Hold",
    "Line",
    "Trajectory",
    "Waypoints",
    "read_waypoints",
    "task_line",
    "task_waypoints",
]


def _vec3(v: npt.ArrayLike, what: str) -> np.ndarray:
    a = np.array(v, dtype=float).reshape(-1)
    if a.size == 2:
        a = np.append(a, 0.0)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(f"{what} must be 2 or 3 finite numbers [m], got {np.asarray(v).tolist()}")
    return a


class Trajectory(ABC):
    """r*(t): desired tool position and velocity."""

    duration: float | None = None

    @abstractmethod
    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,) [m], velocity (3,) [m/s]) at time t [s]."""

    def anchored(self, start: np.ndarray) -> Trajectory:
        """This trajectory with an unspecified start replaced by ``start`` (the initial tool point)."""
        return self


@dataclass(frozen=True)
class Line(Trajectory):
    """Straight line at constant velocity: r*(t) = start + velocity t.

    ``start=None`` starts at the tool's initial position (the paper's
    r*(t) = r(0) - [0, 0.01]^T t of section 5).
    """

    velocity: tuple[float, ...] | np.ndarray
    start: tuple[float, ...] | np.ndarray | None = None
    duration: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", _vec3(self.velocity, "line velocity"))
        if self.start is not None:
            object.__setattr__(self, "start", _vec3(self.start, "line start"))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if self.start is None:
            raise InputError("line start is not set; simulate() anchors it at the tool point")
        v = np.asarray(self.velocity)
        return np.asarray(self.start) + v * t, v.copy()

    def anchored(self, start: np.ndarray) -> Trajectory:
        if self.start is not None:
            return self
        return Line(velocity=self.velocity, start=start, duration=self.duration)


@dataclass(frozen=True)
class Hold(Trajectory):
    """Stay at one point (default: the initial tool point)."""

    point: tuple[float, ...] | np.ndarray | None = None
    duration: float | None = None

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if self.point is None:
            raise InputError("hold point is not set; simulate() anchors it at the tool point")
        return _vec3(self.point, "hold point"), np.zeros(3)

    def anchored(self, start: np.ndarray) -> Trajectory:
        return self if self.point is not None else Hold(point=start, duration=self.duration)


@dataclass(frozen=True)
class Waypoints(Trajectory):
    """Piecewise-linear path through ``points`` (K, 3) reached at ``times`` (K,) [s]."""

    points: npt.ArrayLike
    times: npt.ArrayLike
    _P: np.ndarray = field(init=False, repr=False)
    _T: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        P = np.array([_vec3(p, "waypoint") for p in np.asarray(self.points, dtype=float)])
        T = np.asarray(self.times, dtype=float).reshape(-1)
        if len(P) < 2 or T.shape != (len(P),):
            raise InputError("waypoints need at least 2 points and one time per point")
        if not np.all(np.isfinite(T)) or np.any(np.diff(T) <= 0):
            raise InputError(f"waypoint times must increase strictly, got {T.tolist()}")
        object.__setattr__(self, "_P", P)
        object.__setattr__(self, "_T", T)
        object.__setattr__(self, "duration", float(T[-1]))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        P, T = self._P, self._T
        if t <= T[0]:
            return P[0].copy(), np.zeros(3)
        if t >= T[-1]:
            return P[-1].copy(), np.zeros(3)
        k = int(np.searchsorted(T, t, side="right")) - 1
        v = (P[k + 1] - P[k]) / (T[k + 1] - T[k])
        return P[k] + v * (t - T[k]), v


@dataclass(frozen=True)
class Circle(Trajectory):
    """Circle of ``radius`` [m] about ``center`` in the plane normal to ``normal``,
    one turn per ``period`` [s], starting at angle ``phase`` [rad]."""

    center: tuple[float, ...] | np.ndarray
    radius: float
    period: float
    normal: tuple[float, ...] | np.ndarray = (0.0, 0.0, 1.0)
    phase: float = 0.0
    duration: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "circle center"))
        nrm = _vec3(self.normal, "circle normal")
        if np.linalg.norm(nrm) < 1e-12:
            raise InputError("circle normal must be non-zero")
        object.__setattr__(self, "normal", nrm / np.linalg.norm(nrm))
        if not (self.radius > 0 and self.period > 0):
            raise InputError(
                f"circle radius and period must be > 0, got {self.radius}, {self.period}"
            )

    def _basis(self) -> tuple[np.ndarray, np.ndarray]:
        nrm = np.asarray(self.normal)
        a = np.eye(3)[int(np.argmin(np.abs(nrm)))]
        u = np.cross(nrm, a)
        u /= np.linalg.norm(u)
        return u, np.cross(nrm, u)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        u, v = self._basis()
        om = 2 * math.pi / self.period
        a = self.phase + om * t
        p = np.asarray(self.center) + self.radius * (math.cos(a) * u + math.sin(a) * v)
        return p, self.radius * om * (-math.sin(a) * u + math.cos(a) * v)


@dataclass(frozen=True)
class FunctionTrajectory(Trajectory):
    """Any callable: ``fn(t) -> position`` or ``(position, velocity)``.

    Without a velocity the trajectory differentiates the position by central
    differences with step ``step`` [s].
    """

    fn: Callable[[float], object]
    duration: float | None = None
    step: float = 1e-6

    def _position(self, t: float) -> tuple[np.ndarray, np.ndarray | None]:
        out = self.fn(t)
        if isinstance(out, tuple) and len(out) == 2:
            return _vec3(out[0], "trajectory position"), _vec3(out[1], "trajectory velocity")
        return _vec3(out, "trajectory position"), None  # type: ignore[arg-type]

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        p, v = self._position(t)
        if v is None:
            h = self.step
            v = (self._position(t + h)[0] - self._position(t - h)[0]) / (2 * h)
        return p, v


def _task_vector(
    task: Task, values: npt.ArrayLike, what: str, start: np.ndarray | None
) -> np.ndarray:
    """A 3-vector from the task's m row values: positional rows set x, y, z (the rest from
    ``start``, or 0); rotational rows must be 0 (the orientation is held)."""
    rows = task.rows
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.shape != (len(rows),) or not np.all(np.isfinite(v)):
        raise InputError(
            f"{what} needs {len(rows)} finite numbers, one per task row ({task.name}: "
            f"{', '.join(task.components)}), got {np.asarray(values).reshape(-1).tolist()}"
        )
    out = np.zeros(3) if start is None else np.array(start, dtype=float)
    for value, row in zip(v, rows, strict=True):
        if row < 3:
            out[row] = value
        elif value != 0.0:
            raise InputError(
                f"{what}: the rotational rows must be 0, since the desired orientation is "
                f"held at the start one (got {value:g} for {task.components[rows.index(row)]})"
            )
    return out


def task_line(task: Task, velocity: npt.ArrayLike, duration: float | None = None) -> Line:
    """r*(t) = r(0) + v t from one velocity per task row (m values) [m/s; rad/s = 0]."""
    return Line(_task_vector(task, velocity, "velocity", None), duration=duration)


def task_waypoints(
    task: Task, start: npt.ArrayLike, times: npt.ArrayLike, values: npt.ArrayLike
) -> Waypoints:
    """A piecewise-linear r*(t) through ``values`` (K, m) at ``times`` (K,) [s]; positional
    components outside the task stay at ``start`` (3,), the initial tool point [m]."""
    s = _vec3(start, "start point")
    V = np.asarray(values, dtype=float)
    if V.ndim != 2:
        raise InputError(f"waypoint values must be a table (K, m), got shape {V.shape}")
    points = [_task_vector(task, row, f"waypoint {k + 1}", s) for k, row in enumerate(V)]
    return Waypoints(points=np.array(points), times=np.asarray(times, dtype=float))


def read_waypoints(path: str | Path, task: Task, start: npt.ArrayLike) -> Waypoints:
    """Waypoints from a CSV file with a header ``t`` and the task's components
    (e.g. ``t,x,y`` for the planar task), one row per waypoint."""
    from ..memory import require_text_memory

    p = Path(path)
    try:
        require_text_memory(p, f"waypoints file {str(p)!r}")
        text = p.read_text(encoding="utf-8")
        rows = list(csv.reader(text.splitlines()))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"cannot read waypoints file {str(p)!r}: {exc}") from None
    want = ["t", *task.components]
    if not rows or [h.strip() for h in rows[0]] != want:
        got = ",".join(rows[0]) if rows else "an empty file"
        raise InputError(
            f"waypoints file {p.name!r} needs the header {','.join(want)}, got {got!r}"
        )
    table = parse_table(rows[1:], f"waypoints file {p.name!r}", first_line=2, columns=want)
    if table.shape[0] < 2:
        raise InputError(
            f"waypoints file {p.name!r} needs at least 2 rows of {len(want)} numbers ({','.join(want)})"
        )
    return task_waypoints(task, start, table[:, 0], table[:, 1:])
