"""The differential-IK libraries users pick (mink, pink, PlaCo) as reaching-benchmark laws.

Each adapter sets its library up as that library's own Panda example does (the
module docstring names the file) and maps the protocol onto it:

* **Same model.** :func:`check_same_model` compares the peer's forward kinematics of
  its end frame with the project's tool pose at 10 random configurations (1e-9) and
  refuses to run otherwise.
* **Same servo.** Each step sets the peer's frame-task target to T_e exp(dt V), V the
  protocol's command nu (base frame, at the tool point) written in the frame of the
  peer's error (the tool's own frame for mink and pink, the world for PlaCo), with task
  gain 1, so that a frame-task-only step commands nu (rrmc's J+ nu up to the peer's
  regularization: checked in the tests).
* **Same rules.** The peer returns q_dot; :func:`~redundancy.control.reach.reach`
  steps it (Euler, clamp, arrival, failure, ``--limit-check``) exactly as it steps the
  project's laws. A peer that raises or returns no solution fails the trial.

A peer's step time is its whole step: its own FK (configuration update), the target,
and its solve, in this process.

These modules ship with the package (``redundancy benchmark reaching --peers`` runs
from an install); they import their library only when a peer is made, so the package
never needs them (the ``peers`` extra installs them).
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import time
from abc import abstractmethod
from dataclasses import dataclass

import numpy as np

from ...control.base import ControlInfo, Controller
from ...errors import InputError, ModelError
from ...kinematics import tool_pose
from ...robot import Robot
from ...seeding import generator

__all__ = [
    "FK_TOLERANCE",
    "PEERS",
    "PeerLaw",
    "PeerSpec",
    "available",
    "body_twist_target",
    "check_same_model",
    "make_peer",
    "peer_names",
]

FK_TOLERANCE = 1e-9  # [m] and rotation-matrix entries


@dataclass(frozen=True)
class PeerSpec:
    """A peer: its adapter module and the import name of its library."""

    module: str
    library: str
    distribution: str


PEERS: dict[str, PeerSpec] = {
    "mink": PeerSpec("redundancy.reaching.peers.mink_peer", "mink", "mink"),
    "pink": PeerSpec("redundancy.reaching.peers.pink_peer", "pink", "pin-pink"),
    "placo": PeerSpec("redundancy.reaching.peers.placo_peer", "placo", "placo"),
}


def peer_names() -> list[str]:
    """The known peers."""
    return list(PEERS)


def check_names(names: list[str]) -> list[str]:
    """``names``, or InputError naming the unknown one and listing the known ones."""
    for n in names:
        if n not in PEERS:
            raise InputError(f"unknown peer {n!r}; known peers: {', '.join(PEERS)}")
    if len(set(names)) != len(names):
        raise InputError(f"peers listed twice: {', '.join(names)}")
    return names


def available(name: str) -> bool:
    """Whether the peer's library imports here."""
    spec = PEERS[check_names([name])[0]]
    try:
        return importlib.util.find_spec(spec.library) is not None and _imports(spec.library)
    except (ImportError, ValueError):
        return False


def _imports(library: str) -> bool:
    try:
        importlib.import_module(library)
    except ImportError:
        return False
    return True


def se3_exp(V: np.ndarray) -> np.ndarray:
    """(4, 4) exp of the twist V (6,) = [v; omega] (the exponential of se(3))."""
    v, w = V[:3], V[3:]
    th = math.sqrt(float(w @ w))
    W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-8:  # second-order series
        A, B, C = 1.0 - th * th / 6.0, 0.5 - th * th / 24.0, 1.0 / 6.0 - th * th / 120.0
    else:
        A = math.sin(th) / th
        B = (1.0 - math.cos(th)) / (th * th)
        C = (th - math.sin(th)) / (th**3)
    W2 = W @ W
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + A * W + B * W2
    T[:3, 3] = (np.eye(3) + B * W + C * W2) @ v
    return T


def body_twist_target(Te: np.ndarray, nu: np.ndarray, dt: float) -> np.ndarray:
    """(4, 4) T_e exp(dt V_b): the pose a local-frame (body-twist) frame task must aim at
    so that, with gain 1 over a step dt [s], it commands the base-frame twist nu (6,)
    [m/s, rad/s] of the tool point. V_b = [R^T v; R^T omega]."""
    R = Te[:3, :3]
    Vb = np.concatenate([R.T @ nu[:3], R.T @ nu[3:]])
    return Te @ se3_exp(dt * Vb)


class PeerLaw(Controller):
    """A peer library's differential IK as a law of the reaching benchmark.

    Subclasses set up their library in ``__init__`` and implement :meth:`frame_pose`
    (their FK of the end frame) and :meth:`peer_step` (their whole step).

    Attributes:
        robot: the project's robot whose tool frame the peer's end frame must match.
        dt: the protocol's step [s] (the peer's own dt, as its QP's limits use it).
        frame: the peer's name of its end frame.
        source: the docs page or example file the setup follows.
        setup: the setup in words (tasks, costs, limits, solver, gains).
        departures: where the setup departs from the example, and why.
    """

    peer: str = "peer"
    plans_ahead = True  # prepare() opens each trial (and sets a posture target)
    frame: str = ""
    source: str = ""
    setup: str = ""
    departures: str = ""

    def __init__(self, robot: Robot, dt: float) -> None:
        self.robot = robot
        self.dt = float(dt)
        self.name = self.peer
        self._seconds = 0.0  # the peer's own step time in the current trial [s]
        self._steps = 0
        self.trial_step_seconds: list[float] = []  # per trial: mean of the peer's own step

    def start_trial(self) -> None:
        """Close the current trial's record of step times (if it took steps), open a new one."""
        if self._steps:
            self.trial_step_seconds.append(self._seconds / self._steps)
        self._seconds, self._steps = 0.0, 0

    def prepare(self, q0: np.ndarray, goal: np.ndarray, settings: object) -> None:
        """Called by reach at the start of every trial (``plans_ahead``): opens the
        trial's record of step times; a peer with a posture task sets its target here."""
        self.start_trial()

    @property
    def version(self) -> str:
        """The installed version of the peer's distribution."""
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version(PEERS[self.peer].distribution)
        except PackageNotFoundError:
            return "unknown"

    @abstractmethod
    def frame_pose(self, q: np.ndarray) -> np.ndarray:
        """(4, 4) the peer's FK of its end frame at q (n,), in the project's base frame."""

    @abstractmethod
    def peer_step(self, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """q_dot (n,) of one whole peer step at q (n,) for the command nu (6,): FK,
        target T_e exp(dt nu) in the peer's error frame, solve. Raises NumericalError when
        the peer finds no solution."""

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        t0 = time.perf_counter()
        out = self.peer_step(q, velocity)
        self._seconds += time.perf_counter() - t0
        self._steps += 1
        return out

    @property
    def info(self) -> ControlInfo:
        return ControlInfo(w=math.nan, p=math.nan, k1=math.nan, null_speed=math.nan)

    def describe(self) -> dict[str, str]:
        """The setup for the JSON and the docs."""
        return {"library": PEERS[self.peer].distribution, "version": self.version,
                "frame": self.frame, "source": self.source, "setup": self.setup,
                "departures": self.departures}  # fmt: skip


def check_same_model(
    law: PeerLaw, robot: Robot, samples: int = 10, seed: int = 0, tol: float = FK_TOLERANCE
) -> float:
    """The largest |peer FK - project FK| over ``samples`` random q within the limits;
    ModelError (naming the frame and the difference) above ``tol``."""
    lo, hi = np.asarray(robot.lower, dtype=float), np.asarray(robot.upper, dtype=float)
    rng = generator(seed)
    Q = rng.uniform(lo, hi, size=(samples, robot.n))
    ours = np.asarray(tool_pose(robot, Q))
    worst = 0.0
    for i in range(samples):
        d = float(np.abs(law.frame_pose(np.ascontiguousarray(Q[i])) - ours[i]).max())
        worst = max(worst, d) if math.isfinite(d) else math.inf
    if not worst <= tol:
        raise ModelError(
            f"peer {law.peer}: FK of frame {law.frame!r} differs from {robot.name}'s tool "
            f"frame by {worst:.3g} (largest entry of the pose difference at {samples} random "
            f"q; at most {tol:g} is accepted), so it would not run the same model"
        )
    return worst


def make_peer(name: str, robot: Robot, dt: float, check: bool = True) -> PeerLaw:
    """The peer ``name`` set up on ``robot`` (FK checked against the project's first).

    Raises:
        InputError: an unknown peer (the message lists the known ones), or one whose
            library does not import (install the ``peers`` extra).
        ModelError: no such robot for the peer, or its FK differs.
    """
    spec = PEERS[check_names([name])[0]]
    if not available(name):
        raise InputError(
            f"peer {name!r} needs {spec.distribution}, which is not installed: "
            "pip install 'redundancy[peers]'"
        )
    module = importlib.import_module(spec.module)
    law: PeerLaw = module.make(robot, dt)
    if check:
        check_same_model(law, robot)
    return law
