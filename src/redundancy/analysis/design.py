"""Comparing arm designs: link-length variants of a planar 3R arm ranked by manipulability."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..parsing import parse_number
from .workspace import PlanarArm3R, planar_best_w_rows

__all__ = ["DesignComparison", "compare_designs", "design_chunk", "parse_grid"]


# the most variants a grid may name (each is a map of resolution^2 points)
MAX_VARIANTS = 1_000_000
# variants computed by one chunk of the sweep (one task on a Dask cluster)
VARIANTS_PER_CHUNK = 16


def parse_grid(text: str) -> list[PlanarArm3R]:
    """Variants from ``"l0=0.7;l1=0.4:0.8:3;l2=0.6:1.0:3;l3=0.2"`` (value, or start:stop:count).

    Raises:
        InputError: an entry that is not ``name=value`` or ``name=start:stop:count``,
            an unknown or repeated name, a number that is not finite, a length out
            of range (see :class:`PlanarArm3R`), or more than :data:`MAX_VARIANTS`
            variants (counted before anything is allocated).
    """
    specs: dict[str, tuple[float, float, int]] = {}
    for part in text.replace(",", ";").split(";"):
        if not part.strip():
            continue
        if "=" not in part:
            raise InputError(f"design grid entries look like l1=0.4:0.8:3, got {part!r}")
        name, spec = (s.strip() for s in part.split("=", 1))
        if name not in ("l0", "l1", "l2", "l3"):
            raise InputError(f"unknown design parameter {name!r}; valid: l0, l1, l2, l3")
        if name in specs:
            raise InputError(f"design parameter {name} is given twice")
        nums = [parse_number(v, f"{name}={spec}") for v in spec.split(":")]
        if len(nums) == 1:
            specs[name] = (nums[0], nums[0], 1)
        elif len(nums) == 3 and nums[2] >= 1 and nums[2].is_integer():
            specs[name] = (nums[0], nums[1], int(nums[2]))
        else:
            raise InputError(f"{name}: give a value or start:stop:count, got {spec!r}")
    missing = [k for k in ("l0", "l1", "l2", "l3") if k not in specs]
    if missing:
        raise InputError(f"design grid lacks {', '.join(missing)}")
    count = math.prod(specs[k][2] for k in ("l0", "l1", "l2", "l3"))
    if count > MAX_VARIANTS:
        raise InputError(
            f"the design grid names {count:g} variants, more than {MAX_VARIANTS}; "
            "use fewer steps per length"
        )
    values = [np.linspace(*specs[k]) for k in ("l0", "l1", "l2", "l3")]
    return [PlanarArm3R(*combo) for combo in itertools.product(*values)]


def design_chunk(lengths: np.ndarray, xs: np.ndarray, ys: np.ndarray, phis: int) -> np.ndarray:
    """(k, 2): average best w and reached cells of each variant ``lengths`` (k, 4) [m].

    A top-level function of plain arrays, so that Dask can run it; only the two
    numbers of each map are kept, so a long sweep holds no maps.
    """
    out = np.empty((lengths.shape[0], 2))
    for i, (l0, l1, l2, l3) in enumerate(lengths):
        m = planar_best_w_rows(PlanarArm3R(l0, l1, l2, l3), xs, ys, phis)
        reached = np.isfinite(m)
        out[i, 0] = float(m[reached].mean()) if reached.any() else np.nan
        out[i, 1] = float(reached.sum())
    return out


@dataclass(frozen=True, eq=False)
class DesignComparison:
    """Variants, their workspace-averaged best w on a common grid, and their coverage.

    w of a position task has units of m^2 for a planar arm, so longer arms score
    higher; the table also gives w / L^2 (L = l1 + l2 + l3), which compares shapes.
    ``recomputed_chunks`` lists the chunks of a resumed sweep found damaged on disk
    and computed again.
    """

    variants: tuple[PlanarArm3R, ...]
    average_w: np.ndarray
    coverage: np.ndarray
    xs: np.ndarray
    ys: np.ndarray
    recomputed_chunks: tuple[int, ...] = ()

    @property
    def ranking(self) -> np.ndarray:
        """Indices of the variants, best average w first."""
        return np.argsort(-np.nan_to_num(self.average_w, nan=-np.inf), kind="stable")

    def table(self) -> str:
        rows = ["| rank | l0 | l1 | l2 | l3 | average best w | w / L^2 | reachable area [m^2] |",
                "|---|---|---|---|---|---|---|---|"]  # fmt: skip
        cell = (self.xs[1] - self.xs[0]) * (self.ys[1] - self.ys[0])
        for r, i in enumerate(self.ranking, start=1):
            a = self.variants[i]
            rows.append(f"| {r} | {a.l0:g} | {a.l1:g} | {a.l2:g} | {a.l3:g} | "
                        f"{self.average_w[i]:.4f} | {self.average_w[i] / a.reach**2:.4f} | "
                        f"{self.coverage[i] * cell:.3f} |")  # fmt: skip
        return "\n".join(rows)


def compare_designs(
    variants: Sequence[PlanarArm3R],
    *,
    resolution: int = 50,
    phis: int = 360,
    out: str | None = None,
    scheduler: str | None = None,
    progress: Callable[[float], None] | None = None,
) -> DesignComparison:
    """Each variant's best-w map on one grid covering the largest reach, averaged."""
    from .sweep import run_sweep, sweep_key

    if not variants:
        raise InputError("no design variants given")
    from ..memory import require_memory
    from .workspace import PLANAR_BLOCK_ELEMENTS, planar_grid

    planar_grid(variants[0], resolution)  # checks the resolution
    require_memory(
        len(variants) * 400.0 + 8.0 * PLANAR_BLOCK_ELEMENTS * 12 + 24.0 * resolution**2,
        f"{len(variants)} design variants",
        "use fewer variants or a smaller --resolution",
    )
    R = 1.02 * max(a.reach for a in variants)
    l0 = max(a.l0 for a in variants)
    xs = np.linspace(-R, R, resolution)
    ys = np.linspace(l0 - R, l0 + R, resolution)
    lengths = np.array([[a.l0, a.l1, a.l2, a.l3] for a in variants])
    parts = [
        lengths[i : i + VARIANTS_PER_CHUNK] for i in range(0, len(lengths), VARIANTS_PER_CHUNK)
    ]
    args = [(part, xs, ys, phis) for part in parts]
    key = sweep_key({"kind": "design-summary", "variants": lengths.tolist(),
                     "resolution": resolution, "phis": phis})  # fmt: skip
    sweep = run_sweep(design_chunk, args, key=key, out=out, scheduler=scheduler,
                      progress=progress)  # fmt: skip
    rows = np.vstack(sweep.values)
    return DesignComparison(tuple(variants), rows[:, 0].copy(), rows[:, 1].copy(), xs, ys,
                            sweep.recomputed)  # fmt: skip
