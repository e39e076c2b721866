"""A fuzz test over the command-line grammar of every command (hypothesis).

The grammar is read from the parser itself (``build_parser()``: every command and
subcommand, their options, choices, value types and positionals), so a command or
flag added later is fuzzed without a change here. Each invocation mixes valid and
hostile tokens: numbers of every kind (negative, huge, NaN, inf, not numbers),
paths that are files where folders are wanted, folders where files are wanted,
missing paths, truncated or foreign result files, URDFs that are empty or huge.

The contract: an invocation either succeeds (exit 0), or prints exactly one line
``redundancy: error: ...`` on stderr and exits 2. No traceback, no exit 1 for bad
input, no "internal error". Most run in-process (``main(argv)``, fast); the viewer,
which serves until stopped when it succeeds, runs as a subprocess.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from redundancy.cli.common import finite_number, whole_number
from redundancy.cli.main import build_parser, main
from redundancy.models import model_names
from redundancy.simulation import get_scenario, scenario_names
from robot_data import erd_urdf

ROOT = Path(__file__).resolve().parents[1]

# Option values that bound the work of a successful run (used only when the
# option exists on the command, and only as a default: a drawn value comes after
# it and wins). Not a list of the grammar: commands and flags come from the parser.
CHEAP = {"--trials": "2", "--samples": "64", "--resolution": "6", "--chunks": "2",
         "--duration": "0.2"}  # fmt: skip
# Commands that serve until stopped when they succeed: fuzzed in a subprocess.
SERVERS = {("view",)}

# spellings Python's int() and float() read as numbers and this command line refuses:
# digit groups, other scripts' digits, non-ASCII blanks (issue 26)
LENIENT_INTS = ["1_0", "１", "٣", "2\u00a0", "\u20073", "1" * 5000]
LENIENT_FLOATS = ["1_0", "0_0.5", "1e1_0", "１.５", "٣", "१", "0.5\u00a0", "\u30001"]
INTS = ["0", "1", "2", "3", "-1", "1.5", "1e3", "x", "", "9223372036854775807",
        "9223372036854775808", "99999999999999999999999", *LENIENT_INTS]  # fmt: skip
FLOATS = ["0", "0.05", "1", "-1", "-0", "2.5", "20", "1e-300", "1e308", "1e999", "nan",
          "inf", "-inf", "x", "", "0x10", *LENIENT_FLOATS]  # fmt: skip


def _leaves(
    parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """(command path, parser) of every runnable command, read from the parser."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _leaves(sub, (*prefix, name))
            return
    yield prefix, parser


GRAMMAR = dict(_leaves(build_parser()))


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    """Paths of every kind, made once: good and bad inputs, files and folders."""
    d = tmp_path_factory.mktemp("fuzz-files")
    (d / "a-folder").mkdir()
    (d / "text.txt").write_text("hello\n")
    (d / "empty.npz").write_bytes(b"")
    (d / "text.npz").write_text("not a zip\n")
    run = get_scenario("yoshikawa-fig3").run(duration=0.2)
    good_npz = run.save_npz(d / "run.npz")
    run.save_csv(d / "run.csv")
    raw = good_npz.read_bytes()
    (d / "truncated.npz").write_bytes(raw[: len(raw) // 3])
    (d / "design.csv").write_text("l0,l1,l2,l3\n0.7,0.6,0.85,0.2\n")
    (d / "design-nan.csv").write_text("l0,l1,l2,l3\n0.7,nan,0.85,0.2\n")
    (d / "empty.urdf").write_text('<?xml version="1.0"?><robot/>')
    (d / "huge.urdf").write_text(
        '<robot name="h"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
        '<parent link="a"/><child link="b"/><origin xyz="1e308 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    np.save(d / "array.npy", np.zeros(3))
    out = [str(p) for p in sorted(d.iterdir())]
    out += ["/dev/null", "/", str(d / "missing" / "deeper"), str(d / "new-folder"), "x.gif",
            "movie.mp4", "x.png"]  # fmt: skip
    out += [erd_urdf("double_pendulum.urdf"), erd_urdf("so_arm_description/urdf/so100.urdf")]
    return out


def _words() -> list[str]:
    """Strings a user might type where a name or a list is wanted."""
    from redundancy.control.registry import CONTROLLERS

    return ["", " ", "x", "-", "--", "0", "-1", "nan", "1e308", "0,0,0", "0,nan,0",
            "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4", "-0.5,1.2,0.3", "1,2", "0.5,0.5", "5,5",
            "0.5;0.5", "l0=0.7;l1=0.5:0.7:2;l2=0.85;l3=0.2", "l0=0.7;l1=1e300;l2=0.85;l3=0.2",
            "l0=0.7;l0=0.7;l1=0.6;l2=0.85;l3=0.2", "l1=0.5", "x,y", "x,x", "pose",
            "position", "planar", "orientation", "base_link", "link2", "rrmc,park",
            "rrmc,,", "0_1,0,0", "０,0,0", "0.5,٣", "0.5\u00a00.5",
            *model_names(), *scenario_names(), *CONTROLLERS]  # fmt: skip


def _value(action: argparse.Action, words: list[str], files: list[str]) -> st.SearchStrategy[str]:
    if action.choices is not None:
        return st.sampled_from([*map(str, action.choices), "bogus", ""])
    if action.type in (int, whole_number):
        return st.sampled_from(INTS)
    if action.type in (float, finite_number):
        return st.sampled_from(FLOATS)
    return st.sampled_from(words + files)


@st.composite
def invocation(draw: st.DrawFn, command: tuple[str, ...], files: list[str]) -> list[str]:
    parser = GRAMMAR[command]
    words = _words()
    options = [a for a in parser._actions if a.option_strings and a.dest != "help"]
    positionals = [a for a in parser._actions if not a.option_strings]
    argv = list(command)
    flags = {s for a in options for s in a.option_strings}
    for flag, value in CHEAP.items():
        if flag in flags:
            argv += [flag, value]
    for a in positionals:
        if a.nargs == "?" and draw(st.booleans()):
            continue
        argv.append(draw(_value(a, words, files)))
    chosen = draw(st.lists(st.sampled_from(options), max_size=5)) if options else []
    for a in chosen:
        argv.append(draw(st.sampled_from(a.option_strings)))
        if a.nargs != 0:
            argv.append(draw(_value(a, words, files)))
    if draw(st.integers(0, 9)) == 0:  # now and then a stray token
        argv.insert(draw(st.integers(1, len(argv))), draw(st.sampled_from(["--nope", "-z", "7"])))
    return argv


def _check(argv: list[str], code: int, out: str, err: str) -> None:
    lines = err.splitlines()
    assert "Traceback" not in err and "internal error" not in err, (argv, err)
    if code == 0:
        assert not any(line.startswith("redundancy: error") for line in lines), (argv, err)
        return
    assert code == 2, (argv, code, err)
    errors = [line for line in lines if line.startswith("redundancy:")]
    assert len(errors) == 1 and errors[0].startswith("redundancy: error: "), (argv, err)
    # nothing but that line (a command's own progress lines aside)
    assert [line for line in lines if not line.startswith("reproducing ")] == errors, (argv, err)


IN_PROCESS = sorted(c for c in GRAMMAR if c not in SERVERS)
# every success recomputes the paper's figures: fuzzed in the slow run only
HEAVY = {("reproduce",)}


def _fuzz_in_process(
    command: tuple[str, ...], files: list[str], capsys: pytest.CaptureFixture[str], examples: int
) -> None:
    @settings(max_examples=examples, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])  # fmt: skip
    @given(data=st.data())
    def run(data: st.DataObject) -> None:
        argv = data.draw(invocation(command, files))
        capsys.readouterr()
        code = main(argv)
        out, err = capsys.readouterr()
        _check(argv, code, out, err)

    run()


@pytest.mark.parametrize("command", [c for c in IN_PROCESS if c not in HEAVY], ids=" ".join)
def test_every_command_fails_in_one_line_or_succeeds_quick(
    command: tuple[str, ...], files: list[str], tmp_path: Path,
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)  # outputs with relative names land here
    _fuzz_in_process(command, files, capsys, examples=6)


@pytest.mark.slow
@pytest.mark.parametrize("command", IN_PROCESS, ids=" ".join)
def test_every_command_fails_in_one_line_or_succeeds(
    command: tuple[str, ...], files: list[str], tmp_path: Path,
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    _fuzz_in_process(command, files, capsys, examples=8 if command in HEAVY else 60)


def _run_subprocess(argv: list[str], cwd: Path, serve_seconds: float) -> tuple[int, str, str]:
    """Run the command; one still serving after ``serve_seconds`` counts as success."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.Popen(
        [sys.executable, "-m", "redundancy", *argv], cwd=cwd, env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        out, err = proc.communicate(timeout=serve_seconds)
        return proc.returncode, out, err
    except subprocess.TimeoutExpired:
        proc.terminate()
        out, err = proc.communicate(timeout=30)
        assert "viewer for" in out, (argv, out, err)
        return 0, out, err


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(SERVERS), ids=" ".join)
def test_servers_fail_in_one_line_or_serve(
    command: tuple[str, ...], files: list[str], tmp_path: Path
) -> None:
    @settings(max_examples=10, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
    @given(data=st.data())
    def run(data: st.DataObject) -> None:
        argv = data.draw(invocation(command, files))
        # on loopback whatever else was drawn (a drawn --host is tested in-process)
        argv += ["--host", "127.0.0.1"]
        t0 = time.monotonic()
        code, out, err = _run_subprocess(argv, tmp_path, serve_seconds=25.0)
        assert time.monotonic() - t0 < 90
        _check(argv, code, out, err)

    run()


@pytest.mark.parametrize(
    "argv",
    [
        ["analyze", "panda", "--q", "0,nan"],
        ["simulate", "yoshikawa-fig3", "--duration", "0"],
        ["design", "--grid", "l0=0.7;l1=1e300;l2=0.85;l3=0.2"],
        ["view", "--result", "/dev/null"],
        ["self-motion", "yoshikawa-fig3", "--position", "1e308,0"],  # overflows on the way
        ["nope"],
    ],
)
def test_one_line_errors_as_a_user_sees_them(argv: list[str], tmp_path: Path) -> None:
    """The same contract through the real entry point (a new interpreter, warnings on)."""
    code, _, err = _run_subprocess(argv, tmp_path, serve_seconds=120.0)
    assert code == 2 and len(err.splitlines()) == 1 and err.startswith("redundancy: error: ")


def _numeric_options() -> list[tuple[str, Any]]:
    """(command and option, converter) of every option that takes one number, read from
    the parser (``type=int`` and ``type=float`` map to the parser's registered checks)."""
    out = []
    for command, parser in GRAMMAR.items():
        for a in parser._actions:
            conv = parser._registry_get("type", a.type, a.type)
            if (
                a.option_strings
                and a.choices is None
                and (
                    conv in (whole_number, finite_number)
                    or getattr(conv, "__name__", "") == "_port"
                )
            ):
                out.append((" ".join((*command, a.option_strings[0])), conv))
    return out


NUMERIC_OPTIONS = _numeric_options()


def test_the_numeric_options_are_found() -> None:
    names = {name for name, _ in NUMERIC_OPTIONS}
    assert {"reach --dt", "reach --max-steps", "view --port", "workspace --resolution"} <= names
    assert len(names) >= 15


@pytest.mark.parametrize("option, convert", NUMERIC_OPTIONS, ids=[n for n, _ in NUMERIC_OPTIONS])
def test_every_numeric_option_refuses_lenient_spellings(option: str, convert: Any) -> None:
    """Every number option of every command (from the parser) refuses what int() and
    float() would take for another number, naming the token; and reads plain ASCII
    numbers as float() and int() do."""
    whole = convert is not finite_number
    for token in LENIENT_INTS if whole else LENIENT_FLOATS:
        with pytest.raises(argparse.ArgumentTypeError) as exc:
            convert(token)
        assert "ASCII digits" in str(exc.value) or "from 0 to" in str(exc.value), token
    for token in ("0", "7", " 12 ", "+3") if whole else ("0", "-2.5", "1e-3", " .5 ", "3."):
        assert convert(token) == (int(token) if whole else float(token))


def test_lenient_numbers_in_lists_are_refused_in_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for text in ("0_1,0,0", "０,0,0", "0.5,٣", "0.5\u00a00.5,0"):
        code = main(["analyze", "yoshikawa-fig3", "--q", text])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "--q" in err and "ASCII digits" in err, err
