"""Instructions a tick, which do not depend on the host's load (wall-clock medians on a shared host do).

Runs ``N`` ticks of a case's controller over 50 fixed states; under valgrind's callgrind the difference
between ``N`` ticks and none is the tick's cost in instructions::

    export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 PYTHONHASHSEED=0   # a BLAS thread's spinning is counted too
    count() { valgrind --tool=callgrind --callgrind-out-file=/dev/null .venv/bin/python \\
              -m rnsqp.benchmarks.instructions $1 $2 2>&1 | grep -o "Collected : [0-9]*" | grep -o "[0-9]*$"; }
    echo $(( ($(count space-arm7 100) - $(count space-arm7 0)) / 100 ))   # instructions a tick

Cases: ``space-arm7`` (the S1 stack of ``rnsqp bench``, home with N(0, 0.3 rad/s) joint speeds),
``talos`` / ``talos-strict`` (``rnsqp bench``'s Talos stack as one weighted level / three levels, half_sitting
with N(0, 0.02) joint speeds). A callgrind run costs ~50x the tick: 100 ticks take about a minute.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

import rnsqp
from rnsqp.system import State

CASES = ("space-arm7", "talos", "talos-strict")
STATES = 50


def controller_and_states(case: str):
    rng = np.random.default_rng(0)
    if case == "space-arm7":
        from .bench import s1_stack

        system = rnsqp.load("space-arm7")
        st = system.keyframe()
        speeds = [np.r_[np.zeros(system.nv - system.nu), 0.3 * rng.normal(size=system.nu)] for _ in range(STATES)]
        states = [State(st.q, st.v + dv, 1e-3 * i) for i, dv in enumerate(speeds)]
        return rnsqp.Controller(system, s1_stack()), states
    if case in ("talos", "talos-strict"):
        from .bench_talos import rnsqp_controller

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the URDF's joint friction, dropped with a warning
            system = rnsqp.load("talos")
        st = system.keyframe()
        states = [State(st.q.copy(), 0.02 * rng.normal(size=system.nv), 1e-3 * i) for i in range(STATES)]
        return rnsqp_controller(system, states[0], strict=case == "talos-strict"), states
    raise ValueError(f"unknown case {case!r}; cases: {', '.join(CASES)}")


def main(argv: list[str]) -> None:
    if len(argv) != 2 or not argv[1].isdigit():
        raise SystemExit(f"usage: python -m rnsqp.benchmarks.instructions CASE N   (CASE: {', '.join(CASES)})")
    ctrl, states = controller_and_states(argv[0])
    ctrl.step(states[0])  # the first tick's one-off work (caches, solver set-up) belongs to the setup
    for i in range(int(argv[1])):
        ctrl.step(states[i % STATES])


if __name__ == "__main__":
    main(sys.argv[1:])
