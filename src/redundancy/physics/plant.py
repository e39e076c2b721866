"""The robot in MuJoCo as the simulator's plant: a law's q_dot in, the true q out.

Every control tick (the law's dt) the simulator hands the plant the law's joint
velocity q_dot_ref. The plant integrates it into the reference posture q_ref and, at
every MuJoCo step inside the tick (1 ms by default), applies the computed torque of
the project's own model:

    tau = M(q) (Kp (q_ref(t) - q) + Kd (q_dot_ref - q_dot)) + g(q),

with q_ref(t) = q_ref + q_dot_ref (t - t_k) inside the tick, clipped to the joints'
effort limits. MuJoCo then steps the true dynamics, contacts included. The Coriolis
term is left to the PD loop (at the arm speeds of a velocity-resolved law it is small;
the gains below hold the tracking error well under a millimetre on the Panda).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError, ShapeError
from ..robot import Robot
from . import kernels as PK
from .model import PhysicsModel, require_mujoco

__all__ = ["DEFAULT_KD", "DEFAULT_KP", "MujocoPlant", "PhysicsRecord"]

#: Default proportional gain of the computed-torque loop [1/s^2] (natural frequency 40 rad/s).
DEFAULT_KP = 1600.0
#: Default derivative gain [1/s]: critically damped with DEFAULT_KP (2 sqrt(Kp)).
DEFAULT_KD = 80.0


def _gains(value: float | npt.ArrayLike, n: int, what: str) -> np.ndarray:
    try:
        g = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be numbers, got {value!r}") from None
    if g.size == 1:
        g = np.full(n, g[0])
    if g.shape != (n,) or not np.all(np.isfinite(g)) or np.any(g < 0):
        raise InputError(f"{what} needs 1 or n = {n} finite values >= 0, got {np.ravel(value)}")
    return g


@dataclass
class PhysicsRecord:
    """What the plant saw at every control tick (arrays grow as the run goes).

    Attributes:
        t: (K,) tick times [s].
        q_ref: (K, n) the integrated reference posture [rad or m].
        q: (K, n) the true joint values.
        qdot: (K, n) the true joint velocities.
        tau: (K, n) the torque applied in the tick's last MuJoCo step [N m or N].
        distance: (K, n_obstacles) true smallest distance of the arm's geoms to each
            obstacle at the tick (MuJoCo's ``mj_geomDistance``; negative inside) [m].
    """

    t: list[float] = field(default_factory=list)
    q_ref: list[np.ndarray] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    qdot: list[np.ndarray] = field(default_factory=list)
    tau: list[np.ndarray] = field(default_factory=list)
    distance: list[np.ndarray] = field(default_factory=list)


class MujocoPlant:
    """A :class:`PhysicsModel` driven by computed torque (see the module docstring).

    Args:
        physics: the compiled model (its robot is the simulated one).
        kp, kd: PD gains per joint [1/s^2], [1/s] (one value or n).
        distance_cutoff: distances are measured up to this [m]; farther reads as it.
    """

    def __init__(
        self,
        physics: PhysicsModel,
        *,
        kp: float | npt.ArrayLike = DEFAULT_KP,
        kd: float | npt.ArrayLike = DEFAULT_KD,
        distance_cutoff: float = 1.0,
    ) -> None:
        self._mj: Any = require_mujoco()
        self.physics = physics
        robot = physics.robot
        self.robot: Robot = robot
        n = robot.n
        self.kp = _gains(kp, n, "kp")
        self.kd = _gains(kd, n, "kd")
        if not (math.isfinite(distance_cutoff) and distance_cutoff > 0):
            raise InputError(f"distance cutoff must be > 0 m, got {distance_cutoff}")
        self.distance_cutoff = float(distance_cutoff)
        self.timestep = float(physics.model.opt.timestep)  # type: ignore[attr-defined]
        self.data: Any = self._mj.MjData(physics.model)
        self.effort = np.array([j.effort_limit for j in robot.joints])
        self.velocity_limits = robot.velocity_limits.copy()
        inertia = robot.inertia
        if inertia is None:  # a PhysicsModel is only built for a robot with inertia
            raise InputError(f"robot {robot.name!r} has no inertia")
        c = robot.chain
        self._floats = PK.PLANT_FLOATS.pack(
            n, 0, parents=c.parents, axes=c.axes, mass=inertia.mass, com=inertia.com,
            inertia=inertia.inertia, gravity=inertia.gravity, kp=self.kp, kd=self.kd,
            effort=self.effort,
        )  # fmt: skip
        self._ints = PK.PLANT_INTS.pack(n, 0, types=c.types)
        self._work = np.zeros(PK.PLANT_WORK.size(n, 0))
        self._tau = PK.PLANT_WORK.view(self._work, "tau", n, 0)
        self._ratio = PK.PLANT_WORK["ratio"].index(n, 0)
        self._fromto = np.empty(6)
        self.q_ref = np.zeros(n)
        self.record = PhysicsRecord()
        self.peak_torque_ratio = 0.0
        self.torque_clipped_steps = 0
        self.velocity_overshoot = 0.0
        self.first_contact: float | None = None
        self.min_distance = {name: math.inf for name in physics.obstacle_geoms}
        self._time = 0.0

    def start(self, q0: np.ndarray) -> None:
        """Put the arm at rest at q0 (n,) and the reference there."""
        d = self.data
        self._mj.mj_resetData(self.physics.model, d)
        d.qpos[:] = q0
        d.qvel[:] = 0.0
        self._mj.mj_forward(self.physics.model, d)
        self.q_ref = np.array(q0, dtype=float)
        self._time = 0.0
        self._observe(0.0, np.zeros_like(self.q_ref))

    def torque(self, q_ref: npt.ArrayLike, qdot_ref: npt.ArrayLike) -> np.ndarray:
        """Computed torque (n,) [N m or N] at the plant's present state, clipped to the
        effort limits (a buffer that the next call overwrites); :attr:`torque_ratio` is
        the largest |tau_i| / effort_i before the clip.

        Raises:
            ShapeError: q_ref or qdot_ref is not n values.
        """
        qr = np.asarray(q_ref, dtype=float)
        qd = np.asarray(qdot_ref, dtype=float)
        if not PK.computed_torque(self.data.qpos, self.data.qvel, qr, qd, self._floats,
                                  self._ints, self._work):  # fmt: skip
            raise ShapeError(f"torque: q_ref and qdot_ref need {self.robot.n} values each, "
                             f"got shapes {qr.shape} and {qd.shape}")  # fmt: skip
        return self._tau

    @property
    def torque_ratio(self) -> float:
        """max |tau_i| / effort_i of the last :meth:`torque`, before the clip (0 when no
        joint has an effort limit)."""
        return float(self._work[self._ratio])

    def advance(self, qdot_ref: np.ndarray, dt: float) -> np.ndarray:
        """One control tick of length dt [s] under q_dot_ref (n,): the true q (n,) after it."""
        mj, model, d = self._mj, self.physics.model, self.data
        steps = max(1, round(dt / self.timestep))
        h = self.timestep
        qdot_ref = np.ascontiguousarray(qdot_ref, dtype=float)
        tau = self._tau
        for s in range(steps):
            tau = self.torque(self.q_ref + qdot_ref * (s * h) if s else self.q_ref, qdot_ref)
            ratio = float(self._work[self._ratio])
            if ratio > self.peak_torque_ratio:
                self.peak_torque_ratio = ratio
            if ratio > 1.0:
                self.torque_clipped_steps += 1
            d.qfrc_applied[:] = tau
            mj.mj_step(model, d)
            self._time += h
            if self.first_contact is None and d.ncon > 0 and self._touches():
                self.first_contact = self._time
        self.q_ref = self.q_ref + qdot_ref * (steps * h)
        self._observe(self._time, tau)
        return np.array(d.qpos, dtype=float)

    def _touches(self) -> bool:
        obstacles = set(self.physics.obstacle_geoms.values())
        d = self.data
        for k in range(d.ncon):
            c = d.contact[k]
            if (c.geom1 in obstacles) != (c.geom2 in obstacles):
                return True
        return False

    def _observe(self, t: float, tau: np.ndarray) -> None:
        d = self.data
        rec = self.record
        rec.t.append(t)
        rec.q_ref.append(self.q_ref.copy())
        rec.q.append(np.array(d.qpos, dtype=float))
        rec.qdot.append(np.array(d.qvel, dtype=float))
        rec.tau.append(np.array(tau, dtype=float))
        over = np.abs(d.qvel) / self.velocity_limits - 1.0
        self.velocity_overshoot = max(self.velocity_overshoot, float(np.max(over)), 0.0)
        dist = np.empty(len(self.physics.obstacle_geoms))
        for k, (name, og) in enumerate(self.physics.obstacle_geoms.items()):
            best = self.distance_cutoff
            for ag in self.physics.arm_geoms:
                best = min(
                    best,
                    float(self._mj.mj_geomDistance(self.physics.model, d, ag, og,
                                                   self.distance_cutoff, self._fromto)),
                )  # fmt: skip
            dist[k] = best
            self.min_distance[name] = min(self.min_distance[name], best)
            if best < 0 and self.first_contact is None:
                self.first_contact = t
        rec.distance.append(dist)

    def summary(self) -> dict[str, Any]:
        """The run's physics figures (the ``physics`` object of ``simulate --json``)."""
        return {
            "timestep": self.timestep,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "min_distance": dict(self.min_distance),
            "first_contact": self.first_contact,
            "peak_torque_ratio": self.peak_torque_ratio
            if np.any(np.isfinite(self.effort))
            else None,
            "torque_clipped": self.torque_clipped_steps > 0,
            "torque_clipped_steps": self.torque_clipped_steps,
            "velocity_overshoot": self.velocity_overshoot,
        }
