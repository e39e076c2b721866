"""A viser page for one robot: links, the manipulability ellipsoid, sliders, the self-motion.

The scene shows the robot (link capsules or a URDF's meshes, the fixed base
as a grey pedestal), and at the tool an ellipsoid of the kind chosen in the
panel (velocity, force, rotational for 6-D tasks; see :mod:`.ellipsoids`),
each in its own colour with a legend and a scale line. The panel has a slider
per joint, a self-motion slider that moves the arm through its null space
while the tool stays where it is, with w along that motion plotted and a
marker at the slider, and a draggable target the arm follows with the
constrained QP law or another law chosen in the panel (:mod:`.follow`).
:meth:`RobotViewer.replay` plays a saved run with its w against time.

Every change of posture (joint slider, self-motion, drag, replay frame) goes
through one method, :meth:`RobotViewer.show`, that redraws the scene, the
read-outs, the self-motion plot and its marker, and moves the target gizmo
to the tool (except while the arm follows the gizmo).

Start-up is ordered for the first browser: the server starts and the
address is reported first; the panel (read-outs, sliders, the target gizmo)
is queued next, so that a browser connecting now receives it in its first
message; the robot's scene nodes (links, ellipsoid, obstacles, a URDF's
meshes) are added once that browser reports that it has painted the panel
(see :mod:`.page`), because viser's client builds the 3-D scene in one long
task that would otherwise hold back the panel's first paint. Only when the
page reports that it has built the scene too does the background thread start
the CPU-heavy parts the page can do without at first: the self-motion curve
(matplotlib), the list of usable laws and the follow law's kernels (compiled
on a cold numba cache), which would otherwise slow the browser down. Without a
browser, all of this starts after :data:`SCENE_WAIT`; without the page's
reports, :data:`DRAWN_WAIT` after the connection and :data:`SCENE_DRAWN_WAIT`
after the scene was sent.
``redundancy --debug view`` logs each stage's time.
"""

from __future__ import annotations

import logging
import math
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ..control import PseudoInverse, Reference
from ..control.projection import null_space_projector
from ..errors import InputError
from ..geometry.shapes import Obstacle
from ..kinematics import (
    forward_kinematics,
    frame_jacobian,
    frame_jacobians,
    frame_pose,
    frame_poses,
    jacobian,
)
from ..kinematics.tree import joint_poses
from ..robot import Robot
from ..simulation.result import Result
from .address import check_listen_host, listen_host, url_host
from .ellipsoids import KINDS, ellipsoid_shape, nice_scale, scale_line
from .follow import DEFAULT_LAW, Follower, FollowStatus, FramesFollower, follow_laws
from .page import DRAWN_LABEL, PAGE_HTML
from .plots import CurvePlot, curve_plot
from .postures import default_posture
from .scene import NEAR_LIMIT, RobotScene

__all__ = ["RobotViewer", "free_port"]

ELLIPSOID_SIZE = 0.12  # the largest semi-axis at the start posture, as a fraction of the reach
#: seconds the scene waits for a first browser before it is added anyway [s]
SCENE_WAIT = 5.0
#: seconds the scene waits after the first connection for the page's "panel drawn" [s]
DRAWN_WAIT = 5.0
#: seconds the heavy background work waits after the scene was sent for the page's
#: "scene drawn" (viser's client builds the scene in 1-7 s here, software WebGL) [s]
SCENE_DRAWN_WAIT = 12.0
#: the follow panel's line until the follow law is ready
PREPARING = ("preparing drag-follow… (loading the follow law; a drag made now is applied "
             "once it is ready)")  # fmt: skip
#: the follow panel's line once it is
READY = "drag the gizmo at the tool"
#: the follow panel's line on a tree once the frame tasks are ready
READY_FRAMES = "drag a frame's gizmo: that frame follows it, the others hold their poses"
#: what the self-motion slot says until its first plot
COMPUTING_CURVE = ("computing w along the self-motion (the tool held, the arm moved through "
                   "its null space)…")  # fmt: skip

#: one-line hints under the read-outs
HINTS = ('<div style="font-size:0.75em;opacity:0.75;padding:0 0.75em">'
         "w = √det(J Jᵀ), Yoshikawa's manipulability: 0 at a singularity, larger is "
         "farther from one · condition number σmax/σmin: 1 is isotropic, ∞ singular</div>")  # fmt: skip
SELF_MOTION_HINT = ("moves the arm through its null space, the tool held; one unit is "
                    "π rad along the self-motion")  # fmt: skip

log = logging.getLogger(__name__)


def _law_hint(name: str) -> str:
    """The registry's one-line description of the law ``name`` (the menu's hint)."""
    from ..control.registry import CONTROLLERS

    try:
        return f"{name}: {CONTROLLERS[name]}"
    except KeyError:
        return "the control law the arm follows with"


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` (an IPv4 or IPv6 address or a name) now."""
    family, kind, proto, _, address = socket.getaddrinfo(
        listen_host(host), 0, socket.AF_UNSPEC, socket.SOCK_STREAM, 0, socket.AI_PASSIVE
    )[0]
    with socket.socket(family, kind, proto) as s:
        s.bind(address)
        return int(s.getsockname()[1])


class _Latest:
    """One worker thread that runs the most recently submitted job (older ones are dropped)."""

    def __init__(self, name: str) -> None:
        self._job: Callable[[], None] | None = None
        self._cv = threading.Condition()
        self._busy = False
        self._closed = False
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.thread.start()

    def submit(self, job: Callable[[], None]) -> None:
        with self._cv:
            self._job = job
            self._cv.notify()

    def idle(self) -> bool:
        with self._cv:
            return self._job is None and not self._busy

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while self._job is None and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                job, self._job = self._job, None
                self._busy = True
            try:
                if job is not None:
                    job()
            except Exception as exc:  # the worker serves the next job
                log.warning("%s failed: %s: %s", self.thread.name, type(exc).__name__, exc)
            finally:
                with self._cv:
                    self._busy = False


def _finite_in(value: object, lo: float, hi: float) -> float | None:
    """``value`` as a float when it is a real number in [lo, hi] (a hair beyond, from a
    slider's rounding, is clipped in); None for anything else (NaN, inf, text, bool)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        return None
    try:
        x = float(value)
    except OverflowError:  # an int beyond the floats
        return None
    slack = 1e-9 * max(1.0, hi - lo)
    if not (math.isfinite(x) and lo - slack <= x <= hi + slack):
        return None
    return min(max(x, lo), hi)


def _finite_clamped(value: object, lo: float, hi: float) -> float | None:
    """``value`` as a float clamped to [lo, hi] when it is a finite real number (a value
    typed beyond a joint's limit is applied at the limit); None for anything else (NaN,
    inf, text, bool)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        return None
    try:
        x = float(value)
    except OverflowError:  # an int beyond the floats: clamped by its sign
        return hi if value > 0 else lo
    if not math.isfinite(x):
        return None
    return min(max(x, lo), hi)


def _checked_position(
    raw: object, centre: np.ndarray, bound: float
) -> tuple[np.ndarray, str | None]:
    """``raw`` as a position (3,) [m] and None, when it is 3 finite numbers within ``bound``
    [m] of ``centre`` (3,); else what is wrong with it."""
    try:
        p = np.array(raw, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return np.full(3, np.nan), "valid: 3 numbers"
    if p.shape != (3,):
        return p, f"valid: 3 numbers, got shape {p.shape}"
    if not np.all(np.isfinite(p)):
        return p, "valid: finite numbers"
    d = p - centre
    if not (np.max(np.abs(d)) <= bound and np.linalg.norm(d) <= bound):  # max first: no overflow
        return p, f"the target must be within {bound:.3g} m of the base"
    return p, None


def _shown(value: object) -> str:
    """A message's value for a log line (cut short)."""
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= 80 else text[:77] + "..."


#: seconds without a change to a control before every tab is sent its value [s]
SETTLE = 0.25
#: a tab's change that reaches the server this long [s] after the server sent that control's
#: value to the tab (another tab's change, or an earlier settle) may have crossed it on the
#: way, and the tab may now show the value it was sent, not the one it changed it to
CONFLICT = 10.0


def _send_value(handle: Any) -> None:
    """Send a control's value as the server holds it to every tab, the one that changed it
    too."""
    from viser._messages import GuiUpdateMessage

    impl = getattr(handle, "_impl", None)
    if impl is None or getattr(impl, "removed", False):
        return
    impl.gui_api._websock_interface.queue_message(
        GuiUpdateMessage(impl.uuid, {"value": impl.value})
    )


class _Settle:
    """Tabs stay in agreement: the server's state wins and every tab shows it.

    viser sends a value a tab changed to the other tabs only, and skips a value set again
    unchanged; so two tabs moving one slider at once each kept the value they sent last
    (0.304 against 0.302) while the server held one of them (issue 25). A tab's change can
    cross, on the way, a value the server sent that tab (another tab's change, or a settle):
    the tab then shows what it was sent while the server holds what the tab changed it to.
    On a slow machine the two can be seconds apart (2.4 s was seen, with two tabs
    rendering on 2 busy cores). So a control that a tab changes within :data:`CONFLICT` s
    of the server having sent it to that tab is sent, as the server holds it, to every tab
    once the controls have been quiet for :data:`SETTLE` s; a tab's change that crosses
    that settle in turn is settled again, until the controls are quiet. (At once, or after
    every change from one tab alone, it would overwrite the keys that tab is still
    pressing, or a number half typed, with a stale echo; a value the server changes
    itself, viser sends to every tab.)
    """

    def __init__(self, delay: float = SETTLE, window: float = CONFLICT) -> None:
        self._delay = delay
        self._window = window
        self._pending: dict[int, Any] = {}
        self._last: dict[int, tuple[object, float]] = {}  # the last tab to change each
        self._settled: dict[int, float] = {}  # when each was last sent to every tab
        self._due = 0.0
        self._cv = threading.Condition()
        self._closed = False
        self.thread = threading.Thread(target=self._run, name="viewer tabs", daemon=True)
        self.thread.start()

    def touch(self, handle: Any, client: object) -> None:
        """The tab ``client`` changed the control ``handle``."""
        impl = getattr(handle, "_impl", None)
        if getattr(impl, "gui_api", None) is None or getattr(impl, "is_button", True):
            return  # a button, or a scene node (a gizmo): nothing to agree on
        now = time.monotonic()
        key = id(handle)
        with self._cv:
            last, when = self._last.get(key, (client, -math.inf))
            self._last[key] = (client, now)
            # the server sent this control to this tab a moment ago (viser, on another
            # tab's change; or a settle): the two may have crossed, so every tab is sent
            # the server's value once the controls are quiet
            other = last != client and now - when < self._window
            if other or now - self._settled.get(key, -math.inf) < self._window:
                self._pending[key] = handle
            if self._pending:
                self._due = now + self._delay
                self._cv.notify()

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._closed and (not self._pending or time.monotonic() < self._due):
                    wait = None if not self._pending else max(self._due - time.monotonic(), 0.0)
                    self._cv.wait(wait)
                if self._closed:
                    return
                pending, self._pending = list(self._pending.values()), {}
                now = time.monotonic()
                for h in pending:
                    self._settled[id(h)] = now
            for h in pending:
                try:
                    _send_value(h)
                except Exception as exc:  # a control removed meanwhile: the next one
                    log.debug("a control's value was not sent: %s: %s", type(exc).__name__, exc)


def _swatch(color: tuple[int, int, int]) -> str:
    r, g, b = color
    return (f'<span style="display:inline-block;width:0.9em;height:0.9em;border-radius:50%;'
            f'vertical-align:-0.1em;background:rgb({r},{g},{b});'
            f'border:1.5px solid rgb({int(r * .6)},{int(g * .6)},{int(b * .6)})"></span>')  # fmt: skip


class RobotViewer:
    """A live viewer; the server runs in background threads until :meth:`close`.

    Attributes:
        q: (n,) the joint values shown [rad or m].
        robot: the robot shown.
        started: seconds from the constructor's start to the panel queued for the
            browser (the scene is sent once a browser has drawn the panel).
        follow_trace: every posture the drag-follow stepped through (for checks).
        targets: on a tree, each named frame's gizmo by frame name (empty on a chain,
            whose one gizmo is ``target``).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        q0: npt.ArrayLike | None = None,
        obstacles: Sequence[Obstacle] = (),
        law: str = DEFAULT_LAW,
        on_listening: Callable[[str], None] | None = None,
        frames: Sequence[str] = (),
    ) -> None:
        """Start the server and queue the panel.

        ``on_listening(url)`` is called as soon as the server accepts
        connections, before the first compiled kernel runs (numba's start-up and
        cache load take about 0.3 s) and before the panel is built: the command
        line prints the address there, so that the browser loads viser's page
        while the rest is prepared.

        ``frames`` names frames that get a velocity ellipsoid of their own (position rows of
        their Jacobian). A tree is shown with its joint sliders, links and these ellipsoids
        (default: its tips), the main ellipsoid at the first of them, and a gizmo per frame
        (:attr:`targets`): dragging one moves that frame while the others hold their poses
        (:class:`~redundancy.viewer.follow.FramesFollower`); the self-motion, which needs a
        serial chain, is off there.
        """
        t0 = time.perf_counter()
        try:
            import viser
        except ImportError:
            raise InputError("the viewer needs viser: pip install 'redundancy[view]'") from None
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise InputError(f"port must be a whole number from 0 to 65535, got {port!r}")
        self.robot = robot
        self.obstacles = tuple(obstacles)
        self._tree = not robot.is_serial
        if self._tree and self.obstacles:
            raise InputError("the viewer shows obstacles with a serial chain; this robot is a tree")
        names = tuple(frames) or (robot.tips if self._tree else ())
        for name in names:
            robot.frame(name)  # an unknown frame is refused with the list of frames
        self.frames = names
        self._tool_frame = names[0] if self._tree else robot.tips[0]
        self._reach_m: float | None = None
        if q0 is None:  # a known model's ready posture, else the middle of the ranges
            q0 = default_posture(robot)
        try:  # q0 is checked in full (check_q) once the server listens
            q_ref = np.array(q0, dtype=float)
        except (TypeError, ValueError):
            q_ref = robot.check_q(q0, batch=False)  # raises the error that says what is wrong
        # the law is checked before the server starts (a wrong name prints no address)
        self._follower: Follower | None = (
            None if self._tree else Follower(robot, law, q_ref=q_ref, obstacles=self.obstacles)
        )
        # a tree: each named frame has its own target, followed by the tasks package
        self._frames_follower: FramesFollower | None = (
            FramesFollower(robot, names) if self._tree and names else None
        )
        self._ready = threading.Event()
        self._follow_ready = threading.Event()  # the follow law's kernels are loaded
        self._connected = threading.Event()  # a first browser has connected
        self._drawn = threading.Event()  # a browser has painted the panel
        self._scene_drawn = threading.Event()  # and then built the scene
        self._page_started = threading.Event()  # the scene is sent, heavy work may start
        # one string, checked and served: viser given an address it cannot bind tries
        # port after port and never listens
        host = listen_host(host)
        check_listen_host(host)
        self.host, self.port = host, port
        log.debug("starting the server")
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        # viser takes the next free port when the one asked for is in use (and any for 0)
        self.port = int(self.server.get_port())
        log.debug("listening at %s", self.url)
        try:
            if on_listening is not None:
                on_listening(self.url)
            self.q = robot.check_q(q0, batch=False).copy()
            self.q = np.clip(self.q, robot.lower, robot.upper)
            self._home = self.q.copy()
            self._build(robot)
        except BaseException:
            self.server.stop()
            raise
        self.started = time.perf_counter() - t0
        log.debug("panel queued (%.2f s in the constructor)", self.started)
        self._threads = [
            threading.Thread(target=self._prepare, name="viewer warm-up", daemon=True),
            threading.Thread(target=self._follow_loop, name="drag-follow", daemon=True),
        ]
        for th in self._threads:
            th.start()

    def _build(self, robot: Robot) -> None:
        """The panel and the scene, at the start posture."""
        self._lock = threading.RLock()
        self._updating = False
        self._null_dir: np.ndarray | None = None  # see _slider_direction
        self._null_value = 0.0
        self._curve: CurvePlot | None = None
        self._curve_q: np.ndarray | None = None
        self._curves = _Latest("self-motion curve")
        self._settle = _Settle()
        self._follow_wake = threading.Event()
        self._closed = False
        self._status: FollowStatus | None = None
        self.follow_trace: deque[np.ndarray] = deque(maxlen=100_000)
        self._kinds = self._ellipsoid_kinds()
        self._kind = self._kinds[0]  # the ellipsoid drawn (the menu's last valid choice)
        self._scales = self._ellipsoid_scales()
        self._frame_camera()
        # the scene's nodes are made once a browser has painted the panel (_on_drawn), or
        # by the background preparation (_prepare)
        self.scene = RobotScene(self.server, robot, self.obstacles)
        self._build_gui()
        self.show(self.q, source="start")
        self.server.on_client_connect(self._on_connect)

    def _on_connect(self, _client: object) -> None:
        """viser's connection callback (a browser's first camera message)."""
        if not self._connected.is_set():
            log.debug("first browser connected")
            self._connected.set()

    def _on_drawn(self, _event: object) -> None:
        """The page's reports (see :mod:`.page`): first that it has painted the panel,
        then that it has built the scene."""
        if not self._drawn.is_set():
            log.debug("a browser has painted the panel")
            self._drawn.set()
            self._send_scene()
        elif self.scene.built and not self._scene_drawn.is_set():
            log.debug("a browser has built the scene")
            self._scene_drawn.set()

    def _send_scene(self) -> None:
        """Make the scene's nodes (once), at the posture shown."""
        with self._lock:
            if self.scene.built or self._closed:
                return
            self.scene.build(KINDS[self._kind].color,
                             with_capsules=not self.robot.visuals)  # fmt: skip
            self._draw()
        log.debug("scene sent")

    # -- state ---------------------------------------------------------------
    @property
    def url(self) -> str:
        return f"http://{url_host(self.host)}:{self.port}"

    @property
    def tool_position(self) -> np.ndarray:
        return self._poses(self.q)[-1, :3, 3].copy()

    def _poses(self, q: np.ndarray) -> np.ndarray:
        """(n + 1, 4, 4): the joint frames after their motion, then the tool frame (on a
        tree, the first named frame)."""
        if not self._tree:
            return forward_kinematics(self.robot, q)
        return np.concatenate([joint_poses(self.robot, q),
                               frame_pose(self.robot, q, self._tool_frame)[None]])  # fmt: skip

    def _tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, n): the tool frame's Jacobian (on a tree, the first named frame's)."""
        if not self._tree:
            return jacobian(self.robot, q, full=True)
        return frame_jacobian(self.robot, q, self._tool_frame)

    @property
    def follow_status(self) -> FollowStatus | None:
        """The last drag-follow's status (None before the first drag)."""
        return self._status

    @property
    def follow_ready(self) -> bool:
        """Whether the follow law is ready (its kernels loaded): a drag before that waits."""
        return self._follow_ready.is_set()

    def wait_ready(self, timeout: float = 60.0) -> bool:
        """Wait until the background preparation is done: scene nodes and meshes sent,
        the list of laws, the follow law's kernels (without a browser, the scene waits
        :data:`SCENE_WAIT` s for one first)."""
        return self._ready.wait(timeout)

    def near_limits(self, q: npt.ArrayLike) -> np.ndarray:
        """(n,) bool: the joints of q (n,) within NEAR_LIMIT of their range from a limit
        (a joint without finite limits never is)."""
        x = np.asarray(q, dtype=float)
        lo, hi = self.robot.lower, self.robot.upper
        span = hi - lo
        with np.errstate(invalid="ignore"):
            margin = NEAR_LIMIT * span
            out = np.isfinite(span) & ((x - lo <= margin) | (hi - x <= margin))
        return np.asarray(out, dtype=bool)

    def set_q(self, q: npt.ArrayLike) -> None:
        """Show joint values q (updates sliders, scene and read-outs)."""
        self.show(q, source="set")

    def show(self, q: npt.ArrayLike, *, source: str) -> None:
        """The one way the shown posture changes: q (n,) from ``source``.

        ``source`` is "joint", "self-motion", "drag", "replay", "set" or "start".
        Redraws the scene and read-outs, moves the self-motion marker (along the
        self-motion) or recomputes the self-motion curve (any other change), and
        puts the target gizmo at the tool unless the arm is following it.
        """
        with self._lock:
            # every posture held is within the joint limits (a typed value, a pasted q or a
            # replayed run beyond them is shown at the limit)
            x = self.robot.check_q(q, batch=False)
            self.q = np.clip(x, self.robot.lower, self.robot.upper)
            if source != "drag":
                self._follower_stop()
                T = self._poses(self.q)[-1]
                self._hold = T.copy()
                self._put_target(T[:3, 3])
                ff = self._frames_follower
                if ff is not None:  # every frame holds its pose there, its gizmo on it
                    ff.hold(self.q)
                    for name, handle in self.targets.items():
                        if handle is not self.target:
                            self._put_target(ff.goal(name)[:3, 3], handle)
            if source != "self-motion":
                self._null_dir = None
                self._null_value = 0.0
                self._set_quietly(self.null_slider, 0.0)
                self._request_curve()
            self._sync_sliders()
            self._draw()
            self._draw_marker()

    # -- GUI -------------------------------------------------------------------
    def _ellipsoid_kinds(self) -> list[str]:
        kinds = ["velocity", "force"]
        if self.robot.m == 6:
            kinds.append("rotational")
        if self.robot.inertia is not None:
            kinds.append("dynamic")
        return kinds

    def _jacobian_block(self, J6: np.ndarray, kind: str) -> np.ndarray:
        """The rows (k, n) whose ellipsoid the kind draws: rotational rows, or the task's
        translational rows (times M(q)^-1 for the dynamic kind, Yoshikawa 1985)."""
        if kind == "rotational":
            return J6[3:]
        rows = [k for k in self.robot.task.rows if k < 3] or [0, 1, 2]
        if kind == "dynamic":
            from ..dynamics import mass_matrix

            M = mass_matrix(self.robot, self.q)
            return np.asarray(np.linalg.solve(M, J6[rows].T).T)
        return J6[rows]

    def _reach(self) -> float:
        r = self.robot
        if self._tree:  # the farthest frame from the base at the start posture
            if self._reach_m is None:
                p = frame_poses(r, self.q)[:, :3, 3] - np.asarray(r.base)[:3, 3]
                self._reach_m = float(max(np.linalg.norm(p, axis=1).max(), 0.1))
            return self._reach_m
        return float(sum(np.linalg.norm(j.origin[:3, 3]) for j in r.joints)
                     + np.linalg.norm(np.asarray(r.tool)[:3, 3]))  # fmt: skip

    def _ellipsoid_scales(self) -> dict[str, float]:
        """A round scale per kind that draws the start posture's largest semi-axis at
        about ELLIPSOID_SIZE of the reach (fixed afterwards, so sizes compare)."""
        J6 = self._tool_jacobian(self.q)
        out = {}
        for kind in self._kinds:
            shape = ellipsoid_shape(self._jacobian_block(J6, kind), kind)
            out[kind] = nice_scale(ELLIPSOID_SIZE * self._reach(), float(shape.semi_axes.max()))
        return out

    def _build_gui(self) -> None:
        gui = self.server.gui
        r = self.robot
        self.readout = gui.add_markdown("")
        self.hints = gui.add_html(HINTS)
        self.legend = gui.add_html("")
        self.ellipsoid = gui.add_dropdown("ellipsoid", tuple(self._kinds),
                                          initial_value=self._kinds[0])  # fmt: skip
        self.ellipsoid.on_update(self._guard("ellipsoid menu", lambda: self._redraw(None)))
        self.null_slider = gui.add_slider("self-motion", -1.0, 1.0, 0.02, 0.0,
                                          disabled=r.redundancy < 1 or self._tree,
                                          hint=SELF_MOTION_HINT)  # fmt: skip
        self.null_slider.on_update(
            self._guard("self-motion slider", lambda: self._on_null(self.null_slider.value))
        )
        self.self_motion_note = gui.add_markdown(
            COMPUTING_CURVE, visible=r.redundancy >= 1 and not self._tree
        )
        self._w_plot = gui.add_image(np.full((8, 8, 3), 255, dtype=np.uint8),
                                     label="w along the self-motion",
                                     visible=r.redundancy >= 1 and not self._tree)  # fmt: skip
        self.joints_folder = gui.add_folder("joints [rad]")
        self.joint_sliders = []
        with self.joints_folder:
            for i, j in enumerate(r.joints):
                lo = float(j.lower) if np.isfinite(j.lower) else -np.pi
                hi = float(j.upper) if np.isfinite(j.upper) else np.pi
                s = gui.add_slider(j.name, lo, hi, 0.001, float(np.clip(self.q[i], lo, hi)))
                s.on_update(self._joint_callback(i, s))
                self.joint_sliders.append(s)
        with gui.add_folder("drag the target"):
            follower = self._follower
            ff = self._frames_follower
            can = follower is not None or ff is not None
            self.follow = gui.add_checkbox(
                "follow the target", can, disabled=not can,
                hint="the arm servoes its tool to the gizmo" if ff is None else
                "the dragged frame follows its gizmo, the other frames hold their poses",
            )  # fmt: skip
            # the other usable laws are listed by the background preparation
            name = (follower.law if follower is not None
                    else "frame tasks" if ff is not None else "none")  # fmt: skip
            self.law = gui.add_dropdown("law", (name,), initial_value=name,
                                        disabled=follower is None,
                                        hint=_law_hint(name) if ff is None else
                                        f"{FramesFollower.law}: one QP per step")  # fmt: skip
            if follower is not None:
                self.law.on_update(self._guard("law menu", self._on_law))
            self.follow_text = gui.add_markdown(
                PREPARING if can else "the drag-follow needs a serial chain or named frames"
            )
        # the checkbox has no action; its guard keeps the tabs in agreement on it
        self.follow.on_update(self._guard("follow checkbox", lambda: None))
        self._build_posture_tools()
        with gui.add_folder("collision", expand_by_default=False):
            modes = self.scene.collision_modes()
            self.collision = gui.add_dropdown(
                "geometry", modes, initial_value="off", disabled=len(modes) < 2,
                hint="show the robot's collision geometry: the capsules the clearance and "
                "self-collision checks use, or the URDF's own shapes (primitives, meshes' "
                "convex hulls) that they enclose",
            )  # fmt: skip
        self.collision.on_update(self._guard("collision menu", self._on_collision))
        self.page = gui.add_html(PAGE_HTML)
        self._drawn_button = gui.add_button(DRAWN_LABEL)  # hidden; clicked by the page
        self._drawn_button.on_click(self._on_drawn)
        T = self._poses(self.q)[-1]
        self._hold = T.copy()
        self.target = self.server.scene.add_transform_controls(
            "/target", scale=0.09 * max(self._reach(), 0.5), position=T[:3, 3],
            disable_rotations=True,
        )  # fmt: skip
        #: each named frame's gizmo, by frame name (a tree's; the first is ``target``)
        self.targets: dict[str, Any] = {}
        ff = self._frames_follower
        if ff is None:
            self.target.on_update(self._guard("target", self._on_target))
            return
        ff.hold(self.q)
        for k, name in enumerate(ff.frames):
            handle = self.target if k == 0 else self.server.scene.add_transform_controls(
                f"/targets/{k}", scale=0.09 * max(self._reach(), 0.5),
                position=ff.goal(name)[:3, 3], disable_rotations=True,
            )  # fmt: skip
            self.targets[name] = handle
            handle.on_update(self._guard(f"target of {name}", self._frame_target_callback(name)))

    def _frame_target_callback(self, name: str) -> Callable[[], None]:
        return lambda: self._on_frame_target(name)

    def _build_posture_tools(self) -> None:
        """The *posture* folder: copy q, copy the tool pose (printed to the server's console
        and shown in the box, to select and copy), paste q, home."""
        gui = self.server.gui
        with gui.add_folder("posture", expand_by_default=False):
            copy_q = gui.add_button("copy q", hint="print q [rad] to the console and below")
            copy_T = gui.add_button("copy tool pose",
                                    hint="print the tool's pose (4 x 4, base frame, m) to the "
                                    "console and below")  # fmt: skip
            self.copied = gui.add_text("copied", "", disabled=True)
            self.paste = gui.add_text("paste q", "",
                                      hint=f"{self.robot.n} numbers [rad or m], commas or "
                                      "spaces; applied within the limits, Enter")  # fmt: skip
            home = gui.add_button("home", hint="back to the start posture")
        copy_q.on_click(self._guard("copy q", self.copy_q))
        copy_T.on_click(self._guard("copy tool pose", self.copy_tool_pose))
        self.paste.on_update(self._guard("paste q", self._on_paste))
        home.on_click(self._guard("home", self.home))

    def copy_q(self) -> str:
        """q as one line ``q = [...]``, printed to the console and shown in the panel."""
        with self._lock:
            line = "q = [" + ", ".join(f"{v:.6g}" for v in self.q) + "]"
        print(line, flush=True)
        self.copied.value = line  # type: ignore[misc]
        return line

    def copy_tool_pose(self) -> str:
        """The tool pose (4, 4) as one line ``T = [[...], ...]``, printed and shown."""
        with self._lock:
            T = self._poses(self.q)[-1]
        line = "T = [" + ", ".join("[" + ", ".join(f"{v:.6g}" for v in row) + "]"
                                   for row in T) + "]"  # fmt: skip
        print(line, flush=True)
        self.copied.value = line  # type: ignore[misc]
        return line

    def home(self) -> None:
        """Show the start posture again."""
        self.show(self._home, source="set")

    def _on_paste(self) -> None:
        """The paste box: n finite numbers (a ``q = [...]`` line as copied works too),
        applied within the limits; anything else is dropped and the box cleared."""
        if self._updating:
            return
        text = str(self.paste.value)
        if not text.strip():
            return
        body = text.split("=", 1)[-1].strip().strip("[]()")
        try:
            q = np.array([float(t) for t in body.replace(",", " ").split()], dtype=float)
        except ValueError:
            q = np.empty(0)
        if q.shape != (self.robot.n,) or not np.all(np.isfinite(q)):
            self._drop("paste q box", text, f"valid: {self.robot.n} finite numbers")
            self._set_quietly(self.paste, "")
            return
        self.show(q, source="set")

    def _joint_callback(self, i: int, slider: Any) -> Any:
        return self._guard(f"joint slider {i + 1}", lambda: self._on_joint(i, slider.value))

    # -- input from the page ----------------------------------------------------------
    # Every message from a browser is checked before it changes anything: a bad one
    # (NaN, inf, a value off the control's range, a wrong length, an unknown choice) is
    # dropped with one log line and the control is set back; and any exception a
    # callback meets is logged in one line, not raised into viser's thread.
    def _drop(self, what: str, value: object, why: str) -> None:
        log.warning("viewer: dropped the %s's value %s: %s", what, _shown(value), why)

    def _guard(self, what: str, action: Callable[[], object]) -> Callable[[object], None]:
        """A viser callback that runs ``action`` and logs (does not raise) what fails."""

        def callback(event: object) -> None:
            try:
                action()
            except Exception as exc:  # a message must never break the viewer
                log.warning("viewer: the %s's message failed: %s: %s", what,
                            type(exc).__name__, exc)  # fmt: skip
            client = getattr(event, "client_id", None)
            if client is not None:  # a tab's change: the tabs must agree on it
                self._settle.touch(getattr(event, "target", None), client)

        return callback

    def _redraw(self, _event: object) -> None:
        """The ellipsoid menu changed (or a redraw is asked for): draw the kind chosen."""
        with self._lock:
            kind = self.ellipsoid.value
            if kind not in self._kinds:
                self._drop("ellipsoid menu", kind, f"valid: {', '.join(self._kinds)}")
                self._set_quietly(self.ellipsoid, self._kind)
                return
            self._kind = str(kind)
            self._draw()

    def _on_collision(self) -> None:
        """The collision menu changed: show that geometry (one the menu offers)."""
        with self._lock:
            mode = self.collision.value
            if mode not in self.collision.options:
                self._drop("collision menu", mode,
                           f"valid: {', '.join(map(str, self.collision.options))}")  # fmt: skip
                self._set_quietly(self.collision, self.scene.collision_mode)
                return
            self.scene.show_collision(str(mode))

    def _on_law(self) -> None:
        """The law menu changed: follow with that law (one the menu offers)."""
        follower = self._follower
        if follower is None:
            return
        with self._lock:
            law = self.law.value
            if law == follower.law:
                return
            if law not in self.law.options:
                self._drop("law menu", law, f"valid: {', '.join(map(str, self.law.options))}")
                self._set_quietly(self.law, follower.law)
                return
            try:
                follower.set_law(str(law))
            except InputError as exc:
                self._drop("law menu", law, str(exc))
                self._set_quietly(self.law, follower.law)
                return
            self.law.hint = _law_hint(str(law))

    def _set_quietly(self, handle: Any, value: float | str) -> None:
        self._updating = True
        try:
            handle.value = value
        finally:
            self._updating = False

    def _sync_sliders(self) -> None:
        self._updating = True
        try:
            for s, v in zip(self.joint_sliders, self.q, strict=True):
                s.value = round(float(np.clip(v, s.min, s.max)), 4)  # type: ignore[misc]
        finally:
            self._updating = False

    def _on_joint(self, i: int, value: object) -> None:
        """Joint slider i moved to ``value``, or it was typed into its box: a finite value
        is clamped to the joint's range before anything is drawn or measured, and the box
        then shows the value applied."""
        if self._updating:
            return
        with self._lock:
            if not 0 <= i < self.robot.n:
                self._drop("joint slider", value, f"no joint {i + 1}")
                return
            s = self.joint_sliders[i]
            x = _finite_clamped(value, float(s.min), float(s.max))
            if x is None:
                self._drop(f"joint slider {i + 1}", value,
                           f"valid: a finite number (applied within {s.min:g} to {s.max:g})")  # fmt: skip
                self._sync_sliders()
                return
            q = self.q.copy()
            q[i] = x
            self.show(q, source="joint")

    # -- self-motion -------------------------------------------------------------
    def _self_motion_step(
        self,
        q: np.ndarray,
        ds: float,
        hold: Reference,
        ctrl: PseudoInverse,
        direction: np.ndarray,
        h_max: float = 0.01,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Move along the null space by about ds [rad], holding the tool pose."""
        steps = max(1, int(np.ceil(abs(ds) / h_max)))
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

    def _on_null(self, value: object) -> None:
        """The self-motion slider moved to ``value`` (in [-1, 1]): move along the null
        space, the tool held. The slider's state changes only once the move is made."""
        if self._updating or self.robot.redundancy < 1 or self._tree:
            return
        with self._lock:
            s = self.null_slider
            x = _finite_in(value, float(s.min), float(s.max))
            if x is None:
                self._drop("self-motion slider", value,
                           f"valid: a number from {s.min:g} to {s.max:g}")  # fmt: skip
                self._set_quietly(s, self._null_value)
                return
            ds = (x - self._null_value) * np.pi
            hold = Reference.hold(forward_kinematics(self.robot, self.q)[-1].copy())
            ctrl = PseudoInverse(self.robot, feedback=1.0)
            q, direction = self._self_motion_step(self.q, ds, hold, ctrl, self._slider_direction())
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(direction))):
                self._drop("self-motion slider", value, "the self-motion gave no finite posture")
                self._set_quietly(s, self._null_value)
                return
            self.show(q, source="self-motion")
            self._null_value, self._null_dir = x, direction

    def self_motion_curve(
        self, samples: int = 41, span: float = np.pi, q: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(s, w): w along the self-motion through q (default: the shown posture), s in [-1, 1]
        in slider units (one unit is ``span`` [rad] along the self-motion)."""
        from ..analysis import manipulability

        q = self.q.copy() if q is None else np.asarray(q, dtype=float)
        hold = Reference.hold(forward_kinematics(self.robot, q)[-1].copy())
        ctrl = PseudoInverse(self.robot, feedback=1.0)
        s = np.linspace(-1.0, 1.0, samples)
        w = np.full(samples, np.nan)
        mid = samples // 2
        w[mid] = float(manipulability(self.robot, q))
        start = self._null_dir if self._null_dir is not None else self._null_direction(q)
        for sign in (1, -1):
            x = q.copy()
            d = sign * start
            for k in range(1, mid + 1):
                idx = mid + sign * k
                if not 0 <= idx < samples:
                    break
                x, d = self._self_motion_step(x, span / mid, hold, ctrl, d, h_max=0.04)
                w[idx] = float(manipulability(self.robot, x))
        return s, w

    def _request_curve(self) -> None:
        """Recompute the self-motion plot for the shown posture, in the background."""
        if self.robot.redundancy < 1 or self._tree:
            return
        q = self.q.copy()
        self._curve = None
        self._curve_q = q

        def job() -> None:
            self._page_started.wait(SCENE_WAIT + DRAWN_WAIT + SCENE_DRAWN_WAIT)  # at start-up
            time.sleep(0.15)  # a drag or a replay asks again at once: compute the latest only
            if self._closed or self._curve_q is not q:
                return
            s, w = self.self_motion_curve(q=q)
            plot = curve_plot(s, w, "self-motion (slider units)")
            with self._lock:
                if self._curve_q is q:  # not superseded meanwhile
                    self.self_motion_note.visible = False
                    if not self._closed:
                        self._w_plot.image = plot.with_cursor(self._null_value)
                    # last: whoever sees the plot (self_motion_plot) sees it drawn, the
                    # note gone (CI once read the note still visible after the plot)
                    self._curve = plot
            log.debug("self-motion plot sent")

        self._curves.submit(job)

    def _draw_marker(self) -> None:
        if self._curve is not None and not self._closed:
            self._w_plot.image = self._curve.with_cursor(self._null_value)

    @property
    def self_motion_plot(self) -> CurvePlot | None:
        """The self-motion plot shown (None while it is being computed)."""
        return self._curve

    # -- drag-follow ---------------------------------------------------------------
    def target_bound(self) -> float:
        """How far from the base a target may be put [m]: 100 times the arm's reach
        (plus 1 m), far beyond anything a drag on the page gives; a message beyond it is
        dropped."""
        return 100.0 * self._reach() + 1.0

    def _on_target(self) -> None:
        """The gizmo was moved: the arm follows it (a finite position within
        :meth:`target_bound`; another is dropped and the gizmo put back)."""
        follower = self._follower
        if follower is None:
            return
        with self._lock:
            raw = self.target.position
            p, why = _checked_position(raw, np.asarray(self.robot.base)[:3, 3], self.target_bound())
            if why is not None:
                self._drop("target", raw, why)
                goal = follower.goal
                self._put_target((self._hold if goal is None else goal)[:3, 3])
                return
            if not self.follow.value:
                return
            goal = self._hold.copy()
            goal[:3, 3] = p
            follower.set_goal(goal)
            self._status = FollowStatus("moving", np.nan, np.nan, 0)
            if not self._follow_ready.is_set():
                self.follow_text.content = PREPARING
            self._follow_wake.set()

    def _put_target(self, p: np.ndarray, handle: Any = None) -> None:
        """Move the gizmo (default: ``target``) to p (3,) [m]. viser stores a message's
        position and orientation unchecked; after a malformed one (a wrong length, text)
        its arrays are replaced with good ones here, or every later move of the gizmo
        would fail."""
        target = self.target if handle is None else handle
        impl = getattr(target, "_impl", None)
        for attr, size in (("position", 3), ("wxyz", 4)):
            cur = getattr(impl, attr, None)
            good = (isinstance(cur, np.ndarray) and cur.shape == (size,)
                    and cur.dtype == np.float64 and bool(np.all(np.isfinite(cur))))  # fmt: skip
            if impl is not None and not good:
                setattr(impl, attr, np.full(size, np.nan))  # differs from any value: re-sent
        if impl is not None and not np.all(np.isfinite(impl.wxyz)):
            target.wxyz = (1.0, 0.0, 0.0, 0.0)
        target.position = np.array(p, dtype=float)

    def _on_frame_target(self, name: str) -> None:
        """A tree's gizmo of frame ``name`` was moved: that frame follows it, the others
        hold (a finite position within :meth:`target_bound`; another is dropped and the
        gizmo put back)."""
        ff = self._frames_follower
        if ff is None:
            return
        with self._lock:
            handle = self.targets[name]
            raw = handle.position
            p, why = _checked_position(raw, np.asarray(self.robot.base)[:3, 3], self.target_bound())
            if why is not None:
                self._drop(f"target of {name}", raw, why)
                self._put_target(ff.goal(name)[:3, 3], handle)
                return
            if not self.follow.value:
                return
            ff.set_target(name, p)
            self._status = FollowStatus("moving", np.nan, np.nan, 0)
            if not self._follow_ready.is_set():
                self.follow_text.content = PREPARING
            self._follow_wake.set()

    def set_frame_target(self, name: str, position: npt.ArrayLike) -> None:
        """Put the gizmo of frame ``name`` at ``position`` (3,) [m], as a drag does: that
        frame follows it, the others hold their poses (a tree's named frames only)."""
        if name not in self.targets:
            raise InputError(f"no target for frame {name!r}; the frames with targets: "
                             f"{', '.join(self.targets) or 'none (a serial chain)'}")  # fmt: skip
        self.targets[name].position = np.array(position, dtype=float)
        self._on_frame_target(name)

    def _follower_stop(self) -> None:
        if self._follower is not None:
            self._follower.clear()
        if self._frames_follower is not None:
            self._frames_follower.clear()

    def _follow_loop(self) -> None:
        """The drag-follow thread: steps towards the goal while there is one. It outlives
        any exception of a step (logged; that follow ends "failed", the next drag starts
        a new one)."""
        follower = self._follower
        ff = self._frames_follower
        if follower is None and ff is None:
            return
        while not self._closed:
            self._follow_wake.wait(0.5)
            if not self._follow_ready.wait(0.5):  # a drag made now waits for the law
                continue
            self._follow_wake.clear()
            while not self._closed:
                try:
                    if not self._follow_step():
                        break
                except Exception as exc:  # the thread serves the next drag
                    log.warning("viewer: a drag-follow step failed: %s: %s",
                                type(exc).__name__, exc)  # fmt: skip
                    with self._lock:
                        err = math.nan
                        if follower is not None:
                            goal = follower.goal
                            follower.clear()
                            if goal is not None:
                                err = float(np.linalg.norm(goal[:3, 3] - self.tool_position))
                        if ff is not None:
                            ff.clear()
                        self._status = FollowStatus("failed", err, math.nan, 0)
                        self.follow_text.content = self._status.describe()
                    break
                time.sleep(0.02)

    def _follow_step(self) -> bool:
        """One call of the follower and the redraw; whether the follow goes on."""
        follower: Follower | FramesFollower | None = self._follower
        with self._lock:
            if follower is None or follower.goal is None:
                follower = self._frames_follower
                if follower is None or follower.active is None:
                    return False
            q, status = follower.advance(self.q, trace=self.follow_trace)
            self._status = status
            self.show(q, source="drag")
            self.follow_text.content = status.describe()
            if status.state != "moving":
                follower.clear()
                return False
            return True

    # -- scene -----------------------------------------------------------------
    def _frame_camera(self) -> None:
        """Start the camera where the whole reach of the arm is in view."""
        r = self.robot
        reach = self._reach()
        center = self._poses(self.q)[:, :3, 3].mean(axis=0)
        cam = self.server.initial_camera
        if r.planar:  # look at the plane from +z
            cam.position = (float(center[0]), float(center[1]), 1.4 * reach)
            cam.up = (0.0, 1.0, 0.0)
        else:
            cam.position = center + reach * np.array([0.55, 0.55, 0.35])
            cam.up = (0.0, 0.0, 1.0)
        cam.look_at = center
        # lighting: viser's default image-based lighting (an HDR environment map) costs the
        # browser about 4 s of blocked page to filter in software WebGL (measured here);
        # a hemisphere light over viser's default lights looks the same on these scenes
        sc = self.server.scene
        sc.configure_environment_map(None)
        sc.add_light_hemisphere("/light/sky", sky_color=(255, 255, 255),
                                ground_color=(200, 200, 210), intensity=3.0)  # fmt: skip
        # a floor (or, for a planar arm, its plane) in 10 cm cells, 1 m sections
        size = float(2.0 * max(np.ceil(reach), 1.0))
        self.server.scene.add_grid("/grid", width=size, height=size, plane="xy",
                                   cell_size=0.1, section_size=1.0)  # fmt: skip

    def _draw(self) -> None:
        r = self.robot
        frames = self._poses(self.q)
        kind = self._kind
        info = KINDS[kind]
        J6 = self._tool_jacobian(self.q)
        block = self._jacobian_block(J6, kind)
        cap = 3.0 * ELLIPSOID_SIZE * self._reach() / self._scales[kind]
        shape = ellipsoid_shape(block, kind, cap=cap)
        near = self.near_limits(self.q)
        with self.server.atomic():
            self.scene.set_near_limits(near)
            self.scene.update(frames, shape, self._scales[kind], info.color)
        J = J6[list(r.task.rows)]
        S = np.abs(np.linalg.svd(J, compute_uv=False))
        w = float(np.prod(S)) if S.size == r.m else 0.0
        cond = "inf" if S[-1] <= 1e-12 * max(S[0], 1e-300) else f"{S[0] / S[-1]:.3g}"
        semi = ", ".join(f"{v:.3g}" for v in shape.semi_axes[: block.shape[0]])
        names = [j.name for j, nr in zip(r.joints, near, strict=True) if nr]
        at = f"  \nnear a limit (red on the arm): {', '.join(names)}" if names else ""
        self.readout.content = (f"**{r.name}** (n = {r.n}, task {r.task.name})  \n"
                                f"w = {w:.4g}, condition number {cond}{at}")  # fmt: skip
        lines = self._draw_frames(cap)
        self.legend.content = (
            f'<div style="font-size:0.8em;line-height:1.35;padding:0 0.75em">'
            f"{_swatch(info.color)} <b>{info.label}</b>: semi-axes {semi} {info.unit} "
            f"{info.per}; {scale_line(info, self._scales[kind])}{lines}</div>"
        )

    def _draw_frames(self, cap: float) -> str:
        """The named frames' velocity ellipsoids (their position rows); legend lines."""
        if not self.frames:
            return ""
        poses, J = frame_jacobians(self.robot, self.q, list(self.frames))
        scale = self._scales.get("velocity", 1.0)
        placed = []
        lines = ""
        for k, name in enumerate(self.frames):
            shape = ellipsoid_shape(J[k][:3], "velocity", cap=cap)
            placed.append((poses[k][:3, 3].copy(), shape, scale))
            S = np.linalg.svd(J[k][:3], compute_uv=False)
            lines += (f"<br>{_swatch(self.scene.frame_color(k))} {name}: velocity "
                      f"ellipsoid (position), w = {float(np.prod(S)):.4g}")  # fmt: skip
        self.scene.set_frames(self.frames)
        with self.server.atomic():
            self.scene.update_frames(placed)
        return lines

    # -- background preparation ------------------------------------------------------
    def _prepare(self) -> None:
        """The scene once a browser has painted the panel (or without one, after
        SCENE_WAIT s), then, once the page has built the scene, what it can do without at
        first: meshes, the list of laws, the follow law's kernels."""
        try:
            browser = self._connected.wait(SCENE_WAIT)
            if browser and not self._closed:
                self._drawn.wait(DRAWN_WAIT)
            self._send_scene()
            if browser and not self._closed:
                self._scene_drawn.wait(SCENE_DRAWN_WAIT)  # leave the browser the CPU meanwhile
            self._page_started.set()
            log.debug("background preparation starts")
            if self.robot.visuals and not self._closed:
                n = self.scene.build_visuals()
                if n and not self._closed:
                    with self._lock:
                        self._draw()
                log.debug("%d visual meshes sent", n)
            with self._lock:
                q = self.q.copy()
            follower = self._follower
            if not self._closed and follower is not None:
                self._list_laws(q)
            ff = self._frames_follower
            if not self._closed and ff is not None:
                ff.warm(q)
                log.debug("frame tasks ready")
                with self._lock:
                    self._follow_ready.set()
                    if ff.active is None:
                        self.follow_text.content = READY_FRAMES
                    self._follow_wake.set()  # a drag made while they were loading
            if not self._closed and follower is not None:
                follower.warm(q)
                log.debug("follow law %s ready", follower.law)
                with self._lock:
                    self._follow_ready.set()
                    if follower.goal is None:
                        self.follow_text.content = READY
                    self._follow_wake.set()  # a drag made while it was loading
        finally:
            self._page_started.set()
            self._follow_ready.set()
            self._ready.set()

    def _list_laws(self, q: np.ndarray) -> None:
        """Offer every registry law that can be built for the robot in the law menu."""
        if self._follower is None:
            return
        laws = follow_laws(self.robot, q, self.obstacles)
        if self._follower.law not in laws:
            laws.insert(0, self._follower.law)
        self.law.options = tuple(laws)

    # -- replay ----------------------------------------------------------------
    def replay(self, result: Result) -> None:
        """Add play, pause and a time slider that show a saved run, with the run's own
        w against time and a cursor at the frame shown. A physics run (``simulate
        --physics mujoco``) replays the true joint values that MuJoCo integrated, and says so."""
        gui = self.server.gui
        T = result.t
        engine = result.meta.get("physics")
        source = (f"{'MuJoCo' if engine == 'mujoco' else engine} physics: the true joint values"
                  if engine else "run")  # fmt: skip
        self.joints_folder.expand_by_default = False
        with gui.add_folder("replay"):
            step = float(max(T[1] - T[0], 1e-3)) if len(T) > 1 else 0.01
            slider = gui.add_slider("time [s]", float(T[0]), float(T[-1]), step, float(T[0]))
            buttons = gui.add_button_group("", ("play", "pause"))
            info = gui.add_markdown("")
            plot = curve_plot(T, result.w, "t [s]")
            curve = gui.add_image(plot.with_cursor(float(T[0])), label="w against time")
        state: dict[str, Any] = {"playing": False, "t": float(T[0])}

        def show(t: float) -> None:
            if _finite_in(t, float(T[0]), float(T[-1])) is None:
                self._drop("time slider", t, f"valid: a time from {T[0]:g} to {T[-1]:g} s")
                self._set_quietly(slider, state["t"])
                return
            state["t"] = float(t)
            k = int(np.clip(np.searchsorted(T, t), 0, len(T) - 1))
            with self._lock:
                self.show(result.q[k], source="replay")
                info.content = f"t = {T[k]:.2f} s, w = {result.w[k]:.4g} ({source})"
                curve.image = plot.with_cursor(float(T[k]))

        def clicked(_e: object) -> None:
            state["playing"] = buttons.value == "play"

        slider.on_update(self._guard("time slider", lambda: show(slider.value)))
        buttons.on_click(self._guard("play buttons", lambda: clicked(None)))

        def loop() -> None:
            """Play at the run's own speed: a slow frame skips time, it does not slow the run."""
            last = time.monotonic()
            while not state.get("closed"):
                now = time.monotonic()
                try:
                    if state["playing"]:
                        nxt = state["t"] + (now - last)
                        slider.value = float(T[0]) if nxt > T[-1] else nxt  # type: ignore[misc]
                        show(float(slider.value))
                except Exception as exc:  # the player goes on
                    log.warning("viewer: a replay frame failed: %s: %s", type(exc).__name__, exc)
                last = now
                time.sleep(0.05)

        threading.Thread(target=loop, daemon=True).start()
        self._replay_state = state
        self.replay_slider = slider
        self.replay_info = info
        self.replay_plot = plot
        self.replay_image = curve
        self.show_time = show
        self.play = lambda: state.update(playing=True)
        self.pause = lambda: state.update(playing=False)
        show(float(T[0]))

    def close(self, wait: float = 30.0) -> bool:
        """Stop the server after the background threads have finished their step, or after
        ``wait`` seconds [s]; whether they all ended. (A kernel being compiled cannot be
        stopped: its thread then runs on; see ``redundancy.cli.view`` for how the command
        ends the process then.)"""
        self._closed = True
        self._follow_wake.set()
        self._curves.close()
        self._settle.close()
        self._connected.set()  # the preparation stops waiting for a browser
        self._drawn.set()
        self._scene_drawn.set()
        self._page_started.set()  # and the self-motion curve for the page
        if hasattr(self, "_replay_state"):
            self._replay_state["closed"] = True
        deadline = time.monotonic() + wait
        threads = [*self._threads, self._curves.thread, self._settle.thread]
        for th in threads:
            th.join(timeout=max(0.0, deadline - time.monotonic()))
        self.server.stop()
        return not any(th.is_alive() for th in threads)
