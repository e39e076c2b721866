"""The interactive web viewer (viser): the ellipsoid, the self-motion, a draggable target."""

from .app import RobotViewer, free_port

__all__ = ["RobotViewer", "free_port"]
