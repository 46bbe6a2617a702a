"""The regression gate (jobs/compare.py) and the claims' verdicts (jobs/claims.py) on small made-up folders.

The physics-free facts: a worse change beyond tolerance in the declared direction fails the gate, a better
one or one inside the tolerance does not, timing never counts, a missing run fails, and the claims table
decides relative targets from the other controller's number.
"""

import json

from pathlib import Path

from rnsqp.jobs import compare
from rnsqp.jobs.claims import CLAIMS, Target, evaluate, is_timing
from rnsqp.sims.registry import SCENARIOS

ROOT = Path(__file__).resolve().parents[1]


def _folder(root, runs):
    for (scen, ctrl), m in runs.items():
        d = root / scen / ctrl
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(json.dumps(m))
    return root


def _gate(tmp_path, base, res, tol=None):
    b = _folder(tmp_path / "base", base)
    r = _folder(tmp_path / "res", res)
    args = type("A", (), {"baseline": str(b), "results": str(r), "tolerance": tol, "update": False})
    return compare.cmd_compare(args)


BASE = {("space-arm7", "qp"): {"base_attitude_max_deg": 1e-3, "ee_travel_m": 0.1, "nan_ticks": 0,
                               "tick_us_median": 100.0, "partition": "base"}}


def test_worse_beyond_tolerance_fails_and_better_passes(tmp_path):
    worse = {k: dict(v, base_attitude_max_deg=2e-3) for k, v in BASE.items()}  # lower is better: doubled
    assert _gate(tmp_path / "a", BASE, worse) == 1
    better = {k: dict(v, base_attitude_max_deg=1e-4, ee_travel_m=0.2) for k, v in BASE.items()}
    assert _gate(tmp_path / "b", BASE, better) == 0
    # 3 % worse is inside the default 5 % relative tolerance
    small = {k: dict(v, ee_travel_m=0.097) for k, v in BASE.items()}
    assert _gate(tmp_path / "c", BASE, small) == 0
    # higher is better for ee_travel_m: 10 % less travel fails
    less = {k: dict(v, ee_travel_m=0.09) for k, v in BASE.items()}
    assert _gate(tmp_path / "d", BASE, less) == 1


def test_signed_error_is_judged_by_its_magnitude(tmp_path):
    base = {("flexible-base", "qp"): {"damping_ratio_error_rel": -0.02}}
    assert _gate(tmp_path / "a", base, {("flexible-base", "qp"): {"damping_ratio_error_rel": -0.04}}) == 1
    assert _gate(tmp_path / "b", base, {("flexible-base", "qp"): {"damping_ratio_error_rel": 0.01}}) == 0


def test_timing_is_never_gated_and_missing_run_fails(tmp_path):
    slow = {k: dict(v, tick_us_median=1e6) for k, v in BASE.items()}
    assert _gate(tmp_path / "a", BASE, slow) == 0
    other = {("space-ets7", "qp"): {"nan_ticks": 0}}
    assert _gate(tmp_path / "b", BASE, other) == 1


def test_number_becoming_null_is_a_regression(tmp_path):
    gone = {k: dict(v, ee_travel_m=None) for k, v in BASE.items()}
    assert _gate(tmp_path, BASE, gone) == 1


def test_tolerance_file_overrides_and_rejects_unknown_keys(tmp_path):
    worse = {k: dict(v, base_attitude_max_deg=2e-3) for k, v in BASE.items()}
    tol = tmp_path / "tol.toml"
    tol.write_text('["space-arm7"]\nbase_attitude_max_deg = { rel = 1.5 }\n')
    assert _gate(tmp_path / "a", BASE, worse, str(tol)) == 0
    bad = tmp_path / "bad.toml"
    bad.write_text('[default]\nrelative = 0.1\n')
    assert _gate(tmp_path / "b", BASE, worse, str(bad)) == 2


def test_update_writes_metrics_without_timing(tmp_path):
    res = _folder(tmp_path / "res", BASE)
    n = compare.update(tmp_path / "baseline", res)
    assert n == 1
    kept = json.loads((tmp_path / "baseline" / "space-arm7" / "qp" / "metrics.json").read_text())
    assert "tick_us_median" not in kept and kept["ee_travel_m"] == 0.1


def test_relative_target_reads_the_other_controller():
    t = Target("base_attitude_max_deg", "qp", "<=", of="none", factor=0.01)
    v = evaluate(t, {"qp": {"base_attitude_max_deg": 1e-6}, "none": {"base_attitude_max_deg": 1e-3}}, quick=True)
    assert v.status == "met" and abs(v.bound - 1e-5) < 1e-18
    v = evaluate(t, {"qp": {"base_attitude_max_deg": 1e-4}, "none": {"base_attitude_max_deg": 1e-3}}, quick=True)
    assert v.status == "missed"
    full = Target("ee_travel_m", "qp", ">=", 0.1, full_only=True)
    assert evaluate(full, {"qp": {"ee_travel_m": None}}, quick=True).status == "not decided"
    assert evaluate(full, {"qp": {}}, quick=False).status == "no data"


def test_every_claim_names_a_registered_scenario_and_its_controllers():
    from rnsqp.sims.registry import SCENARIOS

    for name, claim in CLAIMS.items():
        assert name in SCENARIOS, name
        for t in claim.targets:
            assert t.controller in SCENARIOS[name].controllers, (name, t.controller)
            assert t.of is None or t.of in SCENARIOS[name].controllers, (name, t.of)


def test_every_metric_a_report_shows_is_recorded():
    """The metrics each scenario's report shows (its targets' and jobs/claims.py REPORTED) are ones its quick
    runs record (the repository baseline; timing metrics are never kept there): a misspelt key would
    otherwise show as an empty row."""
    from rnsqp.jobs.claims import REPORTED, shown

    base = compare.load(ROOT / "baseline")
    assert set(REPORTED) <= set(SCENARIOS)
    for name in SCENARIOS:
        recorded = set().union(*(m for (s, _), m in base.items() if s == name))
        missing = [k for k in shown(name) if k not in recorded and not is_timing(k)]
        assert not missing, f"{name}: shown but never recorded: {missing}"
