"""Parsing and printing shared by the commands."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from ..errors import InputError
from ..models import get_model, model_names
from ..robot import Robot


def add_model_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "model",
        metavar="MODEL",
        nargs="?",
        help="catalog model name (see `redundancy models`), or use --urdf",
    )
    parser.add_argument("--urdf", metavar="PATH", help="load the robot from a URDF file instead")
    parser.add_argument("--base", metavar="LINK", help="with --urdf: the chain's base link")
    parser.add_argument("--tip", metavar="LINK", help="with --urdf: the chain's tip link")
    parser.add_argument(
        "--task", help="task: planar, position, pose, orientation or a list like x,y,rz"
    )


def resolve_model(args: argparse.Namespace) -> Robot:
    """The robot named by MODEL or --urdf (with --base, --tip, --task)."""
    task = getattr(args, "task", None)
    urdf = getattr(args, "urdf", None)
    if urdf:
        if args.model:
            raise InputError("give either MODEL or --urdf, not both")
        from ..models.urdf import load_urdf

        return load_urdf(urdf, base=args.base, tip=args.tip, task=task or "pose")
    if getattr(args, "base", None) or getattr(args, "tip", None):
        raise InputError("--base and --tip go with --urdf")
    if not args.model:
        raise InputError(f"give a MODEL ({', '.join(model_names())}) or --urdf PATH")
    return get_model(args.model, task=task)


def parse_floats(text: str, what: str) -> np.ndarray:
    """Comma- or space-separated numbers; an InputError naming ``what`` otherwise."""
    parts = [p for p in text.replace(",", " ").split() if p]
    try:
        values = np.array([float(p) for p in parts])
    except ValueError:
        raise InputError(f"{what} must be numbers separated by commas, got {text!r}") from None
    if values.size == 0:
        raise InputError(f"{what} is empty")
    return values


def joint_values(robot: Robot, text: str, degrees: bool) -> np.ndarray:
    """Joint values from the command line; revolute ones converted from degrees if asked."""
    q = robot.check_q(parse_floats(text, "--q"), batch=False)
    if degrees:
        q = np.where(robot.revolute, np.radians(q), q)
    return q


def jsonable(value: Any) -> Any:
    """numpy and non-finite floats to plain JSON (inf and NaN become null)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_json(obj: Any) -> None:
    json.dump(jsonable(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def fmt(values: np.ndarray, digits: int = 6) -> str:
    return "[" + ", ".join(f"{v:.{digits}g}" for v in np.asarray(values).ravel()) + "]"
