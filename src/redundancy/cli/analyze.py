"""``redundancy analyze``: manipulability of one posture (section 2), and its dynamic
manipulability (Yoshikawa 1985) when the model carries inertia."""

from __future__ import annotations

import argparse
from typing import Any

from ..analysis import analyze
from ..dynamics import analyze_dynamics, dynamic_manipulability, require_inertia
from ..errors import InputError, NumericalError
from ..memory import require_memory
from ..robot import Robot
from .common import add_model_argument, fmt, joint_values, print_json, resolve_model

#: plain ``analyze`` (without --dynamic) also prints w_dynamic for a model with inertia of at
#: most this many joints, where it is cheap; it is O(n^3) (measured on a loaded 2-core
#: machine: 1.2 ms at 100 joints, 0.15 s at 300, 3.8 s at 1000; w alone 0.04 to 0.13 ms),
#: so a longer chain gets it only when asked for with --dynamic
DYNAMIC_BY_DEFAULT_MAX_JOINTS = 100


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("analyze", help="manipulability, ellipsoid and gradient of one posture")
    add_model_argument(p)
    p.add_argument("--q", required=True, help="joint values, comma-separated [rad or m]")
    p.add_argument("--deg", action="store_true", help="revolute joint values are in degrees")
    p.add_argument(
        "--dynamic",
        action="store_true",
        help="also the dynamic manipulability ellipsoid, gravity offset and dw_d/dq "
        "(needs a model with inertia, e.g. --urdf)",
    )
    p.add_argument(
        "--torque-limits",
        action="store_true",
        help="with --dynamic: normalize joint torques by their effort limits",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def _require_dynamics_memory(robot: Robot) -> None:
    # M, its factor and inverse, W and the solver's copies: about ten n x n arrays
    require_memory(10 * 8.0 * robot.n**2, f"the dynamics (M(q), n x n) of {robot.n} joints",
                   "leave out --dynamic (w and its ellipsoid need no inertia), or analyze "
                   "a shorter chain (--base, --tip)")  # fmt: skip


def _default_w_dynamic(robot: Robot, q: Any) -> tuple[float | None, str | None]:
    """w_dynamic of plain ``analyze`` and why it is missing: (value, None) or (None, note).
    Kinematic analysis never needs inertia: a singular or overflowing M(q) is a note."""
    if robot.inertia is None:
        return None, "no inertia in the model"
    if robot.n > DYNAMIC_BY_DEFAULT_MAX_JOINTS:
        return None, (
            f"not computed for n = {robot.n} > {DYNAMIC_BY_DEFAULT_MAX_JOINTS} joints "
            "(O(n^3)); ask for it with --dynamic"
        )
    try:
        return float(dynamic_manipulability(robot, q)), None
    except NumericalError as exc:
        return None, f"undefined: {exc}"


def _dynamic_fields(robot: Robot, q: Any, torque_limits: bool) -> dict[str, Any]:
    require_inertia(robot)  # --dynamic on a model without inertia is an error
    _require_dynamics_memory(robot)
    d = analyze_dynamics(robot, q, torque_limits=torque_limits)
    return {
        "w_dynamic": float(dynamic_manipulability(robot, q)),
        "dynamic_ellipsoid_axes": d.axes,
        "dynamic_ellipsoid_radii": d.radii,
        "dynamic_ellipsoid_volume": d.volume,
        "dynamic_torque_limited": d.torque_limited,
        "w_dynamic_scaled": d.w_dynamic,
        "gravity_offset": d.gravity_offset,
        "gravity_torque": d.gravity_torque,
        "dynamic_gradient": d.gradient,
    }


def run(args: argparse.Namespace) -> int:
    if args.torque_limits and not args.dynamic:
        raise InputError("--torque-limits goes with --dynamic")
    robot = resolve_model(args)
    q = joint_values(robot, args.q, args.deg)
    a = analyze(robot, q)
    if args.dynamic:
        dyn = _dynamic_fields(robot, q, args.torque_limits)
        w_dyn, note = dyn.pop("w_dynamic"), None
    else:
        dyn = {}
        w_dyn, note = _default_w_dynamic(robot, q)
    if args.json:
        print_json(
            {
                "model": robot.name,
                "task": robot.task.name,
                "q": a.q,
                "w": a.w,
                "singular_values": a.singular_values,
                "ellipsoid_axes": a.axes,
                "ellipsoid_volume": a.volume,
                "condition_number": a.condition_number,
                "sigma_min": a.sigma_min,
                "gradient": a.gradient,
                "end_point": a.center,
                "w_dynamic": w_dyn,
                "w_dynamic_note": note,
                **dyn,
            }
        )
        return 0
    print(f"model       {robot.name} (n = {robot.n}, task {robot.task.name}, m = {robot.m})")
    print(f"q [rad/m]   {fmt(a.q)}")
    print(f"w           {a.w:.6g}")
    print(f"sigma       {fmt(a.singular_values)}")
    print(f"cond        {a.condition_number:.6g}")
    print(f"volume      {a.volume:.6g}  (d_m w, m = {robot.m})")
    for i, axis in enumerate(a.axes, start=1):
        print(f"axis {i:<6} {fmt(axis)}  (sigma_{i} u_{i})")
    print(f"dw/dq       {fmt(a.gradient)}")
    if w_dyn is None:
        print(f"w_dynamic   none ({note})")
    else:
        print(f"w_dynamic   {w_dyn:.6g}")
    if dyn:
        unit = "per unit torque/limit" if args.torque_limits else "per N m"
        if args.torque_limits:
            print(f"w_d scaled  {dyn['w_dynamic_scaled']:.6g}  (torques / effort limits)")
        print(f"dyn volume  {dyn['dynamic_ellipsoid_volume']:.6g}  (d_m w_d)")
        for i, axis in enumerate(dyn["dynamic_ellipsoid_axes"], start=1):
            print(f"dyn axis {i:<2} {fmt(axis)}  ({unit})")
        print(f"gravity     {fmt(dyn['gravity_offset'])}  (-J M^-1 g, the centre)")
        print(f"dw_d/dq     {fmt(dyn['dynamic_gradient'])}")
    return 0
