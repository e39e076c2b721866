"""Poses and LOCAL_WORLD_ALIGNED Jacobians of every link of TIAGo dual, ours against
Pinocchio's from Python (issue 20).

Both on example-robot-data's ``tiago_dual.urdf``, the whole tree (101 moving joints
by the loader's rule, 130 frames); Pinocchio's model is the full URDF, the joints the
loader leaves out at zero. Ours: :func:`redundancy.kinematics.frame_jacobians` (one call:
checks, one compiled pass over the parent array, every frame's pose and Jacobian) and
the compiled kernel alone into buffers it reuses. Pinocchio: ``computeJointJacobians``
+ ``updateFramePlacements`` + ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)`` for each
frame, from Python. Same numbers are checked first (1e-12).
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np

from redundancy.kinematics import frame_jacobians
from redundancy.kinematics import tree_kernels as TK
from redundancy.models import example_urdf, load_urdf

from .timing import median_seconds


def bench_trees(add: Any, scale: float, with_cpp: bool = False) -> dict[str, float]:
    """Time every frame's pose + Jacobian on tiago_dual; returns the measured ratios.

    With ``with_cpp``, also the C++ anchor (``cpp/tree_anchor.cpp``: the same Pinocchio calls
    from C++, on the same tree built joint by joint), checked equal to 1e-12 first; skipped
    with one line where it cannot be built."""
    import pinocchio as pin

    path = str(example_urdf("tiago_description/robots/tiago_dual.urdf"))
    robot = load_urdf(path, collision=False)
    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    fids = [model.getFrameId(nm, pin.BODY) for nm in robot.frame_names]
    cols = np.array([model.joints[model.getJointId(nm)].idx_v for nm in robot.joint_names])
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    q = np.random.default_rng(3).uniform(lo, hi)
    qp = pin.neutral(model)
    for nm, v in zip(robot.joint_names, q, strict=True):
        j = model.joints[model.getJointId(nm)]
        qp[j.idx_q : j.idx_q + j.nq] = (math.cos(v), math.sin(v)) if j.nq == 2 else v
    LWA = pin.LOCAL_WORLD_ALIGNED
    gfj = pin.getFrameJacobian

    def pin_all() -> list[np.ndarray]:
        pin.computeJointJacobians(model, data, qp)
        pin.updateFramePlacements(model, data)
        return [gfj(model, data, f, LWA) for f in fids]

    poses, J = frame_jacobians(robot, q)
    Jp = pin_all()
    for k, f in enumerate(fids):
        if not (np.allclose(J[k], Jp[k][:, cols], rtol=0, atol=1e-12)
                and np.allclose(poses[k], data.oMf[f].homogeneous, rtol=0, atol=1e-12)):  # fmt: skip
            raise SystemExit(f"benchmark aborted: frame {robot.frame_names[k]} disagrees")
    t = robot.tree
    sel = np.arange(len(t.names), dtype=np.int64)
    jp = np.empty((t.n, 4, 4))
    fp = np.empty((sel.shape[0], 4, 4))
    Jb = np.empty((sel.shape[0], 6, t.n))

    def compiled() -> None:
        TK.frames_kinematics(q, t.parent, t.origins, t.axes, t.types, t.fjoint, t.foffset, sel,
                             jp, fp, Jb)  # fmt: skip

    number = max(20, int(2000 * scale))
    ours = median_seconds(lambda: frame_jacobians(robot, q), number=number)
    kernel = median_seconds(compiled, number=number)
    theirs = median_seconds(pin_all, number=max(10, number // 10))
    extra = {"frames": len(fids), "joints": robot.n}
    add("frames/tiago_dual", "redundancy", ours, **extra)
    add("frames/tiago_dual", "redundancy-compiled", kernel, **extra)
    add("frames/tiago_dual", "pinocchio", theirs, **extra)
    ratios = {
        "tree_frames_vs_pinocchio": theirs / ours,
        "tree_frames_compiled_vs_pinocchio": theirs / kernel,
    }
    if with_cpp:
        from . import cpp

        try:
            out = cpp.run_tree(robot, q, number=max(20, int(2000 * scale)))
        except cpp.UnavailableError as exc:
            print(f"C++ tree anchor skipped: {exc}", file=sys.stderr)
            return ratios
        Pc = np.array(out["poses"]).reshape(-1, 4, 4)
        Jc = np.array(out["J"]).reshape(-1, 6, robot.n)
        if not (
            np.allclose(Pc, poses, rtol=0, atol=1e-12) and np.allclose(Jc, J, rtol=0, atol=1e-12)
        ):
            raise SystemExit("benchmark aborted: the C++ tree anchor's frames disagree")
        add("frames/tiago_dual", "pinocchio-cpp", out["frames_s"], **extra)
        ratios["tree_frames_compiled_vs_cpp"] = out["frames_s"] / kernel
    return ratios
