"""The packed buffers of the compiled IK step (:class:`~redundancy.tasks.IKSolver`).

The compiled step :func:`.kernels.ik_step` takes its fixed data and scratch in two flat
buffers, a float one and an int one, so that a call costs a few array arguments. Every
field of them is declared here once, with the house's :class:`~redundancy.kinematics.layout.Layout`
(shapes written in ``n``, the robot's joints, and ``m``, the frames the step computes);
nobody else spells an offset.

The int buffer is :data:`IK_INTS` (a header, the tree's ints), then one :data:`TERM` row
per task or limit, then the terms' own ints (a manipulability task's :data:`STACK`),
then the frame tasks' record offsets of their targets. The float buffer is
:data:`IK_FLOATS` (the tree's floats and the step's scratch), then each term's record,
laid out by the record of its kind (:data:`FRAME_RECORD`, :data:`DIAGONAL_RECORD`,
...), then the frame tasks' twist targets (k, 4, 4) (so that
:func:`.kernels.ik_solve_twists` takes neither them, nor their offsets, nor dt: a Python
call into numba costs about 45 ns per array argument). A term row holds its kind (one of
the ``KIND_*`` numbers below) and the offset of its record in the float buffer.

Note: numba caches :mod:`.kernels` against its own source file only, and the offsets
read here are compile-time constants there. After an edit of this file, clear the
``__pycache__`` ``*.nbi``/``*.nbc`` files of ``tasks/kernels.py`` (as for
:mod:`redundancy.kinematics.layout`; a fresh install or CI always starts clean).
"""

from __future__ import annotations

import numpy as np

from ..kinematics.layout import Layout, m, n

__all__ = [
    "DAMPER_RECORD",
    "DIAGONAL_RECORD",
    "FRAME_RECORD",
    "FRAME_SERIES",
    "IK_FLOATS",
    "IK_INTS",
    "JOINT_RECORD",
    "KIND_ACCELERATION",
    "KIND_DAMPER",
    "KIND_DIAGONAL",
    "KIND_FRAME",
    "KIND_JOINT",
    "KIND_MANIPULABILITY",
    "KIND_VELOCITY",
    "MANIPULABILITY_RECORD",
    "RATE_RECORD",
    "STACK",
    "TERM",
    "VELOCITY_RECORD",
]

# the kinds of term (a term row's "kind")
KIND_FRAME = 1  #: a frame task, world or relative target (FRAME_RECORD)
KIND_DIAGONAL = (
    2  #: a posture or a damping: H_ii += w_i, c_i += s w_i (q_i - t_i) (DIAGONAL_RECORD)
)
KIND_JOINT = 3  #: one joint's target (JOINT_RECORD)
KIND_DAMPER = 4  #: joint position limits by velocity dampers (DAMPER_RECORD)
KIND_VELOCITY = 5  #: constant bounds on q_dot (VELOCITY_RECORD)
KIND_ACCELERATION = 6  #: q_dot_prev -+ a_max dt (RATE_RECORD)
KIND_MANIPULABILITY = 7  #: -k grad w (or grad log w) of a stack (MANIPULABILITY_RECORD, STACK)

#: the int buffer's head: sizes, then the tree's ints (m = the frames the step computes)
IK_INTS: Layout = Layout.of(
    "ik ints",
    np.int64,
    {
        "n": (),  # joints
        "m": (),  # frames computed
        "terms": (),  # term rows after this layout
        "frame_tasks": (),  # k, the frame tasks (the targets of IKSolver.solve_twists)
        "offsets_at": (),  # where (here) their k record offsets of "target" sit
        "targets_at": (),  # where (in the float buffer) their k (4, 4) twist targets sit
        "parent": (n,),  # parent joint of each joint (-1: the base)
        "types": (n,),  # REVOLUTE or PRISMATIC
        "fjoint": (m,),  # joint carrying each computed frame (-1: the base)
        "sel": (m,),  # 0 .. m - 1 (the frames are pre-selected)
        "columns": (n,),  # scratch: a frame task's nonzero columns
        "qp_sets": (4, n),  # scratch: the box QP's active sets
        "qp_warm": (n,),  # the active sets the last step's box QP ended on (its next start)
    },
)

#: one task's or limit's row in the int buffer (after IK_INTS)
TERM: Layout = Layout.of(
    "ik term",
    np.int64,
    {
        "kind": (),  # KIND_*
        "record": (),  # offset of the term's record in the float buffer
        "frame": (),  # a frame task's frame slot (0 .. m - 1); a joint task's joint
        "relative": (),  # a frame task's reference frame slot, -1 for the world
        "rows": (),  # a frame task's masked rows (1 .. 6)
        "row": (6,),  # ... and which (0 .. 5: vx, vy, vz, wx, wy, wz)
        "data": (),  # offset in the int buffer of the term's own ints (STACK), -1 for none
    },
)

#: a manipulability task's stack, in the int buffer after the term rows; its shapes are
#: written in n = the stack's frames and m = its rows (carve it with those)
STACK: Layout = Layout.of(
    "ik manipulability stack",
    np.int64,
    {
        "frames": (),  # k, the stack's frames
        "rows": (),  # r, its rows
        "slots": (n,),  # each frame's slot among the computed frames
        "fjoint": (n,),  # the joint carrying each frame
        "slot": (m,),  # row a of the stack is row comp[a] of frame slot[a] (0 .. k - 1)
        "comp": (m,),
    },
)

#: the float buffer's head: the tree's floats and the step's scratch
IK_FLOATS: Layout = Layout.of(
    "ik floats",
    np.float64,
    {
        "damping": (),  # H starts at damping I
        "dt": (),  # the step [s]
        "origins": (n, 4, 4),
        "axes": (n, 3),
        "foffset": (m, 4, 4),  # the computed frames' offsets in their joints' frames
        "joint_poses": (n, 4, 4),  # scratch from here on
        "poses": (m, 4, 4),
        "jacobians": (m, 6, n),
        "H": (n, n),
        "c": (n,),
        "lb": (n,),
        "ub": (n,),
        "rows": (6, n),  # a frame task's rows of J' (scratch, as everything below)
        "qp_factor": (n, n),  # the box QP's Cholesky factor
        "qp_rhs": (n,),  # ... its right-hand side
        "qp_pivots": (n,),  # ... and its reciprocal pivots
        "q_dot": (n,),  # ik_step_rest's solution (IKSolver.solve returns a copy)
    },
)

#: a frame task: scale = gain / dt, target (4, 4) (in the reference frame if relative),
#: weight (6,) (the first ``rows`` used)
FRAME_RECORD: Layout = Layout.of(
    "ik frame task", np.float64, {"scale": (), "target": (4, 4), "weight": (6,)}
)

#: a posture (scale = gain / dt) or a damping (scale 0, target unused)
DIAGONAL_RECORD: Layout = Layout.of(
    "ik diagonal task", np.float64, {"scale": (), "weight": (n,), "target": (n,)}
)

#: a joint task (its joint in the term row's "frame")
JOINT_RECORD: Layout = Layout.of(
    "ik joint task", np.float64, {"scale": (), "weight": (), "target": ()}
)

#: velocity dampers at the joint position limits
DAMPER_RECORD: Layout = Layout.of(
    "ik position limit",
    np.float64,
    {"influence": (), "stop": (), "gain": (), "lower": (n,), "upper": (n,)},
)

#: constant bounds lo <= q_dot <= hi
VELOCITY_RECORD: Layout = Layout.of("ik velocity limit", np.float64, {"lo": (n,), "hi": (n,)})

#: a manipulability task: c -= weight grad w, or weight grad w / w with log = 1
MANIPULABILITY_RECORD: Layout = Layout.of(
    "ik manipulability task", np.float64, {"weight": (), "log": ()}
)

#: |q_dot - q_dot_prev| <= step (= a_max dt)
RATE_RECORD: Layout = Layout.of("ik acceleration limit", np.float64, {"step": (n,)})

#: one frame's entries in a several-frame time series (the r and r_ref of
#: :func:`~redundancy.tasks.follow_frames`): the position [m] and the rotation vector
#: log(R R0^T) [rad] from the frame's start orientation; frame j's entries of a step are
#: the j-th block of this width
FRAME_SERIES: Layout = Layout.of("frame series", np.float64, {"position": (3,), "rotation": (3,)})
