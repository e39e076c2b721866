"""Hostile URDF chains for the hardening tests (issue 26): a serial arm whose links'
masses and inertia tensors are given one by one."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

#: joint axes of a 6R arm (waist, shoulder, elbow, three wrist axes), repeated for longer arms
AXES = ("0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0", "1 0 0")


def chain_urdf(
    path: Path,
    masses: Sequence[float | str],
    inertias: Sequence[tuple[float | str, ...]] | None = None,
    *,
    length: float = 0.3,
    name: str = "hostile",
) -> Path:
    """Write an arm of ``len(masses)`` revolute joints to ``path``: link k (driven by
    joint j{k}) has mass ``masses[k-1]`` [kg] at (length/2, 0, 0) and the inertia
    (ixx, iyy, izz[, ixy, ixz, iyz]) ``inertias[k-1]`` [kg m^2] (default: that of a
    rod, m l^2 / 12 about y and z). Numbers may be strings, written as given."""
    n = len(masses)
    parts = [f'<robot name="{name}"><link name="base"/>']
    for k in range(1, n + 1):
        m = masses[k - 1]
        if inertias is None:
            rod = float(m) * length**2 / 12
            ixx, iyy, izz, ixy, ixz, iyz = 1e-3 * rod, rod, rod, 0, 0, 0
        else:
            t = (*inertias[k - 1], 0, 0, 0)
            ixx, iyy, izz, ixy, ixz, iyz = t[:6]
        parts.append(
            f'<link name="l{k}"><inertial><origin xyz="{length / 2} 0 0"/>'
            f'<mass value="{m}"/><inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" '
            f'ixy="{ixy}" ixz="{ixz}" iyz="{iyz}"/></inertial></link>'
        )
        parent = "base" if k == 1 else f"l{k - 1}"
        origin = "0 0 0.1" if k == 1 else f"{length} 0 0"
        parts.append(
            f'<joint name="j{k}" type="revolute"><parent link="{parent}"/>'
            f'<child link="l{k}"/><origin xyz="{origin}"/><axis xyz="{AXES[(k - 1) % 6]}"/>'
            '<limit lower="-3" upper="3" effort="100" velocity="2"/></joint>'
        )
    parts.append('<link name="tip"/><joint name="to_tip" type="fixed">'
                 f'<parent link="l{n}"/><child link="tip"/><origin xyz="{length} 0 0"/>'
                 "</joint></robot>")  # fmt: skip
    path.write_text("".join(parts))
    return path
