"""One entry point: a law run on a robot in MuJoCo, recorded as the simulator records it."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..control.base import Controller
from ..geometry.shapes import Obstacle
from ..simulation.result import Result
from ..simulation.simulator import simulate
from ..simulation.trajectory import Trajectory
from .model import DEFAULT_TIMESTEP, mujoco_model
from .plant import DEFAULT_KD, DEFAULT_KP, MujocoPlant, PhysicsRecord

__all__ = ["PhysicsRun", "simulate_physics"]


@dataclass(frozen=True, eq=False)
class PhysicsRun:
    """A run in physics.

    Attributes:
        result: the run as :func:`~redundancy.simulation.simulate` records it; its q,
            r and tracking error are the true (simulated) ones, its q_dot the law's.
        record: the plant's series per control tick (reference posture, true q_dot,
            torque, distances).
        physics: the figures of :meth:`MujocoPlant.summary` (min_distance per obstacle,
            first_contact, peak_torque_ratio, torque_clipped, velocity_overshoot).
    """

    result: Result
    record: PhysicsRecord
    physics: dict[str, Any]

    def series(self) -> dict[str, np.ndarray]:
        """The plant's series as arrays: t, q_ref, q, qdot, tau (K, n), distance (K, n_obst)."""
        r = self.record
        return {
            "t": np.array(r.t),
            "q_ref": np.array(r.q_ref),
            "q": np.array(r.q),
            "qdot": np.array(r.qdot),
            "tau": np.array(r.tau),
            "distance": np.array(r.distance).reshape(len(r.t), -1),
        }


def simulate_physics(
    controller: Controller,
    trajectory: Trajectory,
    q0: npt.ArrayLike,
    *,
    duration: float | None = None,
    dt: float = 0.01,
    obstacles: Sequence[Obstacle] = (),
    timestep: float = DEFAULT_TIMESTEP,
    kp: float | npt.ArrayLike = DEFAULT_KP,
    kd: float | npt.ArrayLike = DEFAULT_KD,
    contacts: bool = True,
    max_tracking_error: float = math.inf,
    progress: Callable[[float], None] | None = None,
    meta: dict[str, Any] | None = None,
    acceleration_limits: npt.ArrayLike | None = None,
    reference: str = "ramp",
    coriolis: bool = True,
) -> PhysicsRun:
    """Run ``controller`` on its robot in MuJoCo along ``trajectory`` from rest at q0.

    Every control tick dt [s] the law sees the true q; its q_dot is integrated into
    the reference posture that the computed-torque loop (gains kp [1/s^2], kd [1/s])
    tracks at every MuJoCo step ``timestep`` [s], with the reference within a tick and
    the Coriolis term as ``reference`` and ``coriolis`` choose (:class:`MujocoPlant`;
    by default the law's q_dot ramps across the tick, its change fed forward, and the
    torque is the full inverse dynamics). ``contacts`` turns the arm-obstacle
    contacts on or off (distances are measured either way). A run does not stop on its
    tracking error unless ``max_tracking_error`` [m] is given: an arm held back by an
    obstacle is what a physics run is there to show. ``acceleration_limits`` bound the
    law's change of q_dot per tick (from rest at t = 0). The other arguments are those of
    :func:`~redundancy.simulation.simulate`.

    Raises:
        InputError: MuJoCo is not installed (the message names the extra), bad options.
        ModelError: the robot has no inertia.
        SimulationError: the run stopped early (its ``result`` holds the run so far).
    """
    physics = mujoco_model(controller.robot, obstacles, timestep=timestep, contacts=contacts)
    plant = MujocoPlant(physics, kp=kp, kd=kd, reference=reference, coriolis=coriolis)
    info = {"physics": "mujoco", "timestep": timestep, "contacts": contacts, **(meta or {})}
    result = simulate(
        controller, trajectory, q0, duration=duration, dt=dt, method="euler",
        max_tracking_error=max_tracking_error, obstacles=obstacles, progress=progress,
        meta=info, plant=plant, acceleration_limits=acceleration_limits,
    )  # fmt: skip
    return PhysicsRun(result, plant.record, plant.summary())
