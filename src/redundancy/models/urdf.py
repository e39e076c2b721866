"""Serial chains from URDF files (parsed by yourdfpy).

The chain runs from a base link to a tip link (defaults: the root, and the
single deepest leaf). Fixed joints are folded into the next joint's origin (or
the tool transform); revolute, continuous and prismatic joints become the
chain's joints with the file's limits. Collision geometry (boxes, cylinders,
spheres; meshes by their bounding capsule) becomes the link capsules.

The links' inertial elements become the chain's bodies (:class:`Inertia`): a
link fixed to joint i's link is lumped into body i, and so are the links
beyond the chain (past the tip, or on side branches) with their joints locked
at zero, as Pinocchio's ``buildReducedModel`` does. Links fixed to the base do
not move and are left out. A file without any inertial element gives a robot
whose ``inertia`` is None.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np

from ..errors import InputError, ModelError
from ..geometry.links import LinkGeometry, VisualMesh, bounding_capsule
from ..geometry.shapes import Capsule
from ..inertia import Inertia, RigidBody
from ..parsing import parse_number, parse_numbers
from ..robot import Joint, JointType, Robot, joints_from_sequence
from ..task import Task

__all__ = ["example_urdf", "load_urdf"]


def example_urdf(suffix: str) -> Path:
    """The file of the ``example-robot-data`` package whose path ends with ``suffix``,
    e.g. ``"panda_description/urdf/panda.urdf"``.

    Raises:
        ModelError: the package is not installed, or has no such file.
    """
    import importlib.metadata

    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise ModelError(
            "example-robot-data is not installed: pip install example-robot-data"
        ) from None
    for f in dist.files or []:
        if str(f).endswith(suffix):
            return Path(str(dist.locate_file(f)))
    raise ModelError(f"example-robot-data has no file ending in {suffix!r}")


_MOVING = {"revolute": JointType.REVOLUTE, "continuous": JointType.REVOLUTE,
           "prismatic": JointType.PRISMATIC}  # fmt: skip


def _err(path: Path, what: str) -> ModelError:
    return ModelError(f"{path}: {what}")


def _origin(T: np.ndarray | None) -> np.ndarray:
    return np.eye(4) if T is None else np.asarray(T, dtype=float)


def _box_corners(size: np.ndarray) -> np.ndarray:
    h = 0.5 * np.asarray(size, dtype=float)
    return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h


def _collision_capsules(path: Path, link: Any, frame_T: np.ndarray) -> list[Capsule]:
    """Capsules (in the moving frame) of one link's collision elements."""
    import trimesh
    import yourdfpy

    out: list[Capsule] = []
    for col in getattr(link, "collisions", []) or []:
        T = frame_T @ _origin(col.origin)
        g = col.geometry
        if g.sphere is not None:
            cap = Capsule((0, 0, 0), (0, 0, 0), float(g.sphere.radius))
        elif g.cylinder is not None:
            half = 0.5 * float(g.cylinder.length)
            cap = Capsule((0, 0, -half), (0, 0, half), float(g.cylinder.radius))
        elif g.box is not None:
            cap = bounding_capsule(_box_corners(np.asarray(g.box.size)))
        elif g.mesh is not None:
            # one message whether the file is missing, unreadable or empty, so that
            # an error never tells which paths exist on this machine
            unreadable = _err(
                path,
                f"link {link.name!r}: cannot read collision mesh {g.mesh.filename!r} (a mesh "
                "file that trimesh reads, with vertices, is needed; or pass collision=False)",
            )
            fname = yourdfpy.filename_handler_magic(g.mesh.filename, dir=str(path.parent))
            if not Path(fname).is_file():
                raise unreadable
            try:
                mesh = trimesh.load(fname, force="mesh")
                verts = np.asarray(getattr(mesh, "vertices", ()), dtype=np.float64)
            except Exception:  # trimesh raises many kinds
                raise unreadable from None
            if verts.size == 0 or not np.all(np.isfinite(verts)):
                raise unreadable
            scale = np.asarray(g.mesh.scale if g.mesh.scale is not None else 1.0, dtype=float)
            cap = bounding_capsule(verts * scale)
        else:
            continue
        out.append(cap.transformed(T))
    return out


def _visual_meshes(path: Path, link: Any, frame: int, frame_T: np.ndarray) -> list[VisualMesh]:
    """The link's visual mesh files that exist (others are left to the capsules)."""
    import yourdfpy

    out = []
    for vis in getattr(link, "visuals", []) or []:
        g = vis.geometry
        if g is None or g.mesh is None:
            continue
        fname = yourdfpy.filename_handler_magic(g.mesh.filename, dir=str(path.parent))
        if not Path(fname).is_file():
            continue
        scale = np.broadcast_to(
            np.asarray(g.mesh.scale if g.mesh.scale is not None else 1.0, float), (3,)
        )
        out.append(VisualMesh(link.name, frame, str(fname), frame_T @ _origin(vis.origin),
                              (float(scale[0]), float(scale[1]), float(scale[2]))))  # fmt: skip
    return out


# a moving joint whose name holds one of these words opens or closes a gripper;
# a default tip stops before it (see load_urdf)
GRIPPER_WORDS = ("gripper", "finger", "jaw")


def is_gripper_joint(name: str) -> bool:
    """Whether a joint is a gripper's by its name (see :data:`GRIPPER_WORDS`)."""
    low = name.lower()
    return any(word in low for word in GRIPPER_WORDS)


def _check_structure(p: Path, root: ElementTree.Element) -> None:
    """What URDF requires of the elements, said in words (yourdfpy raises KeyError)."""
    if root.tag != "robot":
        raise _err(p, f"the root element is <{root.tag}>, a URDF's is <robot>")
    missing = []
    if not root.get("name"):
        missing.append("the name attribute of <robot>")
    if root.find("link") is None:
        missing.append("any <link> element")
    if missing:
        raise _err(p, f"is not a usable URDF: it lacks {' and '.join(missing)}")
    for k, link in enumerate(root.findall("link"), start=1):
        if not link.get("name"):
            raise _err(p, f"<link> number {k} has no name attribute")
    for k, joint in enumerate(root.findall("joint"), start=1):
        label = (
            f"<joint name={joint.get('name')!r}>" if joint.get("name") else f"<joint> number {k}"
        )
        for attr in ("name", "type"):
            if not joint.get(attr):
                raise _err(p, f"{label} has no {attr} attribute")
        for tag in ("parent", "child"):
            el = joint.find(tag)
            if el is None or not el.get("link"):
                raise _err(p, f"{label} has no <{tag} link=...> element")


#: the numeric attributes of the elements the loader reads, each a list of numbers
#: (yourdfpy reads them with float(), which takes "1_0" for 10 and a full-width "１"
#: for 1): element tag -> (attributes, whether inf and nan are refused here). Mass and
#: inertia values are checked for what they mean where the bodies are made.
_NUMERIC_ATTRIBUTES: dict[str, tuple[tuple[str, ...], bool]] = {
    "origin": (("xyz", "rpy"), True),
    "axis": (("xyz",), True),
    "box": (("size",), True),
    "cylinder": (("radius", "length"), True),
    "sphere": (("radius",), True),
    "mesh": (("scale",), True),
    "mass": (("value",), False),
    "inertia": (("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), False),
}
_LIMIT_ATTRIBUTES = ("lower", "upper", "velocity", "effort")


def _check_numbers(p: Path, root: ElementTree.Element) -> None:
    """Every numeric attribute the loader reads is written by the strict rule of
    :mod:`redundancy.parsing` (ASCII digits, sign, point, exponent)."""
    for kind in ("link", "joint"):
        for owner in root.findall(kind):
            for el in owner.iter():
                attrs, finite = _NUMERIC_ATTRIBUTES.get(str(el.tag), ((), True))
                for attr in attrs:
                    text = el.get(attr)
                    if text is None:
                        continue
                    label = f"{kind} {owner.get('name')!r} <{el.tag} {attr}={text!r}>"
                    try:
                        parse_numbers(text, "", finite=finite)
                    except InputError as exc:
                        raise _err(p, f"{label}: {exc}") from None


def _joint_limits(p: Path, root: ElementTree.Element) -> dict[str, dict[str, float]]:
    """The ``<limit>`` attributes of each joint, by joint name, read from the file's text
    by :func:`redundancy.parsing.parse_number` (not by yourdfpy's float()).

    A limit must be a finite number: NaN, inf, a negative velocity or effort are
    refused, naming the joint. A velocity or effort of 0 is how many files say "not
    given" (it is read as no limit, as is a missing attribute).
    """
    out: dict[str, dict[str, float]] = {}
    for joint in root.findall("joint"):
        name = str(joint.get("name"))
        if name in out:
            raise _err(p, f"two joints are named {name!r}")
        values: dict[str, float] = {}
        limit = joint.find("limit")
        for attr in _LIMIT_ATTRIBUTES if limit is not None else ():
            text = limit.get(attr) if limit is not None else None
            if text is None:
                continue
            label = f"joint {name!r} <limit {attr}={text!r}>"
            try:
                value = parse_number(text, "", finite=False)
            except InputError as exc:
                raise _err(p, f"{label}: {exc}") from None
            if not math.isfinite(value):
                raise _err(p, f"{label}: a limit must be a finite number (leave the "
                              "attribute out for no limit)")  # fmt: skip
            if attr in ("velocity", "effort") and value < 0:
                raise _err(p, f"{label}: the {attr} limit must be >= 0 (0 or no attribute: "
                              "no limit)")  # fmt: skip
            values[attr] = value
        lo, hi = values.get("lower", -math.inf), values.get("upper", math.inf)
        if joint.get("type") != "continuous" and lo > hi:
            raise _err(p, f"joint {name!r} <limit>: lower {lo:g} is above upper {hi:g}")
        out[name] = values
    return out


def _link_body(path: Path, link: Any) -> RigidBody | None:
    """The link's inertial element in the link frame, or None when it has none."""
    inertial = getattr(link, "inertial", None)
    if inertial is None:
        return None
    T = _origin(inertial.origin)
    mass = float(inertial.mass) if inertial.mass is not None else 0.0
    inertia = np.asarray(inertial.inertia if inertial.inertia is not None else np.zeros((3, 3)))
    try:
        body = RigidBody(mass, np.zeros(3), inertia)
    except ModelError as exc:
        raise _err(path, f"link {link.name!r} inertial: {exc}") from None
    return body.transformed(T)


def _lumped_inertia(
    path: Path,
    links: dict[str, Any],
    children: dict[str, list[Any]],
    placed: dict[str, tuple[int, np.ndarray]],
    n: int,
) -> Inertia | None:
    """One body per joint: each chain link (``placed``: link -> (frame, frame-to-link
    transform)) with every link below it that is off the chain, joints locked at zero."""
    bodies = [RigidBody() for _ in range(n)]
    found = False
    stack = [(name, frame, T) for name, (frame, T) in placed.items()]
    while stack:
        name, frame, T = stack.pop()
        body = _link_body(path, links[name])
        if body is not None:
            found = True
            if frame >= 0:
                bodies[frame] = bodies[frame] + body.transformed(T)
        for j in children[name]:
            if j.child not in placed:
                stack.append((j.child, frame, T @ _origin(j.origin)))
    if not found:
        return None
    return Inertia.from_bodies(bodies, source=f"URDF {path} inertial elements")


def load_urdf(
    path: str | Path,
    *,
    base: str | None = None,
    tip: str | None = None,
    task: Task | str | None = None,
    collision: bool = True,
) -> Robot:
    """Load the serial chain from ``base`` to ``tip`` of a URDF file.

    Args:
        path: the URDF file.
        base: the chain's first link; default the root link.
        tip: the chain's last link. The default is the deepest leaf link of the
            tree once every subtree below a gripper joint (a moving joint whose
            name contains "gripper", "finger" or "jaw") is left out; when several
            leaves are deepest, none is chosen and the message lists them. Name a
            tip to include a gripper joint.
        task: the manipulation variables. A task with more components than the
            chain has joints is refused. The default is the 6-D pose of the tip,
            or for a chain of fewer than 6 joints its position (3 to 5 joints) or
            its x coordinate (1 or 2 joints).
        collision: read collision geometry into link capsules (meshes are read
            to bound them).

    Raises:
        ModelError: the file does not parse, lacks a required element or
            attribute, a link is unknown, the tip is ambiguous, the chain has a
            mimic, floating or planar joint or is closed, a collision mesh cannot
            be read, or a requested task does not fit the chain. The message
            names the file and the element.
    """
    log = logging.getLogger("yourdfpy")
    level = log.level
    log.setLevel(logging.CRITICAL)  # its own log lines would break one-line messages
    try:
        return _load_urdf(Path(path), base, tip, task, collision)
    finally:
        log.setLevel(level)


def _load_urdf(
    p: Path, base: str | None, tip: str | None, task: Task | str | None, collision: bool
) -> Robot:
    import yourdfpy

    if not p.is_file():
        raise ModelError(f"{p}: no such URDF file")
    try:
        # well-formed XML first: yourdfpy would quietly "recover"
        root = ElementTree.parse(p).getroot()
    except ElementTree.ParseError as exc:
        raise ModelError(f"{p}: does not parse as XML: {exc}") from None
    _check_structure(p, root)
    _check_numbers(p, root)
    limits = _joint_limits(p, root)
    try:
        urdf = yourdfpy.URDF.load(
            str(p), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as exc:  # lxml and yourdfpy raise many kinds
        raise ModelError(f"{p}: does not parse as URDF ({type(exc).__name__}: {exc})") from None
    model = urdf.robot
    links = {lk.name: lk for lk in model.links}
    if not links:
        raise _err(p, "has no links")
    child_of: dict[str, Any] = {}
    for j in model.joints:
        if j.child in child_of:
            raise _err(p, f"link {j.child!r} is the child of two joints: a closed chain")
        if j.parent not in links or j.child not in links:
            raise _err(p, f"joint {j.name!r} names a link that does not exist")
        child_of[j.child] = j
    roots = [n for n in links if n not in child_of]
    if len(roots) != 1:
        raise _err(p, f"expected one root link, found {len(roots)}: {', '.join(roots)}")
    children: dict[str, list[str]] = {n: [] for n in links}
    child_joints: dict[str, list[Any]] = {n: [] for n in links}
    for j in model.joints:
        children[j.parent].append(j.child)
        child_joints[j.parent].append(j)

    def depth(name: str) -> int:
        d = 0
        while name in child_of:
            name = child_of[name].parent
            d += 1
        return d

    base_link = roots[0] if base is None else base
    if base_link not in links:
        raise _err(p, f"base link {base_link!r} does not exist; links: {', '.join(links)}")
    if tip is None:
        # the tree without what hangs below a gripper joint: its leaves are the
        # parents of the gripper joints and the other leaves
        kept = {n: [c for c in children[n] if not (child_of[c].type != "fixed"
                                                   and is_gripper_joint(child_of[c].name))]
                for n in links}  # fmt: skip
        below: set[str] = set()
        stack = [c for n in links for c in children[n] if c not in kept[n]]
        while stack:
            name = stack.pop()
            below.add(name)
            stack.extend(children[name])
        leaves = [n for n in links if not kept[n] and n not in below]
        deepest = max(depth(n) for n in leaves)
        candidates = [n for n in leaves if depth(n) == deepest]
        if len(candidates) > 1:
            raise _err(
                p, f"several deepest leaf links, name one with --tip: {', '.join(candidates)}"
            )
        tip = candidates[0]
    if tip not in links:
        raise _err(p, f"tip link {tip!r} does not exist; links: {', '.join(links)}")
    path_joints = []
    name = tip
    while name != base_link:
        if name not in child_of:
            raise _err(p, f"tip link {tip!r} is not below base link {base_link!r}")
        j = child_of[name]
        path_joints.append(j)
        name = j.parent
    path_joints.reverse()

    joints: list[Joint] = []
    geometry: list[LinkGeometry] = []
    visuals: list[VisualMesh] = []
    pending = np.eye(4)  # fixed transforms since the last moving joint
    frame = -1
    placed: dict[str, tuple[int, np.ndarray]] = {base_link: (frame, pending)}
    if collision:
        for cap in _collision_capsules(p, links[base_link], pending):
            geometry.append(LinkGeometry(base_link, frame, cap))
    visuals += _visual_meshes(p, links[base_link], frame, pending)
    for j in path_joints:
        jtype = j.type
        if j.mimic is not None:
            raise _err(p, f"joint {j.name!r} is a mimic joint; mimic joints are not supported")
        if jtype == "fixed":
            pending = pending @ _origin(j.origin)
        elif jtype in _MOVING:
            lim = limits.get(j.name, {})  # checked: finite, velocity and effort >= 0
            lower, upper = -math.inf, math.inf
            if jtype != "continuous":
                lower, upper = lim.get("lower", -math.inf), lim.get("upper", math.inf)
            vel = lim.get("velocity", 0.0) or math.inf  # 0: not given
            effort = lim.get("effort", 0.0) or math.inf
            axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            try:
                joints.append(Joint(name=j.name, type=_MOVING[jtype],
                                    origin=pending @ _origin(j.origin), axis=axis,
                                    lower=lower, upper=upper, velocity_limit=vel,
                                    effort_limit=effort))  # fmt: skip
            except ModelError as exc:
                raise _err(p, f"joint {j.name!r}: {exc}") from None
            pending = np.eye(4)
            frame += 1
        else:
            raise _err(
                p,
                f"joint {j.name!r} is {jtype}; only revolute, continuous, prismatic and "
                "fixed joints are supported in a serial chain",
            )
        placed[j.child] = (frame, pending)
        if collision:
            for cap in _collision_capsules(p, links[j.child], pending):
                geometry.append(LinkGeometry(j.child, frame, cap))
        visuals += _visual_meshes(p, links[j.child], frame, pending)
    if not joints:
        raise _err(p, f"no moving joint between {base_link!r} and {tip!r}")
    inertia = _lumped_inertia(p, links, child_joints, placed, len(joints))
    n = len(joints)
    if task is None:
        task_obj = Task.parse("pose" if n >= 6 else "position" if n >= 3 else "x")
    else:
        task_obj = Task.parse(task)
        if task_obj.m > n:
            raise _err(
                p,
                f"task {task_obj.name!r} has {task_obj.m} components but the chain "
                f"{base_link} -> {tip} has {n} joint{'s' if n != 1 else ''}; give a task "
                f"of at most {n} components (e.g. {'position' if n >= 3 else 'x'}) or another tip",
            )
    return Robot(
        name=p.stem,
        joints=joints_from_sequence(joints),
        task=task_obj,
        tool=pending,
        source=f"URDF {p} ({base_link} -> {tip})",
        geometry=tuple(geometry),
        visuals=tuple(visuals),
        inertia=inertia,
    )
