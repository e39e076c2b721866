"""Compiled clearances between link capsules and sphere/capsule obstacles."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..kinematics.layout import Layout

_jit = nb.njit(cache=True, nogil=True)

#: one capsule row of the packed link geometry and obstacles: end points a, b [m] and the
#: radius [m] (a sphere has a = b); the kernels index rows by these fields, not by numbers
CAPSULE_ROW = Layout.of("capsule row", np.float64, {"a": (3,), "b": (3,), "radius": ()})
ROW = CAPSULE_ROW.size(0, 0)  # 7
_A = CAPSULE_ROW["a"].offset(0, 0)
_B = CAPSULE_ROW["b"].offset(0, 0)
_R = CAPSULE_ROW["radius"].index()


@_jit
def _clamp01(x):  # type: ignore[no-untyped-def]
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


@_jit
def segment_params(p1, q1, p2, q2):  # type: ignore[no-untyped-def]
    """Parameters (s, t) of the closest points of segments p1-q1 and p2-q2."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = d1 @ d1
    e = d2 @ d2
    f = d2 @ r
    eps = 1e-18
    if a <= eps and e <= eps:
        return 0.0, 0.0
    if a <= eps:
        return 0.0, _clamp01(f / e)
    c = d1 @ r
    if e <= eps:
        return _clamp01(-c / a), 0.0
    b = d1 @ d2
    denom = a * e - b * b
    s = _clamp01((b * f - c * e) / denom) if denom > 1e-14 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = _clamp01(-c / a)
    elif t > 1.0:
        t = 1.0
        s = _clamp01((b - c) / a)
    return s, t


@_jit
def clearances(frames, base, geo, geo_frame, obs, D, PA, PB):  # type: ignore[no-untyped-def]
    """Signed distance D[l, o] of link capsule l to obstacle o, witnesses PA (link), PB.

    geo: (L, ROW) local capsules (``CAPSULE_ROW``: a, b, radius) fixed to frame
    geo_frame[l] (-1 = base); obs: (O, ROW) world capsules (a sphere has a = b).
    """
    L = geo.shape[0]
    n_obs = obs.shape[0]
    for li in range(L):
        k = geo_frame[li]
        F = base if k < 0 else frames[k]
        a = np.empty(3)
        b = np.empty(3)
        for r in range(3):
            a[r] = (F[r, 0] * geo[li, _A] + F[r, 1] * geo[li, _A + 1] + F[r, 2] * geo[li, _A + 2]
                    + F[r, 3])  # fmt: skip
            b[r] = (F[r, 0] * geo[li, _B] + F[r, 1] * geo[li, _B + 1] + F[r, 2] * geo[li, _B + 2]
                    + F[r, 3])  # fmt: skip
        for oi in range(n_obs):
            oa = obs[oi, _A : _A + 3]
            ob = obs[oi, _B : _B + 3]
            s, t = segment_params(a, b, oa, ob)
            pa = a + s * (b - a)
            pb = oa + t * (ob - oa)
            d = pa - pb
            dist = math.sqrt(d @ d)
            nrm = d / dist if dist > 1e-15 else np.array([0.0, 0.0, 1.0])
            D[li, oi] = dist - geo[li, _R] - obs[oi, _R]
            for r in range(3):
                PA[li, oi, r] = pa[r] - geo[li, _R] * nrm[r]
                PB[li, oi, r] = pb[r] + obs[oi, _R] * nrm[r]


@_jit
def clearance_criterion(frames, J, types, base, geo, geo_frame, obs, influence, xi):  # type: ignore[no-untyped-def]
    """p = -1/2 sum_{d < influence} (influence - d)^2 and its gradient into xi."""
    L = geo.shape[0]
    n_obs = obs.shape[0]
    n = J.shape[1]
    D = np.empty((L, n_obs))
    PA = np.empty((L, n_obs, 3))
    PB = np.empty((L, n_obs, 3))
    clearances(frames, base, geo, geo_frame, obs, D, PA, PB)
    for i in range(n):
        xi[i] = 0.0
    p = 0.0
    for li in range(L):
        k = geo_frame[li]
        for oi in range(n_obs):
            d = D[li, oi]
            if d >= influence:
                continue
            p -= 0.5 * (influence - d) ** 2
            u = PA[li, oi] - PB[li, oi]
            nu = math.sqrt(u @ u)
            if nu < 1e-15:
                continue
            if d < 0.0:
                u = -u
            u = u / nu
            c = influence - d
            pt = PA[li, oi]
            for i in range(min(k + 1, n)):
                if types[i] == 1:
                    g = u[0] * J[0, i] + u[1] * J[1, i] + u[2] * J[2, i]
                else:
                    dx = pt[0] - frames[i, 0, 3]
                    dy = pt[1] - frames[i, 1, 3]
                    dz = pt[2] - frames[i, 2, 3]
                    jx = J[4, i] * dz - J[5, i] * dy
                    jy = J[5, i] * dx - J[3, i] * dz
                    jz = J[3, i] * dy - J[4, i] * dx
                    g = u[0] * jx + u[1] * jy + u[2] * jz
                xi[i] += c * g
    return p


def pack_geometry(robot: object) -> tuple[np.ndarray, np.ndarray]:
    """(L, ROW) local capsules (``CAPSULE_ROW``) and (L,) frame indices of a robot's link
    geometry."""
    geo = np.array([_row(g.capsule.a, g.capsule.b, g.capsule.radius) for g in robot.geometry],  # type: ignore[attr-defined]
                   dtype=np.float64).reshape(-1, ROW)  # fmt: skip
    frames = np.array([g.frame for g in robot.geometry], dtype=np.int64)  # type: ignore[attr-defined]
    return geo, frames


def pack_obstacles(obstacles: object) -> np.ndarray | None:
    """(O, ROW) capsule rows (``CAPSULE_ROW``), or None when some obstacle is a box (Python
    path)."""
    from .shapes import Capsule, Sphere

    rows = []
    for ob in obstacles:  # type: ignore[attr-defined]
        sh = ob.shape
        if isinstance(sh, Sphere):
            rows.append(_row(sh.center, sh.center, sh.radius))
        elif isinstance(sh, Capsule):
            rows.append(_row(sh.a, sh.b, sh.radius))
        else:
            return None
    return np.array(rows, dtype=np.float64).reshape(-1, ROW)


def _row(a: object, b: object, radius: float) -> np.ndarray:
    """One ``CAPSULE_ROW``: end points a, b (3,) [m] and the radius [m]."""
    return CAPSULE_ROW.pack(0, 0, a=np.asarray(a, dtype=float), b=np.asarray(b, dtype=float),
                            radius=float(radius))  # fmt: skip
