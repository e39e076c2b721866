"""The C++ anchor: ``cpp/anchor.cpp`` built against the Pinocchio wheel's headers.

Pinocchio's headers come with the ``pin`` wheel and Eigen's with ``cmeel-eigen`` (both
under ``site-packages/cmeel.prefix/include``); the system C++ compiler (``$CXX``, else
g++, c++ or clang++) builds the program header-only with -O3 -march=native. The binary is
kept in the user's cache directory, keyed by a hash of the source, the flags and the
include directories, so only the first run pays the build (about a minute of CPU).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import site
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

SOURCE = Path(__file__).with_name("cpp") / "anchor.cpp"
# what Pinocchio's CMake target exports to its users (lib/cmake/pinocchio), minus the
# template-instantiation switch: the anchor is header-only
DEFINES = (
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
    "-DNDEBUG",
)
FLAGS = ("-O3", "-march=native", "-std=c++17")


class UnavailableError(Exception):
    """The anchor cannot be built here (the message says why, in one line)."""


def compiler() -> str:
    for name in (os.environ.get("CXX"), "g++", "c++", "clang++"):
        if name and shutil.which(name):
            return str(shutil.which(name))
    raise UnavailableError("no C++ compiler found (set CXX or install g++)")


def include_dirs() -> list[Path]:
    """cmeel.prefix/include and its eigen3 folder, from the first site-packages that has both."""
    roots = [*site.getsitepackages(), site.getusersitepackages(), *sys.path]
    for root in roots:
        inc = Path(root) / "cmeel.prefix" / "include"
        if (inc / "pinocchio" / "config.hpp").is_file() and (inc / "eigen3" / "Eigen").is_dir():
            return [inc, inc / "eigen3"]
    raise UnavailableError(
        "Pinocchio or Eigen headers not found (pip install pin cmeel-eigen, the bench extra)"
    )


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "redundancy" / "benchmarks"


def build(n: int) -> Path:
    """The anchor binary for an n-joint arm, built once per source, flags and headers."""
    cxx = compiler()
    incs = include_dirs()
    args = [*FLAGS, *DEFINES, f"-DNJ={n}", *(f"-I{p}" for p in incs)]
    key = hashlib.sha256("\0".join([SOURCE.read_text(), cxx, *args]).encode()).hexdigest()[:16]
    out = _cache_dir() / f"anchor-{n}-{key}"
    if out.is_file():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + f".{os.getpid()}.tmp")
    proc = subprocess.run([cxx, *args, str(SOURCE), "-o", str(tmp)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise UnavailableError(f"the C++ anchor did not build: {proc.stderr.strip()[-400:]}")
    os.replace(tmp, out)  # atomic: a concurrent run sees the whole binary or none
    return out


def _model_text(model: Any, pin: Any) -> str:
    """The anchor's model file: per joint its type, axis and placement in its parent."""
    lines = [str(model.nq)]
    for j in range(1, model.njoints):
        jm = model.joints[j]
        name = jm.shortname()
        axis = [0.0, 0.0, 1.0]
        if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
            kind = name[-1]
        elif name == "JointModelRevoluteUnaligned":
            kind = "U"
            axis = list(jm.extract().axis)
        else:
            raise UnavailableError(f"the anchor handles revolute joints only, not {name}")
        M = model.jointPlacements[j]
        nums = [*axis, *M.rotation.ravel(), *M.translation]
        lines.append(kind + " " + " ".join(f"{x:.17g}" for x in nums))
    return "\n".join(lines) + "\n"


def run(
    model: Any,
    pin: Any,
    q: np.ndarray,
    v6: np.ndarray,
    k1: float,
    Q: np.ndarray,
    *,
    number: int,
    repeat: int = 7,
) -> dict[str, Any]:
    """Build (once) and run the anchor on ``model``; returns its JSON (q_dot of both paths,
    w and dw/dq of the first batch rows, timings [s])."""
    exe = build(model.nq)
    with tempfile.TemporaryDirectory() as tmp:
        mf = Path(tmp) / "model.txt"
        qf = Path(tmp) / "Q.bin"
        text = _model_text(model, pin)
        text += " ".join(f"{x:.17g}" for x in (*q, *v6, k1)) + f"\n{number} {repeat}\n"
        mf.write_text(text)
        np.ascontiguousarray(Q, dtype=np.float64).tofile(qf)
        proc = subprocess.run([str(exe), str(mf), str(qf)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"the C++ anchor failed: {proc.stderr.strip()[-400:]}")
    out: dict[str, Any] = json.loads(proc.stdout)
    return out


TREE_SOURCE = Path(__file__).with_name("cpp") / "tree_anchor.cpp"


def build_tree() -> Path:
    """The tree anchor's binary (``cpp/tree_anchor.cpp``), built once per source and flags."""
    cxx = compiler()
    incs = include_dirs()
    args = [*FLAGS, *DEFINES, *(f"-I{p}" for p in incs)]
    key = hashlib.sha256("\0".join([TREE_SOURCE.read_text(), cxx, *args]).encode()).hexdigest()
    out = _cache_dir() / f"tree-anchor-{key[:16]}"
    if out.is_file():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + f".{os.getpid()}.tmp")
    proc = subprocess.run([cxx, *args, str(TREE_SOURCE), "-o", str(tmp)], capture_output=True,
                          text=True)  # fmt: skip
    if proc.returncode != 0:
        raise UnavailableError(f"the C++ tree anchor did not build: {proc.stderr.strip()[-400:]}")
    os.replace(tmp, out)
    return out


def _tree_text(robot: Any) -> str:
    """The tree anchor's model file from a :class:`~redundancy.Robot` (its ``tree`` arrays):
    joints as Pinocchio's URDF parser types them (RX/RY/RZ on a coordinate axis, else
    unaligned), frames on their joints."""
    t = robot.tree
    lines = [f"{t.n} {len(t.names)}"]
    for i in range(t.n):
        a = t.axes[i]
        if t.types[i] == 1:
            kind = "P"
        elif tuple(a) in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
            kind = "XYZ"[int(np.argmax(a))]
        else:
            kind = "U"
        M = t.origins[i]
        nums = [*a, *M[:3, :3].ravel(), *M[:3, 3]]
        lines.append(f"{int(t.parent[i]) + 1} {kind} " + " ".join(f"{x:.17g}" for x in nums))
    for f in range(len(t.names)):
        M = t.foffset[f]
        nums = [*M[:3, :3].ravel(), *M[:3, 3]]
        lines.append(f"{int(t.fjoint[f]) + 1} " + " ".join(f"{x:.17g}" for x in nums))
    return "\n".join(lines) + "\n"


def run_tree(robot: Any, q: np.ndarray, *, number: int, repeat: int = 7) -> dict[str, Any]:
    """Build (once) and run the tree anchor; returns its JSON (poses (F, 16), J (F, 6 nv),
    frames_s [s])."""
    exe = build_tree()
    with tempfile.TemporaryDirectory() as tmp:
        mf = Path(tmp) / "tree.txt"
        text = _tree_text(robot) + " ".join(f"{x:.17g}" for x in q) + f"\n{number} {repeat}\n"
        mf.write_text(text)
        proc = subprocess.run([str(exe), str(mf)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"the C++ tree anchor failed: {proc.stderr.strip()[-400:]}")
    out: dict[str, Any] = json.loads(proc.stdout)
    return out
