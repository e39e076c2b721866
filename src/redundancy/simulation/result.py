"""The recorded time series of a simulation, with CSV and NPZ round trips."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..outdir import atomic_write
from ..parsing import parse_row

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
        if not (rate > 0 and math.isfinite(rate)):
            raise InputError(f"sampling rate must be a finite number > 0, got {rate}")
        from ..memory import require_memory

        points = (float(self.t[-1]) - float(self.t[0])) * rate + 1.0
        require_memory(24.0 * points, f"sampling at {rate:g} Hz", "use a lower rate")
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
            "clearance_mode": self.meta.get("clearance_mode") if self.has_obstacles else None,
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
        """Write every series and the metadata to ``path`` (``.npz`` appended if missing),
        atomically (a reader or a killed run never leaves a part of it); returns the path."""
        p = Path(path)
        if p.suffix != ".npz":
            p = p.with_name(p.name + ".npz")  # as numpy names it
        arrays = {k: getattr(self, k) for k in _SERIES}
        with atomic_write(p) as tmp, tmp.open("wb") as fh:
            np.savez_compressed(fh, meta=np.array(json.dumps(self.meta)), **arrays)
        return p

    def save_csv(self, path: str | Path) -> Path:
        """One row per instant: t, q_i, qdot_i, r_j, r_ref_j, and the scalar series
        (written atomically, as :meth:`save_npz`)."""
        p = Path(path)
        n = self.q.shape[1]
        m = self.r.shape[1]
        header = (["t"] + [f"q{i}" for i in range(n)] + [f"qdot{i}" for i in range(n)]
                  + [f"r{j}" for j in range(m)] + [f"r_ref{j}" for j in range(m)]
                  + list(_SCALARS) + list(_FLAGS))  # fmt: skip
        with atomic_write(p) as tmp, tmp.open("w", newline="") as fh:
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
        """Load a result written by :meth:`save_npz` or :meth:`save_csv`.

        The file is checked before it is used: every series present, of one
        length T >= 1 and of the shapes above, ``t``, ``q`` and ``w`` finite and
        ``t`` non-decreasing, the metadata a JSON object with the types that
        :meth:`save_npz` writes. Pickled arrays are refused, and the arrays'
        sizes are read from their headers and checked against the memory
        budget before they are decompressed.

        Raises:
            InputError: the file is missing, unreadable, of another format or
                inconsistent; the message names the file and what is wrong.
        """
        p = Path(path)
        if not p.is_file():
            raise InputError(f"no such result file: {p}")
        if p.suffix == ".npz":
            arrays, meta = _read_npz(p)
        elif p.suffix == ".csv":
            arrays, meta = _read_csv(p)
        else:
            raise InputError(f"unknown result format {p.suffix!r}; valid: .npz, .csv")
        return cls(**_checked_series(p, arrays), meta=_checked_meta(p, meta, arrays))

    def equals(self, other: Result, tol: float = 0.0) -> bool:
        """Whether every series agrees within ``tol`` (exactly, by default)."""
        for f in fields(self):
            if f.name == "meta":
                continue
            a, b = getattr(self, f.name), getattr(other, f.name)
            if a.shape != b.shape or not np.allclose(a, b, atol=tol, rtol=0):
                return False
        return True


# -- reading files back -------------------------------------------------------------


def _bad(path: Path, what: str) -> InputError:
    return InputError(f"{path} is not a result file of redundancy: {what}")


def _read_npz(p: Path) -> tuple[dict[str, np.ndarray], Any]:
    import zipfile
    import zlib

    from ..memory import FIXED_BYTES, NPZ_BYTES_FACTOR, require_memory

    try:
        with zipfile.ZipFile(p) as zf:
            names = set(zf.namelist())
            missing = [k for k in ("meta", *_SERIES) if f"{k}.npy" not in names]
            if missing:
                raise _bad(p, f"missing {', '.join(missing)}")
            total = 0.0
            for k in ("meta", *_SERIES):
                with zf.open(f"{k}.npy") as fh:
                    version = np.lib.format.read_magic(fh)
                    read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                                   else np.lib.format.read_array_header_2_0)  # fmt: skip
                    shape, _, dtype = read_header(fh)
                if dtype.hasobject:
                    raise _bad(p, f"{k} holds Python objects (pickled data is refused)")
                total += float(np.prod(shape, dtype=float)) * dtype.itemsize
            require_memory(NPZ_BYTES_FACTOR * total + FIXED_BYTES, f"the series in {p}",
                           "this file cannot be loaded here")  # fmt: skip
        with np.load(p, allow_pickle=False) as data:
            arrays = {k: np.asarray(data[k]) for k in _SERIES}
            meta_text = data["meta"]
    except InputError:
        raise
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise _bad(p, f"not a readable .npz archive ({type(exc).__name__}: {exc})") from None
    if meta_text.shape != () or meta_text.dtype.kind != "U":
        raise _bad(p, "meta is not a JSON string")
    try:
        meta = json.loads(str(meta_text))
    except json.JSONDecodeError as exc:
        raise _bad(p, f"meta is not valid JSON ({exc})") from None
    return arrays, meta


# bytes per row of a result CSV that loading allocates besides the table and its copy
CSV_ROW_BYTES = 40.0


def _read_csv(p: Path) -> tuple[dict[str, np.ndarray], Any]:
    from ..memory import read_number_rows, require_table_memory

    # besides the table: a copy of every column (the series), and the checks' temporaries
    # (the flags as integers, the steps of t): measured in tests/test_hardening.py
    require_table_memory(p, f"the result file {p}", per_value=8.0, per_row=CSV_ROW_BYTES)

    def numbers(row: Sequence[str], line: int) -> list[float]:
        try:  # inf and nan are values of a run (e.g. no obstacle: clearance inf)
            return parse_row(row, "", line=line, columns=header, finite=False)
        except InputError as exc:
            raise _bad(p, str(exc)) from None

    def wrong_width(line: int, fields: int) -> InputError:
        return _bad(p, f"line {line} has {fields} fields, the header {width}")

    try:
        with p.open(newline="") as fh:
            first = fh.readline()
            if not first.startswith("# "):
                raise _bad(p, "the first line is not '# ' and the JSON metadata")
            try:
                meta = json.loads(first[2:])
            except json.JSONDecodeError as exc:
                raise _bad(p, f"the metadata line is not valid JSON ({exc})") from None
            reader = csv.reader(fh)
            header = next(reader, None)
            if not header:
                raise _bad(p, "no header row")
            # row by row into one float buffer: no Python float per cell (memory.py)
            width = len(header)
            data = read_number_rows(reader, width, numbers, first_line=3,
                                    on_width=wrong_width)  # fmt: skip
    except (UnicodeDecodeError, csv.Error) as exc:
        raise _bad(p, f"not a CSV text file ({exc})") from None
    col = {h: i for i, h in enumerate(header)}
    if len(col) != len(header):
        raise _bad(p, "a column name repeats in the header")
    n = sum(1 for h in header if h.startswith("q") and h[1:].isdigit())
    m = sum(1 for h in header if h.startswith("r") and h[1:].isdigit())
    need = (["t"] + [f"{b}{i}" for b in ("q", "qdot") for i in range(n)]
            + [f"{b}{j}" for b in ("r", "r_ref") for j in range(m)]
            + list(_SCALARS) + list(_FLAGS))  # fmt: skip
    missing = [h for h in need if h not in col]
    if missing:
        raise _bad(p, f"missing columns {', '.join(missing[:6])}")

    # each series its own contiguous copy, so that the table's buffer is freed on return
    def block(prefix: str, k: int) -> np.ndarray:
        return data[:, [col[f"{prefix}{i}"] for i in range(k)]]

    def column(name: str) -> np.ndarray:
        return data[:, col[name]].copy()

    arrays = {"t": column("t"), "q": block("q", n), "qdot": block("qdot", n),
              "r": block("r", m), "r_ref": block("r_ref", m),
              **{s: column(s) for s in _SCALARS},
              **{s: column(s) for s in _FLAGS}}  # fmt: skip
    return arrays, meta


def _checked_series(p: Path, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    t = arrays["t"]
    if t.ndim != 1 or t.shape[0] < 1:
        raise _bad(p, f"t must be a series of at least one time, has shape {t.shape}")
    T = t.shape[0]
    q = arrays["q"]
    if q.ndim != 2 or q.shape[0] != T or q.shape[1] < 1:
        raise _bad(p, f"q must have shape ({T}, n), has {q.shape}")
    n = q.shape[1]
    r = arrays["r"]
    if r.ndim != 2 or r.shape[0] != T or not 1 <= r.shape[1] <= 6:
        raise _bad(p, f"r must have shape ({T}, m) with 1 <= m <= 6, has {r.shape}")
    m = r.shape[1]
    want = {"qdot": (T, n), "r_ref": (T, m), **{s: (T,) for s in (*_SCALARS, *_FLAGS)}}
    out: dict[str, np.ndarray] = {}
    for k in _SERIES:
        a = arrays[k]
        if k in want and a.shape != want[k]:
            raise _bad(p, f"{k} must have shape {want[k]}, has {a.shape}")
        if a.dtype.kind not in "biuf":
            raise _bad(p, f"{k} must hold numbers, holds {a.dtype}")
        out[k] = a
    for k in ("t", "q", "w"):
        if not np.all(np.isfinite(out[k])):
            raise _bad(p, f"{k} holds NaN or infinity")
    if np.any(np.diff(out["t"]) < 0):
        raise _bad(p, "the times t decrease")
    for k in ("limit_hit", "velocity_hit"):
        if not np.all((out[k] == 0) | (out[k] == 1)):
            raise _bad(p, f"{k} must hold 0 or 1")
        out[k] = out[k].astype(bool)
    for k in ("clearance_link", "clearance_obstacle"):
        v = out[k]
        if not np.all(np.isfinite(v)) or np.any(v != np.round(v)) or np.any(v < -1):
            raise _bad(p, f"{k} must hold indices >= -1")
        out[k] = v.astype(np.int64)
    for k in ("t", "q", "qdot", "r", "r_ref", *_SCALARS):
        out[k] = out[k].astype(float, copy=False)  # no second copy of a file's series
    return out


_META_TYPES: dict[str, tuple[type, ...]] = {
    "robot": (str,), "controller": (str,), "scenario": (str, type(None)), "method": (str,),
    "task": (str,), "dt": (int, float), "completed": (bool,), "error": (str, type(None)),
    "links": (list,), "obstacles": (list,), "clearance_mode": (str,),
}  # fmt: skip


def _checked_meta(p: Path, meta: Any, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    if not isinstance(meta, dict):
        raise _bad(p, "the metadata is not a JSON object")
    for key, types in _META_TYPES.items():
        if key in meta and not isinstance(meta[key], types):
            raise _bad(p, f"metadata {key!r} has the wrong type ({type(meta[key]).__name__})")
    for key, idx in (("links", "clearance_link"), ("obstacles", "clearance_obstacle")):
        names = meta.get(key, [])
        if not all(isinstance(x, str) for x in names):
            raise _bad(p, f"metadata {key!r} must be a list of names")
        if int(np.max(arrays[idx], initial=-1)) >= len(names):
            raise _bad(p, f"{idx} indexes past the {len(names)} names of metadata {key!r}")
    return dict(meta)
