"""Hostile input at every boundary (issue 13): one-line errors, no silent wrong answer,
no lost or poisoned work. Each test stands for a class of defects, not one case."""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import redundancy as rd
from redundancy.analysis.design import parse_grid
from redundancy.analysis.workspace import PlanarArm3R, workspace_map
from redundancy.cli.common import finite_number, parse_floats, whole_number
from redundancy.cli.main import main
from redundancy.cli.view import exposure_warning, is_loopback
from redundancy.control.registry import make_controller
from redundancy.errors import InputError, ModelError, NumericalError, SimulationError
from redundancy.models import load_urdf
from redundancy.parsing import NUMBER_PATTERN, parse_number, parse_row
from redundancy.simulation import Result, get_scenario, simulate
from redundancy.simulation.trajectory import Trajectory
from redundancy.viewer.address import listen_host
from robot_data import erd_urdf


def _one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("redundancy: error: "), err
    return lines[0]


# -- result files ------------------------------------------------------------------


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("run")
    result = get_scenario("yoshikawa-fig3").run(duration=0.5)
    return result.save_npz(folder / "run.npz"), result.save_csv(folder / "run.csv")


def _npz_variant(src: Path, dst: Path, **changes: object) -> Path:
    with np.load(src) as data:
        arrays = {k: data[k] for k in data.files}
    for k, v in changes.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = np.asarray(v)
    np.savez(dst, **arrays)  # type: ignore[arg-type]
    return dst


def test_bad_result_files_are_refused_in_one_line(
    saved_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    npz, csv = saved_run
    raw = npz.read_bytes()
    text = csv.read_text().splitlines()
    with np.load(npz) as data:
        q = data["q"]
    files = {
        "truncated.npz": raw[: len(raw) // 2],
        "text.npz": b"not an archive\n",
        "empty.npz": b"",
        "truncated.csv": "\n".join(text[:1]),
        "badmeta.csv": "\n".join(["# {not json", *text[1:]]),
        "ragged.csv": "\n".join([*text[:4], "1,2,3"]),
        "words.csv": "\n".join([*text[:4], text[4].replace("0", "x", 1)]),
        "binary.csv": b"# {}\n\xff\xfe\x00\x00",
    }
    paths = []
    for name, content in files.items():
        p = tmp_path / name
        p.write_bytes(content if isinstance(content, bytes) else content.encode())
        paths.append(p)
    paths += [
        _npz_variant(npz, tmp_path / "nokeys.npz", q=None, w=None),
        _npz_variant(npz, tmp_path / "nometa.npz", meta=None),
        _npz_variant(npz, tmp_path / "badmeta.npz", meta="{oops"),
        _npz_variant(npz, tmp_path / "listmeta.npz", meta="[1, 2]"),
        _npz_variant(npz, tmp_path / "typemeta.npz", meta='{"robot": 3}'),
        _npz_variant(npz, tmp_path / "shapes.npz", q=q[:3]),
        _npz_variant(npz, tmp_path / "nan.npz", q=q * np.nan),
        _npz_variant(npz, tmp_path / "objects.npz", w=np.array([{}, None], dtype=object)),
    ]
    for p in paths:
        with pytest.raises(InputError) as exc:
            Result.load(p)
        assert str(p) in str(exc.value) and "\n" not in str(exc.value)
        # the viewer refuses it before starting its server
        line = _one_line_error(capsys, ["view", "--result", str(p), "--port", "0"])
        assert str(p) in line
    assert Result.load(npz).equals(Result.load(csv), tol=1e-12)


# -- output paths, numbers on the command line ----------------------------------------


def test_output_paths_are_checked_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a_file = tmp_path / "x.npz"
    a_file.write_text("")
    for argv in (
        ["simulate", "yoshikawa-fig3", "--out", "/dev/null"],
        ["workspace", "yoshikawa-fig3", "--out", str(a_file)],
        ["workspace", "yoshikawa-fig3", "--out", str(a_file / "below")],
        ["benchmark", "reaching", "--out", str(a_file), "--trials", "1"],
        ["design", "--grid", "l0=0.7;l1=0.6;l2=0.85;l3=0.2", "--out", str(a_file)],
        ["reproduce", "--out", str(a_file)],
        ["simulate", "yoshikawa-fig3", "--animate", str(tmp_path / "missing" / "a.gif")],
    ):
        line = _one_line_error(capsys, argv)
        assert "--out" in line or "--animate" in line


@pytest.mark.parametrize(
    "argv",
    [
        ["benchmark", "reaching", "--seed", "-1"],
        ["benchmark", "reaching", "--trials", "1e3"],
        ["benchmark", "reaching", "--trials", "0"],
        ["benchmark", "reaching", "--trials", "100000000000"],
        ["simulate", "yoshikawa-fig3", "--dt", "nan"],
        ["simulate", "yoshikawa-fig3", "--k1", "inf"],
        ["simulate", "yoshikawa-fig3", "--duration", "1e999"],
        ["workspace", "panda", "--resolution", "99999999999999999999999"],
        ["workspace", "panda", "--chunks", "9223372036854775807"],
        ["analyze", "yoshikawa-fig3", "--q", "0,nan,0"],
        ["self-motion", "yoshikawa-fig3", "--position", "0.5,0.5", "--step", "1e-300"],
    ],
)
def test_bad_numbers_are_one_line_errors(
    capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    _one_line_error(capsys, argv)


def test_debug_shows_the_traceback() -> None:
    with pytest.raises(ModelError):
        main(["--debug", "analyze", "no-such-model", "--q", "0"])


# -- design grids ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "grid, message",
    [
        ("l0=0.7;l1=1e300;l2=0.85;l3=0.2", "at most"),
        ("l0=0.7;l1=nan;l2=0.85;l3=0.2", "finite"),
        ("l0=0.7;l1=inf;l2=0.85;l3=0.2", "finite"),
        ("l0=0.7;l1=0.5:0.7:1e9;l2=0.85;l3=0.2", "variants"),
        ("l0=0.7;l1=0.5:0.7:1001;l2=0.5:0.9:1000;l3=0.2", "variants"),
        ("l0=0.7;l1=0.5;l1=0.6;l2=0.85;l3=0.2", "twice"),
        ("l0=0.7;l1=0;l2=0.85;l3=0.2", "> 0"),
    ],
)
def test_design_grids_refuse_what_they_cannot_rank(grid: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        parse_grid(grid)


def test_design_files_refuse_non_finite_lengths(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "d.csv"
    f.write_text("l0,l1,l2,l3\n0.7,0.6,0.85,0.2\n0.7,nan,0.85,0.2\n")
    assert f"{f}:3:" in _one_line_error(capsys, ["design", "--file", str(f)])
    with pytest.raises(InputError):
        PlanarArm3R(0.7, float("inf"), 0.85, 0.2)


# -- times ----------------------------------------------------------------------------


def test_a_zero_duration_is_not_the_default(capsys: pytest.CaptureFixture[str]) -> None:
    sc = get_scenario("yoshikawa-fig3")
    with pytest.raises(InputError, match="duration"):
        sc.run(duration=0.0)
    _one_line_error(capsys, ["simulate", "yoshikawa-fig3", "--duration", "0"])
    assert "longer than the duration" in _one_line_error(
        capsys, ["simulate", "yoshikawa-fig3", "--dt", "20"]
    )
    assert len(sc.run(duration=0.05)) == 6  # dt = 0.01: t = 0 ... 0.05


class _TurnsNaN(Trajectory):
    """A line that becomes NaN after t = 0.3 s (a user's trajectory gone wrong)."""

    duration = 1.0

    def __init__(self, start: np.ndarray | None = None) -> None:
        self.start = np.zeros(3) if start is None else start

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        p = self.start + np.array([0.0, -0.01 * t, 0.0])
        return (p * np.nan if t > 0.3 else p), np.array([0.0, -0.01, 0.0])

    def anchored(self, start: np.ndarray) -> Trajectory:
        return _TurnsNaN(start)


def test_a_trajectory_that_turns_nan_keeps_the_run_so_far() -> None:
    arm = rd.get_model("yoshikawa-fig3")
    ctrl = make_controller("manipulability", arm, k1=1.0)
    with pytest.raises(SimulationError, match="not finite") as exc:
        simulate(ctrl, _TurnsNaN(), np.radians([-90.0, 175.0, 0.0]))
    partial = exc.value.result
    assert isinstance(partial, Result) and not partial.completed
    assert 25 <= len(partial) <= 31 and np.all(np.isfinite(partial.q))


# -- huge numbers, gradients at the singularity -------------------------------------------


def _urdf(tmp: Path, origin: str, lim: str = "1") -> Path:
    p = tmp / "huge.urdf"
    p.write_text(
        '<robot name="huge"><link name="a"/><link name="b"/><link name="c"/>'
        '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/>'
        f'<origin xyz="{origin}"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        '<joint name="j2" type="prismatic"><parent link="b"/><child link="c"/>'
        f'<axis xyz="1 0 0"/><limit lower="-{lim}" upper="{lim}" effort="1" velocity="1"/>'
        "</joint></robot>"
    )
    return p


def test_huge_numbers_give_an_error_or_a_number(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    huge = _urdf(tmp_path, "1e308 0 0")
    with pytest.raises(ModelError, match="1e\\+06 m"):
        load_urdf(huge)
    assert "1e+06 m" in _one_line_error(capsys, ["analyze", "--urdf", str(huge), "--q", "0,0"])
    arm = load_urdf(_urdf(tmp_path, "1 0 0", lim="1e308"), task="x,y")
    assert rd.manipulability(arm, [0.3, 2.0]) == pytest.approx(2.0, rel=1e-12)  # w = |q2|
    for q in ([0.3, 1e300], [[0.3, 1.0], [0.3, 1e300]]):
        with pytest.raises(NumericalError, match="overflowed"):
            rd.manipulability(arm, q)
        with pytest.raises(NumericalError):
            rd.manipulability_and_gradient(arm, q)
    with pytest.raises(NumericalError):
        rd.analyze(arm, [0.3, 1e300])


def _fig3_gradient_limit() -> np.ndarray:
    """d w / d q approached along q = (0, s, s), s -> 0+, from the closed form of w
    (an independent formula: planar 3R, the 2 x 2 Gram determinant), by central
    differences at s = 1e-5 (the gradient is smooth there; its change is O(s))."""
    a = PlanarArm3R.from_robot(rd.get_model("yoshikawa-fig3"))

    def w(q: np.ndarray) -> float:
        t1, t2, t3 = q
        c = [np.cos(t1), np.cos(t1 + t2), np.cos(t1 + t2 + t3)]
        s = [np.sin(t1), np.sin(t1 + t2), np.sin(t1 + t2 + t3)]
        lengths = [a.l1, a.l2, a.l3]
        # J columns: d(x, y)/d theta_i for the arm pointing along +y at theta = 0
        cols = []
        for i in range(3):
            cols.append(
                [
                    -sum(lengths[k] * c[k] for k in range(i, 3)),
                    -sum(lengths[k] * s[k] for k in range(i, 3)),
                ]
            )
        J = np.array(cols).T
        return float(np.sqrt(np.linalg.det(J @ J.T)))

    q = np.array([0.0, 1e-5, 1e-5])
    h = 1e-8
    return np.array([(w(q + h * e) - w(q - h * e)) / (2 * h) for e in np.eye(3)])


def test_gradient_is_continuous_into_the_singularity() -> None:
    arm = rd.get_model("yoshikawa-fig3")
    limit = _fig3_gradient_limit()
    np.testing.assert_allclose(limit, [0.0, 0.599, 0.273], atol=2e-3)  # the numbers
    _, g = rd.manipulability_and_gradient(arm, [0.0, 1e-12, 1e-12])
    np.testing.assert_allclose(g, limit, atol=1e-4)
    grads = [rd.manipulability_gradient(arm, [0.0, s, s]) for s in np.logspace(-13, -4, 37)]
    steps = np.abs(np.diff(grads, axis=0)).max()
    assert steps < 1e-4  # no jump anywhere on the way in
    np.testing.assert_allclose(grads[0], limit, atol=1e-4)
    # exactly at the singularity: finite (an element of the generalized gradient)
    assert np.all(np.isfinite(rd.manipulability_gradient(arm, [0.0, 0.0, 0.0])))


# -- URDF chains, tips, tasks -----------------------------------------------------------


def test_a_task_the_chain_cannot_carry_is_refused() -> None:
    pendulum = erd_urdf("double_pendulum.urdf")
    with pytest.raises(ModelError, match=r"task 'pose' has 6 components .* has 2 joints"):
        load_urdf(pendulum, base="base_link", tip="link2", task="pose")
    assert load_urdf(pendulum, base="base_link", tip="link2").task.name == "x"
    so100 = erd_urdf("so_arm_description/urdf/so100.urdf")
    with pytest.raises(ModelError, match="5 joints"):
        load_urdf(so100, task="pose", collision=False)
    assert load_urdf(so100, collision=False).task.name == "position"


@pytest.mark.parametrize(
    "suffix, n, tip",
    [
        ("z1_description/urdf/z1.urdf", 6, "gripperStator"),
        # a quadruped with an arm: the whole tree (issue 20), legs and arm, no gripper
        ("b1_description/urdf/b1-z1.urdf", 18, "gripperStator"),
        ("so_arm_description/urdf/so100.urdf", 5, "gripper"),
    ],
)
def test_default_tips_leave_the_gripper_out(suffix: str, n: int, tip: str) -> None:
    robot = load_urdf(erd_urdf(suffix), collision=False)
    assert robot.n == n and tip in robot.tips
    assert robot.source.endswith(f"-> {tip})") or not robot.is_serial
    assert not any("gripper" in j.lower() or "jaw" in j.lower() for j in robot.joint_names)


def test_an_explicit_tip_may_take_the_gripper() -> None:
    robot = load_urdf(erd_urdf("so_arm_description/urdf/so100.urdf"), tip="jaw", collision=False)
    assert robot.n == 6 and robot.joint_names[-1] == "gripper"


def test_empty_robot_says_what_is_missing() -> None:
    with pytest.raises(ModelError, match="lacks the name attribute of <robot> and any <link>"):
        load_urdf(erd_urdf("ur_description/urdf/ur3.urdf"))


def test_mesh_errors_do_not_tell_which_paths_exist(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    existing = tmp_path / "notes.txt"
    existing.write_text("not a mesh")
    messages = []
    for name in (str(existing), str(tmp_path / "missing.stl"), "package://nowhere/m.stl"):
        p = tmp_path / "r.urdf"
        p.write_text(
            '<robot name="r"><link name="a"/><link name="b"><collision><geometry>'
            f'<mesh filename="{name}"/></geometry></collision></link>'
            '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
            '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
            "</robot>"
        )
        with caplog.at_level(logging.DEBUG), pytest.raises(ModelError) as exc:
            load_urdf(p)
        messages.append(str(exc.value).replace(name, "NAME"))
    assert len(set(messages)) == 1, messages
    out, err = capfd.readouterr()
    assert "Unable to resolve" not in out + err + caplog.text


def test_a_non_loopback_host_is_warned_about(capsys: pytest.CaptureFixture[str]) -> None:
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.0.2.1")
    assert exposure_warning("127.0.0.1") is None
    warning = exposure_warning("0.0.0.0")
    assert warning is not None and "no authentication" in warning and "\n" not in warning
    # 192.0.2.1 (TEST-NET-1) is no address of this machine: refused before serving
    # (the server would otherwise go on trying port after port)
    assert "cannot listen on --host 192.0.2.1" in _one_line_error(
        capsys, ["view", "yoshikawa-fig3", "--host", "192.0.2.1", "--port", "0"]
    )


# -- sweeps: damaged chunks ---------------------------------------------------------------


def _chunk_files(out: Path) -> list[Path]:
    return sorted((out / "chunks").glob("*.npy"))


def test_damaged_sweep_chunks_are_recomputed_to_the_same_map(tmp_path: Path) -> None:
    arm = rd.get_model("yoshikawa-fig3")
    clean = workspace_map(arm, 24, phis=90, chunks=6, out=str(tmp_path / "clean"))
    out = tmp_path / "run"
    first = workspace_map(arm, 24, phis=90, chunks=6, out=str(out))
    assert first.recomputed_chunks == ()
    files = _chunk_files(out)
    assert len(files) == 6
    shape = np.load(files[2]).shape
    raw = files[1].read_bytes()
    files[1].write_bytes(raw[: len(raw) // 2])  # truncated
    np.save(files[2], np.zeros(shape))  # zeros of the right shape
    np.save(files[3], np.full(shape, np.nan))  # NaN of the right shape
    files[4].write_bytes(b"")  # emptied
    files[5].with_suffix(".json").unlink()  # no record (an older sweep's chunk)
    again = workspace_map(arm, 24, phis=90, chunks=6, out=str(out))
    assert again.recomputed_chunks == (1, 2, 3, 4, 5)
    np.testing.assert_array_equal(again.values, clean.values)
    assert again.average == clean.average
    # and the repaired chunks are trusted again
    assert workspace_map(arm, 24, phis=90, chunks=6, out=str(out)).recomputed_chunks == ()


def test_design_output_says_which_chunks_were_recomputed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["design", "--grid", "l0=0.7;l1=0.4:0.8:20;l2=0.85;l3=0.2", "--resolution", "8",
            "--out", str(tmp_path), "--json"]  # fmt: skip
    assert main(argv) == 0
    clean = json.loads(capsys.readouterr().out)
    assert clean["recomputed_chunks"] == []
    chunk = _chunk_files(tmp_path)[1]
    np.save(chunk, np.zeros(np.load(chunk).shape))
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["recomputed_chunks"] == [1] and again["ranking"] == clean["ranking"]
    assert main(argv[:-1]) == 0
    assert "recomputed" not in capsys.readouterr().out  # nothing damaged this time


# -- seeds through the Python API --------------------------------------------------------


@pytest.mark.parametrize("seed", [-1, 1.5, "0", True, None])
def test_bad_seeds_are_input_errors_everywhere(seed: object) -> None:
    from redundancy.reaching import reaching_benchmark

    arm = rd.get_model("yoshikawa-fig3")
    calls = [
        lambda: rd.self_motion(arm, [0.5, 0.5], seed=seed),  # type: ignore[arg-type]
        lambda: workspace_map(rd.get_model("panda"), 4, samples=32, chunks=2, seed=seed),  # type: ignore[arg-type]
        lambda: reaching_benchmark("panda", 2, seed),  # type: ignore[arg-type]
    ]
    for call in calls:
        with pytest.raises(InputError, match="seed must be a whole number >= 0"):
            call()


def test_huge_masses_are_refused_where_they_are_read(tmp_path: Path) -> None:
    body = (
        '<robot name="m"><link name="a"/><link name="b"><inertial><mass value="{m}"/>'
        '<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    p = tmp_path / "m.urdf"
    for m, i, what in (("1e308", "1", "mass"), ("1", "1e308", "inertia")):
        p.write_text(body.format(m=m, i=i))
        # before: "M(q) is not positive definite ... some joint moves no mass"
        with pytest.raises(ModelError, match=f"link 'b' inertial: body {what} must be"):
            load_urdf(p)


def test_huge_counts_from_floats_are_estimated_not_overflowed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # a waypoint at t = 1e308 s: the step count is inf, which round() used to raise on
    f = tmp_path / "w.csv"
    f.write_text("t,x,y\n0,0,0\n1e308,0,0\n")
    line = _one_line_error(
        capsys, ["simulate", "yoshikawa-fig3", "--q0", "-1.5708,3.05,0", "--waypoints", str(f)]
    )
    assert "would need inf GiB" in line
    run = get_scenario("yoshikawa-fig3").run(duration=0.2)
    with pytest.raises(InputError, match="GiB"):
        run.sample(1e300)


def test_huge_text_tables_are_refused_before_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # sparse files: 600 MB on paper, nothing on disk; parsing would need about 4.8 GB
    for name, argv in (
        ("w.csv", ["simulate", "yoshikawa-fig3", "--q0", "-1.5708,3.05,0", "--waypoints"]),
        ("r.csv", ["view", "--port", "0", "--result"]),
    ):
        f = tmp_path / name
        with f.open("wb") as fh:
            fh.truncate(600 * 2**20)
        assert "GiB" in _one_line_error(capsys, [*argv, str(f)])


# == round 2 (issue 26) ===========================================================

# -- numbers read strictly: "1_0" is not 10, a full-width "１" is not 1 ---------------------

# characters float() reads as part of a number that the strict rule refuses, and others
_LENIENT = ["1_0", "１", "٣", "१.५", "1e1_0", "0_0.5", "1\u00a0", "\u20071", "1\u3000"]
_NUMBER_ALPHABET = "0123456789+-.eE_ \t\u00a0１٣xinfaINFAty"


@given(st.text(alphabet=_NUMBER_ALPHABET, max_size=8))
@settings(max_examples=400, deadline=None)
def test_the_strict_reader_takes_exactly_the_ascii_grammar(text: str) -> None:
    """parse_number accepts what NUMBER_PATTERN describes (blanks around it aside), gives
    float()'s value then, refuses the rest; inf and nan only with finite=False. The fast
    path of CSV rows (parse_row) agrees with it on every text."""
    token = text.strip(" \t\r\n")
    plain = NUMBER_PATTERN.fullmatch(token) is not None
    special = token.lower().lstrip("+-") in ("inf", "infinity", "nan") and (
        len(token) - len(token.lstrip("+-")) <= 1
    )
    for finite in (True, False):
        ok = (plain and (not finite or math.isfinite(float(token)))) or (special and not finite)
        if ok:
            value = parse_number(text, "x", finite=finite)
            assert value == float(token) or (math.isnan(value) and math.isnan(float(token)))
            assert parse_row([text], "f", line=2, finite=finite)[0] == value or math.isnan(value)
        else:
            with pytest.raises(InputError, match=r"^x: "):
                parse_number(text, "x", finite=finite)
            with pytest.raises(InputError, match="f line 2, column 1: "):
                parse_row([text], "f", line=2, finite=finite)


@pytest.mark.parametrize("token", _LENIENT)
def test_lenient_spellings_are_refused_and_named(token: str) -> None:
    assert math.isfinite(float(token))  # what float() makes of it: a number
    with pytest.raises(InputError) as exc:
        parse_number(token, "--dt")
    message = str(exc.value)
    assert message.startswith("--dt: ") and repr(token) in message and "\n" not in message
    assert "ASCII digits" in message  # says what is valid
    assert ("U+" in message) or ("underscores" in message)  # and what was wrong


@pytest.mark.parametrize(
    "argv, token",
    [
        (["analyze", "panda", "--q", "1_0,0,0,-1,0,1,0"], "1_0"),
        (["analyze", "panda", "--q", "0,0,0,-1,0,1,１"], "１"),
        (["analyze", "panda", "--q", "0,0,0,-1,0,1\u00a00"], "1\u00a00"),
        (["reach", "panda", "--dt", "1_0"], "1_0"),
        (["reach", "panda", "--gain", "２"], "２"),
        (["reach", "panda", "--max-steps", "1_000"], "1_000"),
        (["benchmark", "reaching", "--trials", "１0"], "１0"),
        (["workspace", "panda", "--resolution", "٣0"], "٣0"),
        (["view", "panda", "--port", "8_080"], "8_080"),
        (["self-motion", "yoshikawa-fig3", "--position", "0.5,0_5"], "0_5"),
        (["design", "--grid", "l0=0.7;l1=0_5;l2=0.85;l3=0.2"], "0_5"),
    ],
)
def test_command_line_numbers_are_read_strictly(
    capsys: pytest.CaptureFixture[str], argv: list[str], token: str
) -> None:
    line = _one_line_error(capsys, argv)
    assert repr(token) in line and "ASCII digits" in line, line


def test_the_strict_reader_gives_what_float_gives_for_plain_numbers() -> None:
    assert parse_floats(" -0.5, 1e-3 2.,.25\t+3 ", "--q").tolist() == [-0.5, 1e-3, 2.0, 0.25, 3.0]
    assert finite_number("1.5e-3") == 1.5e-3 and whole_number("+12") == 12
    assert parse_number("-inf", "x", finite=False) == -math.inf
    with pytest.raises(InputError, match="finite"):
        parse_number("1e999", "x")  # overflows to inf


def test_a_waypoint_time_typed_1_0_is_refused_not_run_to_10_s(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # before: the run went on to t = 10 s without a word
    robot = rd.get_model("yoshikawa-fig3")
    q0 = "0.3,1.2,0.9"
    p = rd.tool_pose(robot, np.array([0.3, 1.2, 0.9]))[:3, 3]
    rows = [f"0,{p[0]:.6f},{p[1]:.6f}", f"{{t}},{p[0] - 0.05:.6f},{p[1] + 0.05:.6f}"]
    f = tmp_path / "w.csv"
    for t in ("1_0", "１0", "1 0"):
        f.write_text("\n".join(["t,x,y", rows[0], rows[1].format(t=t)]) + "\n")
        line = _one_line_error(capsys, ["simulate", "yoshikawa-fig3", "--q0", q0,
                                        "--waypoints", str(f)])  # fmt: skip
        assert "line 3, column t" in line and repr(t) in line
    f.write_text("\n".join(["t,x,y", rows[0], rows[1].format(t="1.0")]) + "\n")
    assert main(["simulate", "yoshikawa-fig3", "--q0", q0, "--waypoints", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["summary"]["duration"] == pytest.approx(1.0)


def test_result_and_design_files_are_read_strictly(
    saved_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, csv = saved_run
    lines = csv.read_text().splitlines()
    fields = lines[3].split(",")
    fields[1] = "0_5"
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([*lines[:3], ",".join(fields), *lines[4:]]) + "\n")
    with pytest.raises(InputError, match="line 4, column q0: '0_5' is not a number"):
        Result.load(bad)
    # inf and nan are values of a run (clearance without obstacles): still read
    fields = lines[3].split(",")
    fields[lines[1].split(",").index("clearance")] = "-inf"
    bad.write_text("\n".join([*lines[:3], ",".join(fields), *lines[4:]]) + "\n")
    assert Result.load(bad).clearance[1] == -math.inf
    d = tmp_path / "d.csv"
    d.write_text("l0,l1,l2,l3\n0.7,0.6,0.85,0.2\n0.7,0.６,0.85,0.2\n")
    line = _one_line_error(capsys, ["design", "--file", str(d)])
    assert f"{d}:3: column l1" in line and "U+FF16" in line


# -- the viewer's --host: normalised once, served as checked -------------------------------


@pytest.mark.parametrize(
    "typed, served",
    [("[::1]", "::1"), ("localhost ", "localhost"), ("::ffff:127.0.0.1", "127.0.0.1"),
     (" 127.0.0.1\t", "127.0.0.1"), ("0:0:0:0:0:0:0:1", "::1"), ("LocalHost", "localhost"),
     ("[ ::1 ]", "::1"), ("0.0.0.0", "0.0.0.0")],
)  # fmt: skip
def test_host_is_normalised_once(typed: str, served: str) -> None:
    assert listen_host(typed) == served
    assert listen_host(served) == served  # normal already
    assert is_loopback(typed) == (served != "0.0.0.0")  # ::ffff:127.0.0.1 is loopback


@pytest.mark.parametrize("typed", ["", "  ", "[]", "[localhost]", "[127.0.0.1"])
def test_hosts_that_name_nothing_are_refused_in_one_line(
    capsys: pytest.CaptureFixture[str], typed: str
) -> None:
    line = _one_line_error(capsys, ["view", "yoshikawa-fig3", "--host", typed, "--port", "0"])
    assert "host" in line


def _ipv6_loopback() -> bool:
    import socket

    try:
        with socket.socket(socket.AF_INET6, socket.SOCK_STREAM) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False


def _start_view(host: str) -> tuple[subprocess.Popen[str], queue.Queue[str]]:
    """`redundancy view` on ``host`` in a new process; its stdout lines arrive in the
    queue ("" once it has closed)."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1] / "src"))
    proc = subprocess.Popen(
        [sys.executable, "-m", "redundancy", "view", "yoshikawa-fig3", "--host", host,
         "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    lines: queue.Queue[str] = queue.Queue()

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.put(line)
        lines.put("")

    threading.Thread(target=read, daemon=True).start()
    return proc, lines


def _listening_line(lines: queue.Queue[str], timeout: float) -> str | None:
    """The "viewer for ... at URL" line, or None if the output ended or it did not come
    within ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            line = lines.get(timeout=max(0.01, deadline - time.monotonic()))
        except queue.Empty:
            return None
        if line == "":
            return None
        if line.startswith("viewer for"):
            return line


@pytest.mark.slow
def test_hosts_that_hung_are_served_at_the_address_shown() -> None:
    """Before: these passed the address check, the server was given the raw string and
    tried port after port; nothing listened and nothing was printed, for ever."""
    import urllib.request

    hosts = {"[::1]": "http://[::1]:", "localhost ": "http://localhost:",
             "::ffff:127.0.0.1": "http://127.0.0.1:"}  # fmt: skip
    started = {host: _start_view(host) for host in hosts}  # together: each takes seconds
    try:
        for host, prefix in hosts.items():
            proc, lines = started[host]
            line = _listening_line(lines, timeout=150)
            if host == "[::1]" and not _ipv6_loopback():  # no IPv6 here: refused, not hung
                _, err = proc.communicate(timeout=60)
                assert proc.returncode == 2 and err.startswith("redundancy: error: cannot listen")
                continue
            assert line is not None, (host, proc.poll())
            url = line.split(" at ", 1)[1].split(" ", 1)[0]
            assert url.startswith(prefix), line
            with urllib.request.urlopen(url, timeout=20) as page:
                assert page.status == 200
    finally:
        for proc, _ in started.values():
            proc.terminate()
            proc.communicate(timeout=60)


@pytest.mark.slow
def test_an_address_that_cannot_be_served_is_refused_not_hung() -> None:
    t0 = time.monotonic()
    proc, lines = _start_view("::ffff:192.0.2.1")  # mapped TEST-NET-1: no address of ours
    line = _listening_line(lines, timeout=120)
    _, err = proc.communicate(timeout=60)
    assert line is None and proc.returncode == 2 and time.monotonic() - t0 < 150
    assert err.count("\n") == 1 and err.startswith("redundancy: error: cannot listen on --host")


# -- the memory budget, measured (issue 26, item 7) ----------------------------------------

# Run in a fresh process, so that its peak resident memory (VmHWM, reset by clear_refs
# before the read) is this read's: read a small file of the same kind first (imports,
# caches), then the file under test with the budget set to the estimate (at the edge: it
# must be accepted), and report the peak's growth and the estimate.
_PEAK_CHILD = r"""
import json, os, sys
import numpy as np
import redundancy as rd
from redundancy import memory
from redundancy.simulation import Result, read_waypoints
from redundancy.simulation.result import CSV_ROW_BYTES
from redundancy.simulation.trajectory import WAYPOINT_ROW_BYTES
from redundancy.viewer.plots import curve_plot

kind, path, warm = sys.argv[1:4]
view = kind == "result-npz"  # then also the curve of w that `view --result` draws
if kind.startswith("result"):
    read = Result.load
else:
    task = rd.get_model("panda", task=kind).task
    read = lambda f: read_waypoints(f, task, np.array([0.3, 0.2, 0.5]))
r = read(warm)
if view:
    curve_plot(r.t, r.w, "t [s]")
if view:
    with np.load(path) as data:  # the arrays' bytes, as Result.load counts them
        total = sum(data[k].nbytes for k in data.files)
    estimate = memory.NPZ_BYTES_FACTOR * total + memory.FIXED_BYTES
else:
    per_value, per_row = (8.0, CSV_ROW_BYTES) if kind == "result-csv" else (0.0, WAYPOINT_ROW_BYTES)
    estimate = memory.table_estimate(path, per_value=per_value, per_row=per_row)[0]
os.environ["REDUNDANCY_MEMORY_LIMIT"] = str(int(estimate) + 1)

def hwm():
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) * 1024 for l in fh if l.startswith("VmHWM:"))

with open("/proc/self/clear_refs", "w") as fh:
    fh.write("5")  # the peak (VmHWM) starts again from the resident memory now
base = hwm()
r = read(path)
got = {"peak": hwm() - base, "estimate": estimate - memory.FIXED_BYTES,
       "fixed": memory.FIXED_BYTES, "fields": memory.count_fields(path)[0]}
if view:
    curve_plot(r.t, r.w, "t [s]")
    got["peak_view"] = hwm() - base
print(json.dumps(got))
"""


def _waypoints_csv(path: Path, components: tuple[str, ...], rows: int, short: bool) -> Path:
    """Waypoints of the task's components: ``short`` numbers (1 or 2 digits: the most
    numbers per byte of file) or full-precision ones (how a program writes them)."""
    t = np.arange(1, rows + 1) * (1 if short else 0.001)
    cols = [t] + [np.zeros(rows) if c.startswith("r") else
                  (np.full(rows, 1.0) if short else 0.4 + 1e-7 * np.arange(rows))
                  for c in components]  # fmt: skip
    fmt = ["%d" if short else "%.17g"] + [
        "%d" if short or c.startswith("r") else "%.17g" for c in components
    ]
    np.savetxt(path, np.column_stack(cols), fmt=fmt, delimiter=",",
               header=",".join(["t", *components]), comments="")  # fmt: skip
    return path


def _result(rows: int) -> Result:
    rng = np.random.default_rng(0)
    n, m = 7, 6
    return Result(t=np.arange(rows) * 1e-3, q=rng.normal(size=(rows, n)),
                  qdot=rng.normal(size=(rows, n)), r=rng.normal(size=(rows, m)),
                  r_ref=rng.normal(size=(rows, m)), tracking_error=rng.random(rows),
                  w=rng.random(rows), criterion=rng.random(rows), null_speed=rng.random(rows),
                  k1=np.ones(rows), limit_hit=np.zeros(rows, bool),
                  velocity_hit=np.zeros(rows, bool), clearance=np.full(rows, np.inf),
                  clearance_link=np.full(rows, -1), clearance_obstacle=np.full(rows, -1),
                  meta={"robot": "panda", "controller": "manipulability", "dt": 1e-3})  # fmt: skip


def _peak(kind: str, path: Path, warm: Path) -> dict[str, float]:
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _PEAK_CHILD, kind, str(path), str(warm)],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return dict(json.loads(proc.stdout))


@pytest.mark.parametrize(
    ("task", "rows", "short"),
    [("x", 250_000, True), ("x,y", 200_000, True), ("pose", 100_000, False)],
)
def test_reading_waypoints_peaks_within_the_estimate(
    tmp_path: Path, task: str, rows: int, short: bool
) -> None:
    """A waypoints file read with the budget set to its estimate: accepted, and the peak
    growth of the process's resident memory is within the estimate (and more than 0.4 of
    it: the estimate is measured, not padded). The old reader peaked at 20 to 23 bytes a
    byte of file (about 300 a number); this one at 22 to 30 bytes a number."""
    components = rd.get_model("panda", task=task).task.components
    f = _waypoints_csv(tmp_path / "w.csv", components, rows, short)
    warm = _waypoints_csv(tmp_path / "warm.csv", components, 20, short)
    got = _peak(task, f, warm)
    # the growth is 0.75-0.81 of the estimate here; CI once read 0.497 for "pose", the read
    # reusing memory that the warm-up had freed and malloc kept resident (with that memory
    # trimmed first, the growth is 0.88-0.98 of the estimate): the floor is 0.4
    assert 0.4 * got["estimate"] < got["peak"] <= got["estimate"], got
    assert got["peak"] < 40 * got["fields"]  # the old reader: about 300 bytes a number


@pytest.mark.parametrize("suffix", ["npz", "csv"])
def test_loading_a_result_peaks_within_the_estimate(tmp_path: Path, suffix: str) -> None:
    """A result loaded with the budget set to its estimate: accepted, and the peak is
    within the part of the estimate that grows with the file; with the curve of w that
    `view --result` draws (for .npz), within the whole estimate. The old loader held every
    series twice (2.0 x the series for .npz, 7.4 x for CSV; the issue measured +2.70 GB
    for 1.41 GB), and the curve cost 260 bytes a point; now 1.07 x and 2.1 x, and the
    curve a fixed 16 to 19 MB."""
    run = _result(150_000 if suffix == "npz" else 60_000)
    save = run.save_npz if suffix == "npz" else run.save_csv
    f, warm = save(tmp_path / f"r.{suffix}"), _result(50).save_npz(tmp_path / "warm.npz")
    if suffix == "csv":
        warm = _result(50).save_csv(tmp_path / "warm.csv")
    got = _peak(f"result-{suffix}", f, warm)
    assert 0.5 * got["estimate"] < got["peak"] <= got["estimate"], got
    if suffix == "npz":
        assert got["peak_view"] <= got["estimate"] + got["fixed"], got


def test_the_budget_refuses_a_file_just_past_its_edge(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """With REDUNDANCY_MEMORY_LIMIT set just below a file's estimate the command is
    refused in one line naming the limit; at the estimate it runs."""
    from redundancy.memory import table_estimate
    from redundancy.simulation.trajectory import WAYPOINT_ROW_BYTES

    f = tmp_path / "w.csv"
    p = rd.tool_pose(rd.get_model("yoshikawa-fig3"), [0.3, 0.6, 0.9])[:3, 3]
    t = np.linspace(0.0, 2.0, 40_000)  # a slow line of 40,000 waypoints from the tool
    np.savetxt(f, np.column_stack([t, p[0] + 0.01 * t, p[1] + 0.0 * t]), delimiter=",",
               header="t,x,y", comments="")  # fmt: skip
    need = table_estimate(f, per_row=WAYPOINT_ROW_BYTES)[0]
    argv = ["simulate", "yoshikawa-fig3", "--q0", "0.3,0.6,0.9", "--waypoints", str(f),
            "--dt", "0.01", "--json"]  # fmt: skip
    monkeypatch.setenv("REDUNDANCY_MEMORY_LIMIT", str(int(need) - 1))
    err = _one_line_error(capsys, argv)
    assert "reading waypoints file" in err and "more than the limit of" in err
    monkeypatch.setenv("REDUNDANCY_MEMORY_LIMIT", str(int(need) + 1))
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)["summary"]
    assert summary["completed"] is True and summary["duration"] == pytest.approx(2.0)
    monkeypatch.setenv("REDUNDANCY_MEMORY_LIMIT", "lots")
    assert "REDUNDANCY_MEMORY_LIMIT must be a size" in _one_line_error(capsys, argv)


def test_a_long_curve_is_drawn_as_its_envelope_with_the_same_image(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The replay's curve of w for a long run is drawn from 2 points per x interval (not
    a million, at 260 bytes each in matplotlib): a subsequence of the curve with every
    interval's extremes, NaN gaps kept, and an image that differs from the full curve's
    by antialiasing only."""
    from redundancy.viewer import plots

    t = np.linspace(0.0, 10.0, 200_000)
    w = 0.3 + 0.1 * np.sin(t) + 0.01 * np.sin(37 * t)
    w[50_000:52_000] = np.nan
    x, y = plots._envelope(t, w)
    assert x.size <= 2 * plots.ENVELOPE_BINS
    assert np.all(np.isin(x, t)) and np.all(np.diff(x) >= 0)  # points of the curve, in order
    assert np.nanmax(y) == np.nanmax(w) and np.nanmin(y) == np.nanmin(w)
    assert np.isnan(y).any()  # the gap
    drawn = plots.curve_plot(t, w, "t [s]").base.astype(int)
    monkeypatch.setattr(plots, "ENVELOPE_BINS", 10**9)  # every point
    full = plots.curve_plot(t, w, "t [s]").base.astype(int)
    assert np.abs(drawn - full).max() <= 48
