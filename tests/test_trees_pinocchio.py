"""Whole trees against Pinocchio (a test extra): every frame's pose and
LOCAL_WORLD_ALIGNED Jacobian, M(q), g(q) and the two-hand w, at 100 random q.

q is mapped to Pinocchio by joint name (a continuous joint is (cos, sin) there);
joints that the robot leaves out (gripper joints) are at 0 in Pinocchio's q, as
the loader locks them. Frames are matched by link name.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from redundancy.dynamics.tree import stack_dynamic_manipulability, tree_mass_matrix_and_gravity
from redundancy.errors import ModelError
from redundancy.kinematics import tree as KT
from redundancy.models.urdf import load_urdf
from robot_data import erd_urdf

pin = pytest.importorskip("pinocchio")

TREES = {  # name: (file, the two hands)
    "tiago_dual": ("tiago_description/robots/tiago_dual.urdf",
                   ("arm_left_tool_link", "arm_right_tool_link")),
    "baxter": ("baxter_description/urdf/baxter.urdf", ("left_gripper", "right_gripper")),
    "talos_reduced": ("talos_data/robots/talos_reduced.urdf",
                      ("arm_left_7_link", "arm_right_7_link")),
    "pr2": ("pr2_description/urdf/pr2.urdf", ("l_gripper_palm_link", "r_gripper_palm_link")),
    "romeo": ("romeo_description/urdf/romeo.urdf", ("LWristYawLink", "RWristYawLink")),
    "g1": ("g1_description/urdf/g1_29dof_rev_1_0.urdf", ("left_rubber_hand", "right_rubber_hand")),
    "tiago_pro": ("tiago_pro_description/robots/tiago_pro.urdf",
                  ("gripper_left_base_link", "gripper_right_base_link")),
    "centauro": ("centauro_description/urdf/centauro.urdf", ("ball1_tip", "ball2_tip")),
}  # fmt: skip
# trees whose URDF has inertia that is not a body's (the loader refuses it, issue 26): their
# kinematics is compared, loaded with inertia=False; pr2.urdf's double_stereo_link has
# principal moments 0.001, 0.001, 0.01 kg m^2 (breaking the triangle inequality)
NON_PHYSICAL = {"pr2": "double_stereo_link"}


def _pin_q(model: pin.Model, names: tuple[str, ...], q: np.ndarray) -> np.ndarray:
    qp = pin.neutral(model)
    index = {nm: k for k, nm in enumerate(names)}
    for jid in range(1, model.njoints):
        k = index.get(model.names[jid])
        j = model.joints[jid]
        value = 0.0 if k is None else q[k]
        if j.nq == 2:  # continuous: (cos, sin)
            qp[j.idx_q : j.idx_q + 2] = (math.cos(value), math.sin(value))
        else:
            qp[j.idx_q] = value
    return qp


@pytest.mark.parametrize("name", [*TREES, "tiago_dual-hands"])
def test_tree_equals_pinocchio(name: str) -> None:
    path, hands = TREES[name.removesuffix("-hands")]
    urdf = erd_urdf(path)
    tips = list(hands) if name.endswith("-hands") else None
    physical = name not in NON_PHYSICAL
    if not physical:
        with pytest.raises(ModelError, match=f"{NON_PHYSICAL[name]}.*triangle inequality"):
            load_urdf(urdf, collision=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # romeo's locked mimic joints
        # "-hands": the subtree that moves both hands (the rest locked at zero)
        robot = load_urdf(urdf, tips=tips, collision=False, inertia=physical)
    model = pin.buildModelFromUrdf(urdf)
    data = model.createData()
    cols = np.array([model.joints[model.getJointId(nm)].idx_v for nm in robot.joint_names])
    assert all(model.existJointName(nm) for nm in robot.joint_names)
    fids = [model.getFrameId(nm, pin.BODY) for nm in robot.frame_names]
    assert all(f < model.nframes for f in fids)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    rng = np.random.default_rng(20)
    stack = [(hands[0], "position"), (hands[1], "position")]
    worst = {"pose": 0.0, "J": 0.0, "M": 0.0, "g": 0.0, "w": 0.0, "w_d": 0.0}
    for _ in range(100):
        q = rng.uniform(lo, hi)
        qp = _pin_q(model, robot.joint_names, q)
        pin.computeJointJacobians(model, data, qp)
        pin.updateFramePlacements(model, data)
        poses, J = KT.frame_jacobians(robot, q)
        Jpin = {}
        for k, fid in enumerate(fids):
            worst["pose"] = max(worst["pose"], np.abs(poses[k] - data.oMf[fid].homogeneous).max())
            Jp = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:, cols]
            Jpin[robot.frame_names[k]] = Jp
            worst["J"] = max(worst["J"], np.abs(J[k] - Jp).max())
        Jt = np.vstack([Jpin[hands[0]][:3], Jpin[hands[1]][:3]])
        w_pin = math.sqrt(np.linalg.det(Jt @ Jt.T))
        w = KT.stack_manipulability(robot, q, stack)
        worst["w"] = max(worst["w"], abs(w - w_pin) / w_pin)
        if not physical:
            continue
        M, g = tree_mass_matrix_and_gravity(robot, q)
        Mp = pin.crba(model, data, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        worst["M"] = max(worst["M"], np.abs(M - Mp[np.ix_(cols, cols)]).max())
        gp = pin.computeGeneralizedGravity(model, data, qp)[cols]
        worst["g"] = max(worst["g"], np.abs(g - gp).max())
        Msub = Mp[np.ix_(cols, cols)]
        # the two hands' dynamic manipulability, J M^-1 from Pinocchio's (romeo has joints
        # that move no mass: its M(q) is singular and w_d not defined)
        if _ % 10 == 0 and np.linalg.eigvalsh(Msub).min() > 1e-9 * np.abs(Msub).max():
            A = np.linalg.solve(Msub, Jt.T).T
            wd_pin = math.sqrt(np.linalg.det(A @ A.T))
            wd = stack_dynamic_manipulability(robot, q, stack)
            worst["w_d"] = max(worst["w_d"], abs(wd - wd_pin) / wd_pin)
    print(name, {k: f"{v:.1e}" for k, v in worst.items()})  # shown with pytest -s
    assert worst["pose"] <= 1e-12 and worst["J"] <= 1e-12, worst
    assert worst["M"] <= 1e-10 and worst["g"] <= 1e-10, worst
    assert worst["w"] <= 1e-10 and worst["w_d"] <= 1e-8, worst


def test_the_tree_benchmark_checks_its_numbers() -> None:
    """benchmarks/trees.py runs (a small scale) and reports its ratios."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the benchmarks package
    from benchmarks.trees import bench_trees

    rows: list[tuple[str, str]] = []
    ratios = bench_trees(lambda work, impl, seconds, **kw: rows.append((work, impl)), 0.01)
    assert ("frames/tiago_dual", "pinocchio") in rows and ratios["tree_frames_vs_pinocchio"] > 0
