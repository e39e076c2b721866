"""Redundancy-resolution control laws (sections 3 to 6) and their criteria."""

from .base import ControlInfo, Controller, Damping, RateLimit, Reference
from .criteria import (
    Clearance,
    Combined,
    Criterion,
    CustomCriterion,
    DynamicManipulability,
    JointLimitBarrier,
    JointLimits,
    Manipulability,
    ReferencePosture,
)
from .laws import GradientProjection, PseudoInverse
from .projection import null_space_projector, pseudo_inverse
from .registry import CONTROLLERS, make_controller
from .task_priority import JointSubset, LinkPoint, SecondaryTask, TaskPriority

__all__ = [
    "CONTROLLERS",
    "Clearance",
    "Combined",
    "ControlInfo",
    "Controller",
    "Criterion",
    "CustomCriterion",
    "Damping",
    "DynamicManipulability",
    "GradientProjection",
    "JointLimitBarrier",
    "JointLimits",
    "JointSubset",
    "LinkPoint",
    "Manipulability",
    "PseudoInverse",
    "RateLimit",
    "Reference",
    "ReferencePosture",
    "SecondaryTask",
    "TaskPriority",
    "make_controller",
    "null_space_projector",
    "pseudo_inverse",
]
