"""The ellipsoids the viewer draws at the tool: kinds, colours, shapes and scale lines.

Every kind is drawn from the SVD of a Jacobian block J = U S V' (Yoshikawa
1984, section 2):

- ``velocity``: the tool velocities reached with |q_dot| <= 1, semi-axes
  sigma_i u_i [m/s per rad/s] (eq. 2.3);
- ``force``: the tool forces balanced by joint torques |tau| <= 1, semi-axes
  u_i / sigma_i [N per N m] (the dual ellipsoid, section 2 of the paper);
- ``rotational``: the angular velocities of the tool, from the rotational rows
  of the 6-D Jacobian, semi-axes sigma_i u_i [rad/s per rad/s];
- ``dynamic``: the tool accelerations reached with |tau| <= 1 (Yoshikawa 1985),
  semi-axes sigma_i u_i of J M^-1 [m/s^2 per N m], for models with inertia.

The drawing scale (metres drawn per unit of the ellipsoid's quantity) is fixed
per kind when the viewer starts, so that sizes can be compared between postures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "KINDS",
    "EllipsoidKind",
    "EllipsoidShape",
    "ellipsoid_shape",
    "nice_scale",
    "scale_line",
]


@dataclass(frozen=True)
class EllipsoidKind:
    """One kind of ellipsoid: its name, colour and the units of its semi-axes."""

    name: str
    label: str
    color: tuple[int, int, int]
    unit: str  # the semi-axes' quantity, as "m/s" in "drawn at 0.1 m per m/s"
    per: str  # what one unit of the semi-axes is per, as "rad/s of joint speed"


KINDS: dict[str, EllipsoidKind] = {
    k.name: k
    for k in (
        EllipsoidKind("velocity", "velocity ellipsoid", (235, 110, 0), "m/s",
                      "per rad/s of joint speed"),
        EllipsoidKind("force", "force ellipsoid", (140, 60, 200), "N",
                      "per N m of joint torque"),
        EllipsoidKind("rotational", "rotational ellipsoid", (0, 150, 140), "rad/s",
                      "per rad/s of joint speed"),
        EllipsoidKind("dynamic", "dynamic-manipulability ellipsoid", (200, 30, 90), "m/s²",
                      "per N m of joint torque"),
    )
}  # fmt: skip


@dataclass(frozen=True, eq=False)
class EllipsoidShape:
    """Principal axes of an ellipsoid in the world.

    Attributes:
        R: (3, 3) rotation whose columns are the principal directions (det +1).
        semi_axes: (3,) lengths in the ellipsoid's own unit (0 for a missing axis).
        flat: True when the ellipsoid lies in a plane (a planar arm's ellipse).
    """

    R: np.ndarray
    semi_axes: np.ndarray
    flat: bool


def ellipsoid_shape(J: npt.ArrayLike, kind: str, *, cap: float = 1e3) -> EllipsoidShape:
    """The principal axes of the ``kind`` ellipsoid of the Jacobian block J (k, n), k <= 3.

    For the force kind the semi-axes are 1/sigma_i, capped at ``cap`` where
    sigma_i vanishes (at a singularity that axis is unbounded).
    """
    A = np.asarray(J, dtype=float)
    k = A.shape[0]
    U, S, _ = np.linalg.svd(A, full_matrices=False)
    S = np.abs(S)
    semi = np.zeros(3)
    if kind == "force":
        semi[: S.size] = np.where(1.0 / cap < S, 1.0 / np.maximum(S, 1e-300), cap)
    else:
        semi[: S.size] = S
    R = np.eye(3)
    R[:k, : U.shape[1]] = U
    if k < 3 or U.shape[1] < 3:  # complete the frame with the cross product
        if U.shape[1] < 2:
            a = R[:, 0]
            b = np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])
            R[:, 1] = b / np.linalg.norm(b)
        R[:, 2] = np.cross(R[:, 0], R[:, 1])
        if R[2, 2] < 0:  # the plane's normal towards +z, where a planar arm is seen from
            R[:, 1:] = -R[:, 1:]
    elif np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    return EllipsoidShape(R, semi, flat=k < 3)


def nice_scale(length: float, size: float) -> float:
    """A round drawing scale (1, 2 or 5 times a power of ten) that draws ``size`` at
    about ``length`` metres or a little less."""
    if not (size > 0 and math.isfinite(size)):
        return 1.0
    raw = length / size
    p = 10.0 ** math.floor(math.log10(raw))
    for m in (5.0, 2.0, 1.0):
        if m * p <= raw:
            return m * p
    return p


def scale_line(kind: EllipsoidKind, scale: float) -> str:
    """The panel's scale line, e.g. "drawn at 0.1 m per m/s"."""
    return f"drawn at {scale:g} m per {kind.unit}"
