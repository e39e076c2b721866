"""``redundancy analyze``: manipulability of one posture (section 2), and its dynamic
manipulability (Yoshikawa 1985) when the model carries inertia."""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from ..analysis import analyze
from ..dynamics import analyze_dynamics, dynamic_manipulability, mass_matrix, require_inertia
from ..errors import InputError, NumericalError
from ..kinematics import frame_poses, stack_manipulability, stacked_jacobian
from ..memory import require_memory
from ..robot import Robot
from .common import (
    add_model_argument,
    add_obstacle_arguments,
    clearance_mode,
    fmt,
    joint_values,
    obstacles_from_args,
    print_json,
    resolve_model,
)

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
    p.add_argument(
        "--frame",
        action="append",
        metavar="FRAME",
        help="a named frame (a link; see `redundancy models --urdf PATH`) whose manipulability "
        "to measure, with --task's rows; repeat it for a stack of frames (e.g. both hands)",
    )
    add_obstacle_arguments(p)
    p.add_argument(
        "--self-collision",
        action="store_true",
        help="also the self-clearance [m]: the smallest signed distance between the link "
        "pairs of the robot's SRDF (--srdf, or the one beside --urdf), else every pair of "
        "non-adjacent links; exact shapes, needs coal",
    )
    p.add_argument("--srdf", metavar="PATH", help="with --self-collision: the SRDF file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def _clearance_fields(args: argparse.Namespace, robot: Robot, q: Any) -> dict[str, Any]:
    """The JSON fields of the clearance to ``--obstacle``'s obstacles (None without any):
    the smallest signed distance [m] (negative inside), its link and obstacle, the
    witness points and the mode."""
    from ..geometry.clearance import clearance

    obstacles = obstacles_from_args(args)
    empty: dict[str, Any] = {"clearance": None, "nearest_link": None,
                             "nearest_obstacle": None, "clearance_mode": None}  # fmt: skip
    if not obstacles:
        return empty
    if not robot.geometry:
        raise InputError(
            f"model {robot.name!r} has no link geometry, so no clearance to --obstacle "
            "(a URDF's collision elements, or a catalog model, carry it)"
        )
    mode = clearance_mode(args)
    if all(g.exact is None for g in robot.geometry):
        mode = "capsules"  # the model's own shapes are its capsules (the catalog)
    c = clearance(robot, q, obstacles, mode)
    if c is None:  # pragma: no cover - geometry and obstacles are both present
        return empty
    return {
        "clearance": c.distance,
        "nearest_link": c.link,
        "nearest_obstacle": c.obstacle,
        "clearance_mode": mode,
        "clearance_points": {"link": c.point_link, "obstacle": c.point_obstacle},
    }


def _self_fields(args: argparse.Namespace, robot: Robot, q: Any) -> dict[str, Any]:
    """``self_clearance`` [m], its pair and the pairs' source (with --self-collision)."""
    from ..geometry.exact import available
    from ..geometry.selfcollision import (
        collision_pairs,
        disabled_pairs,
        self_clearance,
        srdf_beside,
    )

    if not args.self_collision:
        if args.srdf:
            raise InputError("--srdf goes with --self-collision")
        return {}
    if not available():
        raise InputError("--self-collision needs coal: pip install 'redundancy[geometry]'")
    srdf = args.srdf or (srdf_beside(args.urdf) if getattr(args, "urdf", None) else None)
    pairs = collision_pairs(robot, disabled_pairs(srdf) if srdf else None)
    sc = self_clearance(robot, q, pairs)
    return {
        "self_clearance": None if sc is None else sc.distance,
        "self_clearance_pair": None if sc is None else [sc.link_a, sc.link_b],
        "self_collision_pairs": f"SRDF {srdf}" if srdf else "non-adjacent links",
    }


def _print_clearance(fields: dict[str, Any]) -> None:
    if fields.get("self_clearance") is not None:
        a, b = fields["self_clearance_pair"]
        print(f"self        {fields['self_clearance']:.6g} m: {a} to {b} "
              f"({fields['self_collision_pairs']})")  # fmt: skip
    if fields["clearance"] is None:
        return
    inside = " (penetration)" if fields["clearance"] < 0 else ""
    print(f"clearance   {fields['clearance']:.6g} m{inside}: {fields['nearest_link']} to "
          f"{fields['nearest_obstacle']} ({fields['clearance_mode']} geometry)")  # fmt: skip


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


def _measures(a: Any) -> dict[str, Any]:
    """The JSON fields of a manipulability analysis that every form of the output shares."""
    return {
        "singular_values": a.singular_values,
        "ellipsoid_axes": a.axes,
        "ellipsoid_volume": a.volume,
        "condition_number": a.condition_number,
        "sigma_min": a.sigma_min,
        "gradient": a.gradient,
        "end_point": a.center,
    }


def run(args: argparse.Namespace) -> int:
    if args.torque_limits and not args.dynamic:
        raise InputError("--torque-limits goes with --dynamic")
    robot = resolve_model(args)
    q = joint_values(robot, args.q, args.deg)
    frames = args.frame
    if frames is None and not robot.is_serial:
        frames = list(robot.tips)
    if frames is not None and (len(frames) > 1 or not robot.is_serial):
        return _run_frames(args, robot, q, frames)
    if frames is not None:
        robot.frame(frames[0])  # an unknown name is refused with the list of frames
    at_tool = frames is None or frames[0] == robot.tips[0]
    if args.dynamic and not at_tool:
        raise InputError(f"--dynamic measures the tool frame {robot.tips[0]!r}; drop --frame")
    a = analyze(robot, q) if at_tool else analyze(robot, q, frames=frames)
    clear = {**_clearance_fields(args, robot, q), **_self_fields(args, robot, q)}
    dyn: dict[str, Any] = {}
    if args.dynamic:
        dyn = _dynamic_fields(robot, q, args.torque_limits)
        w_dyn, note = dyn.pop("w_dynamic"), None
    elif at_tool:
        w_dyn, note = _default_w_dynamic(robot, q)
    else:
        w_dyn, note = None, f"w_dynamic is that of the tool frame {robot.tips[0]!r}"
    if args.json:
        print_json(
            {
                "model": robot.name,
                "task": robot.task.name,
                "q": a.q,
                "w": a.w,
                **_measures(a),
                "w_dynamic": w_dyn,
                "w_dynamic_note": note,
                **dyn,
                **clear,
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
    _print_clearance(clear)
    return 0


def _run_frames(args: argparse.Namespace, robot: Robot, q: Any, frames: list[str]) -> int:
    """Several frames, or a tree: each frame's w and pose, and w of their stack."""
    if args.dynamic:
        raise InputError("--dynamic measures a serial chain's tool frame; it takes no stack")
    for name in frames:
        robot.frame(name)  # an unknown name is refused with the list of frames
    stack = [(name, robot.task) for name in frames]
    a = analyze(robot, q, frames=stack)
    clear = {**_clearance_fields(args, robot, q), **_self_fields(args, robot, q)}
    poses = frame_poses(robot, q, frames)
    per: dict[str, dict[str, Any]] = {}
    for name, T in zip(frames, poses, strict=True):
        w_f = stack_manipulability(robot, q, [(name, robot.task)]) if robot.m <= robot.n else None
        per[name] = {"w": w_f, "pose": T}
    w_dyn = None
    if robot.inertia is not None:
        J = stacked_jacobian(robot, q, stack)
        A = np.linalg.solve(mass_matrix(robot, q), J.T).T  # J M^-1 (M symmetric)
        w_dyn = float(math.sqrt(max(np.linalg.det(A @ A.T), 0.0)))
    if args.json:
        print_json(
            {
                "model": robot.name,
                "task": a.task,
                "q": a.q,
                "frames": per,
                "w": a.w,
                **_measures(a),
                "w_dynamic": w_dyn,
                **clear,
            }
        )
        return 0
    print(f"model       {robot.name} (n = {robot.n}, {len(frames)} frames, task {robot.task.name}"
          f" each, m = {a.singular_values.shape[0]})")  # fmt: skip
    print(f"q [rad/m]   {fmt(a.q)}")
    for name, d in per.items():
        w_txt = "n/a" if d["w"] is None else f"{d['w']:.6g}"
        print(f"frame       {name}: w = {w_txt}, position {fmt(d['pose'][:3, 3])}")
    print(f"w (stack)   {a.w:.6g}")
    print(f"sigma       {fmt(a.singular_values)}")
    print(f"cond        {a.condition_number:.6g}")
    print(f"dw/dq       {fmt(a.gradient)}")
    print(f"w_dynamic   {'none (no inertia in the model)' if w_dyn is None else f'{w_dyn:.6g}'}")
    _print_clearance(clear)
    return 0
