"""S2 (flexible-base) and S3 (macro-mini) scenarios of sims/flexible.py: short MuJoCo runs, physical facts of issue 4.

Runs are 1–3 s of simulated time at 1 kHz (2–5 ms per tick): a few seconds of CPU each.
"""

import math

import mujoco
import numpy as np
import pytest

import rnsqp
from rnsqp.sims import flexible as F
from rnsqp.sims.registry import SCENARIOS


@pytest.fixture(scope="module")
def fb():
    return {c: SCENARIOS["flexible-base"].run(c, duration=2.5, progress=False) for c in ("qp", "none")}


@pytest.fixture(scope="module")
def mm():
    return {c: SCENARIOS["macro-mini"].run(c, duration=2.5, progress=False) for c in ("qp", "none")}


def test_flexible_base_design_is_meaningful_and_the_equilibrium_shift_agrees_with_mujoco():
    s = rnsqp.load("flexible-base")
    p = s.partition("base")
    des = F.flexible_base_design(s, p)
    # (Eq. 24 without injection is checked against MuJoCo's free decay in the damping-ratio test below.) The gain asks only for forces in the 4 well-conditioned directions, is symmetric PSD, and gives the
    # measured (dominant, y-rocking) mode a damping ratio in the meaningful range
    P = des.U_r @ des.U_r.T
    assert np.abs(des.G_b - P @ des.G_b @ P).max() < 1e-9 * np.abs(des.G_b).max()
    assert np.linalg.eigvalsh(des.G_b).min() > -1e-9 * np.abs(des.G_b).max()
    assert 0.3 <= des.eq24[1] <= 0.7
    # E = -K^-1 dg_b/dtheta is MuJoCo's equilibrium shift: with the arm moved 0.05 rad (random), the base
    # rows' static force (springs minus gravity, MuJoCo) at X_eq = E dtheta is second order in dtheta, so
    # >10x smaller than with the base left at home (measured 59x)
    m, d = s.mj_model, mujoco.MjData(s.mj_model)
    b, a = list(p.base), list(p.active)
    dth = 0.05 * np.random.default_rng(0).normal(size=len(a))

    def static_force(xb):
        q = s.keyframe().q.copy()
        q[b] = xb
        q[a] += dth
        d.qpos[:], d.qvel[:] = s.bridge.qpos_from_q(q), 0.0
        mujoco.mj_forward(m, d)
        return (d.qfrc_passive - d.qfrc_bias)[b]

    assert np.linalg.norm(static_force(des.model.E @ dth)) < 0.1 * np.linalg.norm(static_force(np.zeros(6)))


def test_flexible_base_damping_ratio_matches_eq24(fb):
    qp, none = fb["qp"].metrics, fb["none"].metrics
    print(f"\nzeta measured/predicted: qp {qp['damping_ratio_measured']:.4f}/{qp['damping_ratio_predicted']:.4f}, "
          f"none {none['damping_ratio_measured']:.4f}/{none['damping_ratio_predicted']:.4f}; "
          f"qp settles (5%) at {qp['settling_time_s']:.2f} s")
    for m in (qp, none):
        assert m["nan_ticks"] == 0 and m["infeasible_ticks"] == 0 and not m["binding_ticks"]
    # the method, on the undamped base (2.5 s = 3.4 cycles, decay to 62%): MuJoCo's free decay has Eq. 24's
    # (open-loop) damping ratio within 5% and its frequency within 2%: the linearisation (springs + gravity
    # stiffness at home) errs by O(amplitude^2) ~ 1e-4 at 1 deg; the fit over 3.4 cycles of a lightly damped
    # mode resolves the frequency far better than the damping, which a 62% decay leaves weakly determined
    assert none["damping_ratio_measured"] == pytest.approx(none["damping_ratio_predicted"], rel=0.05)
    assert none["damping_ratio_measured_frequency_hz"] == pytest.approx(none["damping_ratio_predicted_frequency_hz"],
                                                                         rel=0.02)
    # issue target: within 10% of Eq. 24 with the chosen G_b (measured -3.4%; the slow centering and the
    # rank-4 restriction are the known departures, the linear model puts them at ~+-5%)
    assert 0.3 <= qp["damping_ratio_predicted"] <= 0.7
    assert qp["damping_ratio_measured"] == pytest.approx(qp["damping_ratio_predicted"], rel=0.10)
    # QP = the closed form (Eq. 23 on the same terms) on every tick: no inequality binds; solver ~1e-12
    assert qp["qp_vs_closed_form_max"] < 1e-8


def test_flexible_base_settles_and_the_arm_comes_back(fb):
    qp, none = fb["qp"], fb["none"]
    e_qp, e_none = qp.log["deflection_norm"], none.log["deflection_norm"]
    i = int(np.searchsorted(qp.t, 2.2))
    # damped: inside the 5% band from ~2.0 s (the full run: settling_time_s); undamped (zeta 0.029): the
    # envelope at 2.2 s is e^(-0.029*8.5*2.2) = 58% of the start, so the peak over the last period is > 40%
    assert np.all(e_qp[i:] < 0.05 * e_qp[0])
    assert np.max(e_none[i:]) > 0.4 * e_none[0]
    # the centering returns the absorbed momentum: the arm stays within 0.2 rad of home (measured 0.08) and slow
    assert qp.metrics["arm_excursion_max_rad"] < 0.2 and qp.metrics["arm_joint_speed_peak_rad_s"] < 1.0
    # the truncation stays well defined along the run: s4/s5 of M_bm + M_b E keeps its ~20x gap (> 5)
    assert qp.metrics["coupling_sv_gap_min"] > 5.0


def test_flexible_base_closed_form_controller_follows_the_same_path(fb):
    cf_run = SCENARIOS["flexible-base"].run("closed-form", duration=1.0, progress=False)
    n = len(cf_run.t)
    a, b = cf_run.log["base_deflection"], fb["qp"].log["base_deflection"][:n]
    # the two send the same torques to ~1e-13 relative: the MuJoCo paths agree far below the 1e-3 deg of
    # deflection resolution asserted here
    assert np.abs(a - b).max() < 1e-6
    assert cf_run.metrics["nan_ticks"] == 0


def test_macro_mini_damps_the_macro_vibration_during_the_swing(mm):
    qp, none = mm["qp"], mm["none"]
    for r in (qp, none):
        assert r.metrics["nan_ticks"] == 0 and r.metrics["infeasible_ticks"] == 0
    # peak macro deflection (norm of q1..q3) over 1.0-2.5 s, over the initial
    amp = {}
    for c, r in mm.items():
        nrm = r.log["macro_deflection_norm_mrad"]
        amp[c] = nrm[(r.t >= 1.0) & (r.t <= 2.5)].max() / nrm[0]
    print(f"\nmacro peak deflection over 1.0-2.5 s / initial: qp {amp['qp']:.3f}, none {amp['none']:.3f}")
    # none: free decay (zeta 0.017-0.028): every mode keeps > 70% of its amplitude up to 2.5 s and the
    # norm returns near its start (measured 0.87): > 0.8. qp: zeta 0.18-0.27 (Eq. 24 form of Eq. 27), the
    # modal envelopes are 0.6-0.7 at 1 s and falling (measured 0.57): < 0.7, and < 0.8x none
    assert amp["none"] > 0.8
    assert amp["qp"] < 0.7 and amp["qp"] < 0.8 * amp["none"]
    assert qp.metrics["qp_vs_closed_form_max"] < 1e-8


def test_macro_mini_swing_runs_in_both(mm):
    # the reactionless swing (peak-to-peak 0.3 rad along a unit kernel vector of M_Mm) is made in both runs:
    # its coordinate along the swing direction follows the reference (PD at 5 rad/s, critically damped:
    # lag ~ 2/5 s * 0.24 rad/s ~ 0.1 rad at worst; asserted within 0.1 rad, and the stroke > 0.2 rad)
    for c, r in mm.items():
        s = r.system
        p = s.partition("macro")
        a = list(p.active)
        d = np.asarray(r.metrics["swing_direction"])
        th0 = s.joint_positions(s.keyframe().q)[a]
        along = (r.log["q"][:, a] - th0) @ d
        ref = F.MM_SWING_RAD * np.sin(math.pi * r.t / F.MM_SWING_PERIOD_S) ** 2
        assert np.abs(along - ref).max() < 0.1, c
        assert along.max() > 0.2, c
