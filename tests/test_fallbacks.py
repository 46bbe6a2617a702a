"""Safe fallbacks of Controller.step: torques within the motor limits always, solver failures survived,
infeasible stacks answered in least squares with the level and its residual named."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import rnsqp
from rnsqp.sim.loop import simulate
from tasks import Posture


@pytest.fixture(scope="module")
def panda():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = rnsqp.load("panda")
    s.mj_model.opt.timestep = 1e-3
    return s


class _Flaky:
    """A solver that raises on every n-th call (a backend's numerical trouble), else delegates."""

    def __init__(self, inner, every: int):
        self.inner, self.every, self.calls = inner, every, 0

    def solve(self, hard, levels):
        self.calls += 1
        if self.calls % self.every == 0:
            raise RuntimeError("numerical trouble (injected)")
        return self.inner.solve(hard, levels)


def test_a_solver_exception_is_solved_by_the_second_backend_and_the_run_goes_on(panda):
    # The failed tick is answered by the proxsuite cascade: the same strict hierarchy, so the same
    # acceleration to the cascade's tolerance (1e-6 relative); the failure is named in Command.fallback.
    ref = rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0))
    ctrl = rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0))
    ctrl.qp = _Flaky(ctrl.qp, every=1)
    st = panda.keyframe()
    st = rnsqp.State(st.q + 0.05, st.v)
    cmd, want = ctrl.step(st), ref.step(st)
    assert "hqp failed (RuntimeError: numerical trouble (injected)); warm start reset; solved by proxsuite" in cmd.fallback
    assert np.linalg.norm(cmd.ddq - want.ddq) <= 1e-6 * (1 + np.linalg.norm(want.ddq))
    # in a run: every 7th tick fails (the warm start reset replaces the flaky solver by a clean one,
    # so it is re-injected by on_tick); the loop keeps running and logs each failure
    ctrl = rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0))

    def reinject(t, st, cmd, data):
        if not isinstance(ctrl.qp, _Flaky):
            ctrl.qp = _Flaky(ctrl.qp, every=7)
        return {}
    run = simulate(panda, ctrl, duration=0.2, progress=False, on_tick=reinject)
    assert run.metrics["nan_ticks"] == 0 and run.metrics["ticks"] == 200
    assert run.metrics["fallback_ticks"] >= 200 // 8
    assert run.log["fallback"].sum() == run.metrics["fallback_ticks"]


def test_torque_limits_too_small_for_gravity_torques_stay_within_them(panda):
    # Motors at 5 % of Panda's limits cannot hold the arm against gravity (shoulder needs ~30 N m of
    # its 87): the arm falls, the braking the joint-limit rows count on is not available, and the hard
    # rows become infeasible. Every tick's torque stays within the (reduced) limits; the run goes on.
    sys_ = panda
    lo, hi = sys_.torque_lower.copy(), sys_.torque_upper.copy()
    try:
        sys_.torque_lower, sys_.torque_upper = 0.05 * lo, 0.05 * hi
        ctrl = rnsqp.Controller(sys_, Posture(kp=100.0, kd=20.0))
        run = simulate(sys_, ctrl, duration=0.8, progress=False)
    finally:
        sys_.torque_lower, sys_.torque_upper = lo, hi
    tau = run.log["tau"]
    assert run.metrics["nan_ticks"] == 0
    assert np.all(tau <= 0.05 * hi + 1e-9) and np.all(tau >= 0.05 * lo - 1e-9)
    assert run.metrics["infeasible_ticks"] > 0  # the case did arise
    assert np.all(np.isfinite(tau))


def test_relaxed_fallback_torques_are_clipped_and_named(panda):
    # A state past the velocity limit of joint 1 by far (10 rad/s, limit 2.175) with torque limits: the
    # velocity bound wants the joint back under its limit within one tick (~7800 rad/s^2), which no
    # motor gives. The library clips to the motor limits, names the actuators, and says so.
    ctrl = rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0))
    st = panda.keyframe()
    v = st.v.copy()
    v[0] = 10.0
    cmd = ctrl.step(rnsqp.State(st.q, v))
    assert np.all(cmd.tau <= panda.torque_upper + 1e-9) and np.all(cmd.tau >= panda.torque_lower - 1e-9)
    assert cmd.infeasible and cmd.fallback
    assert "panda_joint1" in " ".join(cmd.saturated) or "joint_limit:panda_joint1" in cmd.fallback


def test_contradictory_tasks_at_one_level_give_the_least_squares_answer(panda):
    # Two postures on joint 1 at one level, targets 0.1 rad apart with kp = 100: rows a = r1 and a = r2.
    # The least-squares answer is their mean, each task's residual |r1 - r2| / 2 = 5 rad/s^2, and the
    # level is named unmet with that residual; the lower level still solves.
    j = ["panda_joint1"]
    q1 = panda.joint_positions(panda.keyframe().q)[panda.dof_slices["panda_joint1"].start]
    stack = (Posture(target=[q1 + 0.05], kp=100.0, kd=0.0, joints=j, name="a")
             + Posture(target=[q1 - 0.05], kp=100.0, kd=0.0, joints=j, name="b")) / Posture(kp=10.0, kd=6.0)
    cmd = rnsqp.Controller(panda, stack).step(panda.keyframe())
    assert cmd.ddq[0] == pytest.approx(0.0, abs=1e-9)
    assert cmd.residuals["a"] == pytest.approx(5.0, rel=1e-9) and cmd.residuals["b"] == pytest.approx(5.0, rel=1e-9)
    assert cmd.levels[0].status == "unmet" and cmd.unmet[0] == 1  # (level 2 too: joint 1 is taken by level 1)
    assert not cmd.infeasible and cmd.fallback is None
