"""Tasks and limits: compose what a robot must do and solve it in one QP per step.

A task (:class:`Task`) is an error e(q) and its Jacobian with a gain and a weight; a
limit (:class:`Limit`) is linear inequalities G q_dot <= h; :func:`solve_ik` puts
them in one weighted QP, and :func:`solve_hierarchy` in strict priorities, over one
:class:`KinematicState` (each frame's pose and Jacobian computed once per step by the
compiled tree kernels). :func:`reach_frames` and :func:`follow_frames` step several
frames to goals or along lines. Works on serial chains and trees. See
``docs/guide/tasks-and-limits.md``.
"""

from __future__ import annotations

from .base import BoxLimit, Limit, Task
from .collision import CollisionRow, ObstacleLimit, SelfCollisionLimit
from .criterion import CriterionTask
from .frame import FrameTask
from .gradient import GradientTask
from .joint import DampingTask, JointTask, PostureTask
from .limits import (
    PANDA_ACCELERATION_LIMITS,
    AccelerationLimit,
    JointPositionLimit,
    VelocityLimit,
    acceleration_limits,
)
from .manipulability import DynamicManipulabilityTask, ManipulabilityTask
from .priority import solve_hierarchy
from .reach import FramesFollow, FramesReach, follow_frames, frame_limits, reach_frames
from .solve import StepQP, build_qp, solve_ik
from .solver import IKSolver
from .state import KinematicState
from .track import FrameTrackTask

__all__ = [
    "PANDA_ACCELERATION_LIMITS",
    "AccelerationLimit",
    "BoxLimit",
    "CollisionRow",
    "CriterionTask",
    "DampingTask",
    "DynamicManipulabilityTask",
    "FrameTask",
    "FrameTrackTask",
    "FramesFollow",
    "FramesReach",
    "GradientTask",
    "IKSolver",
    "JointPositionLimit",
    "JointTask",
    "KinematicState",
    "Limit",
    "ManipulabilityTask",
    "ObstacleLimit",
    "PostureTask",
    "SelfCollisionLimit",
    "StepQP",
    "Task",
    "VelocityLimit",
    "acceleration_limits",
    "build_qp",
    "follow_frames",
    "frame_limits",
    "reach_frames",
    "solve_hierarchy",
    "solve_ik",
]
