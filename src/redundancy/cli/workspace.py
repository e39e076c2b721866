"""``redundancy workspace`` and ``redundancy design``: manipulability maps and design ranking."""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

from ..analysis.design import MAX_VARIANTS, compare_designs, parse_grid
from ..analysis.workspace import MEASURES, PlanarArm3R, WorkspaceMap, workspace_map
from ..errors import InputError
from ..parsing import parse_number
from ..progress import ProgressBar
from ..robot import Robot
from .common import add_model_argument, output_folder, print_json, resolve_model


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("workspace", help="a map of manipulability over the workspace")
    add_model_argument(p)
    p.add_argument("--resolution", type=int, default=80, help="grid cells per side (default 80)")
    p.add_argument("--samples", type=int, default=400_000, help="configurations for spatial arms")
    p.add_argument("--chunks", type=int, default=16, help="pieces of work (default 16)")
    p.add_argument(
        "--out", type=output_folder, default="workspace", help="output folder (default ./workspace)"
    )
    p.add_argument("--scheduler", help="address of a Dask distributed scheduler")
    p.add_argument(
        "--measure",
        choices=MEASURES,
        default="w",
        help="w (default) or w_dynamic, the dynamic manipulability (needs inertia, e.g. --urdf)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(run=run_workspace)
    d = sub.add_parser(
        "design", help="rank link-length variants of a planar 3R arm by manipulability"
    )
    d.add_argument("--grid", help='variants, e.g. "l0=0.7;l1=0.4:0.8:3;l2=0.6:1.0:3;l3=0.2"')
    d.add_argument("--file", help="a CSV with columns l0,l1,l2,l3, one variant a row")
    d.add_argument("--resolution", type=int, default=50, help="grid cells per side (default 50)")
    d.add_argument(
        "--out", type=output_folder, default="design", help="output folder (default ./design)"
    )
    d.add_argument("--scheduler", help="address of a Dask distributed scheduler")
    d.add_argument("--json", action="store_true", help="print the ranking as JSON")
    d.set_defaults(run=run_design)


def run_workspace(args: argparse.Namespace) -> int:
    robot = resolve_model(args)
    out = Path(args.out)
    m = workspace_map(robot, args.resolution, samples=args.samples, chunks=args.chunks,
                      out=str(out), scheduler=args.scheduler,
                      progress=ProgressBar(f"workspace {robot.name}"),
                      measure=args.measure)  # fmt: skip
    m.save(str(out / "workspace.npz"))
    from ..plotting.maps import plot_workspace  # matplotlib: only when plotting

    plot_workspace(m, path=out / "workspace.png")
    summary = {"robot": robot.name, "kind": m.kind, "resolution": args.resolution,
               "measure": m.measure, f"average_{m.measure}": m.average,
               "reachable_fraction": m.reachable_fraction,
               "files": [str(out / "workspace.npz"), str(out / "workspace.png")],
               "recomputed_chunks": list(m.recomputed_chunks),
               "undefined_cells": m.undefined_cells,
               "undefined_samples": m.undefined_samples}  # fmt: skip
    if args.json:
        print_json(summary)
    else:
        average = f"{m.average:.4g}" if math.isfinite(m.average) else "undefined"
        print(f"{robot.name}: {m.kind}, workspace-averaged {m.measure} {average}, "
              f"{100 * m.reachable_fraction:.1f}% of the grid reached")  # fmt: skip
        if m.undefined_samples:
            print(_undefined_note(robot, m))
        _say_recomputed(m.recomputed_chunks, out)
        print(f"wrote {out / 'workspace.npz'}, {out / 'workspace.png'}")
    return 0


def _undefined_note(robot: Robot, m: WorkspaceMap) -> str:
    from ..dynamics import massless_joints

    reached = int((m.count > 0).sum())
    why = "M(q) singular or w_d out of float64's range there"
    names = massless_joints(robot)
    if names:
        why = (f"M(q) is singular at every q: joint{'s' if len(names) > 1 else ''} "
               f"{', '.join(names)} move{'' if len(names) > 1 else 's'} no mass")  # fmt: skip
    return (f"{m.measure} undefined at {m.undefined_samples} of {int(m.count.sum())} samples "
            f"({why}): {m.undefined_cells} of the {reached} cells reached have no value "
            "(blank on the map)")  # fmt: skip


def _say_recomputed(chunks: tuple[int, ...], out: Path) -> None:
    if chunks:
        print(f"recomputed {len(chunks)} damaged chunk{'s' if len(chunks) > 1 else ''} "
              f"in {out / 'chunks'} (no record, or the content hash did not match): "
              f"{', '.join(str(i) for i in chunks)}")  # fmt: skip


def _variants(args: argparse.Namespace) -> list[PlanarArm3R]:
    if bool(args.grid) == bool(args.file):
        raise InputError("give either --grid or --file")
    if args.grid:
        return parse_grid(args.grid)
    path = Path(args.file)
    if not path.is_file():
        raise InputError(f"no such design file: {path}")
    try:
        return _read_variants(path)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: not a CSV text file ({exc})") from None


def _read_variants(path: Path) -> list[PlanarArm3R]:
    out: list[PlanarArm3R] = []
    with path.open(newline="") as fh:
        for k, row in enumerate(csv.DictReader(fh), start=2):
            if len(out) >= MAX_VARIANTS:
                raise InputError(f"{path}: more than {MAX_VARIANTS} variants")
            cells = [row.get(c) for c in ("l0", "l1", "l2", "l3")]
            if any(v is None for v in cells):
                raise InputError(f"{path}:{k}: need numbers in columns l0,l1,l2,l3")
            values = [parse_number(str(v), f"{path}:{k}: column l{i}")
                      for i, v in enumerate(cells)]  # fmt: skip
            try:
                out.append(PlanarArm3R(*values))
            except InputError as exc:
                raise InputError(f"{path}:{k}: {exc}") from None
    return out


def run_design(args: argparse.Namespace) -> int:
    variants = _variants(args)
    out = Path(args.out)
    d = compare_designs(variants, resolution=args.resolution, out=str(out),
                        scheduler=args.scheduler, progress=ProgressBar("design"))  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "ranking.md").write_text(d.table() + "\n")
    with (out / "ranking.csv").open("w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["rank", "l0", "l1", "l2", "l3", "average_w", "reachable_cells"])
        for r, i in enumerate(d.ranking, start=1):
            a = d.variants[i]
            wr.writerow([r, a.l0, a.l1, a.l2, a.l3, d.average_w[i], int(d.coverage[i])])
    from ..plotting.maps import plot_designs

    plot_designs(d, path=out / "ranking.png")
    if args.json:
        print_json({"ranking": [{"l0": d.variants[i].l0, "l1": d.variants[i].l1,
                                 "l2": d.variants[i].l2, "l3": d.variants[i].l3,
                                 "average_w": d.average_w[i]} for i in d.ranking],
                    "recomputed_chunks": list(d.recomputed_chunks)})  # fmt: skip
    else:
        print(d.table())
        _say_recomputed(d.recomputed_chunks, out)
        print(f"wrote {out / 'ranking.md'}, {out / 'ranking.csv'}, {out / 'ranking.png'}",
              file=sys.stdout)  # fmt: skip
    return 0
