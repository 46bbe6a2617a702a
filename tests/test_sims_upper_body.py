"""S4 scenarios (sims/upper_body.py): short closed-loop MuJoCo runs, and single-tick checks of the stack.

The runs last 1.0 s of the reach (which starts at 0.1 s and ends at 1.1 s): both acceleration peaks of the
min-jerk profile (at 0.31 s and 0.89 s) and so both reaction peaks are inside. 1 kHz, ~2–6 ms per tick.
"""

import numpy as np
import pinocchio as pin
import pytest

import rnsqp
from rnsqp.controller import Controller
from rnsqp.laws.equilibrium import QuasiStatic
from rnsqp.sims import upper_body as ub
from rnsqp.sims.registry import SCENARIOS
from rnsqp.tasks import Posture
from rnsqp.tasks.nullspace_posture import NullSpacePosture
from rnsqp.tasks.static_balance import StaticBalance

DUR = 1.0


@pytest.fixture(scope="module")
def none_run():
    # the `none` stack does not depend on the scenario (ub.build makes the same one for both): one run serves both
    return SCENARIOS["upper-body"].run("none", duration=DUR, progress=False)


@pytest.fixture(scope="module")
def left_run():
    return SCENARIOS["upper-body"].run("qp", duration=DUR, progress=False)


def _show(name, m):
    print(f"\n{name}: peak {m['base_deflection_peak_deg']:.2e} deg, about the quasi-static sag "
          f"{m['base_deflection_dynamic_peak_deg']:.2e} deg, sag {m['base_static_sag_final_deg']:.2e} deg, "
          f"hand error max {m['task_error_max_m']:.1e} m, qp-vs-cf {m['qp_vs_closed_form_max']}")


def test_degree_of_redundancy_of_the_compensating_partitions():
    s = rnsqp.load("upper-body")
    # Sect. 4.3: degree of redundancy 5 (left arm) and 8 (left arm + torso) w.r.t. the 2 base rows
    assert s.partition("compensate-left").rns_dimension == 5
    assert s.partition("compensate-left-torso").rns_dimension == 8


def test_start_state_is_a_static_equilibrium_20cm_behind_home():
    s = rnsqp.load("upper-body")
    st = ub.start_state(s)
    home_hand = s.dynamics(s.keyframe().q, np.zeros(s.nv)).frame_placement(ub.HAND).translation
    hand = s.dynamics(st.q, st.v).frame_placement(ub.HAND).translation
    # the IK converged to 1e-12 m with the base at zero; the start's base sag (~1e-4 rad) moves the hand
    # by (sag x 1.2 m lever) ~ 0.1 mm, hence 1 mm
    assert np.linalg.norm(hand - (home_hand - ub.REACH_M * ub.REACH_DIR)) < 1e-3
    data = s.make_mujoco_data(st)  # MuJoCo: springs balance gravity on the base rows at the start state
    b = [s.mj_model.jnt_dofadr[s.mj_model.joint(j).id] for j in ub.BASE]
    residual = (data.qfrc_passive - data.qfrc_bias)[b]
    # Newton to 1e-12 rad on a 2e4 N·m/rad spring: residual ~1e-8 N·m; gravity load itself is ~60 N·m
    assert np.max(np.abs(residual)) < 1e-6
    home = QuasiStatic(s, ub.BASE)(s.bridge.qpos_from_q(s.keyframe().q))
    assert np.max(np.abs(home)) < 1e-9  # the robot file's springref makes home the equilibrium


def test_left_arm_compensation_cuts_the_base_deflection(left_run, none_run):
    qp, none = left_run.metrics, none_run.metrics
    _show("upper-body qp", qp)
    _show("none", none)
    assert qp["scenario"] == "upper-body" and qp["degree_of_redundancy"] == 5
    assert qp["nan_ticks"] == 0 and qp["infeasible_ticks"] == 0 and none["nan_ticks"] == 0
    # the reach really loads the base without compensation: ~5 N·m of reaction on a 2.2e4 N·m/rad spring
    # is ~0.013 deg; measured ~0.02 deg
    assert none["base_deflection_dynamic_peak_deg"] > 5e-3
    # issue target: <= 20% of none. About the quasi-static sag (what Eq. 30 cancels) measured ~1%;
    # the raw peak (static sag included) measured ~8% at 1 s
    assert qp["base_deflection_dynamic_peak_deg"] <= 0.2 * none["base_deflection_dynamic_peak_deg"]
    assert qp["base_deflection_peak_deg"] <= 0.2 * none["base_deflection_peak_deg"]
    # the torso is held (PD at 20 rad/s, nothing drives it): it stays within 1 mrad; the left arm does the work
    assert qp["torso_excursion_max_rad"] < 1e-3
    assert qp["left_arm_excursion_max_rad"] > 1e-2


def test_hand_follows_the_min_jerk_line(left_run, none_run):
    for run in (left_run, none_run):
        m = run.metrics
        # PD at 20 rad/s around the min-jerk feedforward, 1 kHz zero-order hold: measured 6e-5 m; 1 mm
        assert m["task_error_max_m"] < 1e-3
        # at t = 1.0 s the min-jerk profile is at s(0.9) = 0.99144 of the 0.2 m line
        assert abs(m["hand_travel_m"] - 0.99144 * ub.REACH_M) < 1e-3


def test_qp_equals_eq30_and_closed_form_controller_makes_the_same_motion(left_run):
    m = left_run.metrics
    # nothing binds (no limits in the file); the stack's rows define Eq. 30's point uniquely: round-off only
    assert not m["binding_ticks"]
    assert m["qp_vs_closed_form_max"] is not None and m["qp_vs_closed_form_max"] < 1e-8
    cf_run = SCENARIOS["upper-body"].run("closed-form", duration=0.3, progress=False)
    n = len(cf_run.t)
    dq = np.max(np.abs(cf_run.log["q"] - left_run.log["q"][:n]))
    print(f"\nclosed-form vs qp controller, 0.3 s in MuJoCo: max |q difference| {dq:.1e} rad")
    # the same accelerations to 1e-14 relative sent to MuJoCo: the trajectories agree to round-off
    # (measured 3e-16 rad); 1e-9 rad is far below anything physical (the base has moved ~2e-6 rad by 0.3 s)
    assert dq < 1e-9


def test_torso_and_left_arm_compensation(none_run):
    run = SCENARIOS["upper-body-torso"].run("qp", duration=DUR, progress=False)
    m, none = run.metrics, none_run.metrics
    _show("upper-body-torso qp", m)
    assert m["degree_of_redundancy"] == 8 and m["nan_ticks"] == 0 and m["infeasible_ticks"] == 0
    assert m["qp_vs_closed_form_max"] < 1e-8  # Eq. 30 with the torso-carried shoulder: round-off only
    # issue target: <= 20 % of none, raw (static sag included) and dynamic; with the RNS input holding the
    # static load (the scenario's qp, issue 10) measured 0.015 % and 0.007 % at 1 s (full run: test_targets.py)
    assert m["static_balance"]
    assert m["base_deflection_dynamic_peak_deg"] <= 0.2 * none["base_deflection_dynamic_peak_deg"]
    assert m["base_deflection_peak_deg"] <= 0.2 * none["base_deflection_peak_deg"]
    # the torso takes part (its coupling inertia is the largest, so the pseudoinverse uses it most)
    assert m["torso_excursion_max_rad"] > 1e-2
    assert m["task_error_max_m"] < 1e-3


def test_static_balance_keeps_the_spring_load(none_run):
    run = SCENARIOS["upper-body"].run("qp-balance", duration=DUR, progress=False)
    m, none = run.metrics, none_run.metrics
    _show("upper-body qp-balance", m)
    assert m["nan_ticks"] == 0 and m["qp_vs_closed_form_max"] < 1e-8
    # the RNS input holds the frozen-base CoM (100/s^2 PD): the posture's gravity moment on the springs stays
    # put, so the equilibrium hardly moves: measured 9e-6 deg of sag at 1 s vs 2.7e-2 deg without compensation,
    # raw peak 1.3e-5 vs 4.4e-2 deg; 1% of none leaves a wide margin
    assert m["base_static_sag_final_deg"] < 1e-2 * none["base_static_sag_final_deg"]
    assert m["base_deflection_peak_deg"] < 1e-2 * none["base_deflection_peak_deg"]


def _tick_state(s, rng):
    st = ub.start_state(s)
    q = st.q.copy()
    q[2:] += rng.uniform(-0.1, 0.1, s.nv - 2)
    return rnsqp.State(q, 0.3 * rng.normal(size=s.nv), t=0.5)


def test_plain_postures_would_be_a_different_problem_in_the_torso_variant(rng):
    # Why tasks/nullspace_posture.py: with plain postures below Eq. 30, strict priority lets the torso (which
    # carries the right shoulder) serve the right-arm posture, so the QP no longer computes Eq. 30's point.
    s = rnsqp.load("upper-body")
    setup = ub.build("upper-body-torso", "qp-no-balance")  # Eq. 30 alone: the postures are the point
    ctrl = setup.controller
    st = _tick_state(s, rng)
    cmd = ctrl.step(st)
    assert cmd.closed_form_diff < 1e-8
    hand, comp = ctrl.stack.levels[0].tasks[0], ctrl.stack.levels[1].tasks[0]
    right, comp_posture = ctrl.stack.levels[2].tasks[0], ctrl.stack.levels[3].tasks[0]
    assert isinstance(right, NullSpacePosture) and isinstance(comp_posture, NullSpacePosture)
    plain = Controller(s, hand / comp / Posture(right.target, joints=ub.RIGHT, kp=ub.NS_KP, kd=ub.NS_KD, name="rp")
                       / Posture(comp_posture.target, joints=ub.TORSO + ub.LEFT, kp=ub.NS_KP, kd=ub.NS_KD, name="cp"))
    ddq_plain = plain.step(st).ddq
    diff = np.linalg.norm(ddq_plain - cmd.ddq) / np.linalg.norm(cmd.ddq)
    print(f"\nplain postures vs Eq. 30 (torso variant): relative difference {diff:.2e}")
    # measured O(1): not a round-off difference (1e-3 is 1e11 times the QP-vs-Eq. 30 agreement)
    assert diff > 1e-3
    # both meet the hand and Eq. 30's rows: the difference is only in how the redundancy is spent
    for ddq in (cmd.ddq, ddq_plain):
        ctx = ctrl.context(st)
        for task in (hand, comp):
            r = task.rows(ctx)
            assert np.linalg.norm(r.A[:, : s.nv] @ ddq - r.b) < 1e-8 * (1 + np.linalg.norm(r.b))


def test_static_balance_rows_are_the_frozen_base_com_derivative(rng):
    s = rnsqp.load("upper-body")
    task = StaticBalance(ub.BASE, reference_q=ub.start_state(s).q, kp=0.0, kd=0.0)
    task.bind(s)
    st = _tick_state(s, rng)
    ctrl = Controller(s, task)
    ctx = ctrl.context(st)
    rows = task.rows(ctx)

    def com_xy(q):
        qb = q.copy()
        qb[task.qidx] = task.base_ref
        return pin.centerOfMass(s.model, s.model.createData(), qb)[:2]

    eps = 1e-6
    dq = rng.normal(size=s.nv)
    fd = (com_xy(st.q + eps * dq) - com_xy(st.q - eps * dq)) / (2 * eps)
    J = rows.A[:, : s.nv]
    # base columns are zero (the base is frozen) and the joint columns are the CoM Jacobian: central
    # differences are exact to O(eps^2) ~ 1e-12 relative; 1e-7 leaves room for round-off of 1e-6 steps
    dq_frozen = dq.copy()
    dq_frozen[task.vidx] = 0.0
    assert np.allclose(J[:, task.vidx], 0.0)
    fd_frozen = (com_xy(st.q + eps * dq_frozen) - com_xy(st.q - eps * dq_frozen)) / (2 * eps)
    assert np.allclose(J @ dq, fd_frozen, rtol=1e-7, atol=1e-9)
    assert np.allclose(fd, fd_frozen, atol=1e-12)  # moving the base does not move the frozen-base CoM
    # with zero gains, b = -drift: the frozen-base CoM acceleration at zero joint acceleration
    d = s.model.createData()
    qb, vb = task.frozen(ctx)
    pin.centerOfMass(s.model, d, qb, vb, np.zeros(s.nv))
    assert np.allclose(rows.b, -d.acom[0][:2], atol=1e-12)
