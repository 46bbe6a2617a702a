"""flexible-base (S2): the closed loop's rocking pole measured in MuJoCo is the linearised loop's, not Eq. 24's,
and the difference is the centering (issue 10). jobs/flexible_pole.py computes everything; ~15 s of CPU
(three 2.5 s MuJoCo runs, seven finite-difference linearisations of 52 ticks each)."""

import math

import numpy as np
import pytest

from rnsqp.jobs import flexible_pole as FP
from rnsqp.laws.modes import eq24_centered_poles, eq24_modes, fit_poles
from rnsqp.sims import flexible as F
import rnsqp


@pytest.fixture(scope="module")
def out():
    return FP.analyse()


def _close(a, b, rel):
    return abs(a[0] - b[0]) <= rel * abs(b[0]) and abs(a[1] - b[1]) <= rel * abs(b[1])


def test_fit_poles_recovers_known_poles_from_two_channels():
    # two decaying modes and an offset, noise-free: the shared poles come back to round-off (1e-6 relative)
    t = np.arange(0, 2.5, 1e-3)
    y = np.stack([0.3 + np.exp(-3 * t) * np.cos(6.8 * t) + 0.2 * np.exp(-1.4 * t) * np.sin(0.8 * t),
                  -0.1 + 0.5 * np.exp(-3 * t) * np.sin(6.8 * t) + 0.1 * np.exp(-1.4 * t) * np.cos(0.8 * t)], axis=1)
    P = fit_poles(t, y, [(-2.5, 7.3), (-1.0, 1.0)])["poles"]
    assert np.allclose(P, [[-3, 6.8], [-1.4, 0.8]], rtol=1e-6)


def test_eq24_with_the_centering_filter_is_eq24_without_centering():
    s = rnsqp.load("flexible-base")
    des = F.flexible_base_design(s, s.partition("base"))
    f, z, _ = eq24_modes(des.model, des.G_b)
    lam = eq24_centered_poles(des.model, des.G_b, (0.0, 0.0))
    lam = lam[np.abs(lam) > 1e-6]  # kp = kd = 0 adds roots at zero (the arm's free row-space coordinate)
    assert np.allclose(np.sort(np.abs(lam)), np.sort(2 * math.pi * f), rtol=1e-9)


def test_measured_pole_is_the_linearised_loops_within_the_fit_uncertainty(out):
    # at 0.1 deg the loop is linear (MuJoCo's base path stays within 0.2 % of the linear map's, measured 0.12 %):
    # the pole fitted to MuJoCo's modal coordinate and the one fitted, the same way, to the linearised loop's
    # response agree within the two fits' window spreads
    m, lin = out["run_small"]["measured"], out["run_small"]["linear_fit"]
    assert out["run_small"]["max_dev_from_linear"] < 2e-3
    assert abs(m["sigma"] - lin["sigma"]) <= m["u_sigma"] + lin["u_sigma"]
    assert abs(m["omega"] - lin["omega"]) <= m["u_omega"] + lin["u_omega"]
    # ... and the fitted pole is the loop's eigenvalue up to the one-pole fit's bias from the second rocking pole
    # (1.23 Hz, 7.3 rad/s apart by 0.5 rad/s): within 3 %
    assert _close((lin["sigma"], lin["omega"]), out["linearised"], 0.03)
    # Eq. 24's pole is far outside: > 10 fit uncertainties in sigma and in omega (measured 24x and 40x)
    e24 = out["eq24"]
    assert abs(m["sigma"] - e24[0]) > 10 * (m["u_sigma"] + lin["u_sigma"])
    assert abs(m["omega"] - e24[1]) > 10 * (m["u_omega"] + lin["u_omega"])


def test_the_centering_is_what_moves_the_pole_from_eq24(out):
    # without the centering PD the linearised loop's pole is Eq. 24's: the terms left (the hold, the base damping
    # on the equilibrium shift D_b E dtheta, the lower level's leak through M_bm's two weak directions) move it
    # < 1 % (measured 0.14 % in sigma, 0.34 % in omega)
    assert _close(out["linearised_no_centering"], out["eq24"], 0.01)
    # and MuJoCo agrees: without centering, the pole fitted at 0.1 deg is the linear loop's within the fits' spreads
    m, lin = out["run_small_no_centering"]["measured"], out["run_small_no_centering"]["linear_fit"]
    assert abs(m["sigma"] - lin["sigma"]) <= m["u_sigma"] + lin["u_sigma"]
    assert abs(m["omega"] - lin["omega"]) <= m["u_omega"] + lin["u_omega"]
    # Eq. 24 with the centering's filter F_bm = G V s^2 / (s^2 + kd s + kp) gives the continuous-time loop's pole
    # within 1 % (it drops D_b E dtheta and the weak-direction leak, as above); kd is the part that lowers omega:
    # at omega ~ 7 rad/s, kd/omega = 0.37 turns part of the damping force into a negative stiffness
    assert _close(out["eq24_centered"], out["linearised_continuous"], 0.01)
    assert out["linearised_centering_kd_only"][1] < 0.9 * out["eq24"][1]
    assert _close(out["linearised_centering_kp_only"], out["eq24"], 0.04)  # kp alone: +3.0 % sigma, +0.9 % omega


def test_the_hold_and_the_posture_level_do_not_move_the_pole(out):
    # the 1 kHz zero-order hold delays by half a tick: omega^2 T / 2 ~ 0.03 /s at most on sigma (measured 0.010)
    d, c = out["linearised"], out["linearised_continuous"]
    assert abs(d[0] - c[0]) < 0.03 and abs(d[1] - c[1]) < 0.03
    # the posture PD acts in the kernel of the imposed rows: scaling its gains by 0.01 or 4 leaves the pole (1e-4)
    for k in ("linearised_posture_x0.01", "linearised_posture_x4"):
        assert _close(out[k], d, 1e-4)


def test_at_1_deg_the_amplitude_moves_the_pole_a_little_and_the_linear_loop_explains_most_of_the_gap(out):
    m, lin, e24 = out["run_1deg"]["measured"], out["run_1deg"]["linear_fit"], out["eq24"]
    # what remains at 1 deg is the amplitude's: the departure from the linear loop shrinks > 3x at 0.1 deg
    # (a second-order effect would shrink 10x; measured 10x in sigma)
    small = out["run_small"]
    assert abs(small["measured"]["sigma"] - small["linear_fit"]["sigma"]) < abs(m["sigma"] - lin["sigma"]) / 3
    # the linear loop accounts for >= 75 % of the gap to Eq. 24 in sigma, >= 90 % in omega (measured 80 %, 97 %)
    assert abs(m["sigma"] - lin["sigma"]) <= 0.25 * abs(m["sigma"] - e24[0])
    assert abs(m["omega"] - lin["omega"]) <= 0.10 * abs(m["omega"] - e24[1])
