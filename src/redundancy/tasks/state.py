"""One step's kinematics of a robot, shared by every task and limit of the step.

:class:`KinematicState` runs the compiled tree pass (:mod:`..kinematics.tree_kernels`)
once, for the frames that the step's tasks name, and keeps their world poses and
``LOCAL_WORLD_ALIGNED`` Jacobians (rows ``vx, vy, vz, wx, wy, wz``, world axes). The
manipulability w of a stack of those frames and its gradient are computed on demand
from the same Jacobians, once per stack.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import InputError, NumericalError
from ..kinematics import tree_kernels as TK
from ..kinematics.tree import FrameSpec, _select, parse_stack

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["KinematicState"]


class KinematicState:
    """Poses and Jacobians of named frames of ``robot`` at q, computed once.

    Args:
        robot: a serial chain or a tree.
        q: (n,) joint values [rad or m], in ``robot.joint_names`` order.
        frames: the frame names to compute (duplicates are computed once).
        qdot_prev: (n,) the joint rates commanded at the previous step [rad/s or m/s]
            (default zeros: the robot starts from rest); read by rate limits.

    Raises:
        InputError: bad q or qdot_prev, or a name that is not a frame.
    """

    def __init__(
        self,
        robot: Robot,
        q: npt.ArrayLike,
        frames: Sequence[str] = (),
        *,
        qdot_prev: npt.ArrayLike | None = None,
    ) -> None:
        self.robot = robot
        self.q: np.ndarray = robot.check_q(q, batch=False).copy()
        self.q.setflags(write=False)
        n = robot.n
        if qdot_prev is None:
            qd = np.zeros(n)
        else:
            qd = np.array(qdot_prev, dtype=float).reshape(-1)
            if qd.shape != (n,) or not np.all(np.isfinite(qd)):
                raise InputError(
                    f"qdot_prev must be {n} finite joint rates for robot {robot.name!r}, "
                    f"got shape {np.shape(qdot_prev)}"
                )
        qd.setflags(write=False)
        self.qdot_prev: np.ndarray = qd
        names = tuple(dict.fromkeys(frames))
        self.frames: tuple[str, ...] = names
        self._slot = {nm: k for k, nm in enumerate(names)}
        sel = _select(robot, list(names)) if names else np.empty(0, dtype=np.int64)
        self._sel = sel
        t = robot.tree
        self.joint_poses = np.empty((t.n, 4, 4))
        self.poses = np.empty((sel.shape[0], 4, 4))
        self.jacobians = np.empty((sel.shape[0], 6, t.n))
        if sel.shape[0]:
            TK.frames_kinematics(self.q, t.parent, t.origins, t.axes, t.types, t.fjoint,
                                 t.foffset, sel, self.joint_poses, self.poses,
                                 self.jacobians)  # fmt: skip
        else:
            TK.tree_forward(self.q, t.parent, t.origins, t.axes, t.types, self.joint_poses)
        for a in (self.joint_poses, self.poses, self.jacobians):
            a.setflags(write=False)
        self._stacks: dict[tuple[object, ...], tuple[float, np.ndarray]] = {}

    @property
    def n(self) -> int:
        """The number of joints."""
        return self.robot.n

    def _index(self, frame: str) -> int:
        k = self._slot.get(frame)
        if k is None:
            raise InputError(
                f"frame {frame!r} was not computed in this state; it holds "
                f"{', '.join(self.frames) or 'no frames'} (a task names its frames in .frames)"
            )
        return k

    def pose(self, frame: str) -> np.ndarray:
        """World pose (4, 4) of ``frame`` (read-only)."""
        return self.poses[self._index(frame)]

    def jacobian(self, frame: str) -> np.ndarray:
        """``LOCAL_WORLD_ALIGNED`` Jacobian (6, n) of ``frame`` (read-only)."""
        return self.jacobians[self._index(frame)]

    def manipulability_and_gradient(self, stack: Sequence[FrameSpec]) -> tuple[float, np.ndarray]:
        """w = sqrt(det(J J^T)) of the stacked task rows and dw/dq (n,), once per stack.

        ``stack`` is a list of frame names or (name, task) pairs, as for
        :func:`~redundancy.stack_manipulability`; every frame must be in this state.

        Raises:
            NumericalError: w or its gradient is not finite.
        """
        key = tuple(stack)
        hit = self._stacks.get(key)
        if hit is not None:
            return hit
        st = parse_stack(self.robot, list(stack))
        slots = np.array([self._index(nm) for nm in st.names], dtype=np.int64)
        J = np.ascontiguousarray(self.jacobians[slots])
        t = self.robot.tree
        grad = np.empty(self.n)
        w = float(TK.stack_w_gradient(J, t.fjoint[st.sel], t.parent, t.types, st.slot, st.comp,
                                      grad))  # fmt: skip
        if not (np.isfinite(w) and np.all(np.isfinite(grad))):
            raise NumericalError(
                f"robot {self.robot.name!r}: w of {', '.join(st.names)} is not finite"
            )
        grad.setflags(write=False)
        self._stacks[key] = (w, grad)
        return w, grad
