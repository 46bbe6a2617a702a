"""Bisection over a disturbance's magnitude: the largest push [N] a closed loop survives (S6's push trials).

The search runs on the grid ``P_j = hi * j / 2**iters`` (j = 0 .. 2**iters; P = 0 counts as survived and
P = hi as fallen without a trial). Each *round* tries up to ``width`` grid pushes inside the current bracket,
evenly spaced, all at once on a :class:`TrialRunner` (one process, or the worker processes of ``rnsqp
sweep``'s executor: jobs/sweep.py), and keeps the bracket (largest push survived, the next push tried above
it). With ``width`` 1 that is the plain bisection (the midpoints, ``iters`` rounds); with ``width`` k each
round cuts the bracket ~k + 1 times (2 workers: 4 rounds of 2 instead of 6 rounds of 1 on a 2**6 grid). Both
end on a bracket one grid step wide (``hi / 2**iters``, the resolution), so when survival is monotone in the
push the bracket is the same whatever the width. Each trial is a whole closed-loop run, so a search is a long
run: with ``progress`` every round's pushes, their verdicts and the new bracket go to stderr.
"""

from __future__ import annotations

import sys
from typing import Callable, Protocol, Sequence, TypeVar

__all__ = ["TrialRunner", "InProcess", "bisect_push", "grid_candidates"]

T = TypeVar("T")


class TrialRunner(Protocol):
    """Runs independent trials, up to ``width`` at once; ``map(trial, pushes)``: the outcomes, in order.

    A runner that uses other processes needs ``trial`` picklable (a module-level function, a ``partial`` of one
    or a bound method of a picklable object)."""

    width: int

    def map(self, trial: Callable[[float], T], pushes: Sequence[float]) -> list[T]: ...


class InProcess:
    """The trials one after the other in this process (``width`` 1)."""

    width = 1

    def map(self, trial: Callable[[float], T], pushes: Sequence[float]) -> list[T]:
        return [trial(p) for p in pushes]


def grid_candidates(a: int, b: int, k: int) -> list[int]:
    """Up to ``k`` grid indices strictly inside ``(a, b)``, evenly spaced (``k`` 1: the midpoint)."""
    if b - a <= 1:
        return []
    if b - a - 1 <= k:
        return list(range(a + 1, b))
    return sorted({a + (i * (b - a) + (k + 1) // 2) // (k + 1) for i in range(1, k + 1)})


def bisect_push(trial: Callable[[float], T], hi: float, iters: int, label: str = "", progress: bool = False,
                runner: TrialRunner | None = None) -> tuple[float, float, list[T]]:
    """The search over the push magnitude [N] in [0, ``hi``]: (largest survived, smallest fallen, the trials).

    ``trial(P)`` runs one push of ``P`` [N] and returns an outcome with ``.survived``; the pushes tried are grid
    points ``hi * j / 2**iters`` (resolution ``hi / 2**iters``), ``runner.width`` per round (default
    :class:`InProcess`: one, the plain bisection's midpoints). The trials are returned round by round, each
    round's in increasing push. ``label`` names the search in the progress lines.
    """
    if iters < 1 or not hi > 0:
        raise ValueError(f"bisect_push {label!r}: needs iters >= 1 and hi > 0 N, got iters={iters}, hi={hi}")
    runner = runner or InProcess()
    width = max(1, int(runner.width))
    n = 2 ** iters
    a, b, trials, rnd = 0, n, [], 0
    while b - a > 1:
        rnd += 1
        idx = grid_candidates(a, b, width)
        pushes = [hi * j / n for j in idx]
        outcomes = runner.map(trial, pushes)
        if len(outcomes) != len(pushes):
            raise RuntimeError(f"bisect_push {label!r}: the runner returned {len(outcomes)} outcomes for "
                               f"{len(pushes)} pushes")
        trials.extend(outcomes)
        survived = [j for j, oc in zip(idx, outcomes) if oc.survived]
        if survived:  # the largest survived, and the next push tried above it (or the old upper end)
            a = max(survived)
        b = min([j for j in idx if j > a] + [b])
        if progress:
            verdicts = ", ".join(f"{p:.3f} N {'survived' if oc.survived else 'fell'}" for p, oc in zip(pushes, outcomes))
            sys.stderr.write(f"  {label}: round {rnd}: {verdicts} -> [{hi * a / n:.3f}, {hi * b / n:.3f}] N\n")
            sys.stderr.flush()
    return hi * a / n, hi * b / n, trials
