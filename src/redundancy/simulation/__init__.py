"""Trajectories, the kinematic simulator, results and named scenarios."""

from .result import Result
from .scenarios import SCENARIOS, Scenario, get_scenario, scenario_names
from .simulator import METHODS, simulate
from .trajectory import (
    Circle,
    FunctionTrajectory,
    Hold,
    Line,
    Trajectory,
    Waypoints,
    read_waypoints,
    task_line,
    task_waypoints,
)

__all__ = [
    "METHODS",
    "SCENARIOS",
    "Circle",
    "FunctionTrajectory",
    "Hold",
    "Line",
    "Result",
    "Scenario",
    "Trajectory",
    "Waypoints",
    "get_scenario",
    "read_waypoints",
    "scenario_names",
    "simulate",
    "task_line",
    "task_waypoints",
]
