"""The TSID peer benchmark shares one JSON with `rnsqp bench`: writing its case must replace only the
talos/tsid case and keep every other case and the ratios (no TSID needed: the JSON half is stdlib)."""

import importlib.util
import json
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "tsid_talos", Path(__file__).resolve().parents[1] / "benchmarks" / "tsid_talos.py")
tsid_talos = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tsid_talos)


def _case(median):
    return {"name": "talos", "variant": "tsid", "tick_us_median": median, "tick_us_p99": 2 * median}


def test_new_file_gets_the_case(tmp_path):
    out = tmp_path / "sub" / "bench.json"
    tsid_talos.write_case(out, _case(240.0))
    doc = json.loads(out.read_text())
    assert doc == {"cases": [_case(240.0)], "ratios": {}}


def test_replaces_old_tsid_case_and_keeps_the_others(tmp_path):
    out = tmp_path / "bench.json"
    others = [{"name": "talos", "variant": "rnsqp", "tick_us_median": 100.0},
              {"name": "space-arm7", "variant": "tsid", "tick_us_median": 50.0}]
    out.write_text(json.dumps({"cases": [others[0], _case(999.0), others[1]], "ratios": {"talos": {"tsid": 2.0}}}))
    tsid_talos.write_case(out, _case(240.0))
    doc = json.loads(out.read_text())
    assert doc["ratios"] == {"talos": {"tsid": 2.0}}
    assert [c for c in doc["cases"] if c["variant"] == "tsid" and c["name"] == "talos"] == [_case(240.0)]
    assert all(o in doc["cases"] for o in others) and len(doc["cases"]) == 3


def test_broken_json_is_refused_and_left_alone(tmp_path):
    out = tmp_path / "bench.json"
    out.write_text("{not json")
    with pytest.raises(ValueError, match="bench.json"):
        tsid_talos.write_case(out, _case(240.0))
    assert out.read_text() == "{not json"
