"""Joint-space inertia, gravity torque and dynamic manipulability (Yoshikawa 1985).

At rest (q_dot = 0) the equations of motion M(q) q_ddot + g(q) = tau give the
tool acceleration

    r_ddot = J M^-1 tau - J M^-1 g.

The torques with ||tau|| <= 1 reach the *dynamic manipulability ellipsoid*: the
image of the unit ball under A = J M^-1, centred at the gravity offset
-J M^-1 g. Its volume is d_m w_d with

    w_d = sqrt(det(J (M^T M)^-1 J^T)) = sqrt(det(A A^T)),

(T. Yoshikawa, "Dynamic manipulability of robot manipulators", J. Robotic
Systems 2(1), 1985), which is |det J| / |det M| when m = n. Normalizing each
torque by its limit (||T^-1 tau|| <= 1, T = diag of the URDF ``effort``) gives
the torque-limited ellipsoid, A = J M^-1 T. Asada's generalized inertia
ellipsoid (1983) is x^T Lambda x = 1 with the task-space inertia
Lambda = (J M^-1 J^T)^-1 (J^-T M J^-1 when m = n).

Every function takes joint values q (n,) or, where said, a batch (N, n) [rad
or m], and needs a robot with an inertia model (:class:`Inertia`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..analysis.manipulability import unit_ball_volume
from ..errors import InputError, ModelError, NumericalError
from ..inertia import Inertia
from ..kinematics import jacobian
from ..kinematics import kernels as KK
from ..robot import JointType, Robot
from . import blocked as BL
from . import kernels as DK

__all__ = [
    "DynamicAnalysis",
    "GeneralizedInertia",
    "analyze_dynamics",
    "dynamic_ellipsoid",
    "dynamic_manipulability",
    "dynamic_manipulability_and_gradient",
    "dynamic_manipulability_gradient",
    "generalized_inertia_ellipsoid",
    "gravity_torque",
    "mass_matrix",
    "massless_joints",
    "require_inertia",
    "torque_scale",
]


def require_inertia(robot: Robot) -> Inertia:
    """The robot's inertia model.

    Raises:
        ModelError: the model has no inertial data, naming where such data come from.
    """
    if robot.inertia is None:
        raise ModelError(
            f"robot {robot.name!r} has no inertial data, so its dynamics (M(q), g(q), "
            "w_dynamic) are not defined; load a URDF with <inertial> elements "
            "(--urdf PATH, or load_urdf) or give Robot(inertia=Inertia(...))"
        )
    return robot.inertia


def torque_scale(robot: Robot, torque_limits: bool) -> np.ndarray:
    """(n,) joint torque scale: the effort limits [N m or N] when ``torque_limits``, else ones.

    Raises:
        ModelError: a torque-limited quantity was asked and a joint has no effort limit.
    """
    if not torque_limits:
        return np.ones(robot.n)
    lim = robot.effort_limits
    missing = [j.name for j, e in zip(robot.joints, lim, strict=True) if not math.isfinite(e)]
    if missing:
        raise ModelError(
            f"robot {robot.name!r}: joints {', '.join(missing)} have no effort limit, so the "
            "torque-limited ellipsoid is not defined (URDF <limit effort=...> gives them)"
        )
    return np.array(lim, dtype=float)


class _Work:
    """Work arrays of the single-configuration dynamics kernels for one chain."""

    def __init__(self, n: int, m: int) -> None:
        self.arrays = DK.work_arrays(n, m)
        self.frames, _, self.S, self.comp, self.Fc, self.M, *_ = self.arrays
        self.g = np.empty(n)


def _work(robot: Robot) -> _Work:
    c = robot.chain
    w: _Work | None = getattr(c.scratch, "dynamics", None)
    if w is None:
        w = c.scratch.dynamics = _Work(c.n, c.m)
    return w


def _packed(robot: Robot, inertia: Inertia) -> np.ndarray:
    """The chain and bodies packed for the blocked batch kernel, kept per thread."""
    c = robot.chain
    cached: tuple[Inertia, np.ndarray] | None = getattr(c.scratch, "blocked", None)
    if cached is None or cached[0] is not inertia:
        packed = BL.pack_bodies(c.parents, c.axes, c.types, inertia.mass, inertia.com,
                                inertia.inertia)  # fmt: skip
        cached = c.scratch.blocked = (inertia, packed)
    return cached[1]


def massless_joints(robot: Robot) -> list[str]:
    """The joints that move no mass at any q: every body from theirs to the tip is
    massless (and, for a revolute joint, has no rotational inertia either), so that
    M(q) is singular everywhere. Empty for a robot without an inertia model."""
    inertia = robot.inertia
    if inertia is None:
        return []
    out = []
    mass = 0.0
    rot = 0.0
    for i in range(robot.n - 1, -1, -1):
        mass += float(inertia.mass[i])
        rot += float(np.abs(inertia.inertia[i]).max())
        prismatic = robot.joints[i].type == JointType.PRISMATIC
        if mass == 0.0 and (prismatic or rot == 0.0):
            out.append(robot.joints[i].name)
    return out[::-1]


def _singular(robot: Robot, q: np.ndarray) -> NumericalError:
    """The error for a configuration whose M(q) is singular, naming the joint."""
    M = mass_matrix(robot, q)
    i = int(DK.mass_cholesky(M, np.zeros_like(M)))
    if i < 0:  # not singular after all (cannot happen: the same kernel decided)
        return NumericalError(f"robot {robot.name!r}: M(q) is singular at q = {q.tolist()}")
    name = robot.joints[i].name
    if M[i, i] > 0:
        why = (
            f"joint {name!r} moves no mass that the joints before it do not move too "
            f"(its pivot of M is rounding next to M_ii = {M[i, i]:.3g})"
        )
    else:
        why = (
            f"joint {name!r} moves no mass or inertia about its axis (the links beyond it "
            f"are massless there, M_ii = {M[i, i]:.3g})"
        )
    return NumericalError(
        f"robot {robot.name!r}: M(q) is singular at q = {q.tolist()}: {why}; give those "
        "links <inertial> elements with mass, or leave the dynamics out"
    )


def _not_finite(robot: Robot, q: np.ndarray, what: str) -> NumericalError:
    inertia = require_inertia(robot)
    return NumericalError(
        f"robot {robot.name!r}: {what} is not finite at q = {q.tolist()} (it overflows float64: "
        f"body masses {inertia.mass.min():.3g} to {inertia.mass.max():.3g} kg give an M(q) "
        "whose inverse is out of range); use masses and inertias of physical size"
    )


def _tree_batch(robot: Robot, Q: np.ndarray, which: int) -> np.ndarray:
    """M(q) (which 0) or g(q) (which 1) of a tree, one configuration at a time."""
    from .tree import tree_mass_matrix_and_gravity

    if Q.ndim == 1:
        return tree_mass_matrix_and_gravity(robot, Q)[which]
    return np.array([tree_mass_matrix_and_gravity(robot, x)[which] for x in Q])


def mass_matrix(
    robot: Robot, q: npt.ArrayLike, *, out: np.ndarray | None = None, threads: int | None = None
) -> np.ndarray:
    """Joint-space inertia matrix M(q) [kg m^2, kg m, kg]: (n, n), or (N, n, n) for a batch.

    Composite rigid body algorithm in a compiled kernel; a batch is computed
    ``LANES`` configurations at a time in SIMD registers (:mod:`.blocked`), on
    ``threads`` threads (default: all of numba's; 1 runs in the calling thread
    without a thread pool, which is faster on a machine whose cores are busy).
    ``out``, for a batch: a float64 C-contiguous (N, n, n) array to write into and
    return (reusing one saves the allocation).

    Raises:
        ModelError: the robot has no inertia model.
        InputError: bad joint values, an ``out`` of the wrong kind, or ``threads``
            not a positive integer.
    """
    inertia = require_inertia(robot)
    Q = robot.check_q(q)
    if not robot.is_serial:
        return _tree_batch(robot, Q, 0)
    c = robot.chain
    if Q.ndim == 1:
        if out is not None:
            raise InputError("out= is for a batch of configurations (N, n)")
        w = _work(robot)
        M = np.empty((c.n, c.n))
        DK.mass_matrix_gravity(Q, c.parents, c.axes, c.types, inertia.mass, inertia.com,
                               inertia.inertia, inertia.gravity, w.frames, w.S, w.comp, w.Fc,
                               M, w.g)  # fmt: skip
        return M
    shape = (Q.shape[0], c.n, c.n)
    if out is None:
        out = np.empty(shape)
    elif not (
        isinstance(out, np.ndarray) and out.shape == shape and out.dtype == np.float64
        and out.flags.c_contiguous and out.flags.writeable
    ):  # fmt: skip
        raise InputError(f"out must be a writeable float64 C-contiguous array of shape {shape}")
    if threads is None:
        threads = KK.threads()
    elif isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InputError(f"threads must be a positive integer, got {threads!r}")
    BL.batch_mass_matrix_blocked(Q, _packed(robot, inertia), out, threads)
    return out


def gravity_torque(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """Gravity torque g(q) [N m or N] that holds the arm at rest: (n,), or (N, n) for a batch.

    The force pass of the recursive Newton-Euler algorithm at zero velocity,
    gravity ``robot.inertia.gravity`` in the world frame.
    """
    inertia = require_inertia(robot)
    Q = robot.check_q(q)
    if not robot.is_serial:
        return _tree_batch(robot, Q, 1)
    c = robot.chain
    if Q.ndim == 1:
        w = _work(robot)
        g = np.empty(c.n)
        DK.mass_matrix_gravity(Q, c.parents, c.axes, c.types, inertia.mass, inertia.com,
                               inertia.inertia, inertia.gravity, w.frames, w.S, w.comp, w.Fc,
                               w.M, g)  # fmt: skip
        return g
    g = np.empty((Q.shape[0], c.n))
    DK.batch_gravity(Q, c.parents, c.axes, c.types, inertia.mass, inertia.com, inertia.inertia,
                     inertia.gravity, g, KK.threads())  # fmt: skip
    return g


def dynamic_manipulability_and_gradient(
    robot: Robot, q: npt.ArrayLike, *, torque_limits: bool = False
) -> tuple[float | np.ndarray, np.ndarray]:
    """w_d and its analytic gradient dw_d/dq: (float, (n,)) or ((N,), (N, n)).

    With ``torque_limits`` each joint torque is normalized by its effort limit.

    Raises:
        ModelError: no inertia model (or, with ``torque_limits``, a missing effort limit).
        NumericalError: M(q) is singular (a joint moves no mass: the message names
            it) or w_d or its gradient is not finite (masses so small that M^-1
            overflows); for a batch, that row is NaN instead.
    """
    inertia = require_inertia(robot)
    scale = torque_scale(robot, torque_limits)
    Q = robot.check_q(q)
    c = robot.chain
    if Q.ndim == 1:
        k = _work(robot)
        grad = np.empty(c.n)
        wd, ok = DK.dynamic_w_gradient(Q, c.parents, c.axes, c.types, c.rows, inertia.mass,
                                       inertia.com, inertia.inertia, scale, k.arrays,
                                       grad)  # fmt: skip
        if not ok:
            raise _singular(robot, Q)
        if not (math.isfinite(wd) and np.all(np.isfinite(grad))):
            raise _not_finite(robot, Q, "w_dynamic" if not math.isfinite(wd) else "dw_d/dq")
        return float(wd), grad
    W = np.empty(Q.shape[0])
    grads = np.empty((Q.shape[0], c.n))
    DK.batch_dynamic_w_gradient(Q, c.parents, c.axes, c.types, c.rows, inertia.mass,
                                inertia.com, inertia.inertia, scale, W, grads,
                                KK.threads())  # fmt: skip
    bad = ~(np.isfinite(W) & np.all(np.isfinite(grads), axis=1))
    W[bad] = np.nan
    grads[bad] = np.nan
    return W, grads


def dynamic_manipulability(
    robot: Robot, q: npt.ArrayLike, *, torque_limits: bool = False
) -> float | np.ndarray:
    """w_d = sqrt(det(J (M^T M)^-1 J^T)): a float, or (N,) for a batch on all cores
    (NaN in a row where it is not defined: a singular M(q), or an overflow).

    Raises:
        NumericalError: (single configuration) as :func:`dynamic_manipulability_and_gradient`.
    """
    inertia = require_inertia(robot)
    Q = robot.check_q(q)
    if Q.ndim == 1:
        return dynamic_manipulability_and_gradient(robot, Q, torque_limits=torque_limits)[0]
    scale = torque_scale(robot, torque_limits)
    c = robot.chain
    W = np.empty(Q.shape[0])
    DK.batch_dynamic_manipulability(Q, c.parents, c.axes, c.types, c.rows, inertia.mass,
                                    inertia.com, inertia.inertia, scale, W,
                                    KK.threads())  # fmt: skip
    W[~np.isfinite(W)] = np.nan  # undefined, not infinite (an overflow is no number)
    return W


def dynamic_manipulability_gradient(
    robot: Robot, q: npt.ArrayLike, *, torque_limits: bool = False
) -> np.ndarray:
    """dw_d/dq: (n,) or (N, n)."""
    return dynamic_manipulability_and_gradient(robot, q, torque_limits=torque_limits)[1]


def _acceleration_map(
    robot: Robot, q: np.ndarray, torque_limits: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A (m, n) = J_t M^-1 T, J_t M^-1 (m, n), M (n, n), g (n,)) at one configuration."""
    M = mass_matrix(robot, q)
    g = gravity_torque(robot, q)
    J = jacobian(robot, q)
    Minv = np.empty_like(M)
    if not DK.spd_inverse(M, np.zeros_like(M), Minv):
        raise _singular(robot, q)
    with np.errstate(over="ignore", invalid="ignore"):
        JMinv = np.linalg.solve(M, J.T).T
        A = JMinv * torque_scale(robot, torque_limits)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(JMinv))):
        raise _not_finite(robot, q, "J M^-1")
    return A, JMinv, M, g


def dynamic_ellipsoid(
    robot: Robot, q: npt.ArrayLike, *, torque_limits: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """The dynamic manipulability ellipsoid at rest: (axes (m, m), radii (m,)).

    Column i of ``axes`` is the unit principal direction u_i, ``radii[i]`` its
    semi-axis length [m/s^2 or rad/s^2 per N m], largest first: the tool
    accelerations J M^-1 tau with ||tau|| <= 1 (or ||T^-1 tau|| <= 1 with
    ``torque_limits``). The ellipsoid is centred at the gravity offset
    (:attr:`DynamicAnalysis.gravity_offset`); for a viewer, its semi-axes are
    ``axes * radii``.
    """
    Q = robot.check_q(q, batch=False)
    A, _, _, _ = _acceleration_map(robot, Q, torque_limits)
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    return U, np.abs(s)


@dataclass(frozen=True, eq=False)
class DynamicAnalysis:
    """The dynamic manipulability of one configuration (Yoshikawa 1985).

    Attributes:
        q: (n,) joint values [rad or m].
        w_dynamic: w_d = sqrt(det(A A^T)), A = J M^-1 (times the torque limits
            when ``torque_limited``).
        radii: (m,) semi-axis lengths of the dynamic ellipsoid, largest first.
        directions: (m, m) columns u_i, the principal directions.
        volume: d_m w_d, the ellipsoid's volume.
        gravity_offset: (m,) -J M^-1 g, the tool acceleration with zero torque
            (the ellipsoid's centre) [m/s^2, rad/s^2].
        gradient: (n,) dw_d/dq.
        mass_matrix: (n, n) M(q).
        gravity_torque: (n,) g(q) [N m or N].
        torque_limited: whether torques were normalized by their effort limits.
    """

    robot_name: str
    task: str
    q: np.ndarray
    w_dynamic: float
    radii: np.ndarray
    directions: np.ndarray
    volume: float
    gravity_offset: np.ndarray
    gradient: np.ndarray
    mass_matrix: np.ndarray
    gravity_torque: np.ndarray
    torque_limited: bool

    @property
    def axes(self) -> np.ndarray:
        """(m, m): row i is the semi-axis radii_i u_i."""
        return (self.directions * self.radii).T


def analyze_dynamics(
    robot: Robot, q: npt.ArrayLike, *, torque_limits: bool = False
) -> DynamicAnalysis:
    """w_d, the dynamic ellipsoid, the gravity offset and dw_d/dq at one configuration."""
    Q = robot.check_q(q, batch=False)
    A, JMinv, M, g = _acceleration_map(robot, Q, torque_limits)
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    wd, grad = dynamic_manipulability_and_gradient(robot, Q, torque_limits=torque_limits)
    with np.errstate(over="ignore", invalid="ignore"):
        volume = unit_ball_volume(robot.m) * float(wd)
        offset = -JMinv @ g
    for what, value in (("the dynamic ellipsoid", s), ("its volume", volume),
                        ("the gravity offset", offset)):  # fmt: skip
        if not np.all(np.isfinite(value)):
            raise _not_finite(robot, Q, what)
    return DynamicAnalysis(
        robot_name=robot.name,
        task=robot.task.name,
        q=Q.copy(),
        w_dynamic=float(wd),
        radii=np.abs(s),
        directions=U,
        volume=volume,
        gravity_offset=offset,
        gradient=grad,
        mass_matrix=M,
        gravity_torque=g,
        torque_limited=torque_limits,
    )


@dataclass(frozen=True, eq=False)
class GeneralizedInertia:
    """Asada's generalized inertia ellipsoid x^T Lambda x = 1 (Asada 1983).

    Attributes:
        task_inertia: (m, m) Lambda = (J M^-1 J^T)^-1 [kg, kg m, kg m^2].
        radii: (m,) semi-axes 1 / sqrt(lambda_i(Lambda)), largest first: the
            directions in which the tool feels lightest have the longest axes.
        directions: (m, m) columns, the principal directions.
        isotropy: lambda_min / lambda_max of Lambda, in (0, 1] (1: the tool
            feels the same inertia in every direction; roboticstoolbox's
            "asada" measure when m = n).
    """

    task_inertia: np.ndarray
    radii: np.ndarray
    directions: np.ndarray
    isotropy: float


def generalized_inertia_ellipsoid(robot: Robot, q: npt.ArrayLike) -> GeneralizedInertia:
    """Asada's generalized inertia ellipsoid at one configuration.

    For a redundant arm Lambda is the task-space (operational-space) inertia
    (J M^-1 J^T)^-1 (Khatib 1987), which reduces to Asada's J^-T M J^-1 when
    m = n. (roboticstoolbox's "asada" measure uses J^+T M J^+ instead, which
    differs from it when m < n.)

    Raises:
        NumericalError: J M^-1 J^T is singular (a kinematic singularity).
    """
    Q = robot.check_q(q, batch=False)
    _, JMinv, _, _ = _acceleration_map(robot, Q, False)
    J = jacobian(robot, Q)
    with np.errstate(over="ignore", invalid="ignore"):
        Linv = JMinv @ J.T
    if not np.all(np.isfinite(Linv)):
        raise _not_finite(robot, Q, "J M^-1 J^T")
    Linv = 0.5 * (Linv + Linv.T)
    ev, V = np.linalg.eigh(Linv)  # eigenvalues of Lambda^-1, ascending
    if ev[0] <= 1e-12 * max(ev[-1], 1e-300):
        raise NumericalError(
            f"robot {robot.name!r}: J M^-1 J^T is singular at q = {Q.tolist()} (a kinematic "
            "singularity): the task-space inertia is unbounded there"
        )
    order = np.argsort(-ev)
    ev = ev[order]
    V = V[:, order]
    Lam = np.linalg.inv(Linv)
    return GeneralizedInertia(
        task_inertia=0.5 * (Lam + Lam.T),
        radii=np.sqrt(ev),
        directions=V,
        isotropy=float(ev[-1] / ev[0]),
    )
