"""`rnsqp bench`: the harness's output and its scaling fit (no timing is asserted: timings are measured)."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

from rnsqp.cli import main
from sims import bench, bench_run

CASE_KEYS = {"name", "variant", "tick_us_median", "tick_us_p99", "parts_us", "ticks", "nv", "peak_rss_mb"}


def test_fit_exponent_recovers_a_known_power_law():
    # t = 3 n^2 is exactly linear in log-log: least squares must return p = 2, c = 3 to round-off (1e-9)
    n = np.array([7.0, 14.0, 28.0, 56.0])
    p, c = bench.fit_exponent(n, 3.0 * n**2)
    assert abs(p - 2.0) < 1e-9 and abs(c - 3.0) < 1e-9
    with pytest.raises(ValueError, match="distinct"):
        bench.fit_exponent([7.0, 7.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="positive"):
        bench.fit_exponent([7.0, 14.0], [1.0, -2.0])


def test_chain_model_has_the_generated_sizes_and_masses(tmp_path):
    # 20 kg base + n links of 1 kg; nv = 6 (free base) + n hinges, one motor per hinge
    s = bench.chain_system(14, tmp_path)
    assert (s.nv, s.nu) == (20, 14)
    assert abs(pin.computeTotalMass(s.model) - 34.0) < 1e-12
    assert "base" in s.partitions


def test_bench_quick_writes_the_documented_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    # a talos/tsid row written by benchmarks/tsid_talos.py must survive a rerun
    tsid = {"name": "talos", "variant": "tsid", "tick_us_median": 250.0, "tick_us_p99": 300.0, "ticks": 2000, "nv": 38}
    out.write_text(json.dumps({"cases": [tsid], "ratios": {}}))
    code = main(["bench", "--quick", "--cases", "chain-7", "--variants", "qp,daqp", "--ticks", "10",
                 "--json", str(out)])
    assert code == 0
    doc = json.loads(out.read_text())
    assert set(doc) >= {"cases", "ratios", "scaling"}
    rows = [r for r in doc["cases"] if r["name"] == "chain-7"]
    assert sorted(r["variant"] for r in rows) == ["daqp", "qp"]
    for r in rows:
        assert CASE_KEYS <= set(r), f"missing keys {CASE_KEYS - set(r)}"
        assert set(r["parts_us"]) >= {"dynamics", "task_rows", "solve"}
        for key in ("tick_us_median", "tick_us_p99", "peak_rss_mb"):
            assert r[key] > 0 and math.isfinite(r[key]), (r["variant"], key, r[key])
        assert r["ticks"] == 10 and r["nv"] == 13
        assert all(v is None or (v > 0 and math.isfinite(v)) for v in r["parts_us"].values())
    assert set(doc["ratios"]["chain-7"]) == {"daqp/qp", "qp/baseline"}
    assert [r for r in doc["cases"] if r["variant"] == "tsid"] == [tsid]
    assert "chain-7" in capsys.readouterr().out


def test_bench_rejects_unknown_names():
    with pytest.raises(ValueError, match="nosuch"):
        bench_run.run_bench(["nosuch"], progress=None)
    with pytest.raises(ValueError, match="fastest"):
        bench_run.run_bench(["chain-7"], ["fastest"], progress=None)


def test_command_timing_parts_override_and_extend():
    # a Command's own timing (seconds per part) is taken as is; solve_time_s gives `solve` when timing lacks it
    class Cmd:
        solve_time_s = 2e-3
        timing = {"dynamics": 1e-4, "hard_rows": 5e-5}

    assert bench.command_parts(Cmd()) == {"solve": 2e-3, "dynamics": 1e-4, "hard_rows": 5e-5}
    Cmd.timing = {"solve": 1e-3}
    assert bench.command_parts(Cmd()) == {"solve": 1e-3}
