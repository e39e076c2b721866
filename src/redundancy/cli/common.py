"""Parsing and printing shared by the commands."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from ..errors import InputError
from ..models import get_model, model_names
from ..parsing import parse_number, parse_numbers, parse_whole
from ..robot import Robot

# the largest whole number an option takes (counts, seeds, ports): far past any
# real request, and small enough that no arithmetic on it overflows
MAX_INT_OPTION = 2**63 - 1


class CommandLineError(Exception):
    """A usage error found by the parser (printed as one line, exit status 2)."""


def whole_number(text: str) -> int:
    """An option value of ``type=int``: a whole number from 0 to 2^63 - 1 (ASCII digits,
    see :mod:`redundancy.parsing`)."""
    try:
        return parse_whole(text, "", high=MAX_INT_OPTION)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def finite_number(text: str) -> float:
    """An option value of ``type=float``: a finite number (no nan, inf or overflow; ASCII
    digits, sign, point and exponent, see :mod:`redundancy.parsing`)."""
    try:
        return parse_number(text, "")
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


class Parser(argparse.ArgumentParser):
    """The command line's parser: one-line usage errors, checked numbers.

    Every option declared with ``type=int`` takes whole numbers from 0 to
    :data:`MAX_INT_OPTION` and every ``type=float`` option finite numbers, on
    every command and subcommand (the subparsers are of this class too). Ranges
    beyond that (dt > 0, ...) are checked where the values are used.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.register("type", int, whole_number)
        self.register("type", float, finite_number)

    def error(self, message: str) -> NoReturn:
        raise CommandLineError(f"{message} (see `{self.prog} --help`)")


def output_folder(text: str) -> str:
    """An option value naming a folder for output files (``type=output_folder``).

    Checked when the command line is parsed, before any work: the path and its
    parents must not be existing files, and the folder (or, if it does not exist
    yet, the nearest existing parent in which it will be made) must be writable.
    Nothing is created here.
    """
    path = Path(text)
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder, got an empty name")
    for part in (path, *path.parents):
        if not part.exists():
            continue
        if not part.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: {part} exists and is not a folder")
        if not os.access(part, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"{text}: {part} is not writable")
        break
    return text


def animation_file(text: str) -> str:
    """An option value naming an animation to write: ``.gif`` or ``.mp4`` in a writable folder."""
    path = Path(text)
    if path.suffix.lower() not in (".gif", ".mp4"):
        raise argparse.ArgumentTypeError(f"animation files end in .gif or .mp4, got {path.name!r}")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder")
    parent = path.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such folder {parent}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text}: the folder {parent} is not writable")
    return text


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
    add_tree_arguments(parser)
    parser.add_argument(
        "--no-inertia",
        action="store_true",
        help="with --urdf: leave the links' inertial data out (kinematics only)",
    )
    parser.add_argument(
        "--task", help="task: planar, position, pose, orientation or a list like x,y,rz"
    )


def add_tree_arguments(parser: argparse.ArgumentParser) -> None:
    """--tips and --mobile-base (with add_model_argument's, or on their own)."""
    parser.add_argument(
        "--tips",
        metavar="T1,T2",
        help="with --urdf: the tool frames (links); the robot is the subtree that moves them",
    )
    parser.add_argument(
        "--mobile-base",
        choices=["planar"],
        help="put the robot on a holonomic base: x, y and yaw joints in front of q",
    )


def add_acceleration_arguments(parser: argparse.ArgumentParser) -> None:
    """--acceleration-limits / --no-acceleration-limits (on by default where the model has
    them): every step's |q_dot - q_dot_prev| <= a_max dt, from rest."""
    parser.add_argument(
        "--acceleration-limits",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="bound every step of the law by the joints' acceleration limits, |q_dot - "
        "q_dot_prev| <= a_max dt, from rest (default: on where the model has them, as the "
        "catalog panda's, libfranka's)",
    )


def acceleration_limits_from_args(args: argparse.Namespace, robot: Robot) -> np.ndarray | None:
    """a_max (n,) [rad/s^2] to step the law with, or None: the robot's own acceleration
    limits (or the documented ones for its joint names, as a URDF Panda's) unless
    --no-acceleration-limits; InputError for --acceleration-limits on a model without any."""
    from ..models.catalog import documented_acceleration_limits

    flag = getattr(args, "acceleration_limits", None)
    if flag is False:
        return None
    a: np.ndarray | None = None
    if robot.has_acceleration_limits:
        a = robot.acceleration_limits
    else:
        a = documented_acceleration_limits(robot.joint_names)
    if a is None and flag:
        raise InputError(
            f"model {robot.name!r} has no joint acceleration limits (the catalog panda has "
            "libfranka's); leave out --acceleration-limits"
        )
    return a


def resolve_model(args: argparse.Namespace) -> Robot:
    """The robot named by MODEL or --urdf (with --base, --tip or --tips, --task), on a
    mobile base with --mobile-base."""
    task = getattr(args, "task", None)
    urdf = getattr(args, "urdf", None)
    if urdf:
        if args.model:
            raise InputError("give either MODEL or --urdf, not both")
        from ..models.urdf import load_urdf

        tips = getattr(args, "tips", None)
        tip_list = None
        if tips is not None:
            tip_list = [t.strip() for t in tips.split(",") if t.strip()]
            if not tip_list:
                raise InputError(f"--tips must name links separated by commas, got {tips!r}")
            if args.tip:
                raise InputError("give --tip or --tips, not both")
        robot = load_urdf(urdf, base=args.base, tip=args.tip, tips=tip_list, task=task,
                          inertia=not getattr(args, "no_inertia", False))  # fmt: skip
    else:
        if getattr(args, "base", None) or getattr(args, "tip", None) or getattr(args, "tips", None):
            raise InputError("--base, --tip and --tips go with --urdf")
        if getattr(args, "no_inertia", False):
            raise InputError("--no-inertia goes with --urdf (a catalog model's inertia is its own)")
        if not args.model:
            raise InputError(f"give a MODEL ({', '.join(model_names())}) or --urdf PATH")
        robot = get_model(args.model, task=task)
    if getattr(args, "mobile_base", None):
        robot = robot.with_mobile_base(args.mobile_base)
    return robot


def parse_floats(text: str, what: str) -> np.ndarray:
    """Comma- or blank-separated finite numbers (each by :func:`redundancy.parsing.parse_number`);
    an InputError naming ``what`` and the bad token otherwise."""
    values = np.array(parse_numbers(text, what), dtype=float)
    if values.size == 0:
        raise InputError(f"{what} is empty: give numbers separated by commas, e.g. 0.1,-0.5")
    return values


def joint_values(robot: Robot, text: str, degrees: bool) -> np.ndarray:
    """Joint values from the command line; revolute ones converted from degrees if asked."""
    q = robot.check_q(parse_floats(text, "--q"), batch=False)
    if degrees:
        q = np.where(robot.revolute, np.radians(q), q)
    return q


def jsonable(value: Any) -> Any:
    """numpy and non-finite floats to plain JSON (inf and NaN become null)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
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


def add_obstacle_arguments(parser: argparse.ArgumentParser, *, mode: bool = True) -> None:
    """``--obstacle SPEC`` (repeatable), ``--scene FILE.json`` and (with ``mode``)
    ``--clearance-mode``."""
    from ..geometry.spec import OBSTACLE_FORMS

    parser.add_argument(
        "--obstacle",
        action="append",
        metavar="SPEC",
        help="an obstacle in the world frame [m, rad], repeatable: " + ", ".join(OBSTACLE_FORMS),
    )
    add_scene_argument(parser)
    if not mode:
        return
    parser.add_argument(
        "--clearance-mode",
        choices=("exact", "capsules", "fast"),
        default=None,
        help="the links' shapes for the clearance: exact (the URDF's primitives and mesh "
        "hulls, through coal; the default when coal is installed) or capsules, also "
        "named fast (the enclosing capsules: compiled, never above the exact value, a few "
        "cm below it); a catalog model's shapes are its capsules, which enclose the real "
        "links",
    )


def add_scene_argument(parser: argparse.ArgumentParser) -> None:
    """``--scene FILE.json``: obstacles from a file (redundancy.geometry.scene)."""
    parser.add_argument(
        "--scene",
        metavar="FILE.json",
        help='obstacles from a JSON file: {"obstacles": [...]}, each an --obstacle spec '
        'string or an object such as {"type": "box", "center": [X, Y, Z], "size": [SX, SY, '
        'SZ], "rpy": [R, P, Y]}; types sphere (center, radius), box, capsule (a, b, '
        "radius) and mesh (file: STL/OBJ beside the scene, scale, xyz, rpy; measured as "
        "its convex hull, through coal); added to --obstacle's",
    )


def obstacles_from_args(args: argparse.Namespace) -> list[Any]:
    """The obstacles of ``--scene`` (named as in the file, default scene1, scene2, ...)
    and of ``--obstacle`` (named obstacle1, obstacle2, ...).

    Raises:
        InputError: a malformed spec or scene file, or two obstacles of one name.
    """
    from ..geometry.scene import load_scene
    from ..geometry.spec import parse_obstacle

    scene = getattr(args, "scene", None)
    out = load_scene(scene) if scene else []
    specs = getattr(args, "obstacle", None) or []
    out += [parse_obstacle(s, f"obstacle{k}") for k, s in enumerate(specs, start=1)]
    names = [o.name for o in out]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InputError(f"obstacle names repeat (--scene and --obstacle): {', '.join(dupes)}")
    return out


def clearance_mode(args: argparse.Namespace) -> str:
    """``--clearance-mode`` ("fast" is "capsules"), or its default: exact when coal can be
    imported."""
    from ..geometry.clearance import check_mode
    from ..geometry.exact import available

    mode = getattr(args, "clearance_mode", None)
    if mode is None:
        return "exact" if available() else "capsules"
    mode = check_mode(mode)
    if mode == "exact" and not available():
        raise InputError(
            "--clearance-mode exact needs coal: pip install 'redundancy[geometry]' (or use "
            "--clearance-mode capsules)"
        )
    return str(mode)
