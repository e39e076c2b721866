"""The control layouts: the packed buffers of the laws' compiled steps, declared once.

Declared with :class:`~redundancy.kinematics.layout.Layout` (see that module for what a
layout gives: offsets, compiled views by ``carve``, Python views and packers), after the
chain's layouts they extend. Nobody outside a layout declaration spells an offset.

* ``PLAN_FLOATS``/``PLAN_INTS``: a compiled plan's fixed data (the chain, the gains of
  (4.8)/(6.4), the built-in criteria, the acceleration bound);
* ``STEP_SCRATCH``: what every step writes (frames, J, w, xi, ``INFO``);
* ``STEP_STATE``: one buffer for a fused law's floats, scratch and q_dot;
* ``LAW``, ``BOX_QP_LAW``, ``POSTURE_QP_LAW``: a plan's law vector, its kind first. The
  box-QP law's gains are :data:`BOX_QP_GAINS`, the one list that both the layout and
  :class:`~redundancy.control.qp.QPParameters` read.

Note: numba caches a kernel against its own source file only. After an edit here, clear
the ``*.nbi``/``*.nbc`` caches of the kernel modules.
"""

from __future__ import annotations

import numpy as np

from ..kinematics.layout import CHAIN_FLOATS, CHAIN_INTS, W_SCRATCH, Layout, m, n

__all__ = [
    "BOX_QP_GAINS",
    "BOX_QP_LAW",
    "INFO",
    "LAW",
    "LAYOUTS",
    "PLAN_FLOATS",
    "PLAN_INTS",
    "POSTURE_QP_LAW",
    "STEP_SCRATCH",
    "STEP_STATE",
]

#: the box-QP law's gains, in the order of its law vector: the fields of
#: :class:`~redundancy.control.qp.QPParameters` that the compiled step reads
BOX_QP_GAINS = (
    "damping", "gradient_gain", "influence", "stop", "damper_gain", "task_weight", "free_speed",
)  # fmt: skip

#: what the control step reports (indices into the ``info`` field of STEP_SCRATCH)
INFO = Layout.of(
    "step info",
    np.float64,
    {
        "w": (),  # manipulability w of the task Jacobian
        "p": (),  # value of the built-in criteria
        "k1": (),  # k1 actually used (after the rate limit)
        "null": (),  # ||q_dot_0||, the null-space joint speed
        "sigma_min": (),  # smallest singular value (only when damping is on, else -1)
        "damping": (),  # lambda^2 used (0 when undamped)
    },
)

#: the control plan's floats (control.kernels.step_packed): the chain, gains, scalars
PLAN_FLOATS = CHAIN_FLOATS.extend(
    "plan floats",
    {
        "h1": (6,),  # feedback gains of (6.4)
        "h2": (n,),  # posture weights of (6.1)
        "q_r": (n,),  # taught posture of (6.1)
        "mid": (n,),  # joint-limit mid-points
        "inv_range2": (n,),  # 1 / range^2 (0 for an unlimited joint)
        "xi_extra": (n,),  # gradient of criteria computed outside (written in place)
        "k1": (),
        "c_w": (),
        "c_l": (),
        "rate_cap": (),
        "damp_eps": (),
        "damp_lmax2": (),
        "c_b": (),
        # the acceleration bound |q_dot - q_dot_prev| <= a_max dt of every law's step
        # (control.kernels.limit_change, qp_kernels.acceleration_box): on when acc_on != 0
        "acc_on": (),
        "acc_dv": (n,),  # a_max dt per joint [rad/s or m/s] (inf: none)
        "acc_prev": (n,),  # q_dot_prev, rewritten by each limited step
    },
)
#: the control plan's integers
PLAN_INTS = CHAIN_INTS.extend("plan ints", {})
#: the control step's scratch: the w scratch, then the step's own
STEP_SCRATCH = W_SCRATCH.extend(
    "step scratch",
    {
        "xi": (n,),
        "e6": (6,),
        "B": (m, n),
        "U": (m, m),
        "S": (m,),
        "info": (INFO.total,),
    },
)

#: one float buffer holding a fused law's floats, scratch and output (control.kernels.step_state):
#: the Python call passes 5 arrays instead of 7 (about 0.05 us each in numba's dispatch)
STEP_STATE = Layout.of(
    "step state",
    np.float64,
    {"floats": (PLAN_FLOATS.total,), "scratch": (STEP_SCRATCH.total,), "qdot": (n,)},
)

#: a plan's ``law`` vector begins with the law's kind (control.plan.KINDS)
LAW = Layout.of("law", np.float64, {"kind": ()})
#: the box-QP law's vector (control.qp_kernels): the gains of QPParameters, then the limits
#: (free_speed: the speed bound of a joint without a velocity limit)
BOX_QP_LAW = LAW.extend(
    "box-QP law",
    {
        **{gain: () for gain in BOX_QP_GAINS},
        "lower": (n,),  # joint position limits
        "upper": (n,),
        "vlim": (n,),  # joint velocity limits
    },
)

#: a box-QP law with a posture term 1/2 k_p |q_dot - (q_g - q)|^2 (control.lookahead)
POSTURE_QP_LAW = BOX_QP_LAW.extend(
    "posture QP law",
    {
        "posture_gain": (),  # k_p [1/s]
        "q_goal": (n,),  # the goal posture q_g
    },
)

LAYOUTS = (
    INFO, PLAN_FLOATS, PLAN_INTS, STEP_SCRATCH, STEP_STATE, LAW, BOX_QP_LAW, POSTURE_QP_LAW,
)  # fmt: skip
