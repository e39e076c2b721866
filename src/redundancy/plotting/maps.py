"""Heat maps of manipulability over the workspace, and the design ranking."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.design import DesignComparison
from ..analysis.workspace import WorkspaceMap

__all__ = ["plot_designs", "plot_workspace"]


def plot_workspace(m: WorkspaceMap, *, path: str | Path | None = None) -> Figure:
    """The map as an image: best w (planar) or max and mean w (or w_d) of samples (spatial)."""
    label = "w_d" if m.measure == "w_dynamic" else "w"
    panels = [(f"best {label} over the self-motion" if m.kind == "planar-best-w"
               else f"max {label} of samples", m.values)]  # fmt: skip
    if m.kind == "spatial-sampled":
        panels.append((f"mean {label} of samples", m.mean))
    fig = Figure(figsize=(5.4 * len(panels), 4.8), layout="constrained")
    ext = (m.xs[0], m.xs[-1], m.ys[0], m.ys[-1])
    for k, (title, data) in enumerate(panels, start=1):
        ax = fig.add_subplot(1, len(panels), k)
        im = ax.imshow(np.ma.masked_invalid(data), origin="lower", extent=ext, cmap="viridis")
        fig.colorbar(im, ax=ax, label=label)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{m.robot}: {title}", fontsize=10)
        ax.set_aspect("equal")
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def plot_designs(d: DesignComparison, *, path: str | Path | None = None, top: int = 20) -> Figure:
    """Average best w of the variants, best first."""
    order = d.ranking[:top]
    labels = [f"{d.variants[i].l1:g}/{d.variants[i].l2:g}/{d.variants[i].l3:g}" for i in order]
    fig = Figure(figsize=(max(5.0, 0.45 * len(order) + 2), 4.2), layout="constrained")
    ax = fig.add_subplot()
    ax.bar(range(len(order)), d.average_w[order], color="tab:blue")
    ax.set_xticks(range(len(order)), labels, rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("workspace-averaged best w")
    ax.set_xlabel("l1 / l2 / l3 [m]")
    ax.set_title("Design comparison (planar 3R)", fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
