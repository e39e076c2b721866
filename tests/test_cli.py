"""The command line: outputs, JSON keys, and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from redundancy.cli.main import main


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_models_lists_catalog(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "models", "--json")
    assert code == 0
    names = [m["name"] for m in json.loads(out)["models"]]
    assert names[:2] == ["yoshikawa-fig2", "yoshikawa-fig3"]
    assert {"panda", "iiwa14", "puma560", "ur5"} <= set(names)


def test_scenarios_json_lists_scenarios_and_every_law(capsys: pytest.CaptureFixture[str]) -> None:
    from redundancy.control import CONTROLLERS

    assert main(["scenarios", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {s["name"] for s in out["scenarios"]} >= {"yoshikawa-fig3", "yoshikawa-fig8"}
    assert out["controllers"] == dict(CONTROLLERS)
    assert "qp-manipulability" in out["controllers"]


def test_analyze_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(
        capsys, "analyze", "yoshikawa-fig2", "--q", "-4.7,138.8,75.9", "--deg", "--json"
    )
    assert code == 0
    data = json.loads(out)
    assert {"w", "singular_values", "condition_number", "gradient"} <= data.keys()
    assert data["w"] == pytest.approx(0.10966, abs=1e-5)
    assert data["w"] == pytest.approx(np.prod(data["singular_values"]))
    assert len(data["gradient"]) == 3


def test_analyze_text_and_task_override(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(
        capsys, "analyze", "panda", "--q", "0,-0.3,0,-2,0,1.8,0.7", "--task", "position"
    )
    assert code == 0 and "task position" in out and "dw/dq" in out


def test_singular_posture_json_has_null_condition_number(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = run(capsys, "analyze", "yoshikawa-fig3", "--q", "0,0,0", "--json")
    data = json.loads(out)
    assert code == 0 and data["condition_number"] is None and data["w"] == 0.0


def test_self_motion_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "self-motion", "yoshikawa-fig2", "--position", "0.2,0.67", "--json")
    data = json.loads(out)
    assert code == 0
    assert data["w_min"] == pytest.approx(0.051, abs=5e-4)
    assert data["w_max"] == pytest.approx(0.110, abs=5e-4)
    assert len(data["q_best"]) == 3


@pytest.mark.parametrize(
    "argv, message",
    [
        (["analyze", "pandas", "--q", "1"], "known models: yoshikawa-fig2"),
        (["analyze", "panda", "--q", "1,2"], "7 joints"),
        (["analyze", "panda", "--q", "1,2,3,4,5,6,nan"], "finite"),
        (["analyze", "panda", "--q", "1,2,x"], "numbers"),
        (["analyze", "yoshikawa-fig2", "--q", "1,2,3", "--task", "pose"], "m must be <= n"),
        (["self-motion", "yoshikawa-fig2", "--position", "3,0.67"], "outside the workspace"),
        (["workspace", "panda", "--samples", "0"], "samples must be at least"),
        (["simulate", "yoshikawa-fig3", "--duration", "1e7", "--dt", "1e-4"], "GiB"),
    ],
)
def test_errors_are_one_line(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.slow
def test_reproduce_writes_figure_and_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(capsys, "reproduce", "--out", str(tmp_path), "--json")
    data = json.loads(out)
    assert code == 0 and data["all_agree"]
    assert (tmp_path / "figure2.png").stat().st_size > 10_000
    assert "w(θc)" in (tmp_path / "results.md").read_text()
    rows = {r["quantity"]: r for r in data["rows"]}
    assert rows["min w over self-motion"]["computed"] == pytest.approx(0.0509, abs=1e-4)


@pytest.mark.slow
def test_entry_point_runs_as_a_program() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "redundancy", "analyze", "nope", "--q", "1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("redundancy: error: unknown model 'nope'")


@pytest.mark.parametrize("port", ["99999", "-1", "http"])
def test_view_port_out_of_range_is_a_usage_error(
    capsys: pytest.CaptureFixture[str], port: str
) -> None:
    assert main(["view", "panda", "--port", port]) == 2
    err = capsys.readouterr().err
    assert err.startswith("redundancy: error: argument --port:") and err.count("\n") == 1
