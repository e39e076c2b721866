"""redundancy: analysis and control of redundant robot manipulators.

Implements T. Yoshikawa, "Analysis and Control of Robot Manipulators with
Redundancy" (Robotics Research: The First International Symposium, 1984): the
measure of manipulability and its ellipsoid, and control that uses a
manipulator's redundancy, on compiled kinematics kernels.

>>> import numpy as np
>>> import redundancy as rd
>>> arm = rd.get_model("yoshikawa-fig2")
>>> round(rd.manipulability(arm, np.radians([-4.7, 138.8, 75.9])), 3)
0.11
"""

from . import control, simulation
from .analysis import (
    ManipulabilityAnalysis,
    SelfMotion,
    analyze,
    ellipsoid_axes,
    manipulability,
    manipulability_and_gradient,
    manipulability_gradient,
    self_motion,
    singular_values,
    unit_ball_volume,
)
from .control import (
    Damping,
    GradientProjection,
    JointLimits,
    Manipulability,
    PriorityStack,
    PseudoInverse,
    QPLaw,
    QPParameters,
    RateLimit,
    ReachSettings,
    Reference,
    ReferencePosture,
    TaskLevel,
    TaskPriority,
    make_controller,
    reach,
)
from .errors import (
    InputError,
    ModelError,
    NumericalError,
    RedundancyError,
    ShapeError,
    SimulationError,
    WorkspaceError,
)
from .kinematics import (
    forward_kinematics,
    frame_hessian,
    frame_jacobian,
    frame_jacobians,
    frame_pose,
    frame_poses,
    hessian,
    jacobian,
    manipulation_vector,
    stack_manipulability,
    stack_manipulability_and_gradient,
    stacked_jacobian,
    tool_pose,
)
from .models import get_model, model_names
from .robot import Frame, Joint, JointType, Robot
from .simulation import Result, get_scenario, simulate
from .task import Task

__version__ = "0.1.0"

__all__ = [
    "Damping",
    "Frame",
    "GradientProjection",
    "InputError",
    "Joint",
    "JointLimits",
    "JointType",
    "Manipulability",
    "ManipulabilityAnalysis",
    "ModelError",
    "NumericalError",
    "PriorityStack",
    "PseudoInverse",
    "QPLaw",
    "QPParameters",
    "RateLimit",
    "ReachSettings",
    "RedundancyError",
    "Reference",
    "ReferencePosture",
    "Result",
    "Robot",
    "SelfMotion",
    "ShapeError",
    "SimulationError",
    "Task",
    "TaskLevel",
    "TaskPriority",
    "WorkspaceError",
    "analyze",
    "control",
    "ellipsoid_axes",
    "forward_kinematics",
    "frame_hessian",
    "frame_jacobian",
    "frame_jacobians",
    "frame_pose",
    "frame_poses",
    "get_model",
    "get_scenario",
    "hessian",
    "jacobian",
    "make_controller",
    "manipulability",
    "manipulability_and_gradient",
    "manipulability_gradient",
    "manipulation_vector",
    "model_names",
    "reach",
    "self_motion",
    "simulate",
    "simulation",
    "singular_values",
    "stack_manipulability",
    "stack_manipulability_and_gradient",
    "stacked_jacobian",
    "tool_pose",
    "unit_ball_volume",
]
