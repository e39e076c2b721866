"""Matplotlib figures. Figures are built with :class:`matplotlib.figure.Figure`
(no pyplot state), so they work headless and in threads."""

from .planar import draw_ellipse, draw_planar_arm, plot_postures
from .runs import plot_stroboscopic, plot_time_series, stroboscopic_axes

__all__ = [
    "draw_ellipse",
    "draw_planar_arm",
    "plot_postures",
    "plot_stroboscopic",
    "plot_time_series",
    "stroboscopic_axes",
]
