"""The scenario registry: name -> :class:`Scenario` (robot, controllers, run function, durations, targets).

Other scenario modules (S2–S4) add themselves by extending :data:`SCENARIOS` here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from . import space


@dataclass(frozen=True)
class Scenario:
    """One closed-loop scenario.

    ``run(controller="qp", duration=None, out=None, progress=True) -> rnsqp.runner.Run``; ``duration``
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


def _space(name: str, robot: str, fn: Callable, description: str) -> Scenario:
    return Scenario(name, robot, space.CONTROLLERS, fn, space.DURATIONS[name], space.QUICK_DURATIONS[name],
                    description, space.TARGETS[name])


SCENARIOS: dict[str, Scenario] = {
    "space-arm7": _space("space-arm7", "space-arm7", space.run_space_arm7,
                         "S1: 7-DOF arm, full spatial RNS (dim 1), reactionless end-effector motion (Eq. 13)"),
    "space-ets7": _space("space-ets7", "space-ets7", space.run_space_ets7,
                         "S1: ETS-VII-class 6-DOF arm, orientation-only RNS (dim 3)"),
    "space-attitude": _space("space-attitude", "space-arm7", space.run_space_attitude,
                             "S1: 1 deg base attitude error removed by Eq. 18 during a null-space motion"),
}
