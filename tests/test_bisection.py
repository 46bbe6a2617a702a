"""rnsqp.sim.bisection: the search over a push's magnitude behind S6's ``max_push_survived_N``, one push per
round (the plain bisection) or a round's pushes at once on the sweep's executor (jobs/executor.py TrialPool)."""

from types import SimpleNamespace

import pytest

from rnsqp.jobs.executor import TrialPool
from rnsqp.sim.bisection import bisect_push, grid_candidates

THRESHOLD_N = 7.3


def _trial(P: float) -> SimpleNamespace:
    # a stand-in closed loop that survives every push below 7.3 N
    return SimpleNamespace(push_N=P, survived=P < THRESHOLD_N)


class _Wide:
    """A runner of ``width`` that evaluates in this process and records each round's pushes."""

    def __init__(self, width):
        self.width, self.rounds = width, []

    def map(self, trial, pushes):
        self.rounds.append(list(pushes))
        return [trial(p) for p in pushes]


def test_the_bisection_brackets_the_largest_push_survived_to_its_resolution(capsys):
    # (largest survived, smallest fallen) enclose the threshold and are hi / 2**iters apart (24 N / 2^6 = 0.375 N,
    # the balance scenarios' resolution); each midpoint is tried once, in order
    lo, hi, trials = bisect_push(_trial, 24.0, 6)
    assert lo < THRESHOLD_N <= hi and hi - lo == 24.0 / 2**6
    assert [t.push_N for t in trials] == [12.0, 6.0, 9.0, 7.5, 6.75, 7.125]
    assert capsys.readouterr().err == ""  # no progress asked, none shown


@pytest.mark.parametrize("width", [2, 3, 5])
def test_a_wider_search_gives_the_same_bracket_in_fewer_rounds(width):
    # monotone survival: every width ends on the grid step that holds the threshold, [7.125, 7.5] N, the plain
    # bisection's; each round tries at most `width` pushes, all on the grid hi * j / 2**iters, none twice
    runner = _Wide(width)
    lo, hi, trials = bisect_push(_trial, 24.0, 6, runner=runner)
    assert (lo, hi) == bisect_push(_trial, 24.0, 6)[:2] == (7.125, 7.5)
    pushes = [p for r in runner.rounds for p in r]
    assert all(len(r) <= width for r in runner.rounds) and len(set(pushes)) == len(pushes)
    assert all((p * 64 / 24.0).is_integer() for p in pushes) and [t.push_N for t in trials] == pushes
    # each round cuts the bracket (n grid steps) to at most ceil(n / (width + 1)) steps: fewer rounds than 6
    assert len(runner.rounds) < 6


def test_the_bracket_ends_at_the_range_when_every_push_survives_or_none_does():
    assert bisect_push(lambda P: SimpleNamespace(survived=True), 24.0, 4, runner=_Wide(2))[:2] == (22.5, 24.0)
    assert bisect_push(lambda P: SimpleNamespace(survived=False), 24.0, 4, runner=_Wide(2))[:2] == (0.0, 1.5)


def test_grid_candidates_are_evenly_spaced_inside_the_bracket():
    assert grid_candidates(0, 64, 1) == [32]  # the midpoint
    assert grid_candidates(0, 64, 2) == [21, 43]  # thirds, rounded
    assert grid_candidates(4, 7, 5) == [5, 6]  # fewer interior points than workers: all of them
    assert grid_candidates(4, 5, 2) == []


def test_a_search_with_progress_reports_every_round_on_stderr(capsys):
    # a search is a long run (each trial a closed loop): with progress each round's pushes, verdicts and bracket
    bisect_push(_trial, 24.0, 3, "balance-sagittal/qp", progress=True)
    assert capsys.readouterr().err.splitlines() == [
        "  balance-sagittal/qp: round 1: 12.000 N fell -> [0.000, 12.000] N",
        "  balance-sagittal/qp: round 2: 6.000 N survived -> [6.000, 12.000] N",
        "  balance-sagittal/qp: round 3: 9.000 N fell -> [6.000, 9.000] N"]
    bisect_push(_trial, 24.0, 2, "b/none", progress=True, runner=_Wide(3))
    assert capsys.readouterr().err.splitlines() == ["  b/none: round 1: 6.000 N survived, 12.000 N fell, "
                                                    "18.000 N fell -> [6.000, 12.000] N"]


def test_bad_search_arguments_are_refused_by_name():
    with pytest.raises(ValueError, match="balance-x.*iters"):
        bisect_push(_trial, 24.0, 0, "balance-x")


# ---- on worker processes (the sweep's executor) ----------------------------------------------------------
def _model_error_seen(P: float):
    from rnsqp.model_error import active

    return SimpleNamespace(push_N=P, survived=P < THRESHOLD_N, error=active())


_FAILS_LEFT = {"n": 0}


def _flaky(P: float):
    if P == 12.0 and _FAILS_LEFT["n"] > 0:
        _FAILS_LEFT["n"] -= 1
        raise RuntimeError("solver blew up")
    return _trial(P)


def test_two_worker_processes_give_the_bracket_of_one_and_carry_the_model_error():
    # the workers are other processes: the outcomes come back in order, and the controller's model error of
    # the parent (rnsqp.model_error) is active in them too (a trial there plans with the same model)
    import rnsqp

    with TrialPool(2) as pool, rnsqp.model_error(5.0, seed=3):
        lo, hi, trials = bisect_push(_model_error_seen, 24.0, 6, runner=pool)
    assert (lo, hi) == (7.125, 7.5)
    assert {(t.error.percent, t.error.seed) for t in trials} == {(5.0, 3)}


def test_a_failing_trial_is_run_once_more_then_stops_the_search_naming_its_push(capsys):
    _FAILS_LEFT["n"] = 1  # in this process (one worker): fails once, the retry passes
    assert bisect_push(_flaky, 24.0, 6, runner=TrialPool(1))[:2] == (7.125, 7.5)
    assert "push 12.000 N failed (attempt 1)" in capsys.readouterr().err
    _FAILS_LEFT["n"] = 2
    with pytest.raises(RuntimeError, match=r"push 12.000 N failed twice: RuntimeError: solver blew up"):
        bisect_push(_flaky, 24.0, 6, runner=TrialPool(1))


@pytest.mark.slow
def test_balance_sagittal_bisection_on_two_workers_gives_the_bracket_of_one():
    # a real case, cut to 2^4 grid steps (1.5 N) to stay cheap: balance-sagittal with the stiff posture (`none`)
    # falls between 9.0 and 9.375 N (full resolution, measured), so on the 1.5 N grid every width must end on
    # [9.0, 10.5] N; a push tried by both searches gives the same outcome to the last bit (MuJoCo and the
    # controller are deterministic, and a worker process plans with the same model)
    from dataclasses import replace

    from rnsqp.sims import balance

    trials = replace(balance.trials(balance.SAGITTAL), iters=4)
    lo1, hi1, one = trials.max_survived("none")
    with TrialPool(2) as pool:
        lo2, hi2, two = trials.max_survived("none", runner=pool)
    assert (lo1, hi1) == (lo2, hi2) == (9.0, 10.5)
    common = {o.push_N for o in one} & {o.push_N for o in two}
    assert common >= {9.0, 10.5}
    by_push = {o.push_N: o for o in two}
    assert all(vars(o) == vars(by_push[o.push_N]) for o in one if o.push_N in common)


def test_a_dask_cluster_runs_a_round_on_its_threads_with_the_bracket_of_one():
    # the Dask path of the executor (threads in this process: the toy trial needs no import in a worker); width is
    # the cluster's thread count, 2, so the 2^6 grid takes the 2-wide rounds (fewer than 6) and ends on [7.125, 7.5]
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster:
        with TrialPool(1, cluster.scheduler_address) as pool:
            assert pool.width == 2
            lo, hi, trials = bisect_push(_trial, 24.0, 6, runner=pool)
    assert (lo, hi) == (7.125, 7.5) and len(trials) > 6


def test_run_all_on_full_length_gives_the_bisection_runs_the_workers(monkeypatch, tmp_path):
    # `rnsqp run all --workers 2` on full length: the runs without a bisection go to the worker processes, the
    # runs with one run here one by one, each with a 2-wide TrialPool for its trials (dispatch only: the runs
    # themselves are stand-ins); on --quick (no bisection) every run goes to the workers as before
    from rnsqp.jobs import runall

    seen, parallel = [], []

    def fake_one(name, c, out, quick=True, progress=False, model_error=None, trial_runner=None, **kw):
        seen.append((name, c, None if trial_runner is None else trial_runner.width))
        return {"nan_ticks": 0}

    def fake_parallel(jobs, *a, **kw):
        parallel.extend(jobs)
        return 0

    monkeypatch.setattr(runall, "run_one", fake_one)
    monkeypatch.setattr(runall, "_run_parallel", fake_parallel)
    monkeypatch.setattr("rnsqp.jobs.html.write_report", lambda out, **kw: out / "report.html")
    names = ["balance-sagittal", "space-attitude", "talos-balance"]
    assert runall.run_all(tmp_path, quick=False, scenarios=names, progress=False, workers=2) == 0
    ctrls = {n: runall.SCENARIOS[n].controllers for n in names}
    assert seen == [(n, c, 2) for n in ("balance-sagittal", "talos-balance") for c in ctrls[n]]
    assert parallel == [("space-attitude", c) for c in ctrls["space-attitude"]]
    seen.clear(), parallel.clear()
    assert runall.run_all(tmp_path, quick=True, scenarios=names, progress=False, workers=2) == 0
    assert seen == [] and parallel == [(n, c) for n in names for c in ctrls[n]]
