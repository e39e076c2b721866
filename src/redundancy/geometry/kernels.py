"""Compiled clearances between link capsules and sphere/capsule obstacles."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)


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

    geo: (L, 7) local capsules [ax, ay, az, bx, by, bz, r] fixed to frame
    geo_frame[l] (-1 = base); obs: (O, 7) world capsules (a sphere has a = b).
    """
    L = geo.shape[0]
    n_obs = obs.shape[0]
    for li in range(L):
        k = geo_frame[li]
        F = base if k < 0 else frames[k]
        a = np.empty(3)
        b = np.empty(3)
        for r in range(3):
            a[r] = F[r, 0] * geo[li, 0] + F[r, 1] * geo[li, 1] + F[r, 2] * geo[li, 2] + F[r, 3]
            b[r] = F[r, 0] * geo[li, 3] + F[r, 1] * geo[li, 4] + F[r, 2] * geo[li, 5] + F[r, 3]
        for oi in range(n_obs):
            oa = obs[oi, 0:3]
            ob = obs[oi, 3:6]
            s, t = segment_params(a, b, oa, ob)
            pa = a + s * (b - a)
            pb = oa + t * (ob - oa)
            d = pa - pb
            dist = math.sqrt(d @ d)
            nrm = d / dist if dist > 1e-15 else np.array([0.0, 0.0, 1.0])
            D[li, oi] = dist - geo[li, 6] - obs[oi, 6]
            for r in range(3):
                PA[li, oi, r] = pa[r] - geo[li, 6] * nrm[r]
                PB[li, oi, r] = pb[r] + obs[oi, 6] * nrm[r]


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
    """(L, 7) local capsules and (L,) frame indices of a robot's link geometry."""
    geo = np.array([[*g.capsule.a, *g.capsule.b, g.capsule.radius] for g in robot.geometry],  # type: ignore[attr-defined]
                   dtype=np.float64).reshape(-1, 7)  # fmt: skip
    frames = np.array([g.frame for g in robot.geometry], dtype=np.int64)  # type: ignore[attr-defined]
    return geo, frames


def pack_obstacles(obstacles: object) -> np.ndarray | None:
    """(O, 7) capsule rows, or None when some obstacle is a box (Python path)."""
    from .shapes import Capsule, Sphere

    rows = []
    for ob in obstacles:  # type: ignore[attr-defined]
        sh = ob.shape
        if isinstance(sh, Sphere):
            c = np.asarray(sh.center).tolist()
            rows.append([*c, *c, sh.radius])
        elif isinstance(sh, Capsule):
            rows.append([*np.asarray(sh.a).tolist(), *np.asarray(sh.b).tolist(), sh.radius])
        else:
            return None
    return np.array(rows, dtype=np.float64).reshape(-1, 7)
