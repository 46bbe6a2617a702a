"""rnsqp.laws.balance, rnsqp.laws.phase_qp and the balance time laws of rnsqp.trajectory: unit facts.

The closed forms against the QP over whole runs are the scenario tests' (tests/test_sims_balance.py:
Eq41Balance in the sagittal run, SingleSupportCascade in the lift-leg run); here the pieces on their own.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import rnsqp
from rnsqp.controller import Controller
from rnsqp.laws.balance import FallGuard, Fell, LiftLegSwitch, MomentumObserver
from rnsqp.laws.phase_qp import PhaseQP
from rnsqp.trajectory import ForcePulse, SmoothstepMove, smoothstep
from rnsqp.sims import balance as b
from rnsqp.tasks import Posture
from rnsqp.tasks.imposed_force_feedback import ImposedForceFeedback
from rnsqp.tasks.sole_hold import SoleHold


@pytest.mark.parametrize("dim", [None, 3])
def test_observer_finds_a_constant_unknown_moment_at_its_bandwidth(dim):
    # a body whose angular momentum grows at F_pred + mu (mu unknown, constant): the estimate is a first-order
    # low-pass of mu at k_o. Discretised at dt the error shrinks by (1 - k_o dt) per tick: after 50 ticks of
    # 1 ms at k_o = 100/s it is 0.9^50 = 0.5 % of mu (exactly, up to round-off: tolerance 1e-9 relative)
    k_o, dt, F_pred = 100.0, 1e-3, 0.7
    mu_true = 2.0 if dim is None else np.array([2.0, -1.0, 0.5])
    obs = MomentumObserver(k_o, dim)
    L = 0.3 if dim is None else np.full(3, 0.3)
    for k in range(51):
        mu = obs.update(k * dt, L, F_pred)
        L = L + dt * (F_pred + mu_true)
    err = np.abs(np.asarray(mu) - mu_true)
    assert np.allclose(err, 0.9 ** 50 * np.abs(mu_true), rtol=1e-9)
    obs.reset()
    assert obs.L0 is None and np.all(np.asarray(obs.mu) == 0.0)


def test_smoothstep_ramp_has_the_scenarios_float_operations():
    # a ramp a -> b written a + smoothstep(s, b - a) must give, bit for bit, the a + (b - a) s s (3 - 2 s) the
    # scenarios computed before (their regression baseline is to 1e-6 over closed loops that amplify round-off)
    rng = np.random.default_rng(0)
    for a, c, s in rng.uniform(-1, 1, (200, 3)):
        ss = min(max(s, 0.0), 1.0)
        assert a + smoothstep(s, c - a) == a + (c - a) * ss * ss * (3.0 - 2.0 * ss)
    assert smoothstep(-0.5) == 0.0 and smoothstep(1.5) == 1.0 and smoothstep(0.5) == 0.5


def test_smoothstep_move_is_continuous_when_retargeted_mid_move():
    # a sole lifted then lowered before the lift ends: its height must not jump (a jump is an impulse on the leg)
    lift = SmoothstepMove(0.25)
    lift.go(1.0, 0.006)
    h = lift.value(1.1)
    lift.go(1.1, -0.005)
    assert lift.value(1.1) == pytest.approx(h, abs=1e-15)
    assert lift.value(1.1 + 0.25) == pytest.approx(-0.005, abs=1e-15) and lift.value(5.0) == pytest.approx(-0.005)
    with pytest.raises(ValueError, match="duration"):
        SmoothstepMove(0.0)


def test_force_pulse_area_and_continuity():
    # raised-cosine ramps: each ramp carries half its length of the peak, so the impulse is P (duration - ramp);
    # continuous (no step in the push: steps of 1 ms change it by at most pi/2 P dt/ramp)
    P, dt = 10.0, 1e-4
    pulse = ForcePulse(P, (0.0, -1.0, 0.0), 0.3, 2.0, 0.5)
    t = np.arange(0.0, 3.0, dt)
    f = np.array([pulse.force(x)[1] for x in t])
    assert -np.sum(f) * dt == pytest.approx(P * (2.0 - 0.5), rel=1e-3)
    assert np.max(np.abs(np.diff(f))) <= math.pi / 2 * P * dt / 0.5 * 1.001
    assert pulse.t1 == 2.3 and pulse.level(0.3) == 0.0 and pulse.level(1.3) == 1.0


def _liftleg_double_support():
    system = rnsqp.load(b.LIFTLEG.robot)
    p = system.partition("foot-moment")
    parts = b.make_controller(b.LIFTLEG, "qp", system)
    balance = parts.balance
    stack = ImposedForceFeedback(p, balance, name="foot_moment") / Posture(kp=b.POSTURE_KP, kd=b.POSTURE_KD, name="posture")
    contacts = b.sole_contacts(b.LIFTLEG.soles, kd=b.KD_DS)
    return system, balance, stack, contacts


def test_shift_rest_moves_the_rest_place_by_a_smoothstep_over_its_duration():
    # FootBalance.shift_rest(goal, duration): from the next evaluation, u_rest follows goal's smoothstep over
    # duration [s] (its own, not shift_s), reaching the goal at t0 + duration and holding it; duration <= 0 raises
    system, balance, stack, contacts = _liftleg_double_support()
    ctrl = Controller(system, stack, contacts=contacts)
    st = b.settled_state(b.LIFTLEG)
    u0, goal, d = balance.u_rest, -0.02, 0.1
    balance.shift_rest(goal, d)
    for dt in (0.0, 0.025, 0.05, 0.1, 0.3):
        balance(ctrl.context(rnsqp.State(st.q, st.v, t=1.0 + dt)))
        assert balance.u_rest == pytest.approx(u0 + smoothstep(min(dt / d, 1.0), goal - u0), abs=1e-15), dt
    assert balance.u_rest == goal
    with pytest.raises(ValueError, match="duration must be positive"):
        balance.shift_rest(0.0, 0.0)


def test_phase_qp_is_the_controllers_qp_on_the_same_tick():
    # the closed-form double support's "law" is that phase's QP: on the same state, with the same rows and the
    # same solver from a fresh start, it gives the QP-mode Controller's x = [dv; lambda] (round-off: 1e-12)
    system, balance, stack, contacts = _liftleg_double_support()
    ctrl = Controller(system, stack, contacts=contacts)
    law = PhaseQP(stack, contacts)
    st = b.settled_state(b.LIFTLEG)
    cmd = ctrl.step(st)
    x = law(ctrl.context(st))
    nv = system.nv
    assert np.allclose(x[:nv], cmd.ddq, rtol=0, atol=1e-12 * (1 + np.abs(cmd.ddq).max()))
    for name, sl in ctrl.layout.contacts.items():
        assert np.allclose(x[sl], cmd.forces[name], rtol=0, atol=1e-9 * (1 + np.abs(cmd.forces[name]).max()))
    # and a closed-form Controller with it sends those torques (the physics rows are met exactly by x)
    cf = Controller(system, stack, contacts=contacts, closed_form=PhaseQP(stack, contacts), mode="closed-form")
    cmd2 = cf.step(st)
    assert np.allclose(cmd2.tau, cmd.tau, rtol=0, atol=1e-9 * (1 + np.abs(cmd.tau).max()))


def test_fall_guard_halts_at_the_give_up_tilt_and_aborts_beyond_its_limit():
    # a foot tilted 3 deg (beyond the 2 deg give-up): that very tick's command is zero torque, no plan, and the
    # Controller stays halted until reset(); with an abort limit the tick raises Fell instead
    system = rnsqp.load(b.SAGITTAL.robot)
    guard = FallGuard(system, b.SAGITTAL.tilt_joint, give_up_deg=2.0)
    ctrl = Controller(system, Posture(kp=b.STIFF_KP, kd=b.STIFF_KD, name="posture"),
                      contacts=b.sole_contacts(b.SAGITTAL.soles), hooks=[guard])
    guard.bind(ctrl)
    st = b.settled_state(b.SAGITTAL)
    assert not ctrl.step(st).halted
    tilted = rnsqp.system.State(q=st.q.copy(), v=st.v.copy(), t=0.001)
    tilted.q[guard.tilt_q] = math.radians(3.0)
    cmd = ctrl.step(tilted)
    assert cmd.halted and cmd.ddq is None and not np.any(cmd.tau) and guard.fell_at == 0.001
    assert ctrl.step(st).halted  # held
    ctrl.reset()
    assert not ctrl.halted and guard.fell_at is None and not ctrl.step(st).halted
    guard.abort = math.radians(0.5)
    with pytest.raises(Fell):
        ctrl.step(tilted)
    assert guard.abort_tilt_deg == pytest.approx(3.0)
    with pytest.raises(KeyError, match="no hinge joint 'nope'"):
        FallGuard(system, "nope", 2.0)


class _Ctrl:
    """The Controller's face LiftLegSwitch uses: phase, switch, halted."""

    def __init__(self):
        self.phase, self.halted = "double", False

    def switch(self, phase):
        self.phase = phase


def test_liftleg_switch_holds_beyond_one_sole_and_lifts_only_within_its_reach():
    # the rule on its own, with a FootBalance stand-in: a push beyond one sole's reach (|mu| 4 N m > mu_lift 2.67)
    # never lifts; the left sole unloading (< 3 N) gives hold, with the CoP on the stance sole and the lean over
    # both soles and the CoM's rest place on the stance sole (hold_rest, in hold_shift_s: the lean's equilibrium
    # CoP is the rest place), and the left sole reloading (> 10 % of 70 N) gives double again, rest place home.
    # A push within reach (2 N m)
    # persisting 0.6 s moves the rest place over the stance sole (lean off), then lifts once the left sole < 7 N
    class Balance:
        mu, clipped, F_raw, F, u_home, lean, lean_margin, cop_margin = 4.0, False, 0.0, np.zeros(1), -0.039, 1.0, 0.0125, 0.005
        rest, rest_s, support = None, None, None

        def shift_rest(self, goal, duration=None):
            self.rest, self.rest_s = goal, duration

        def set_support(self, lo, hi, cop=None):
            self.support = ((lo, hi), cop)

    class Task:
        restarts = 0

        def restart(self):
            self.restarts += 1

    def make(mu):
        bal, task, lift = Balance(), Task(), SmoothstepMove(0.25)
        bal.mu = mu
        sw = LiftLegSwitch(bal, lift, 70.0, supports={"single": (-0.0325, 0.0325), "double": (-0.087, 0.009)},
                           hold_task=task, unload_n=3.0, persist_s=0.6, mu_lift=2.67, touchdown_fraction=0.1,
                           lift_height=0.006, lower_to=-0.005, mu_gone=0.2, quiet_s=0.3, min_single_s=0.2,
                           hold_rest=-0.02, hold_shift_s=0.1)
        return sw, bal, task, _Ctrl()

    sw, bal, task, ctrl = make(4.0)
    for k in range(1000):  # 1 s at 30 N on the left sole: no lift, no hold
        sw.observe(ctrl, k * 1e-3, 30.0)
    assert ctrl.phase == "double" and bal.rest is None
    sw.observe(ctrl, 1.0, 2.0)
    assert ctrl.phase == "hold" and task.restarts == 1
    assert bal.support == ((-0.087, 0.009), (-0.0325, 0.0325)) and (bal.rest, bal.rest_s) == (-0.02, 0.1)
    sw.observe(ctrl, 1.001, 6.0)
    assert ctrl.phase == "hold"
    sw.observe(ctrl, 1.002, 8.0)
    assert ctrl.phase == "double" and bal.support == ((-0.087, 0.009), None)
    assert (bal.rest, bal.rest_s) == (bal.u_home, None)  # home again, over the balance's own shift_s
    bal.rest = None
    bal.mu = 2.0  # within reach now, but the run needed hold: no lift
    for k in range(1000):
        sw.observe(ctrl, 1.003 + k * 1e-3, 30.0)
    assert ctrl.phase == "double" and bal.rest is None

    sw, bal, task, ctrl = make(2.0)
    for k in range(599):
        sw.observe(ctrl, k * 1e-3, 30.0)
    assert bal.rest is None
    sw.observe(ctrl, 0.6, 30.0)
    assert bal.rest == 0.0 and bal.lean == 0.0 and ctrl.phase == "double"
    sw.observe(ctrl, 0.601, 6.0)
    assert ctrl.phase == "single"
    sw.observe(ctrl, 0.602, 6.0)
    assert sw.lifted and bal.lean == 1.0 and sw.lift.goal == pytest.approx(0.006)


def test_liftleg_switch_refuses_a_hold_rest_off_the_stance_sole():
    kw = dict(supports={"single": (-0.0325, 0.0325), "double": (-0.087, 0.009)}, hold_task=None, unload_n=3.0,
              persist_s=0.6, mu_lift=2.67, touchdown_fraction=0.1, lift_height=0.006, lower_to=-0.005, mu_gone=0.2,
              quiet_s=0.3, min_single_s=0.2)
    with pytest.raises(ValueError, match="hold_rest -0.04 m must lie on the stance sole"):
        LiftLegSwitch(None, SmoothstepMove(0.25), 70.0, hold_rest=-0.04, hold_shift_s=0.1, **kw)
    with pytest.raises(ValueError, match="hold_shift_s must be positive"):
        LiftLegSwitch(None, SmoothstepMove(0.25), 70.0, hold_rest=-0.02, hold_shift_s=0.0, **kw)


def test_sole_hold_integral_is_ki_over_kp_times_the_integrated_error():
    # SoleHold's rows' error is e + (ki/kp) integral of e dt: a sole held 1 mm above its home height for 100 ticks
    # of 1 ms (the first tick starts the integral) gives (ki/kp) 1e-3 m x 0.099 s on the z row; restart() zeroes it
    system = rnsqp.load(b.LIFTLEG.robot)
    home = system.dynamics(system.keyframe().q, system.keyframe().v).frame_placement("l_sole_center")
    hold = SoleHold("l_sole_center", home, kp=400.0, kd=40.0, rows=(1, 2, 3), ki=2000.0, name="hold")
    hold.bind(system)
    st = system.keyframe()
    q = st.q.copy()
    q[1] += 1e-3  # foot_z: the whole robot 1 mm up
    ctrl = Controller(system, hold, contacts=[])
    for k in range(100):
        ctx = ctrl.context(rnsqp.State(q, st.v, t=k * 1e-3))
        e, _, _ = hold.compute_error(ctx)
    assert hold.offset(0.099) == pytest.approx([0.0, 2000.0 / 400.0 * 1e-3 * 0.099, 0.0], abs=1e-12)
    assert e[1] == pytest.approx(1e-3 + 2000.0 / 400.0 * 1e-3 * 0.099, rel=1e-9)
    with pytest.raises(ValueError, match="last evaluated"):
        hold.offset(0.05)
    hold.restart()
    e, _, _ = hold.compute_error(ctrl.context(rnsqp.State(q, st.v, t=0.2)))
    assert e[1] == pytest.approx(1e-3, rel=1e-9)
