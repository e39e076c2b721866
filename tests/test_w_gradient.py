"""The O(n m) w and gradient of a stack of frames (issue 23):
:func:`redundancy.kinematics.tree_kernels.stack_w_gradient_woodbury` (frames on branches of
one trunk) and :func:`~redundancy.kinematics.tree_kernels.stack_w_gradient_cholesky` (one
m x m factor, any tree), against the dense and branched kernels, a NumPy oracle (det) and
central finite differences of w(q), on TIAGo dual, the Panda, trees with prismatic joints,
one frame and masked stacks; the dispatcher's fallbacks, the compiled ManipulabilityTask
and the pure-Python path."""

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
from test_stack_gradient import branched_robot, kernel_args

# the kernels, typed as what they are to mypy: compiled dispatchers
WOODBURY: Any = TK.stack_w_gradient_woodbury
CHOLESKY: Any = TK.stack_w_gradient_cholesky
BRANCHED: Any = TK.stack_w_gradient_branched
DENSE: Any = TK.stack_w_gradient_dense
LOG: Any = TK.stack_w_log_gradient
EITHER: Any = TK.stack_w_gradient


def oracle_w(J: np.ndarray, slot: np.ndarray, comp: np.ndarray) -> float:
    """sqrt(det(J_t J_t^T)) of the rows (slot, comp) of the frames' Jacobians J (k, 6, n)."""
    Jt = J[slot, comp, :]
    return float(np.sqrt(np.linalg.det(Jt @ Jt.T)))


def w_of_q(robot: rd.Robot, q: np.ndarray, stack: list[KT.FrameSpec],
           slot: np.ndarray, comp: np.ndarray) -> float:  # fmt: skip
    J = kernel_args(robot, q, stack)[0]
    return oracle_w(J, slot, comp)


def run(kernel: Any, args: tuple[Any, ...], n: int, *extra: Any) -> tuple[float, np.ndarray]:
    g = np.full(n, np.nan)
    w = float(kernel(*args, g, *extra))
    return w, g


def check(robot: rd.Robot, q: np.ndarray, stack: list[KT.FrameSpec], woodbury: str = "must",
          rows: tuple[np.ndarray, np.ndarray] | None = None) -> bool:  # fmt: skip
    """Both new kernels (and the dispatcher) against the dense kernel, the oracle and
    central differences. ``woodbury``: "must" (the Woodbury path applies), "may" (where
    it declines, the dispatcher gives the m x m factor's values) or "never"; ``rows``
    replaces the stack's (slot, comp) (any order, any subset). Returns whether the
    Woodbury path applied."""
    J, fj, parent, types, slot, comp = kernel_args(robot, q, stack)
    if rows is not None:
        slot, comp = rows
    args = (J, fj, parent, types, slot, comp)
    n = robot.n
    w_d, g_d = run(DENSE, args, n)
    w_o = oracle_w(J, slot, comp)
    assert w_d == pytest.approx(w_o, rel=1e-10)
    scale = float(np.abs(g_d).max())
    h = 1e-6
    fd = np.array([(w_of_q(robot, q + h * e, stack, slot, comp)
                    - w_of_q(robot, q - h * e, stack, slot, comp)) / (2 * h)
                   for e in np.eye(n)])  # fmt: skip
    np.testing.assert_allclose(g_d, fd, rtol=0.0, atol=1e-6 * max(scale, 1e-3))
    applied = run(WOODBURY, args, n, False)[0] > 0.0
    assert applied or woodbury != "must"
    assert not applied or woodbury != "never"
    for kernel in [CHOLESKY] + ([WOODBURY] if applied else []):
        w, g = run(kernel, args, n, False)
        assert w > 0.0  # it applies
        assert w == pytest.approx(w_o, rel=1e-10)
        assert w == pytest.approx(w_d, rel=1e-12)
        np.testing.assert_allclose(g, g_d, rtol=0.0, atol=1e-9 * scale)
        np.testing.assert_allclose(g, fd, rtol=0.0, atol=1e-6 * max(scale, 1e-3))
        # d log w / dq = (dw/dq) / w
        w_l, g_l = run(kernel, args, n, True)
        assert w_l == w
        np.testing.assert_allclose(g_l * w, g, rtol=0.0, atol=1e-12 * scale)
    # the dispatcher, and the step's kernel (ik_step's d log w/dq), take the first that applies
    w_k, g_k = run(WOODBURY if applied else CHOLESKY, args, n, False)
    w_e, g_e = run(EITHER, args, n)
    assert w_e == w_k
    np.testing.assert_array_equal(g_e, g_k)
    w_l, g_l = run(LOG, args, n, True)
    assert w_l == w_k
    np.testing.assert_allclose(g_l * w_k, g_k, rtol=0.0, atol=1e-12 * scale)
    return bool(applied)


@pytest.fixture(scope="module")
def tiago() -> rd.Robot:
    try:
        return rd.get_model("tiago_dual")
    except rd.ModelError as exc:  # example-robot-data not installed
        pytest.skip(str(exc))


def test_tiago_dual_two_hands(tiago: rd.Robot) -> None:
    """The reaching law's stack (both hands' poses: 12 rows, 15 joints, a prismatic torso
    shared), the hands' positions, and a mixed pose / (x, y, rz) stack."""
    rng = np.random.default_rng(2300)
    tips: list[str] = list(tiago.tips)
    hands: list[KT.FrameSpec] = list(tips)
    assert len(hands) == 2
    st = KT.parse_stack(tiago, hands)
    assert st.slot.shape[0] == 12 and tiago.n == 15
    t = tiago.tree
    paths = []
    for j in t.fjoint[st.sel]:
        path = set()
        while j >= 0:
            path.add(int(j))
            j = t.parent[j]
        paths.append(path)
    shared = paths[0] & paths[1]
    assert shared and all(t.types[j] == TK.PRISMATIC for j in shared)  # the torso lift
    for _ in range(12):
        q = rng.uniform(tiago.lower, tiago.upper)
        check(tiago, q, hands)
        check(tiago, q, [(h, "position") for h in tips])
        check(tiago, q, [(tips[0], "pose"), (tips[1], "x,y,rz")])


def test_tiago_dual_rows_in_any_order(tiago: rd.Robot) -> None:
    """Rows of the two hands interleaved, a hand's six rows permuted, and a masked subset
    of both: the kernels read (slot, comp) and do not assume the rows grouped by frame."""
    rng = np.random.default_rng(2301)
    tips: list[str] = list(tiago.tips)
    hands: list[KT.FrameSpec] = list(tips)
    slot = np.array([0, 1] * 6, dtype=np.int64)
    comp = np.array([5, 0, 3, 1, 0, 2, 1, 3, 4, 4, 2, 5], dtype=np.int64)
    sub_slot = np.array([1, 0, 0, 1, 0], dtype=np.int64)
    sub_comp = np.array([0, 4, 1, 5, 2], dtype=np.int64)
    for _ in range(6):
        q = rng.uniform(tiago.lower, tiago.upper)
        check(tiago, q, hands, rows=(slot, comp))
        check(tiago, q, hands, rows=(sub_slot, sub_comp))


def test_the_branched_kernel_agrees(tiago: rd.Robot) -> None:
    """The Woodbury kernel and the branched one it replaces in the step (same structure,
    other arithmetic) agree to rounding."""
    rng = np.random.default_rng(2302)
    for _ in range(10):
        q = rng.uniform(tiago.lower, tiago.upper)
        args = kernel_args(tiago, q, list(tiago.tips))
        w_b, g_b = run(BRANCHED, args, tiago.n)
        w_w, g_w = run(WOODBURY, args, tiago.n, False)
        assert w_w == pytest.approx(w_b, rel=1e-12)
        np.testing.assert_allclose(g_w, g_b, rtol=0.0, atol=1e-10 * np.abs(g_b).max())


def test_panda_one_frame() -> None:
    """A serial chain and one frame: the trunk is empty and G is the frame's own D."""
    panda = rd.get_model("panda")
    rng = np.random.default_rng(2303)
    tool = panda.tips[0]
    for _ in range(10):
        q = rng.uniform(panda.lower, panda.upper)
        check(panda, q, [tool])
        check(panda, q, [(tool, "position")])
        check(panda, q, [(tool, "x,y,rz")])


def test_panda_one_frame_matches_the_serial_kernel() -> None:
    """On the Panda's tool frame, w agrees with the serial chain's manipulability."""
    panda = rd.get_model("panda")
    q = np.random.default_rng(2304).uniform(panda.lower, panda.upper)
    args = kernel_args(panda, q, [panda.tips[0]])
    w, _ = run(WOODBURY, args, panda.n, False)
    assert w == pytest.approx(rd.manipulability(panda, q), rel=1e-10)


@pytest.mark.parametrize(("trunk", "arm", "arms"), [(1, 7, 2), (3, 6, 2), (0, 6, 2), (2, 4, 3)])
def test_trees_with_prismatic_joints(tmp_path: Path, trunk: int, arm: int, arms: int) -> None:
    """A prismatic first trunk joint and a prismatic third joint on every arm; trunks of
    0 to 3 joints, two or three arms."""
    robot = branched_robot(tmp_path, trunk, arm, arms)
    assert int(np.sum(robot.tree.types == TK.PRISMATIC)) == arms + (1 if trunk else 0)
    rng = np.random.default_rng(2310 + trunk * 10 + arm)
    tools = [f"a{s}_tool" for s in range(arms)]
    stack: list[KT.FrameSpec] = list(tools) if arm >= 6 else [(tl, "position") for tl in tools]
    applied = [check(robot, rng.uniform(-1.0, 1.0, robot.n), stack, "may") for _ in range(8)]
    assert sum(applied) >= 6  # declining is for ill-conditioned branches only


def test_where_woodbury_does_not_apply_the_m_by_m_factor_answers(tmp_path: Path) -> None:
    """Two frames on one arm (a shared branch), a frame with more rows than branch
    joints, a frame at the trunk's end: the Woodbury path declines (-1.0), the one
    m x m factor gives the dense kernel's values, and the dispatcher gives it."""
    robot = branched_robot(tmp_path, 2, 4)
    rng = np.random.default_rng(2320)
    cases: list[list[KT.FrameSpec]] = [
        [("a0_tool", "position"), ("a0_2", "x")],
        [("a0_tool", "pose"), ("a1_tool", "x")],
        [("t_tool", "x"), ("a1_tool", "position")],
    ]
    for stack in cases:
        for _ in range(4):
            q = rng.uniform(-1.0, 1.0, robot.n)
            args = kernel_args(robot, q, stack)
            assert run(WOODBURY, args, robot.n, False)[0] == -1.0
            check(robot, q, stack, "never")
            w, grad = KT.stack_manipulability_and_gradient(robot, q, stack)
            w_c, g_c = run(CHOLESKY, args, robot.n, False)
            assert w == w_c
            np.testing.assert_array_equal(grad, g_c)


def test_at_a_singularity_the_svd_limit_answers(tmp_path: Path) -> None:
    """A zeroed row makes G singular: both new kernels decline and the dispatcher (and
    the step's log form, divided by w) gives the dense kernel's SVD limit."""
    robot = branched_robot(tmp_path, 1, 6)
    q = np.random.default_rng(2321).uniform(-1.0, 1.0, robot.n)
    J, *rest = kernel_args(robot, q, ["a0_tool", "a1_tool"])
    J = J.copy()
    J[0, 5, :] = 0.0
    args = (J, *rest)
    assert run(WOODBURY, args, robot.n, False)[0] == -1.0
    assert run(CHOLESKY, args, robot.n, False)[0] == -1.0
    w_d, g_d = run(DENSE, args, robot.n)
    w, g = run(EITHER, args, robot.n)
    assert w == w_d
    np.testing.assert_array_equal(g, g_d)
    Jt = J[rest[3], rest[4], :]
    assert w_d == pytest.approx(float(np.prod(np.linalg.svd(Jt, compute_uv=False))), abs=1e-12)


def test_the_compiled_manipulability_task_steps_along_grad_log_w(tiago: rd.Robot) -> None:
    """The step's QP with a ManipulabilityTask alone (and damping) is min 1/2 lambda |x|^2
    - k grad . x: x = k grad / lambda, grad being d log w/dq (log) or dw/dq."""
    from redundancy.tasks import IKSolver, ManipulabilityTask

    tips: list[str] = list(tiago.tips)
    hands: list[KT.FrameSpec] = list(tips)
    q = np.random.default_rng(2330).uniform(tiago.lower, tiago.upper)
    w, g = KT.stack_manipulability_and_gradient(tiago, q, hands)
    J, *_, slot, comp = kernel_args(tiago, q, hands)
    assert w == pytest.approx(oracle_w(J, slot, comp), rel=1e-10)
    for log, want in ((True, g / w), (False, g)):
        task = ManipulabilityTask(hands, weight=0.5, log=log)
        solver = IKSolver(tiago, [task], solver="compiled", damping=0.1)
        assert solver.compiled
        x = solver.solve(q)
        np.testing.assert_allclose(x, 0.5 * want / 0.1, rtol=1e-9, atol=1e-12)


def test_the_pure_python_path_gives_the_compiled_values(tiago: rd.Robot) -> None:
    """With NUMBA_DISABLE_JIT=1 both new kernels run as Python and give the compiled
    values (to rounding)."""
    q = np.random.default_rng(2340).uniform(tiago.lower, tiago.upper)
    args = kernel_args(tiago, q, list(tiago.tips))
    w_w, g_w = run(WOODBURY, args, tiago.n, False)
    w_c, g_c = run(CHOLESKY, args, tiago.n, True)
    code = (
        "import sys, numpy as np\n"
        "import redundancy as rd\n"
        "from redundancy.kinematics import tree as KT, tree_kernels as TK\n"
        "r = rd.get_model('tiago_dual'); q = np.array([float(v) for v in sys.argv[1:]])\n"
        "st = KT.parse_stack(r, list(r.tips)); t = r.tree\n"
        "_, J = KT.frame_jacobians(r, q, list(st.names))\n"
        "a = (np.ascontiguousarray(J), t.fjoint[st.sel], t.parent, t.types, st.slot, st.comp)\n"
        "g = np.empty(r.n); w = TK.stack_w_gradient_woodbury(*a, g, False)\n"
        "h = np.empty(r.n); v = TK.stack_w_gradient_cholesky(*a, h, True)\n"
        "print(repr(float(w)), *map(repr, g.tolist()))\n"
        "print(repr(float(v)), *map(repr, h.tolist()))\n"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code, *map(repr, q.tolist())], env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split("\n")
    for line, w, g in ((lines[0], w_w, g_w), (lines[1], w_c, g_c)):
        vals = [float(v) for v in line.split()]
        assert vals[0] == pytest.approx(w, rel=1e-13)
        np.testing.assert_allclose(vals[1:], g, rtol=0.0, atol=1e-12 * np.abs(g).max())
