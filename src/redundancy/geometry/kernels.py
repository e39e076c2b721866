"""Compiled clearances between link capsules and sphere/capsule obstacles."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..kinematics.layout import Layout

_jit = nb.njit(cache=True, nogil=True, fastmath=False)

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


@_jit
def _point_box(px, py, pz, R, h, c, out):  # type: ignore[no-untyped-def]
    """Signed distance of a point to a box (R (3, 3) axes, h (3,) half extents, c (3,)
    centre) and the nearest point of the box surface into out (3,)."""
    lx = R[0, 0] * (px - c[0]) + R[1, 0] * (py - c[1]) + R[2, 0] * (pz - c[2])
    ly = R[0, 1] * (px - c[0]) + R[1, 1] * (py - c[1]) + R[2, 1] * (pz - c[2])
    lz = R[0, 2] * (px - c[0]) + R[1, 2] * (py - c[1]) + R[2, 2] * (pz - c[2])
    loc = (lx, ly, lz)
    near = np.empty(3)
    outside = False
    for k in range(3):
        v = loc[k]
        if v > h[k]:
            near[k] = h[k]
            outside = True
        elif v < -h[k]:
            near[k] = -h[k]
            outside = True
        else:
            near[k] = v
    if outside:
        d = math.sqrt((lx - near[0]) ** 2 + (ly - near[1]) ** 2 + (lz - near[2]) ** 2)
    else:
        kk = 0
        best = abs(lx) - h[0]
        for k in range(1, 3):
            e = abs(loc[k]) - h[k]
            if e > best:
                best = e
                kk = k
        near[0], near[1], near[2] = lx, ly, lz
        near[kk] = -h[kk] if loc[kk] < 0 else h[kk]
        d = best
    for r in range(3):
        out[r] = R[r, 0] * near[0] + R[r, 1] * near[1] + R[r, 2] * near[2] + c[r]
    return d


@_jit
def _segment_hits_box(p, q, R, h, c):  # type: ignore[no-untyped-def]
    t0 = 0.0
    t1 = 1.0
    for k in range(3):
        a = R[0, k] * (p[0] - c[0]) + R[1, k] * (p[1] - c[1]) + R[2, k] * (p[2] - c[2])
        d = R[0, k] * (q[0] - p[0]) + R[1, k] * (q[1] - p[1]) + R[2, k] * (q[2] - p[2])
        if abs(d) < 1e-300:
            if abs(a) > h[k]:
                return False
            continue
        u = (-h[k] - a) / d
        v = (h[k] - a) / d
        if u > v:
            u, v = v, u
        t0 = max(t0, u)
        t1 = min(t1, v)
        if t0 > t1:
            return False
    return True


@_jit
def capsule_box(p, q, r, R, h, c, pa, pb):  # type: ignore[no-untyped-def]
    """Signed distance of the capsule (segment p-q (3,), radius r) to a box (axes R
    (3, 3), half extents h (3,), centre c (3,)), witnesses into pa (capsule), pb (box).

    Outside: the point-box distance minimised along the segment (convex: golden
    section); core segment inside: the separating-axis penetration depth."""
    tmp = np.empty(3)
    if not _segment_hits_box(p, q, R, h, c):
        dx, dy, dz = q[0] - p[0], q[1] - p[1], q[2] - p[2]
        g = (math.sqrt(5.0) - 1.0) / 2.0
        lo, hi = 0.0, 1.0
        x1 = hi - g * (hi - lo)
        x2 = lo + g * (hi - lo)
        f1 = _point_box(p[0] + x1 * dx, p[1] + x1 * dy, p[2] + x1 * dz, R, h, c, tmp)
        f2 = _point_box(p[0] + x2 * dx, p[1] + x2 * dy, p[2] + x2 * dz, R, h, c, tmp)
        for _ in range(80):
            if f1 <= f2:
                hi, x2, f2 = x2, x1, f1
                x1 = hi - g * (hi - lo)
                f1 = _point_box(p[0] + x1 * dx, p[1] + x1 * dy, p[2] + x1 * dz, R, h, c, tmp)
            else:
                lo, x1, f1 = x1, x2, f2
                x2 = lo + g * (hi - lo)
                f2 = _point_box(p[0] + x2 * dx, p[1] + x2 * dy, p[2] + x2 * dz, R, h, c, tmp)
        tb = 0.0
        fb = _point_box(p[0], p[1], p[2], R, h, c, tmp)
        for t in (1.0, 0.5 * (lo + hi)):
            f = _point_box(p[0] + t * dx, p[1] + t * dy, p[2] + t * dz, R, h, c, tmp)
            if f < fb:
                fb = f
                tb = t
        s = np.empty(3)
        s[0], s[1], s[2] = p[0] + tb * dx, p[1] + tb * dy, p[2] + tb * dz
        d = _point_box(s[0], s[1], s[2], R, h, c, pb)
        for k in range(3):
            nk = (s[k] - pb[k]) / d if d > 0.0 else 0.0
            pa[k] = s[k] - r * nk
        return d - r
    seg = q - p
    ls = math.sqrt(seg @ seg)
    axes = np.empty((6, 3))
    edge = np.empty(6, dtype=np.int64)  # -1: a face normal; k: seg x (box axis k)
    na = 0
    for k in range(3):
        axes[na] = R[:, k]
        edge[na] = -1
        na += 1
    for k in range(3):
        cr = np.cross(seg, R[:, k])
        nrm = math.sqrt(cr @ cr)
        if nrm > 1e-9 * max(ls, 1e-300):
            axes[na] = cr / nrm
            edge[na] = k
            na += 1
    best_depth = np.inf
    best = axes[0].copy()
    best_edge = -1
    for i in range(na):
        u = axes[i]
        rb = 0.0
        for k in range(3):
            rb += h[k] * abs(R[0, k] * u[0] + R[1, k] * u[1] + R[2, k] * u[2])
        cb = c @ u
        sp = p @ u
        sq = q @ u
        up = cb + rb - min(sp, sq)
        down = max(sp, sq) - (cb - rb)
        if up <= down:
            depth, sign = up, 1.0
        else:
            depth, sign = down, -1.0
        if depth < best_depth:
            best_depth = depth
            best = sign * u
            best_edge = edge[i]
    if best_edge < 0:
        # a face of the box: the segment's end deepest along the push direction
        s = p if p @ best <= q @ best else q
    else:
        # an edge of the box (along axis best_edge) against the segment: the witness is
        # the segment's point nearest that edge (their common normal is the push axis),
        # so that the witnesses' rate is the depth's rate
        k = best_edge
        e0 = c.copy()
        for j in range(3):
            if j != k:
                sj = (
                    1.0
                    if (R[0, j] * best[0] + R[1, j] * best[1] + R[2, j] * best[2]) >= 0.0
                    else -1.0
                )
                e0 += sj * h[j] * R[:, j]
        e1 = e0 + h[k] * R[:, k]
        e0 = e0 - h[k] * R[:, k]
        sp_, _ = segment_params(p, q, e0, e1)
        s = p + sp_ * (q - p)
    for k in range(3):
        pa[k] = s[k] - r * best[k]
        pb[k] = s[k] + best_depth * best[k]
    return -(best_depth + r)
