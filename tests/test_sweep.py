"""rnsqp sweep: the same grid gives the same metrics on local processes and on a Dask LocalCluster (two
workers); a finished sweep resumes without running a point again; a failing point is retried once, then
reported as failed in the table and the exit code, never dropped.

Physics: space-attitude runs for 0.1 s and 0.2 s (qp, none). MuJoCo and the solvers are deterministic, so
the non-timing metrics must agree exactly between the two executions (tolerance 0, compared as CSV text).
"""

import csv

import pytest

from rnsqp.jobs import sweep
from rnsqp.jobs.claims import is_timing

SPEC = """
[grid]
scenario = ["space-attitude"]
controller = ["qp", "none"]
duration = [0.1, 0.2]
[output]
plot = ["base_attitude_final_deg"]
"""


def _rows(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if not is_timing(k)} for r in rows]


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("local")
    spec = d / "spec.toml"
    spec.write_text(SPEC)
    code, csv_path = sweep.run_sweep(spec, d / "out", workers=2, progress=False)
    return code, csv_path, spec


def test_local_sweep_table_and_plot(local_sweep):
    code, csv_path, _ = local_sweep
    rows = _rows(csv_path)
    assert code == 0 and len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    assert {(r["controller"], r["duration"]) for r in rows} == {("qp", "0.1"), ("qp", "0.2"), ("none", "0.1"), ("none", "0.2")}
    # the attitude feedback (qp) reduces the 1 deg error; without it (none) the error stays ~1 deg
    att = {(r["controller"], r["duration"]): float(r["base_attitude_final_deg"]) for r in rows}
    assert att[("qp", "0.2")] < att[("qp", "0.1")] < 1.0 - 1e-3
    assert abs(att[("none", "0.2")] - 1.0) < 0.01
    assert (csv_path.parent / "base_attitude_final_deg.png").is_file()


def test_resume_runs_nothing_again(local_sweep, monkeypatch):
    _, csv_path, spec = local_sweep
    calls = []
    monkeypatch.setattr(sweep, "run_point", lambda p, out: calls.append(p))
    code, again = sweep.run_sweep(spec, csv_path.parent, workers=1, progress=False)
    assert code == 0 and calls == [] and _rows(again) == _rows(csv_path)


def test_an_interrupted_sweep_runs_only_the_points_not_finished(local_sweep, tmp_path, monkeypatch):
    # a sweep stopped after 3 of its 4 points (the 4th's metrics.json never written): run again into the same
    # folder it runs that point alone, and the table equals the uninterrupted one (deterministic runs)
    import shutil

    _, csv_path, spec = local_sweep
    out = tmp_path / "out"
    shutil.copytree(csv_path.parent, out)
    missing = sweep.points(sweep.read_spec(spec))[3]
    (out / "points" / sweep.point_id(missing) / "metrics.json").unlink()
    calls, real = [], sweep.run_point
    monkeypatch.setattr(sweep, "run_point", lambda p, o: calls.append(p) or real(p, o))
    code, again = sweep.run_sweep(spec, out, workers=1, progress=False)
    assert code == 0 and calls == [missing] and _rows(again) == _rows(csv_path)


def test_dask_local_cluster_gives_the_local_results(local_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, csv_path, spec = local_sweep
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        code, dask_csv = sweep.run_sweep(spec, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    a, b = _rows(csv_path), _rows(dask_csv)
    assert code == 0
    assert a == b


def test_failing_point_is_retried_once_and_reported(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('[grid]\nscenario = ["space-attitude"]\ncontroller = ["qp"]\nduration = [0.05]\n'
                    '[grid.params]\nno_such_gain = [1.0]\n')
    code, csv_path = sweep.run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    rows = _rows(csv_path)
    err = capsys.readouterr().err
    assert code == 1 and rows[0]["status"] == "failed" and "no_such_gain" in rows[0]["error"]
    assert "attempt 1" in err and "attempt 2" in err


def test_spec_errors_name_the_offender(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[grid]\nscenario = ["no-such-scenario"]\n')
    with pytest.raises(ValueError, match="no-such-scenario"):
        sweep.read_spec(spec)
    spec.write_text('[grid]\nscenario = ["space-attitude"]\nseeds = [1]\n')
    with pytest.raises(ValueError, match="seeds"):
        sweep.read_spec(spec)


def test_parquet_table_holds_the_csv_values_typed(local_sweep):
    # the same finished sweep written as Parquet (a resume: no point runs again) holds, cell for cell, what the
    # CSV holds (floats round-trip exactly in both: CSV writes repr, Parquet stores the double), with typed
    # columns (numbers as numbers, a missing value as null where the CSV has an empty cell)
    pq = pytest.importorskip("pyarrow.parquet")
    _, csv_path, spec = local_sweep
    code, pq_path = sweep.run_sweep(spec, csv_path.parent, workers=1, progress=False, fmt="parquet")
    table = pq.read_table(pq_path)
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    assert code == 0 and pq_path.name == "sweep.parquet" and table.column_names == list(rows[0])
    as_text = [{k: "" if v is None else str(v) for k, v in r.items()} for r in table.to_pylist()]
    assert as_text == rows
    assert str(table.schema.field("duration").type) == "double"
    assert str(table.schema.field("base_attitude_final_deg").type) == "double"


def test_an_unknown_table_format_is_refused_by_name(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    with pytest.raises(ValueError, match="xlsx"):
        sweep.run_sweep(spec, tmp_path / "out", workers=1, progress=False, fmt="xlsx")


def _dies_at_one(x: int) -> int:
    """x squared in a worker, except that the worker process given 1 dies (as a crash in compiled code would)."""
    import os
    import time

    if x == 1:  # after the others are done (0, 2, 3 take 0.6 s on the other worker)
        time.sleep(1.5)
        os._exit(3)
    time.sleep(0.2)
    return x * x


def test_a_worker_that_dies_is_a_failed_call_not_a_crashed_sweep():
    """A local worker process dying (a segfault in MuJoCo or Pinocchio, a kill) breaks the pool: the calls not
    finished then come back as ``lost`` results (the sweep and the bisections retry those once, then report
    them), the others keep their results, and the next map runs on a fresh pool."""
    from rnsqp.jobs.executor import Executor

    with Executor(2) as ex:
        res = ex.map(_dies_at_one, [0, 1, 2, 3], lost=lambda x, why: ("lost", x, why))
        assert res[1][:2] == ("lost", 1) and "worker process died" in res[1][2]
        assert (res[0], res[2], res[3]) == (0, 4, 9)  # finished before the pool broke: kept
        assert ex.map(_dies_at_one, [2, 3], lost=lambda x, why: ("lost", x)) == [4, 9]  # a fresh pool


def test_a_full_length_point_runs_the_scenario_as_run_all_does(tmp_path, monkeypatch):
    """duration = "full": the point is the scenario's full-length run (run_one with no duration and not quick,
    which runs the push bisection of a balance scenario), so a sweep can grid bisections over model error and
    seed; a number stays a number of seconds; anything else is refused naming the value."""
    from rnsqp.jobs import runall

    seen = []

    def fake_one(name, controller, out, quick=True, duration=None, **kw):
        seen.append((name, controller, quick, duration, kw.get("model_error")))
        return {"max_push_survived_N": 1.0 if not quick else None}

    monkeypatch.setattr(runall, "run_one", fake_one)
    spec = tmp_path / "full.toml"
    spec.write_text('[grid]\nscenario = ["balance-sagittal"]\ncontroller = ["qp"]\nduration = ["full", 0.5]\n'
                    'model_error = [5]\nseed = [0, 1]\n')
    code, csv_path = sweep.run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    assert code == 0
    assert seen == [("balance-sagittal", "qp", False, None, (5.0, 0)), ("balance-sagittal", "qp", False, None, (5.0, 1)),
                    ("balance-sagittal", "qp", True, 0.5, (5.0, 0)), ("balance-sagittal", "qp", True, 0.5, (5.0, 1))]
    assert [r["duration"] for r in _rows(csv_path)] == ["full", "full", "0.5", "0.5"]
    spec.write_text('[grid]\nscenario = ["balance-sagittal"]\nduration = ["long"]\n')
    with pytest.raises(ValueError, match="long"):
        sweep.read_spec(spec)
