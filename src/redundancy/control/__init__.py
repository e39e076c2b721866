"""Redundancy-resolution control laws (sections 3 to 6), their criteria, and the registry.

Every law is a :class:`Controller` (checked ``velocity``, unchecked ``step``, and
a :class:`CompiledPlan` where it has a compiled form); :data:`LAWS` names them
all; :func:`reach` servos a tool to a goal under any of them, and :func:`run_loop`
(:mod:`redundancy.control.loop`) is the one stepping loop every run is built on.
"""

from .base import ControlInfo, Controller, Damping, RateLimit, Reference
from .compositions import Composition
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
from .loop import LoopEnd, run_loop
from .plan import CompiledPlan, plan_step
from .priority import PriorityStack, TaskLevel
from .projection import null_space_projector, pseudo_inverse
from .qp import QPLaw, QPParameters
from .reach import ReachResult, ReachSettings, goal_pose, reach
from .registry import CONTROLLERS, LAWS, LawOptions, LawSpec, compose, make_controller
from .task_priority import JointSubset, LinkPoint, SecondaryTask, TaskPriority

__all__ = [
    "CONTROLLERS",
    "LAWS",
    "Clearance",
    "Combined",
    "CompiledPlan",
    "Composition",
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
    "LawOptions",
    "LawSpec",
    "LinkPoint",
    "LoopEnd",
    "Manipulability",
    "PriorityStack",
    "PseudoInverse",
    "QPLaw",
    "QPParameters",
    "RateLimit",
    "ReachResult",
    "ReachSettings",
    "Reference",
    "ReferencePosture",
    "SecondaryTask",
    "TaskLevel",
    "TaskPriority",
    "compose",
    "goal_pose",
    "make_controller",
    "null_space_projector",
    "plan_step",
    "pseudo_inverse",
    "reach",
    "run_loop",
]
