"""Animations of a run (GIF, or MP4 when ffmpeg is present) for people who cannot open a page."""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.artist import Artist
from matplotlib.figure import Figure

from ..errors import InputError
from ..geometry.shapes import Obstacle
from ..kinematics import forward_kinematics
from ..robot import Robot
from ..simulation.result import Result
from .runs import draw_obstacles

__all__ = ["animate"]


def animate(
    robot: Robot,
    result: Result,
    path: str | Path,
    *,
    fps: int = 15,
    obstacles: Sequence[Obstacle] = (),
) -> Path:
    """Write the run as ``.gif`` (Pillow) or ``.mp4`` (ffmpeg): planar arms like the
    paper's figures, spatial ones from a fixed camera."""
    p = Path(path)
    if p.suffix not in (".gif", ".mp4"):
        raise InputError(f"animation files end in .gif or .mp4, got {p.name!r}")
    if p.suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise InputError("an .mp4 animation needs ffmpeg on the PATH; write a .gif instead")
    if len(result) == 0:
        raise InputError("the run is empty")
    times = np.arange(result.t[0], result.t[-1] + 1e-9, 1.0 / fps)
    idx = np.unique(np.clip(np.searchsorted(result.t, times - 1e-9), 0, len(result) - 1))
    F = forward_kinematics(robot, result.q[idx])
    pts = F[:, :, :3, 3]
    fig = Figure(figsize=(5.0, 5.0), dpi=90)
    if robot.planar:
        ax = fig.add_subplot()
        lo, hi = pts[..., :2].min(axis=(0, 1)), pts[..., :2].max(axis=(0, 1))
        pad = 0.1 * float(np.max(hi - lo)) + 0.05
        ax.set_xlim(min(lo[0], -0.1) - pad, hi[0] + pad)
        ax.set_ylim(min(lo[1], 0.0) - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        base = pts[0, 0, :2]
        ax.plot([base[0], base[0]], [0.0, base[1]], color="0.45", lw=3)
        ax.plot(result.r_ref[:, 0], result.r_ref[:, 1], "--", color="tab:red", lw=1)
        (line,) = ax.plot([], [], "-o", color="tab:blue", lw=2.5, ms=4)
    else:
        ax = fig.add_subplot(projection="3d")
        flat = pts.reshape(-1, 3)
        c, half = 0.5 * (flat.min(0) + flat.max(0)), 0.5 * float(np.ptp(flat, axis=0).max()) + 0.05
        ax.set_xlim(c[0] - half, c[0] + half)
        ax.set_ylim(c[1] - half, c[1] + half)
        ax.set_zlim(c[2] - half, c[2] + half)
        ax.view_init(elev=25, azim=-60)
        (line,) = ax.plot([], [], [], "-o", color="tab:blue", lw=2.5, ms=3)
    if obstacles:
        draw_obstacles(ax, obstacles, planar=robot.planar)
    title = ax.set_title("")

    def frame(k: int) -> tuple[Artist, ...]:
        P = pts[k]
        line.set_data(P[:, 0], P[:, 1])
        if not robot.planar:
            line.set_3d_properties(P[:, 2])  # type: ignore[attr-defined]
        title.set_text(f"{result.meta.get('controller', '')}  t = {result.t[idx[k]]:.2f} s, "
                       f"w = {result.w[idx[k]]:.3f}")  # fmt: skip
        return (line, title)

    anim = FuncAnimation(fig, frame, frames=len(idx), blit=False)
    writer = PillowWriter(fps=fps) if p.suffix == ".gif" else FFMpegWriter(fps=fps)
    anim.save(str(p), writer=writer)
    return p
