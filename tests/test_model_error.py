"""Model error (rnsqp.model_error): the controller plans with perturbed inertial parameters, MuJoCo simulates the
file as written, and the reactionless motion degrades with the error as physics says it must."""

from __future__ import annotations

import numpy as np
import pytest

import rnsqp
from rnsqp.jobs import sweep
from rnsqp.sims.registry import SCENARIOS


def _inertias(system):
    m = system.model
    return [(m.inertias[j].mass, np.array(m.inertias[j].lever), np.array(m.inertias[j].inertia))
            for j in range(1, m.njoints)]


def test_each_inertial_parameter_moves_by_at_most_the_percentage_and_mujoco_keeps_the_file():
    exact = rnsqp.load("space-arm7")
    with rnsqp.model_error(5.0, seed=3):
        off = rnsqp.load("space-arm7")
    assert off.model_error.percent == 5.0 and exact.model_error is None
    changes, com_moves, inertia_moves = [], [], []
    for (m0, c0, I0), (m1, c1, I1) in zip(_inertias(exact), _inertias(off)):
        assert abs(m1 / m0 - 1.0) <= 0.05 + 1e-12
        assert np.all(np.abs(c1 - c0) <= 0.05 * np.abs(c0) + 1e-15)  # each CoM coordinate scaled by 1 + e
        s = I1 / np.where(I0 == 0.0, 1.0, I0)
        assert np.allclose(s[I0 != 0.0], s[I0 != 0.0].flat[0]) and abs(s[I0 != 0.0].flat[0] - 1.0) <= 0.05 + 1e-12
        changes.append(abs(m1 / m0 - 1.0))
        nz = np.abs(c0) > 1e-9
        com_moves += list(np.abs(c1[nz] / c0[nz] - 1.0))
        inertia_moves.append(abs(s[I0 != 0.0].flat[0] - 1.0))
    # a uniform draw in [-5 %, 5 %] stays under 1 % on 8 draws with probability 0.2^8 ~ 3e-6: each kind moves
    assert max(changes) > 0.01 and max(com_moves) > 0.01 and max(inertia_moves) > 0.01
    # MuJoCo's model is the file's: the physics does not see the error
    assert np.array_equal(off.mj_model.body_mass, exact.mj_model.body_mass)
    assert np.array_equal(off.mj_model.body_inertia, exact.mj_model.body_inertia)
    # so the control model's mass matrix differs from MuJoCo's: by at most the 5 % (a sum of parameters each off
    # by <= 5 %, plus the armature, not perturbed), and by more than round-off (1e-3: the parameters move by > 1 %)
    q, v = exact.keyframe().q, np.zeros(exact.nv)
    M0, M1 = exact.dynamics(q, v).M, off.dynamics(q, v).M
    rel = np.linalg.norm(M1 - M0) / np.linalg.norm(M0)
    assert 1e-3 < rel < 0.05


def test_the_draw_is_seeded_and_zero_percent_is_the_file():
    with rnsqp.model_error(5.0, seed=1):
        a, b = rnsqp.load("space-arm7"), rnsqp.load("space-arm7")
    with rnsqp.model_error(5.0, seed=2):
        c = rnsqp.load("space-arm7")
    with rnsqp.model_error(0.0):
        z = rnsqp.load("space-arm7")
    exact = rnsqp.load("space-arm7")
    mass = lambda s: np.array([i[0] for i in _inertias(s)])
    assert np.array_equal(mass(a), mass(b)) and not np.array_equal(mass(a), mass(c))
    assert np.array_equal(mass(z), mass(exact))
    with pytest.raises(ValueError, match="percentage"):
        with rnsqp.model_error(120.0):
            pass


def test_reactionless_motion_under_model_error_leaks_a_small_reaction():
    # The RNS of a wrong model is not the plant's: the base turns, more than the exact model's round-off
    # (~1e-8 deg in 1 s) by orders of magnitude, yet with 5 % error it still removes most of the reaction of
    # the same scenario without the RNS (none: the wrist joint alone). Measured: 3.5e-8, 3.0e-5 and 1.8e-3 deg.
    scen = SCENARIOS["space-arm7"]
    exact = scen.run(controller="qp", duration=1.0, out=None, progress=False).metrics
    with rnsqp.model_error(5.0, seed=1):
        off = scen.run(controller="qp", duration=1.0, out=None, progress=False).metrics
    none = scen.run(controller="none", duration=1.0, out=None, progress=False).metrics
    assert off["model_error_pct"] == 5.0 and exact["model_error_pct"] == 0.0
    assert off["base_attitude_max_deg"] > 100 * exact["base_attitude_max_deg"]
    assert off["base_attitude_max_deg"] < 0.1 * none["base_attitude_max_deg"]


def test_a_sweep_has_model_error_and_seed_axes(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[grid]\nscenario = ["space-arm7"]\ncontroller = ["qp"]\nmodel_error = [0, 5]\nseed = [0, 1]\n')
    pts = sweep.points(sweep.read_spec(spec))
    assert [(p["model_error"], p["seed"]) for p in pts] == [(0.0, 0), (0.0, 1), (5.0, 0), (5.0, 1)]
    spec.write_text('[grid]\nscenario = ["space-arm7"]\nmodel_error = [150]\n')
    with pytest.raises(ValueError, match="model_error"):
        sweep.read_spec(spec)


def test_the_main_jobs_model_error_study_reports_what_its_runs_measured(tmp_path):
    """The full-length job's study (jobs/model_error_study.py): each table cell is the headline metric of the run
    at that error, a run made with the same model error directly gives the same number (deterministic runs), the
    reaction leaks with the error (space-arm7's base rotation at 5 % > 10x the exact model's: measured 9.9e-6 vs
    3.5e-8 deg), and report.html shows the table; a quick job's report says the study did not run."""
    from rnsqp.jobs.claims import format_value
    from rnsqp.jobs.html import write_report
    from rnsqp.jobs.model_error_study import run_study, table
    from rnsqp.jobs.runall import run_one

    assert run_study(tmp_path, ["space-arm7"], workers=1, progress=False, errors=(0.0, 5.0)) == 0
    (row,) = table(tmp_path, ["space-arm7"], errors=(0.0, 5.0))
    assert (row.metric, row.controller) == ("base_attitude_max_deg", "qp")
    direct = run_one("space-arm7", "qp", tmp_path / "direct", duration=SCENARIOS["space-arm7"].quick_duration_s,
                     render=False, model_error=(5.0, 0))
    assert row.values[5.0] == direct["base_attitude_max_deg"]
    assert row.values[5.0] > 10 * row.values[0.0] and row.bad_ticks[5.0] == (0, 0)
    page = write_report(tmp_path, quick=False).read_text()
    assert "model-error-table" in page and f"<td>{format_value(row.values[5.0])}</td>" in page
    quick = tmp_path / "quick"
    quick.mkdir()
    assert "Not run" in write_report(quick, quick=True).read_text()
