"""Stacks of tasks: strict priority between levels (``/``), weighted sum within a level (``+``).

    stack = Reactionless(p) / (EndLinkMotion("tool", ...) + 0.1 * Posture(...)) / Posture(...)

reads as: level 1 before level 2 before level 3; inside level 2 a weighted sum.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable


@runtime_checkable
class StackTask(Protocol):
    """What a stack holds: a task with a name, a weight and rows (:class:`rnsqp.task.Task` is one; rnsqp.task
    imports this module, not the other way round)."""

    name: str
    weight: float

    def rows(self, ctx): ...


@dataclass
class Level:
    """Tasks solved together, each weighted by its ``weight``."""

    tasks: list[StackTask] = field(default_factory=list)

    def __add__(self, other) -> "Level":
        if isinstance(other, Level):
            return Level(self.tasks + other.tasks)
        if isinstance(other, StackTask):
            return Level(self.tasks + [other])
        return NotImplemented

    def __truediv__(self, other) -> "Stack":
        return Stack([self]) / other

    @property
    def names(self) -> list[str]:
        return [t.name for t in self.tasks]


@dataclass
class Stack:
    """An ordered list of levels; level 0 has the highest priority."""

    levels: list[Level] = field(default_factory=list)

    def __truediv__(self, other) -> "Stack":
        if isinstance(other, Stack):
            return Stack(self.levels + other.levels)
        if isinstance(other, Level):
            return Stack(self.levels + [other])
        if isinstance(other, StackTask):
            return Stack(self.levels + [Level([other])])
        return NotImplemented

    @property
    def tasks(self) -> list[StackTask]:
        return [t for lvl in self.levels for t in lvl.tasks]

    def check_names(self) -> None:
        names = [t.name for t in self.tasks]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"task names must be unique in a stack; repeated: {', '.join(sorted(dup))}")

    def table(self, rows: dict[str, int] | None = None) -> str:
        """The stack as a table: level, task, kind, weight, rows (if known)."""
        lines = [f"{'level':<6} {'task':<28} {'kind':<24} {'weight':>8} {'rows':>5}"]
        for i, lvl in enumerate(self.levels, start=1):
            for t in lvl.tasks:
                r = "" if rows is None else str(rows.get(t.name, ""))
                lines.append(f"{i:<6} {t.name:<28} {type(t).__name__:<24} {t.weight:8.3g} {r:>5}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table(getattr(self, "_rows", None))


def as_stack(x) -> Stack:
    if isinstance(x, Stack):
        return x
    if isinstance(x, Level):
        return Stack([x])
    if isinstance(x, StackTask):
        return Stack([Level([x])])
    raise TypeError(f"cannot make a stack of {type(x).__name__}")
