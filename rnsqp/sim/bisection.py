"""Bisection over a disturbance's magnitude: the largest push [N] a closed loop survives (S6's push trials).

Each trial is a whole closed-loop run, so a bisection is a long run: with ``progress`` every trial's push
and verdict go to stderr, where :func:`rnsqp.sim.loop.simulate` draws its progress bar.
"""

from __future__ import annotations

import sys
from typing import Callable, TypeVar

__all__ = ["bisect_push"]

T = TypeVar("T")


def bisect_push(trial: Callable[[float], T], hi: float, iters: int, label: str = "",
                progress: bool = False) -> tuple[float, float, list[T]]:
    """Bisection over the push magnitude [N] in [0, ``hi``]: (largest survived, smallest fallen, the trials).

    ``trial(P)`` runs one push of ``P`` [N] and returns an outcome with ``.survived``; the pushes tried are
    the midpoints, ``iters`` of them (resolution ``hi / 2**iters``). ``label`` names the bisection in the
    progress lines.
    """
    lo, trials = 0.0, []
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        oc = trial(mid)
        trials.append(oc)
        if progress:
            sys.stderr.write(f"  {label}: push {mid:.3f} N -> {'survived' if oc.survived else 'fell'}\n")
            sys.stderr.flush()
        lo, hi = (mid, hi) if oc.survived else (lo, mid)
    return lo, hi, trials
