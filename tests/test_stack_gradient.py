"""The compiled w and dw/dq of a stack of frames on branches of one trunk
(:func:`redundancy.kinematics.tree_kernels.stack_w_gradient_branched`) against the dense
kernel, a NumPy oracle and finite differences (issue 23: TIAGo dual's two hands)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import redundancy as rd
from redundancy.kinematics import tree as KT
from redundancy.kinematics import tree_kernels as TK
from redundancy.models.urdf import load_urdf

# the kernels, typed as what they are to mypy: compiled dispatchers
BRANCHED: Any = TK.stack_w_gradient_branched
DENSE: Any = TK.stack_w_gradient_dense
EITHER: Any = TK.stack_w_gradient

LINK = '<link name="{0}"/>'
JOINT = ('<joint name="{0}" type="{1}"><parent link="{2}"/><child link="{3}"/>'
         '<origin xyz="0.1 0.02 0.1" rpy="0.1 0.2 0.3"/><axis xyz="{4}"/>'
         '<limit lower="-1" upper="1" velocity="1" effort="1"/></joint>')  # fmt: skip


def branched_robot(tmp: Path, trunk: int, arm: int, arms: int = 2) -> rd.Robot:
    """A trunk of ``trunk`` joints (the first prismatic) and ``arms`` arms of ``arm``
    joints (the third prismatic), a tool link on each arm and one on the trunk's end."""
    body = LINK.format("base")
    prev = "base"
    for k in range(trunk):
        body += LINK.format(f"t{k}")
        body += JOINT.format(f"tj{k}", "prismatic" if k == 0 else "revolute", prev, f"t{k}",
                             "0 0 1" if k == 0 else "0 1 1")  # fmt: skip
        prev = f"t{k}"
    top = prev
    body += LINK.format("t_tool") + JOINT.format("t_fix", "fixed", top, "t_tool", "1 0 0")
    for side in range(arms):
        prev = top
        for k in range(arm):
            body += LINK.format(f"a{side}_{k}")
            kind = "prismatic" if k == 2 else "revolute"
            body += JOINT.format(f"a{side}j{k}", kind, prev, f"a{side}_{k}", "0.3 1 0.2")
            prev = f"a{side}_{k}"
        body += LINK.format(f"a{side}_tool") + JOINT.format(f"a{side}_fix", "fixed", prev,
                                                            f"a{side}_tool", "1 0 0")  # fmt: skip
    path = tmp / "branched.urdf"
    path.write_text(f'<?xml version="1.0"?>\n<robot name="branched">{body}</robot>\n')
    return load_urdf(path)


def kernel_args(robot: rd.Robot, q: np.ndarray, stack: list[KT.FrameSpec]) -> tuple[Any, ...]:
    st = KT.parse_stack(robot, stack)
    t = robot.tree
    _, J = KT.frame_jacobians(robot, q, list(st.names))
    return (np.ascontiguousarray(J), t.fjoint[st.sel], t.parent, t.types, st.slot, st.comp)


def numpy_w(robot: rd.Robot, q: np.ndarray, stack: list[KT.FrameSpec]) -> float:
    """sqrt(det(J_t J_t^T)) from the frames' Jacobians and the stack's rows, in NumPy."""
    J, _, _, _, slot, comp = kernel_args(robot, q, stack)
    Jt = J[slot, comp, :]
    return float(np.sqrt(np.linalg.det(Jt @ Jt.T)))


def both(robot: rd.Robot, q: np.ndarray,
         stack: list[KT.FrameSpec]) -> tuple[float, np.ndarray, float, np.ndarray]:  # fmt: skip
    args = kernel_args(robot, q, stack)
    g_b = np.empty(robot.n)
    g_d = np.empty(robot.n)
    w_b = float(BRANCHED(*args, g_b))
    w_d = float(DENSE(*args, g_d))
    return w_b, g_b, w_d, g_d


def check_state(robot: rd.Robot, q: np.ndarray, stack: list[KT.FrameSpec]) -> None:
    w_b, g_b, w_d, g_d = both(robot, q, stack)
    assert w_b > 0.0  # the branched path applies
    assert w_b == pytest.approx(numpy_w(robot, q, stack), rel=1e-10)
    assert w_b == pytest.approx(w_d, rel=1e-12)
    scale = np.abs(g_d).max()
    np.testing.assert_allclose(g_b, g_d, rtol=0.0, atol=1e-9 * scale)
    h = 1e-6
    fd = np.array([(numpy_w(robot, q + h * e, stack) - numpy_w(robot, q - h * e, stack))
                   / (2 * h) for e in np.eye(robot.n)])  # fmt: skip
    np.testing.assert_allclose(g_b, fd, rtol=0.0, atol=1e-6 * max(scale, 1e-3))


@pytest.fixture(scope="module")
def tiago() -> rd.Robot:
    try:
        return rd.get_model("tiago_dual")
    except rd.ModelError as exc:  # example-robot-data not installed
        pytest.skip(str(exc))


def test_tiago_dual_two_hands_equal_the_dense_kernel_and_the_oracle(tiago: rd.Robot) -> None:
    rng = np.random.default_rng(23)
    hands = list(tiago.tips)
    assert len(hands) == 2
    for _ in range(20):
        q = rng.uniform(tiago.lower, tiago.upper)
        check_state(tiago, q, hands)  # type: ignore[arg-type]
        # the hands' positions only (3 rows each) and a mixed stack
        check_state(tiago, q, [(h, "position") for h in hands])
        check_state(tiago, q, [(hands[0], "pose"), (hands[1], "x,y,rz")])


@pytest.mark.parametrize(("trunk", "arm", "arms"), [(1, 7, 2), (3, 6, 2), (0, 6, 2), (2, 4, 3)])
def test_branches_of_a_trunk_equal_the_dense_kernel(tmp_path: Path, trunk: int, arm: int,
                                                    arms: int) -> None:  # fmt: skip
    robot = branched_robot(tmp_path, trunk, arm, arms)
    rng = np.random.default_rng(trunk * 10 + arm)
    tools = [f"a{s}_tool" for s in range(arms)]
    stack: list[KT.FrameSpec] = list(tools) if arm >= 6 else [(tl, "position") for tl in tools]
    for _ in range(10):
        check_state(robot, rng.uniform(-1.0, 1.0, robot.n), stack)


def test_where_it_does_not_apply_the_dense_kernel_answers(tmp_path: Path) -> None:
    robot = branched_robot(tmp_path, 2, 4)
    q = np.random.default_rng(1).uniform(-1.0, 1.0, robot.n)
    cases: list[list[KT.FrameSpec]] = [
        [("a0_tool", "position"), ("a0_2", "x")],  # two frames on one arm: a shared branch
        [("a0_tool", "pose"), ("a1_tool", "x")],  # 6 rows on a 4-joint branch
        [("t_tool", "x"), ("a1_tool", "position")],  # a frame at the trunk's end: no branch
    ]
    for stack in cases:
        w_b, _, w_d, g_d = both(robot, q, stack)
        assert w_b == -1.0
        # the dispatcher answers with the one m x m factor there (tests/test_w_gradient.py)
        w, grad = KT.stack_manipulability_and_gradient(robot, q, stack)
        assert w == pytest.approx(w_d, rel=1e-12)
        assert w == pytest.approx(numpy_w(robot, q, stack), rel=1e-10)
        np.testing.assert_allclose(grad, g_d, rtol=0.0, atol=1e-10 * np.abs(g_d).max())


def test_at_a_singularity_the_svd_limit_is_used(tmp_path: Path) -> None:
    """Where a frame's rows are rank-deficient (a row of its Jacobian zeroed), D_s and G
    are singular: the branched path declines and the dense path's SVD limit answers."""
    robot = branched_robot(tmp_path, 1, 6)
    q = np.random.default_rng(2).uniform(-1.0, 1.0, robot.n)
    J, *rest = kernel_args(robot, q, ["a0_tool", "a1_tool"])
    J = J.copy()
    J[0, 5, :] = 0.0
    g_b = np.empty(robot.n)
    g_d = np.empty(robot.n)
    g = np.empty(robot.n)
    assert float(BRANCHED(J, *rest, g_b)) == -1.0
    w_d = float(DENSE(J, *rest, g_d))
    assert float(EITHER(J, *rest, g)) == w_d
    np.testing.assert_array_equal(g, g_d)
    Jt = J[rest[3], rest[4], :]
    assert w_d == pytest.approx(float(np.prod(np.linalg.svd(Jt, compute_uv=False))), abs=1e-12)


def test_the_pure_python_path_gives_the_compiled_values(tiago: rd.Robot) -> None:
    """With NUMBA_DISABLE_JIT=1 the branched kernel runs as Python and gives the same w
    and gradient as the compiled one (to rounding)."""
    q = np.random.default_rng(5).uniform(tiago.lower, tiago.upper)
    args = kernel_args(tiago, q, list(tiago.tips))
    g = np.empty(tiago.n)
    w = float(BRANCHED(*args, g))
    code = (
        "import sys, numpy as np\n"
        "import redundancy as rd\n"
        "from redundancy.kinematics import tree as KT, tree_kernels as TK\n"
        "r = rd.get_model('tiago_dual'); q = np.array([float(v) for v in sys.argv[1:]])\n"
        "st = KT.parse_stack(r, list(r.tips)); t = r.tree\n"
        "_, J = KT.frame_jacobians(r, q, list(st.names))\n"
        "g = np.empty(r.n)\n"
        "w = TK.stack_w_gradient_branched(np.ascontiguousarray(J), t.fjoint[st.sel], t.parent,"
        " t.types, st.slot, st.comp, g)\n"
        "print(repr(float(w)), *map(repr, g.tolist()))\n"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code, *map(repr, q.tolist())], env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr
    vals = [float(v) for v in out.stdout.split()]
    assert vals[0] == pytest.approx(w, rel=1e-13)
    np.testing.assert_allclose(vals[1:], g, rtol=0.0, atol=1e-12 * np.abs(g).max())
