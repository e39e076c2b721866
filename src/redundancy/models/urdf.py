"""Robots (kinematic trees, serial chains among them) from URDF files (parsed by yourdfpy).

The robot is the tree below a base link (default: the root) that moves its tips: every
moving joint below the base but those below a gripper joint, or with ``tips=`` (or one
``tip=``) the joints on the paths to those links. Fixed joints are folded into the next
joint's origin (or the frames); revolute, continuous and prismatic joints become the
robot's joints with the file's limits, in depth-first order. Every link below the base
is a named frame. Every placed link's collision geometry (boxes, cylinders, spheres;
meshes as their convex hull), those past the tips at their locked position included,
becomes the link geometry: the exact shape, and an enclosing capsule for the fast path.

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
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np

from ..errors import InputError, ModelError
from ..geometry.links import ExactShape, LinkGeometry, VisualMesh, enclosing_capsule
from ..geometry.shapes import Capsule
from ..inertia import Inertia, RigidBody
from ..parsing import parse_number, parse_numbers
from ..robot import Frame, Joint, JointType, Robot, joints_from_sequence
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


def _collision_capsules(
    path: Path, link: Any, frame_T: np.ndarray
) -> list[tuple[Capsule, ExactShape]]:
    """One link's collision elements in the moving frame: each as its exact shape (a
    primitive, or a mesh's convex hull) and a capsule that encloses it (the fast path)."""
    import trimesh
    import yourdfpy

    out: list[tuple[Capsule, ExactShape]] = []
    for col in getattr(link, "collisions", []) or []:
        T = frame_T @ _origin(col.origin)
        g = col.geometry
        if g.sphere is not None:
            r = float(g.sphere.radius)
            cap = Capsule((0, 0, 0), (0, 0, 0), r)
            exact = ExactShape("sphere", T, (r,))
        elif g.cylinder is not None:
            half = 0.5 * float(g.cylinder.length)
            r = float(g.cylinder.radius)
            cap = Capsule((0, 0, -half), (0, 0, half), r)
            exact = ExactShape("cylinder", T, (r, 2 * half))
        elif g.box is not None:
            size = np.asarray(g.box.size, dtype=float)
            cap = enclosing_capsule(_box_corners(size))
            exact = ExactShape("box", T, tuple(float(x) for x in 0.5 * size))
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
            hull = _hull_vertices(verts.reshape(-1, 3) * scale)
            world = hull @ T[:3, :3].T + T[:3, 3]
            exact = ExactShape("convex", np.eye(4), (), world)
            # the capsule is fitted in the frame, so that it encloses the hull exactly
            out.append((enclosing_capsule(world), exact))
            continue
        else:
            continue
        out.append((cap.transformed(T), exact))
    return out


def _hull_vertices(points: np.ndarray) -> np.ndarray:
    """The vertices (K, 3) of the convex hull of points (all of them when they are
    degenerate, flat or fewer than four)."""
    import trimesh

    try:
        hull = trimesh.convex.convex_hull(points)
        v = np.asarray(hull.vertices, dtype=np.float64)
    except Exception:  # qhull refuses flat or tiny sets
        return points
    return v if v.shape[0] >= 4 else points


@dataclass(frozen=True, eq=False)
class URDFVisualMesh(VisualMesh):
    """A :class:`~redundancy.geometry.links.VisualMesh` with the colour its URDF gives it.

    Attributes:
        rgba: the ``<material>`` colour of the visual (red, green, blue, alpha in [0, 1]),
            its own or the robot's material of that name; None where it has none (a
            viewer then uses the mesh file's own materials, else a grey).
    """

    rgba: tuple[float, float, float, float] | None = None


def _rgba(vis: Any, materials: dict[str, Any]) -> tuple[float, float, float, float] | None:
    """A visual's ``<material>`` colour: its own, else the robot's material of its name."""
    mat = getattr(vis, "material", None)
    if mat is None:
        return None
    color = getattr(mat, "color", None)
    if color is None and getattr(mat, "name", None) in materials:
        color = getattr(materials[mat.name], "color", None)
    rgba = getattr(color, "rgba", None)
    if rgba is None:
        return None
    v = np.asarray(rgba, dtype=float).ravel()
    if v.shape != (4,) or not np.all(np.isfinite(v)):
        return None
    v = np.clip(v, 0.0, 1.0)
    return (float(v[0]), float(v[1]), float(v[2]), float(v[3]))


def _visual_meshes(
    path: Path, link: Any, frame: int, frame_T: np.ndarray, materials: dict[str, Any]
) -> list[VisualMesh]:
    """The link's visual mesh files that exist (others are left to the capsules), each
    with its ``<material>`` colour (:class:`URDFVisualMesh`)."""
    import yourdfpy

    out: list[VisualMesh] = []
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
        out.append(URDFVisualMesh(link.name, frame, str(fname), frame_T @ _origin(vis.origin),
                                  (float(scale[0]), float(scale[1]), float(scale[2])),
                                  _rgba(vis, materials)))  # fmt: skip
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
        raise _err(
            path,
            f"link {link.name!r} inertial: {exc}; fix the file, or load it without "
            "dynamics (--no-inertia, load_urdf(..., inertia=False))",
        ) from None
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
        if frame < 0:  # fixed to the base: it does not move, so its numbers are not read
            found = found or getattr(links[name], "inertial", None) is not None
        else:
            body = _link_body(path, links[name])
            if body is not None:
                found = True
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
    tips: Sequence[str] | None = None,
    task: Task | str | None = None,
    collision: bool = True,
    inertia: bool = True,
) -> Robot:
    """Load a robot from a URDF file: the tree below ``base`` that moves the ``tips``.

    Args:
        path: the URDF file.
        base: the robot's base link (its frame is the world's); default the root link.
        tip: one tool frame (a link): the chain from ``base`` to it, as ``tips=[tip]``.
        tips: the tool frames (links): the robot is every moving joint on the paths
            from ``base`` to them (a serial chain for one tip). With neither ``tip`` nor
            ``tips``, every moving joint below ``base`` except those below a gripper
            joint (a moving joint whose name contains "gripper", "finger" or "jaw"); the
            tool frames are then the deepest link below each last moving joint of the
            tree (for a serial arm, the deepest leaf, as before). Name a tip to include
            a gripper joint.
        task: the manipulation variables. A task with more components than the
            robot has joints is refused. The default is the 6-D pose, or for fewer than
            6 joints the position (3 to 5 joints) or the x coordinate (1 or 2 joints).
        collision: read collision geometry into link capsules (meshes are read
            to bound them).
        inertia: read the inertial elements of the moving links into the robot's
            bodies (False: ``inertia`` is None, for kinematics of a file whose
            inertial data are broken).

    q is in the order of a depth-first walk of the tree from ``base`` (the file's
    order of joints among siblings); ``robot.joint_names`` lists it. Every link below
    ``base`` is a named frame (``robot.frames``); joints left out (gripper joints,
    joints off the tips' paths) are locked at zero. A mimic joint is locked at its
    value for a master at zero (its offset), with a warning that names it: coupled
    mimic joints are not followed. Fixed joints are folded into the frames.

    Raises:
        ModelError: the file does not parse, lacks a required element or
            attribute, a link is unknown, a tip is not below the base or leaves no
            moving joint, a floating or planar joint would have to move, a link has two
            parents (a closed chain), a collision mesh cannot be read, a requested
            task does not fit, or (with ``inertia``) a moving link's mass or inertia
            tensor is not that of a body (negative, huge, not positive semi-definite, or
            breaking the triangle inequality). The message names the file and the element.
    """
    if tip is not None and tips is not None:
        raise ModelError("give tip= or tips=, not both")
    tip_list = [tip] if tip is not None else (None if tips is None else list(tips))
    if tip_list is not None and not tip_list:
        raise ModelError(f"{path}: tips is empty; name at least one link, or give none")
    log = logging.getLogger("yourdfpy")
    level = log.level
    log.setLevel(logging.CRITICAL)  # its own log lines would break one-line messages
    try:
        return _load_urdf(Path(path), base, tip_list, task, collision, inertia)
    finally:
        log.setLevel(level)


def _load_urdf(
    p: Path,
    base: str | None,
    tips: list[str] | None,
    task: Task | str | None,
    collision: bool,
    inertia: bool = True,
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
    materials = {mt.name: mt for mt in (getattr(model, "materials", None) or []) if mt.name}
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

    base_link = roots[0] if base is None else base
    if base_link not in links:
        raise _err(p, f"base link {base_link!r} does not exist; links: {', '.join(links)}")
    return _walk_tree(
        p,
        links,
        child_of,
        child_joints,
        base_link,
        tips,
        task,
        collision,
        inertia,
        limits,
        materials,
    )


def _motion(j: Any, value: float) -> np.ndarray:
    """The transform of a revolute or prismatic joint ``j`` at ``value`` (about its axis)."""
    axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
    axis = axis / np.linalg.norm(axis)
    T = np.eye(4)
    if _MOVING[j.type] is JointType.PRISMATIC:
        T[:3, 3] = value * axis
        return T
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    T[:3, :3] = np.eye(3) + math.sin(value) * K + (1.0 - math.cos(value)) * (K @ K)
    return T


def _walk_tree(
    p: Path,
    links: dict[str, Any],
    child_of: dict[str, Any],
    child_joints: dict[str, list[Any]],
    base_link: str,
    tips: list[str] | None,
    task: Task | str | None,
    collision: bool,
    inertia: bool,
    limits: dict[str, dict[str, float]],
    materials: dict[str, Any] | None = None,
) -> Robot:
    """The robot below ``base_link``: its moving joints (parents before children), every
    link as a frame, the tips as tool frames. ``limits``: the joints' checked
    ``<limit>`` attributes by joint name (:func:`_joint_limits`)."""
    # the subtree, depth first in the file's order of joints
    order: list[str] = []
    stack = [base_link]
    while stack:
        name = stack.pop()
        order.append(name)
        stack.extend(j.child for j in reversed(child_joints[name]))
    in_sub = set(order)

    def path_joints(link: str) -> list[Any]:
        out = []
        while link != base_link:
            j = child_of[link]
            out.append(j)
            link = j.parent
        return out[::-1]

    gripper_cut: set[str] = set()  # links below a gripper joint
    if tips is None:
        for name in order:
            j = child_of.get(name)
            if (
                name != base_link
                and j is not None
                and (j.parent in gripper_cut or (j.type != "fixed" and is_gripper_joint(j.name)))
            ):
                gripper_cut.add(name)
        moving = [child_of[nm] for nm in order
                  if nm != base_link and nm not in gripper_cut and child_of[nm].type != "fixed"]  # fmt: skip
        if not moving:
            raise _err(p, f"no moving joint below base link {base_link!r}")
        needed = {jj.child for j in moving for jj in path_joints(j.child)}
    else:
        for t in tips:
            if t not in links:
                raise _err(p, f"tip link {t!r} does not exist; links: {', '.join(links)}")
            if t not in in_sub:
                raise _err(p, f"tip link {t!r} is not below base link {base_link!r}")
        dupes = sorted({t for t in tips if tips.count(t) > 1})
        if dupes:
            raise _err(p, f"tips repeat: {', '.join(dupes)}")
        needed = {j.child for t in tips for j in path_joints(t)}
        for t in tips:
            if not any(j.type != "fixed" for j in path_joints(t)):
                raise _err(p, f"no moving joint between {base_link!r} and {t!r}")
    # a floating or planar joint that the robot would have to move is refused
    for name in order:
        j = child_of.get(name) if name != base_link else None
        if j is not None and name in needed and j.type not in _MOVING and j.type != "fixed":
            raise _err(
                p,
                f"joint {j.name!r} is {j.type}; only revolute, continuous, prismatic and "
                "fixed joints are supported (a mobile base: Robot.with_mobile_base)",
            )

    joints: list[Joint] = []
    parents: list[int] = []
    frames: list[Frame] = []
    geometry: list[LinkGeometry] = []
    visuals: list[VisualMesh] = []
    # link -> (joint index carrying it, its pose in that joint's frame)
    placed: dict[str, tuple[int, np.ndarray]] = {base_link: (-1, np.eye(4))}
    locked_mimic: list[str] = []
    for name in order:
        if name != base_link:
            j = child_of[name]
            if j.parent not in placed:
                continue  # below a floating or planar joint that is left out
            frame, T = placed[j.parent]
            moves = name in needed if tips is not None else name not in gripper_cut
            if j.type == "fixed":
                placed[name] = (frame, T @ _origin(j.origin))
            elif j.type not in _MOVING:
                continue  # a floating or planar joint off the robot: what hangs below is out
            elif not moves:
                placed[name] = (frame, T @ _origin(j.origin))  # locked at zero
            elif j.mimic is not None:
                value = float(j.mimic.offset or 0.0)
                unit = "rad" if _MOVING[j.type] is JointType.REVOLUTE else "m"
                locked_mimic.append(f"{j.name!r} (of {j.mimic.joint!r}) at {value:g} {unit}")
                placed[name] = (frame, T @ _origin(j.origin) @ _motion(j, value))
            else:
                joints.append(_joint(p, j, T @ _origin(j.origin), limits.get(j.name, {})))
                parents.append(frame)
                placed[name] = (len(joints) - 1, np.eye(4))
        frames.append(Frame(name, *placed[name]))
    if locked_mimic:
        warnings.warn(
            f"{p}: mimic joint{'s' if len(locked_mimic) > 1 else ''} "
            f"{', '.join(locked_mimic)} locked, not coupled to their masters (coupled mimic "
            "joints are not followed)",
            stacklevel=4,
        )
    n = len(joints)
    if tips is None:
        tips = _default_tips(placed, order, child_of, gripper_cut, parents, n)
    # the links on the paths to the tips and to the joints carry geometry and are the
    # bodies' seeds (what hangs off them is lumped with its joints locked)
    on_path = needed | {j.child for t in tips for j in path_joints(t)}
    core = {nm: placed[nm] for nm in order if nm == base_link or nm in on_path}
    for name, (frame, T) in core.items():
        visuals += _visual_meshes(p, links[name], frame, T, materials or {})
    if collision:
        # every link placed on the robot carries its geometry: those past the tip or off
        # the chain (a hand, fingers) at their locked position
        for name in order:
            if name in placed:
                frame, T = placed[name]
                for cap, exact in _collision_capsules(p, links[name], T):
                    geometry.append(LinkGeometry(name, frame, cap, exact))
    bodies = _lumped_inertia(p, links, child_joints, core, n) if inertia else None
    if task is None:
        task_obj = Task.parse("pose" if n >= 6 else "position" if n >= 3 else "x")
    else:
        task_obj = Task.parse(task)
        if task_obj.m > n:
            raise _err(
                p,
                f"task {task_obj.name!r} has {task_obj.m} components but the robot "
                f"{base_link} -> {', '.join(tips)} has {n} joint{'s' if n != 1 else ''}; give "
                f"a task of at most {n} components (e.g. {'position' if n >= 3 else 'x'}) or "
                "other tips",
            )
    serial = parents == list(range(-1, n - 1))
    tool = np.eye(4)
    if serial:
        # the tool frame (the first tip) is the tip on the last joint
        first = next(t for t in tips if placed[t][0] == n - 1)
        tips = [first] + [t for t in tips if t != first]
        tool = placed[first][1]
    try:
        return Robot(
            name=p.stem,
            joints=joints_from_sequence(joints),
            task=task_obj,
            tool=tool,
            source=f"URDF {p} ({base_link} -> {', '.join(tips)})",
            geometry=tuple(geometry),
            visuals=tuple(visuals),
            inertia=bodies,
            parents=tuple(parents),
            links=tuple(frames),
            tips=tuple(tips),
        )
    except ModelError as exc:
        raise _err(p, str(exc)) from None


def _default_tips(
    placed: dict[str, tuple[int, np.ndarray]],
    order: list[str],
    child_of: dict[str, Any],
    exclude: set[str],
    parents: list[int],
    n: int,
) -> list[str]:
    """The tool frames of a whole tree: for each joint that no other joint follows, the
    deepest link it carries, not counting what hangs below a gripper joint (the first in
    the walk when several are as deep)."""
    has_child = [False] * n
    for par in parents:
        if par >= 0:
            has_child[par] = True
    depth: dict[str, int] = {}
    best: dict[int, str] = {}
    for name in order:
        if name not in placed or name in exclude:
            continue
        frame = placed[name][0]
        j = child_of.get(name)
        depth[name] = depth.get(j.parent, -1) + 1 if j is not None else 0
        if (
            frame >= 0
            and not has_child[frame]
            and (frame not in best or depth[name] > depth[best[frame]])
        ):
            best[frame] = name
    return [best[i] for i in range(n) if not has_child[i]]


def _joint(p: Path, j: Any, origin: np.ndarray, lim: dict[str, float]) -> Joint:
    """A moving URDF joint as a :class:`Joint` with the file's limits (``lim``: checked
    finite, velocity and effort >= 0; see :func:`_joint_limits`)."""
    lower, upper = -math.inf, math.inf
    if j.type != "continuous":
        lower, upper = lim.get("lower", -math.inf), lim.get("upper", math.inf)
    vel = lim.get("velocity", 0.0) or math.inf  # 0: not given
    effort = lim.get("effort", 0.0) or math.inf
    axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
    try:
        return Joint(name=j.name, type=_MOVING[j.type], origin=origin, axis=axis,
                     lower=lower, upper=upper, velocity_limit=vel,
                     effort_limit=effort)  # fmt: skip
    except ModelError as exc:
        raise _err(p, f"joint {j.name!r}: {exc}") from None
