"""rnsqp.sim.bisection: the bisection over a push's magnitude behind S6's ``max_push_survived_N``."""

from types import SimpleNamespace

from rnsqp.sim.bisection import bisect_push


def _trial(P: float) -> SimpleNamespace:
    # a stand-in closed loop that survives every push below 7.3 N
    return SimpleNamespace(push_N=P, survived=P < 7.3)


def test_the_bisection_brackets_the_largest_push_survived_to_its_resolution(capsys):
    # (largest survived, smallest fallen) enclose the threshold and are hi / 2**iters apart (24 N / 2^6 = 0.375 N,
    # the balance scenarios' resolution); each midpoint is tried once, in order
    lo, hi, trials = bisect_push(_trial, 24.0, 6)
    assert lo < 7.3 <= hi and hi - lo == 24.0 / 2**6
    assert [t.push_N for t in trials] == [12.0, 6.0, 9.0, 7.5, 6.75, 7.125]
    assert capsys.readouterr().err == ""  # no progress asked, none shown


def test_a_bisection_with_progress_reports_every_trial_on_stderr(capsys):
    # a bisection is a long run (each trial a closed loop): with progress each trial's push and verdict is a line
    bisect_push(_trial, 24.0, 3, "balance-sagittal/qp", progress=True)
    assert capsys.readouterr().err.splitlines() == ["  balance-sagittal/qp: push 12.000 N -> fell",
                                                    "  balance-sagittal/qp: push 6.000 N -> survived",
                                                    "  balance-sagittal/qp: push 9.000 N -> fell"]
