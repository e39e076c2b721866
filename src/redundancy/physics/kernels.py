"""The compiled computed-torque step of the MuJoCo plant, and the layout of its buffers.

One call per MuJoCo step computes, on the project's own model,

    tau = M(q) (Kp (q_ref - q) + Kd (q_dot_ref - q_dot)) + g(q),

clips it to the effort limits and reports the largest |tau_i| / effort_i before the
clip. A call from Python into numba costs about 0.1 us per array argument, so the
robot's data, the gains and the work arrays travel in three flat buffers declared
here (:data:`PLANT_FLOATS`, :data:`PLANT_INTS`, :data:`PLANT_WORK`), with the layout
machinery of :mod:`redundancy.kinematics.layout`: nobody spells their offsets.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..dynamics import kernels as DK
from ..kinematics.layout import Layout, at, carve, n

__all__ = ["INERTIA_RECORD", "PLANT_FLOATS", "PLANT_INTS", "PLANT_WORK", "computed_torque"]

#: the robot's fixed data and the loop's gains
PLANT_FLOATS = Layout.of(
    "plant floats",
    np.float64,
    {
        "parents": (n + 1, 4, 4),  # joint origins in their parents (the chain's)
        "axes": (n, 3),
        "mass": (n,),  # [kg]
        "com": (n, 3),  # [m], link frame
        "inertia": (n, 3, 3),  # [kg m^2] about the COM, link axes
        "gravity": (3,),  # [m/s^2], world
        "kp": (n,),  # [1/s^2]
        "kd": (n,),  # [1/s]
        "effort": (n,),  # [N m or N]; inf: unlimited
    },
)
#: the robot's integers
PLANT_INTS = Layout.of("plant ints", np.int64, {"types": (n,)})
#: entries of one body's spatial-inertia record, as dynamics.kernels' work arrays hold it
INERTIA_RECORD = DK.work_arrays(1, 1)[3].shape[1]
#: what every step writes
PLANT_WORK = Layout.of(
    "plant work",
    np.float64,
    {
        "frames": (n + 1, 4, 4),
        "S": (n, 6),
        "comp": (n, INERTIA_RECORD),
        "Fc": (n, 6),
        "M": (n, n),
        "g": (n,),
        "tau": (n,),  # the torque after the clip
        "ratio": (),  # max |tau_i| / effort_i before the clip (0 with no finite effort)
    },
)

_F = {name: PLANT_FLOATS[name].key for name in PLANT_FLOATS.names}
PARENTS, AXES, MASS, COM, INERTIA = _F["parents"], _F["axes"], _F["mass"], _F["com"], _F["inertia"]
GRAVITY, KP, KD, EFFORT = _F["gravity"], _F["kp"], _F["kd"], _F["effort"]
TYPES = PLANT_INTS["types"].key
_W = {name: PLANT_WORK[name].key for name in PLANT_WORK.names}
FRAMES, S_, COMP, FC, M_, G_, TAU = (_W[k] for k in ("frames", "S", "comp", "Fc", "M", "g", "tau"))
RATIO = PLANT_WORK["ratio"].offset.coeffs
FLOATS_SIZE, WORK_SIZE = PLANT_FLOATS.total.coeffs, PLANT_WORK.total.coeffs


@nb.njit(cache=True, nogil=True)
def computed_torque(q, v, q_ref, qd_ref, floats, ints, work):  # type: ignore[no-untyped-def]
    """The clipped computed torque into ``work``'s ``tau`` (see the module docstring).

    Shapes: q, v, q_ref, qd_ref (n,) with n = ``ints``' length; the buffers at their
    layouts' sizes for n. Returns False (and writes nothing) when a size disagrees.
    """
    nj = ints.shape[0]
    if (q.shape[0] != nj or v.shape[0] != nj or q_ref.shape[0] != nj
            or qd_ref.shape[0] != nj or floats.shape[0] != at(FLOATS_SIZE, nj, 0)
            or work.shape[0] != at(WORK_SIZE, nj, 0)):  # fmt: skip
        return False
    types = carve(ints, TYPES, nj, 0)
    frames = carve(work, FRAMES, nj, 0)
    S = carve(work, S_, nj, 0)
    comp = carve(work, COMP, nj, 0)
    M = carve(work, M_, nj, 0)
    g = carve(work, G_, nj, 0)
    DK.bodies_in_world(q, carve(floats, PARENTS, nj, 0), carve(floats, AXES, nj, 0), types,
                       carve(floats, MASS, nj, 0), carve(floats, COM, nj, 0),
                       carve(floats, INERTIA, nj, 0), frames, S, comp)  # fmt: skip
    DK.crba(S, comp, carve(work, FC, nj, 0), M)
    DK.gravity_torque(S, comp, carve(floats, GRAVITY, nj, 0), g)
    kp = carve(floats, KP, nj, 0)
    kd = carve(floats, KD, nj, 0)
    effort = carve(floats, EFFORT, nj, 0)
    tau = carve(work, TAU, nj, 0)
    ratio = 0.0
    for i in range(nj):
        s = g[i]
        for j in range(nj):
            s += M[i, j] * (kp[j] * (q_ref[j] - q[j]) + kd[j] * (qd_ref[j] - v[j]))
        lim = effort[i]
        if np.isfinite(lim):
            r = abs(s) / lim
            if r > ratio:
                ratio = r
            s = min(lim, max(-lim, s))
        tau[i] = s
    work[at(RATIO, nj, 0)] = ratio
    return True
