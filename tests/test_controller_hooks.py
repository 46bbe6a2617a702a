"""Controller hooks instead of wrappers: phases, hooks after the solve, a law's own torques, halt and reset.

Each fact is checked against an independent computation: a phase against a separate Controller made from that
phase alone, an impedance hook against the formula evaluated here, a law's torques against what it returned.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import rnsqp
from rnsqp import JointImpedance, LawResult, Phase
from rnsqp.tasks import Posture


@pytest.fixture(scope="module")
def panda():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return rnsqp.load("panda")


def _state(system, dq: float = 0.1, v: float = 0.3):
    home = system.keyframe()
    q = home.q.copy()
    q[: system.nq] += dq  # panda: nq == nv, all revolute or prismatic, home is inside the limits
    return rnsqp.State(q=q, v=np.full(system.nv, v), t=0.0)


def _bent(system, delta: float):
    home = system.joint_positions(system.keyframe().q)[system.actuated]
    return home + delta


def test_a_phase_solves_exactly_what_a_controller_of_that_phase_alone_solves(panda):
    # Same state, same stack: the phase's torques equal a fresh single-stack Controller's to round-off
    # (1e-9 N·m against torques of ~10 N·m: both run the same exact hierarchy).
    a, b = Posture(_bent(panda, 0.2), kp=50.0, kd=14.0), Posture(_bent(panda, -0.2), kp=50.0, kd=14.0)
    ctrl = rnsqp.Controller(panda, phases={"bend": Phase(a), "unbend": Phase(b)})
    alone = rnsqp.Controller(panda, Posture(_bent(panda, -0.2), kp=50.0, kd=14.0))
    st = _state(panda)
    first = ctrl.step(st)
    assert ctrl.phase == "bend" and first.phase == "bend"
    solver_a = ctrl.qp
    ctrl.switch("unbend")
    assert ctrl.qp is not solver_a  # each phase its own solver, so its own warm start
    cmd = ctrl.step(st)
    assert cmd.phase == "unbend"
    assert np.max(np.abs(cmd.tau - alone.step(st).tau)) < 1e-9
    assert np.max(np.abs(cmd.tau - first.tau)) > 1.0  # the phases differ by 0.4 rad of target: not the same answer
    ctrl.switch("bend")
    assert ctrl.qp is solver_a  # back to phase a: its solver (and warm start) as it left it
    ctrl.switch("unbend")
    ctrl.reset()
    assert ctrl.phase == "bend", "reset goes back to the first phase"
    with pytest.raises(KeyError, match="'walk'.*bend"):
        ctrl.switch("walk")


def test_joint_impedance_adds_its_torques_before_the_motor_limits(panda):
    # tau = tau_plan + K (q_ref - q) - D dq, computed here from the state, to round-off (1e-9 N·m against torques
    # of ~10 N·m); beyond a motor limit it is clipped and the actuator is named (nothing silently clamped).
    K, D = 40.0, 3.0
    plain = rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0))
    stiff = rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0), hooks=[JointImpedance(panda, K, D)])
    st = _state(panda, dq=0.05, v=0.1)
    q = panda.joint_positions(st.q)[panda.actuated]
    home = panda.joint_positions(panda.keyframe().q)[panda.actuated]
    want = plain.step(st).tau + K * (home - q) - D * st.v[panda.actuated]
    assert np.all(want < panda.torque_upper) and np.all(want > panda.torque_lower)
    assert np.max(np.abs(stiff.step(st).tau - want)) < 1e-9
    huge = rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0), hooks=[JointImpedance(panda, 1e5, 0.0)])
    cmd = huge.step(st)
    assert cmd.saturated and np.all(cmd.tau <= panda.torque_upper) and np.all(cmd.tau >= panda.torque_lower)
    assert "clipped" in cmd.fallback
    loose = rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0), hooks=[JointImpedance(panda, 1e5, 0.0)], saturate=False)
    cmd = loose.step(st)
    assert cmd.saturated and np.any(cmd.tau > panda.torque_upper + 1.0) | np.any(cmd.tau < panda.torque_lower - 1.0)


def test_a_law_that_returns_its_own_torques_is_sent_in_closed_form_mode(panda):
    # The law returns the posture's accelerations and torques offset by 0.5 N·m: closed-form mode sends the
    # law's torques, and law_torque_gap reports their distance from the equation of motion's (0.5 N·m). Both
    # are copies and one subtraction of the same numbers: 1e-12 N·m; the gap goes through the completed x, 1e-8.
    task = Posture(kp=50.0, kd=14.0)
    ref = rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0))
    st = _state(panda)
    want = ref.step(st)

    def law(ctx):
        return LawResult(ddq=want.ddq[panda.actuated], tau=want.tau + 0.5)

    ctrl = rnsqp.Controller(panda, task, closed_form=law, mode="closed-form")
    cmd = ctrl.step(st)
    assert np.max(np.abs(cmd.tau - (want.tau + 0.5))) < 1e-12
    assert cmd.law_torque_gap == pytest.approx(0.5, abs=1e-8)
    bad = rnsqp.Controller(panda, task, closed_form=lambda ctx: LawResult(want.ddq, tau=np.zeros(3)), mode="closed-form")
    with pytest.raises(rnsqp.TaskError, match=r"tau of shape \(3,\)"):
        bad.step(st)


class _Counting:
    """A reference with state: how many times it was reset."""

    def __init__(self, value):
        self.value, self.resets = value, 0

    def sample(self, t):
        z = np.zeros_like(self.value)
        return self.value, z, z

    def reset(self):
        self.resets += 1


class _Hook:
    def __init__(self):
        self.ticks = self.resets = 0

    def after_step(self, state, cmd):
        self.ticks += 1

    def reset(self):
        self.resets += 1


class _Law:
    """A closed-form law with state (reset counter): the posture's own accelerations."""

    def __init__(self, task):
        self.task, self.resets = task, 0

    def __call__(self, ctx):
        return self.task.rows(ctx).b

    def reset(self):
        self.resets += 1


def test_reset_resets_task_references_and_hooks_and_halt_sends_zero_torque(panda):
    ref, hook = _Counting(_bent(panda, 0.0)), _Hook()
    task = Posture(ref, kp=50.0, kd=14.0)
    law = _Law(task)
    ctrl = rnsqp.Controller(panda, task, hooks=[hook], closed_form=law)
    st = _state(panda)
    ctrl.step(st)
    assert hook.ticks == 1
    ctrl.halt()
    cmd = ctrl.step(st)
    assert cmd.halted and cmd.ddq is None and np.all(cmd.tau == 0.0) and hook.ticks == 1  # no solve, no hook
    ctrl.reset()
    assert ref.resets == 1 and hook.resets == 1 and law.resets == 1 and not ctrl.halted
    assert not ctrl.step(st).halted


def test_bad_phases_and_hooks_are_refused_by_name(panda):
    with pytest.raises(ValueError, match="either phases or stack"):
        rnsqp.Controller(panda, Posture(), phases={"a": Phase(Posture())})
    with pytest.raises(TypeError, match=r"phases \['a'\]"):
        rnsqp.Controller(panda, phases={"a": Posture()})
    with pytest.raises(TypeError, match="neither after_step"):
        rnsqp.Controller(panda, Posture(), hooks=[object()])
    with pytest.raises(ValueError, match=r"phase\(s\) \['b'\]"):
        rnsqp.Controller(panda, phases={"a": Phase(Posture(), closed_form=lambda c: None), "b": Phase(Posture())},
                         mode="closed-form")
    with pytest.raises(ValueError, match="stiffness"):
        JointImpedance(panda, -1.0, 0.0)
