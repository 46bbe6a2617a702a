"""Per-tick cost of the controller, measured (never asserted): median of repetitions, and ratios
against a baseline run in the same process (Pinocchio's crba + nle at the same state).

    .venv/bin/python benchmarks/tick_cost.py [--reps 300]

Rows: robot / stack / solver; columns: median tick [us], p90 [us], QP share, ratio to the baseline.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

import rnsqp
from tasks import EndLinkMotion, InertialDamping, Posture, Reactionless


def _median_us(fn, reps: int) -> tuple[float, float]:
    fn()  # warm-up (solver allocation, caches)
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1e6)
    return statistics.median(ts), float(np.percentile(ts, 90))


def cases():
    yield "space-arm7", lambda: Reactionless("base") / EndLinkMotion("tool", kp=50.0, kd=10.0) / Posture(kp=5.0, kd=4.0)
    yield "flexible-base", lambda: InertialDamping("base", 20.0) / Posture(kp=5.0, kd=4.0)
    yield "upper-body", lambda: Reactionless("all") / Posture(kp=5.0, kd=4.0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=300)
    args = ap.parse_args()
    print(f"{'robot':<15} {'solver':<10} {'tick_us':>9} {'p90_us':>8} {'qp_us':>8} {'baseline_us':>11} {'ratio':>7}")
    for name, make in cases():
        system = rnsqp.load(name)
        st = system.keyframe()
        data = system.model.createData()
        base, _ = _median_us(lambda: (pin.crba(system.model, data, st.q), pin.nonLinearEffects(system.model, data, st.q, st.v)), args.reps)
        for solver in ("proxsuite", "daqp"):
            ctrl = rnsqp.Controller(system, make(), solver=solver)
            qp_times = []

            def tick():
                qp_times.append(ctrl.step(st).solve_time_s * 1e6)

            med, p90 = _median_us(tick, args.reps)
            print(f"{name:<15} {solver:<10} {med:9.0f} {p90:8.0f} {statistics.median(qp_times):8.0f} {base:11.1f} {med / base:7.0f}")


if __name__ == "__main__":
    main()
