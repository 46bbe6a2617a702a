"""Wall time of a push bisection with 1 and with N workers (the bisection alone, no nominal run):

    .venv/bin/python scripts/bisection_wall.py balance-sagittal none [--workers 1,2]

Prints, per width, the bracket, the number of trials and rounds, the wall and the load average (a shared host
slows the parallel rounds: read the two widths' walls together with the load). Timings belong here, not in
tests (tests/test_bisection.py checks the brackets)."""

from __future__ import annotations

import argparse
import os
import time

from rnsqp.jobs.executor import TrialPool
from rnsqp.sim.bisection import InProcess


def push_trials(name: str):
    from rnsqp.sims import balance, talos

    if name == "talos-balance":
        return talos.TRIALS
    plants = {p.scenario: p for p in (balance.SAGITTAL, balance.FRONTAL, balance.LIFTLEG)}
    if name not in plants:
        raise SystemExit(f"no push bisection in scenario {name!r} (have: talos-balance, {', '.join(plants)})")
    return balance.trials(plants[name])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("controller")
    ap.add_argument("--workers", default="1,2", help="widths to time, e.g. 1,2")
    args = ap.parse_args()
    trials = push_trials(args.scenario)
    trials.run(args.controller, 0.0, duration=0.01)  # warm: the settled stance, the model, before any fork
    for w in (int(x) for x in args.workers.split(",")):
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        runner = TrialPool(w) if w > 1 else InProcess()
        try:
            lo, hi, outcomes = trials.max_survived(args.controller, progress=True, runner=runner)
        finally:
            if w > 1:
                runner.close()
        wall = time.perf_counter() - t0
        print(f"{args.scenario}/{args.controller} workers {w}: [{lo:.3f}, {hi:.3f}] N, {len(outcomes)} trials, "
              f"wall {wall:.1f} s (load average {load0:.2f} -> {os.getloadavg()[0]:.2f})", flush=True)


if __name__ == "__main__":
    main()
