"""``rnsqp run all [--out DIR] [--quick]``: every scenario with each of its controllers, then DIR/report.html.

Layout: ``DIR/NAME/CONTROLLER/{metrics.json, log.npz, snapshots.png, tau.png, residual.png}``,
``DIR/NAME/compare_*.png`` (the controllers on the same axes) and ``DIR/report.html`` (see jobs/html.py).
``log.npz`` keeps what the report needs, small: the claim's plotted signals, torques and task residuals,
decimated to at most :data:`LOG_ROWS` rows in float32, plus the MuJoCo states of the snapshot frames
(``snapshot_qpos``, ``snapshot_t``). The full per-tick log is ``rnsqp run NAME --out DIR``'s.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
import traceback
from pathlib import Path
from typing import Callable

import numpy as np

import rnsqp
from rnsqp.sim.bisection import TrialRunner
from rnsqp.sim.record import json_safe
from rnsqp.sim.trialstore import TRIALS_FILE

from .claims import CLAIMS
from .executor import TrialPool
from rnsqp.sims.registry import SCENARIOS

LOG_ROWS = 1000  # samples kept per signal (a 15 s run at 1 kHz keeps one tick in 15)
SNAPSHOTS = 5  # frames per strip


def scenario_duration(name: str, quick: bool) -> float | None:
    """Simulated seconds of scenario ``name`` in ``run all`` (None: the scenario's full length)."""
    scen = SCENARIOS[name]
    if not quick:
        return None
    claim = CLAIMS.get(name)
    return claim.quick_s if claim is not None and claim.quick_s is not None else scen.quick_duration_s


def compact_log(run, keys: list[str]) -> dict[str, np.ndarray]:
    """The signals ``keys`` (those present) plus t, decimated to <= LOG_ROWS rows, float32."""
    n = len(run.t)
    step = max(1, int(np.ceil(n / LOG_ROWS)))
    out = {"t": np.asarray(run.t[::step], dtype=np.float32)}
    for k in keys:
        if k in run.log and k != "t":
            out[k] = np.asarray(run.log[k], dtype=float)[::step].astype(np.float32)
    return out


def _log_keys(name: str, run) -> list[str]:
    claim = CLAIMS.get(name)
    keys = ["tau"] + [k for k in run.log if k.startswith("residual/")]
    if claim is not None:
        for p in claim.plots:
            keys.append(p.key)
            if p.reference:
                keys.append(p.reference)
    return list(dict.fromkeys(keys))


def run_one(name: str, controller: str, out: Path, quick: bool = True, duration: float | None = None,
            params: dict | None = None, progress: bool = False, render: bool = True,
            model_error: tuple[float, int] | None = None, trial_runner: TrialRunner | None = None) -> dict:
    """Run scenario ``name`` with ``controller`` and write ``out/{metrics.json, log.npz, *.png}``.

    ``duration`` overrides the run-all duration; ``params`` are passed on to the scenario's run function
    (ValueError naming the parameter if it takes no such argument); ``render`` False writes no PNG (sweeps);
    ``model_error`` (percent, seed): the controller plans with a perturbed model (:mod:`rnsqp.model_error`);
    ``trial_runner``: where a full-length run's push bisection runs its trials (:class:`.executor.TrialPool`;
    None: one after the other in this process). Returns the metrics.
    """
    scen = SCENARIOS.get(name)
    if scen is None:
        raise ValueError(f"no scenario {name!r} (scenarios: {', '.join(SCENARIOS)})")
    params = dict(params or {})  # Scenario.run refuses an unknown controller or parameter, by name
    if duration is None:
        duration = scenario_duration(name, quick)
    t0 = time.perf_counter()
    with rnsqp.model_error(*model_error) if model_error else contextlib.nullcontext():
        run = scen.run(controller=controller, duration=duration, out=None, progress=progress,
                       trial_runner=trial_runner, trials_file=Path(out) / TRIALS_FILE, **params)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = dict(run.metrics)
    metrics["run_all_wall_s"] = time.perf_counter() - t0
    if params:
        metrics["params"] = params
    log = compact_log(run, _log_keys(name, run))
    idx = np.unique(np.linspace(0, len(run.t) - 1, SNAPSHOTS).round().astype(int)) if len(run.t) else np.zeros(0, int)
    qpos = np.asarray(run.log.get("qpos", np.zeros((0, 0))))
    if len(idx) and qpos.size:
        log["snapshot_qpos"] = qpos[idx]
        log["snapshot_t"] = np.asarray(run.t)[idx]
        if render:
            claim = CLAIMS.get(name)
            from rnsqp.sim.snapshots import render_strip
            try:
                render_strip(run.system.mj_model, qpos[idx], out / "snapshots.png",
                             camera=claim.camera if claim else (135.0, -20.0))
            except Exception as exc:  # a machine without OpenGL still gets its numbers; the report says why
                metrics["snapshot_error"] = f"{type(exc).__name__}: {exc}"
                print(f"warning: {name}/{controller}: no snapshots ({exc})", file=sys.stderr)
    np.savez_compressed(out / "log.npz", **log)
    signals = [s for s in ("tau", "residual") if s in run.log or any(k.startswith(s + "/") for k in run.log)]
    if signals and render:
        run.plot(out, signals=signals)
    (out / "metrics.json").write_text(json.dumps(json_safe(metrics), indent=2, allow_nan=False) + "\n")
    return metrics


class Progress:
    """One overall bar on stderr with the current run's bar (the runner's) on the line below it."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.done = total, enabled, 0
        self.tty = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def start(self, label: str) -> None:
        if not self.enabled:
            return
        width = 30
        k = int(width * self.done / max(self.total, 1))
        line = f"[{'=' * k}{' ' * (width - k)}] {self.done}/{self.total} runs {time.perf_counter() - self.t0:5.0f} s  {label}"
        if self.tty:
            sys.stderr.write("\r\x1b[2K" + line + "\n")
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()

    def finish(self) -> None:
        self.done += 1
        if self.tty:  # back over the run's finished bar and the overall line, to redraw them in place
            sys.stderr.write("\x1b[2F")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            self.start("done")
            if self.tty:
                sys.stderr.write("\x1b[2K\n")


def _one(name: str, c: str, out: str, quick: bool, model_error=None) -> tuple[dict | None, str | None]:
    """run_one in a worker process: (metrics, None) or (None, the error and its traceback)."""
    import os
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        return run_one(name, c, Path(out) / name / c, quick=quick, progress=False, model_error=model_error), None
    except Exception as exc:
        return None, f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"


def _run_parallel(jobs, out: Path, quick: bool, workers: int, bar: Progress, failures: dict, model_error=None) -> int:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    code = 0
    bar.tty = False  # no per-run bars from the workers: one line per finished run
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futs = {pool.submit(_one, n, c, str(out), quick, model_error): (n, c) for n, c in jobs}
        for f in as_completed(futs):
            n, c = futs[f]
            m, err = f.result()
            if err is not None:
                sys.stderr.write(err)
                failures[f"{n}/{c}"] = err.splitlines()[0]
                code = 1
            elif m.get("nan_ticks"):
                code = 1
            bar.done += 1
            bar.start(f"{n} / {c} finished")
    return code


def run_all(out: str | Path = "results", quick: bool = False, scenarios: list[str] | None = None,
            progress: bool = True, workers: int = 1, model_error: tuple[float, int] | None = None,
            after_runs: Callable[[Path, list[str]], int] | None = None) -> int:
    """Run every scenario (or ``scenarios``) with each controller into ``out``, then write report.html.

    ``after_runs(out, names)``: more work before the report is written, its exit code kept (``rnsqp run all``:
    the model-error study, :mod:`.model_error_study`, whose table the report then shows).

    ``workers`` > 1 runs that many scenario runs at once in worker processes (one overall progress line); on
    full length the runs with a push bisection run in this process after them, each bisection's trials
    ``workers`` at once (:class:`.executor.TrialPool`).
    ``model_error`` (percent, seed): every controller plans with a perturbed model (:mod:`rnsqp.model_error`).

    Returns 1 if a run failed or produced NaN ticks, else 0. A failing run is reported (its traceback on
    stderr, a ``failed`` entry in the report), never hidden; the others still run.
    """
    from .html import write_report

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = list(SCENARIOS) if scenarios is None else scenarios
    for n in names:
        if n not in SCENARIOS:
            raise ValueError(f"no scenario {n!r} (scenarios: {', '.join(SCENARIOS)})")
    jobs = [(n, c) for n in names for c in SCENARIOS[n].controllers]
    bar = Progress(len(jobs), progress)
    failures: dict[str, str] = {}
    code = 0
    t0 = time.perf_counter()
    serial, pool = jobs, None
    if workers > 1:
        # full length: the runs with a push bisection run here one by one, each bisection's trials on the workers
        # (a bisection is the longest run; spread, it no longer ends the job alone), the others on the workers
        serial = [(n, c) for n, c in jobs if not quick and SCENARIOS[n].trials]
        rest = [j for j in jobs if j not in serial]
        code = _run_parallel(rest, out, quick, workers, bar, failures, model_error) if rest else 0
        pool = TrialPool(workers) if serial else None
    for name, c in serial:
        bar.start(f"{name} / {c}")
        try:
            m = run_one(name, c, out / name / c, quick=quick, progress=bar.tty, model_error=model_error,
                        trial_runner=pool)
            if m.get("nan_ticks"):
                code = 1
        except Exception as exc:  # one failing run must not hide the others
            if bar.tty:
                sys.stderr.write("\n")
            traceback.print_exc()
            failures[f"{name}/{c}"] = f"{type(exc).__name__}: {exc}"
            code = 1
            if bar.tty:
                sys.stderr.write("\n\n")
        bar.finish()
    if pool is not None:
        pool.close()
    bar.close()
    if after_runs is not None:
        code = max(code, after_runs(out, names))
    wall = time.perf_counter() - t0
    (out / "run_all.json").write_text(json.dumps({"quick": quick, "wall_s": wall, "failures": failures,
                                                  "scenarios": names}, indent=2) + "\n")
    path = write_report(out, quick=quick, failures=failures, wall_s=wall)
    print(f"report written to {path} ({len(jobs)} runs, {wall:.0f} s)")
    return code
