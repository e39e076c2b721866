"""The task: which end-effector motion components form the manipulation vector r.

Yoshikawa describes a class of tasks by m variables r = f(q) (eq. 2.1). Here a
task picks m of the six components of the tool's spatial velocity, in the base
frame: linear ``x, y, z`` [m/s] and angular ``rx, ry, rz`` [rad/s]. The task's
rows select those rows of the 6 x n geometric Jacobian.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import InputError

__all__ = ["COMPONENTS", "Task"]

COMPONENTS: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")
"""The six components, in the order of the Jacobian's rows."""

_ALIASES: dict[str, tuple[str, ...]] = {
    "planar": ("x", "y"),
    "position": ("x", "y", "z"),
    "orientation": ("rx", "ry", "rz"),
    "pose": COMPONENTS,
}
_ALIAS_SYNONYMS = {"6d": "pose", "full": "pose", "xyz": "position", "xy": "planar"}


@dataclass(frozen=True)
class Task:
    """A subset of the six end-effector motion components, in canonical order.

    Build one with :meth:`parse` (``"planar"``, ``"position"``, ``"pose"``,
    ``"orientation"`` or a comma list such as ``"x,z,rz"``) or from a tuple of
    component names.
    """

    components: tuple[str, ...]

    def __post_init__(self) -> None:
        comps = tuple(self.components)
        if not comps:
            raise InputError("a task needs at least one component; valid: " + ", ".join(COMPONENTS))
        unknown = [c for c in comps if c not in COMPONENTS]
        if unknown:
            raise InputError(
                f"unknown task component(s) {', '.join(map(repr, unknown))}; "
                f"valid: {', '.join(COMPONENTS)} or one of {', '.join(_ALIASES)}"
            )
        if len(set(comps)) != len(comps):
            raise InputError(f"task components repeat: {', '.join(comps)}")
        object.__setattr__(self, "components", tuple(c for c in COMPONENTS if c in comps))

    @classmethod
    def parse(cls, text: str | Task | tuple[str, ...]) -> Task:
        """A task from a name (``planar``, ``position``, ``pose``...) or ``"x,y,rz"``."""
        if isinstance(text, Task):
            return text
        if isinstance(text, tuple):
            return cls(text)
        key = text.strip().lower()
        key = _ALIAS_SYNONYMS.get(key, key)
        if key in _ALIASES:
            return cls(_ALIASES[key])
        return cls(tuple(part.strip() for part in key.split(",") if part.strip()))

    @property
    def rows(self) -> tuple[int, ...]:
        """Indices of the task's rows in the 6-row geometric Jacobian."""
        return tuple(COMPONENTS.index(c) for c in self.components)

    @property
    def m(self) -> int:
        """Dimension m of the manipulation vector."""
        return len(self.components)

    @property
    def is_position_only(self) -> bool:
        """True when every component is linear, so r = f(q) is a point's coordinates."""
        return all(c in ("x", "y", "z") for c in self.components)

    @property
    def name(self) -> str:
        """The alias when there is one (``planar``, ``position``, ``pose``), else ``x,y,...``."""
        for alias, comps in _ALIASES.items():
            if comps == self.components:
                return alias
        return ",".join(self.components)

    def __str__(self) -> str:
        return self.name
