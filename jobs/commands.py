"""``rnsqp run NAME [--controller C] [--duration S] [--out DIR]`` and ``rnsqp run all [--out DIR] [--quick]``
(registered by rnsqp/cli.py)."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from pathlib import Path

import rnsqp

from .claims import shown
from .executor import TrialPool


def cmd_run(args: argparse.Namespace) -> int:
    from rnsqp.sims.registry import SCENARIOS

    if args.seed is not None and args.model_error is None:
        print("--seed draws a model error: give --model-error P too", file=sys.stderr)
        return 2
    if args.model_error is not None and not (0.0 <= args.model_error < 100.0):
        print(f"--model-error is a percentage in [0, 100), got {args.model_error}", file=sys.stderr)
        return 2
    error = None if args.model_error is None else (args.model_error, args.seed or 0)

    if args.name == "all":
        from .runall import run_all

        if args.scheduler:
            print("--scheduler belongs to `rnsqp run NAME` (a bisection's trials) and `rnsqp sweep`", file=sys.stderr)
            return 2

        only = [x.strip() for x in args.only.split(",") if x.strip()] if args.only else None
        try:
            study = None
            if not (args.quick or error or args.no_model_error_study):  # full length, exact model: the study too
                from .model_error_study import run_study

                def study(out, names):
                    if not args.no_progress:
                        print("model-error study: each scenario's headline at 0, 2, 5, 10 % (quick durations)",
                              file=sys.stderr)
                    return run_study(out, names, workers=max(2, args.workers), progress=not args.no_progress)
            return run_all(args.out or "results", quick=args.quick, scenarios=only, progress=not args.no_progress,
                           workers=args.workers, model_error=error, after_runs=study)
        except ValueError as exc:
            print(f"rnsqp run all: {exc}", file=sys.stderr)
            return 2
    if args.quick or args.only:
        print("--quick and --only belong to `rnsqp run all`", file=sys.stderr)
        return 2

    scen = SCENARIOS.get(args.name)
    if scen is None:
        print(f"no scenario {args.name!r}; valid scenarios: {', '.join(SCENARIOS)}", file=sys.stderr)
        return 2
    if args.controller not in scen.controllers:
        print(f"scenario {args.name!r} has no controller {args.controller!r} (controllers: {', '.join(scen.controllers)})",
              file=sys.stderr)
        return 2
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        print(f"--duration must be a positive number of simulated seconds, got {args.duration}", file=sys.stderr)
        return 2
    if args.workers < 1:
        print(f"--workers must be >= 1, got {args.workers}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("out") / f"{args.name}-{args.controller}"
    # a full-length bisection's trials on the workers (or the Dask cluster); one worker: here, one after the other
    pool = TrialPool(args.workers, args.scheduler) if args.workers > 1 or args.scheduler else None
    with rnsqp.model_error(*error) if error else contextlib.nullcontext(), pool or contextlib.nullcontext():
        run = scen.run(controller=args.controller, duration=args.duration, out=out, progress=not args.no_progress,
                       trial_runner=pool)
    m = run.metrics
    keys = ["scenario", "robot", "controller", "duration_s", "ticks", "tick_us_median", "tick_us_p99",
            "qp_vs_closed_form_max", "nan_ticks", "infeasible_ticks", "model_error_pct", "model_error_seed",
            *shown(args.name, scen.targets)]
    for k in dict.fromkeys(keys):
        print(f"{k:<28} {json.dumps(m.get(k))}")
    print(f"written to {out}/ (metrics.json, log.npz, *.png)")
    return 1 if m.get("nan_ticks") else 0


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run one scenario in closed loop against MuJoCo, or `all` of them with a report")
    p.add_argument("name", help="scenario name (see `rnsqp list`), or `all`: every scenario with each of its "
                   "controllers into --out (default results/), with report.html")
    p.add_argument("--controller", default="qp", help="qp (default) or another of the scenario's controllers (`rnsqp list`: closed-form, none, osf, qp-balance)")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    p.add_argument("--out", default=None, help="output folder (default out/NAME-CONTROLLER; `all`: results/)")
    p.add_argument("--quick", action="store_true", help="`all` only: short runs (under 5 minutes in all)")
    p.add_argument("--only", metavar="A,B", help="`all` only: these scenarios")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1): `all`: runs at once; a "
                   "full-length run with a push bisection: its trials at once (k-section, same bracket)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="NAME only: a bisection's trials on this dask.distributed "
                   "scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-model-error-study", action="store_true",
                   help="`all` on full length: skip the model-error study (each headline at 0, 2, 5, 10 %%)")
    p.add_argument("--model-error", type=float, default=None, metavar="P",
                   help="the controller plans with masses, CoMs and inertias off by up to P %% (MuJoCo keeps the file's)")
    p.add_argument("--seed", type=int, default=None, help="the model error's random draw (default 0)")
    p.set_defaults(func=cmd_run)
    from . import compare

    compare.register(subparsers)
    from . import sweep

    sweep.register(subparsers)
