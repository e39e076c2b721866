"""The recorded time series of a simulation, with CSV and NPZ round trips."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["Result"]

_SERIES = (
    "t",
    "q",
    "qdot",
    "r",
    "r_ref",
    "tracking_error",
    "w",
    "criterion",
    "null_speed",
    "k1",
    "limit_hit",
    "velocity_hit",
    "clearance",
    "clearance_link",
    "clearance_obstacle",
)
_SCALARS = ("tracking_error", "w", "criterion", "null_speed", "k1", "clearance")
_FLAGS = ("limit_hit", "velocity_hit", "clearance_link", "clearance_obstacle")


@dataclass(frozen=True, eq=False)
class Result:
    """A simulated run, one row per recorded instant.

    Attributes:
        t: (T,) time [s].
        q, qdot: (T, n) joint values [rad or m] and rates [rad/s or m/s].
        r, r_ref: (T, m) task coordinates of the tool and of the reference: the
            position components [m], and for rotational components the rotation
            vector of the orientation relative to the initial one [rad].
        tracking_error: (T,) |r - r*| over the task's components.
        w: (T,) manipulability; criterion: (T,) the controller's criterion p.
        null_speed: (T,) |q_dot_0| of the null-space term; k1: (T,) gain used.
        limit_hit, velocity_hit: (T,) a joint beyond its position / rate limit.
        clearance: (T,) smallest signed distance between the links and the
            obstacles [m] (inf without obstacles); clearance_link and
            clearance_obstacle: (T,) indices of that pair into meta["links"]
            and meta["obstacles"] (-1 without obstacles).
        meta: robot, controller, scenario, dt, method, and how the run ended.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    r: np.ndarray
    r_ref: np.ndarray
    tracking_error: np.ndarray
    w: np.ndarray
    criterion: np.ndarray
    null_speed: np.ndarray
    k1: np.ndarray
    limit_hit: np.ndarray
    velocity_hit: np.ndarray
    clearance: np.ndarray
    clearance_link: np.ndarray
    clearance_obstacle: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def completed(self) -> bool:
        """Whether the run reached its end (False when it stopped on an error)."""
        return bool(self.meta.get("completed", True))

    def sample(self, rate: float) -> Result:
        """The rows nearest to a grid of ``rate`` [Hz] from the first to the last time."""
        if len(self) == 0:
            return self
        if not rate > 0:
            raise InputError(f"sampling rate must be > 0, got {rate}")
        grid = np.arange(self.t[0], self.t[-1] + 0.5 / rate, 1.0 / rate)
        idx = np.unique(np.clip(np.searchsorted(self.t, grid - 1e-9), 0, len(self) - 1))
        return replace(self, **{k: getattr(self, k)[idx] for k in _SERIES})

    def summary(self) -> dict[str, Any]:
        """Scalar figures of the run; angles of revolute joints in rad."""
        empty = len(self) == 0
        return {
            "robot": self.meta.get("robot"),
            "controller": self.meta.get("controller"),
            "completed": self.completed,
            "duration": float(self.t[-1]) if not empty else 0.0,
            "steps": len(self),
            "w_initial": float(self.w[0]) if not empty else None,
            "w_min": float(self.w.min()) if not empty else None,
            "w_max": float(self.w.max()) if not empty else None,
            "w_final": float(self.w[-1]) if not empty else None,
            "max_tracking_error": float(self.tracking_error.max()) if not empty else None,
            "q_final": self.q[-1].tolist() if not empty else None,
            "max_null_speed": float(self.null_speed.max()) if not empty else None,
            "limit_hit": bool(self.limit_hit.any()),
            "velocity_limit_hit": bool(self.velocity_hit.any()),
            "min_clearance": self.min_clearance,
            "collision": self.collision,
            "error": self.meta.get("error"),
        }

    @property
    def has_obstacles(self) -> bool:
        return bool(self.meta.get("obstacles"))

    @property
    def min_clearance(self) -> float | None:
        """Smallest clearance over the run [m], None without obstacles."""
        if not self.has_obstacles or len(self) == 0:
            return None
        return float(self.clearance.min())

    @property
    def collision(self) -> dict[str, Any] | None:
        """The first instant with clearance <= 0: ``{"t", "link", "obstacle", "depth"}``, or None."""
        if not self.has_obstacles:
            return None
        hit = np.flatnonzero(self.clearance <= 0.0)
        if hit.size == 0:
            return None
        k = int(hit[0])
        return {
            "t": float(self.t[k]),
            "link": self.meta["links"][int(self.clearance_link[k])],
            "obstacle": self.meta["obstacles"][int(self.clearance_obstacle[k])],
            "depth": float(-self.clearance.min()),
        }

    # -- files ---------------------------------------------------------------
    def save_npz(self, path: str | Path) -> Path:
        p = Path(path)
        arrays = {k: getattr(self, k) for k in _SERIES}
        np.savez_compressed(p, meta=np.array(json.dumps(self.meta)), **arrays)
        return p

    def save_csv(self, path: str | Path) -> Path:
        """One row per instant: t, q_i, qdot_i, r_j, r_ref_j, and the scalar series."""
        p = Path(path)
        n = self.q.shape[1]
        m = self.r.shape[1]
        header = (["t"] + [f"q{i}" for i in range(n)] + [f"qdot{i}" for i in range(n)]
                  + [f"r{j}" for j in range(m)] + [f"r_ref{j}" for j in range(m)]
                  + list(_SCALARS) + list(_FLAGS))  # fmt: skip
        with p.open("w", newline="") as fh:
            fh.write("# " + json.dumps(self.meta) + "\n")
            writer = csv.writer(fh)
            writer.writerow(header)
            for k in range(len(self)):
                writer.writerow(
                    [repr(float(self.t[k]))]
                    + [repr(float(v)) for v in (*self.q[k], *self.qdot[k], *self.r[k], *self.r_ref[k])]
                    + [repr(float(getattr(self, s)[k])) for s in _SCALARS]
                    + [int(getattr(self, s)[k]) for s in _FLAGS]
                )  # fmt: skip
        return p

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Load a result written by :meth:`save_npz` or :meth:`save_csv`."""
        p = Path(path)
        if not p.exists():
            raise InputError(f"no such result file: {p}")
        if p.suffix == ".npz":
            with np.load(p, allow_pickle=False) as data:
                arrays = {k: data[k] for k in _SERIES}
                meta = json.loads(str(data["meta"]))
            return cls(**arrays, meta=meta)
        if p.suffix == ".csv":
            with p.open() as fh:
                first = fh.readline()
                meta = json.loads(first[2:]) if first.startswith("# ") else {}
                reader = csv.reader(fh)
                header = next(reader)
                rows = np.array([[float(v) for v in row] for row in reader]).reshape(
                    -1, len(header)
                )
            col = {h: i for i, h in enumerate(header)}
            n = sum(1 for h in header if h.startswith("q") and h[1:].isdigit())
            m = sum(1 for h in header if h.startswith("r") and h[1:].isdigit())

            def block(prefix: str, k: int) -> np.ndarray:
                return rows[:, [col[f"{prefix}{i}"] for i in range(k)]]

            scalars = {s: rows[:, col[s]] for s in _SCALARS}
            flags = {s: rows[:, col[s]].astype(bool if s.endswith("hit") else np.int64)
                     for s in _FLAGS}  # fmt: skip
            return cls(t=rows[:, col["t"]], q=block("q", n), qdot=block("qdot", n),
                       r=block("r", m), r_ref=block("r_ref", m), **scalars, **flags, meta=meta)  # fmt: skip
        raise InputError(f"unknown result format {p.suffix!r}; valid: .npz, .csv")

    def equals(self, other: Result, tol: float = 0.0) -> bool:
        """Whether every series agrees within ``tol`` (exactly, by default)."""
        for f in fields(self):
            if f.name == "meta":
                continue
            a, b = getattr(self, f.name), getattr(other, f.name)
            if a.shape != b.shape or not np.allclose(a, b, atol=tol, rtol=0):
                return False
        return True
