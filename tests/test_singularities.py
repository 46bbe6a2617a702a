"""Algorithmic singularities of S1–S4 (jobs/singularity.py): M_bm loses rank on a straight joint path.

Physical facts checked, on the states a 1 kHz loop moving at 0.5 rad/s would see (closest one 0.25 mrad
from the rank-deficient configuration q*):

* the path does cross a singularity: sigma_min/sigma_max of M_bm drops below 1e-4 near q* and is at
  least 10x larger at the path's ends (0.1 rad away);
* the undamped law (pseudoinverse, tiny threshold) blows up as 1/sigma_min: its peak |ddtheta| is at
  least 50x its value at the ends (the "nominal" acceleration);
* the default solver applies the rows exactly (the exact hierarchy, rank threshold 1e-10 relative): its
  peak is the undamped law's (within a factor 2) — the QP alone does NOT bound ddtheta here, which is
  what the next check needs the damping for;
* with the rows damped (``damping`` = lam), damped least squares bounds the inverse's gain by 1/(2 lam):
  |ddtheta| and |tau| stay within 3x the nominal values everywhere (the nominal ticks have
  sigma_min >= 5e-4 sigma_max), finite, and at least 50x below the undamped law's peak.

Cases without binding joint limits along the path (space-ets7, macro-mini, upper-body); the others are
in docs/singularities.md.
"""

import numpy as np
import pytest

import rnsqp
from rnsqp.jobs.singularity import CASES, find_singular, sweep

SELECTED = [c for c in CASES if c.name in ("space-ets7/attitude", "macro-mini/macro", "upper-body/compensate-left")]


@pytest.fixture(scope="module", params=SELECTED, ids=lambda c: c.name)
def runs(request):
    case = request.param
    system = rnsqp.load(case.robot)
    q_star = find_singular(system, system.partition(case.partition))
    exact = sweep(case, q_star, system, half_width=0.1)
    damped = sweep(case, q_star, system, damping=case.damping, half_width=0.1)
    return case, exact, damped


def test_path_crosses_a_singularity(runs):
    case, exact, _ = runs
    r = exact.summary()
    assert r["sigma_rel_min"] < 1e-4, f"{case.name}: M_bm stays well conditioned on the path ({r['sigma_rel_min']:.2e})"
    assert r["sigma_rel_ends"] > 10 * r["sigma_rel_min"]
    assert min(exact.sigma_rel[0], exact.sigma_rel[-1]) > 5e-4  # the ends are the nominal, well-conditioned ticks


def test_undamped_law_blows_up_and_default_qp_follows_it(runs):
    case, exact, _ = runs
    r = exact.summary()
    assert r["cf_ddq_peak"] > 50 * r["nominal_ddq"], f"{case.name}: {r}"
    assert r["binding_ticks"] == 0  # nothing but the rows acts: the QP is the exact hierarchy here
    assert r["qp_ddq_peak"] > 0.5 * r["cf_ddq_peak"], f"{case.name}: the default QP damps after all: {r}"


def test_damped_rows_stay_bounded(runs):
    case, exact, damped = runs
    r = damped.summary()
    assert np.isfinite(damped.qp_ddq).all() and np.isfinite(damped.qp_tau).all()
    assert r["qp_ddq_peak"] <= 3 * r["nominal_ddq"], f"{case.name}: {r}"
    assert r["qp_tau_peak"] <= 3 * r["nominal_tau"], f"{case.name}: {r}"
    assert r["cf_ddq_peak"] > 50 * r["qp_ddq_peak"], f"{case.name}: damping does not matter here: {r}"
    assert r["qp_residual_max"] < 1e-9  # the damped rows are met exactly (their rhs is in M_bm's range)


def test_damping_is_refused_when_negative():
    from rnsqp.tasks import ImposedForce
    with pytest.raises(ValueError, match="damping"):
        ImposedForce("base", damping=-1.0)
