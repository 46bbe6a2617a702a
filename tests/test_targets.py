"""Every scenario's target (jobs/claims.py ``CLAIMS``, the paper's claim and issues 4, 5 and 10), asserted on
the full-length run that defines it (``scenario.run(controller, duration=None)``, as `rnsqp run` and the
report make it).

One test per (scenario, target). Thresholds are the targets as stated, never the last measured value; a
target known to be missed today is ``xfail(strict=True)`` with the measured number, so that a fix shows
up as an XPASS failure and the mark is removed with it. Every run is made once per module (``full``);
all tests are ``slow`` (full-length MuJoCo runs at 1 kHz; they run in CI, see README).

Metrics the report only shows (jobs/claims.py ``REPORTED``) have no threshold and are not asserted here; nor is balance's
``foot_tilt_max_deg <= 0.5 deg at the pushes survived``, which is the definition of "survived".
"""

from __future__ import annotations

import math

import pytest

from rnsqp.sims.registry import SCENARIOS

pytestmark = pytest.mark.slow

CERTIFICATE = 1e-8  # issue 3: QP vs the paper's closed form, nothing binding, relative to the run's |q̈_CF|


@pytest.fixture(scope="module")
def full():
    """``full(scenario, controller, **kw)``: the full-length run, made once per module (memoised)."""
    cache: dict = {}

    def get(name: str, controller: str, variant: str = "", **kw):
        key = (name, controller, variant)
        if key not in cache:
            if kw:  # a variant of the scenario's own run function (documented parameters only)
                cache[key] = kw.pop("fn")(controller, duration=None, progress=False, **kw)
            else:
                cache[key] = SCENARIOS[name].run(controller=controller, duration=None, out=None, progress=False)
            m = cache[key].metrics
            print(f"\n{name}{'/' + variant if variant else ''} {controller}: {m['duration_s']:.2f} s simulated, "
                  f"{m['wall_time_s']:.0f} s wall")
        return cache[key].metrics

    return get


def _healthy(m: dict) -> None:
    assert m["nan_ticks"] == 0 and not m["stopped_on_nan"], (m["scenario"], m["controller"])


# ---- S1 space (sims/space.py) -----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["space-arm7", "space-ets7"])
def test_reactionless_motion_keeps_the_base_attitude(full, name):
    """Reactionless motion (Eq. 13, the RNS w.r.t. the base attitude) leaves the free-floating base's
    attitude unchanged: target <= 1e-3 deg over the whole run (16 s / 8 s, MuJoCo's base quaternion)."""
    m = full(name, "qp")
    _healthy(m)
    print(f"{name}: base attitude max {m['base_attitude_max_deg']:.2e} deg (target 1e-3)")
    assert m["base_attitude_max_deg"] <= 1e-3


@pytest.mark.parametrize("name", ["space-arm7", "space-ets7"])
def test_without_the_rns_the_same_bound_is_broken(full, name):
    """The comparison the target needs: the `none` baseline (joint motion not confined to the RNS) turns
    the base beyond the same 1e-3 deg over the same run, so meeting the bound is the RNS's doing."""
    m = full(name, "none")
    _healthy(m)
    print(f"{name} none: base attitude max {m['base_attitude_max_deg']:.2e} deg")
    assert m["base_attitude_max_deg"] > 1e-3


def test_space_arm7_same_tool_motion_with_and_without_the_rns(full):
    """Like with like (issue 10): over the 16 s both runs' tools (MuJoCo's site) stay within 1 mm of the
    reactionless path (Eq. 13's integral curve from home, kinematics), qp by its joint-velocity loop, none by
    tracking it without any RNS row; the RNS turns the base 100x less (targets in jobs/claims.py). The tool
    gets ~19 mm from its start (``ee_reach_max_m``, reported): issue 4's 0.10 m is not reachable on this path
    (tests/test_sims_space.py shows why); the 0.10 m of path length was a back-and-forth sum, no longer a target."""
    qp, none = full("space-arm7", "qp"), full("space-arm7", "none")
    _healthy(none)
    print(f"space-arm7: tool vs path qp {qp['tool_path_error_max_m'] * 1e3:.3f} mm, none "
          f"{none['tool_path_error_max_m'] * 1e3:.2e} mm; base qp {qp['base_attitude_max_deg']:.2e} deg, none "
          f"{none['base_attitude_max_deg']:.2e} deg; reach {qp['ee_reach_max_m'] * 1e3:.1f} mm, "
          f"path {qp['ee_travel_m']:.3f} m")
    assert qp["tool_path_error_max_m"] <= 1e-3 and none["tool_path_error_max_m"] <= 1e-3
    assert qp["base_attitude_max_deg"] <= 0.01 * none["base_attitude_max_deg"]


def test_space_attitude_error_is_removed_to_1_percent(full):
    """Eq. 18 (attitude feedback through the RNS) removes a 1 deg initial base attitude error to <= 1 %
    of it (0.01 deg) by the end of the 4 s run, while the null-space motion goes on."""
    m = full("space-attitude", "qp")
    _healthy(m)
    print(f"space-attitude: {m['attitude_error_initial_deg']:.3f} -> {m['base_attitude_final_deg']:.2e} deg")
    assert m["attitude_error_initial_deg"] == pytest.approx(1.0, rel=1e-9)  # the scenario's set-up
    assert m["base_attitude_final_deg"] <= 0.01


# ---- S2, S3 flexible base (sims/flexible.py) -----------------------------------------------------------
def test_flexible_base_damping_ratio_within_10_percent_of_eq24(full):
    """Inertial damping (Eq. 23) closes the base loop as Eq. 24, M_b dV + (D_b + G_b) V + K_b dX = 0: the
    damping ratio fitted to MuJoCo's dominant-mode coordinate is within 10 % of Eq. 24's eigenvalue."""
    m = full("flexible-base", "qp")
    _healthy(m)
    err = m["damping_ratio_measured"] / m["damping_ratio_predicted"] - 1
    print(f"flexible-base: zeta {m['damping_ratio_measured']:.4f} vs Eq. 24 {m['damping_ratio_predicted']:.4f} ({err:+.1%})")
    assert abs(err) <= 0.10


def _settling_ratio(qp: dict, none: dict) -> float:
    # none not settled within the run: its settling time is at least the run's length (a lower bound)
    t_none = none["settling_time_s"] if none["settling_time_s"] is not None else none["duration_s"]
    assert qp["settling_time_s"] is not None, "qp did not settle in the 5% band"
    return t_none / qp["settling_time_s"]


def test_flexible_base_settles_5x_faster_than_none(full):
    """Damping injection shortens the base's settling into the 5 % band of the initial deflection by >= 5x
    against the undamped base (`none`: the arm held by the same posture PD), released from the rocking
    mode shape at 1 deg (the scenario's deflection)."""
    qp, none = full("flexible-base", "qp"), full("flexible-base", "none")
    r = _settling_ratio(qp, none)
    print(f"flexible-base: settling qp {qp['settling_time_s']:.2f} s, none {none['settling_time_s']} s: {r:.2f}x")
    assert r >= 5.0


FB_ISSUE_DEFLECTION = [0.01, 0.0, 0.0, 0.0, math.radians(1.0), 0.0]  # bx 1 cm, bry 1 deg (issue 4's "1 cm + 1 deg")


@pytest.mark.xfail(strict=True, reason="measured 2.78x (qp 4.67 s, none 13.0 s) against target 5x with the 1 cm + 1 deg deflection: "
                                       "the sway modes it excites lie in M_bm's weak directions (see issue 10); the linearised loop with "
                                       "rank 5 (sway in the rows) would need > 60 rad of arm motion and still gives 4.6x")
def test_flexible_base_settles_5x_faster_from_the_issues_1cm_1deg_deflection(full):
    """The same >= 5x settling target from the issue's initial deflection, bx 1 cm + bry 1 deg."""
    kw = dict(fn=SCENARIOS["flexible-base"].run, initial=FB_ISSUE_DEFLECTION)
    qp = full("flexible-base", "qp", "1cm+1deg", **dict(kw))
    none = full("flexible-base", "none", "1cm+1deg", **dict(kw))
    _healthy(qp)
    r = _settling_ratio(qp, none)
    print(f"flexible-base 1 cm + 1 deg: settling qp {qp['settling_time_s']:.2f} s, none {none['settling_time_s']} s: {r:.2f}x")
    assert r >= 5.0


def test_flexible_base_settling_of_both_deflections_is_the_linearised_loops(full):
    """Both deflections' settling times, qp and none, are the linearised closed loop's (one 1 kHz tick of the
    controller and MuJoCo, differentiated about home: jobs/flexible_pole.py): the 1 cm + 1 deg miss is linear
    dynamics, the sway modes the rank-4 rows leave undamped (sigma ~ -0.5 /s), not a nonlinearity."""
    import numpy as np
    import rnsqp
    from rnsqp.jobs import flexible_pole as FP
    from rnsqp.sim.linearize import closed_loop_jacobian
    from rnsqp.sim.metrics import settling_time
    from rnsqp.sims import flexible as F

    s = rnsqp.load("flexible-base")
    p = s.partition("base")
    des = F.flexible_base_design(s, p)
    b = list(p.base)
    x0 = np.concatenate([s.bridge.qpos_from_q(s.keyframe().q), np.zeros(s.nv)])
    ctrls = {"qp": FP.controller(s, des), "none": rnsqp.Controller(s, rnsqp.tasks.Posture(kp=F.POSTURE_KP, kd=F.POSTURE_KD))}
    for c, ctrl in ctrls.items():
        J = closed_loop_jacobian(s, ctrl, s.keyframe())
        for variant, X0 in (("", des.X0), ("1cm+1deg", np.asarray(FB_ISSUE_DEFLECTION))):
            m = (full("flexible-base", c) if not variant else
                 full("flexible-base", c, variant, fn=SCENARIOS["flexible-base"].run, initial=FB_ISSUE_DEFLECTION))
            xs = x0.copy()
            xs[b] += X0
            n = int(round(m["duration_s"] * 1000)) + 1
            e = np.linalg.norm(FP.linear_response(J, x0, xs, n)[:, b] / F.FB_SCALE, axis=1)
            t_lin = settling_time(np.arange(n) * 1e-3, e, F.FB_SETTLE_BAND, final=0.0)
            print(f"flexible-base {variant or 'rocking'} {c}: settling MuJoCo {m['settling_time_s']:.3f} s, linear loop {t_lin:.3f} s")
            # the last exit from the 5 % band: a 1 % amplitude error moves it ~1 %/sigma ~ 4 ms on qp's rocking,
            # ~20 ms on the lightly damped ones; 0.05 s (measured: <= 10 ms)
            assert abs(m["settling_time_s"] - t_lin) < 0.05


def test_macro_mini_amplitude_at_10s_within_10_percent_of_none(full):
    """The mini arm's damping (Eq. 27) during a reactionless swing leaves the macro manipulator's vibration
    amplitude at 10 s (peak |q_M| over one slowest-mode period around 10 s, over its start) <= 10 % of what
    it is without injection (`none`, the same swing)."""
    qp, none = full("macro-mini", "qp"), full("macro-mini", "none")
    _healthy(qp)
    r = qp["macro_amplitude_ratio_10s"] / none["macro_amplitude_ratio_10s"]
    print(f"macro-mini: amplitude at 10 s qp {qp['macro_amplitude_ratio_10s']:.4f}, none "
          f"{none['macro_amplitude_ratio_10s']:.4f}: {r:.1%} of none")
    assert r <= 0.10


# ---- S4 upper body (sims/upper_body.py) -----------------------------------------------------------------
def _deflection_ratio(full, name: str, key: str) -> float:
    qp, none = full(name, "qp"), full(name, "none")
    _healthy(qp)
    r = qp[key] / none[key]
    print(f"{name}: {key} qp {qp[key]:.2e} deg, none {none[key]:.2e} deg: {r:.1%} of none")
    return r


def test_upper_body_base_deflection_peak_within_20_percent_of_none(full):
    """Reaction compensation by the left arm (Eq. 30) keeps the flexible base's deflection peak over the
    reach and 2 s of settling (raw, static sag included) <= 20 % of the uncompensated reach's."""
    assert _deflection_ratio(full, "upper-body", "base_deflection_peak_deg") <= 0.20


def test_upper_body_torso_base_deflection_peak_within_20_percent_of_none(full):
    """The same <= 20 % of none with torso and left arm compensating (Eq. 30, degree of redundancy 8), the RNS
    input also holding the static load (issue 10): measured 0.015 %. The plain Eq. 30 (``qp-no-balance``,
    the springs take the static load) stays at 29 %, all of it static sag: the static balance is what meets it."""
    assert _deflection_ratio(full, "upper-body-torso", "base_deflection_peak_deg") <= 0.20


def test_upper_body_torso_static_balance_keeps_the_reach_and_the_certificate(full):
    """What the static balance must not cost: the hand still tracks its min-jerk line (PD at 20 rad/s with
    feedforward, 1 kHz: 5.4e-5 m without the balance, measured 5.6e-5 m with it; 1 mm is the hand tests' bound),
    travels the 0.2 m (the QP's agreement with the closed form, Eq. 30 with its RNS input corrected inside
    ker M_bc, is test_qp_equals_the_closed_form_over_the_full_run's)."""
    m = full("upper-body-torso", "qp")
    _healthy(m)
    print(f"upper-body-torso: hand error max {m['task_error_max_m']:.2e} m, travel {m['hand_travel_m']:.5f} m, "
          f"torso {m['torso_excursion_max_rad']:.3f} rad, left arm {m['left_arm_excursion_max_rad']:.3f} rad")
    assert m["static_balance"]
    assert m["task_error_max_m"] < 1e-3
    assert abs(m["hand_travel_m"] - 0.2) < 1e-3  # the full run ends 1.9 s after the reach: the whole line


def test_upper_body_torso_without_the_static_balance_misses_the_target(full):
    """Why the torso scenario's qp holds the static load: the plain Eq. 30 (``qp-no-balance``) cancels the
    reaction (dynamic peak ~2 % of none) but leaves the static sag of the moved masses on the springs, which
    also creeps after the reach (Eq. 30's G_c V_b term integrates to a coupling momentum G_c dX_b): measured
    raw peak 29 % of none, at the end of the run. If this passed, the balance level would not be needed."""
    m, none = full("upper-body-torso", "qp-no-balance"), full("upper-body-torso", "none")
    _healthy(m)
    r = m["base_deflection_peak_deg"] / none["base_deflection_peak_deg"]
    print(f"upper-body-torso qp-no-balance: raw peak {r:.1%} of none, "
          f"dynamic {m['base_deflection_dynamic_peak_deg'] / none['base_deflection_dynamic_peak_deg']:.1%}")
    assert not m["static_balance"]
    assert r > 0.20
    assert m["base_deflection_dynamic_peak_deg"] <= 0.2 * none["base_deflection_dynamic_peak_deg"]


@pytest.mark.parametrize("name", ["upper-body", "upper-body-torso"])
def test_upper_body_dynamic_deflection_within_20_percent_of_none(full, name):
    """The dynamic part of the deflection (about the quasi-static sag of the current posture: what Eq. 30
    cancels, the reaction of the reach) peaks at <= 20 % of none's."""
    assert _deflection_ratio(full, name, "base_deflection_dynamic_peak_deg") <= 0.20


# ---- S5 end-link (sims/endlink.py) -------------------------------------------------------------------
def test_endlink_osf_path_error_within_1mm(full):
    """End-link RNS control (Eqs. 33-39) slides the hand round the cylinder: rms distance of MuJoCo's hand
    from the reference path over the 4 s run <= 1 mm."""
    m = full("endlink-osf", "qp")
    _healthy(m)
    print(f"endlink-osf: path error {m['path_error_rms_mm']:.4f} mm rms")
    assert m["path_error_rms_mm"] <= 1.0


def test_endlink_osf_force_error_within_half_a_newton(full):
    """... pressing the wanted 5 N: rms error of MuJoCo's normal contact force <= 0.5 N."""
    m = full("endlink-osf", "qp")
    print(f"endlink-osf: force error {m['force_error_rms_N']:.4f} N rms")
    assert m["force_error_rms_N"] <= 0.5


@pytest.mark.parametrize("key, target", [("path_error_rms_mm", 1.0), ("force_error_rms_N", 0.5)])
def test_endlink_near_singular_meets_the_same_targets(full, key, target):
    """Started with the arm stretched to 99.5 % of its reach, the end-link RNS controller still tracks the
    path within 1 mm rms and the 5 N within 0.5 N rms (the scenario reports these; the run is the one the
    certificate below needs anyway)."""
    m = full("endlink-osf-near-singular", "qp")
    _healthy(m)
    print(f"endlink-osf-near-singular: {key} {m[key]:.4f} (target {target})")
    assert m[key] <= target


def test_endlink_singular_end_osf_reconfigures_the_arm(full):
    """Fig. 10 (scenario endlink-osf-singular-end: the hand comes to rest with p4 at 99.91 % of the reach):
    both controllers track within 1 mm rms, but OSF's peak joint speed is >= 2x the end-link RNS one and its
    self-motion once the hand has stopped >= 10x (tests/test_endlink_fig10.py measured 3.4x and 880x on the
    same path: 2x is about half the measured speed ratio; 10x is "an order of magnitude", far below 880x, as
    the RNS self-motion is near zero and a ratio to it moves a lot with round-off). Both press the 5 N within
    0.5 N rms, as endlink-osf."""
    qp, osf = full("endlink-osf-singular-end", "qp"), full("endlink-osf-singular-end", "osf")
    _healthy(qp)
    print(f"singular end: joint speed peak qp {qp['joint_speed_peak_rad_s']:.3f}, osf {osf['joint_speed_peak_rad_s']:.3f} "
          f"rad/s; after the path qp {qp['joint_speed_after_path_rad_s']:.4f}, osf {osf['joint_speed_after_path_rad_s']:.4f}")
    assert qp["path_error_rms_mm"] <= 1.0 and osf["path_error_rms_mm"] <= 1.0
    assert qp["force_error_rms_N"] <= 0.5 and osf["force_error_rms_N"] <= 0.5
    assert osf["joint_speed_peak_rad_s"] >= 2.0 * qp["joint_speed_peak_rad_s"]
    assert osf["joint_speed_after_path_rad_s"] >= 10.0 * qp["joint_speed_after_path_rad_s"]


# ---- S6 balance (sims/balance.py) ------------------------------------------------------------------------
BISECT_RES = 24.0 / 2 ** 6  # N: the bisection brackets each threshold within this (balance.BISECT_*)


def _push_ratio(full, name: str) -> tuple[float, float]:
    qp, none = full(name, "qp"), full(name, "none")
    lo_qp, hi_none = qp["max_push_survived_N"], none["max_push_fell_N"]
    print(f"{name}: largest push survived qp {lo_qp:.3f} N, none {none['max_push_survived_N']:.3f} N "
          f"(none fell at {hi_none:.3f} N): {lo_qp / none['max_push_survived_N']:.2f}x")
    assert qp["max_push_fell_N"] - lo_qp <= BISECT_RES + 1e-9 and hi_none - none["max_push_survived_N"] <= BISECT_RES + 1e-9
    return lo_qp, hi_none


@pytest.mark.parametrize("name", [
    "balance-sagittal",
    "balance-frontal",
    "balance-frontal-liftleg",  # issue 10: measured 15.375 N against none 10.125 N (fell at 10.5 N): 1.46x its fallen
])
def test_balance_survives_1_2x_the_push_none_survives(full, name):
    """The RNS balance controller (Eq. 41 with the imposed foot moment) survives a 2 s push >= 1.2x as
    large as the stiff posture controller does (fell: stance-foot tilt > 0.5 deg). Bisection brackets each
    threshold within 0.375 N; asserted on the brackets' safe sides (qp's largest survived against 1.2x
    none's smallest fallen), so the claim holds for the true thresholds."""
    lo_qp, hi_none = _push_ratio(full, name)
    assert lo_qp >= 1.2 * hi_none


@pytest.mark.slow
def test_liftleg_survives_every_push_up_to_the_bisections_bracket(full):
    """The bisection's bracket is a claim about every smaller push only if survival is monotone in the push. For
    lift-leg (three strategies: lift-leg, hold, double support, chosen from the observed push) it is checked on a
    grid: every push of 0.375 N steps up to the full run's largest survived push (the bisection's, >= 1.2 x none's
    smallest fallen push by the test above) keeps the stance sole flat and loaded (the same trial and fall rule as
    the bisection). Measured: every push from 0.375 to 15.375 N survives, 15.75 N falls (the bisection's bracket
    [15.375, 15.75] N); ``none`` is monotone on the same grid (every push up to 10.125 N survives, 10.5 and
    10.875 N fall)."""
    from rnsqp.sims import balance as B

    top = full("balance-frontal-liftleg", "qp")["max_push_survived_N"]
    trials, fallen = B.trials(B.LIFTLEG), []
    for k in range(1, int(round(top / 0.375)) + 1):
        push = 0.375 * k
        if not trials.run("qp", push, log_every=1000, abort=True)[1].survived:
            fallen.append(push)
    print(f"balance-frontal-liftleg qp: fell at {fallen} N of the grid up to {top} N (the bisection's survived)")
    assert not fallen, fallen


@pytest.mark.parametrize("name", ["balance-sagittal", "balance-frontal", "balance-frontal-liftleg"])
def test_balance_survives_the_nominal_push(full, name):
    """At the scenario's nominal push (its logged run) the RNS controller keeps the stance foot flat
    (tilt <= 0.5 deg at every tick) and the sole in contact."""
    m = full(name, "qp")
    _healthy(m)
    print(f"{name}: nominal push {m['push_N']} N, survived {m['survived']}, tilt max {m['foot_tilt_max_deg']:.3f} deg")
    assert m["survived"] and m["foot_tilt_max_deg"] <= 0.5


def test_balance_sagittal_recovers_upright(full):
    """After the push the hip strategy returns: every joint within 0.5 deg of home and the foot within
    0.5 deg of flat at the end of the run (2.5 s after the push)."""
    m = full("balance-sagittal", "qp")
    print(f"balance-sagittal: recovered {m['recovered']}, final joint error {m['joint_error_final_deg']:.3f} deg")
    assert m["recovered"]


# ---- S7 cleaning (sims/cleaning.py) ------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["cleaning", "cleaning-balance"])
def test_cleaning_path_error_within_1mm(full, name):
    """End-link RNS (Eq. 37) moves the hand 30 mm down the wall: rms distance of MuJoCo's ball centre from
    the line over the 3 s run <= 1 mm."""
    m = full(name, "qp")
    _healthy(m)
    print(f"{name}: path error {m['path_error_rms_mm']:.4f} mm rms")
    assert m["path_error_rms_mm"] <= 1.0


@pytest.mark.parametrize("name", ["cleaning", "cleaning-balance"])
def test_cleaning_force_error_within_half_a_newton(full, name):
    """... pressing 5 N on the wall: rms error of MuJoCo's normal contact force after the 0.5 s transient
    <= 0.5 N."""
    m = full(name, "qp")
    print(f"{name}: force error {m['force_error_rms_N']:.4f} N rms")
    assert m["force_error_rms_N"] <= 0.5


# ---- the certificate, every scenario -------------------------------------------------------------------------
# named, not list(SCENARIOS): a scenario added later brings its own full-length run (and its CI time) explicitly
ALL = ["space-arm7", "space-ets7", "space-attitude", "flexible-base", "macro-mini", "upper-body", "upper-body-torso",
       "endlink-osf", "endlink-osf-near-singular", "endlink-osf-singular-end", "balance-sagittal", "balance-frontal", "balance-frontal-liftleg",
       "cleaning", "cleaning-balance"]


def test_the_certificate_list_names_every_scenario_of_the_paper():
    """Each listed scenario exists (a rename must update this suite)."""
    assert set(ALL) <= set(SCENARIOS)


@pytest.mark.parametrize("name", ALL)
def test_qp_equals_the_closed_form_over_the_full_run(full, name):
    """With nothing binding, the strict-priority QP's q̈ is the paper's closed form (issue 3): over the ticks
    compared, max |q̈_QP - q̈_CF| / max |q̈_CF| < 1e-8 (runner's ``qp_vs_closed_form_max``; round-off, the
    closed forms' own solves carry ~1e-10 on the ill-conditioned systems)."""
    m = full(name, "qp")
    v = m["qp_vs_closed_form_max"]
    print(f"{name}: qp_vs_closed_form_max {v} (abs {m['qp_vs_closed_form_abs_max']}, "
          f"|q̈_CF| max {m['closed_form_ddq_norm_max']})")
    assert v is not None, "no tick compared the QP with the closed form"
    assert v < CERTIFICATE


# ---- every target of jobs/claims.py, decided as the report decides it --------------------------------------
# The tests above state each target's physics; this one makes sure none is left out: every Target of every Claim
# is evaluated by jobs/claims.py's own ``evaluate`` (what report.html marks met/missed) on the full-length runs
# (Talos's too: its push bisections cost ~1.5 min here).
from rnsqp.jobs.claims import CLAIMS, evaluate  # noqa: E402

KNOWN_MISSES = {  # (scenario, metric, controller) -> the measured miss; strict xfail: a fix shows up as XPASS
    ("space-attitude", "base_attitude_final_deg", "closed-form"):
        "measured 0.367 deg at 4 s: the closed form (Eq. 18) ignores joint limits, drives j3 past its lower limit "
        "(968 ticks reported violated) and MuJoCo's limit force, which the law does not know, leaves the attitude "
        "error; the QP holds j3 at the limit and meets it (docs/systems/S1-space.md)",
}


def _claimed_targets():
    out = []
    for name, claim in CLAIMS.items():
        for t in claim.targets:
            miss = KNOWN_MISSES.get((name, t.metric, t.controller))
            marks = [pytest.mark.xfail(strict=True, reason=miss)] if miss else []
            out.append(pytest.param(name, t, id=f"{name}: {t.text()}", marks=marks))
    return out


def test_every_known_miss_names_one_claimed_target():
    """Each strict xfail above applies to exactly one target of the claims table (a renamed metric or controller
    would otherwise leave a stale entry that marks nothing)."""
    for name, metric, controller in KNOWN_MISSES:
        hits = [t for t in CLAIMS[name].targets if (t.metric, t.controller) == (metric, controller)]
        assert len(hits) == 1, (name, metric, controller)


@pytest.mark.parametrize("name,target", _claimed_targets())
def test_claimed_target_is_met_on_the_full_run(full, name, target):
    """``target`` (jobs/claims.py, the report's own threshold) is met on the full-length runs it names."""
    runs = {c: full(name, c) for c in {target.controller, target.of} if c is not None}
    v = evaluate(target, runs, quick=False)
    print(f"{name}: {target.text()}: {v.status} ({v.detail})")
    assert v.status == "met", v.detail
