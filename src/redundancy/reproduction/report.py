"""The table of the paper's numbers beside the computed ones."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from .comparison import Comparison

__all__ = ["Comparison", "Reproduction", "reproduce"]  # Comparison: re-exported


@dataclass(frozen=True)
class Reproduction:
    """What ``reproduce`` made: the table and the files written."""

    rows: tuple[Comparison, ...]
    files: tuple[Path, ...]
    notes: tuple[str, ...]

    @property
    def all_agree(self) -> bool:
        """True when every row agrees or is a documented discrepancy of the paper."""
        return all(r.agrees or r.known_discrepancy for r in self.rows)

    def as_markdown(self) -> str:
        lines = [
            "| experiment | quantity | paper | computed | agrees | note |",
            "|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            unit = f" {r.unit}" if r.unit else ""
            lines.append(
                f"| {r.experiment} | {r.quantity} | {r.paper:g}{unit} | {r.computed:.5g}{unit} | "
                f"{r.verdict} | {r.note} |"
            )
        if self.notes:
            lines.append("")
            lines.extend(f"- {n}" for n in self.notes)
        return "\n".join(lines)

    def as_json(self) -> dict[str, object]:
        return {
            "rows": [asdict(r) | {"agrees": r.agrees} for r in self.rows],
            "files": [str(f) for f in self.files],
            "notes": list(self.notes),
            "all_agree": self.all_agree,
        }


Experiment = Callable[[Path], tuple[list[Comparison], list[Path], list[str]]]


def _experiments(physics: bool) -> list[tuple[str, Experiment]]:
    from . import figure2, figure3, figure8

    runs: list[tuple[str, Experiment]] = [("Figure 2", figure2.run),
                                          ("Figures 3 and 4", figure3.run),
                                          ("Figures 6 to 8", figure8.run)]  # fmt: skip
    if physics:
        from . import figure8_physics

        runs.append(("Figure 8 in MuJoCo", figure8_physics.run))
    return runs


def reproduce(
    out_dir: str | Path = "reproduction",
    *,
    progress: Callable[[str], None] | None = None,
    physics: bool = False,
) -> Reproduction:
    """Run every experiment, write its figures and ``results.md``/``results.json`` to ``out_dir``.

    ``physics`` adds Figure 8 run in MuJoCo (needs the ``physics`` extra)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[Comparison] = []
    files: list[Path] = []
    notes: list[str] = []
    for name, run in _experiments(physics):
        if progress is not None:
            progress(name)
        r, f, n = run(out)
        rows += r
        files += f
        notes += n
    md = out / "results.md"
    js = out / "results.json"
    result = Reproduction(tuple(rows), tuple([*files, md, js]), tuple(notes))
    md.write_text("# Yoshikawa 1984: paper against computed\n\n" + result.as_markdown() + "\n")
    js.write_text(json.dumps(result.as_json(), indent=2) + "\n")
    return result
