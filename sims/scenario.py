"""What a scenario is: robot, controllers, run function, durations, targets."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable


@dataclass(frozen=True)
class Scenario:
    """One closed-loop scenario.

    ``run(controller="qp", duration=None, out=None, progress=True) -> rnsqp.sim.record.Run``; ``duration``
    None is the full-length run (``duration_s``), ``quick_duration_s`` is used by ``rnsqp report --quick``.
    ``targets``: metric key -> the issue's target as text (for the report table).
    """

    name: str
    robot: str
    controllers: tuple[str, ...]
    run: Callable
    duration_s: float
    quick_duration_s: float
    description: str = ""
    targets: dict = field(default_factory=dict)
