"""Rigid-body dynamics of the chain and the dynamic measures of manipulability.

:class:`Inertia` holds one lumped body per joint (read from a URDF's inertial
elements by :func:`redundancy.models.load_urdf`); the compiled kernels give the
joint-space inertia matrix M(q) (composite rigid body algorithm) and the
gravity torque g(q) (recursive Newton-Euler at rest), on which Yoshikawa's
(1985) dynamic manipulability w_d, its ellipsoid and gradient, and Asada's
(1983) generalized inertia ellipsoid are built.
"""

from ..inertia import STANDARD_GRAVITY, Inertia, RigidBody
from .measures import (
    DynamicAnalysis,
    GeneralizedInertia,
    analyze_dynamics,
    dynamic_ellipsoid,
    dynamic_manipulability,
    dynamic_manipulability_and_gradient,
    dynamic_manipulability_gradient,
    generalized_inertia_ellipsoid,
    gravity_torque,
    mass_matrix,
    massless_joints,
    require_inertia,
    torque_scale,
)

__all__ = [
    "STANDARD_GRAVITY",
    "DynamicAnalysis",
    "GeneralizedInertia",
    "Inertia",
    "RigidBody",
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
