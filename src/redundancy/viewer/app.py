"""A viser page for one robot: links, the manipulability ellipsoid, sliders, the self-motion.

The scene shows the robot's link capsules (planar arms in their plane), the
manipulability ellipsoid at the tool point (translational part; a toggle
shows the rotational one for 6-D tasks, another the force ellipsoid, whose
axes are 1/sigma_i along the same directions), a slider per joint, and a
self-motion slider that moves the arm through its null space while the tool
stays where it is, with the live w, the condition number and a plot of w
along the self-motion. A draggable target makes the arm follow with the
gradient-projection law (criterion selectable). Obstacles are coloured by
clearance. :meth:`RobotViewer.replay` plays a saved run.
"""

from __future__ import annotations

import io
import socket
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ..control import (
    GradientProjection,
    JointLimits,
    Manipulability,
    PseudoInverse,
    Reference,
    ReferencePosture,
)
from ..control.projection import null_space_projector
from ..errors import InputError
from ..geometry.clearance import clearances, link_capsules
from ..geometry.shapes import Box, Capsule, Obstacle, Sphere
from ..kinematics import forward_kinematics, jacobian
from ..robot import Robot
from ..simulation.result import Result

__all__ = ["RobotViewer", "free_port"]

CRITERIA = ("manipulability", "reference-posture", "joint-limits")
ELLIPSOID_SCALE = 0.2  # metres drawn per m/s (or rad/s) of the ellipsoid's semi-axes


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _midpoint(verts: list[np.ndarray], cache: dict[tuple[int, int], int], a: int, b: int) -> int:
    key = (min(a, b), max(a, b))
    if key not in cache:
        m = verts[a] + verts[b]
        verts.append(m / np.linalg.norm(m))
        cache[key] = len(verts) - 1
    return cache[key]


def _icosphere() -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere vertices (V, 3) and faces (F, 3) by subdividing an icosahedron twice."""
    t = (1 + 5**0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t),
         (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]  # fmt: skip
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]  # fmt: skip
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(2):
        cache: dict[tuple[int, int], int] = {}
        new = []
        for a, b, c in faces:
            ab, bc, ca = (_midpoint(verts, cache, x, y) for x, y in ((a, b), (b, c), (c, a)))
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(verts), np.array(faces, dtype=np.uint32)


_SPHERE_V, _SPHERE_F = _icosphere()


def _clearance_color(d: float) -> tuple[int, int, int]:
    if d <= 0:
        return (220, 40, 40)
    if d < 0.05:
        return (240, 160, 40)
    return (60, 170, 90)


class RobotViewer:
    """A live viewer; the server runs in background threads until :meth:`close`.

    Attributes:
        q: (n,) the joint values shown [rad or m].
    """

    def __init__(
        self,
        robot: Robot,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        q0: npt.ArrayLike | None = None,
        obstacles: Sequence[Obstacle] = (),
    ) -> None:
        try:
            import viser
        except ImportError:
            raise InputError("the viewer needs viser: pip install 'redundancy[view]'") from None
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise InputError(f"port must be a whole number from 0 to 65535, got {port!r}")
        self.robot = robot
        self.obstacles = tuple(obstacles)
        if q0 is None:
            lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
            hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
            q0 = np.clip(0.5 * (lo + hi) + 0.3, lo, hi)
        self.q = robot.check_q(q0, batch=False).copy()
        self._null_dir: np.ndarray | None = None  # see _slider_direction
        self.host, self.port = host, port
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self._lock = threading.RLock()
        self._updating = False
        self._frame_camera()
        self._visual_handles = self._load_visuals()
        self._build_gui()
        self._draw()

    # -- state ---------------------------------------------------------------
    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    @property
    def tool_position(self) -> np.ndarray:
        return forward_kinematics(self.robot, self.q)[-1, :3, 3].copy()

    def set_q(self, q: npt.ArrayLike) -> None:
        """Show joint values q (updates sliders, scene and readouts)."""
        with self._lock:
            self.q = self.robot.check_q(q, batch=False).copy()
            self._null_dir = None
            self._sync_sliders()
            self._draw()

    # -- GUI -------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        r = self.robot
        self.readout = gui.add_markdown("")
        self.show_rot = gui.add_checkbox("rotational ellipsoid", False, visible=r.m == 6)
        self.show_force = gui.add_checkbox("force ellipsoid", False)
        self.null_slider = gui.add_slider("self-motion", -1.0, 1.0, 0.02, 0.0,
                                          disabled=r.redundancy < 1)  # fmt: skip
        self._null_value = 0.0
        self._w_plot = gui.add_image(
            np.zeros((10, 10, 3), dtype=np.uint8), label="w along the self-motion"
        )
        self.joint_sliders = []
        for i, j in enumerate(r.joints):
            lo = float(j.lower) if np.isfinite(j.lower) else -np.pi
            hi = float(j.upper) if np.isfinite(j.upper) else np.pi
            s = gui.add_slider(j.name, lo, hi, 0.001, float(np.clip(self.q[i], lo, hi)))
            s.on_update(self._joint_callback(i, s))
            self.joint_sliders.append(s)
        self.follow = gui.add_checkbox("follow the target", True)
        self.criterion = gui.add_dropdown("criterion", CRITERIA, initial_value="manipulability")
        self.null_slider.on_update(lambda _e: self._on_null(self.null_slider.value))
        self.show_rot.on_update(self._redraw)
        self.show_force.on_update(self._redraw)
        T = forward_kinematics(r, self.q)[-1]
        self.target = self.server.scene.add_transform_controls("/target", scale=0.15,
                                                               position=T[:3, 3], disable_rotations=True)  # fmt: skip
        self.target.on_update(lambda _e: self._on_target())
        self._plot_self_motion()

    def _joint_callback(self, i: int, slider: Any) -> Any:
        def callback(_event: object) -> None:
            self._on_joint(i, float(slider.value))

        return callback

    def _redraw(self, _event: object) -> None:
        with self._lock:
            self._draw()

    def _sync_sliders(self) -> None:
        self._updating = True
        try:
            for s, v in zip(self.joint_sliders, self.q, strict=True):
                s.value = float(np.clip(v, s.min, s.max))  # type: ignore[misc]
        finally:
            self._updating = False

    def _on_joint(self, i: int, value: float) -> None:
        if self._updating:
            return
        with self._lock:
            self.q[i] = value
            self._null_dir = None
            self._draw()
            self._plot_self_motion()

    def _self_motion_step(
        self, q: np.ndarray, ds: float, hold: Reference, ctrl: PseudoInverse, direction: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Move along the null space by about ds [rad], holding the tool pose."""
        steps = max(1, int(np.ceil(abs(ds) / 0.01)))
        h = ds / steps
        for _ in range(steps):
            N = null_space_projector(self.robot, q)
            v = N @ direction
            nv = np.linalg.norm(v)
            if nv < 1e-9:
                break
            v /= nv
            direction = v
            q = q + h * v
            for _ in range(3):  # pull the tool back onto its pose (feedback 6.4, unit gain)
                q = q + ctrl.velocity(q, hold)
        return q, direction

    def _null_direction(self, q: np.ndarray) -> np.ndarray:
        """The self-motion the slider starts along at q (n,), a unit null-space vector.

        With one redundant degree it is the null space itself. With more, it is
        the direction in which w rises fastest, (I - J+J) dw/dq, so that the slider
        and the plot show how w varies (a fixed null vector could be, say, the
        last wrist joint, along which w does not change at all); at a w peak of
        the self-motion, where that vanishes, a fixed null vector.
        """
        if self.robot.redundancy > 1:
            from ..analysis import manipulability_gradient

            g = null_space_projector(self.robot, q) @ manipulability_gradient(self.robot, q)
            ng = float(np.linalg.norm(g))
            if ng > 1e-9:
                return np.asarray(g / ng)
        return np.asarray(np.linalg.svd(jacobian(self.robot, q))[2][-1])

    def _slider_direction(self) -> np.ndarray:
        """The direction the null-space slider moves along, carried from move to move
        (so that the slider runs one way, whatever sign an SVD picks)."""
        if self._null_dir is None:
            self._null_dir = self._null_direction(self.q)
        return self._null_dir

    def _on_null(self, value: float) -> None:
        if self._updating or self.robot.redundancy < 1:
            return
        with self._lock:
            ds = (value - self._null_value) * np.pi
            self._null_value = value
            hold = Reference.hold(forward_kinematics(self.robot, self.q)[-1].copy())
            ctrl = PseudoInverse(self.robot, feedback=1.0)
            self.q, self._null_dir = self._self_motion_step(
                self.q, ds, hold, ctrl, self._slider_direction()
            )
            self._sync_sliders()
            self._draw()

    def self_motion_curve(
        self, samples: int = 60, span: float = np.pi
    ) -> tuple[np.ndarray, np.ndarray]:
        """(s, w): w along the self-motion through the current posture, s in [-1, 1]."""
        from ..analysis import manipulability

        hold = Reference.hold(forward_kinematics(self.robot, self.q)[-1].copy())
        ctrl = PseudoInverse(self.robot, feedback=1.0)
        s = np.linspace(-1.0, 1.0, samples)
        w = np.full(samples, np.nan)
        mid = samples // 2
        w[mid] = float(manipulability(self.robot, self.q))
        start = self._slider_direction()
        for sign in (1, -1):
            q = self.q.copy()
            d = sign * start
            for k in range(1, mid + 1):
                idx = mid + sign * k
                if not 0 <= idx < samples:
                    break
                q, d = self._self_motion_step(q, span / mid, hold, ctrl, d)
                w[idx] = float(manipulability(self.robot, q))
        return s, w

    def _plot_self_motion(self) -> None:
        if self.robot.redundancy < 1:
            return
        from matplotlib.figure import Figure

        s, w = self.self_motion_curve()
        fig = Figure(figsize=(3.2, 1.8), dpi=90, layout="constrained")
        ax = fig.add_subplot()
        ax.plot(s, w)
        ax.axvline(0.0, color="0.6", lw=0.8)
        ax.set_xlabel("self-motion (slider units)", fontsize=7)
        ax.set_ylabel("w", fontsize=7)
        ax.tick_params(labelsize=6)
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        import matplotlib.image

        img = (matplotlib.image.imread(io.BytesIO(buf.getvalue()))[:, :, :3] * 255).astype(np.uint8)
        self._w_plot.image = img

    def _on_target(self) -> None:
        if not self.follow.value:
            return
        with self._lock:
            goal = np.asarray(self.target.position, dtype=float)
            name = self.criterion.value
            crit = {"manipulability": Manipulability(), "joint-limits": JointLimits(),
                    "reference-posture": ReferencePosture(self.q.copy(), 0.3)}[name]  # fmt: skip
            law = GradientProjection(self.robot, crit, k1=1.0, feedback=5.0)
            T = forward_kinematics(self.robot, self.q)[-1].copy()
            T[:3, 3] = goal
            ref = Reference.hold(T)
            q = self.q.copy()
            for _ in range(60):
                q = q + 0.05 * law.velocity(q, ref)
            self.q = np.clip(q, self.robot.lower, self.robot.upper)
            self._null_dir = None
            self._sync_sliders()
            self._draw()

    # -- scene -----------------------------------------------------------------
    def _frame_camera(self) -> None:
        """Start the camera where the whole reach of the arm is in view."""
        r = self.robot
        reach = float(sum(np.linalg.norm(j.origin[:3, 3]) for j in r.joints)
                      + np.linalg.norm(np.asarray(r.tool)[:3, 3]))  # fmt: skip
        center = forward_kinematics(r, self.q)[:, :3, 3].mean(axis=0)
        cam = self.server.initial_camera
        if r.planar:  # look at the plane from +z
            cam.position = (float(center[0]), float(center[1]), 1.6 * reach)
            cam.up = (0.0, 1.0, 0.0)
        else:
            cam.position = center + reach * np.array([0.75, 0.75, 0.45])
            cam.up = (0.0, 0.0, 1.0)
        cam.look_at = center
        # a floor (or, for a planar arm, its plane) in 10 cm cells, 1 m sections
        size = float(2.0 * max(np.ceil(reach), 1.0))
        self.server.scene.add_grid("/grid", width=size, height=size, plane="xy",
                                   cell_size=0.1, section_size=1.0)  # fmt: skip

    def _load_visuals(self) -> list[tuple[Any, Any]]:
        """Add the URDF's visual meshes once; :meth:`_draw` moves them with their frames."""
        import trimesh

        out = []
        for k, vm in enumerate(self.robot.visuals):
            try:
                mesh = trimesh.load(vm.path, force="mesh")
            except Exception:  # an unreadable visual mesh: the capsules still show the link
                continue
            verts = np.asarray(getattr(mesh, "vertices", ()), dtype=np.float64) * np.asarray(
                vm.scale
            )
            verts = verts @ vm.origin[:3, :3].T + vm.origin[:3, 3]
            handle = self.server.scene.add_mesh_simple(
                f"/visual/{k}_{vm.name}", verts.astype(np.float32),
                np.asarray(getattr(mesh, "faces", ()), dtype=np.uint32), color=(210, 210, 215),
            )  # fmt: skip
            out.append((vm, handle))
        return out

    @staticmethod
    def _wxyz(R: np.ndarray) -> np.ndarray:
        w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
        if w > 1e-6:
            return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                             (R[1, 0] - R[0, 1]) / (4 * w)])  # fmt: skip
        k = int(np.argmax(np.diag(R)))
        i, j = (k + 1) % 3, (k + 2) % 3
        v = np.sqrt(max(0.0, 1.0 + R[k, k] - R[i, i] - R[j, j])) / 2.0
        q = np.zeros(4)
        q[1 + k] = v
        q[0] = (R[j, i] - R[i, j]) / (4 * v)
        q[1 + i] = (R[i, k] + R[k, i]) / (4 * v)
        q[1 + j] = (R[j, k] + R[k, j]) / (4 * v)
        return q

    def _ellipsoid(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        U, S, _ = np.linalg.svd(J, full_matrices=False)
        if self.show_force.value:
            S = np.where(S > 1e-9, 1.0 / np.maximum(S, 1e-9), 0.0)
            S = S / max(S.max(), 1e-9) * 0.3
        axes = np.zeros((3, 3))
        k = min(U.shape[0], 3)
        axes[: U.shape[0], :k] = U[:, :k] * S[:k]
        if U.shape[0] < 3:  # planar: flatten into the plane
            axes[2, 2] = 1e-3
        return axes, S

    def _draw(self) -> None:
        r = self.robot
        frames = forward_kinematics(r, self.q)
        scene = self.server.scene
        for vm, handle in self._visual_handles:
            F = np.asarray(r.base) if vm.frame < 0 else frames[vm.frame]
            handle.position = F[:3, 3]
            handle.wxyz = self._wxyz(F[:3, :3])
        caps = link_capsules(r, frames) if (r.geometry and not self._visual_handles) else []
        for i, cap in enumerate(caps):
            a, b = np.asarray(cap.a), np.asarray(cap.b)
            scene.add_line_segments(f"/robot/link{i}", np.stack([a, b])[None], (90, 140, 220),
                                    thickness=2 * cap.radius)  # fmt: skip
            scene.add_icosphere(f"/robot/joint{i}", radius=cap.radius, color=(70, 110, 190),
                                position=a)  # fmt: skip
        pts = np.vstack([frames[:, :3, 3]])
        scene.add_line_segments("/robot/skeleton", np.stack([pts[:-1], pts[1:]], axis=1),
                                (30, 30, 30), thickness=0.008)  # fmt: skip
        J = jacobian(r, self.q, full=True)
        rows = [k for k in r.task.rows if k < 3] or [0, 1, 2]
        Jsel = J[3:] if (self.show_rot.value and r.m == 6) else J[rows]
        axes, _ = self._ellipsoid(Jsel)
        verts = ELLIPSOID_SCALE * (_SPHERE_V @ axes.T) + frames[-1, :3, 3]
        scene.add_mesh_simple("/ellipsoid", verts, _SPHERE_F, color=(240, 150, 40), opacity=0.55)
        for k, ob in enumerate(self.obstacles):
            d = min((c.distance for c in clearances(r, frames, [ob])), default=np.inf)
            col = _clearance_color(float(d))
            sh = ob.shape
            if isinstance(sh, Sphere):
                scene.add_icosphere(f"/obstacles/{k}", radius=sh.radius, color=col,
                                    position=np.asarray(sh.center))  # fmt: skip
            elif isinstance(sh, Capsule):
                scene.add_line_segments(f"/obstacles/{k}", np.stack([sh.a, sh.b])[None], col,
                                        thickness=2 * sh.radius)  # fmt: skip
            elif isinstance(sh, Box):
                scene.add_box(f"/obstacles/{k}", color=col, dimensions=2 * np.asarray(sh.half_extents),
                              position=np.asarray(sh.center))  # fmt: skip
        from ..analysis import analyze

        an = analyze(r, self.q)
        cond = "inf" if not np.isfinite(an.condition_number) else f"{an.condition_number:.3g}"
        self.readout.content = (f"**{r.name}** (n = {r.n}, task {r.task.name})  \n"
                                f"w = {an.w:.4g}, condition number {cond}  \n"
                                f"ellipsoid drawn at {ELLIPSOID_SCALE:g} m per unit of velocity")  # fmt: skip

    # -- replay ----------------------------------------------------------------
    def replay(self, result: Result) -> None:
        """Add play, pause and a time slider that show a saved run, w following the time."""
        gui = self.server.gui
        T = result.t
        slider = gui.add_slider("time [s]", float(T[0]), float(T[-1]), float(max(T[1] - T[0], 1e-3))
                                if len(T) > 1 else 0.01, float(T[0]))  # fmt: skip
        play = gui.add_button("play")
        pause = gui.add_button("pause")
        info = gui.add_markdown("")
        curve = gui.add_image(self._curve_image(T, result.w, float(T[0])), label="w against time")
        state: dict[str, Any] = {"playing": False, "drawn": 0.0}

        def show(t: float) -> None:
            k = int(np.clip(np.searchsorted(T, t), 0, len(T) - 1))
            self.set_q(result.q[k])
            info.content = f"t = {T[k]:.2f} s, w = {result.w[k]:.4g}"
            now = time.monotonic()
            if now - state["drawn"] > 0.25 or not state["playing"]:  # the curve at about 4 Hz
                curve.image = self._curve_image(T, result.w, float(T[k]))
                state["drawn"] = now

        slider.on_update(lambda _e: show(slider.value))
        play.on_click(lambda _e: state.update(playing=True))
        pause.on_click(lambda _e: state.update(playing=False))

        def loop() -> None:
            while not state.get("closed"):
                if state["playing"]:
                    nxt = slider.value + 0.05
                    slider.value = float(T[0]) if nxt > T[-1] else nxt  # type: ignore[misc]
                    show(slider.value)
                time.sleep(0.05)

        threading.Thread(target=loop, daemon=True).start()
        self._replay_state = state
        self.replay_slider = slider
        self.show_time = show
        show(float(T[0]))

    @staticmethod
    def _curve_image(t: np.ndarray, w: np.ndarray, now: float) -> np.ndarray:
        """A small PNG-like RGB image of w against t with a cursor at ``now``."""
        import matplotlib.image
        from matplotlib.figure import Figure

        fig = Figure(figsize=(3.2, 1.8), dpi=90, layout="constrained")
        ax = fig.add_subplot()
        ax.plot(t, w)
        ax.axvline(now, color="tab:red", lw=1)
        ax.set_xlabel("t [s]", fontsize=7)
        ax.set_ylabel("w", fontsize=7)
        ax.tick_params(labelsize=6)
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        return (matplotlib.image.imread(io.BytesIO(buf.getvalue()))[:, :, :3] * 255).astype(
            np.uint8
        )

    def close(self) -> None:
        if hasattr(self, "_replay_state"):
            self._replay_state["closed"] = True
        self.server.stop()
