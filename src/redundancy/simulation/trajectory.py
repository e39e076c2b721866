"""Desired tool trajectories r*(t): positions [m] and velocities [m/s] in the base frame.

A trajectory gives the tool point's desired position and velocity; the
desired orientation (for tasks with rotational components) is held at the
initial one. Positions are 3-D; planar arms move in the x-y plane (z = 0).
"""

from __future__ import annotations

import csv
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..parsing import parse_row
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
        P = np.asarray(self.points, dtype=float)
        if P.flags.writeable:
            P = P.copy()  # the caller's array may change; a read-only one is kept as is
        if P.ndim == 2 and P.shape[1] == 2:
            P = np.hstack([P, np.zeros((len(P), 1))])
        if P.ndim != 2 or P.shape[1] != 3:
            raise InputError(f"waypoints must be 2 or 3 numbers each [m], got shape {P.shape}")
        bad = ~(np.isfinite(P[:, 0]) & np.isfinite(P[:, 1]) & np.isfinite(P[:, 2]))
        if bad.any():
            _vec3(P[int(np.argmax(bad))], "waypoint")  # raises, naming the point
        T = np.asarray(self.times, dtype=float).reshape(-1)
        if len(P) < 2 or T.shape != (len(P),):
            raise InputError("waypoints need at least 2 points and one time per point")
        if not np.all(np.isfinite(T)) or np.any(np.diff(T) <= 0):
            k = int(np.argmax(~np.isfinite(T[1:]) | ~np.isfinite(T[:-1]) | (np.diff(T) <= 0)))
            raise InputError(
                f"waypoint times must increase strictly, got {T[k]:g} then {T[k + 1]:g} "
                f"(waypoints {k + 1} and {k + 2})"
            )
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
    rows = task.rows
    # the whole table at once (a file may hold millions of waypoints); a bad row is
    # reported by _task_vector, as for one vector
    if V.shape[1] != len(rows):
        _task_vector(task, V[0] if len(V) else V.reshape(-1), "waypoint 1", s)
    bad = np.zeros(len(V), dtype=bool)
    for c, row in enumerate(rows):  # a column at a time: temporaries of K booleans
        bad |= ~np.isfinite(V[:, c])
        if row >= 3:
            bad |= V[:, c] != 0.0
    if bad.any():
        k = int(np.argmax(bad))
        _task_vector(task, V[k], f"waypoint {k + 1}", s)
    points = np.tile(s, (len(V), 1))
    for c, row in enumerate(rows):
        if row < 3:
            points[:, row] = V[:, c]
    points.flags.writeable = False  # Waypoints may keep it without a copy
    return Waypoints(points=points, times=np.array(times, dtype=float))


# bytes per waypoint that read_waypoints allocates besides the table it reads: the points
# (3 doubles), the times (1) and the checks' booleans; measured in tests/test_hardening.py
WAYPOINT_ROW_BYTES = 40.0


def read_waypoints(path: str | Path, task: Task, start: npt.ArrayLike) -> Waypoints:
    """Waypoints from a CSV file with a header ``t`` and the task's components
    (e.g. ``t,x,y`` for the planar task), one row per waypoint.

    The file is read row by row into one float buffer (no Python float per cell), after
    its fields are counted against the memory budget (:mod:`redundancy.memory`).
    """
    from ..memory import read_number_rows, require_table_memory

    p = Path(path)
    want = ["t", *task.components]

    def numbers(row: Sequence[str], line: int) -> list[float]:
        return parse_row(row, f"waypoints file {p.name!r}", line=line, columns=want)

    def wrong_width(line: int, fields: int) -> InputError:
        return InputError(f"waypoints file {p.name!r} line {line} has {fields} fields; "
                          f"the header has {len(want)} ({','.join(want)})")  # fmt: skip

    try:
        # besides the table: the (K, 3) points and (K,) times made from it, K booleans
        require_table_memory(p, f"waypoints file {str(p)!r}", per_row=WAYPOINT_ROW_BYTES)
        with p.open(encoding="utf-8", newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header is None or [h.strip() for h in header] != want:
                got = ",".join(header[:20]) if header is not None else "an empty file"
                got = got if len(got) <= 80 else got[:77] + "..."
                raise InputError(
                    f"waypoints file {p.name!r} needs the header {','.join(want)}, got {got!r}"
                )
            table = read_number_rows(reader, len(want), numbers, first_line=2,
                                     on_width=wrong_width)  # fmt: skip
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"cannot read waypoints file {str(p)!r}: {exc}") from None
    if table.shape[0] < 2:
        raise InputError(
            f"waypoints file {p.name!r} needs at least 2 rows of {len(want)} numbers ({','.join(want)})"
        )
    return task_waypoints(task, start, table[:, 0], table[:, 1:])
