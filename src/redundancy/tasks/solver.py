"""The IK solver object: built once from robot + tasks + limits + dt, then one call a step.

:class:`IKSolver` looks at the terms once, at construction. When every task has a
compiled form (:class:`FrameTask` with any mask, world or relative; :class:`PostureTask`;
:class:`JointTask`; :class:`DampingTask`; :class:`ManipulabilityTask`, w or log w) and
every limit is a box on q_dot with compiled bounds (:class:`JointPositionLimit`,
:class:`VelocityLimit`, :class:`AccelerationLimit`), the step's QP is
``min 1/2 x'Hx + c'x, lb <= x <= ub`` with H positive definite, and one compiled kernel
(:func:`.kernels.ik_step`) computes the kinematics, the terms and the bounds, and solves
it exactly by active sets on the Cholesky factor of H (:func:`.kernels.box_qp_pdas`).
Otherwise (a user's own task or limit, a subclass of a built-in one, general rows
G x <= h) each step goes through :func:`.solve.build_qp` and qpsolvers, unchanged.

:meth:`IKSolver.solve_twists` sets every frame task's target from a pose and a twist
and solves in the same one compiled call (:func:`.kernels.ik_step_twists`): a servo's
whole step, e.g. the two-hand reaching law's.

:meth:`IKSolver.solve` without a ``qdot_prev`` (from rest) calls
:func:`.kernels.ik_step_rest` through its compiled entry point (numba's
``Dispatcher.compile`` for a C-contiguous float64 vector, called with no type
dispatch): the contract is that solve passes a float64 array of rank 1 (checked here:
the entry point's unboxing checks neither dtype nor rank), the kernel refuses a
non-contiguous one (STRIDED: solve passes a contiguous copy), checks the length and
the finiteness of q as :func:`.kernels.ik_step` does (a NaN q is refused), and solves
into the float buffer's ``q_dot`` field, of which solve returns a new copy each step.

The compiled path reads its data from packed buffers (:mod:`.layout`) written at
construction; a target set later through the task's ``set_target`` (or by assigning
``task.target``) is written into them too, so the next :meth:`IKSolver.solve` sees it.
A task's gain, weight or mask are read at construction: build a new solver after
changing them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError, NumericalError, ShapeError
from ..kinematics.layout import Layout
from ..kinematics.tree import _select, parse_stack
from . import kernels as K
from . import layout as L
from .base import Limit, Task
from .frame import FrameTask
from .joint import DampingTask, JointTask, PostureTask
from .limits import AccelerationLimit, JointPositionLimit, VelocityLimit
from .manipulability import ManipulabilityTask
from .solve import build_qp
from .state import KinematicState

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["IKSolver"]

#: float64's dtype (a singleton: ``dtype is _F8`` is the per-step test of a float array)
_F8 = np.dtype(np.float64)
#: the compiled steps, bound once (a module attribute lookup less per step)
_ik_step = K.ik_step
_ik_solve_twists = K.ik_solve_twists


def _entry(kernel: Any, *args: np.ndarray) -> Any:
    """The compiled ``kernel`` for the types of ``args`` (numba's ``Dispatcher.compile``,
    from the on-disk cache where it is there): its entry point, called with no type
    dispatch (each call ~150 ns less than the dispatcher's, which types every argument).
    It unboxes its arrays as the types given here, with no check of contiguity: its
    caller passes C-contiguous float64 vectors only. The plain function where numba's
    JIT is off."""
    if not hasattr(kernel, "compile"):  # NUMBA_DISABLE_JIT
        return kernel
    import numba as nb

    return kernel.compile(tuple(nb.typeof(a) for a in args))  # type: ignore[no-untyped-call]


#: the solver names besides qpsolvers' backends
AUTO = "auto"
COMPILED = "compiled"


def _check_solver(solver: str) -> str:
    import qpsolvers

    if solver in (AUTO, COMPILED) or solver in qpsolvers.available_solvers:
        return solver
    raise InputError(
        f"QP solver {solver!r} is not installed or not known; give 'auto' (compiled where the terms allow, "
        f"else daqp), 'compiled', or an installed qpsolvers backend: "
        f"{', '.join(qpsolvers.available_solvers)}"
    )


def _no_compiled_form(term: Task | Limit) -> str | None:
    """Why a term has no compiled form (None: it has one)."""
    kind = type(term)
    if kind in (FrameTask, PostureTask, JointTask, DampingTask, ManipulabilityTask):
        return None
    if kind in (JointPositionLimit, VelocityLimit, AccelerationLimit):
        return None
    return f"{kind.__name__} has no compiled form"


class IKSolver:
    """One step of differential IK for fixed tasks and limits, built once.

    Args:
        robot: a serial chain or a tree.
        tasks: the step's tasks (costs).
        limits: the step's limits (inequalities on q_dot).
        dt: the step [s]: a task removes ``gain`` of its error per step.
        solver: ``"auto"`` (the compiled path where every term has a compiled form, else
            qpsolvers' daqp), ``"compiled"`` (the compiled path, InputError naming the
            term that has none), or a qpsolvers backend name (always through qpsolvers).
        damping: the Tikhonov term ``1/2 damping |q_dot|^2`` that keeps H positive
            definite (> 0 on the compiled path).

    A solver's compiled step works in scratch buffers of its own: use one solver per
    thread. Its box QP starts from the active sets (the joints held at a bound) that
    the solver's previous step ended on, since a servo's sets seldom change from one
    step to the next (the first step, and the step after :meth:`reset`, start with
    every joint free). The start changes the number of solves, not the answer: the
    q_dot returned is solved on the final sets, the same, to the last bit, as from
    any other start that ends on those sets (where the active-set method ends by
    itself, as it does but on a set that cycles; see :func:`.kernels.box_qp_pdas_work`).

    Attributes:
        compiled: True where each step runs the compiled kernel.
        reason: why the compiled path was not taken (None where it was).
        frame_tasks: the :class:`FrameTask` s among ``tasks``, in order (the targets of
            :meth:`solve_twists`).

    Raises:
        InputError: bad dt, damping, solver or terms (a frame that the robot lacks, a
            weight of the wrong length).
    """

    def __init__(
        self,
        robot: Robot,
        tasks: Sequence[Task],
        limits: Sequence[Limit] = (),
        *,
        dt: float = 0.01,
        solver: str = AUTO,
        damping: float = 1e-12,
    ) -> None:
        if not isinstance(dt, int | float) or not math.isfinite(dt) or not dt > 0:
            raise InputError(f"dt must be a finite number > 0 [s], got {dt!r}")
        if not isinstance(damping, int | float) or not math.isfinite(damping) or damping < 0:
            raise InputError(f"damping must be a finite number >= 0, got {damping!r}")
        self.solver = _check_solver(solver)
        tasks = list(tasks)
        limits = list(limits)
        for t in tasks:
            if not isinstance(t, Task):
                raise InputError(f"tasks must be Task instances, got {type(t).__name__}")
        for lim in limits:
            if not isinstance(lim, Limit):
                raise InputError(f"limits must be Limit instances, got {type(lim).__name__}")
        self.robot = robot
        self.tasks: tuple[Task, ...] = tuple(tasks)
        self.limits: tuple[Limit, ...] = tuple(limits)
        self.dt = float(dt)
        self.damping = float(damping)
        frames = [f for t in tasks for f in t.frames] + [f for lim in limits for f in lim.frames]
        self.frames: tuple[str, ...] = tuple(dict.fromkeys(frames))
        _select(robot, list(self.frames))  # InputError naming a frame the robot lacks
        for t in tasks:
            if isinstance(t, DampingTask | PostureTask) and t.weight.ndim == 1 \
                    and t.weight.shape[0] != robot.n:  # fmt: skip
                what = "damping task" if isinstance(t, DampingTask) else "posture task"
                raise InputError(f"{what}: {t.weight.shape[0]} weights for {robot.n} joints")
            if isinstance(t, PostureTask) and t.n != robot.n:
                raise InputError(f"a posture task of {t.n} joints in a step of robot "
                                 f"{robot.name!r} ({robot.n} joints)")  # fmt: skip
            if isinstance(t, JointTask) and not t.joint < robot.n:
                raise InputError(f"a joint task on joint {t.joint} in a step of robot "
                                 f"{robot.name!r} ({robot.n} joints)")  # fmt: skip
        for lim in limits:
            size = getattr(lim, "lower", getattr(lim, "limits", getattr(lim, "a_max", None)))
            if isinstance(size, np.ndarray) and size.shape != (robot.n,):
                raise InputError(f"{type(lim).__name__} of {size.shape[0]} joints in a step "
                                 f"of robot {robot.name!r} ({robot.n} joints)")  # fmt: skip
        reason = None
        if self.solver not in (AUTO, COMPILED):
            reason = f"the solver {self.solver!r} was asked for"
        elif self.damping <= 0:
            reason = "damping is 0 (the compiled path needs H positive definite)"
        else:
            terms: list[Task | Limit] = [*tasks, *limits]
            reason = next((r for r in map(_no_compiled_form, terms) if r is not None), None)
        if reason is not None and self.solver == COMPILED:
            raise InputError(f"no compiled path for this step: {reason}")
        self.reason: str | None = reason
        self.compiled: bool = reason is None
        self._backend = "daqp" if self.solver in (AUTO, COMPILED) else self.solver
        self.frame_tasks: tuple[FrameTask, ...] = tuple(
            t for t in tasks if isinstance(t, FrameTask)
        )
        k = len(self.frame_tasks)
        self._poses_shape = (k, 4, 4)  # solve_twists' shapes, built once
        self._twists_shape = (k, 6)
        self._n: int = robot.n
        # q_dot_prev's default (from rest): private, and read only by the kernels; left
        # writeable, so that it has the type of a user's q_dot_prev (one compiled
        # signature, and the dispatcher's quicker writeable-array check each step)
        self._zeros = np.zeros(robot.n)
        if self.compiled:
            self._pack()

    def __getstate__(self) -> dict[str, Any]:
        """The solver's state without its compiled entry points (made again on unpickling)."""
        state = self.__dict__.copy()
        state.pop("_rest", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """An unpickled solver packs its buffers again from its (unpickled) tasks, so
        that their later targets are written into its own records, not into nothing."""
        self.__dict__.update(state)
        self.__dict__.setdefault("_n", self.robot.n)  # a solver pickled before _n
        k = len(self.frame_tasks)  # ... or before solve_twists' shapes
        self.__dict__.setdefault("_poses_shape", (k, 4, 4))
        self.__dict__.setdefault("_twists_shape", (k, 6))
        if self.compiled:
            self._pack()

    # -- the compiled path's buffers -------------------------------------------------

    def _pack(self) -> None:
        robot = self.robot
        n = robot.n
        t = robot.tree
        slot = {nm: k for k, nm in enumerate(self.frames)}
        sel = _select(robot, list(self.frames)) if self.frames else np.empty(0, np.int64)
        m = int(sel.shape[0])
        # (kind, record layout, term-row ints, record floats, task bound to its target)
        records: list[tuple[int, Layout, dict[str, Any], dict[str, Any], Any]] = []
        stacks: dict[int, np.ndarray] = {}  # record index -> its STACK ints
        for task in self.tasks:
            if isinstance(task, FrameTask):
                rows = np.zeros(6, dtype=np.int64)
                rows[: task.rows.shape[0]] = task.rows
                weight = np.zeros(6)
                weight[: task.rows.shape[0]] = task._w
                ints = {"frame": slot[task.frame], "rows": task.rows.shape[0], "row": rows,
                        "relative": -1 if task.relative_to is None else slot[task.relative_to]}  # fmt: skip
                floats = {"scale": task.gain / self.dt, "target": task.target, "weight": weight}
                records.append((L.KIND_FRAME, L.FRAME_RECORD, ints, floats, task))
            elif isinstance(task, PostureTask):
                floats = {"scale": task.gain / self.dt, "weight": task._w, "target": task.target}
                records.append((L.KIND_DIAGONAL, L.DIAGONAL_RECORD, {}, floats, task))
            elif isinstance(task, DampingTask):
                w = np.broadcast_to(task.weight, (n,))
                floats = {"scale": 0.0, "weight": w, "target": np.zeros(n)}
                records.append((L.KIND_DIAGONAL, L.DIAGONAL_RECORD, {}, floats, None))
            elif isinstance(task, JointTask):
                floats = {"scale": task.gain / self.dt, "weight": float(task.weight),
                          "target": task.target}  # fmt: skip
                records.append((L.KIND_JOINT, L.JOINT_RECORD, {"frame": task.joint}, floats,
                                task))  # fmt: skip
            elif isinstance(task, ManipulabilityTask):
                st = parse_stack(robot, list(task.stack))
                kf, kr = len(st.names), int(st.comp.shape[0])
                stacks[len(records)] = L.STACK.pack(
                    kf, kr, frames=kf, rows=kr, slots=[slot[nm] for nm in st.names],
                    fjoint=t.fjoint[st.sel], slot=st.slot, comp=st.comp,
                )  # fmt: skip
                floats = {"weight": task.k, "log": 1.0 if task.log else 0.0}
                records.append((L.KIND_MANIPULABILITY, L.MANIPULABILITY_RECORD, {}, floats,
                                None))  # fmt: skip
        for lim in self.limits:
            if isinstance(lim, JointPositionLimit):
                floats = {"influence": lim.influence, "stop": lim.stop, "gain": lim.gain,
                          "lower": lim.lower, "upper": lim.upper}  # fmt: skip
                records.append((L.KIND_DAMPER, L.DAMPER_RECORD, {}, floats, None))
            elif isinstance(lim, VelocityLimit):
                floats = {"lo": -lim.limits, "hi": lim.limits}
                records.append((L.KIND_VELOCITY, L.VELOCITY_RECORD, {}, floats, None))
            elif isinstance(lim, AccelerationLimit):
                floats = {"step": lim.a_max * self.dt}
                records.append((L.KIND_ACCELERATION, L.RATE_RECORD, {}, floats, None))
        head_f = L.IK_FLOATS.size(n, m)
        head_i = L.IK_INTS.size(n, m)
        tsize = L.TERM.size(n, m)
        sizes = [lay.size(n, m) for _, lay, _, _, _ in records]
        kt = len(self.frame_tasks)
        targets_at = head_f + sum(sizes)  # the twist targets (kt, 4, 4) close it
        f_size = targets_at + 16 * kt  # (the float buffer's size)
        data = head_i + tsize * len(records)  # the terms' own ints start here
        offsets_at = data + sum(a.shape[0] for a in stacks.values())
        fb = np.zeros(f_size)
        ib = np.zeros(offsets_at + kt, dtype=np.int64)
        fb[:head_f] = L.IK_FLOATS.pack(
            n, m, damping=self.damping, dt=self.dt, origins=t.origins,
            axes=t.axes, foffset=t.foffset[sel],
        )  # fmt: skip
        ib[:head_i] = L.IK_INTS.pack(
            n, m, n=n, m=m, terms=len(records), frame_tasks=kt, offsets_at=offsets_at,
            targets_at=targets_at, parent=t.parent, types=t.types, fjoint=t.fjoint[sel],
            sel=np.arange(m, dtype=np.int64),
        )  # fmt: skip
        self._views: list[np.ndarray] = []  # the targets' views (held here, weakly by tasks)
        offsets: list[int] = []
        o = head_f
        for k, ((kind, lay, ints, values, task), size) in enumerate(zip(records, sizes,
                                                                        strict=True)):  # fmt: skip
            row: dict[str, Any] = {"kind": kind, "record": o, "relative": -1, "data": -1, **ints}
            if k in stacks:
                row["data"] = data
                ib[data : data + stacks[k].shape[0]] = stacks[k]
                data += stacks[k].shape[0]
            ib[head_i + k * tsize : head_i + (k + 1) * tsize] = L.TERM.pack(n, m, **row)
            fb[o : o + size] = lay.pack(n, m, **values)
            if isinstance(task, FrameTask):  # where solve_twists writes its target
                offsets.append(o + lay.field("target").slice(n, m).start)
            if task is not None:  # the task writes later targets into its record
                view = lay.view(fb[o : o + size], "target", n, m)
                self._views.append(view)
                task._bind_target(view)
            o += size
        self._floats = fb
        self._ints = ib
        self._warm = L.IK_INTS.field("qp_warm").slice(n, m)  # the QP's next start
        ib[offsets_at : offsets_at + kt] = offsets
        self._target_offsets = ib[offsets_at : offsets_at + kt]
        # solve_twists' targets: the kernel writes them here (in the buffer); the tasks
        # read them through read-only views (their ``target``) once a solve_twists has
        # set them
        self._twist_buf = fb[targets_at:f_size].reshape(kt, 4, 4)
        for h, task in enumerate(self.frame_tasks):
            self._twist_buf[h] = task.target
        self._twist_views = tuple(self._twist_buf[h] for h in range(kt))
        for v in self._twist_views:
            v.setflags(write=False)
        self._bound_at = -1  # FrameTask.retargets when the tasks last read these views
        # the step from rest (no q_dot_prev), called without numba's type dispatch: its
        # q is checked to be a C-contiguous float64 vector first (solve)
        # (entry point, float buffer, int buffer, the q_dot field where it solves)
        self._rest = (_entry(K.ik_step_rest, self._zeros, fb, ib), fb, ib,
                      L.IK_FLOATS.view(fb, "q_dot", n, m))  # fmt: skip

    # -- a step ------------------------------------------------------------------------

    def solve(self, q: npt.ArrayLike, qdot_prev: npt.ArrayLike | None = None) -> np.ndarray:
        """The joint rates q_dot (n,) [rad/s or m/s] of one step at q (n,) [rad or m].

        ``qdot_prev`` (n,) is the previous step's q_dot (default zeros: from rest), read
        by an :class:`AccelerationLimit`. The QP is the one of :func:`.solve.solve_ik`.

        Raises:
            ShapeError: q or qdot_prev of the wrong length (compiled path).
            InputError: q or qdot_prev not finite, or of the wrong length.
            NumericalError: the limits cross (the message names the joint and the
                limits), or the QP is infeasible or not finite.
        """
        # the per-step path (a user's loop calls it every step, so its Python is part of
        # the step's time): identity tests of the type and dtype, n read from the
        # instance, the kernel bound at import
        if qdot_prev is None and self.compiled:
            qa = q if type(q) is np.ndarray and q.dtype is _F8 else np.asarray(q, float)
            if qa.ndim != 1:  # the kernel is compiled for vectors only (and its entry
                raise ShapeError("q dimensions", qa.ndim, 1)  # point checks no rank)
            # K.ik_step_rest: q_dot_prev = 0 (from rest) said by the kernel, not passed,
            # and q_dot solved in the float buffer: a copy of it returned (a new array
            # each step: a q_dot the caller keeps stays)
            step, fb, ib, out = self._rest  # one attribute lookup for the four
            status = step(qa, fb, ib)
            if not status:  # K.OK
                return out.copy()
            if status == K.STRIDED:  # the entry point reads contiguous entries only
                return self.solve(np.ascontiguousarray(qa))
            self._solve_qp(qa, None)  # the library path words the error
            raise NumericalError(f"robot {self.robot.name!r}: the compiled step failed "
                                 f"(status {status}) where the QP library did not")  # fmt: skip
        if not self.compiled:
            return self._solve_qp(q, qdot_prev)
        qa = q if type(q) is np.ndarray and q.dtype is _F8 else np.asarray(q, float)
        qd = qdot_prev if type(qdot_prev) is np.ndarray and qdot_prev.dtype is _F8 \
            else np.asarray(qdot_prev, dtype=float)  # fmt: skip
        if qa.ndim != 1 or qd.ndim != 1:
            raise ShapeError("q and q_dot_prev dimensions", f"{qa.ndim} and {qd.ndim}",
                             "1 and 1")  # fmt: skip
        x = np.empty(self._n)  # a new array each step: a q_dot the caller keeps stays
        status = _ik_step(qa, qd, self._floats, self._ints, x)
        if status:  # not K.OK (0)
            # the library path words the error (the joint, the limits, the bad input)
            self._solve_qp(qa, qd)
            raise NumericalError(f"robot {self.robot.name!r}: the compiled step failed "
                                 f"(status {status}) where the QP library did not")  # fmt: skip
        return x

    def reset(self) -> None:
        """Forget the active sets of the previous step: the next step's box QP starts
        with every joint free, as a new solver's first step does (compiled path; no
        effect on the library path, which keeps no state)."""
        if self.compiled:
            self._ints[self._warm] = 0

    def solve_twists(
        self,
        q: npt.ArrayLike,
        poses: npt.ArrayLike,
        twists: npt.ArrayLike,
        qdot_prev: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        """Set each frame task's target to T*_h = [p_h + dt v_h, exp(dt omega_h) R_h] and
        solve, in one compiled call on the compiled path (the targets
        (:func:`.kernels.twist_targets`), their checks and :func:`.kernels.ik_step`): the
        same q_dot, to the last bit, as ``set_target`` of those targets then :meth:`solve`.

        ``poses`` (k, 4, 4) are the k frame tasks' frames' world poses at q (as the
        caller computed them; in ``relative_to``'s frame for a relative task) and
        ``twists`` (k, 6) the twists [v; omega] [m/s; rad/s] in the same axes to command: for a world-axes frame task of gain alpha on the full
        pose, the error at q is then -dt [v; omega] and the task commands alpha [v; omega]
        (the servo of the reaching protocol, :mod:`redundancy.reaching.two_hands`).

        The tasks' ``target`` then read this solver's targets through read-only views
        that the next ``solve_twists`` updates in place (copy one to keep it); another
        solver that holds the same tasks keeps its old targets (``set_target`` writes
        into every solver).

        Raises:
            InputError: ``poses`` not (k, 4, 4) or ``twists`` not (k, 6), or a target not
                a finite pose with a rotation (a twist or pose not finite; no target is
                then set).
            ShapeError, NumericalError: as :meth:`solve`.
        """
        P = poses if type(poses) is np.ndarray and poses.dtype is _F8 \
            else np.asarray(poses, dtype=float)  # fmt: skip
        V = twists if type(twists) is np.ndarray and twists.dtype is _F8 \
            else np.asarray(twists, dtype=float)  # fmt: skip
        k = len(self.frame_tasks)
        if P.shape != self._poses_shape:  # (k, 4, 4), made once
            raise InputError(f"poses: one (4, 4) pose for each of the {k} frame tasks, "
                             f"shape ({k}, 4, 4); got shape {P.shape}")  # fmt: skip
        if V.shape != self._twists_shape:  # (k, 6)
            raise InputError(f"twists: a [v; omega] for each of the {k} frame tasks, shape "
                             f"({k}, 6); got shape {V.shape}")  # fmt: skip
        if not self.compiled:
            Tn = np.empty((k, 4, 4))
            K.twist_targets(np.ascontiguousarray(P), np.ascontiguousarray(V), self.dt, Tn)
            self._check_targets(Tn)
            for task, Th in zip(self.frame_tasks, Tn, strict=True):
                task.set_target(Th)
            return self.solve(q, qdot_prev)
        qa = q if type(q) is np.ndarray and q.dtype is _F8 else np.asarray(q, float)
        if qdot_prev is None:
            qd: Any = self._zeros  # a vector
            if qa.ndim != 1:  # the kernel is compiled for vectors only
                raise ShapeError("q dimensions", qa.ndim, 1)
        else:
            qd = qdot_prev if type(qdot_prev) is np.ndarray and qdot_prev.dtype is _F8 \
                else np.asarray(qdot_prev, dtype=float)  # fmt: skip
            if qa.ndim != 1 or qd.ndim != 1:
                raise ShapeError("q and q_dot_prev dimensions", f"{qa.ndim} and {qd.ndim}",
                                 "1 and 1")  # fmt: skip
        x = np.empty(self._n)  # a new array each step: a q_dot the caller keeps stays
        status = _ik_solve_twists(qa, qd, self._floats, self._ints, P, V, x)
        if not status:  # K.OK
            if self._bound_at != FrameTask._retargets:  # a target was set since: bind again
                for task, view in zip(self.frame_tasks, self._twist_views, strict=True):
                    task._target = view  # its record in this solver holds it already
                FrameTask._retargets += 1  # another solver's tasks no longer read its own
                self._bound_at = FrameTask._retargets
            return x
        buf = self._twist_buf
        if status == K.BAD_TARGET:
            bad = buf.copy()
            for h, o in enumerate(self._target_offsets):  # the records kept the old ones
                buf[h] = self._floats[o : o + 16].reshape(4, 4)
            self._check_targets(bad)  # raises, naming the target
        for task, view in zip(self.frame_tasks, self._twist_views, strict=True):
            task._target = view
        FrameTask._retargets += 1
        # the library path words the error (the joint, the limits, the bad input)
        self._solve_qp(qa, None if qdot_prev is None else qd)
        raise NumericalError(f"robot {self.robot.name!r}: the compiled step failed "
                             f"(status {status}) where the QP library did not")  # fmt: skip

    def _check_targets(self, T: np.ndarray) -> None:
        """InputError naming the first of the targets (k, 4, 4) that is not a pose."""
        for h in range(T.shape[0]):
            if not K.pose_defect(np.ascontiguousarray(T[h])) <= 1e-6:
                raise InputError(
                    f"target {h} (frame task of {self.frame_tasks[h].frame!r}) is not a "
                    "finite pose whose rotation is a rotation matrix (R^T R = I to 1e-6, "
                    "det R > 0); no target was set"
                )

    def _solve_qp(self, q: npt.ArrayLike, qdot_prev: npt.ArrayLike | None) -> np.ndarray:
        return self.solve_state(KinematicState(self.robot, q, self.frames, qdot_prev=qdot_prev))

    def solve_state(self, state: KinematicState) -> np.ndarray:
        """The step from a :class:`KinematicState` that holds this solver's frames, by
        qpsolvers (the library path, whatever ``compiled`` says)."""
        import qpsolvers

        robot = self.robot
        qp = build_qp(state, self.tasks, self.limits, self.dt, self.damping)
        x = qpsolvers.solve_qp(qp.H, qp.c, qp.G, qp.h, None, None, qp.lb, qp.ub,
                               solver=self._backend)  # fmt: skip
        if x is None:
            rows = 0 if qp.G is None else qp.G.shape[0]
            raise NumericalError(
                f"robot {robot.name!r}: the step's QP is infeasible (solver {self._backend}): "
                f"its {rows} limit rows conflict with each other or with the joint bounds"
            )
        x = np.asarray(x, dtype=float)
        if x.shape != (robot.n,) or not np.all(np.isfinite(x)):
            raise NumericalError(f"robot {robot.name!r}: the QP solution is not finite")
        return x

    def __repr__(self) -> str:
        path = "compiled" if self.compiled else f"qpsolvers {self._backend} ({self.reason})"
        return (f"IKSolver({self.robot.name!r}, {len(self.tasks)} tasks, "
                f"{len(self.limits)} limits, dt={self.dt:g}: {path})")  # fmt: skip
