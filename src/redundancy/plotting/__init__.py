"""Matplotlib figures. Figures are built with :class:`matplotlib.figure.Figure`
(no pyplot state), so they work headless and in threads."""

from .planar import draw_ellipse, draw_planar_arm, plot_postures

__all__ = ["draw_ellipse", "draw_planar_arm", "plot_postures"]
