"""Batch joint-space inertia M(q) computed on blocks of configurations at once (numba).

The composite rigid body algorithm of :mod:`.kernels` (world-frame spatial
vectors, M_ij = S_j . I^c_i S_i for j <= i), rearranged so that the compiler
turns it into SIMD code: ``LANES`` configurations are processed side by side,
every quantity held as a row of ``LANES`` numbers in one work buffer, every
inner loop running over the lanes with the same arithmetic in each. Loops
that compute read and write rows at fixed offsets of the buffer; the
per-joint rows are copied in and out by plain copy loops. Sine and cosine
are evaluated by a branch-free polynomial (:func:`sin_cos`) that vectorizes.

Two preparations, done once per model by :func:`pack_bodies`, keep the
kernel short:

* each joint's frame is turned about a constant rotation T_i (T_i e_z =
  axis_i) so that every joint moves along or about its local z axis; the
  fixed transforms become T_{i-1}^T P_i T_i, and the bodies T_i^T c and
  T_i^T I T_i (the world frames of the joints change, their origins, axes
  and bodies in the world do not, so M(q) is the same up to rounding);
* the fixed transforms and bodies are packed in one float array per joint
  (a :data:`JOINT_PACK` row).

The packed rows and the rows of the work buffer are declared once, as layouts
(:data:`JOINT_PACK`, :data:`BODY_ROWS`, :data:`WORK_ROWS`); the kernel reads them
by those fields' offsets, compile-time constants, never by a spelled number.

The result equals :func:`.kernels.crba` to rounding (about 1e-16 relative;
tests assert 1e-12 absolute on example-robot-data arms and random chains).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..kinematics import layout as LY
from ..kinematics.layout import Layout, at
from .kernels import body_in_world, inertia_times_motion

#: configurations processed side by side (a multiple of the SIMD width)
LANES = 16

#: one joint's packed data (:func:`pack_bodies`), a row of ``packed``, in the joint frames
#: turned so that every joint moves along or about its local z
JOINT_PACK = Layout.of(
    "blocked joint",
    np.float64,
    {
        "rotation": (3, 3),  # fixed rotation T_{i-1}^T P_i T_i, row-major
        "translation": (3,),  # fixed translation T_{i-1}^T p_i [m]
        "revolute": (),  # 1 revolute, 0 prismatic
        "mass": (),  # [kg]
        "com": (3,),  # centre of mass T_i^T c [m]
        "inertia": (6,),  # T_i^T I T_i about the centre of mass [kg m^2]: xx, xy, xz, yy, yz, zz
    },
)
#: entries of a JOINT_PACK row (the width of ``packed``)
PACK = JOINT_PACK.size(0, 0)

#: one body's rows in the work buffer, the current joint's and each joint's record (sizes
#: in rows of ``LANES`` floats): its motion subspace S, its first moment h = m c [kg m]
#: and its inertia about the world origin [kg m^2] (xx, xy, xz, yy, yz, zz)
BODY_ROWS = Layout.of("blocked body rows", np.float64, {"S": (6,), "h": (3,), "I_o": (6,)})
#: the work buffer's rows (each ``LANES`` long): the fixed ones, then a BODY_ROWS record
#: per joint, then M (n * n rows); :func:`work_size` floats in all
WORK_ROWS = Layout.of(
    "blocked work rows",
    np.float64,
    {
        "R": (3, 3),  # joint rotation, row-major
        "o": (3,),  # joint origin [m]
        "F": (6,),  # I^c_i S_i
        "acc_h": (3,),  # the composite's first moment h [kg m] ...
        "acc_I_o": (6,),  # ... and inertia about the origin (xx, xy, xz, yy, yz, zz)
        # this joint's body: the fields of BODY_ROWS, in its order
        **{f"cur_{f.name}": f.shape for f in BODY_ROWS.fields},
        "x": (),  # joint value
        "cos": (),  # cos and sin of joint values beyond BIG_ANGLE (math.cos, math.sin)
        "sin": (),
        "records": (LY.n, BODY_ROWS.total),  # per joint: its BODY_ROWS, as cur_*
        "M": (LY.n, LY.n),
    },
)

# the fields as the kernel's compile-time constants: entry k of field F is F + k
_P_ROT = JOINT_PACK["rotation"].offset(0, 0)
_P_T = JOINT_PACK["translation"].offset(0, 0)
_P_REV = JOINT_PACK["revolute"].index()
_P_MASS = JOINT_PACK["mass"].index()
_P_COM = JOINT_PACK["com"].offset(0, 0)
_P_I = JOINT_PACK["inertia"].offset(0, 0)
_R = WORK_ROWS["R"].offset(0, 0)
_O = WORK_ROWS["o"].offset(0, 0)
_F = WORK_ROWS["F"].offset(0, 0)
_ACC_H = WORK_ROWS["acc_h"].offset(0, 0)
_ACC_I = WORK_ROWS["acc_I_o"].offset(0, 0)
_ACC = _ACC_H  # the composite's rows, _ACC_ROWS of them
_ACC_ROWS = WORK_ROWS["acc_h"].size(0, 0) + WORK_ROWS["acc_I_o"].size(0, 0)
_CUR_S = WORK_ROWS["cur_S"].offset(0, 0)
_CUR_H = WORK_ROWS["cur_h"].offset(0, 0)
_CUR_I = WORK_ROWS["cur_I_o"].offset(0, 0)
_CUR = _CUR_S  # this joint's BODY_ROWS record
_X = WORK_ROWS["x"].index()
_COS = WORK_ROWS["cos"].index()
_SIN = WORK_ROWS["sin"].index()
_FIXED = WORK_ROWS["records"].offset(0, 0)  # the first joint's record
_REC = BODY_ROWS.size(0, 0)  # rows of a record
_REC_S = BODY_ROWS["S"].offset(0, 0)  # S's rows in a record
_M_ROWS = WORK_ROWS["M"].offset.coeffs  # where M begins, in n (kinematics.layout.at)
_WORK_ROWS = WORK_ROWS.total.coeffs

#: |q| above which sin_cos's argument reduction is not exact enough; such
#: joint values go to math.sin / math.cos
BIG_ANGLE = 1.0e5

_PIO2_HI = 1.57079632673412561417e00  # pi/2, first 33 bits (fdlibm pio2_1)
_PIO2_LO = 6.07710050650619224932e-11  # pi/2 - _PIO2_HI (fdlibm pio2_1t)
_S1 = -1.66666666666666324348e-01  # fdlibm __kernel_sin
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02  # fdlibm __kernel_cos
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@nb.njit(cache=True, nogil=True, fastmath={"contract"}, inline="always")
def sin_cos(x):  # type: ignore[no-untyped-def]
    """(sin x, cos x) without branches, within 2 ulp of math.sin / math.cos for
    |x| <= ``BIG_ANGLE`` (Cody-Waite reduction to [-pi/4, pi/4], fdlibm's
    polynomials). Compiled without reassociation, which would undo the reduction."""
    k = np.floor(x * 0.63661977236758134308 + 0.5)  # nearest multiple of pi/2 (a float)
    y = (x - k * _PIO2_HI) - k * _PIO2_LO
    z = y * y
    s = y + y * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    r = z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + r)
    # quadrant k mod 4: sin x = s, c, -s, -c and cos x = c, -s, -c, s; one comparison
    # per choice (no branches, so that loops over x vectorize)
    quadrant = k - 4.0 * np.floor(k * 0.25)  # 0, 1, 2, 3
    odd = quadrant - 2.0 * np.floor(quadrant * 0.5) == 1.0
    sa = c if odd else s
    ca = s if odd else c
    sn = -sa if quadrant >= 2.0 else sa
    cs = -ca if abs(quadrant - 1.5) < 1.0 else ca
    return sn, cs


def pack_bodies(
    parents: np.ndarray,
    axes: np.ndarray,
    types: np.ndarray,
    mass: np.ndarray,
    com: np.ndarray,
    inertia: np.ndarray,
) -> np.ndarray:
    """(n, PACK) per-joint data of :func:`batch_mass_matrix_blocked`, one :data:`JOINT_PACK`
    row per joint, joint frames turned so that every axis is local z. Arrays as
    :mod:`.kernels` takes them."""
    n = axes.shape[0]
    packed = np.empty((n, PACK))
    T_prev = np.eye(3)
    for i in range(n):
        k = axes[i] / np.linalg.norm(axes[i])
        T = _frame_with_z(k)
        P = np.asarray(parents[i], dtype=float)
        Ib = np.asarray(inertia[i], dtype=float)
        Ib = np.triu(Ib) + np.triu(Ib, 1).T  # the upper triangle, as kernels.composite_inertias
        Ib = T.T @ Ib @ T
        row = JOINT_PACK.views(packed[i], 0, 0)
        row["rotation"][:] = T_prev.T @ P[:3, :3] @ T
        row["translation"][:] = T_prev.T @ P[:3, 3]
        row["revolute"][0] = 0.0 if types[i] == 1 else 1.0
        row["mass"][0] = mass[i]
        row["com"][:] = T.T @ com[i]
        row["inertia"][:] = Ib[0, 0], Ib[0, 1], Ib[0, 2], Ib[1, 1], Ib[1, 2], Ib[2, 2]
        T_prev = T
    return packed


def _frame_with_z(k: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) whose third column is the unit vector k: the identity for
    k = e_z, a signed permutation for the other coordinate axes."""
    if k[2] == 1.0:
        return np.eye(3)
    # u: the coordinate axis least aligned with k, made orthogonal to it
    e = np.zeros(3)
    e[int(np.argmin(np.abs(k)))] = 1.0
    u = e - (e @ k) * k
    u /= np.linalg.norm(u)
    return np.column_stack([u, np.cross(k, u), k])


@nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"})
def _block(Q, k0, count, packed, W, out):  # type: ignore[no-untyped-def]
    """M(q) of the configurations Q[k0 : k0 + count] (count <= LANES) into ``out``
    (count, n * n), the rows of M_out that hold them.

    Rows of W sit at offsets fixed at compile time (multiples of LANES), so the
    compiler sees that the lane loops do not overlap; the lane loops run to
    ``lanes``, a number it does not know, so that it vectorizes them instead of
    unrolling them (unused lanes hold q = 0 and are not written out)."""
    n = packed.shape[0]
    L = LANES
    lanes = max(count, 1) if Q.shape[0] < L else L  # = L but for tiny batches
    MB = at(_M_ROWS, n, 0) * L  # M (n * n rows)
    for ln in range(L):
        W[_R * L + ln] = 1.0
        W[(_R + 1) * L + ln] = 0.0
        W[(_R + 2) * L + ln] = 0.0
        W[(_R + 3) * L + ln] = 0.0
        W[(_R + 4) * L + ln] = 1.0
        W[(_R + 5) * L + ln] = 0.0
        W[(_R + 6) * L + ln] = 0.0
        W[(_R + 7) * L + ln] = 0.0
        W[(_R + 8) * L + ln] = 1.0
        W[_O * L + ln] = 0.0
        W[(_O + 1) * L + ln] = 0.0
        W[(_O + 2) * L + ln] = 0.0
    # forward: joint frames, motion subspaces, bodies in the world
    for i in range(n):
        P = packed[i]
        p00 = P[_P_ROT]
        p01 = P[_P_ROT + 1]
        p02 = P[_P_ROT + 2]
        p10 = P[_P_ROT + 3]
        p11 = P[_P_ROT + 4]
        p12 = P[_P_ROT + 5]
        p20 = P[_P_ROT + 6]
        p21 = P[_P_ROT + 7]
        p22 = P[_P_ROT + 8]
        t0 = P[_P_T]
        t1 = P[_P_T + 1]
        t2 = P[_P_T + 2]
        a = P[_P_REV]
        b = 1.0 - a
        m = P[_P_MASS]
        l0 = P[_P_COM]
        l1 = P[_P_COM + 1]
        l2 = P[_P_COM + 2]
        b00 = P[_P_I]
        b01 = P[_P_I + 1]
        b02 = P[_P_I + 2]
        b11 = P[_P_I + 3]
        b12 = P[_P_I + 4]
        b22 = P[_P_I + 5]
        big = False
        for ln in range(L):
            x = Q[k0 + ln, i] if ln < count else 0.0
            W[_X * L + ln] = x
            big = big or abs(x) > BIG_ANGLE
        if big:  # rare: exact sin and cos for the lanes sin_cos cannot take
            for ln in range(L):
                x = W[_X * L + ln]
                W[_COS * L + ln] = math.cos(x)
                W[_SIN * L + ln] = math.sin(x)
        for ln in range(lanes):
            x = W[_X * L + ln]
            s, c = sin_cos(x)
            big_c = W[_COS * L + ln]
            big_s = W[_SIN * L + ln]
            if abs(x) > BIG_ANGLE:
                c = big_c
                s = big_s
            # revolute (a = 1): rotation c, s about z; prismatic (a = 0): displacement d
            c = a * c + b
            s = a * s
            d = b * x
            r00 = W[_R * L + ln]
            r01 = W[(_R + 1) * L + ln]
            r02 = W[(_R + 2) * L + ln]
            r10 = W[(_R + 3) * L + ln]
            r11 = W[(_R + 4) * L + ln]
            r12 = W[(_R + 5) * L + ln]
            r20 = W[(_R + 6) * L + ln]
            r21 = W[(_R + 7) * L + ln]
            r22 = W[(_R + 8) * L + ln]
            # A = R P (before the joint's motion); then R <- A Rz(q), o <- R t + o + d z
            a00 = r00 * p00 + r01 * p10 + r02 * p20
            a01 = r00 * p01 + r01 * p11 + r02 * p21
            z0 = r00 * p02 + r01 * p12 + r02 * p22
            a10 = r10 * p00 + r11 * p10 + r12 * p20
            a11 = r10 * p01 + r11 * p11 + r12 * p21
            z1 = r10 * p02 + r11 * p12 + r12 * p22
            a20 = r20 * p00 + r21 * p10 + r22 * p20
            a21 = r20 * p01 + r21 * p11 + r22 * p21
            z2 = r20 * p02 + r21 * p12 + r22 * p22
            o0 = r00 * t0 + r01 * t1 + r02 * t2 + W[_O * L + ln] + d * z0
            o1 = r10 * t0 + r11 * t1 + r12 * t2 + W[(_O + 1) * L + ln] + d * z1
            o2 = r20 * t0 + r21 * t1 + r22 * t2 + W[(_O + 2) * L + ln] + d * z2
            x0 = c * a00 + s * a01
            y0 = c * a01 - s * a00
            x1 = c * a10 + s * a11
            y1 = c * a11 - s * a10
            x2 = c * a20 + s * a21
            y2 = c * a21 - s * a20
            W[_R * L + ln] = x0
            W[(_R + 1) * L + ln] = y0
            W[(_R + 2) * L + ln] = z0
            W[(_R + 3) * L + ln] = x1
            W[(_R + 4) * L + ln] = y1
            W[(_R + 5) * L + ln] = z1
            W[(_R + 6) * L + ln] = x2
            W[(_R + 7) * L + ln] = y2
            W[(_R + 8) * L + ln] = z2
            W[_O * L + ln] = o0
            W[(_O + 1) * L + ln] = o1
            W[(_O + 2) * L + ln] = o2
            # S = (z, o x z) revolute, (0, z) prismatic
            W[_CUR_S * L + ln] = a * z0
            W[(_CUR_S + 1) * L + ln] = a * z1
            W[(_CUR_S + 2) * L + ln] = a * z2
            W[(_CUR_S + 3) * L + ln] = a * (o1 * z2 - o2 * z1) + b * z0
            W[(_CUR_S + 4) * L + ln] = a * (o2 * z0 - o0 * z2) + b * z1
            W[(_CUR_S + 5) * L + ln] = a * (o0 * z1 - o1 * z0) + b * z2
            # the body: h = m c and its inertia about the world origin
            hx, hy, hz, i00, i01, i02, i11, i12, i22 = body_in_world(
                x0, y0, z0, x1, y1, z1, x2, y2, z2, o0, o1, o2,
                m, l0, l1, l2, b00, b01, b02, b11, b12, b22,
            )  # fmt: skip
            W[_CUR_H * L + ln] = hx
            W[(_CUR_H + 1) * L + ln] = hy
            W[(_CUR_H + 2) * L + ln] = hz
            W[_CUR_I * L + ln] = i00
            W[(_CUR_I + 1) * L + ln] = i01
            W[(_CUR_I + 2) * L + ln] = i02
            W[(_CUR_I + 3) * L + ln] = i11
            W[(_CUR_I + 4) * L + ln] = i12
            W[(_CUR_I + 5) * L + ln] = i22
        rec = W[(_FIXED + i * _REC) * L : (_FIXED + i * _REC + _REC) * L]
        for e in range(_REC * L):
            rec[e] = W[_CUR * L + e]
    # backward: composite inertias, F_i = I^c_i S_i, M_ij = S_j . F_i
    for e in range(_ACC_ROWS * L):
        W[_ACC * L + e] = 0.0
    mc = 0.0
    for i in range(n - 1, -1, -1):
        mc += packed[i, _P_MASS]
        rec = W[(_FIXED + i * _REC) * L : (_FIXED + i * _REC + _REC) * L]
        for e in range(_REC * L):
            W[_CUR * L + e] = rec[e]
        for ln in range(lanes):
            hx = W[_ACC_H * L + ln] + W[_CUR_H * L + ln]
            hy = W[(_ACC_H + 1) * L + ln] + W[(_CUR_H + 1) * L + ln]
            hz = W[(_ACC_H + 2) * L + ln] + W[(_CUR_H + 2) * L + ln]
            i00 = W[_ACC_I * L + ln] + W[_CUR_I * L + ln]
            i01 = W[(_ACC_I + 1) * L + ln] + W[(_CUR_I + 1) * L + ln]
            i02 = W[(_ACC_I + 2) * L + ln] + W[(_CUR_I + 2) * L + ln]
            i11 = W[(_ACC_I + 3) * L + ln] + W[(_CUR_I + 3) * L + ln]
            i12 = W[(_ACC_I + 4) * L + ln] + W[(_CUR_I + 4) * L + ln]
            i22 = W[(_ACC_I + 5) * L + ln] + W[(_CUR_I + 5) * L + ln]
            W[_ACC_H * L + ln] = hx
            W[(_ACC_H + 1) * L + ln] = hy
            W[(_ACC_H + 2) * L + ln] = hz
            W[_ACC_I * L + ln] = i00
            W[(_ACC_I + 1) * L + ln] = i01
            W[(_ACC_I + 2) * L + ln] = i02
            W[(_ACC_I + 3) * L + ln] = i11
            W[(_ACC_I + 4) * L + ln] = i12
            W[(_ACC_I + 5) * L + ln] = i22
            f0, f1, f2, f3, f4, f5 = inertia_times_motion(
                mc, hx, hy, hz, i00, i01, i02, i11, i12, i22,
                W[_CUR_S * L + ln], W[(_CUR_S + 1) * L + ln], W[(_CUR_S + 2) * L + ln],
                W[(_CUR_S + 3) * L + ln], W[(_CUR_S + 4) * L + ln], W[(_CUR_S + 5) * L + ln],
            )  # fmt: skip
            W[_F * L + ln] = f0
            W[(_F + 1) * L + ln] = f1
            W[(_F + 2) * L + ln] = f2
            W[(_F + 3) * L + ln] = f3
            W[(_F + 4) * L + ln] = f4
            W[(_F + 5) * L + ln] = f5
        for j in range(i + 1):
            sj = W[(_FIXED + j * _REC) * L : (_FIXED + j * _REC + _REC) * L]  # j's record
            mij = W[MB + (i * n + j) * L : MB + (i * n + j) * L + L]
            mji = W[MB + (j * n + i) * L : MB + (j * n + i) * L + L]
            for ln in range(lanes):
                v = (
                    sj[_REC_S * L + ln] * W[_F * L + ln]
                    + sj[(_REC_S + 1) * L + ln] * W[(_F + 1) * L + ln]
                    + sj[(_REC_S + 2) * L + ln] * W[(_F + 2) * L + ln]
                    + sj[(_REC_S + 3) * L + ln] * W[(_F + 3) * L + ln]
                    + sj[(_REC_S + 4) * L + ln] * W[(_F + 4) * L + ln]
                    + sj[(_REC_S + 5) * L + ln] * W[(_F + 5) * L + ln]
                )
                mij[ln] = v
                mji[ln] = v
    # out[ln, e] = M of lane ln, entry e: a transpose, the lanes of an entry side by side
    mb = W[MB : MB + n * n * L]
    for ln in range(count):
        for e in range(n * n):
            out[ln, e] = mb[e * L + ln]


@nb.njit(cache=True, nogil=True, fastmath=False)
def work_size(n):  # type: ignore[no-untyped-def]
    """Length of the work buffer of the kernels for n joints."""
    return at(_WORK_ROWS, n, 0) * LANES


@nb.njit(cache=True, nogil=True, fastmath=False)
def mass_matrix_blocks(Q, start, stop, packed, W, flat):  # type: ignore[no-untyped-def]
    """M(q) of Q[start:stop] into ``flat`` (N, n * n), block by block; ``start`` a
    multiple of ``LANES``, ``W`` a work buffer of :func:`work_size` (n)."""
    for k0 in range(start, stop, LANES):
        count = min(LANES, stop - k0)
        _block(Q, k0, count, packed, W, flat[k0 : k0 + count])


@nb.njit(cache=True, nogil=True, fastmath=False)
def batch_mass_matrix_serial(Q, packed, M_out):  # type: ignore[no-untyped-def]
    """M(q) (N, n, n) for every row of Q (N, n) in the calling thread."""
    N, n = Q.shape
    mass_matrix_blocks(Q, 0, N, packed, np.empty(work_size(n)), M_out.reshape((N, n * n)))


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_mass_matrix_parallel(Q, packed, M_out, nthreads):  # type: ignore[no-untyped-def]
    """M(q) (N, n, n) for every row of Q (N, n), one contiguous run of blocks per thread."""
    N, n = Q.shape
    blocks = (N + LANES - 1) // LANES
    per = ((blocks + nthreads - 1) // nthreads) * LANES
    flat = M_out.reshape((N, n * n))
    for t in nb.prange(nthreads):
        mass_matrix_blocks(Q, t * per, min(N, (t + 1) * per), packed, np.empty(work_size(n)), flat)


def batch_mass_matrix_blocked(
    Q: np.ndarray, packed: np.ndarray, M_out: np.ndarray, nthreads: int
) -> None:
    """M(q) (N, n, n) into M_out for every row of Q (N, n), ``packed`` from
    :func:`pack_bodies`, on ``nthreads`` threads (1: no thread pool at all, which on
    a busy machine saves waiting for a second core)."""
    if nthreads <= 1 or Q.shape[0] <= LANES:
        batch_mass_matrix_serial(Q, packed, M_out)
    else:
        batch_mass_matrix_parallel(Q, packed, M_out, nthreads)
