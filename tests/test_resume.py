"""Resuming a push bisection (rnsqp.sim.trialstore, issue 12): each trial is saved as it finishes, an interrupted
search run again on the same file simulates only the trials it had not finished and ends on the same bracket,
a trial saved under another key (another model error) is never reused, a failing trial is reported and run once
more; and the settled stance the trials start from is cached per controller model.

The stand-in trial survives every push below 7.3 N (tests/test_bisection.py's); the real ones are balance-sagittal's
bisection cut to 2 rounds of 1 s runs (the push starts at 0.3 s), cheap enough for the default suite.
"""

import json
from dataclasses import dataclass, replace
from types import SimpleNamespace

import numpy as np
import pytest

import rnsqp
from rnsqp.jobs.executor import TrialPool
from rnsqp.sim.bisection import bisect_push
from rnsqp.sim.trialstore import TrialStore

THRESHOLD_N = 7.3
KEY = {"scenario": "toy", "controller": "qp", "duration_s": 4.8, "model_error_pct": None}


@dataclass
class Outcome:
    push_N: float
    survived: bool
    tilt_deg: float  # the measurement that decided it (a stand-in: grows with the push)


def _trial(P: float) -> Outcome:
    return Outcome(P, P < THRESHOLD_N, P / 10.0)


def _store(path, **key) -> TrialStore:
    return TrialStore(path, {**KEY, **key}, lambda o: vars(o).copy(), lambda d: Outcome(**d))


class Counting:
    """A one-at-a-time runner that counts the trials it simulates and, with ``stop_after``, raises after that many
    (an interrupted search: the process killed, a cluster gone)."""

    width = 1

    def __init__(self, stop_after=None):
        self.ran, self.stop_after = [], stop_after

    def map(self, trial, pushes, done=None):
        out = []
        for i, p in enumerate(pushes):
            if self.stop_after is not None and len(self.ran) == self.stop_after:
                raise KeyboardInterrupt("stopped")
            self.ran.append(p)
            out.append(trial(p))
            if done is not None:
                done(i, out[-1])
        return out


def test_an_interrupted_bisection_resumes_to_the_same_bracket_simulating_only_the_missing_trials(tmp_path, capsys):
    # uninterrupted: 6 trials on the 2^6 grid of 24 N, bracket [7.125, 7.5] N; stopped after 2, run again on the
    # same file: the same bracket and outcomes, 4 trials simulated, the 2 finished ones read back (said so)
    full = bisect_push(_trial, 24.0, 6)
    path = tmp_path / "trials.jsonl"
    with pytest.raises(KeyboardInterrupt):
        bisect_push(_trial, 24.0, 6, runner=Counting(stop_after=2), store=_store(path))
    assert len(path.read_text().splitlines()) == 2  # saved as they finished
    again = Counting()
    capsys.readouterr()
    lo, hi, trials = bisect_push(_trial, 24.0, 6, "toy/qp", progress=True, runner=again, store=_store(path))
    assert (lo, hi) == full[:2] == (7.125, 7.5) and trials == full[2]
    assert again.ran == [p.push_N for p in full[2][2:]]  # 4 of 6 simulated
    err = capsys.readouterr().err
    assert "round 1: 12.000 N fell (resumed)" in err and "round 2: 6.000 N survived (resumed)" in err
    assert "round 3: 9.000 N fell -> " in err and "2 of 6 trials resumed" in err
    # a third run simulates nothing
    third = Counting()
    assert bisect_push(_trial, 24.0, 6, runner=third, store=_store(path))[:2] == (7.125, 7.5) and third.ran == []


def test_a_cut_line_is_skipped_with_a_warning_and_its_trial_runs_again(tmp_path):
    # a write cut short (the process killed mid-line): the line is named in a warning, never read as a result
    path = tmp_path / "trials.jsonl"
    bisect_push(_trial, 24.0, 6, store=_store(path))
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:3]) + "\n" + lines[3][: len(lines[3]) // 2])
    again = Counting()
    with pytest.warns(UserWarning, match=r"trials.jsonl:4: unreadable trial line"):
        store = _store(path)
    assert bisect_push(_trial, 24.0, 6, runner=again, store=store)[:2] == (7.125, 7.5)
    assert again.ran == [7.5, 6.75, 7.125]  # 12, 6, 9 N read back; the cut 7.5 N and the two never saved run


def test_a_trial_saved_under_another_key_is_never_reused(tmp_path):
    path = tmp_path / "trials.jsonl"
    bisect_push(_trial, 24.0, 6, store=_store(path))
    other = Counting()
    bisect_push(_trial, 24.0, 6, runner=other, store=_store(path, model_error_pct=5.0))
    assert len(other.ran) == 6  # every trial simulated again
    assert len(path.read_text().splitlines()) == 12  # both searches kept in the file


def _fails_above_15(P: float) -> Outcome:
    if P > 15.0:
        raise RuntimeError("solver blew up")
    return _trial(P)


def test_a_trial_failing_twice_stops_the_search_naming_it_and_its_round_mates_stay_saved(tmp_path, capsys):
    # two workers: round 1 tries 7.875 N and 16.125 N at once; the second fails on both attempts, which stops the
    # search naming it (never dropped), while 7.875 N, finished, is already saved; in one process the same
    path = tmp_path / "trials.jsonl"
    with TrialPool(2) as pool, pytest.raises(RuntimeError, match=r"push 16.125 N failed twice: RuntimeError"):
        bisect_push(_fails_above_15, 24.0, 6, runner=pool, store=_store(path))
    err = capsys.readouterr().err
    assert "push 16.125 N failed (attempt 1)" in err and "push 16.125 N failed (attempt 2)" in err
    saved = [json.loads(x) for x in path.read_text().splitlines()]
    assert [(r["key"]["push_N"], r["outcome"]["survived"]) for r in saved] == [(7.875, False)]
    with pytest.raises(RuntimeError, match=r"push 12.000 N failed twice"):
        bisect_push(lambda P: _fails_above_15(P + 4.0), 24.0, 6)  # InProcess: 12 N (+4 > 15) fails twice
    assert "push 12.000 N failed (attempt 1)" in capsys.readouterr().err


# ---- the real scenario ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sagittal():
    from rnsqp.sims import balance

    # 2 rounds of 1 s (the push acts from 0.3 s), pushes 12 N then 6 N or 18 N
    return replace(balance.trials(balance.SAGITTAL), iters=2, duration=1.0)


def test_balance_trials_read_back_equal_the_simulated_ones_and_another_model_error_is_simulated_anew(sagittal, tmp_path):
    # MuJoCo and the controller are deterministic, so a resumed outcome must equal the simulated one field for
    # field (floats written with all their digits); under a 5 % model error (another key) nothing is reused
    path = tmp_path / "trials.jsonl"
    first = sagittal.max_survived("none", trials_file=path)
    again = Counting()
    second = sagittal.max_survived("none", runner=again, trials_file=path)
    assert again.ran == [] and second == first
    perturbed = Counting()
    with rnsqp.model_error(5.0, seed=1):
        sagittal.max_survived("none", runner=perturbed, trials_file=path)
    assert perturbed.ran == [o.push_N for o in first[2]]
    keys = [json.loads(x)["key"] for x in path.read_text().splitlines()]
    assert [(k["model_error_pct"], k["model_error_seed"]) for k in keys] == [(None, None)] * 2 + [(5.0, 1)] * 2
    assert {k["scenario"] for k in keys} == {"balance-sagittal"} and {k["duration_s"] for k in keys} == {1.0}


# ---- the settled stance -------------------------------------------------------------------------------------
def test_the_settled_stance_is_settled_under_the_active_model_error(monkeypatch):
    # the stiff posture control that settles the stance plans with the controller's model: with a 10 % model
    # error its gravity compensation differs, so the stance it settles in moves (measured 4e-4 rad, ~4x the sag
    # itself; round-off is ~1e-12). The cached stance served under an error must be the one settled under it,
    # never the nominal one a key without the error would serve.
    from rnsqp.sim import loop
    from rnsqp.sims import balance

    monkeypatch.setattr(loop, "_SETTLED", {})
    nominal = balance.settled_state(balance.SAGITTAL)
    with rnsqp.model_error(10.0, seed=1):
        served = balance.settled_state(balance.SAGITTAL)
    monkeypatch.setattr(loop, "_SETTLED", {})
    with rnsqp.model_error(10.0, seed=1):
        fresh = balance.settled_state(balance.SAGITTAL)
    assert np.array_equal(served.q, fresh.q) and np.array_equal(served.v, fresh.v)
    assert np.abs(served.q - nominal.q).max() > 1e-5
    assert balance.settled_state(balance.SAGITTAL).q.tolist() == nominal.q.tolist()  # and back without it


def test_talos_settled_stance_is_keyed_by_the_model_error(monkeypatch):
    # Talos's settling (0.3 s of a 38-dof model) is too slow for the default suite: stand-ins whose "settled" q
    # is the model error the system was made under (as a System reads the active error when it is made)
    from rnsqp.sim import loop
    from rnsqp.sim.trialstore import model_error_key
    from rnsqp.sims import talos

    monkeypatch.setattr(loop, "_SETTLED", {})
    monkeypatch.setattr(talos, "load_talos", lambda: SimpleNamespace(error=model_error_key()))
    monkeypatch.setattr(talos, "make_controller", lambda c, system: SimpleNamespace(ctrl=None))

    def settle(system, ctrl, duration, progress=False):
        pct = 0.0 if system.error is None else system.error[0]
        return SimpleNamespace(log={"q": np.array([[pct]]), "v": np.zeros((1, 1))})

    monkeypatch.setattr(talos, "simulate", settle)
    assert talos.settled_state().q[0] == 0.0
    with rnsqp.model_error(5.0, seed=2):
        assert talos.settled_state().q[0] == 5.0
    assert talos.settled_state().q[0] == 0.0
