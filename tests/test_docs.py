"""Documentation runs as tests: the README and guide code blocks, the gallery, module doctests.

Also the README's promises: under 150 lines, its test and docs commands are the ones
CI runs, and its models table is the catalog's.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil
import re
import runpy
from pathlib import Path

import pytest

import redundancy
from redundancy.models import CATALOG, get_model

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
GUIDE = sorted((ROOT / "docs" / "guide").glob("*.md"))
EXAMPLES = sorted((ROOT / "examples").glob("plot_*.py"))


def _blocks(path: Path, lang: str = "python") -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", path.read_text(), flags=re.S)


def test_readme_is_a_short_landing_page() -> None:
    lines = README.read_text().splitlines()
    assert len(lines) < 150
    assert _blocks(README), "the README needs its Python example"
    first = _blocks(README, "bash")[0].strip().splitlines()
    assert first == ["pip install . && redundancy reproduce", 'pip install ".[test]" && pytest']


def test_ci_runs_the_readme_commands() -> None:
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    test_command = _blocks(README, "bash")[0].strip().splitlines()[1]
    assert test_command in ci
    docs_command = next(
        line for b in _blocks(README, "bash") for line in b.splitlines() if "sphinx-build" in line
    )
    assert docs_command in ci
    assert "-W" in docs_command.split()


def test_readme_models_table_is_the_catalog() -> None:
    rows = re.findall(r"^\| `([\w-]+)` \| (\d+) \| (\w+) \|", README.read_text(), flags=re.M)
    assert [name for name, _, _ in rows] == list(CATALOG)
    for name, joints, task in rows:
        robot = get_model(name)
        assert (robot.n, robot.task.name) == (int(joints), task)


PAGES = [README, *GUIDE]


@pytest.mark.parametrize("page", PAGES, ids=[p.stem for p in PAGES])
def test_python_blocks_run(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A page's Python blocks run in order in one namespace, as a reader would run them."""
    monkeypatch.chdir(tmp_path)  # examples may write files
    namespace: dict[str, object] = {"__name__": "__main__"}
    for index, code in enumerate(_blocks(page)):
        exec(compile(code, f"{page.name}[{index}]", "exec"), namespace)


def test_gallery_has_its_examples() -> None:
    assert len(EXAMPLES) >= 8
    for path in EXAMPLES:
        title = path.read_text().split('"""')[1].strip().splitlines()
        assert len(title) >= 2 and set(title[1]) == {"="}, f"{path.name}: no gallery title"


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_gallery_examples_run(path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib

    matplotlib.use("agg")
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(path), run_name="__main__")


def _modules() -> list[str]:
    return [redundancy.__name__] + [
        m.name
        for m in pkgutil.walk_packages(redundancy.__path__, redundancy.__name__ + ".")
        if not m.name.endswith("__main__")
    ]


@pytest.mark.parametrize("name", _modules())
def test_doctests(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
