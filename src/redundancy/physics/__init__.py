"""Physics in the loop: a project robot in MuJoCo, driven at torque level by any law.

MuJoCo is an optional dependency (``pip install 'redundancy[physics]'``); nothing here
imports it until a model is built.
"""

from __future__ import annotations

from .model import DEFAULT_TIMESTEP, PhysicsModel, mujoco_model, mujoco_xml, require_mujoco
from .plant import DEFAULT_KD, DEFAULT_KP, MujocoPlant, PhysicsRecord
from .run import PhysicsRun, simulate_physics

__all__ = [
    "DEFAULT_KD",
    "DEFAULT_KP",
    "DEFAULT_TIMESTEP",
    "MujocoPlant",
    "PhysicsModel",
    "PhysicsRecord",
    "PhysicsRun",
    "mujoco_model",
    "mujoco_xml",
    "require_mujoco",
    "simulate_physics",
]
