"""The record layouts of the dynamics, tree and geometry kernels (issue 21: no offset is
spelled outside a layout declaration).

Each record's fields tile it, its width is the width of the arrays the kernels allocate,
its fields hold what their names say, and the kernels index it by the constants its
declaration generates: an AST scan of the kernel modules fails when a spelled number
comes back (``C[i, 4]`` instead of ``C[i, _TI_I]``).
"""

from __future__ import annotations

import ast
import inspect
from types import ModuleType
from typing import Any

import numpy as np
import pytest

import redundancy as rd
from redundancy.control import buffers as CB
from redundancy.control import kernels as CK
from redundancy.control import lookahead_kernels as LK
from redundancy.control import plan as CP
from redundancy.control import qp_kernels as QK
from redundancy.control import reach_kernels as RK
from redundancy.dynamics import blocked as BL
from redundancy.dynamics import kernels as DK
from redundancy.geometry import kernels as GK
from redundancy.kinematics import kernels as KK
from redundancy.kinematics import layout as LY
from redundancy.kinematics import tree_kernels as TK
from redundancy.physics import kernels as PK

RECORDS = (
    BL.JOINT_PACK, BL.BODY_ROWS, BL.WORK_ROWS, DK.SPATIAL_INERTIA, TK.TREE_INERTIA, GK.CAPSULE_ROW,
)  # fmt: skip


@pytest.mark.parametrize("layout", RECORDS, ids=lambda x: x.name)
@pytest.mark.parametrize("n", [0, 1, 7, 40])
def test_record_fields_tile_the_record(layout: LY.Layout, n: int) -> None:
    """Fields follow one another without gap or overlap and end at the record's width."""
    o = 0
    for f in layout.fields:
        s = f.slice(n, 0)
        assert s.start == o
        assert s.stop - s.start == int(np.prod(f.shape_at(n, 0)))
        o = s.stop
    assert o == layout.size(n, 0)


@pytest.fixture(scope="module")
def panda() -> rd.Robot:
    return rd.get_model("panda")


def test_blocked_pack_rows_are_joint_pack_records(panda: rd.Robot) -> None:
    c, inertia = panda.chain, panda.inertia
    assert inertia is not None
    packed = BL.pack_bodies(c.parents, c.axes, c.types, inertia.mass, inertia.com, inertia.inertia)
    assert packed.shape == (c.n, BL.JOINT_PACK.size(0, 0))
    assert packed.shape[1] == BL.PACK
    for i in range(c.n):
        row = BL.JOINT_PACK.views(packed[i], 0, 0)
        assert row["mass"][0] == inertia.mass[i]
        assert row["revolute"][0] == (0.0 if c.types[i] == 1 else 1.0)
        R = row["rotation"]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)  # a rotation
        # the centre of mass and the inertia, turned: same length, same trace
        assert np.linalg.norm(row["com"]) == pytest.approx(np.linalg.norm(inertia.com[i]))
        xx, _, _, yy, _, zz = row["inertia"]
        assert xx + yy + zz == pytest.approx(np.trace(inertia.inertia[i]), rel=1e-14)


@pytest.mark.parametrize("n", [1, 7, 40])
def test_blocked_work_buffer_is_work_rows(n: int) -> None:
    """work_size is WORK_ROWS in rows of LANES; the current body's rows are a BODY_ROWS
    record (what the kernel copies to and from each joint's record); M ends the buffer."""
    assert BL.work_size(n) == BL.WORK_ROWS.size(n, 0) * BL.LANES
    cur = [f for f in BL.WORK_ROWS.fields if f.name.startswith("cur_")]
    assert [f.name.removeprefix("cur_") for f in cur] == list(BL.BODY_ROWS.names)
    start = cur[0].offset(n, 0)
    for f, g in zip(cur, BL.BODY_ROWS.fields, strict=True):
        assert (f.offset(n, 0) - start, f.size(n, 0)) == (g.offset(n, 0), g.size(n, 0))
    assert BL.WORK_ROWS["records"].shape_at(n, 0) == (n, BL.BODY_ROWS.size(0, 0))
    assert BL.WORK_ROWS["M"].slice(n, 0).stop == BL.WORK_ROWS.size(n, 0)


def test_spatial_inertia_record_holds_the_composite(panda: rd.Robot) -> None:
    """comp is (n, INERTIA_WIDTH) wherever it is allocated, and after the forward pass
    its row 0 is the whole arm: total mass, first moment sum m_i c_i, and inertia about
    the world origin sum R I R^T + m (|c|^2 E - c c^T)."""
    c, inertia = panda.chain, panda.inertia
    assert inertia is not None
    n = c.n
    assert DK.SPATIAL_INERTIA.size(0, 0) == DK.INERTIA_WIDTH
    frames, _, S, comp, *_ = DK.work_arrays(n, c.m)
    assert comp.shape == (n, DK.INERTIA_WIDTH)
    # (the MuJoCo plant's Newton-Euler pass keeps no composite record: issue 24)
    assert "comp" not in PK.PLANT_WORK.names
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    DK.bodies_in_world(q, c.parents, c.axes, c.types, inertia.mass, inertia.com,
                       inertia.inertia, frames, S, comp)  # fmt: skip
    h = np.zeros(3)
    I_o = np.zeros((3, 3))
    for i in range(n):
        R, p = frames[i, :3, :3], frames[i, :3, 3]
        ci = R @ inertia.com[i] + p
        Ib = np.triu(inertia.inertia[i]) + np.triu(inertia.inertia[i], 1).T
        h += inertia.mass[i] * ci
        I_o += R @ Ib @ R.T + inertia.mass[i] * (ci @ ci * np.eye(3) - np.outer(ci, ci))
    rec = DK.SPATIAL_INERTIA.views(comp[0], 0, 0)
    assert rec["m"][0] == pytest.approx(inertia.mass.sum(), rel=1e-14)
    np.testing.assert_allclose(rec["h"], h, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(rec["I_o"], I_o, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(rec["I_o"], rec["I_o"].T)


def test_capsule_rows_are_capsule_row_records(panda: rd.Robot) -> None:
    geo, frames = GK.pack_geometry(panda)
    assert geo.shape == (len(panda.geometry), GK.CAPSULE_ROW.size(0, 0)) == (len(frames), GK.ROW)
    for row, g in zip(geo, panda.geometry, strict=True):
        v = GK.CAPSULE_ROW.views(row, 0, 0)
        np.testing.assert_array_equal(v["a"], g.capsule.a)
        np.testing.assert_array_equal(v["b"], g.capsule.b)
        assert v["radius"][0] == g.capsule.radius


# -- no spelled offsets -------------------------------------------------------

#: (module, {array name: its record layout, or None for a carved buffer that takes no
#: number at all}, functions where a name means another array)
_BLOCKED: dict[str, LY.Layout | None] = {
    "W": BL.WORK_ROWS, "P": BL.JOINT_PACK, "packed": BL.JOINT_PACK, "rec": BL.BODY_ROWS,
    "sj": BL.BODY_ROWS,
}  # fmt: skip
SCANS: tuple[tuple[ModuleType, dict[str, LY.Layout | None], tuple[str, ...]], ...] = (
    # pack_bodies's P is a joint's (4, 4) origin; it writes its rows by the fields' views
    (BL, _BLOCKED, ("pack_bodies",)),
    # contract_mass_derivative's C holds the cross products S_j x S_k, not inertias
    (DK, {"comp": DK.SPATIAL_INERTIA, "C": DK.SPATIAL_INERTIA}, ("contract_mass_derivative",)),
    (TK, {"C": TK.TREE_INERTIA}, ()),
    (GK, {"geo": GK.CAPSULE_ROW, "obs": GK.CAPSULE_ROW}, ()),
    *(
        (mod, dict.fromkeys(("fb", "ib", "sc", "st", "law", "floats", "ints", "work")), ())
        for mod in (KK, CK, QK, LK, RK, CP, PK)
    ),
)


def _field_at(layout: LY.Layout, entry: int) -> str | None:
    """The field holding ``entry`` of a record (sizes at n = m = 0)."""
    for f in layout.fields:
        s = f.slice(0, 0)
        if s.start <= entry < s.stop:
            return f.name
    return None


def _spelled(index: ast.AST, names: dict[str, Any], layout: LY.Layout | None) -> list[str]:
    """The spelled numbers of a subscript's index. A number is allowed only as ``F + k``
    with F a module constant (a field's offset) and F + k inside the same field (the
    end of a slice may be the field's end), or as the n or m of ``at(F, n, m)``; a
    carved buffer (layout None) takes no other."""
    allowed: set[int] = set()
    problems: list[str] = []
    uppers = {id(s.upper) for s in ast.walk(index) if isinstance(s, ast.Slice) and s.upper}
    for call in ast.walk(index):  # at(F, n, m): n and m are sizes, not offsets
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "at":
            allowed |= {id(a) for a in call.args[1:]}
    for node in ast.walk(index):
        if not (
            layout is not None and isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add)
            and isinstance(node.left, ast.Name) and isinstance(node.right, ast.Constant)
        ):  # fmt: skip
            continue
        base = names.get(node.left.id)
        k = node.right.value
        if not isinstance(base, int) or not isinstance(k, int):
            continue
        last = base + k - (1 if id(node) in uppers else 0)
        field = _field_at(layout, base)
        if field is None or _field_at(layout, last) != field:
            problems.append(f"{ast.unparse(node)} leaves field {field!r}")
        allowed.add(id(node.right))
    for node in ast.walk(index):
        if (
            isinstance(node, ast.Constant) and isinstance(node.value, int)
            and not isinstance(node.value, bool) and id(node) not in allowed
        ):  # fmt: skip
            problems.append(f"spelled number {node.value}")
    return problems


def _offenders(
    source: str, names: dict[str, Any], arrays: dict[str, LY.Layout | None], skip: tuple[str, ...]
) -> list[str]:
    out = []
    for fn in ast.walk(ast.parse(source)):
        if not isinstance(fn, ast.FunctionDef) or fn.name in skip:
            continue
        for node in ast.walk(fn):
            if (
                isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name)
                and node.value.id in arrays
            ):  # fmt: skip
                for p in _spelled(node.slice, names, arrays[node.value.id]):
                    out.append(f"{fn.name}:{node.lineno} {ast.unparse(node)}: {p}")
    return out


@pytest.mark.parametrize("scan", SCANS, ids=lambda s: s[0].__name__)
def test_kernels_spell_no_offset(
    scan: tuple[ModuleType, dict[str, LY.Layout | None], tuple[str, ...]],
) -> None:
    module, arrays, skip = scan
    assert _offenders(inspect.getsource(module), vars(module), arrays, skip) == []


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        ("C[i, 4]", "spelled number 4"),  # the tree composite's I_o xx, by number
        ("C[_TI_H + 3]", "leaves field 'h'"),  # h has 3 entries
        ("P[13]", "spelled number 13"),  # the packed mass
        ("W[(_CUR_S + 13) * L + ln]", "leaves field 'cur_S'"),  # cur_I_o's yz, from S
        ("W[(_CUR_H + 1) * L + 1]", "spelled number 1"),
        ("obs[oi, _A:_A + 4]", "leaves field 'a'"),
        ("law[0]", "spelled number 0"),  # a carved buffer takes no number
    ],
)
def test_the_scan_finds_a_spelled_offset(line: str, reason: str) -> None:
    """The scan is live: each line, written into a kernel, is reported."""
    names = {**vars(BL), **vars(TK), **vars(GK)}
    arrays: dict[str, LY.Layout | None] = {
        "C": TK.TREE_INERTIA, "P": BL.JOINT_PACK, "W": BL.WORK_ROWS, "obs": GK.CAPSULE_ROW,
        "law": None,
    }  # fmt: skip
    found = _offenders(f"def kernel():\n    x = {line}\n", names, arrays, ())
    assert any(reason in f for f in found), found
    # and the same line written with the generated constants passes
    assert _offenders("def kernel():\n    x = C[i, _TI_I + 5]\n", names, arrays, ()) == []


def test_control_layouts_are_declared_in_control() -> None:
    """The laws' layouts (gains included) are declared in control.buffers; the chain's
    module only forwards the old names to them (the same objects)."""
    for name in ("PLAN_FLOATS", "BOX_QP_LAW", "POSTURE_QP_LAW", "STEP_SCRATCH", "LAW"):
        layout = getattr(CB, name)
        assert getattr(LY, name) is layout
        assert name not in inspect.getsource(LY).split("_CONTROL_LAYOUTS")[0]
    assert CB.BOX_QP_LAW.names[1 : 1 + len(CB.BOX_QP_GAINS)] == CB.BOX_QP_GAINS


# -- the pure-Python path ---------------------------------------------------

_SCRIPT = """
import json
import numpy as np
import redundancy as rd
from redundancy.dynamics import dynamic_manipulability_and_gradient, gravity_torque, mass_matrix
from redundancy.dynamics.tree import tree_mass_matrix_and_gravity
from redundancy.models import example_urdf, load_urdf

panda = rd.get_model("panda")
Q = np.random.default_rng(0).uniform(panda.lower, panda.upper, size=(20, 7))
w, g = dynamic_manipulability_and_gradient(panda, Q[0])
tree = load_urdf(example_urdf("panda_description/urdf/panda.urdf"), collision=False)
Mt, gt = tree_mass_matrix_and_gravity(tree, Q[1])
out = {"batch": mass_matrix(panda, Q, threads=1).ravel().tolist(),
       "single": mass_matrix(panda, Q[0]).ravel().tolist(),
       "gravity": gravity_torque(panda, Q[0]).tolist(), "w_d": [float(w), *g.tolist()],
       "tree": [*Mt.ravel().tolist(), *gt.tolist()]}
print(json.dumps(out))
"""


@pytest.mark.slow
def test_pure_python_path_reads_the_records_alike() -> None:
    """With NUMBA_DISABLE_JIT=1 the record kernels (blocked M(q), the spatial-inertia
    record, the tree composite) run as plain Python and give the compiled numbers."""
    import json
    import os
    import subprocess
    import sys

    results = []
    for jit_off in ("1", "0"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit_off)
        proc = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True,
                              text=True, timeout=600)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-3000:]
        results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    plain, compiled = results
    assert plain.keys() == compiled.keys()
    for key in plain:  # equal to rounding: the compiled kernels reassociate sums (fastmath)
        scale = np.max(np.abs(compiled[key]))  # an entry near 0 is rounding of the others
        np.testing.assert_allclose(plain[key], compiled[key], rtol=1e-10, atol=1e-13 * scale,
                                   err_msg=key)  # fmt: skip
