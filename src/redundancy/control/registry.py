"""The one registry of control laws by name.

The command line (``simulate``, ``reach``, ``benchmark``, ``view``), the
scenarios, the viewer and the reaching benchmark all build their laws here::

    ctrl = make_controller("qp-manipulability", robot)
    for name, spec in LAWS.items():
        print(name, spec.description)

Each entry's definition is a composition of tasks and limits
(:mod:`redundancy.control.compositions`): :meth:`LawSpec.make` builds the composition
and makes the law, the compiled fast path, from its fields, so that a law cannot
drift from its composition; the controller holds it as ``.composition``, and
:func:`compose` gives it alone. An alias (the benchmark's ``rrmc`` and ``park``) is the
target law's own entry with preset options, not a copy.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..robot import Robot
from .base import Controller, Damping, RateLimit
from .compositions import (
    Composition,
    LawMaker,
    lookahead_composition,
    mmc_composition,
    null_space_composition,
    qp_composition,
    tasks_composition,
)
from .criteria import (
    Clearance,
    Criterion,
    DynamicManipulability,
    JointLimits,
    Manipulability,
    ReferencePosture,
)
from .mmc import MMCParameters
from .planner import LookaheadParameters
from .qp import QPParameters
from .tasks_law import TasksParameters

__all__ = [
    "CONTROLLERS",
    "LAWS",
    "LawOptions",
    "LawSpec",
    "compose",
    "law_names",
    "make_controller",
    "register",
    "unregister",
]


@dataclass(frozen=True)
class LawOptions:
    """Everything a law may be built with; each law reads the options it uses.

    Attributes:
        k1: gain of the null-space term (None: the law's default).
        feedback: H1 of (6.4), one value or one per task component.
        damping: damped least squares near a singularity.
        rate_limit: the paper's limit on k1 (section 4).
        q_ref, h2: taught posture and weights of the reference-posture criterion (6.1).
        obstacles: obstacles (clearance criterion, QP constraints).
        influence: influence distance of the clearance criterion [m].
        qp: gains of the QP laws (None: the law's defaults).
        clearance_mode: the links' shapes for the clearance the law keeps:
            ``"capsules"`` (the default, alias ``"fast"``: the enclosing capsules, compiled,
            never above the exact clearance) or ``"exact"`` (the links' URDF primitives
            and mesh hulls through coal); read by the laws that use clearance (the
            clearance criterion, the QP laws' obstacle rows), refused by the others.
    """

    k1: float | None = None
    feedback: float | npt.ArrayLike | None = None
    damping: Damping | None = None
    rate_limit: RateLimit | None = None
    q_ref: npt.ArrayLike | None = None
    h2: float | npt.ArrayLike = 1.0
    obstacles: Sequence[Any] = ()
    influence: float = 0.2
    qp: QPParameters | None = None
    clearance_mode: str = "capsules"


Builder = Callable[[Robot, LawOptions], Composition]
"""(robot, options) -> the law's composition: a registry entry's definition."""

TUNING = frozenset({"k1", "feedback", "damping", "rate_limit", "influence", "qp", "clearance_mode"})
"""The options that tune a law (the others, the taught posture q_ref with its weights h2 and
the obstacles, describe the situation)."""
_DEFAULTS = LawOptions()


def _is_set(opts: LawOptions, name: str) -> bool:
    """Whether the option differs from its default."""
    value, default = getattr(opts, name), getattr(_DEFAULTS, name)
    if default is None:
        return value is not None
    if name == "clearance_mode":  # a name: "fast" is the default's other name
        from ..geometry.clearance import check_mode

        return check_mode(value) != default
    try:
        return bool(np.any(np.asarray(value, dtype=float) != default))
    except (TypeError, ValueError):
        return True


@dataclass(frozen=True)
class LawSpec:
    """A law in the registry, defined by its composition of tasks and limits.

    Attributes:
        name: the registry name.
        description: one line: what the law is (with the paper's equation number).
        compose: (robot, options) -> the law written as tasks and limits
            (:class:`~redundancy.control.compositions.Composition`): the definition, from
            which :meth:`make` makes the compiled law
            (:meth:`~redundancy.control.compositions.Composition.law`).
        published: True for a published law run as published (not tuned here).
        presets: options the entry fixes (an alias's k1, say), applied before the caller's.
        alias_of: for an alias, the name of the entry it presets.
        options: the tuning options of :data:`TUNING` the law reads (None: all of them);
            the situation's ``q_ref``, ``h2`` and ``obstacles`` may always be given.
        maker: what makes the compiled law from the composition
            (:data:`~redundancy.control.compositions.LawMaker`, e.g. a user's own
            Controller class taking the composition); None: the composition's own
            (:attr:`~redundancy.control.compositions.Composition.maker`, or the project's
            law for its fields). The entry's compositions carry it, so that
            ``compose(name, robot).law()`` makes the same law as :meth:`make`.
    """

    name: str
    description: str
    compose: Builder
    published: bool = False
    presets: Mapping[str, Any] = field(default_factory=dict)
    alias_of: str | None = None
    options: frozenset[str] | None = None
    maker: LawMaker | None = None

    def takes(self, option: str) -> bool:
        """Whether the law reads ``option`` (a :class:`LawOptions` field)."""
        return option not in TUNING or self.options is None or option in self.options

    def _refuse_ignored(self, opts: LawOptions) -> None:
        ignored = [k for k in sorted(TUNING) if not self.takes(k) and _is_set(opts, k)]
        if ignored:
            valid = ", ".join(sorted(self.options or ())) or "none"
            raise InputError(
                f"law {self.name!r} does not take {', '.join(ignored)} (its tuning options: "
                f"{valid})"
            )

    def make(self, robot: Robot, options: LawOptions | None = None) -> Controller:
        """The controller for ``robot``, made from the entry's composition (held as its
        ``.composition``); the entry's presets fill options left unset.

        Raises:
            InputError: a tuning option is set that the law does not read (it would be
                ignored without a word).
        """
        ctrl = self.composition(robot, options).law()
        ctrl.name = self.name
        return ctrl

    def build(self, robot: Robot, options: LawOptions) -> Controller:
        """The law from its composition for ``options`` as given (no presets, no
        refusals: :meth:`make` is the checked call)."""
        return self._with_maker(self.compose(robot, options)).law()

    def _with_maker(self, comp: Composition) -> Composition:
        """``comp`` carrying the entry's :attr:`maker` (unchanged without one)."""
        return comp if self.maker is None else comp.with_maker(self.maker)

    def _preset(self, opts: LawOptions) -> LawOptions:
        """``opts`` with the entry's presets filling the options left unset."""
        unset = {k: v for k, v in self.presets.items() if getattr(opts, k) is None}
        return replace(opts, **unset)

    def composition(self, robot: Robot, options: LawOptions | None = None) -> Composition:
        """The law as tasks and limits, with the entry's presets as in :meth:`make`.

        Raises:
            InputError: a tuning option is set that the law does not read, or options the
                law cannot take.
        """
        opts = options if options is not None else LawOptions()
        self._refuse_ignored(opts)
        return self._with_maker(self.compose(robot, self._preset(opts)))


_LAWS: dict[str, LawSpec] = {}
LAWS: Mapping[str, LawSpec] = MappingProxyType(_LAWS)
"""Every registered law by name (read-only; add with :func:`register`)."""


def register(spec: LawSpec) -> LawSpec:
    """Add a law to the registry (its name must be new).

    Raises:
        InputError: the name is taken, or it is not lower case without spaces around it
            (:func:`make_controller` looks names up that way).
    """
    if spec.name in _LAWS:
        raise InputError(f"a law named {spec.name!r} is already registered")
    if spec.name != spec.name.strip().lower() or not spec.name:
        raise InputError(f"a law's name is lower case without spaces around it, got "
                         f"{spec.name!r}")  # fmt: skip
    _LAWS[spec.name] = spec
    return spec


def unregister(name: str) -> LawSpec:
    """Remove the law ``name`` from the registry (a law one registered, say in a test)
    and return its entry.

    Raises:
        InputError: no law of that name, or an alias presets it (remove the alias first).
    """
    if name not in _LAWS:
        raise InputError(f"no law named {name!r} is registered; registered: {', '.join(_LAWS)}")
    users = [k for k, s in _LAWS.items() if s.alias_of == name]
    if users:
        raise InputError(f"law {name!r} is preset by the alias(es) {', '.join(users)}: "
                         "unregister them first")  # fmt: skip
    return _LAWS.pop(name)


def alias(
    name: str, target: str, description: str, published: bool = False, **presets: Any
) -> LawSpec:
    """Register ``name`` as ``target``'s builder with ``presets``."""
    spec = _LAWS[target]
    return register(LawSpec(name, description, spec.compose, published,
                            {**spec.presets, **presets}, alias_of=target,
                            options=spec.options, maker=spec.maker))  # fmt: skip


def law_names() -> list[str]:
    """The registered names, in registration order."""
    return list(_LAWS)


def project_law(composition: Composition) -> Controller:
    """The project's compiled law for ``composition``'s fields (what
    :meth:`Composition.law` makes when the composition carries no maker)."""
    from .laws import GradientProjection, PseudoInverse
    from .lookahead import LookaheadQP
    from .mmc import MMC
    from .qp import QPLaw
    from .tasks_law import TasksManipulability

    c = composition
    robot, g = c.robot, c.qp
    if c.method == "nullspace":
        if c.criterion is None:
            return PseudoInverse(robot, feedback=c.feedback, damping=c.damping)
        return GradientProjection(robot, c.criterion, c.k1, feedback=c.feedback,
                                  damping=c.damping, rate_limit=c.rate_limit)  # fmt: skip
    if isinstance(g, MMCParameters):
        return MMC(robot, g)
    if isinstance(g, LookaheadParameters):
        return LookaheadQP(robot, g, planner=c.planner)
    if isinstance(g, TasksParameters):
        return TasksManipulability(robot, g)
    crit = c.criterion if c.criterion is not None else Manipulability()
    return QPLaw(robot, crit, g, feedback=c.feedback, obstacles=c.obstacles,
                 clearance_mode=c.clearance_mode)  # fmt: skip


def _spec(name: str) -> LawSpec:
    """The entry named ``name`` (any case, spaces around it ignored).

    Raises:
        InputError: no such law (the message lists the known ones).
    """
    key = name.strip().lower()
    if key not in _LAWS:
        raise InputError(f"unknown controller {name!r}; known controllers: {', '.join(_LAWS)}")
    return _LAWS[key]


def make_controller(
    name: str,
    robot: Robot,
    *,
    k1: float | None = None,
    feedback: float | npt.ArrayLike | None = None,
    damping: Damping | None = None,
    rate_limit: RateLimit | None = None,
    q_ref: npt.ArrayLike | None = None,
    h2: float | npt.ArrayLike = 1.0,
    obstacles: Sequence[Any] = (),
    influence: float = 0.2,
    qp: QPParameters | None = None,
    clearance_mode: str = "capsules",
) -> Controller:
    """Build the registered law ``name`` for ``robot`` (options: :class:`LawOptions`).

    Raises:
        InputError: unknown name (the message lists the known ones), or an option the
            law needs is missing (a taught posture, obstacles).
    """
    spec = _spec(name)
    opts = LawOptions(k1=k1, feedback=feedback, damping=damping, rate_limit=rate_limit,
                      q_ref=q_ref, h2=h2, obstacles=tuple(obstacles), influence=influence, qp=qp,
                      clearance_mode=clearance_mode)  # fmt: skip
    return spec.make(robot, opts)


def compose(
    name: str,
    robot: Robot,
    *,
    k1: float | None = None,
    feedback: float | npt.ArrayLike | None = None,
    damping: Damping | None = None,
    rate_limit: RateLimit | None = None,
    q_ref: npt.ArrayLike | None = None,
    h2: float | npt.ArrayLike = 1.0,
    obstacles: Sequence[Any] = (),
    influence: float = 0.2,
    qp: QPParameters | None = None,
    clearance_mode: str = "capsules",
) -> Composition:
    """The registered law ``name`` written as tasks and limits, for ``robot`` (options as
    :func:`make_controller`'s); ``compose(...).step(q, pose, velocity, dt)`` gives the
    law's joint rates, ``compose(...).law()`` the compiled law.

    Every registered law has one; ``make_controller`` makes the law from it.

    Raises:
        InputError: unknown name (the message lists the known ones), or options the law
            does not take.
    """
    spec = _spec(name)
    opts = LawOptions(k1=k1, feedback=feedback, damping=damping, rate_limit=rate_limit,
                      q_ref=q_ref, h2=h2, obstacles=tuple(obstacles), influence=influence, qp=qp,
                      clearance_mode=clearance_mode)  # fmt: skip
    return spec.composition(robot, opts)


# -- the laws: each entry's composition -----------------------------------------


def _gradient(criterion: Callable[[Robot, LawOptions], Criterion]) -> Builder:
    """Gradient projection (4.8) with the criterion: the frame task, the criterion below."""

    def build(robot: Robot, o: LawOptions) -> Composition:
        return null_space_composition(robot, criterion(robot, o), 1.0 if o.k1 is None else o.k1,
                                      o.feedback, damping=o.damping, rate_limit=o.rate_limit)  # fmt: skip

    return build


def _pseudoinverse(robot: Robot, o: LawOptions) -> Composition:
    return null_space_composition(robot, None, feedback=o.feedback, damping=o.damping)


def _posture(robot: Robot, o: LawOptions) -> Criterion:
    if o.q_ref is None:
        raise InputError("the reference-posture controller needs a taught posture q_ref")
    return ReferencePosture(o.q_ref, o.h2)


def _clearance(robot: Robot, o: LawOptions) -> Criterion:
    if not o.obstacles:
        raise InputError("the clearance controller needs obstacles (a scenario that has them)")
    return Clearance(o.obstacles, o.influence, o.clearance_mode)


def _dynamic(robot: Robot, o: LawOptions) -> Criterion:
    crit = DynamicManipulability(log=True)
    crit.check(robot)  # a model without inertia: the ModelError now, not at the first step
    return crit


def _dynamic_gradient(robot: Robot, o: LawOptions) -> Composition:
    """Gradient projection on log w_d, damped and rate-limited unless told otherwise.

    Near a kinematic singularity both terms of (4.8) grow without bound: J^+ r_dot* as
    1 / sigma_min, and xi = grad w_d / w_d as well, since w_d vanishes there (the UR5's
    wrist at q5 = 1e-9 rad asked 2e7 rad/s). Damped least squares (:class:`Damping`)
    bounds the first, the paper's rate limit on k1 (:class:`RateLimit`, ||q_dot_0|| <=
    k3 q_dot_H, q_dot_H the smallest joint velocity limit, or 1 rad/s for a model
    without any) the second.
    """
    damping = o.damping if o.damping is not None else Damping()
    rate = o.rate_limit
    if rate is None:
        limited = bool(np.any(np.isfinite(robot.velocity_limits)))
        rate = RateLimit() if limited else RateLimit(qdot_h=1.0)
    return _gradient(_dynamic)(robot, replace(o, damping=damping, rate_limit=rate))


def _qp(criterion: Callable[[Robot, LawOptions], Criterion]) -> Builder:
    """A QP law with the criterion's gradient as its linear cost."""

    def build(robot: Robot, o: LawOptions) -> Composition:
        return qp_composition(robot, o.qp, o.feedback, criterion=criterion(robot, o),
                              obstacles=o.obstacles, clearance_mode=o.clearance_mode)  # fmt: skip

    return build


def _tasks_law(robot: Robot, o: LawOptions) -> Composition:
    return tasks_composition(robot, obstacles=o.obstacles)


_GP = frozenset({"k1", "feedback", "damping", "rate_limit"})  # gradient projection's options
_QP = frozenset({"feedback", "qp", "clearance_mode"})  # the QP laws' options

register(LawSpec("pseudoinverse", "q_dot = J+ r_dot* (5.3)", _pseudoinverse,
                 options=frozenset({"feedback", "damping"})))  # fmt: skip
register(LawSpec(
    "manipulability",
    "gradient projection (4.8) with p = w, the measure of manipulability (5.2)",
    _gradient(lambda r, o: Manipulability()),
    options=_GP,
))  # fmt: skip
register(LawSpec(
    "reference-posture",
    "gradient projection with p = -1/2 (q - q_r)' H2 (q - q_r) (6.1-6.3)",
    _gradient(_posture),
    options=_GP,
))  # fmt: skip
register(LawSpec(
    "joint-limits",
    "gradient projection with the distance from the joint limits (Liegeois 1977)",
    _gradient(lambda r, o: JointLimits()),
    options=_GP,
))  # fmt: skip
register(LawSpec(
    "clearance",
    "gradient projection with the clearance from obstacles (Maciejewski & Klein 1985)",
    _gradient(_clearance),
    options=_GP | {"influence", "clearance_mode"},
))  # fmt: skip
register(LawSpec(
    "qp-manipulability",
    "QP: task weighted 5/sum|e|, w gradient k_w = 5, damping 0.01, joint velocity dampers "
    "within 0.7 rad of a limit, velocity limits, obstacle clearance (control.qp)",
    _qp(lambda r, o: Manipulability()),
    options=_QP,
))  # fmt: skip
register(LawSpec(
    "qp-joint-limits",
    "QP of qp-manipulability with the joint-limit criterion in place of w",
    _qp(lambda r, o: JointLimits()),
    options=_QP,
))  # fmt: skip

register(LawSpec(
    "dynamic-manipulability",
    "gradient projection (4.8) with p = log w_d, w_d = sqrt(det(J (M'M)^-1 J')) the dynamic "
    "manipulability (Yoshikawa 1985), damped near a singularity and with the rate limit on k1 "
    "by default; needs a model with inertia",
    _dynamic_gradient,
    options=_GP,
))  # fmt: skip
register(LawSpec(
    "qp-dynamic-manipulability",
    "QP of qp-manipulability with log w_d, the dynamic manipulability, in place of w "
    "(k_w = 0.1); needs a model with inertia",
    _qp(_dynamic),
    # log w_d's gradient is ~50x w's on the Panda: k_w = 0.1 arrives as often as
    # qp-manipulability on random URDF-Panda reaches (40 of seed 1, checked on seed 2)
    presets={"qp": QPParameters(gradient_gain=0.1)},
    options=_QP,
))  # fmt: skip

# the reaching benchmark's laws (Haviland & Corke 2020), as published
LAMBDA_PARK = 0.01
alias("rrmc", "pseudoinverse", "resolved-rate motion control: q_dot = J+ nu", published=True)
alias("park", "manipulability",
      "Park's law: (4.8) with w and k1 = 1/lambda, lambda = 0.01", published=True,
      k1=1.0 / LAMBDA_PARK)  # fmt: skip
register(LawSpec(
    "mmc",
    "Haviland & Corke's MMC: QP in [q_dot; slack], weights 0.01 I and I/sum|e|, -dw/dq, "
    "J q_dot + slack = nu, dampers within 0.9 rad of a limit (control.mmc, qpsolvers)",
    lambda robot, o: mmc_composition(robot), published=True, options=frozenset(),
))  # fmt: skip
register(LawSpec(
    "qp-lookahead",
    "plans ahead once per goal: looks ahead with a QP law (qp-manipulability, k_w = 10) over "
    "the whole reach; if it would not arrive, plans a goal posture (multi-start IK) and "
    "follows it with a QP (control.lookahead)",
    lambda robot, o: lookahead_composition(robot), options=frozenset(),
))  # fmt: skip


def _park_rate(robot: Robot, o: LawOptions) -> Composition:
    # q_dot_H: the smallest joint velocity limit, 1 rad/s for a model that has none
    limited = bool(np.any(np.isfinite(robot.velocity_limits)))
    rate = o.rate_limit or RateLimit(k3=0.5, qdot_h=None if limited else 1.0)
    return null_space_composition(robot, Manipulability(),
                                  1.0 / LAMBDA_PARK if o.k1 is None else o.k1, o.feedback,
                                  damping=o.damping, rate_limit=rate)  # fmt: skip


register(LawSpec(
    "park-rate-limit",
    "Park's law with the paper's k1 rate limit, k3 = 0.5 (q_dot_H the smallest joint "
    "velocity limit, 1 rad/s without limits)",
    _park_rate,
    options=_GP,
))  # fmt: skip
alias("park-dls", "manipulability", "Park's law with damped least squares near singularities",
      k1=1.0 / LAMBDA_PARK, damping=Damping())  # fmt: skip
register(LawSpec(
    "w-joint-limits", "(4.8) with w + 0.05 x the joint-limit criterion, k1 = 100",
    _gradient(lambda r, o: Manipulability() + 0.05 * JointLimits()),
    presets={"k1": 1.0 / LAMBDA_PARK},
    options=_GP,
))  # fmt: skip


register(LawSpec(
    "tasks-manipulability",
    "tasks composition: the tool's frame task on the servo's nu (weight 1) + manipulability task "
    "(w, k_w = 0.01), damping 1e-4, joint dampers within 0.3 rad, velocity limits; one compiled "
    "IKSolver step (control.tasks_law)",
    _tasks_law, options=frozenset(),
))  # fmt: skip


class _Descriptions(Mapping[str, str]):
    """Name -> one-line description, read live from the registry."""

    def __getitem__(self, name: str) -> str:
        return _LAWS[name].description

    def __iter__(self) -> Iterator[str]:
        return iter(_LAWS)

    def __len__(self) -> int:
        return len(_LAWS)


CONTROLLERS: Mapping[str, str] = _Descriptions()
"""Name -> one-line description of every registered law (a live view of :data:`LAWS`)."""
