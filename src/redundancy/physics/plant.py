"""The robot in MuJoCo as the simulator's plant: a law's q_dot in, the true q out.

Every control tick k (the law's dt = T) the simulator hands the plant the law's joint
velocity q_dot_k. At every MuJoCo step inside the tick (1 ms by default) the plant
applies the computed torque of the project's own model (:mod:`.kernels`, (1)-(2)):

    tau = M(q) (q_ddot_ref + Kp (q_ref - q) + Kd (q_dot_ref - q_dot)) + C(q, q_dot) q_dot + g(q),

clipped to the joints' effort limits, and MuJoCo steps the true dynamics, contacts
included. The reference (q_ref, q_dot_ref, q_ddot_ref) is, by default
(``reference="ramp"``), the first-order hold of the law's velocity across the tick
((4) of :mod:`.kernels`): q_dot_ref goes linearly from q_dot_{k-1} to q_dot_k over
the tick, q_ddot_ref = (q_dot_k - q_dot_{k-1}) / T is fed forward, and q_ref is its
integral. The reference then moves no faster than the law's commands and accelerates
no more than the law changes its command per tick (at most a_max under acceleration
limits), and with the exact model the arm follows it, so the true joint velocity does
not overshoot a limit the law keeps. The price is a lag of half a tick of the law's
motion, T q_dot_k / 2, that the law's own task feedback sees and corrects.

``reference="hold"`` is the zero-order hold: q_ref = q_ref(t_k) + q_dot_k (t - t_k),
q_dot_ref = q_dot_k, no feed-forward; the reference's velocity jumps at each tick and
the PD loop's response to the jump overshoots it (by e^-2 = 13.5 % of the jump for the
critically damped default gains, and by a/(e sqrt(Kp)) once a ramp at acceleration a
stops). With ``coriolis=False`` the torque is M(q) (...) + g(q) only. ``hold`` without
the Coriolis term is the plant as it was first built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from numba.core.errors import TypingError

from ..errors import InputError, NumericalError, ShapeError
from ..robot import Robot
from . import kernels as PK
from .model import PhysicsModel, require_mujoco

__all__ = ["DEFAULT_KD", "DEFAULT_KP", "REFERENCES", "MujocoPlant", "PhysicsRecord"]

#: the plant's references within a control tick (see the module docstring)
REFERENCES = ("ramp", "hold")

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
        reference: ``"ramp"`` (the first-order hold of the law's q_dot with its
            acceleration fed forward) or ``"hold"`` (the zero-order hold), see the
            module docstring.
        coriolis: include C(q, q_dot) q_dot in the computed torque.
    """

    def __init__(
        self,
        physics: PhysicsModel,
        *,
        kp: float | npt.ArrayLike = DEFAULT_KP,
        kd: float | npt.ArrayLike = DEFAULT_KD,
        distance_cutoff: float = 1.0,
        reference: str = "ramp",
        coriolis: bool = True,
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
        if reference not in REFERENCES:
            raise InputError(
                f"unknown plant reference {reference!r}; known: {', '.join(REFERENCES)}"
            )
        self.reference = reference
        self.coriolis = bool(coriolis)
        self.distance_cutoff = float(distance_cutoff)
        model = physics.model
        self.timestep = float(model.opt.timestep)  # type: ignore[attr-defined]
        if (model.nq, model.nv) != (n, n):  # type: ignore[attr-defined]
            raise InputError(f"the MuJoCo model of {robot.name!r} must move its {n} joints "
                             f"only, it has nq = {model.nq}, nv = {model.nv}")  # type: ignore[attr-defined]  # fmt: skip
        self.data: Any = self._mj.MjData(model)
        # MjData's arrays are views of its fixed buffers: bound once, they stay valid
        self._qpos: np.ndarray = self.data.qpos
        self._qvel: np.ndarray = self.data.qvel
        self._qfrc: np.ndarray = self.data.qfrc_applied
        self.effort = np.array([j.effort_limit for j in robot.joints])
        self.velocity_limits = robot.velocity_limits.copy()
        inertia = robot.inertia
        if inertia is None:  # a PhysicsModel is only built for a robot with inertia
            raise InputError(f"robot {robot.name!r} has no inertia")
        c = robot.chain
        self._buf = PK.PLANT_WORK.pack(
            n, 0, n=float(n), types=np.asarray(c.types, dtype=float), parents=c.parents, axes=c.axes, mass=inertia.mass, com=inertia.com,
            inertia=inertia.inertia, gravity=inertia.gravity, kp=self.kp, kd=self.kd,
            effort=self.effort, velocity=self.velocity_limits,
            ramp=1.0 if reference == "ramp" else 0.0, coriolis=1.0 if coriolis else 0.0,
        )  # fmt: skip
        self._fixed = PK.PLANT_FLOATS.size(n, 0)  # the rest of the buffer is the run's
        w = PK.PLANT_WORK
        self._tau = w.view(self._buf, "tau", n, 0)
        self._ref0 = w.view(self._buf, "ref0", n, 0)
        self._index = {k: w[k].index(n, 0) for k in ("ratio", "peak_ratio", "clipped",
                                                     "peak_speed", "peak_command", "T")}  # fmt: skip
        self._zero = np.zeros(n)
        self._fromto = np.empty(6)
        self.record = PhysicsRecord()
        self.first_contact: float | None = None
        self.min_distance = {name: math.inf for name in physics.obstacle_geoms}
        self._obstacle_ids = frozenset(physics.obstacle_geoms.values())
        self._time = 0.0

    def start(self, q0: np.ndarray) -> None:
        """Put the arm at rest at q0 (n,), the reference there at rest, the figures at 0."""
        d = self.data
        self._mj.mj_resetData(self.physics.model, d)
        d.qpos[:] = q0
        d.qvel[:] = 0.0
        self._mj.mj_forward(self.physics.model, d)
        self._buf[self._fixed :] = 0.0
        self._buf[self._index["T"]] = self.timestep  # a tick at rest until the first advance
        self._ref0[:] = q0
        self.record = PhysicsRecord()
        self.first_contact = None
        self.min_distance = {name: math.inf for name in self.physics.obstacle_geoms}
        self._time = 0.0
        self._observe(0.0, self._zero)

    @property
    def q_ref(self) -> np.ndarray:
        """(n,) the reference posture at the end of the last tick (a copy)."""
        return self._ref0.copy()

    def torque(
        self,
        q_ref: npt.ArrayLike,
        qdot_ref: npt.ArrayLike,
        qddot_ref: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        """Computed torque (n,) [N m or N] at the plant's present state for the reference
        q_ref, q_dot_ref, q_ddot_ref (n,) each (q_ddot_ref 0 when None), clipped to the
        effort limits: (1)-(2) of :mod:`.kernels`. The result is a buffer that the next
        call overwrites; :attr:`torque_ratio` is the largest |tau_i| / effort_i before the
        clip.

        Raises:
            ShapeError: a reference is not n values.
        """
        qdd = self._zero if qddot_ref is None else qddot_ref
        try:
            ok = PK.computed_torque(self._qpos, self._qvel, q_ref, qdot_ref, qdd, self._buf)
        except TypingError:  # not float arrays (a list, ints): convert and call again
            ok = None
        if ok is None or not ok:
            qr, qd = np.asarray(q_ref, dtype=float), np.asarray(qdot_ref, dtype=float)
            qa = np.asarray(qdd, dtype=float)
            if not (qr.shape == qd.shape == qa.shape == (self.robot.n,)) or ok is not None:
                raise ShapeError(f"torque: the references need {self.robot.n} values each, "
                                 f"got shapes {qr.shape}, {qd.shape} and {qa.shape}")  # fmt: skip
            PK.computed_torque(self._qpos, self._qvel, np.ascontiguousarray(qr),
                               np.ascontiguousarray(qd), np.ascontiguousarray(qa),
                               self._buf)  # fmt: skip
        return self._tau

    def _figure(self, name: str) -> float:
        return float(self._buf[self._index[name]])

    @property
    def torque_ratio(self) -> float:
        """max |tau_i| / effort_i of the last torque, before the clip (0 when no joint has
        an effort limit)."""
        return self._figure("ratio")

    @property
    def peak_torque_ratio(self) -> float:
        """max |tau_i| / effort_i over every MuJoCo step since :meth:`start`."""
        return self._figure("peak_ratio")

    @property
    def torque_clipped_steps(self) -> int:
        """MuJoCo steps since :meth:`start` whose torque was clipped."""
        return int(self._figure("clipped"))

    @property
    def velocity_peak(self) -> float:
        """max |q_dot_i| / limit_i of the true joint velocity, at every MuJoCo step's
        state and at the end of every tick, since :meth:`start`."""
        return self._figure("peak_speed")

    @property
    def commanded_velocity_peak(self) -> float:
        """max |q_dot_k,i| / limit_i of the law's commands since :meth:`start`."""
        return self._figure("peak_command")

    @property
    def velocity_overshoot(self) -> float:
        """The largest |q_dot_i| / limit_i - 1 of the true joint velocity, or 0."""
        return max(self.velocity_peak - 1.0, 0.0)

    def apply_torque(self, s: float) -> None:
        """Write the computed torque at s [s] into the present tick (0 <= s < its length)
        into MuJoCo's ``qfrc_applied``, at the present state: the call that
        :meth:`advance` makes before each MuJoCo step ((1)-(2) under the reference (4) of
        :mod:`.kernels`). It also updates the running figures (peak torque ratio, clipped
        steps, peak true speed). Before the first :meth:`advance` the tick is the arm at
        rest at its start."""
        PK.tick_torque(self._qpos, self._qvel, self._qfrc, s, self._buf)

    def advance(self, qdot_ref: np.ndarray, dt: float) -> np.ndarray:
        """One control tick of length dt [s] under the law's q_dot_k (n,): the true q (n,)
        after it.

        Raises:
            ShapeError: q_dot_k is not n values.
            NumericalError: q_dot_k is not finite.
        """
        mj, model, d = self._mj, self.physics.model, self.data
        buf = self._buf
        steps = max(1, round(dt / self.timestep))
        h = self.timestep
        T = steps * h
        try:
            ok = PK.begin_tick(qdot_ref, T, buf)
        except TypingError:
            qdot_ref = np.ascontiguousarray(qdot_ref, dtype=float)
            ok = qdot_ref.ndim == 1 and PK.begin_tick(qdot_ref, T, buf)
        if not ok:
            qd = np.asarray(qdot_ref, dtype=float)
            if qd.shape != (self.robot.n,):
                raise ShapeError(
                    f"advance: q_dot needs {self.robot.n} values, got shape {qd.shape}"
                )
            raise NumericalError(f"advance: q_dot is not finite: {qd.tolist()}")
        qpos, qvel, qfrc = self._qpos, self._qvel, self._qfrc
        step, torque = mj.mj_step, PK.tick_torque
        watch = self.first_contact is None and bool(self._obstacle_ids)
        t0 = self._time
        for s in range(steps):
            torque(qpos, qvel, qfrc, s * h, buf)  # as apply_torque(s * h)
            step(model, d)
            if watch and d.ncon > 0 and self._touches():
                self.first_contact = t0 + (s + 1) * h
                watch = False
        PK.end_tick(buf)
        self._time = t0 + T
        self._observe(self._time, self._tau)
        return np.array(qpos, dtype=float)

    def _touches(self) -> bool:
        obstacles = self._obstacle_ids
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
        rec.q_ref.append(self._ref0.copy())
        rec.q.append(np.array(d.qpos, dtype=float))
        qdot = np.array(d.qvel, dtype=float)
        rec.qdot.append(qdot)
        rec.tau.append(np.array(tau, dtype=float))
        k = self._index["peak_speed"]
        self._buf[k] = max(self._buf[k], float(np.max(np.abs(qdot) / self.velocity_limits)))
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
        """The run's physics figures (the ``physics`` object of ``simulate --json``).

        ``velocity_overshoot`` is max(0, ``velocity_peak`` - 1), ``velocity_peak`` the
        largest |q_dot_i| / limit_i of MuJoCo's true joint velocity at every MuJoCo step
        (not only at the control ticks), and ``commanded_velocity_peak`` the same ratio
        of the law's commanded q_dot: a true peak above the commanded one is the plant's
        own overshoot.
        """
        return {
            "timestep": self.timestep,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "reference": self.reference,
            "coriolis": self.coriolis,
            "min_distance": dict(self.min_distance),
            "first_contact": self.first_contact,
            "peak_torque_ratio": self.peak_torque_ratio
            if np.any(np.isfinite(self.effort))
            else None,
            "torque_clipped": self.torque_clipped_steps > 0,
            "torque_clipped_steps": self.torque_clipped_steps,
            "velocity_overshoot": self.velocity_overshoot,
            "velocity_peak": self.velocity_peak,
            "commanded_velocity_peak": self.commanded_velocity_peak,
        }
