"""Obstacles from a scene file (the command line's ``--scene FILE.json``).

The file is one JSON object with one key, ``obstacles``, a list. Each entry is either
an ``--obstacle`` spec string (``"sphere:0.5,0,0.4,0.05"``) or an object with a
``type`` and that type's keys (lengths in metres, angles in radians, world frame)::

    {"obstacles": [
      {"type": "sphere", "name": "ball", "center": [0.5, 0.0, 0.4], "radius": 0.05},
      {"type": "box", "name": "table", "center": [0.6, 0.0, 0.2], "size": [0.6, 1.0, 0.04],
       "rpy": [0, 0, 0]},
      {"type": "capsule", "a": [0.4, -0.3, 0.5], "b": [0.4, 0.3, 0.5], "radius": 0.03},
      {"type": "mesh", "file": "bin.stl", "scale": 1.0, "xyz": [0.5, 0.3, 0.0],
       "rpy": [0, 0, 1.57]}
    ]}

- ``box``: ``size`` is the full sizes; ``rpy`` (optional) turns it, R = Rz(y) Ry(p) Rx(r).
- ``mesh``: an STL, OBJ, PLY or OFF file (read by trimesh; a path relative to the scene
  file), scaled by ``scale`` (a number or three), then placed by ``xyz`` and ``rpy``
  (optional). It is measured as its convex hull (through coal), which encloses it: the
  clearance to a concave mesh is on the safe side, never above the true one.
- ``name`` is optional (default ``scene1``, ``scene2``, ...).

Unknown keys, a missing key, a wrong count of numbers, a number that is not finite, a
size that is not positive or an unreadable mesh are each an :class:`InputError` that
names the file and the entry.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..transforms import from_rpy
from .shapes import Box, Capsule, Mesh, Obstacle, Sphere
from .spec import parse_obstacle

__all__ = ["SCENE_KEYS", "load_scene", "parse_scene"]

#: the keys each obstacle type takes (``type`` and ``name`` aside); "?" marks an optional one
SCENE_KEYS: dict[str, tuple[str, ...]] = {
    "sphere": ("center", "radius"),
    "box": ("center", "size", "rpy?"),
    "capsule": ("a", "b", "radius"),
    "mesh": ("file", "scale?", "xyz?", "rpy?"),
}


def _numbers(value: Any, count: int | tuple[int, ...], what: str) -> np.ndarray:
    counts = (count,) if isinstance(count, int) else count
    ok = isinstance(value, list) and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    )
    if not ok or len(value) not in counts or not all(math.isfinite(v) for v in value):
        want = " or ".join(str(c) for c in counts)
        raise InputError(f"{what} must be a list of {want} finite numbers, got {value!r}")
    return np.array(value, dtype=float)


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{what} must be a finite number, got {value!r}")
    return float(value)


def _mesh(entry: dict[str, Any], base: Path, what: str) -> Mesh:
    import trimesh

    from ..models.urdf import _hull_vertices

    fname = entry["file"]
    if not isinstance(fname, str) or not fname:
        raise InputError(f"{what}: file must be a mesh file name, got {fname!r}")
    path = (base / fname) if not Path(fname).is_absolute() else Path(fname)
    unreadable = InputError(f"{what}: cannot read mesh {fname!r} (an STL, OBJ, PLY or OFF file "
                            "with vertices, relative to the scene file)")  # fmt: skip
    if not path.is_file():
        raise unreadable
    try:
        mesh = trimesh.load(str(path), force="mesh")
        verts = np.asarray(getattr(mesh, "vertices", ()), dtype=np.float64)
    except Exception:  # trimesh raises many kinds
        raise unreadable from None
    if verts.ndim != 2 or verts.shape[0] < 4 or not np.all(np.isfinite(verts)):
        raise unreadable
    scale = entry.get("scale", 1.0)
    s = (np.full(3, _number(scale, f"{what}: scale")) if not isinstance(scale, list)
         else _numbers(scale, 3, f"{what}: scale"))  # fmt: skip
    if np.any(s <= 0):
        raise InputError(f"{what}: scale must be > 0, got {scale!r}")
    T = from_rpy(_numbers(entry.get("xyz", [0, 0, 0]), 3, f"{what}: xyz"),
                 _numbers(entry.get("rpy", [0, 0, 0]), 3, f"{what}: rpy"))  # fmt: skip
    hull = _hull_vertices(verts * s)
    if hull.shape[0] < 4 or np.linalg.matrix_rank(hull - hull.mean(axis=0), tol=1e-9) < 3:
        raise InputError(f"{what}: mesh {fname!r} is flat (its hull has no volume)")
    try:
        faces = np.asarray(trimesh.convex.convex_hull(hull).faces, dtype=np.int64)
        hull_v = np.asarray(trimesh.convex.convex_hull(hull).vertices, dtype=float)
    except Exception:  # pragma: no cover - qhull accepted the same points above
        faces, hull_v = np.empty((0, 3), dtype=np.int64), hull
    return Mesh(hull_v @ T[:3, :3].T + T[:3, 3], faces, str(path))


def _entry(entry: Any, k: int, base: Path, where: str) -> Obstacle:
    name = f"scene{k}"
    what = f"{where}: obstacle {k}"
    if isinstance(entry, str):
        return parse_obstacle(entry, name)
    if not isinstance(entry, dict):
        raise InputError(f"{what} must be an object with a type, or a spec string, got "
                         f"{type(entry).__name__}")  # fmt: skip
    kind = entry.get("type")
    if kind not in SCENE_KEYS:
        raise InputError(f"{what}: type must be one of {', '.join(SCENE_KEYS)}, got {kind!r}")
    keys = SCENE_KEYS[kind]
    allowed = {k.rstrip("?") for k in keys} | {"type", "name"}
    unknown = sorted(set(entry) - allowed)
    if unknown:
        raise InputError(f"{what} ({kind}): unknown key(s) {', '.join(map(repr, unknown))}; "
                         f"a {kind} takes type, name, {', '.join(keys)} (? = optional)")  # fmt: skip
    missing = [k for k in keys if not k.endswith("?") and k not in entry]
    if missing:
        raise InputError(f"{what} ({kind}): missing {', '.join(missing)}")
    if "name" in entry:
        if not isinstance(entry["name"], str) or not entry["name"]:
            raise InputError(f"{what}: name must be a non-empty string, got {entry['name']!r}")
        name = entry["name"]
    what = f"{what} ({name})"
    if kind == "sphere":
        r = _number(entry["radius"], f"{what}: radius")
        if r <= 0:
            raise InputError(f"{what}: the radius must be > 0, got {r:g}")
        return Obstacle(name, Sphere(_numbers(entry["center"], 3, f"{what}: center"), r))
    if kind == "capsule":
        r = _number(entry["radius"], f"{what}: radius")
        if r <= 0:
            raise InputError(f"{what}: the radius must be > 0, got {r:g}")
        return Obstacle(name, Capsule(_numbers(entry["a"], 3, f"{what}: a"),
                                      _numbers(entry["b"], 3, f"{what}: b"), r))  # fmt: skip
    if kind == "box":
        size = _numbers(entry["size"], 3, f"{what}: size")
        if np.any(size <= 0):
            raise InputError(f"{what}: the sizes must be > 0, got {size.tolist()}")
        R = from_rpy((0, 0, 0), _numbers(entry.get("rpy", [0, 0, 0]), 3, f"{what}: rpy"))[:3, :3]
        return Obstacle(name, Box(_numbers(entry["center"], 3, f"{what}: center"), 0.5 * size, R))
    return Obstacle(name, _mesh(entry, base, what))


def parse_scene(data: Any, base: str | Path = ".", where: str = "scene") -> list[Obstacle]:
    """The obstacles of a parsed scene (see the module); mesh files relative to ``base``.

    Raises:
        InputError: anything malformed (the message names ``where`` and the entry).
    """
    if not isinstance(data, dict) or set(data) != {"obstacles"}:
        keys = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise InputError(f"{where}: a scene is an object with one key, obstacles (a list), "
                         f"got {keys}")  # fmt: skip
    items = data["obstacles"]
    if not isinstance(items, list):
        raise InputError(f"{where}: obstacles must be a list, got {type(items).__name__}")
    out = [_entry(e, k, Path(base), where) for k, e in enumerate(items, start=1)]
    names = [o.name for o in out]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InputError(f"{where}: obstacle names repeat: {', '.join(dupes)}")
    return out


def load_scene(path: str | Path) -> list[Obstacle]:
    """The obstacles of a scene file (JSON, see the module).

    Raises:
        InputError: the file cannot be read, is not JSON, or anything in it is
            malformed (the message names the file and the entry).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        raise InputError(f"cannot read scene file {str(path)!r}") from None
    try:
        data = json.loads(text, parse_constant=lambda c: float("nan"))
    except json.JSONDecodeError as exc:
        raise InputError(f"scene file {p.name!r} is not JSON: {exc.msg} at line {exc.lineno}"
                         ) from None  # fmt: skip
    return parse_scene(data, p.parent, f"scene file {p.name!r}")
