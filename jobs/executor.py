"""Where independent closed-loop runs execute: ``rnsqp sweep``'s points and the push bisections' trials.

:class:`Executor` calls one picklable function over a list of items on ``workers`` local processes (1: in
this process) or, when ``scheduler`` names one, on a Dask distributed cluster; the pool lives as long as the
``with`` block, so the workers' imports and caches (e.g. a scenario's settled stance) are paid once.
:class:`TrialPool` is an :class:`~rnsqp.sim.bisection.TrialRunner` on an executor: a bisection round's pushes
run at once, ``width`` = the workers (a Dask cluster's threads), each outcome handed back as it finishes (the
bisection saves it then: :mod:`rnsqp.sim.trialstore`); a trial that fails is run once more, and a trial that
fails twice stops the search with an error naming the push (a bisection cannot skip a push). A local worker
process that dies fails the calls it broke (``map(..., lost=)``: :func:`lost_result`), which are retried the same
way, instead of crashing the sweep.
"""

from __future__ import annotations

import contextlib
import os
import sys
import traceback
from typing import Any, Callable, Sequence


class Executor:
    """``map(fn, items, *args)`` -> ``[fn(item, *args) for item in items]``, on local processes or a Dask cluster.

    ``fn`` and the items must be picklable for ``workers`` > 1 or a ``scheduler``; results come back in order."""

    def __init__(self, workers: int = 2, scheduler: str | None = None):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers, self.scheduler = int(workers), scheduler
        self._pool: Any = None
        self._client: Any = None

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the worker processes (or leave the Dask cluster)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    @property
    def width(self) -> int:
        """How many calls run at once: the local workers, or the Dask cluster's worker threads."""
        if self.scheduler:
            return max(1, sum(self._dask().nthreads().values()))
        return self.workers

    def _dask(self):
        if self._client is None:
            from dask.distributed import Client

            self._client = Client(self.scheduler)
        return self._client

    def map(self, fn: Callable, items: Sequence, *args, done: Callable[[int, Any], None] | None = None,
            lost: Callable[[Any, str], Any] | None = None) -> list:
        """The results in order; ``done(i, result)``, when given, is called here as each call ``i`` finishes
        (in the order they finish). ``lost(item, why)``, when given, is the result of a call whose local worker
        process died (a crash in compiled code, killed): every call not finished when the pool broke gets it,
        and the next ``map`` starts a fresh pool; without it the pool's BrokenProcessPool propagates."""
        if not items:
            return []
        results: list[Any] = [None] * len(items)
        if self.scheduler:
            from dask.distributed import as_completed

            client = self._dask()
            futures = client.map(fn, list(items), *[[a] * len(items) for a in args], pure=False)
            if done is None:
                return client.gather(futures)
            index = {f.key: i for i, f in enumerate(futures)}
            for f in as_completed(futures):
                i = index[f.key]
                results[i] = f.result()
                done(i, results[i])
            return results
        if self.workers <= 1:
            for i, x in enumerate(items):
                results[i] = fn(x, *args)
                if done is not None:
                    done(i, results[i])
            return results
        if self._pool is None:
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=self.workers)
        if done is None and lost is None:
            return list(self._pool.map(fn, items, *[[a] * len(items) for a in args]))
        from concurrent.futures import as_completed as finished
        from concurrent.futures.process import BrokenProcessPool

        futures = {self._pool.submit(fn, x, *args): i for i, x in enumerate(items)}
        broken = False
        for f in finished(futures):
            i = futures[f]
            try:
                results[i] = f.result()
            except BrokenProcessPool as exc:
                if lost is None:
                    raise
                results[i], broken = lost(items[i], f"a worker process died ({exc})"), True
            if done is not None:
                done(i, results[i])
        if broken:  # the pool cannot run anything more: the next map makes a new one
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
        return results


def _run_trial(push: float, trial: Callable[[float], Any], error: tuple[float, int] | None) -> dict:
    """One trial in a worker: {"ok", "outcome" | "error"}, never raises; ``error``: the parent's model error
    (a worker process has none active)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import rnsqp

    try:
        with rnsqp.model_error(*error) if error else contextlib.nullcontext():
            return {"ok": True, "outcome": trial(push)}
    except Exception as exc:
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}


def lost_result(item: Any, why: str) -> dict:
    """The failed result of a call whose worker process died (as :func:`_run_trial` and the sweep's points
    report a failure: retried once, then reported)."""
    return {"ok": False, "error": why, "traceback": ""}


class TrialPool(Executor):
    """A :class:`~rnsqp.sim.bisection.TrialRunner` on the sweep's executor (a bisection's pushes at once).

    The controller's model error active when :meth:`map` is called (:func:`rnsqp.model_error`) is set in the
    workers too (what a worker caches, e.g. a scenario's settled stance, is keyed by it)."""

    def map(self, trial: Callable[[float], Any], pushes: Sequence[float], *args,
            done: Callable[[int, Any], None] | None = None) -> list:
        """The outcomes of ``trial`` at ``pushes``, in order; ``done(i, outcome)`` here as each one finishes."""
        if args:
            raise TypeError("TrialPool.map(trial, pushes) takes no further arguments")
        from rnsqp.model_error import active

        spec = active()
        error = None if spec is None or self.workers <= 1 and not self.scheduler else (spec.percent, spec.seed)
        todo = list(range(len(pushes)))
        results: list[Any] = [None] * len(pushes)
        failed: dict[int, dict] = {}
        for attempt in (1, 2):  # a failing trial is run once more
            batch = list(todo)

            def finished(k: int, r: dict) -> None:  # as each trial of the batch ends
                if r["ok"] and done is not None:
                    done(batch[k], r["outcome"])

            res = super().map(_run_trial, [pushes[i] for i in batch], trial, error, done=finished, lost=lost_result)
            retry = []
            for i, r in zip(batch, res):
                if r["ok"]:
                    results[i] = r["outcome"]
                else:
                    print(f"trial at push {pushes[i]:.3f} N failed (attempt {attempt}): {r['error']}", file=sys.stderr)
                    failed[i] = r
                    retry.append(i)
            todo = retry
            if not todo:
                return results
        r = failed[todo[0]]
        raise RuntimeError(f"the trial at push {pushes[todo[0]]:.3f} N failed twice: {r['error']}\n{r['traceback']}")
