"""S1 scenarios (sims/space.py), short closed-loop MuJoCo runs: the physical facts of issue 4.

Each run is 0.5–1 s of simulated time at 1 kHz (1–4 ms per tick: a few seconds of CPU).
"""

import math

import numpy as np
import pytest

from rnsqp.sims.registry import SCENARIOS


@pytest.fixture(scope="module")
def arm7():
    return {c: SCENARIOS["space-arm7"].run(c, duration=1.0, progress=False) for c in ("qp", "none")}


def test_space_arm7_reactionless_keeps_the_base_still(arm7):
    qp, none = arm7["qp"].metrics, arm7["none"].metrics
    print(f"\nbase attitude max: qp {qp['base_attitude_max_deg']:.2e} deg, none {none['base_attitude_max_deg']:.2e} deg; "
          f"tool travel qp {qp['ee_travel_m'] * 1e3:.1f} mm")
    assert qp["scenario"] == "space-arm7" and qp["rns_dim_full"] == 1 and qp["rns_dim_orientation"] == 4
    assert qp["nan_ticks"] == 0 and qp["infeasible_ticks"] == 0
    # issue target 1e-3 deg; measured ~1e-8 deg in 1 s (RK4 at 1 ms + zero-order hold), so a wide margin
    assert qp["base_attitude_max_deg"] < 1e-3
    # the plain loop on j7 alone (cosine ~1 with n_bm) turns the base >10x (in fact ~5e4x) more. The targets
    # themselves (none beyond 1e-3 deg, 0.10 m of tool travel) need the full 16 s: tests/test_targets.py
    assert none["base_attitude_max_deg"] > 10 * qp["base_attitude_max_deg"]


def test_space_arm7_qp_agrees_with_the_closed_form(arm7):
    # no inequality binds on this path: strict-priority QP = M^+(-dM dtheta) + P ddtheta_a; the QP solver's
    # equality accuracy is ~1e-12 relative, measured 1e-14 (of the run's largest |q̈_CF|); 1e-8 is issue 3's bound
    m = arm7["qp"].metrics
    assert not m["binding_ticks"]
    assert m["qp_vs_closed_form_max"] is not None and m["qp_vs_closed_form_max"] < 1e-8


def test_space_arm7_closed_form_controller_is_reactionless_too():
    m = SCENARIOS["space-arm7"].run("closed-form", duration=0.5, progress=False).metrics
    assert m["nan_ticks"] == 0 and m["base_attitude_max_deg"] < 1e-3


def test_space_ets7_orientation_rns_keeps_the_attitude():
    m = SCENARIOS["space-ets7"].run("qp", duration=1.0, progress=False).metrics
    print(f"\nets7: base attitude max {m['base_attitude_max_deg']:.2e} deg, tool travel {m['ee_travel_m']:.3f} m")
    assert m["rns_dim_orientation"] == 3 and m["rns_dim_full"] == 0
    assert m["nan_ticks"] == 0
    # orientation-only RNS: attitude kept (measured ~2e-6 deg in 1 s; target 1e-3) while the tool moves
    # centimetres (the base translates: its linear rows are not in the partition)
    assert m["base_attitude_max_deg"] < 1e-3
    assert m["ee_travel_m"] > 0.02
    assert m["qp_vs_closed_form_max"] < 1e-8


def test_space_attitude_error_is_removed():
    run = SCENARIOS["space-attitude"].run("qp", duration=1.0, progress=False)
    m = run.metrics
    err = run.log["attitude_error_deg"]
    print(f"\nattitude error {err[0]:.3f} -> {err[-1]:.4f} deg in 1 s")
    assert math.isclose(m["attitude_error_initial_deg"], 1.0, rel_tol=1e-9)
    # critically damped PD at 4 rad/s: e(1 s) = (1 + 4) e^-4 = 9% of e0 in the ideal loop; > 50% decrease
    # leaves room for the coupling with the null-space motion and the zero-order hold
    assert err[-1] < 0.5 * err[0]
    assert np.all(np.diff(err[::50]) < 0)  # monotone (sampled every 50 ms): no overshoot in the critically damped loop
    assert m["qp_vs_closed_form_max"] < 1e-8
