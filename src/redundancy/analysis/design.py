"""Comparing arm designs: link-length variants of a planar 3R arm ranked by manipulability."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .workspace import PlanarArm3R, planar_chunk

__all__ = ["DesignComparison", "compare_designs", "parse_grid"]


def parse_grid(text: str) -> list[PlanarArm3R]:
    """Variants from ``"l0=0.7;l1=0.4:0.8:3;l2=0.6:1.0:3;l3=0.2"`` (value, or start:stop:count)."""
    values: dict[str, list[float]] = {}
    for part in text.replace(",", ";").split(";"):
        if not part.strip():
            continue
        if "=" not in part:
            raise InputError(f"design grid entries look like l1=0.4:0.8:3, got {part!r}")
        name, spec = (s.strip() for s in part.split("=", 1))
        if name not in ("l0", "l1", "l2", "l3"):
            raise InputError(f"unknown design parameter {name!r}; valid: l0, l1, l2, l3")
        try:
            nums = [float(v) for v in spec.split(":")]
        except ValueError:
            raise InputError(f"{name}: numbers expected, got {spec!r}") from None
        if len(nums) == 1:
            values[name] = nums
        elif len(nums) == 3 and nums[2] >= 1 and float(nums[2]).is_integer():
            values[name] = list(np.linspace(nums[0], nums[1], int(nums[2])))
        else:
            raise InputError(f"{name}: give a value or start:stop:count, got {spec!r}")
    missing = [k for k in ("l0", "l1", "l2", "l3") if k not in values]
    if missing:
        raise InputError(f"design grid lacks {', '.join(missing)}")
    arms = [
        PlanarArm3R(*combo)
        for combo in itertools.product(*(values[k] for k in ("l0", "l1", "l2", "l3")))
    ]
    for a in arms:
        if min(a.l1, a.l2, a.l3) <= 0 or a.l0 < 0:
            raise InputError(f"link lengths must be > 0 (and l0 >= 0), got {a}")
    return arms


@dataclass(frozen=True, eq=False)
class DesignComparison:
    """Variants, their workspace-averaged best w on a common grid, and their coverage.

    w of a position task has units of m^2 for a planar arm, so longer arms score
    higher; the table also gives w / L^2 (L = l1 + l2 + l3), which compares shapes.
    """

    variants: tuple[PlanarArm3R, ...]
    average_w: np.ndarray
    coverage: np.ndarray
    xs: np.ndarray
    ys: np.ndarray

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
    from .sweep import run_chunks, sweep_key

    if not variants:
        raise InputError("no design variants given")
    R = 1.02 * max(a.reach for a in variants)
    l0 = max(a.l0 for a in variants)
    xs = np.linspace(-R, R, resolution)
    ys = np.linspace(l0 - R, l0 + R, resolution)
    args = [(a.l0, a.l1, a.l2, a.l3, xs, ys, phis) for a in variants]
    key = sweep_key({"kind": "design", "variants": [[a.l0, a.l1, a.l2, a.l3] for a in variants],
                     "resolution": resolution, "phis": phis})  # fmt: skip
    maps = run_chunks(planar_chunk, args, key=key, out=out, scheduler=scheduler, progress=progress)
    avg = np.array([np.nanmean(m) if np.isfinite(m).any() else np.nan for m in maps])
    cov = np.array([np.isfinite(m).sum() for m in maps], dtype=float)
    return DesignComparison(tuple(variants), avg, cov, xs, ys)
