"""Manipulability analysis: the measure, the ellipsoid, the gradient, self-motion."""

from .manipulability import (
    ManipulabilityAnalysis,
    analyze,
    ellipsoid_axes,
    manipulability,
    manipulability_and_gradient,
    manipulability_gradient,
    singular_values,
    unit_ball_volume,
)
from .self_motion import SelfMotion, SelfMotionBranch, self_motion

__all__ = [
    "ManipulabilityAnalysis",
    "SelfMotion",
    "SelfMotionBranch",
    "analyze",
    "ellipsoid_axes",
    "manipulability",
    "manipulability_and_gradient",
    "manipulability_gradient",
    "self_motion",
    "singular_values",
    "unit_ball_volume",
]
