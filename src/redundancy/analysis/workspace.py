"""Workspace maps: how manipulable an arm is across the points it can reach.

Planar 3R arms: at each point of a grid of end-point positions, the best w
over the self-motion, from the closed-form inverse kinematics of every end
angle phi (both elbow branches) — the paper's use of w for arm design.
Spatial arms: w statistics of sampled configurations, binned by end-point
position. The sampled map can show the dynamic manipulability w_d instead
(``measure="w_dynamic"``, Yoshikawa 1985) on a robot with an inertia model.

The work is split into chunks (rows of the grid, or batches of samples) that
each run the compiled batch kernel; :mod:`redundancy.analysis.sweep` runs them
locally or on a Dask cluster and resumes from finished chunks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..robot import Robot
from ..seeding import check_seed, generator

__all__ = [
    "MEASURES",
    "PlanarArm3R",
    "WorkspaceMap",
    "planar_best_w_rows",
    "planar_grid",
    "workspace_map",
]

#: What a map can show: the measure of manipulability w (eq. 2.5) or the dynamic one w_d.
MEASURES = ("w", "w_dynamic")


@dataclass(frozen=True)
class PlanarArm3R:
    """The numbers of a planar 3R arm in the paper's convention [m]."""

    l0: float
    l1: float
    l2: float
    l3: float

    def __post_init__(self) -> None:
        for name in ("l0", "l1", "l2", "l3"):
            try:
                v = float(getattr(self, name))
            except (TypeError, ValueError):
                raise InputError(
                    f"{name} must be a number [m], got {getattr(self, name)!r}"
                ) from None
            low_ok = v >= 0 if name == "l0" else v > 0
            if not (math.isfinite(v) and low_ok and v <= MAX_LINK_LENGTH):
                bound = ">= 0" if name == "l0" else "> 0"
                raise InputError(
                    f"link length {name} must be finite, {bound} and at most "
                    f"{MAX_LINK_LENGTH:g} m, got {v:g}"
                )
            object.__setattr__(self, name, v)

    @classmethod
    def from_robot(cls, robot: Robot) -> PlanarArm3R:
        if not robot.planar or robot.n != 3:
            raise InputError(
                f"the planar workspace map needs a planar 3R arm; {robot.name!r} is not one"
            )
        l0 = float(robot.joints[0].origin[1, 3])
        l1 = float(robot.joints[1].origin[1, 3])
        l2 = float(robot.joints[2].origin[1, 3])
        l3 = float(robot.tool[1, 3])
        return cls(l0, l1, l2, l3)

    @property
    def reach(self) -> float:
        return self.l1 + self.l2 + self.l3


def _check_resolution(resolution: int) -> None:
    if not 2 <= resolution <= MAX_RESOLUTION:
        raise InputError(
            f"resolution must be between 2 and {MAX_RESOLUTION} grid points a side, got {resolution}"
        )


def planar_grid(arm: PlanarArm3R, resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """Grid coordinates (xs (R,), ys (R,)) covering the reachable disc [m]."""
    _check_resolution(resolution)
    R = arm.reach * 1.02
    return np.linspace(-R, R, resolution), np.linspace(arm.l0 - R, arm.l0 + R, resolution)


def _w_planar(arm: PlanarArm3R, t2: np.ndarray, t3: np.ndarray) -> np.ndarray:
    """w of the planar 3R position task, closed form: |det| of the 2x2 minors combined."""
    # J columns in a frame where theta1 = 0; w does not depend on theta1
    c2, s2 = np.cos(t2), np.sin(t2)
    c23, s23 = np.cos(t2 + t3), np.sin(t2 + t3)
    a = np.stack(
        [arm.l1 + arm.l2 * c2 + arm.l3 * c23, arm.l2 * s2 + arm.l3 * s23]
    )  # col 1 (rotated)
    b = np.stack([arm.l2 * c2 + arm.l3 * c23, arm.l2 * s2 + arm.l3 * s23])
    c = np.stack([arm.l3 * c23, arm.l3 * s23])
    # J J^T = sum of outer products; w = sqrt(det)
    g11 = a[0] ** 2 + b[0] ** 2 + c[0] ** 2
    g22 = a[1] ** 2 + b[1] ** 2 + c[1] ** 2
    g12 = a[0] * a[1] + b[0] * b[1] + c[0] * c[1]
    return np.sqrt(np.maximum(g11 * g22 - g12 * g12, 0.0))


def planar_best_w_rows(
    arm: PlanarArm3R, xs: np.ndarray, ys: np.ndarray, phis: int = 720
) -> np.ndarray:
    """Best w over the self-motion at every (x, y) of the rows ``ys`` x columns ``xs``.

    NaN where the point is out of reach. Shape (len(ys), len(xs)). Rows are
    done a block at a time, so that memory stays near 16 MB per temporary.
    """
    xs = np.asarray(xs, dtype=float)
    ys = np.asarray(ys, dtype=float)
    out = np.empty((ys.size, xs.size))
    block = max(1, PLANAR_BLOCK_ELEMENTS // max(1, xs.size * phis))
    for start in range(0, ys.size, block):
        out[start : start + block] = _planar_best_w_block(arm, xs, ys[start : start + block], phis)
    return out


PLANAR_BLOCK_ELEMENTS = 2_000_000  # (rows x columns x end angles) per block
# the longest link of a planar design [m]: far beyond any arm, and small enough
# that the squares and products of the closed form stay finite
MAX_LINK_LENGTH = 1e6
# configurations evaluated at once by a sampled-map chunk (about 110 MB for n = 7)
SPATIAL_BATCH = 100_000
MAX_RESOLUTION = 4000


def _planar_best_w_block(arm: PlanarArm3R, xs: np.ndarray, ys: np.ndarray, phis: int) -> np.ndarray:
    phi = np.linspace(0.0, 2 * np.pi, phis, endpoint=False)
    X, Y, P = np.meshgrid(xs, ys, phi, indexing="xy")  # (ny, nx, nphi)
    wx = X - arm.l3 * np.sin(P)
    wy = (Y - arm.l0) - arm.l3 * np.cos(P)
    c2 = (wx**2 + wy**2 - arm.l1**2 - arm.l2**2) / (2 * arm.l1 * arm.l2)
    ok = np.abs(c2) <= 1.0
    t2 = np.arccos(np.clip(c2, -1.0, 1.0))
    best = np.full(X.shape[:2], -np.inf)
    for sign in (1.0, -1.0):
        th2 = sign * t2
        t1 = np.arctan2(wx, wy) - np.arctan2(arm.l2 * np.sin(th2), arm.l1 + arm.l2 * np.cos(th2))
        th3 = P - t1 - th2
        w = np.where(ok, _w_planar(arm, th2, th3), -np.inf)
        best = np.maximum(best, w.max(axis=2))
    return np.where(np.isfinite(best), best, np.nan)


@dataclass(frozen=True, eq=False)
class WorkspaceMap:
    """A map of manipulability over end-point positions.

    Attributes:
        kind: ``"planar-best-w"`` (best w over the self-motion) or
            ``"spatial-sampled"`` (statistics of sampled configurations).
        xs, ys: (R,) cell centers [m] (for spatial maps x and y of the base frame,
            the statistics taken over all heights z).
        values: (R, R) best w (planar) or max w (spatial); NaN where unreached.
        mean: (R, R) mean w of the samples (spatial only, else NaN).
        count: (R, R) samples per cell (spatial only, else 0).
        recomputed_chunks: chunks of a resumed sweep that were found damaged on
            disk and computed again (see :mod:`redundancy.analysis.sweep`).
        measure: ``"w"`` or ``"w_dynamic"`` (then values and mean are of w_d).
        undefined: (R, R) samples per cell at which the measure is not defined
            (w_d where M(q) is singular or overflows); they count as reached in
            ``count``, not in ``values`` or ``mean``. None: every sample defined
            (maps of w).
    """

    robot: str
    kind: str
    xs: np.ndarray
    ys: np.ndarray
    values: np.ndarray
    mean: np.ndarray
    count: np.ndarray
    measure: str = "w"
    recomputed_chunks: tuple[int, ...] = ()
    undefined: np.ndarray | None = None

    @property
    def reachable_fraction(self) -> float:
        """Fraction of the grid's cells that the tool reached (whether or not the measure
        is defined there)."""
        return float((np.isfinite(self.values) | (self.count > 0)).mean())

    @property
    def undefined_cells(self) -> int:
        """Cells reached where the measure is defined at none of the samples (NaN in
        ``values`` although ``count`` > 0)."""
        return int(((self.count > 0) & ~np.isfinite(self.values)).sum())

    @property
    def undefined_samples(self) -> int:
        """Samples at which the measure is not defined."""
        return 0 if self.undefined is None else int(self.undefined.sum())

    @property
    def average(self) -> float:
        """Mean of ``values`` over the reached cells: the workspace-averaged manipulability."""
        v = self.values[np.isfinite(self.values)]
        return float(v.mean()) if v.size else float("nan")

    def save(self, path: str) -> None:
        """Write the map to ``path`` (``.npz`` appended if missing), atomically: a reader
        or a killed run never leaves a part of it there."""
        from ..outdir import atomic_write

        undefined = np.zeros_like(self.count) if self.undefined is None else self.undefined
        target = path if path.endswith(".npz") else path + ".npz"
        with atomic_write(target) as tmp, tmp.open("wb") as fh:
            np.savez_compressed(fh, robot=self.robot, kind=self.kind, xs=self.xs, ys=self.ys,
                                values=self.values, mean=self.mean, count=self.count,
                                measure=self.measure, undefined=undefined)  # fmt: skip


def spatial_chunk(
    robot_name: str, task: str, seed: int, chunk: int, samples: int, xs: np.ndarray, ys: np.ndarray
) -> np.ndarray:
    """(3, R, R): count, sum of w and max of w of ``samples`` random configurations,
    binned by tool (x, y). A top-level function, so that Dask can run it."""
    from ..models import get_model

    return _binned_samples(get_model(robot_name, task=task), "w", seed, chunk, samples, xs, ys)


def spatial_robot_chunk(
    robot: Robot, measure: str, seed: int, chunk: int, samples: int, xs: np.ndarray,
    ys: np.ndarray
) -> np.ndarray:  # fmt: skip
    """:func:`spatial_chunk` for a robot handed over whole (a URDF arm, a robot with
    inertia) and either measure of :data:`MEASURES`; for ``w_dynamic`` a fourth layer
    (4, R, R) counts the samples at which w_d is not defined (a singular M(q))."""
    return _binned_samples(robot, measure, seed, chunk, samples, xs, ys)


def _binned_samples(
    robot: Robot, measure: str, seed: int, chunk: int, samples: int, xs: np.ndarray,
    ys: np.ndarray
) -> np.ndarray:  # fmt: skip
    from ..kinematics import tool_pose
    from .manipulability import manipulability

    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    rng = generator(seed, chunk)
    R = xs.size
    dx = xs[1] - xs[0]
    out = np.zeros((4 if measure == "w_dynamic" else 3, R, R))
    out[2] = -np.inf
    # a batch at a time (the draws are the same as in one call), so memory is bounded
    for start in range(0, samples, SPATIAL_BATCH):
        Q = rng.uniform(lo, hi, size=(min(SPATIAL_BATCH, samples - start), robot.n))
        p = tool_pose(robot, Q)[:, :3, 3]
        if measure == "w_dynamic":
            from ..dynamics import dynamic_manipulability

            w = np.asarray(dynamic_manipulability(robot, Q))
        else:
            w = np.asarray(manipulability(robot, Q))
        ix = np.clip(np.round((p[:, 0] - xs[0]) / dx).astype(int), 0, R - 1)
        iy = np.clip(np.round((p[:, 1] - ys[0]) / dx).astype(int), 0, R - 1)
        np.add.at(out[0], (iy, ix), 1.0)  # every sample reaches its cell
        # NaN where w_d is not defined (a singular M(q)): counted, not averaged
        ok = np.isfinite(w)
        np.add.at(out[1], (iy[ok], ix[ok]), w[ok])
        np.maximum.at(out[2], (iy[ok], ix[ok]), w[ok])
        if out.shape[0] == 4:
            np.add.at(out[3], (iy[~ok], ix[~ok]), 1.0)
    return out


def planar_chunk(
    l0: float, l1: float, l2: float, l3: float, xs: np.ndarray, ys: np.ndarray, phis: int
) -> np.ndarray:
    """:func:`planar_best_w_rows` as a top-level function of plain numbers (for Dask)."""
    return planar_best_w_rows(PlanarArm3R(l0, l1, l2, l3), xs, ys, phis)


def workspace_map(
    robot: Robot,
    resolution: int = 80,
    *,
    samples: int = 400_000,
    phis: int = 720,
    seed: int = 0,
    chunks: int = 16,
    out: str | None = None,
    scheduler: str | None = None,
    progress: Callable[[float], None] | None = None,
    measure: str = "w",
) -> WorkspaceMap:
    """The manipulability map of ``robot`` (planar 3R: best w; else sampled statistics).

    The work runs in ``chunks`` pieces (locally, or on Dask with ``scheduler``);
    with ``out`` finished pieces are kept in ``out/chunks`` and reused by a rerun.
    With ``measure="w_dynamic"`` the map is the sampled statistics of w_d (any
    robot with an inertia model, planar ones included).

    Raises:
        InputError: bad sizes or an unknown measure.
        ModelError: ``w_dynamic`` on a robot without inertia.
    """
    from .sweep import run_sweep, sweep_key

    if measure not in MEASURES:
        raise InputError(f"unknown measure {measure!r}; valid: {', '.join(MEASURES)}")
    if measure == "w_dynamic":
        from ..dynamics import require_inertia

        require_inertia(robot)

    if chunks < 1:
        raise InputError(f"chunks must be >= 1, got {chunks}")
    if samples < chunks:
        raise InputError(f"samples must be at least the number of chunks ({chunks}), got {samples}")
    if phis < 1:
        raise InputError(f"phis (end angles tried per point) must be >= 1, got {phis}")
    _check_resolution(resolution)
    check_seed(seed)
    from ..memory import require_memory

    cells = float(resolution) ** 2
    if robot.planar and robot.n == 3 and measure == "w":
        require_memory(8.0 * cells * 3 + 8.0 * PLANAR_BLOCK_ELEMENTS * 12,
                       f"a {resolution} x {resolution} map", "use a smaller --resolution")  # fmt: skip
    else:
        per_sample = 8.0 * (robot.n + 16 * (robot.n + 1) + 8 + 3 * robot.n * robot.n)
        require_memory(8.0 * 3 * cells * (chunks + 2) + per_sample * min(samples, SPATIAL_BATCH),
                       f"{chunks} chunks of a {resolution} x {resolution} map",
                       "use fewer --chunks or a smaller --resolution")  # fmt: skip
    if robot.planar and robot.n == 3 and measure == "w":
        arm = PlanarArm3R.from_robot(robot)
        xs, ys = planar_grid(arm, resolution)
        parts = np.array_split(np.arange(resolution), min(chunks, resolution))
        args = [(arm.l0, arm.l1, arm.l2, arm.l3, xs, ys[idx], phis) for idx in parts]
        key = sweep_key({"kind": "planar", "arm": [arm.l0, arm.l1, arm.l2, arm.l3],
                         "resolution": resolution, "phis": phis})  # fmt: skip
        sweep = run_sweep(planar_chunk, args, key=key, out=out, scheduler=scheduler,
                          progress=progress)  # fmt: skip
        values = np.vstack(sweep.values)
        nan = np.full_like(values, np.nan)
        return WorkspaceMap(robot.name, "planar-best-w", xs, ys, values, nan,
                            np.zeros_like(values), recomputed_chunks=sweep.recomputed)  # fmt: skip
    by_name = measure == "w" and robot.name in _catalog_names()
    reach = float(np.sum([np.linalg.norm(j.origin[:3, 3]) for j in robot.joints]) +
                  np.linalg.norm(np.asarray(robot.tool)[:3, 3]))  # fmt: skip
    xs = np.linspace(-reach, reach, resolution)
    ys = xs.copy()
    per = max(1, samples // chunks)
    params = {"kind": "spatial", "robot": robot.name, "task": robot.task.name,
              "resolution": resolution, "samples": per, "chunks": chunks, "seed": seed}  # fmt: skip
    if by_name:
        fn: Callable[..., np.ndarray] = spatial_chunk
        sargs: list[tuple[object, ...]] = [
            (robot.name, robot.task.name, seed, c, per, xs, ys) for c in range(chunks)
        ]
    else:
        fn = spatial_robot_chunk
        sargs = [(robot, measure, seed, c, per, xs, ys) for c in range(chunks)]
        params.update(measure=measure, digest=_robot_digest(robot))
        if measure == "w_dynamic":
            params.update(layers=4)  # chunks of the older 3-layer format are not reused
    key = sweep_key(params)
    sweep = run_sweep(fn, sargs, key=key, out=out, scheduler=scheduler, progress=progress)
    parts = sweep.values
    count = np.sum([p[0] for p in parts], axis=0)
    total = np.sum([p[1] for p in parts], axis=0)
    mx = np.max([p[2] for p in parts], axis=0)
    undefined = np.sum([p[3] for p in parts], axis=0) if parts[0].shape[0] == 4 else None
    defined = count if undefined is None else count - undefined
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(defined > 0, total / defined, np.nan)
    values = np.where(defined > 0, mx, np.nan)
    return WorkspaceMap(robot.name, "spatial-sampled", xs, ys, values, mean, count, measure,
                        sweep.recomputed, undefined)  # fmt: skip


def _robot_digest(robot: Robot) -> str:
    """A hash of the numbers that make the robot (chain, limits, inertia) for the sweep key."""
    import hashlib

    h = hashlib.sha256()
    c = robot.chain
    arrays = [c.parents, c.axes, c.types, c.rows, robot.lower, robot.upper]
    if robot.inertia is not None:
        arrays += [robot.inertia.mass, robot.inertia.com, robot.inertia.inertia]
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def _catalog_names() -> tuple[str, ...]:
    from ..models import model_names

    return model_names()
