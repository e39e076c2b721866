"""Planar arms and their manipulability ellipses (like the paper's Figure 2)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..analysis import analyze
from ..errors import InputError
from ..kinematics import forward_kinematics
from ..robot import Robot

__all__ = ["draw_ellipse", "draw_planar_arm", "plot_postures"]


def _require_planar(robot: Robot) -> None:
    if not robot.planar:
        raise InputError(f"{robot.name!r} is not a planar arm; planar plots need one")


def draw_planar_arm(
    ax: Axes,
    robot: Robot,
    q: npt.ArrayLike,
    *,
    color: Any = "k",
    label: str | None = None,
    linestyle: str = "-",
    alpha: float = 1.0,
    pedestal: bool = True,
) -> np.ndarray:
    """Draw the arm's links and joints in the x-y plane; returns the (n + 2, 2) points drawn."""
    _require_planar(robot)
    frames = forward_kinematics(robot, q)
    pts = frames[:, :2, 3]
    if pedestal:
        base = pts[0]
        ax.plot([base[0], base[0]], [0.0, base[1]], color="0.45", lw=3, solid_capstyle="butt")
        ax.plot([base[0] - 0.08, base[0] + 0.08], [0.0, 0.0], color="0.45", lw=3)
    ax.plot(pts[:, 0], pts[:, 1], color=color, lw=2, ls=linestyle, alpha=alpha, label=label)
    ax.plot(pts[:-1, 0], pts[:-1, 1], "o", color=color, ms=4, alpha=alpha, mfc="white")
    return np.asarray(pts)


def draw_ellipse(
    ax: Axes,
    center: npt.ArrayLike,
    axes: np.ndarray,
    *,
    scale: float = 1.0,
    color: Any = "k",
    linestyle: str = "-",
    samples: int = 181,
) -> None:
    """Draw the ellipse with semi-axes the rows of ``axes`` (2, 2) around ``center``."""
    t = np.linspace(0.0, 2 * np.pi, samples)
    circle = np.stack([np.cos(t), np.sin(t)])
    pts = np.asarray(center, dtype=float)[:, None] + scale * (np.asarray(axes).T @ circle)
    ax.plot(pts[0], pts[1], color=color, ls=linestyle, lw=1.2)


def plot_postures(
    robot: Robot,
    postures: Sequence[tuple[str, npt.ArrayLike]],
    *,
    title: str = "",
    ellipse_scale: float = 1.0,
    path: str | Path | None = None,
) -> Figure:
    """Arm postures with their manipulability ellipses at the end point.

    Each ellipse is the set of end-point velocities J q_dot with |q_dot| <= 1
    [rad/s], drawn at ``ellipse_scale`` metres per m/s.
    """
    _require_planar(robot)
    fig = Figure(figsize=(6.4, 6.0), layout="constrained")
    ax = fig.add_subplot()
    styles = ["-", "--", ":", "-."]
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    for k, (label, q) in enumerate(postures):
        a = analyze(robot, q)
        color, ls = colors[k % len(colors)], styles[k % len(styles)]
        draw_planar_arm(
            ax,
            robot,
            q,
            color=color,
            linestyle=ls,
            label=f"{label}: w = {a.w:.3f}",
            pedestal=k == 0,
        )
        if a.center is not None:
            draw_ellipse(ax, a.center, a.axes, scale=ellipse_scale, color=color, linestyle=ls)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize=9)
    note = f"ellipses: J q̇ for |q̇| ≤ 1 rad/s, drawn at {ellipse_scale:g} m per m/s"
    ax.set_title(f"{title}\n{note}" if title else note, fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig
