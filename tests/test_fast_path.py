"""The unchecked fast path (``Controller.step``, ``CompiledPlan.step``) skips the validation
of values, never of sizes: a q, pose or velocity that does not fit the robot raises
ShapeError, and nothing is read or written outside the law's buffers (issue 26, item 1)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import redundancy as rd
from redundancy.control import LAWS, Controller, make_controller
from redundancy.errors import InputError, ShapeError
from robot_data import erd_urdf

Q_PANDA = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
NU = np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.0])

# Every registry law on the Panda (the URDF one for the laws that need inertia), stepped
# with arguments of wrong sizes in a child process whose allocator checks the heap
# (glibc's MALLOC_CHECK_=3 aborts on a corrupted chunk, MALLOC_PERTURB_ fills freed and
# new memory so that an out-of-bounds read returns garbage, not a plausible number).
CHILD = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import redundancy as rd
    from redundancy.control import LAWS, Controller, make_controller
    from redundancy.errors import InputError, ModelError, ShapeError
    from redundancy.geometry.shapes import Obstacle, Sphere

    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    nu = np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.0])
    catalog = rd.get_model("panda")
    urdf = rd.models.load_urdf(sys.argv[1], tip="panda_link8")
    report = {}
    for name in LAWS:
        robot = catalog
        for robot in (catalog, urdf):
            tool = rd.tool_pose(robot, q)[:3, 3]
            opts = dict(q_ref=q, obstacles=(Obstacle("ball", Sphere(tool + [0, 0.3, 0], 0.05)),))
            try:
                try:
                    law = make_controller(name, robot, **opts)
                except InputError as exc:  # a law with no clearance limit refuses obstacles
                    if "takes no obstacles" not in str(exc):
                        raise
                    law = make_controller(name, robot, q_ref=q)
                break
            except ModelError:  # a dynamic law on the catalog model, which has no inertia
                continue
        T = rd.tool_pose(robot, q)
        good = law.step(q, T, nu).copy()
        bad = [(np.zeros(k), T, nu) for k in (0, 1, 6, 8, 14, 1000)]
        bad += [(q, T, np.zeros(k)) for k in (0, 5, 7)]
        bad += [(q, T[:3, :3].copy(), nu), (q, T[:, :3].copy(), nu), (q, np.eye(5), nu)]
        refused = 0
        for args in bad:
            try:
                law.step(*args)
            except ShapeError:
                refused += 1
        again = law.step(q, T, nu)
        report[name] = [refused, len(bad), bool(np.array_equal(again, good))]
    print(json.dumps(report))
    """
)


def test_every_law_refuses_wrong_sizes_without_touching_memory(tmp_path: Path) -> None:
    env = dict(os.environ, MALLOC_CHECK_="3", MALLOC_PERTURB_="165")
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    panda_urdf = erd_urdf("panda_description/urdf/panda.urdf")
    proc = subprocess.run(
        [sys.executable, str(script), panda_urdf],
        capture_output=True, text=True, env=env, timeout=1800, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(report) == set(LAWS)
    for name, (refused, total, same) in report.items():
        assert refused == total, f"{name}: {total - refused} of {total} wrong sizes accepted"
        assert same, f"{name}: a refused call changed the next answer"


@pytest.fixture(scope="module")
def fused() -> Controller:
    return make_controller("manipulability", rd.get_model("panda"))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(0, 40), which=st.sampled_from(["q", "velocity"]))
def test_any_wrong_length_is_refused_with_the_sizes(fused: Controller, n: int, which: str) -> None:
    expected = 7 if which == "q" else 6
    if n == expected:
        return
    T = rd.tool_pose(fused.robot, Q_PANDA)
    q, nu = (np.zeros(n), NU) if which == "q" else (Q_PANDA, np.zeros(n))
    with pytest.raises(ShapeError) as err:
        fused.step(q, T, nu)
    assert str(err.value) == f"step: {which} values: {n} given, {expected} expected"
    assert isinstance(err.value, InputError)


@pytest.mark.parametrize(
    ("q", "what"),
    [
        (list(Q_PANDA), "got list"),
        (Q_PANDA[None, :], "got (1, 7)"),
        (Q_PANDA.astype(np.float32), "must be float64 arrays"),
    ],
    ids=["list", "2-D", "float32"],
)
def test_arrays_numba_cannot_take_are_refused(fused: Controller, q: object, what: str) -> None:
    T = rd.tool_pose(fused.robot, Q_PANDA)
    # compiled: numba cannot type a list or a 2-D q and the law words the refusal; in
    # numba's pure-Python mode the kernel's own rank check refuses it
    with pytest.raises(ShapeError, match=f"{re.escape(what)}|must be float64 arrays"):
        fused.step(q, T, NU)  # type: ignore[arg-type]


def test_layout_variants_of_the_right_size_still_step(fused: Controller) -> None:
    T = rd.tool_pose(fused.robot, Q_PANDA)
    good = fused.step(Q_PANDA, T, NU).copy()
    strided = np.repeat(Q_PANDA, 2)[::2]
    frozen = Q_PANDA.copy()
    frozen.setflags(write=False)
    for q, pose in ((strided, T), (frozen, T), (Q_PANDA, np.asfortranarray(T))):
        assert np.array_equal(fused.step(q, pose, NU), good)


def test_compiled_plan_checks_its_output_buffer(fused: Controller) -> None:
    plan = fused.plan
    assert plan is not None
    T = rd.tool_pose(fused.robot, Q_PANDA)
    with pytest.raises(ShapeError, match="q_dot values: 3 given, 7 expected"):
        plan.step(Q_PANDA, T, NU, np.empty(3))
    out = np.empty(7)
    plan.step(Q_PANDA, T, NU, out)
    assert np.array_equal(out, fused.step(Q_PANDA, T, NU))


@pytest.mark.parametrize("name", ["mmc", "qp-manipulability", "park"])
def test_python_and_qp_laws_name_the_robot_size(name: str) -> None:
    law = make_controller(name, rd.get_model("panda"))
    T = rd.tool_pose(law.robot, Q_PANDA)
    with pytest.raises(ShapeError, match=r"q values: 8 given, 7 expected|got \(8,\)"):
        law.step(np.append(Q_PANDA, 0.5), T, NU)
