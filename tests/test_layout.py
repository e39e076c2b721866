"""The layout spec of the packed kernel buffers, and the pure-Python path (NUMBA_DISABLE_JIT)."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba as nb
import numpy as np
import pytest

import redundancy as rd
from redundancy.control import buffers as CB
from redundancy.control import kernels as CK
from redundancy.errors import InputError
from redundancy.kinematics import kernels as K
from redundancy.kinematics import layout as LY

#: every packed buffer of the laws: the chain's (kinematics.layout), then the control
#: layouts (control.buffers)
LAYOUTS = (LY.CHAIN_FLOATS, LY.CHAIN_INTS, LY.W_SCRATCH, *CB.LAYOUTS)


@pytest.mark.parametrize("layout", LAYOUTS, ids=lambda x: x.name)
@pytest.mark.parametrize(("n", "m"), [(1, 1), (3, 2), (7, 6), (50, 6)])
def test_fields_tile_the_buffer(layout: LY.Layout, n: int, m: int) -> None:
    """Fields follow one another without gap or overlap, and end at the buffer's size."""
    o = 0
    for f in layout.fields:
        s = f.slice(n, m)
        assert s.start == o
        assert s.stop - s.start == int(np.prod(f.shape_at(n, m)))
        o = s.stop
    assert o == layout.size(n, m)


def test_extended_layouts_begin_with_their_base() -> None:
    for base, ext in (
        (LY.CHAIN_FLOATS, CB.PLAN_FLOATS),
        (LY.CHAIN_INTS, CB.PLAN_INTS),
        (LY.W_SCRATCH, CB.STEP_SCRATCH),
    ):
        assert ext.fields[: len(base.fields)] == base.fields


def test_sizes_are_polynomials_in_n_and_m() -> None:
    s = (LY.n + 1) * 4 * 4 + 2 * LY.m * LY.n + LY.m * LY.m
    assert s(7, 6) == 16 * 8 + 2 * 42 + 36
    assert str(LY.n + 1) == "1 + n"
    with pytest.raises(ValueError, match="degree 2"):
        _ = LY.n * LY.n * LY.m


def test_pack_checks_names_and_shapes() -> None:
    with pytest.raises(InputError, match="no field 'nope'"):
        LY.CHAIN_FLOATS.pack(2, 1, nope=1.0)
    with pytest.raises(InputError, match=r"expected \(2, 3\)"):
        LY.CHAIN_FLOATS.pack(2, 1, axes=np.zeros((3, 2)))
    with pytest.raises(InputError, match="not a scalar"):
        LY.CHAIN_FLOATS["axes"].index(2, 1)


_F_AXES = CB.PLAN_FLOATS["axes"].key
_F_PARENTS = CB.PLAN_FLOATS["parents"].key
_F_K1 = CB.PLAN_FLOATS["k1"].key
_F_XI_EXTRA = CB.PLAN_FLOATS["xi_extra"].key
_F_X = CB.STEP_SCRATCH["X"].key


@nb.njit(cache=False)
def _carved(fb, sc, n, m):  # type: ignore[no-untyped-def]
    x = LY.carve(sc, _F_X, n, m)
    # writes through to sc although x is not read again (an IR-inlined carve lost this write)
    x[m - 1, n - 1] = -1.0
    return (
        LY.carve_readonly(fb, _F_PARENTS, n, m).copy(),
        LY.carve(fb, _F_AXES, n, m).copy(),
        LY.carve(fb, _F_XI_EXTRA, n, m).copy(),
        LY.carve(fb, _F_K1, n, m),
    )


@pytest.mark.parametrize(("n", "m"), [(3, 2), (7, 6)])
def test_compiled_views_are_the_python_views(n: int, m: int) -> None:
    rng = np.random.default_rng(n)
    fb = rng.standard_normal(CB.PLAN_FLOATS.size(n, m))
    sc = np.zeros(CB.STEP_SCRATCH.size(n, m))
    parents, axes, xi_extra, k1 = _carved(fb, sc, n, m)
    py = CB.PLAN_FLOATS.views(fb, n, m)
    np.testing.assert_array_equal(parents, py["parents"])
    np.testing.assert_array_equal(axes, py["axes"])
    np.testing.assert_array_equal(xi_extra, py["xi_extra"])
    assert k1 == py["k1"][0] == fb[CB.PLAN_FLOATS["k1"].index(n, m)]
    assert CB.STEP_SCRATCH.view(sc, "X", n, m)[m - 1, n - 1] == -1.0
    assert np.count_nonzero(sc) == 1


def test_pack_plan_puts_each_value_in_its_field() -> None:
    robot = rd.get_model("panda")
    c = robot.chain
    n, m = c.n, c.m
    vals = {k: np.arange(n) + i for i, k in enumerate(("h2", "q_r", "mid", "inv_range2"))}
    fb, ib, sc = CK.pack_plan(
        c.parents, c.axes, c.types, c.rows, np.arange(6.0), vals["h2"], vals["q_r"],
        vals["mid"], vals["inv_range2"], 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5,
    )  # fmt: skip
    f = CB.PLAN_FLOATS.views(fb, n, m)
    np.testing.assert_array_equal(f["parents"], c.parents)
    np.testing.assert_array_equal(f["axes"], c.axes)
    np.testing.assert_array_equal(f["h1"], np.arange(6.0))
    for k, v in vals.items():
        np.testing.assert_array_equal(f[k], v)
    for i, k in enumerate(("k1", "c_w", "c_l", "rate_cap", "damp_eps", "damp_lmax2", "c_b")):
        assert f[k][0] == 1.5 + i
    iv = CB.PLAN_INTS.views(ib, n, m)
    assert (iv["n"][0], iv["m"][0]) == (n, m)
    np.testing.assert_array_equal(iv["types"], c.types)
    np.testing.assert_array_equal(iv["rows"], c.rows)
    assert sc.shape == (CB.STEP_SCRATCH.size(n, m),)
    assert fb[CK.xi_extra_slice(n)].shape == (n,)
    assert sc[CK.info_slice(n, m)].shape == (CK.INFO_SIZE,)


# -- the pure-Python path ---------------------------------------------------

_SCRIPT = textwrap.dedent(
    """
    import json
    import numpy as np
    import redundancy as rd

    def run():
        out = {}
        panda = rd.get_model("panda")
        q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
        v6 = np.array([0.05, 0.0, 0.01, 0.0, 0.0, 0.0])
        pose = rd.tool_pose(panda, q).copy()
        pose[0, 3] += 0.01
        law = rd.GradientProjection(panda, rd.Manipulability(), k1=1.0, feedback=2.0,
                                    damping=rd.Damping(threshold=0.5, max_damping=0.1))
        out["step"] = law.step(q, pose, v6).tolist()
        out["info"] = [law.info.w, law.info.p, law.info.k1, law.info.null_speed]
        w, g = rd.manipulability_and_gradient(panda, q)
        out["w"] = [float(w), *g.tolist()]
        Q = np.random.default_rng(0).uniform(panda.lower, panda.upper, size=(8, 7))
        W, G = rd.manipulability_and_gradient(panda, Q)
        out["batch"] = [*W.tolist(), *G.ravel().tolist()]
        out["sv"] = rd.singular_values(panda, Q).ravel().tolist()
        res = rd.get_scenario("yoshikawa-fig3").run("manipulability", dt=0.01, duration=0.3)
        out["sim"] = [*res.q[-1].tolist(), *res.w.tolist()]
        return out

    if __name__ == "__main__":
        print(json.dumps(run()))
    """
)


@pytest.mark.slow
def test_pure_python_path_gives_the_compiled_numbers(tmp_path: object) -> None:
    """With NUMBA_DISABLE_JIT=1 the package runs (the views are plain NumPy) and the
    step, w and its gradient, the batch kernels and a simulation give the compiled numbers."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run(
        [sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    plain = json.loads(proc.stdout)
    scope: dict[str, object] = {}
    exec(_SCRIPT, scope)  # the same calls, compiled, in this process
    compiled = scope["run"]()  # type: ignore[operator]
    assert plain.keys() == compiled.keys()
    # equal to rounding: the compiled kinematics reassociate sums (fastmath)
    for key in plain:
        np.testing.assert_allclose(plain[key], compiled[key], rtol=1e-10, atol=1e-12, err_msg=key)
    # the kernels ran compiled here and as plain Python there
    assert K.w_gradient_flat.nopython_signatures


# what gives a borrowed view inside a kernel (kinematics.views)
_BORROWING = {"carve", "carve_readonly", "view", "view_readonly", "unpack_scratch",
              "chain_views", "w_scratch"}  # fmt: skip


def _is_compiled(fn: ast.FunctionDef) -> bool:
    return any("jit" in ast.unparse(d) for d in fn.decorator_list)


def _borrowing_call(node: ast.AST) -> bool:
    if not isinstance(node, ast.Call):
        return False
    f = node.func
    return (f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")) in _BORROWING


def _returns_borrowed(value: ast.AST, borrowed: set[str]) -> bool:
    """The returned value is a borrowed view, or a tuple/subscript holding one (what a call
    computes from views, a scalar, is not)."""
    if _borrowing_call(value):
        return True
    if isinstance(value, ast.Name):
        return value.id in borrowed
    if isinstance(value, ast.Tuple | ast.List):
        return any(_returns_borrowed(e, borrowed) for e in value.elts)
    if isinstance(value, ast.Subscript):  # a slice is a view; an element (info[k]) is not
        sliced = any(isinstance(p, ast.Slice) for p in ast.walk(value.slice))
        return sliced and _returns_borrowed(value.value, borrowed)
    if isinstance(value, ast.Attribute | ast.Starred):
        return _returns_borrowed(value.value, borrowed)
    return False


def test_no_compiled_function_returns_a_borrowed_view() -> None:
    """A carved view holds no reference to its buffer, so a compiled function that Python
    may call must not return one (Python would get an array that does not keep its memory
    alive). The helpers that hand views on (chain_views, ...) are plain functions with an
    overload: from Python they give NumPy views."""
    src = Path(rd.__file__).parent
    offenders = []
    for path in src.rglob("*.py"):
        for fn in ast.walk(ast.parse(path.read_text())):
            if not isinstance(fn, ast.FunctionDef) or not _is_compiled(fn):
                continue
            borrowed = set()
            for node in ast.walk(fn):
                if isinstance(node, ast.Assign) and _borrowing_call(node.value):
                    for t in node.targets:
                        borrowed |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
            for node in ast.walk(fn):
                returned = node.value if isinstance(node, ast.Return) else None
                if returned is not None and _returns_borrowed(returned, borrowed):
                    offenders.append(f"{path.relative_to(src)}:{node.lineno} {fn.name}")
    assert offenders == []


def test_view_helpers_called_from_python_hold_their_buffers() -> None:
    import gc

    n, m = 7, 6
    fb = np.arange(float(CB.PLAN_FLOATS.size(n, m)))
    ib = CB.PLAN_INTS.pack(n, m, n=n, m=m, types=np.zeros(n, np.int64), rows=np.arange(m))
    sc = np.arange(float(CB.STEP_SCRATCH.size(n, m)))
    views = [*K.chain_views(fb, ib)[2:], *K.w_scratch(sc, n, m), *CK.unpack_scratch(sc, n, m)]
    assert K.chain_views(fb, ib)[:2] == (n, m)
    expected = [v.copy() for v in views]
    del fb, ib, sc
    gc.collect()
    junk = [np.full(CB.STEP_SCRATCH.size(n, m), -1.0) for _ in range(50)]  # reuse freed memory
    for v, e in zip(views, expected, strict=True):
        assert v.base is not None
        np.testing.assert_array_equal(v, e)
    assert len(junk) == 50


def test_the_state_buffer_holds_the_plan_buffers() -> None:
    robot = rd.get_model("panda")
    law = rd.GradientProjection(robot, rd.Manipulability(), 1.0)
    plan = law.plan
    assert plan is not None
    n, m = robot.n, robot.m
    st = np.zeros(CB.STEP_STATE.size(n, m))
    fb, sc, qdot = CK.state_views(st, n, m)
    assert fb.size == CB.PLAN_FLOATS.size(n, m) and sc.size == CB.STEP_SCRATCH.size(n, m)
    fb[:] = plan.floats
    q = np.linspace(-0.5, 0.5, n)
    pose, v = rd.tool_pose(robot, q), np.full(6, 0.01)
    CK.step_state(q, pose, v, st, plan.ints)
    ref = np.empty(n)
    CK.step_packed(q, pose, v, plan.floats.copy(), plan.ints, np.zeros_like(plan.scratch), ref)
    np.testing.assert_array_equal(qdot, ref)
    np.testing.assert_array_equal(law.step(q, pose, v), ref)
