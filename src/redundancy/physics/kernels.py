"""The compiled computed-torque step of the MuJoCo plant, and the layout of its buffers.

One call per MuJoCo step computes, on the project's own model, the computed torque

    u   = q_ddot_ref + Kp (q_ref - q) + Kd (q_dot_ref - q_dot)               (1)
    tau = M(q) u + C(q, q_dot) q_dot + g(q)                                  (2)

by the recursive Newton-Euler algorithm (Featherstone 2008, §5.3, here in world
coordinates: spatial vectors about the world origin, as :mod:`redundancy.dynamics.kernels`
writes them). With joint i's world motion subspace S_i, body i's world spatial inertia
I_i and the base accelerating at -a_g (gravity),

    v_i = v_{i-1} + S_i q_dot_i,   a_i = a_{i-1} + S_i u_i + v_i x S_i q_dot_i,
    f_i = I_i a_i + v_i x* I_i v_i,   tau_i = S_i . sum_{k >= i} f_k,        (3)

(v_i, a_i body i's spatial velocity and acceleration, f_i its force), which is (2) in
O(n) without forming M. With the Coriolis term off (``coriolis`` 0 in
:data:`PLANT_FLOATS`), v is left out of the bias terms and (3) gives M(q) u + g(q), the
plant's torque as first built. The torque is then clipped to the
effort limits, and the largest |tau_i| / effort_i before the clip is reported.

Within a control tick of length T (the law's dt) that started at t_k, the reference
of (1) comes from the tick's command q_dot_k and the previous one q_dot_{k-1}. With
``ramp`` 1 (a first-order hold of the law's velocity; s = t - t_k in [0, T]):

    q_dot_ref(s)  = q_dot_{k-1} + (q_dot_k - q_dot_{k-1}) s / T,
    q_ddot_ref(s) = (q_dot_k - q_dot_{k-1}) / T,                             (4)
    q_ref(s)      = q_ref(t_k) + q_dot_{k-1} s + (q_dot_k - q_dot_{k-1}) s^2 / (2 T),

so the reference never moves faster than the larger of the two commands and never
accelerates more than the law's own change per tick (|q_dot_k - q_dot_{k-1}| / T, at
most a_max under the law's acceleration limits). With ``ramp`` 0 (a zero-order hold)
q_dot_ref = q_dot_k, q_ddot_ref = 0 and q_ref(s) = q_ref(t_k) + q_dot_k s: the
reference's velocity jumps at every tick and the PD loop absorbs the jump.

A call from Python into numba costs about 0.1 us plus some 0.03 us per array argument
(numba wraps each one on the way in), so the robot's data (its joint count and joint
types included, as floats), the gains, the tick's state and the work arrays travel in
one flat float buffer declared here, :data:`PLANT_WORK` (it begins with the fixed part
:data:`PLANT_FLOATS`), with the layout machinery of :mod:`redundancy.kinematics.layout`:
nobody spells its offsets.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..dynamics import kernels as DK
from ..kinematics import kernels as KK
from ..kinematics.layout import Layout, at, carve, n

__all__ = [
    "PLANT_FLOATS",
    "PLANT_WORK",
    "begin_tick",
    "computed_torque",
    "end_tick",
    "tick_torque",
]

#: the robot's fixed data and the loop's gains and options
PLANT_FLOATS = Layout.of(
    "plant floats",
    np.float64,
    {
        "n": (),  # the joint count (first, at a fixed offset: every other offset depends on it)
        "types": (n,),  # the chain's joint types (0 revolute, 1 prismatic), as floats
        "parents": (n + 1, 4, 4),  # joint origins in their parents (the chain's)
        "axes": (n, 3),
        "mass": (n,),  # [kg]
        "com": (n, 3),  # [m], link frame
        "inertia": (n, 3, 3),  # [kg m^2] about the COM, link axes
        "gravity": (3,),  # [m/s^2], world
        "kp": (n,),  # [1/s^2]
        "kd": (n,),  # [1/s]
        "effort": (n,),  # [N m or N]; inf: unlimited
        "velocity": (n,),  # velocity limits [rad/s or m/s]; inf: unlimited
        "ramp": (),  # 1: first-order hold of the law's q_dot within a tick (4); 0: zero-order
        "coriolis": (),  # 1: C(q, q_dot) q_dot in (2); 0: M(q) a + g(q) only
    },
)
#: the plant's float buffer: PLANT_FLOATS, then the tick's state and what every step writes
PLANT_WORK = PLANT_FLOATS.extend(
    "plant work",
    {
        "frames": (n + 1, 4, 4),
        "S": (n, 6),  # world motion subspaces
        "f": (n, 6),  # body forces of (3)
        "acc": (n,),  # u of (1)
        "tau": (n,),  # the torque after the clip
        "ratio": (),  # max |tau_i| / effort_i before the clip (0 with no finite effort)
        # the control tick (tick_torque): its length T [s], q_ref(t_k), q_dot_{k-1}, q_dot_k
        "T": (),
        "ref0": (n,),
        "qd0": (n,),
        "qd1": (n,),
        # running figures over the tick steps since the plant started
        "peak_ratio": (),  # max of ratio
        "clipped": (),  # steps with ratio > 1
        "peak_speed": (),  # max |q_dot_i| / limit_i of the true velocity at the steps
        "peak_command": (),  # max |q_dot_k,i| / limit_i of the law's commands
    },
)

_F = {name: PLANT_FLOATS[name].key for name in PLANT_FLOATS.names}
PARENTS, AXES, MASS, COM, INERTIA = _F["parents"], _F["axes"], _F["mass"], _F["com"], _F["inertia"]
GRAVITY, KP, KD, EFFORT, VLIM = _F["gravity"], _F["kp"], _F["kd"], _F["effort"], _F["velocity"]
RAMP, CORIOLIS = PLANT_FLOATS["ramp"].offset.coeffs, PLANT_FLOATS["coriolis"].offset.coeffs
TYPES = PLANT_FLOATS["types"].key
JOINTS = PLANT_FLOATS["n"].offset.coeffs[0]
_W = {name: PLANT_WORK[name].key for name in PLANT_WORK.names}
FRAMES, S_, FB, ACC, TAU = (_W[k] for k in ("frames", "S", "f", "acc", "tau"))
REF0, QD0, QD1 = _W["ref0"], _W["qd0"], _W["qd1"]
RATIO = PLANT_WORK["ratio"].offset.coeffs
PEAK_RATIO = PLANT_WORK["peak_ratio"].offset.coeffs
CLIPPED = PLANT_WORK["clipped"].offset.coeffs
PEAK_SPEED = PLANT_WORK["peak_speed"].offset.coeffs
PEAK_COMMAND = PLANT_WORK["peak_command"].offset.coeffs
TICK = PLANT_WORK["T"].offset.coeffs
WORK_SIZE = PLANT_WORK.total.coeffs

_jit = nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"})


@nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"}, inline="always")
def _momentum(  # type: ignore[no-untyped-def]
    r00, r01, r02, r10, r11, r12, r20, r21, r22, ox, oy, oz, m, b00, b01, b02, b11, b12, b22,
    wx, wy, wz, ux, uy, uz,
):  # fmt: skip
    """I (w, u) for a body of mass m, centre of mass o (world) and inertia Ib about it in
    the frame of world rotation R (rows r..), applied to the motion (w, u) about the world
    origin: with v_c = u + w x o, p = m v_c and n = R Ib R^T w + o x p, the 6-tuple (n, p)
    (the same as :func:`redundancy.dynamics.kernels.inertia_times_motion` of the body's
    world inertia, without forming R Ib R^T)."""
    vx = ux + (wy * oz - wz * oy)
    vy = uy + (wz * ox - wx * oz)
    vz = uz + (wx * oy - wy * ox)
    px = m * vx
    py = m * vy
    pz = m * vz
    a0 = r00 * wx + r10 * wy + r20 * wz  # R^T w
    a1 = r01 * wx + r11 * wy + r21 * wz
    a2 = r02 * wx + r12 * wy + r22 * wz
    l0 = b00 * a0 + b01 * a1 + b02 * a2  # Ib R^T w
    l1 = b01 * a0 + b11 * a1 + b12 * a2
    l2 = b02 * a0 + b12 * a1 + b22 * a2
    return (
        r00 * l0 + r01 * l1 + r02 * l2 + (oy * pz - oz * py),
        r10 * l0 + r11 * l1 + r12 * l2 + (oz * px - ox * pz),
        r20 * l0 + r21 * l1 + r22 * l2 + (ox * py - oy * px),
        px,
        py,
        pz,
    )


@_jit
def _newton_euler(q, v, buf, nj):  # type: ignore[no-untyped-def]
    """(3) into ``buf``'s ``tau`` for the joint accelerations in its ``acc``, clipped to
    the effort limits; returns max |tau_i| / effort_i before the clip."""
    types = carve(buf, TYPES, nj, 0)
    axes = carve(buf, AXES, nj, 0)
    frames = carve(buf, FRAMES, nj, 0)
    S = carve(buf, S_, nj, 0)
    force = carve(buf, FB, nj, 0)
    acc = carve(buf, ACC, nj, 0)
    mass = carve(buf, MASS, nj, 0)
    com = carve(buf, COM, nj, 0)
    inertia = carve(buf, INERTIA, nj, 0)
    gravity = carve(buf, GRAVITY, nj, 0)
    coriolis = buf[at(CORIOLIS, nj, 0)] != 0.0
    KK.forward(q, carve(buf, PARENTS, nj, 0), axes, types, frames)
    DK.motion_subspaces(frames, axes, types, S)
    # body velocity (w, u) and acceleration (b, c), spatial, about the world origin
    wx = wy = wz = ux = uy = uz = 0.0
    bx = by = bz = 0.0
    cx = -gravity[0]
    cy = -gravity[1]
    cz = -gravity[2]
    for i in range(nj):
        s0, s1, s2, s3, s4, s5 = S[i, 0], S[i, 1], S[i, 2], S[i, 3], S[i, 4], S[i, 5]
        ai = acc[i]
        if coriolis:
            qd = v[i]
            # v_i = v_{i-1} + S_i q_dot_i, then a_i += v_i x (S_i q_dot_i)
            wx += s0 * qd
            wy += s1 * qd
            wz += s2 * qd
            ux += s3 * qd
            uy += s4 * qd
            uz += s5 * qd
            m0, m1, m2, m3, m4, m5 = s0 * qd, s1 * qd, s2 * qd, s3 * qd, s4 * qd, s5 * qd
            bx += wy * m2 - wz * m1
            by += wz * m0 - wx * m2
            bz += wx * m1 - wy * m0
            cx += (wy * m5 - wz * m4) + (uy * m2 - uz * m1)
            cy += (wz * m3 - wx * m5) + (uz * m0 - ux * m2)
            cz += (wx * m4 - wy * m3) + (ux * m1 - uy * m0)
        bx += s0 * ai
        by += s1 * ai
        bz += s2 * ai
        cx += s3 * ai
        cy += s4 * ai
        cz += s5 * ai
        F = frames[i]
        Ib = inertia[i]
        m = mass[i]
        r00, r01, r02 = F[0, 0], F[0, 1], F[0, 2]
        r10, r11, r12 = F[1, 0], F[1, 1], F[1, 2]
        r20, r21, r22 = F[2, 0], F[2, 1], F[2, 2]
        lx, ly, lz = com[i, 0], com[i, 1], com[i, 2]
        ox = r00 * lx + r01 * ly + r02 * lz + F[0, 3]  # the centre of mass, world
        oy = r10 * lx + r11 * ly + r12 * lz + F[1, 3]
        oz = r20 * lx + r21 * ly + r22 * lz + F[2, 3]
        b00, b01, b02, b11, b12, b22 = Ib[0, 0], Ib[0, 1], Ib[0, 2], Ib[1, 1], Ib[1, 2], Ib[2, 2]
        f0, f1, f2, f3, f4, f5 = _momentum(
            r00, r01, r02, r10, r11, r12, r20, r21, r22, ox, oy, oz, m,
            b00, b01, b02, b11, b12, b22, bx, by, bz, cx, cy, cz,
        )  # fmt: skip
        if coriolis:  # + v x* (I v) = (w x n + u x f, w x f) for I v = (n, f)
            n0, n1, n2, g0, g1, g2 = _momentum(
                r00, r01, r02, r10, r11, r12, r20, r21, r22, ox, oy, oz, m,
                b00, b01, b02, b11, b12, b22, wx, wy, wz, ux, uy, uz,
            )  # fmt: skip
            f0 += (wy * n2 - wz * n1) + (uy * g2 - uz * g1)
            f1 += (wz * n0 - wx * n2) + (uz * g0 - ux * g2)
            f2 += (wx * n1 - wy * n0) + (ux * g1 - uy * g0)
            f3 += wy * g2 - wz * g1
            f4 += wz * g0 - wx * g2
            f5 += wx * g1 - wy * g0
        force[i, 0] = f0
        force[i, 1] = f1
        force[i, 2] = f2
        force[i, 3] = f3
        force[i, 4] = f4
        force[i, 5] = f5
    effort = carve(buf, EFFORT, nj, 0)
    tau = carve(buf, TAU, nj, 0)
    t0 = t1 = t2 = t3 = t4 = t5 = 0.0
    ratio = 0.0
    for i in range(nj - 1, -1, -1):
        t0 += force[i, 0]
        t1 += force[i, 1]
        t2 += force[i, 2]
        t3 += force[i, 3]
        t4 += force[i, 4]
        t5 += force[i, 5]
        s = S[i, 0] * t0 + S[i, 1] * t1 + S[i, 2] * t2 + S[i, 3] * t3 + S[i, 4] * t4 + S[i, 5] * t5
        lim = effort[i]
        if np.isfinite(lim):
            r = abs(s) / lim
            if r > ratio:
                ratio = r
            s = min(lim, max(-lim, s))
        tau[i] = s
    buf[at(RATIO, nj, 0)] = ratio
    return ratio


@_jit
def computed_torque(q, v, q_ref, qd_ref, qdd_ref, buf):  # type: ignore[no-untyped-def]
    """The clipped computed torque (1)-(2) into ``buf``'s ``tau`` (module docstring).

    Shapes: q, v, q_ref, qd_ref, qdd_ref (n,) [rad, rad/s, rad/s^2 or m, m/s, m/s^2],
    n the joint count written in ``buf``, which has :data:`PLANT_WORK`'s size for n.
    Returns False (and writes nothing) when a size disagrees.
    """
    if buf.shape[0] <= JOINTS:
        return False
    nj = int(buf[JOINTS])
    if (q.shape[0] != nj or v.shape[0] != nj or q_ref.shape[0] != nj
            or qd_ref.shape[0] != nj or qdd_ref.shape[0] != nj
            or buf.shape[0] != at(WORK_SIZE, nj, 0)):  # fmt: skip
        return False
    kp = carve(buf, KP, nj, 0)
    kd = carve(buf, KD, nj, 0)
    acc = carve(buf, ACC, nj, 0)
    for j in range(nj):
        acc[j] = qdd_ref[j] + kp[j] * (q_ref[j] - q[j]) + kd[j] * (qd_ref[j] - v[j])
    _newton_euler(q, v, buf, nj)
    return True


@_jit
def begin_tick(qdot, T, buf):  # type: ignore[no-untyped-def]
    """Start a tick of length T [s] under the law's q_dot_k (n,) [rad/s or m/s]; False
    (nothing written) when q_dot_k is not n finite values or ``buf`` not the layout's size."""
    if buf.shape[0] <= JOINTS:
        return False
    nj = int(buf[JOINTS])
    if qdot.shape[0] != nj or buf.shape[0] != at(WORK_SIZE, nj, 0) or not T > 0.0:
        return False
    for j in range(nj):
        if not np.isfinite(qdot[j]):
            return False
    qd1 = carve(buf, QD1, nj, 0)
    for j in range(nj):
        qd1[j] = qdot[j]
    buf[at(TICK, nj, 0)] = T
    return True


@_jit
def tick_torque(q, v, out, s, buf):  # type: ignore[no-untyped-def]
    """The clipped computed torque (1)-(2) at time s [s] into the tick that
    :func:`begin_tick` started, under its reference (4) (or its zero-order hold), into
    ``out`` (n,) (MuJoCo's ``qfrc_applied``) and ``buf``'s ``tau``. Updates the running figures: the peak
    torque ratio, the count of clipped steps, and the peak |q_dot_i| / limit_i of the
    true velocity v at this step. Sizes are those :func:`begin_tick` checked."""
    nj = int(buf[JOINTS])
    kp = carve(buf, KP, nj, 0)
    kd = carve(buf, KD, nj, 0)
    vlim = carve(buf, VLIM, nj, 0)
    ramp = buf[at(RAMP, nj, 0)] != 0.0
    T = buf[at(TICK, nj, 0)]
    acc = carve(buf, ACC, nj, 0)
    ref0 = carve(buf, REF0, nj, 0)
    qd0 = carve(buf, QD0, nj, 0)
    qd1 = carve(buf, QD1, nj, 0)
    speed = buf[at(PEAK_SPEED, nj, 0)]
    for j in range(nj):
        if ramp:
            d = (qd1[j] - qd0[j]) / T
            qr = ref0[j] + s * (qd0[j] + 0.5 * d * s)
            acc[j] = d + kp[j] * (qr - q[j]) + kd[j] * (qd0[j] + d * s - v[j])
        else:
            qr = ref0[j] + qd1[j] * s
            acc[j] = kp[j] * (qr - q[j]) + kd[j] * (qd1[j] - v[j])
        r = abs(v[j]) / vlim[j]
        if r > speed:
            speed = r
    buf[at(PEAK_SPEED, nj, 0)] = speed
    ratio = _newton_euler(q, v, buf, nj)
    if ratio > buf[at(PEAK_RATIO, nj, 0)]:
        buf[at(PEAK_RATIO, nj, 0)] = ratio
    if ratio > 1.0:
        buf[at(CLIPPED, nj, 0)] += 1.0
    tau = carve(buf, TAU, nj, 0)
    for j in range(nj):
        out[j] = tau[j]


@_jit
def end_tick(buf):  # type: ignore[no-untyped-def]
    """Close the tick of length T: q_ref(t_k + T) of (4) (or of the hold) becomes the
    next tick's start, q_dot_k its previous command, and the command's peak |q_dot_k,i|
    / limit_i goes into ``peak_command``."""
    nj = int(buf[JOINTS])
    ramp = buf[at(RAMP, nj, 0)] != 0.0
    T = buf[at(TICK, nj, 0)]
    vlim = carve(buf, VLIM, nj, 0)
    ref0 = carve(buf, REF0, nj, 0)
    qd0 = carve(buf, QD0, nj, 0)
    qd1 = carve(buf, QD1, nj, 0)
    peak = buf[at(PEAK_COMMAND, nj, 0)]
    for j in range(nj):
        if ramp:
            ref0[j] += 0.5 * T * (qd0[j] + qd1[j])
        else:
            ref0[j] += T * qd1[j]
        qd0[j] = qd1[j]
        r = abs(qd1[j]) / vlim[j]
        if r > peak:
            peak = r
    buf[at(PEAK_COMMAND, nj, 0)] = peak
