"""Rigid-body inertia of a serial chain: one lumped body per joint.

Body i is everything that moves rigidly with joint i: the link that joint i
drives, the links fixed to it through fixed joints, and the links beyond the
chain (past the tip, or on side branches) with their joints locked at zero, as
Pinocchio's ``buildReducedModel`` lumps them. Its mass, centre of mass and
rotational inertia are expressed in joint i's frame after its motion (the
frame ``forward_kinematics`` returns as entry i). Bodies fixed to the base do
not move and carry no dynamics; they are not part of the model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .errors import ModelError

__all__ = ["STANDARD_GRAVITY", "Inertia", "RigidBody", "physical_inertia_error"]

#: Gravity in the world (base) frame [m/s^2]: -9.81 along z, as Pinocchio's default.
STANDARD_GRAVITY = (0.0, 0.0, -9.81)

# the largest mass [kg] and rotational inertia [kg m^2] of one body: far beyond any
# robot link, and small enough that M(q) and its determinant stay finite (larger
# numbers overflowed into a "not positive definite" M(q))
MAX_MASS = 1e6
MAX_INERTIA = 1e6

# a rotational inertia about the centre of mass is that of some mass distribution iff its
# principal moments are >= 0 and each is at most the sum of the other two (the triangle
# inequality: I_zz = integral of x^2 + y^2 <= I_xx + I_yy). Violations up to this fraction
# of the largest principal moment (plus INERTIA_ABS_TOL) are rounding (of printed values,
# of rotations and sums) and are accepted
INERTIA_REL_TOL = 1e-6
INERTIA_ABS_TOL = 1e-20  # [kg m^2]: far below any body (1 ug at 1 um is 1e-21)


def physical_inertia_error(inertia: np.ndarray) -> str | None:
    """Why the symmetric (3, 3) ``inertia`` [kg m^2] about a centre of mass is not that
    of any body, or None when it is one (up to rounding)."""
    moments = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))  # ascending
    tol = INERTIA_REL_TOL * max(float(np.abs(moments).max()), 0.0) + INERTIA_ABS_TOL
    shown = ", ".join(f"{v:.6g}" for v in moments)
    if moments[0] < -tol:
        return (
            f"body inertia is not positive semi-definite: principal moments {shown} kg m^2 "
            "(each must be >= 0)"
        )
    if moments[2] > moments[0] + moments[1] + tol:
        return (
            f"body inertia breaks the triangle inequality: principal moments {shown} kg m^2 "
            "(each must be at most the sum of the other two, e.g. ixx + iyy >= izz)"
        )
    return None


def _readonly(a: npt.ArrayLike, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.array(a, dtype=np.float64)
    if arr.shape != shape:
        raise ModelError(f"{what} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"{what} must be finite")
    arr = np.ascontiguousarray(arr)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class RigidBody:
    """A rigid body in some frame.

    Attributes:
        mass: [kg], >= 0.
        com: (3,) centre of mass [m].
        inertia: (3, 3) symmetric rotational inertia about the centre of mass
            [kg m^2]: that of a body (:func:`physical_inertia_error`: positive
            semi-definite, principal moments within the triangle inequality) up to
            rounding.

    Raises:
        ModelError: a mass that is negative, not finite or above ``MAX_MASS``; an
            inertia that is not finite, above ``MAX_INERTIA``, not symmetric or not
            that of any body.
    """

    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        mass = float(self.mass)
        if not (math.isfinite(mass) and 0 <= mass <= MAX_MASS):
            raise ModelError(
                f"body mass must be finite, >= 0 and at most {MAX_MASS:g} kg, got {self.mass}"
            )
        inertia = _readonly(self.inertia, (3, 3), "body inertia")
        if np.abs(inertia).max() > MAX_INERTIA:
            raise ModelError(
                f"body inertia must be at most {MAX_INERTIA:g} kg m^2 in magnitude, "
                f"got {np.abs(inertia).max():g}"
            )
        if not np.allclose(inertia, inertia.T, atol=1e-12 * (1 + np.abs(inertia).max())):
            raise ModelError(f"body inertia must be symmetric, got {inertia.tolist()}")
        why = physical_inertia_error(inertia)
        if why is not None:
            raise ModelError(why)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "com", _readonly(self.com, (3,), "body centre of mass"))
        object.__setattr__(self, "inertia", inertia)

    def transformed(self, T: npt.ArrayLike) -> RigidBody:
        """The same body expressed in the frame in which ``T`` (4, 4) places this one."""
        T = np.asarray(T, dtype=float)
        R = T[:3, :3]
        return RigidBody(self.mass, R @ self.com + T[:3, 3], R @ self.inertia @ R.T)

    def __add__(self, other: RigidBody) -> RigidBody:
        """The two bodies fixed together (both in the same frame): masses add,
        the centre of mass is the weighted mean, inertias add about it (parallel axes)."""
        mass = self.mass + other.mass
        if mass == 0.0:
            return RigidBody(0.0, np.zeros(3), self.inertia + other.inertia)
        com = (self.mass * self.com + other.mass * other.com) / mass
        inertia = self.inertia + other.inertia
        for b in (self, other):
            d = b.com - com
            inertia = inertia + b.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
        return RigidBody(mass, com, 0.5 * (inertia + inertia.T))


@dataclass(frozen=True, eq=False)
class Inertia:
    """The lumped bodies of an n-joint chain, as the dynamics kernels read them.

    Attributes:
        mass: (n,) body masses [kg].
        com: (n, 3) centres of mass in the joint frames [m].
        inertia: (n, 3, 3) rotational inertias about the centres of mass, in the
            joint frames [kg m^2], each that of a body (as :class:`RigidBody` checks).
        gravity: (3,) gravity acceleration in the world frame [m/s^2].
        source: where the numbers come from.

    Raises:
        ModelError: a mass or inertia that :class:`RigidBody` would refuse (naming the
            body), or arrays of the wrong shape.
    """

    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray = field(default_factory=lambda: np.array(STANDARD_GRAVITY))
    source: str = ""

    def __post_init__(self) -> None:
        mass = np.array(self.mass, dtype=float).reshape(-1)
        n = mass.shape[0]
        if n == 0:
            raise ModelError("an inertia model needs at least one body")
        object.__setattr__(self, "mass", _readonly(mass, (n,), "body masses"))
        if np.any(self.mass < 0) or np.any(self.mass > MAX_MASS):
            raise ModelError(
                f"body masses must be >= 0 and at most {MAX_MASS:g} kg, got {self.mass.tolist()}"
            )
        object.__setattr__(self, "com", _readonly(self.com, (n, 3), "centres of mass"))
        inertia = _readonly(self.inertia, (n, 3, 3), "body inertias")
        if np.abs(inertia).max() > MAX_INERTIA:
            raise ModelError(
                f"body inertias must be at most {MAX_INERTIA:g} kg m^2 in magnitude, "
                f"got {np.abs(inertia).max():g}"
            )
        if not np.allclose(inertia, inertia.transpose(0, 2, 1), atol=1e-12):
            raise ModelError("body inertias must be symmetric 3 x 3 matrices")
        for i in range(n):
            why = physical_inertia_error(inertia[i])
            if why is not None:
                raise ModelError(f"body {i} (joint {i + 1}): {why}")
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "gravity", _readonly(self.gravity, (3,), "gravity"))

    @property
    def n(self) -> int:
        """Number of bodies (one per joint)."""
        return int(self.mass.shape[0])

    def body(self, i: int) -> RigidBody:
        """Body i in joint i's frame."""
        return RigidBody(float(self.mass[i]), self.com[i], self.inertia[i])

    @property
    def total_mass(self) -> float:
        """Mass that the joints move [kg]."""
        return float(self.mass.sum())

    @classmethod
    def from_bodies(
        cls,
        bodies: Sequence[RigidBody],
        *,
        gravity: npt.ArrayLike = STANDARD_GRAVITY,
        source: str = "",
    ) -> Inertia:
        """One body per joint, each in its joint's frame."""
        if not bodies:
            raise ModelError("an inertia model needs at least one body")
        return cls(
            mass=np.array([b.mass for b in bodies]),
            com=np.array([b.com for b in bodies]),
            inertia=np.array([b.inertia for b in bodies]),
            gravity=np.asarray(gravity, dtype=float),
            source=source,
        )

    def with_gravity(self, gravity: npt.ArrayLike) -> Inertia:
        """The same bodies under another gravity vector (world frame) [m/s^2]."""
        return Inertia(self.mass, self.com, self.inertia, np.asarray(gravity, float), self.source)
