"""Sphinx helpers for the redundancy documentation.

:func:`generate` runs when ``conf.py`` is read, before Sphinx looks for pages:

- the API pages ``api/*.md``, one per top-level module or subpackage, each listing the
  names of the ``__all__`` lists under it (every public name, documented once where it is
  shallowest: ``redundancy.control.GradientProjection``, not ``...control.laws...``);
- ``_generated/reproduction/`` by running ``python -m redundancy reproduce`` (its
  ``results.md`` table and figures are included by ``reproduction.md``);
- ``_generated/benchmarks.md``, the performance table rendered from
  ``_generated/benchmarks.json``, the output of ``python -m benchmarks --json``.

Also the gallery's image scraper: the library's plotting functions return
:class:`matplotlib.figure.Figure` objects that pyplot does not manage, so the scraper
picks up every new ``Figure`` in an example's globals (and pyplot's figures, if any).
"""

from __future__ import annotations

import importlib
import inspect
import json
import pkgutil
import re
import subprocess
import sys
import types
from collections.abc import Iterator
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parents[1]
GENERATED = DOCS / "_generated"
API = DOCS / "api"
PACKAGE = "redundancy"

# sections first in this order; any other top-level module with an __all__ follows
ORDER = [
    "models",
    "robot",
    "task",
    "kinematics",
    "analysis",
    "control",
    "simulation",
    "geometry",
    "reaching",
    "reproduction",
    "plotting",
    "viewer",
    "transforms",
    "errors",
]
SKIP = {"__main__", "cli"}
# the guide's pages in reading order; pages not named here follow in alphabetical order
GUIDE_ORDER = [
    "models",
    "analysis",
    "control",
    "simulation",
    "reaching",
    "peers",
    "viewer",
    "performance",
    "conventions",
]


# ---------------------------------------------------------------- API pages


def _public_modules(name: str) -> Iterator[types.ModuleType]:
    """``name`` and every module below it that has an ``__all__``."""
    module = importlib.import_module(name)
    if hasattr(module, "__all__"):
        yield module
    if hasattr(module, "__path__"):
        for info in pkgutil.walk_packages(module.__path__, name + "."):
            if info.name.rsplit(".", 1)[-1].startswith("_"):
                continue
            sub = importlib.import_module(info.name)
            if hasattr(sub, "__all__"):
                yield sub


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if callable(obj):
        return "function"
    return "data"


def _homes(section: str) -> dict[str, list[tuple[str, str]]]:
    """module name -> [(name, kind)] of the names documented under that module."""
    seen: dict[tuple[str, int], str] = {}
    order: list[tuple[str, int, str, str]] = []
    modules = sorted(_public_modules(section), key=lambda m: (m.__name__.count("."), m.__name__))
    for module in modules:
        for name in module.__all__:
            obj = getattr(module, name)
            if isinstance(obj, types.ModuleType):
                continue
            key = (name, id(obj))
            if key in seen:
                continue  # documented already where it is shallower
            seen[key] = module.__name__
            order.append((module.__name__, id(obj), name, _kind(obj)))
    out: dict[str, list[tuple[str, str]]] = {}
    for module_name, _, name, kind in order:
        out.setdefault(module_name, []).append((name, kind))
    return out


def _sections() -> list[str]:
    package = importlib.import_module(PACKAGE)
    found = [
        m.name
        for m in pkgutil.iter_modules(package.__path__)
        if m.name not in SKIP and not m.name.startswith("_")
    ]
    ordered = [s for s in ORDER if s in found] + sorted(s for s in found if s not in ORDER)
    return [
        f"{PACKAGE}.{s}" for s in ordered if any(True for _ in _public_modules(f"{PACKAGE}.{s}"))
    ]


_ROLE = re.compile(r":(?:py:)?\w+:`~?([^`<]+?)(?:\s*<[^>]+>)?`")
_CODE = re.compile(r"(``.+?``|`[^`]+`)")


def _markdown(text: str) -> str:
    """rST prose as Markdown table-cell text: roles become code, the rest is escaped."""
    text = _ROLE.sub(lambda m: f"`{m.group(1).rsplit('.', 1)[-1]}`", text)
    parts = _CODE.split(text)
    out = []
    for part in parts:
        if part.startswith("`"):
            out.append(part.replace("|", "\\|"))
            continue
        for ch in "\\*_|$<>[]":
            part = part.replace(ch, "\\" + ch)
        out.append(part)
    return "".join(out)


def _summary_line(obj: Any, kind: str) -> str:
    """The docstring's first paragraph, as Markdown for a table cell."""
    if kind == "data":
        return (
            f"{type(obj).__name__} of {len(obj)}" if hasattr(obj, "__len__") else type(obj).__name__
        )
    doc = inspect.getdoc(obj) or ""
    return _markdown(doc.strip().split("\n\n")[0].replace("\n", " "))


def _first_line(module: types.ModuleType) -> str:
    doc = inspect.getdoc(module) or ""
    return _markdown(doc.strip().splitlines()[0]) if doc.strip() else ""


def _stub(full: str, kind: str) -> str:
    module, name = full.rsplit(".", 1)
    head = [full, "=" * len(full), "", f".. currentmodule:: {module}", ""]
    if kind in ("class", "exception"):
        body = [
            f".. autoclass:: {name}",
            "   :members:",
            "   :inherited-members: BaseException, dict, tuple, list, str, int, float, Enum",
            "   :special-members: __call__",
        ]
    elif kind == "function":
        body = [f".. autofunction:: {name}"]
    else:
        body = _data_body(module, name)
    return "\n".join([*head, *body, ""])


def _data_body(module: str, name: str) -> list[str]:
    """A constant: its type and, for a mapping or sequence, its entries."""
    value = getattr(importlib.import_module(module), name)
    body = [f".. py:data:: {name}", f"   :type: {type(value).__name__}", ""]
    if isinstance(value, dict):
        body += [f"   A mapping of {len(value)} entries:", ""]
        for key, item in value.items():
            text = item if isinstance(item, str) else (inspect.getdoc(item) or "").split("\n")[0]
            desc = getattr(item, "description", text)
            body.append(f"   - ``{key!s}``" + (f": {_rst_text(str(desc))}" if desc else ""))
    elif isinstance(value, (tuple, list, frozenset, set)):
        body += ["   Entries: " + ", ".join(f"``{v!s}``" for v in value)]
    else:
        body += [f"   Value: ``{value!r}``"]
    return body


def _rst_text(text: str) -> str:
    return escape_bars(text.replace("*", "\\*"))


_LITERAL = re.compile(r"(``.*?``)")


def escape_bars(line: str) -> str:
    """``|x|`` (a norm, an absolute value) is prose here, never an rST substitution."""
    parts = _LITERAL.split(line)
    return "".join(p if p.startswith("``") else p.replace("|", "\\|") for p in parts)


def process_docstring(
    app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """autodoc hook: escape the bars of norms in every docstring line."""
    lines[:] = [escape_bars(line) for line in lines]


def _table(entries: list[tuple[str, str, str]]) -> list[str]:
    """Rows [label](target) | summary, from (label, full name, summary)."""
    lines = ["| name | summary |", "|---|---|"]
    for label, full, summary in entries:
        lines.append(f"| {{py:obj}}`{label} <{full}>` | {summary} |")
    return [*lines, ""]


def write_api_pages() -> list[str]:
    """Write ``api/<section>.md``, ``api/generated/<name>.rst`` and ``api/index.md``."""
    (API / "generated").mkdir(parents=True, exist_ok=True)
    sections = _sections()
    homes_of: dict[str, tuple[str, str]] = {}
    stubs: set[str] = set()
    for section in sections:
        homes = _homes(section)
        lines = [f"# `{section}`", "", "```{eval-rst}", f".. automodule:: {section}", "```", ""]
        toc: list[str] = []
        for module, names in homes.items():
            if module != section:
                lines += [f"## `{module}`", "", "```{eval-rst}", f".. automodule:: {module}"]
                parent, _, last = module.rpartition(".")
                shadow = getattr(importlib.import_module(parent), last, None)
                if not isinstance(shadow, types.ModuleType):
                    # a public name of the package hides the module (control.reach)
                    lines.append("   :no-index:")
                lines += ["```", ""]
            mod = importlib.import_module(module)
            entries = []
            for name, kind in names:
                full = f"{module}.{name}"
                summary = _summary_line(getattr(mod, name), kind)
                entries.append((name, full, summary))
                homes_of.setdefault(name, (full, summary))
                _write_if_changed(API / "generated" / f"{full}.rst", _stub(full, kind))
                stubs.add(f"{full}.rst")
                toc.append(f"generated/{full}")
            lines += _table(entries)
        lines += ["```{toctree}", ":hidden:", "", *toc, "```", ""]
        _write_if_changed(API / f"{section}.md", "\n".join(lines))
    for old in (API / "generated").glob("*.rst"):
        if old.name not in stubs:
            old.unlink()  # a name that left __all__
    package = importlib.import_module(PACKAGE)
    top = [n for n in package.__all__ if not isinstance(getattr(package, n), types.ModuleType)]
    lines = [
        "# API reference",
        "",
        "Every name in the package's `__all__` lists, generated from the docstrings.",
        "Each name is documented once, in the subpackage where it lives; the names",
        f"re-exported at the top level (`import {PACKAGE} as rd`) are listed first and link there.",
        "",
        f"## Top level: `{PACKAGE}`",
        "",
        "```{eval-rst}",
        f".. automodule:: {PACKAGE}",
        "```",
        "",
        *_table([(f"rd.{n}", *homes_of.get(n, (f"{PACKAGE}.{n}", ""))) for n in top]),
        "## By subpackage",
        "",
        "| module | what it holds |",
        "|---|---|",
    ]
    for section in sections:
        first = _first_line(importlib.import_module(section))
        lines.append(f"| [`{section}`]({section}.md) | {first} |")
    lines += ["", "```{toctree}", ":hidden:", "", *sections, "```", ""]
    _write_if_changed(API / "index.md", "\n".join(lines))
    return sections


def write_guide_toc() -> None:
    """The guide's toctree: the pages of ``GUIDE_ORDER`` first, then any other page."""
    guide = DOCS / "guide"
    pages = sorted(p.stem for p in guide.glob("*.md") if p.stem != "index")
    ordered = [p for p in GUIDE_ORDER if p in pages] + [p for p in pages if p not in GUIDE_ORDER]
    text = "\n".join(["```{toctree}", ":maxdepth: 1", "", *ordered, "```", ""])
    _write_if_changed(GENERATED / "guide_toc.md", text)


def _write_if_changed(path: Path, text: str) -> None:
    """Keep the file's time stamp when nothing changed, so Sphinx does not re-read it."""
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


# ------------------------------------------------------------- reproduction


def run_reproduce() -> None:
    """``redundancy reproduce --out _generated/reproduction``; a disagreement fails the build."""
    out = GENERATED / "reproduction"
    cmd = [sys.executable, "-m", PACKAGE, "reproduce", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(
            f"`{' '.join(cmd[1:])}` exited with {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
        )


# ------------------------------------------------ tables from the command line


def run_json(*args: str) -> Any:
    """``python -m redundancy ARGS --json``, parsed; a failing command fails the build."""
    cmd = [sys.executable, "-m", PACKAGE, *args, "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"`{' '.join(cmd[1:])}` exited with {proc.returncode}:\n{proc.stderr}")
    return json.loads(proc.stdout)


def _cell(text: object) -> str:
    out = str(text).replace("\n", " ")
    for ch in "\\|*_$<>":
        out = out.replace(ch, "\\" + ch)
    return out


def models_table(report: dict[str, Any]) -> str:
    lines = ["| name | joints | default task | source |", "|---|---|---|---|"]
    for m in report["models"]:
        lines.append(f"| `{m['name']}` | {m['joints']} | {m['task']} | {_cell(m['source'])} |")
    return "\n".join(lines) + "\n"


def controllers_table(report: dict[str, Any]) -> str:
    lines = ["| controller | what it is |", "|---|---|"]
    for name, text in report["controllers"].items():
        lines.append(f"| `{name}` | {_cell(text)} |")
    return "\n".join(lines) + "\n"


def compositions_table() -> str:
    """Each registered law's composition of tasks and limits, as the registry builds it for
    the Panda (the situation options a law needs: a taught posture of zeros, one ball)."""
    import numpy as np

    import redundancy as rd
    from redundancy.control.registry import law_names
    from redundancy.geometry import Obstacle, Sphere

    panda = rd.get_model("panda")
    situation: dict[str, dict[str, Any]] = {
        "reference-posture": {"q_ref": np.zeros(panda.n)},
        "clearance": {"obstacles": [Obstacle("ball", Sphere([0.5, 0.0, 0.3], 0.1))]},
    }
    lines = ["| controller | solved as | its composition (the Panda) | compiled fast path |",
             "|---|---|---|---|"]  # fmt: skip
    for name in law_names():
        comp = rd.control.compose(name, panda, **situation.get(name, {}))
        law = type(comp.law()).__name__
        method = "null-space hierarchy" if comp.method == "nullspace" else "one weighted QP"
        lines.append(f"| `{name}` | {method} | {_cell(comp.description)} | `{law}` |")
    return "\n".join(lines) + "\n"


def scenarios_table(report: dict[str, Any]) -> str:
    lines = ["| scenario | model | duration | default controller | what it is | source |"]
    lines.append("|---|---|---|---|---|---|")
    for sc in report["scenarios"]:
        lines.append(
            f"| `{sc['name']}` | `{sc['model']}` | {sc['duration']:g} s | `{sc['controller']}` "
            f"| {_cell(sc['description'])} | {_cell(sc['source'])} |"
        )
    return "\n".join(lines) + "\n"


def reaching_table(report: dict[str, Any]) -> str:
    """The benchmark's JSON as a table: shares in %, times in s, the best law in bold.

    A column that is zero for every controller (a time the run did not measure) is left out.
    """
    rows = report["controllers"]
    first = next(iter(rows.values()))
    keys = [
        k
        for k, v in first.items()
        if k != "trials"
        and isinstance(v, int | float)
        and any(stats.get(k) for stats in rows.values())
    ]
    lines = ["| controller | " + " | ".join(k.replace("_", " ") for k in keys) + " |"]
    lines.append("|---|" + "---|" * len(keys))
    for name, stats in rows.items():
        cells = []
        for k in keys:
            v = stats.get(k)
            if v is None:
                cells.append("")
            elif k in ("arrived", "failed", "missed", "not_arrived"):
                cells.append(f"{100 * v:.1f}%")
            elif k == "step_time":
                cells.append(f"{1e6 * v:.0f} µs")
            elif k in ("plan_time", "plan_time_mean"):
                cells.append(f"{1e3 * v:.2f} ms" if v > 0 else "none")
            elif "time" in k:
                cells.append(_seconds(float(v)))
            elif isinstance(v, float):
                cells.append(f"{v:.4g}")
            else:
                cells.append(_cell(v))
        label = f"**{name}**" if name == report.get("best") else name
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"{report['trials']:,} trials, seed {report['seed']}, robot `{report['robot']}`; "
        f"every controller arrived in {report['all_arrived_trials']:,} of them (mean and final w "
        f"average over those). Best by the benchmark's rule: `{report.get('best')}`.",
    ]
    p = report.get("paired")
    if p:
        lines += [
            "",
            f"`{p['best']}` against `{p['reference']}`, paired over the "
            f"{p['trials_both_arrived']:,} trials both arrived in: mean w difference "
            f"{p['mean_w_difference']:+.4f} (standard error {p['standard_error']:.4f}); only "
            f"`{p['best']}` arrived in {p['only_best_arrived']}, only `{p['reference']}` in "
            f"{p['only_reference_arrived']}.",
        ]
    return "\n".join(lines) + "\n"


REACHING_ARGS = ("benchmark", "reaching", "--trials", "2000", "--seed", "0")
# the laws of the guide's table, in this order (those that exist in the registry)
REACHING_LAWS = (
    "rrmc",
    "park",
    "park-rate-limit",
    "park-dls",
    "w-joint-limits",
    "mmc",
    "qp-manipulability",
    "qp-lookahead",
)


def write_command_tables() -> None:
    """The models, scenarios, controllers and reaching tables, each from its command."""
    from redundancy.reaching import LAWS

    models = run_json("models")
    _write_if_changed(GENERATED / "models.md", models_table(models))
    scenarios = run_json("scenarios")
    _write_if_changed(GENERATED / "controllers.md", controllers_table(scenarios))
    _write_if_changed(GENERATED / "compositions.md", compositions_table())
    _write_if_changed(GENERATED / "scenarios.md", scenarios_table(scenarios))
    laws = [name for name in REACHING_LAWS if name in LAWS]
    args = (*REACHING_ARGS, "--controllers", ",".join(laws))
    reaching = run_json(*args)
    command = "redundancy " + " ".join(args)
    _write_if_changed(GENERATED / "reaching.md", f"`{command}`:\n\n" + reaching_table(reaching))


# --------------------------------------------------------------- benchmarks


def _seconds(s: float) -> str:
    if s < 1e-3:
        return f"{s * 1e6:.3g} µs"
    if s < 1.0:
        return f"{s * 1e3:.3g} ms"
    return f"{s:.3g} s"


def benchmark_table(report: dict[str, Any]) -> str:
    """Markdown of one ``python -m benchmarks --json`` report.

    One column per implementation; a peer's cell carries, in brackets, its time over this
    library's (above 1: the peer is slower).
    """
    impls: list[str] = []
    works: list[str] = []
    for r in report["results"]:
        if r["impl"] not in impls:
            impls.append(r["impl"])
        if r["work"] not in works:
            works.append(r["work"])
    ours = impls[0]
    lines = ["| work | " + " | ".join(impls) + " |", "|---|" + "---|" * len(impls)]
    for work in works:
        by = {r["impl"]: r for r in report["results"] if r["work"] == work}
        base = by.get(ours)
        cells = [work]
        for impl in impls:
            r = by.get(impl)
            if r is None:
                cells.append("")
                continue
            cell = _seconds(r["median_s"])
            if "extrapolated_from" in r:
                cell += f" (from {r['extrapolated_from']:,})"
            if impl != ours and base is not None and base["median_s"] > 0:
                cell += f" [{r['median_s'] / base['median_s']:.3g}x]"
            cells.append(cell)
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        f"In brackets: that implementation's time over `{ours}`'s (above 1: slower than `{ours}`).",
    ]
    targets = report.get("targets") or {}
    if targets:
        lines += ["", "| target | wanted | measured | met |", "|---|---|---|---|"]
        for key, t in targets.items():
            upper = t.get("kind", t.get("sense")) in ("max", "<=")
            if "kind" not in t and "sense" not in t:  # seconds are upper bounds, rates lower
                upper = key.endswith("_s") and not key.endswith("_per_s")
            sense = "≤" if upper else "≥"
            met = "yes" if t["met"] else "**no**"
            lines.append(f"| `{key}` | {sense} {t['target']:g} | {t['measured']:.3g} | {met} |")
    m = report.get("machine") or {}
    versions = ", ".join(f"{k} {v}" for k, v in (m.get("versions") or {}).items() if v)
    lines += [
        "",
        f"Machine: {m.get('cpu', '?')}, {m.get('cores', '?')} cores, Python "
        f"{m.get('python', '?')}; {versions}."
        + (" Quick run (fewer repetitions)." if m.get("quick") else ""),
    ]
    return "\n".join(lines) + "\n"


def write_benchmarks() -> None:
    src = GENERATED / "benchmarks.json"
    dst = GENERATED / "benchmarks.md"
    if src.exists():
        text = benchmark_table(json.loads(src.read_text()))
    else:
        text = (
            "No measurement is stored: run `python -m benchmarks --json > "
            "docs/_generated/benchmarks.json` and build again.\n"
        )
    _write_if_changed(dst, text)


# ------------------------------------------------------------ gallery scraper


def figure_scraper(block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any]) -> str:
    """sphinx-gallery scraper: every new Figure in the example's globals becomes an image."""
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst, matplotlib_scraper

    paths = []
    images = block_vars["image_path_iterator"]
    for value in list(block_vars["example_globals"].values()):
        figures = value if isinstance(value, (list, tuple)) else [value]
        for fig in figures:
            if isinstance(fig, Figure) and not getattr(fig, "_redundancy_docs_shown", False):
                fig._redundancy_docs_shown = True  # type: ignore[attr-defined]
                path = next(images)
                fig.savefig(path, dpi=96)
                paths.append(path)
    rst = figure_rst(paths, gallery_conf["src_dir"])
    return rst + matplotlib_scraper(block, block_vars, gallery_conf)


# ----------------------------------------------------------------- entry point


def generate() -> None:
    """Write every generated input of the build; conf.py calls this before Sphinx looks
    for source files (the API pages must exist when autosummary scans them)."""
    GENERATED.mkdir(exist_ok=True)
    write_api_pages()
    write_guide_toc()
    write_benchmarks()
    write_command_tables()
    run_reproduce()


_FORWARD = re.compile(r"TypeAliasForwardRef\('([\w.]+)'\)")


def process_signature(
    app: Any, what: str, name: str, obj: Any, options: Any, signature: str | None, ret: str | None
) -> tuple[str | None, str | None]:
    """autodoc hook: Sphinx 9 prints an aliased type inside a union as its repr; print its name."""

    def fix(text: str | None) -> str | None:
        return None if text is None else _FORWARD.sub(r"\1", text)

    return fix(signature), fix(ret)


def setup(app: Any) -> dict[str, Any]:
    app.connect("autodoc-process-docstring", process_docstring)
    app.connect("autodoc-process-signature", process_signature)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
