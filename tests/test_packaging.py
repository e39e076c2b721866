"""Packaging metadata: one source for the version, an SPDX licence, the extras by role."""

from __future__ import annotations

import importlib.metadata
import re
import tomllib
from pathlib import Path

import pytest

import redundancy

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_version_is_defined_once() -> None:
    project = PYPROJECT["project"]
    assert "version" not in project, "pyproject.toml must not repeat the version"
    assert "version" in project["dynamic"]
    attr = PYPROJECT["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "redundancy.__version__"
    assignments = [
        (path, line)
        for path in sorted((ROOT / "src").rglob("*.py"))
        for line in path.read_text().splitlines()
        if re.match(r"\s*__version__\s*[:=]", line)
    ]
    assert len(assignments) == 1, assignments
    assert re.fullmatch(r"\d+\.\d+\.\d+([ab]|rc|\.dev)?\d*", redundancy.__version__)


def test_installed_metadata_carries_the_same_version() -> None:
    try:
        dist = importlib.metadata.distribution("redundancy")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("redundancy is not installed (tests run from the source tree)")
    installed = Path(str(dist.locate_file("redundancy/__init__.py"))).resolve()
    if installed != Path(redundancy.__file__).resolve():
        pytest.skip("the imported package is not the installed one")
    assert dist.version == redundancy.__version__


def test_licence_is_an_spdx_string_with_its_file() -> None:
    project = PYPROJECT["project"]
    assert project["license"] == "MIT"
    for name in project["license-files"]:
        assert (ROOT / name).is_file()
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    build = PYPROJECT["build-system"]["requires"]
    # SPDX strings in `license` need setuptools 77 (PEP 639)
    floors = [re.fullmatch(r"setuptools>=(\d+).*", r) for r in build]
    assert any(m is not None and int(m.group(1)) >= 77 for m in floors)


def test_extras_are_split_by_role() -> None:
    extras = PYPROJECT["project"]["optional-dependencies"]
    assert {"test", "docs", "dev", "view", "bench", "all"} <= set(extras)

    def names(extra: str) -> set[str]:
        return {re.split(r"[<>=\[; ]", r, maxsplit=1)[0] for r in extras[extra]}

    assert {"ruff", "mypy", "pre-commit"} <= names("dev")
    assert not {"ruff", "mypy", "pre-commit"} & names("test")
    everything = re.search(r"\[(.*)\]", extras["all"][0])
    assert everything is not None
    # every extra but `peers`, whose PlaCo pins a Pinocchio that the test extra's cannot be
    # (pyproject.toml says so; it is installed in an environment of its own)
    assert set(everything.group(1).split(",")) == set(extras) - {"all", "peers"}
    assert "placo" in names("peers")
