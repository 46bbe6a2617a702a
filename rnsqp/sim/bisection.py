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

With a :class:`~rnsqp.sim.trialstore.TrialStore` each trial is saved as it finishes, and a trial the store
already holds (same key, same push) is read back instead of run: an interrupted search, run again on the same
store, walks the same rounds and runs only the trials it had not finished (the progress line marks the others
``(resumed)``). A trial that raises is reported on stderr and run once more; failing twice, it stops the search
with an error naming its push (a bisection cannot skip a push) — the trials finished before stay saved.

:class:`PushTrials` is a scenario's side of it: one closed-loop run at a push (its outcome, or an aborted run:
the fall rule raised :class:`rnsqp.laws.balance.Fell`) and the search over the push with those runs as trials.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, field, is_dataclass
from functools import partial
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol, Sequence, TypeVar

from ..laws.balance import Fell
from .trialstore import TrialStore, code_fingerprint, model_error_key

__all__ = ["TrialRunner", "InProcess", "PushTrials", "bisect_push", "grid_candidates"]

T = TypeVar("T")


class TrialRunner(Protocol):
    """Runs independent trials, up to ``width`` at once; ``map(trial, pushes, done)``: the outcomes, in order.

    ``done(i, outcome)``, when given, is called in this process as each trial ``i`` finishes (so it can be saved
    before the others end). A trial that raises is reported and run once more; failing twice, ``map`` raises
    naming its push. A runner that uses other processes needs ``trial`` picklable (a module-level function, a
    ``partial`` of one or a bound method of a picklable object)."""

    width: int

    def map(self, trial: Callable[[float], T], pushes: Sequence[float],
            done: Callable[[int, T], None] | None = None) -> list[T]: ...


class InProcess:
    """The trials one after the other in this process (``width`` 1)."""

    width = 1

    def map(self, trial: Callable[[float], T], pushes: Sequence[float],
            done: Callable[[int, T], None] | None = None) -> list[T]:
        out = []
        for i, p in enumerate(pushes):
            for attempt in (1, 2):  # a failing trial is run once more
                try:
                    oc = trial(p)
                    break
                except Exception as exc:
                    why = f"{type(exc).__name__}: {exc}"
                    sys.stderr.write(f"trial at push {p:.3f} N failed (attempt {attempt}): {why}\n")
                    if attempt == 2:
                        raise RuntimeError(f"the trial at push {p:.3f} N failed twice: {why}") from exc
            if done is not None:
                done(i, oc)
            out.append(oc)
        return out


def grid_candidates(a: int, b: int, k: int) -> list[int]:
    """Up to ``k`` grid indices strictly inside ``(a, b)``, evenly spaced (``k`` 1: the midpoint)."""
    if b - a <= 1:
        return []
    if b - a - 1 <= k:
        return list(range(a + 1, b))
    return sorted({a + (i * (b - a) + (k + 1) // 2) // (k + 1) for i in range(1, k + 1)})


def bisect_push(trial: Callable[[float], T], hi: float, iters: int, label: str = "", progress: bool = False,
                runner: TrialRunner | None = None, store: TrialStore[T] | None = None) -> tuple[float, float, list[T]]:
    """The search over the push magnitude [N] in [0, ``hi``]: (largest survived, smallest fallen, the trials).

    ``trial(P)`` runs one push of ``P`` [N] and returns an outcome with ``.survived``; the pushes tried are grid
    points ``hi * j / 2**iters`` (resolution ``hi / 2**iters``), ``runner.width`` per round (default
    :class:`InProcess`: one, the plain bisection's midpoints). The trials are returned round by round, each
    round's in increasing push. ``label`` names the search in the progress lines. ``store``: the trials saved
    as they finish, and those it already holds read back instead of run (the search resumes).
    """
    if iters < 1 or not hi > 0:
        raise ValueError(f"bisect_push {label!r}: needs iters >= 1 and hi > 0 N, got iters={iters}, hi={hi}")
    runner = runner or InProcess()
    width = max(1, int(runner.width))
    n = 2 ** iters
    a, b, trials, rnd, n_run = 0, n, [], 0, 0
    while b - a > 1:
        rnd += 1
        idx = grid_candidates(a, b, width)
        pushes = [hi * j / n for j in idx]
        outcomes = [None if store is None else store.get(p) for p in pushes]
        resumed = [oc is not None for oc in outcomes]
        todo = [k for k, oc in enumerate(outcomes) if oc is None]
        if todo:
            batch, saved = [pushes[k] for k in todo], set()

            def save(i: int, oc: T) -> None:  # as each trial finishes
                store.put(batch[i], oc)
                saved.add(i)

            ran = runner.map(trial, batch) if store is None else runner.map(trial, batch, done=save)
            if len(ran) != len(todo):
                raise RuntimeError(f"bisect_push {label!r}: the runner returned {len(ran)} outcomes for "
                                   f"{len(todo)} pushes")
            for i, (k, oc) in enumerate(zip(todo, ran)):
                outcomes[k] = oc
                if store is not None and i not in saved:  # a runner that did not call done
                    save(i, oc)
        n_run += len(todo)
        trials.extend(outcomes)
        survived = [j for j, oc in zip(idx, outcomes) if oc.survived]
        if survived:  # the largest survived, and the next push tried above it (or the old upper end)
            a = max(survived)
        b = min([j for j in idx if j > a] + [b])
        if progress:
            verdicts = ", ".join(f"{p:.3f} N {'survived' if oc.survived else 'fell'}{' (resumed)' if r else ''}"
                                 for p, oc, r in zip(pushes, outcomes, resumed))
            sys.stderr.write(f"  {label}: round {rnd}: {verdicts} -> [{hi * a / n:.3f}, {hi * b / n:.3f}] N\n")
            sys.stderr.flush()
    if progress and store is not None:
        sys.stderr.write(f"  {label}: {len(trials) - n_run} of {len(trials)} trials resumed from {store.path}\n")
    return hi * a / n, hi * b / n, trials


@dataclass(frozen=True)
class PushTrials:
    """The push trials of a scenario: one closed-loop run at a push, and the bisection over the push.

    ``build(controller, push_N, abort)``: the run's set-up (``simulate(controller, duration, progress,
    log_every) -> Run``, ``context``: what ``outcome`` reads, e.g. a monitor), with ``abort`` one whose fall
    rule raises :class:`~rnsqp.laws.balance.Fell` at the first tick beyond its limit; ``outcome(push_N, run,
    context)``: what the run did (``run`` None: it aborted), with ``.survived``. ``duration`` [s]: the
    full-length run; the bisection tries the grid of ``iters`` halvings of [0, ``hi``] [N]. ``label`` names
    the search in the progress lines. For saved trials (``trials_file``): ``outcome_type``, the outcome's
    dataclass (a saved trial is read back as one); ``robot``, the robot's name (its model file is part of
    :func:`~rnsqp.sim.trialstore.code_fingerprint`); ``key``, what else determines a trial's outcome besides
    the scenario, controller, duration, push, model error and code (the push's direction, where it acts, its
    profile, the fall rule).
    """

    label: str
    build: Callable[[str, float, bool], Any]
    outcome: Callable[[float, Any, Any], Any]
    duration: float
    hi: float
    iters: int
    outcome_type: type | None = None
    robot: str | None = None
    key: Mapping[str, Any] = field(default_factory=dict)

    def run(self, controller: str, push_N: float, duration: float | None = None, progress: bool = False,
            log_every: int = 1, abort: bool = False) -> tuple[Any, Any]:
        """One closed-loop run with a push of ``push_N`` [N] (None duration: full length): (run, outcome); run
        None if it aborted."""
        setup = self.build(controller, push_N, abort)
        try:
            run = setup.simulate(controller, self.duration if duration is None else duration, progress, log_every)
        except Fell:
            run = None
        return run, self.outcome(push_N, run, setup.context)

    def trial(self, controller: str, push_N: float) -> Any:
        """One bisection trial: the outcome of an aborted full-length run at ``push_N`` [N] (picklable as a bound
        method: a runner may send it to worker processes)."""
        return self.run(controller, push_N, log_every=1000, abort=True)[1]

    def trial_key(self, controller: str) -> dict:
        """Everything that determines a trial of ``controller`` but its push (the saved trials' key): scenario,
        controller, duration [s], the model error active now (percent, seed; None: none), the code
        (:func:`~rnsqp.sim.trialstore.code_fingerprint`) and :attr:`key`."""
        if self.robot is None:
            raise TypeError(f"{self.label}: saving trials needs PushTrials.robot (its model file is in the key)")
        error = model_error_key()
        return {"scenario": self.label, "controller": controller, "duration_s": float(self.duration),
                "model_error_pct": None if error is None else error[0],
                "model_error_seed": None if error is None else error[1], "abort": True,
                "code": code_fingerprint(self.robot), **self.key}

    def store(self, controller: str, path: str | Path) -> TrialStore:
        """The saved trials of ``controller``'s bisection in the JSON-lines file ``path`` (see :meth:`trial_key`)."""
        if self.outcome_type is None or not is_dataclass(self.outcome_type):
            raise TypeError(f"{self.label}: saving trials needs PushTrials.outcome_type, the outcome's dataclass")
        return TrialStore(path, self.trial_key(controller), asdict, lambda d: self.outcome_type(**d))

    def max_survived(self, controller: str, progress: bool = False, runner: TrialRunner | None = None,
                     trials_file: str | Path | None = None) -> tuple[float, float, list]:
        """The bisection over the push (aborted trials, ``runner.width`` at once; None: one after the other here):
        (largest survived, smallest fallen [N], the outcomes). ``trials_file``: each trial saved there as it
        finishes, and the trials saved there with the same key read back instead of run (the search resumes)."""
        store = None if trials_file is None else self.store(controller, trials_file)
        return bisect_push(partial(self.trial, controller), self.hi, self.iters, f"{self.label}/{controller}",
                           progress, runner, store)

    def bisection(self, controller: str, progress: bool = False, fields: Sequence[str] | None = None,
                  runner: TrialRunner | None = None, trials_file: str | Path | None = None) -> tuple[dict, list]:
        """The bisection's metrics (``max_push_survived_N``, ``max_push_fell_N`` [N], ``bisection``: each trial's
        outcome, its ``fields`` or all) and the outcomes."""
        lo, hi, trials = self.max_survived(controller, progress, runner, trials_file)
        rows = [dict(vars(o)) if fields is None else {k: getattr(o, k) for k in fields} for o in trials]
        return {"max_push_survived_N": lo, "max_push_fell_N": hi, "bisection": rows}, trials
