"""Figures of simulated runs: the arm drawn at intervals (Figure 3) and w against time (Figure 4)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..geometry.shapes import Capsule, Mesh, Obstacle, Sphere
from ..kinematics import forward_kinematics
from ..robot import Robot
from ..simulation.result import Result
from .planar import draw_planar_arm

__all__ = ["draw_obstacles", "plot_stroboscopic", "plot_time_series", "stroboscopic_axes"]


def draw_obstacles(ax: Axes, obstacles: Sequence[Obstacle], *, planar: bool) -> None:
    """Spheres, capsules and boxes in red: circles in 2-D, wireframes in 3-D."""
    u = np.linspace(0, 2 * np.pi, 40)
    for ob in obstacles:
        sh = ob.shape
        if isinstance(sh, Sphere | Capsule):
            cap = sh if isinstance(sh, Capsule) else Capsule(sh.center, sh.center, sh.radius)
            a, b, r = np.asarray(cap.a), np.asarray(cap.b), cap.radius
            if planar:
                for c in (a, b):
                    ax.fill(c[0] + r * np.cos(u), c[1] + r * np.sin(u), color="tab:red", alpha=0.35)
            else:
                v = np.linspace(0, np.pi, 20)
                for c in (a, b):
                    x = c[0] + r * np.outer(np.cos(u), np.sin(v))
                    y = c[1] + r * np.outer(np.sin(u), np.sin(v))
                    z = c[2] + r * np.outer(np.ones_like(u), np.cos(v))
                    ax.plot_wireframe(x, y, z, color="tab:red", lw=0.4, alpha=0.6)  # type: ignore[attr-defined]
                if np.linalg.norm(b - a) > 0:
                    ax.plot(*np.stack([a, b]).T, color="tab:red", lw=2)
        elif isinstance(sh, Mesh):
            v = np.asarray(sh.vertices)
            if planar:
                ax.scatter(v[:, 0], v[:, 1], s=2, color="tab:red", alpha=0.5)
            else:
                ax.scatter(v[:, 0], v[:, 1], v[:, 2], s=2, color="tab:red", alpha=0.5)  # type: ignore[misc]
        else:
            R, h, c = np.asarray(sh.rotation), np.asarray(sh.half_extents), np.asarray(sh.center)
            corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * h
            world = corners @ R.T + c
            for i in range(8):
                for j in range(i + 1, 8):
                    if np.sum(np.abs(corners[i] - corners[j]) > 1e-12) == 1:
                        seg = world[[i, j]]
                        if planar:
                            ax.plot(seg[:, 0], seg[:, 1], color="tab:red", lw=1)
                        else:
                            ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="tab:red", lw=1)


def stroboscopic_axes(
    ax: Axes,
    robot: Robot,
    result: Result,
    *,
    every: float = 0.5,
    title: str = "",
    obstacles: Sequence[Obstacle] = (),
) -> None:
    """Draw the arm every ``every`` seconds of ``result`` on ``ax`` (2-D or 3-D axes)."""
    t = result.t
    times = np.arange(t[0], t[-1] + 1e-9, every)
    idx = np.unique(np.clip(np.searchsorted(t, times - 1e-9), 0, len(t) - 1))
    colors = [
        (0.1, 0.2 + 0.6 * k / max(len(idx) - 1, 1), 0.9 - 0.6 * k / max(len(idx) - 1, 1))
        for k in range(len(idx))
    ]
    if robot.planar:
        for k, i in enumerate(idx):
            draw_planar_arm(ax, robot, result.q[i], color=colors[k], alpha=0.8, pedestal=k == 0)
        ax.plot(
            result.r_ref[:, 0], result.r_ref[:, 1], color="tab:red", lw=1, ls="--", label="r*(t)"
        )
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3)
    else:
        F = forward_kinematics(robot, result.q[idx])
        for k in range(len(idx)):
            pts = F[k, :, :3, 3]
            ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color=colors[k], ms=2, lw=1.5)
        tool = forward_kinematics(robot, result.q)[:, -1, :3, 3]
        ax.plot(tool[:, 0], tool[:, 1], tool[:, 2], color="tab:red", lw=1, ls="--")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")  # type: ignore[attr-defined]
    if obstacles:
        draw_obstacles(ax, obstacles, planar=robot.planar)
        title = _mark_closest_approach(ax, robot, result, title)
    if not robot.planar:
        _equal_3d(ax, forward_kinematics(robot, result.q[idx])[:, :, :3, 3].reshape(-1, 3))
        # leave room for the axis labels, which constrained layout does not see in 3-D
        ax.set_box_aspect(None, zoom=0.85)  # type: ignore[call-arg]  # Axes3D takes zoom
    if title:
        ax.set_title(title, fontsize=10)


def _mark_closest_approach(ax: Axes, robot: Robot, result: Result, title: str) -> str:
    """Draw the arm where it came closest to an obstacle (red when it hit); the title says so."""
    if result.min_clearance is None or not np.isfinite(result.min_clearance):
        return title
    hit = result.collision
    k = (
        int(np.argmin(result.clearance))
        if hit is None
        else int(np.searchsorted(result.t, hit["t"]))
    )
    color = "tab:red" if hit is not None else "0.25"
    if robot.planar:
        draw_planar_arm(ax, robot, result.q[k], color=color, alpha=1.0, pedestal=False)
    else:
        pts = forward_kinematics(robot, result.q[k])[:, :3, 3]
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color=color, ms=3, lw=2.5)
    if hit is not None:
        note = f"hits {hit['obstacle']} at t = {hit['t']:.2f} s ({hit['link']})"
    else:
        note = f"closest {result.min_clearance * 100:.1f} cm at t = {result.t[k]:.2f} s"
    return f"{title}\n{note}" if title else note


def _equal_3d(ax: Axes, pts: np.ndarray) -> None:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) + 0.05
    ax.set_xlim(c[0] - half, c[0] + half)
    ax.set_ylim(c[1] - half, c[1] + half)
    ax.set_zlim(c[2] - half, c[2] + half)  # type: ignore[attr-defined]


def plot_stroboscopic(
    robot: Robot,
    runs: Sequence[tuple[str, Result]],
    *,
    every: float = 0.5,
    path: str | Path | None = None,
    suptitle: str = "",
    obstacles: Sequence[Obstacle] = (),
) -> Figure:
    """One panel per run, the arm drawn every ``every`` s (like the paper's Figure 3)."""
    fig = Figure(figsize=(5.2 * len(runs), 5.6), layout="constrained")
    for k, (label, result) in enumerate(runs, start=1):
        proj = None if robot.planar else "3d"
        ax = fig.add_subplot(1, len(runs), k, projection=proj)
        stroboscopic_axes(ax, robot, result, every=every, title=label, obstacles=obstacles)
    if suptitle:
        fig.suptitle(suptitle, fontsize=11)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def plot_time_series(
    runs: Sequence[tuple[str, Result]],
    *,
    series: str = "w",
    ylabel: str = "manipulability w",
    path: str | Path | None = None,
    title: str = "",
    reference: tuple[np.ndarray, np.ndarray, str] | None = None,
) -> Figure:
    """A scalar series of several runs against time (like the paper's Figure 4)."""
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    styles = ["-", "--", ":", "-."]
    for k, (label, result) in enumerate(runs):
        ax.plot(result.t, getattr(result, series), ls=styles[k % 4], lw=1.8, label=label)
    if reference is not None:
        ax.plot(reference[0], reference[1], color="0.5", lw=1, ls=":", label=reference[2])
    if series == "clearance":
        lo, hi = ax.get_ylim()
        ax.axhspan(min(lo, 0.0), 0.0, color="tab:red", alpha=0.08, lw=0)
        ax.axhline(0.0, color="tab:red", lw=0.8, label="contact (below: collision)")
        ax.set_ylim(lo, hi)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=9)
    if title:
        ax.set_title(title, fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
