"""The closed-loop MuJoCo runner (rnsqp.sim: loop, record, tally, metrics) on a 1-DOF pendulum written here, and its metric helpers.

Pendulum: a hinge about +y at 1 m height, a 1 kg point-like link with its CoM 0.5 m below the hinge
(I_yy = 0.01 kg m^2 about the CoM, so I = 0.01 + 1 * 0.5^2 = 0.26 kg m^2 about the hinge), a unit-gear
motor, gravity 9.81 m/s^2, RK4 at 1 ms. The test controller is a joint PD with gravity compensation from
the Pinocchio model (system.dynamics(...).g): the closed loop is I e'' + Kd e' + Kp e = 0, with
Kp = I w^2 and Kd = 2 I w (critically damped, w = 10 rad/s).
"""

import json
import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import rnsqp
from rnsqp.sim.disturbance import Disturbance
from rnsqp.sim.loop import simulate
from rnsqp.sim.metrics import base_attitude_deg, decay_amplitude, settling_time
from rnsqp.sim.tally import CORE_METRICS

PENDULUM = """
<mujoco model="pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{dt}" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="link" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 -0.5" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator><motor name="m" joint="hinge" gear="1"/></actuator>
</mujoco>
"""
INERTIA = 0.26  # kg m^2 about the hinge
OMEGA = 10.0  # rad/s, closed-loop natural frequency
KP = INERTIA * OMEGA**2  # 26 N m/rad
KD = 2 * INERTIA * OMEGA  # 5.2 N m s/rad (damping ratio 1)


def _pendulum(tmp_path, dt=0.001):
    path = tmp_path / f"pendulum_{dt:g}.xml"
    path.write_text(PENDULUM.format(dt=dt))
    return rnsqp.System(path)


class PD:
    """tau = g(q) + Kp (q* - q) - Kd v; records every state it is given and counts its calls."""

    def __init__(self, system, target=0.0, nan_after=math.inf, tau_override=None, override_after=0.0):
        self.system, self.target, self.nan_after, self.tau_override = system, target, nan_after, tau_override
        self.override_after = override_after
        self.seen = []
        self.calls = 0

    def reset(self):
        self.seen, self.calls = [], 0

    def step(self, state):
        self.calls += 1
        self.seen.append((state.t, state.q.copy(), state.v.copy()))
        dyn = self.system.dynamics(state.q, state.v)
        tau = dyn.g + KP * (self.target - state.q) - KD * state.v
        if state.t >= self.nan_after:
            tau = np.full(1, np.nan)
        if self.tau_override is not None and state.t >= self.override_after:
            tau = np.full(1, self.tau_override)
        ddq = np.linalg.solve(dyn.M, tau - dyn.h)
        return SimpleNamespace(tau=tau, ddq=ddq, residuals={"track": float(abs(self.target - state.q[0]))},
                               binding=[], infeasible=False, solve_time_s=0.0, closed_form_ddq=None,
                               closed_form_diff=None)


def test_pd_pendulum_settles_to_target_at_the_analytic_time(tmp_path):
    system = _pendulum(tmp_path)
    target = 0.5
    run = simulate(system, PD(system, target), duration=3.0, progress=False)
    q = run.log["q"][:, 0]
    # Critically damped: e(t) = e0 (1 + w t) exp(-w t). After 3 s that is 1.5e-12 rad; the gravity model
    # mismatch between Pinocchio and MuJoCo is ~1e-12 N m (model check), i.e. ~4e-14 rad through Kp.
    # 1e-6 rad is far above both and far below an uncompensated gravity bias (m g l sin(0.5) / Kp = 0.09 rad).
    assert abs(q[-1] - target) < 1e-6
    # 2 % settling time of (1 + x) e^-x: x = 5.8339 -> 0.5834 s. The 1 kHz zero-order hold adds ~0.5 ms of
    # delay and the helper resolves 1 ms; the error there shrinks at ~8.5 %/ms, so a few ms covers both.
    x = 5.0
    for _ in range(50):  # Newton on (1 + x) e^-x = 0.02
        x -= ((1 + x) * math.exp(-x) - 0.02) / (-x * math.exp(-x))
    ts = settling_time(run.t, q, band=0.02, final=target)
    assert abs(ts - x / OMEGA) < 3e-3, (ts, x / OMEGA)
    # the log is MuJoCo's: hinge qpos = q (no ref offset in this model) and metrics are complete
    assert np.array_equal(run.log["qpos"][:, 0], q)
    assert run.metrics["ticks"] == 3000 and run.metrics["duration_s"] == pytest.approx(3.0, abs=1e-9)
    assert run.metrics["nan_ticks"] == 0 and run.metrics["infeasible_ticks"] == 0
    # MuJoCo's own acceleration under the command equals the planned one (same model, exact torque):
    # agreement to 1e-9 rad/s^2 at accelerations of up to Kp*0.5/I = 50 rad/s^2
    assert np.max(np.abs(run.ddq_mujoco() - run.log["ddq"])) < 1e-9


def _moment_equilibrium(moment_of_theta):
    """Solve Kp theta = m(theta) by fixed-point iteration (|m'| / Kp < 0.1: converges fast)."""
    th = 0.0
    for _ in range(100):
        th = moment_of_theta(th) / KP
    return th


@pytest.mark.parametrize("point", [None, np.array([0.0, 0.0, -1.0])])
def test_disturbance_deflects_the_measured_state_which_is_mujocos(tmp_path, point):
    system = _pendulum(tmp_path)
    force = np.array([2.0, 0.0, 0.0])
    t0, t1 = 0.2, 1.6
    ctrl = PD(system, 0.0)
    run = simulate(system, ctrl, duration=2.0, progress=False,
                   disturbances=[Disturbance("link", force=force, t0=t0, t1=t1, point=point)])
    q, t = run.log["q"][:, 0], run.t
    # before the push the pendulum hangs still at its target (gravity torque is zero there): exactly 0
    assert np.all(q[t < t0] == 0.0)
    # pushed: static balance Kp theta = moment about +y of the force. At the CoM (r = R_y(theta) (0,0,-0.5)):
    # m = r_z F_x = -0.5 cos(theta) * 2. With the point fixed at (0,0,-1) m in world axes below the hinge:
    # m = -1 * 2 = -2 N m, whatever theta. 1.35 s after the push the transient has decayed to
    # (1 + 13.5) e^-13.5 = 2e-5 of the deflection (< 2e-6 rad); tolerance 1e-5 rad.
    if point is None:
        expected = _moment_equilibrium(lambda th: -0.5 * math.cos(th) * force[0])
    else:
        expected = -2.0 / KP
    k = np.searchsorted(t, t1 - 0.05)
    assert abs(q[k] - expected) < 1e-5, (q[k], expected)
    assert abs(expected) > 0.03  # a real deflection (1.9 and 4.4 degrees), not a numerical one
    assert run.log["disturbance/link"][k, 0] == force[0] and np.all(run.log["disturbance/link"][t >= t1] == 0)

    # the controller saw exactly the logged state (t, q, v), nothing else
    seen_t = np.array([s[0] for s in ctrl.seen])
    assert np.array_equal(seen_t, t)
    assert np.array_equal(np.array([s[1] for s in ctrl.seen]), run.log["q"])
    assert np.array_equal(np.array([s[2] for s in ctrl.seen]), run.log["v"])

    # ... and the logged state is MuJoCo's: replaying the logged ctrl and the same wrench in a fresh MjData
    # reproduces qpos bit for bit (the runner's extra mj_forward per tick does not touch the state).
    m = system.mj_model
    d = system.make_mujoco_data()
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "link")
    for i in range(len(t)):
        assert np.array_equal(d.qpos, run.log["qpos"][i]), i
        d.ctrl[:] = run.log["ctrl"][i]
        if t0 <= d.time < t1:
            mom = np.zeros(3)
            if point is not None:  # r x f about the CoM, at the current pose
                mujoco.mj_kinematics(m, d)
                mom = np.cross(d.xpos[bid] + point - d.xipos[bid], force)
            d.xfrc_applied[bid] = np.concatenate([force, mom])
        else:
            d.xfrc_applied[bid] = 0.0
        mujoco.mj_step(m, d)


def test_unknown_disturbance_body_is_named(tmp_path):
    system = _pendulum(tmp_path)
    with pytest.raises(KeyError, match="'arm'.*link"):
        simulate(system, PD(system), 0.01, progress=False, disturbances=[Disturbance("arm", np.ones(3), t0=0, t1=1)])


def test_callable_disturbance_is_evaluated_in_time(tmp_path):
    system = _pendulum(tmp_path)
    wrench = lambda t: (np.zeros(3), np.array([0.0, 3.0 * t, 0.0]))  # noqa: E731  (N m, ramp)
    run = simulate(system, PD(system), 0.1, progress=False,
                   disturbances=[Disturbance("link", force=wrench, t0=0.05, t1=1.0)])
    w = run.log["disturbance/link"]
    # logged wrench at each tick = the callable at that tick's time (exact), zero before t0
    assert np.all(w[run.t < 0.05] == 0)
    sel = run.t >= 0.05
    assert np.allclose(w[sel, 4], 3.0 * run.t[sel], rtol=0, atol=1e-15)


def test_rate_500_calls_the_controller_half_as_often(tmp_path):
    system = _pendulum(tmp_path)
    counts = {}
    for rate in (1000.0, 500.0):
        ctrl = PD(system, 0.3)
        run = simulate(system, ctrl, duration=0.5, rate_hz=rate, progress=False)
        counts[rate] = ctrl.calls
        # ticks are exactly one control period apart (integer physics steps of 1 ms; float sum error < 1e-12)
        assert np.allclose(np.diff(run.t), 1.0 / rate, atol=1e-12)
        assert run.metrics["duration_s"] == pytest.approx(0.5, abs=1e-12)
    assert counts == {1000.0: 500, 500.0: 250}
    with pytest.raises(ValueError, match="does not divide"):
        simulate(system, PD(system), 0.1, rate_hz=300.0, progress=False)  # 3.33 physics steps per tick
    with pytest.raises(ValueError, match="longer than 1 ms"):
        coarse = _pendulum(tmp_path, dt=0.002)
        simulate(coarse, PD(coarse), 0.1, rate_hz=500.0, progress=False)


def test_save_writes_log_and_metrics_with_nan_as_null(tmp_path):
    system = _pendulum(tmp_path)
    run = simulate(system, PD(system, 0.2), duration=0.2, progress=False, controller_name="pd",
                   on_tick=lambda t, st, cmd, data: {"site_z": float(data.xipos[1, 2])})
    run.metrics["made_up_nan"] = float("nan")
    out = tmp_path / "out"
    run.save(out)
    text = (out / "metrics.json").read_text()

    def no_nan(tok):
        raise AssertionError(f"non-JSON constant {tok} in metrics.json")

    metrics = json.loads(text, parse_constant=no_nan)  # strict JSON: NaN/Infinity would fail here
    assert set(CORE_METRICS) <= set(metrics)
    assert metrics["made_up_nan"] is None
    assert metrics["qp_vs_closed_form_max"] is None  # closed_form_diff never given
    assert metrics["scenario"] is None and metrics["robot"] == system.name and metrics["controller"] == "pd"
    assert metrics["ticks"] == 200 and metrics["tick_us_median"] > 0 and metrics["tick_us_p99"] >= metrics["tick_us_median"]
    log = np.load(out / "log.npz")
    for key in ("t", "qpos", "qvel", "q", "v", "tau", "ddq", "solve_time_s", "tick_time_s", "infeasible",
                "closed_form_diff", "residual/track", "n_binding", "site_z"):
        assert key in log.files, key
        assert log[key].shape[0] == 200
    assert np.all(np.isnan(log["closed_form_diff"]))
    # on_tick sees data forward-computed at the tick's state: CoM height = 1 - 0.5 cos(q)
    assert np.allclose(log["site_z"], 1 - 0.5 * np.cos(log["q"][:, 0]), atol=1e-12)
    paths = run.plot(tmp_path / "plots", signals=["q", "tau", "residual", "timing"])
    assert [p.name for p in paths] == ["q.png", "tau.png", "residual.png", "timing.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


class _WithClosedForm(PD):
    """PD whose 'closed form' is its own q̈ plus a known error: 1e-6 rad/s² while moving, and 1e-13 rad/s²
    on top of a ~0 closed form from t = 0.15 s (the pendulum at rest at its target: a resting tick)."""

    def step(self, state):
        cmd = super().step(state)
        if state.t >= 0.15:
            cf = np.full(1, 1e-14)
            cmd.ddq = cf + 1e-13
        else:
            cf = cmd.ddq + 1e-6
        cmd.closed_form_ddq = cf
        cmd.closed_form_diff = float(np.linalg.norm(cmd.ddq - cf) / max(np.linalg.norm(cf), 1e-12))
        return cmd


def test_qp_vs_closed_form_max_is_normalised_by_the_runs_largest_closed_form(tmp_path):
    # one definition for every run: max_k |ddq_k - ddq_CF,k| / max_k |ddq_CF,k|. A resting tick's round-off
    # (1e-13 on 1e-14: 0.1 tick by tick with the 1e-12 floor, as the old per-tick maximum read) must not dominate: the
    # metric is 1e-6 over the run's largest closed-form acceleration (the PD's first tick, ~KP * 0.3 / I)
    system = _pendulum(tmp_path)
    run = simulate(system, _WithClosedForm(system, 0.3), duration=0.3, progress=False)
    m = run.metrics
    cf_norm = np.abs(run.log["closed_form_ddq"][:, 0])
    assert m["closed_form_ddq_norm_max"] == pytest.approx(cf_norm.max(), rel=1e-12) and cf_norm.max() > 10.0
    assert m["qp_vs_closed_form_abs_max"] == pytest.approx(1e-6, rel=1e-6)
    assert m["qp_vs_closed_form_max"] == pytest.approx(1e-6 / cf_norm.max(), rel=1e-6)
    # the per-tick relative value (1e-13 over the 1e-12 floor: 0.1 on the resting ticks) that it no longer takes
    assert np.nanmax(run.log["closed_form_diff"]) > 1e3 * m["qp_vs_closed_form_max"]


def test_nan_torque_is_counted_not_raised(tmp_path):
    system = _pendulum(tmp_path)
    run = simulate(system, PD(system, 0.3, nan_after=0.1), duration=0.5, progress=False)
    m = run.metrics
    # the first NaN command comes at t = 0.1 s (tick 100); the run stops there, nothing is sent to MuJoCo
    assert m["nan_ticks"] == 1 and m["stopped_on_nan"] and m["first_nan_t"] == pytest.approx(0.1, abs=1e-12)
    assert m["duration_s"] == pytest.approx(0.1, abs=1e-12) and m["ticks"] == 101
    assert bool(run.log["nan"][-1]) and np.all(np.isfinite(run.log["qpos"]))
    # without stop_on_nan: every tick from 0.1 s on is a nan tick (0.1..0.149: 50), the last finite ctrl is
    # held so MuJoCo stays finite
    run = simulate(system, PD(system, 0.3, nan_after=0.1), duration=0.15, progress=False, stop_on_nan=False)
    assert run.metrics["nan_ticks"] == 50 and run.metrics["ticks"] == 150
    assert np.all(np.isfinite(run.log["qpos"])) and np.all(run.log["ctrl"][100:] == run.log["ctrl"][99])


@pytest.mark.parametrize("tau", [5e9, 1e13])
def test_mujoco_blow_up_is_a_nan_tick(tmp_path, tau):
    # 5e9 N m on 0.26 kg m^2 gives |qacc| ~ 2e10 > mjMAXVAL (1e10): MuJoCo flags a bad qacc and silently
    # resets its data. A ctrl of 1e13 (> 1e10) MuJoCo silently zeroes instead. Either way the physics did
    # not do what was asked: the runner counts the tick after it, not carry on from the reset state.
    system = _pendulum(tmp_path)
    run = simulate(system, PD(system, tau_override=tau), duration=0.05, progress=False)
    assert run.metrics["nan_ticks"] == 1 and run.metrics["stopped_on_nan"] and run.metrics["ticks"] == 2
    assert run.metrics["first_nan_t"] == pytest.approx(0.001, abs=1e-12)


def test_time_of_a_late_blow_up_survives_mujocos_reset(tmp_path):
    # MuJoCo's autoreset sets data.time back to 0; the run's duration and the first NaN tick's time must
    # still be those of the physics: the huge torque is sent at t = 0.030 s and MuJoCo resets as soon as it
    # is applied, so the physics was last valid at 0.030 s (before the fix both read 0.001 s).
    system = _pendulum(tmp_path)
    run = simulate(system, PD(system, tau_override=5e9, override_after=0.03 - 1e-9), duration=0.1, progress=False)
    assert run.metrics["stopped_on_nan"]
    assert run.metrics["first_nan_t"] == pytest.approx(0.030, abs=1e-9)
    assert run.metrics["duration_s"] == pytest.approx(0.030, abs=1e-9)


def test_settling_time_of_an_exponential_is_analytic_within_one_sample():
    dt, tau = 1e-3, 0.2
    t = np.arange(0.0, 2.0, dt)
    x = 3.0 * np.exp(-t / tau)
    # |x| falls below 2 % of x0 at tau ln 50 = 0.7824 s; the helper returns the last sample outside
    assert abs(settling_time(t, x, 0.02, final=0.0) - tau * math.log(50)) <= dt
    assert settling_time(t, np.ones_like(t), 0.02) == 0.0  # never left the band
    assert settling_time(t, x, 0.02, final=-1.0) == t[-1]  # never reaches -1: not settled


def test_decay_amplitude_of_a_damped_sine_is_bounded_by_the_envelope():
    dt, f, sigma, A = 1e-3, 2.0, 0.8, 0.1  # 2 Hz, decay rate 0.8 1/s
    t = np.arange(0.0, 6.0, dt)
    x = A * np.exp(-sigma * t) * np.sin(2 * np.pi * f * t)
    T = 1 / f
    for t_at in (1.0, 3.0, 4.0):
        amp = decay_amplitude(t, x, t_at)
        # one period centred at t_at holds crests of the envelope between t_at - T/2 and t_at + T/2
        assert A * np.exp(-sigma * (t_at + T / 2)) <= amp <= A * np.exp(-sigma * (t_at - T / 2))


def test_base_attitude_of_known_rotations():
    system = rnsqp.load("space-arm7")
    angles = np.radians([0.0, 5.0, 30.0, 170.0])
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    R0 = pin.exp3(np.array([0.3, -0.2, 0.1]))  # a non-trivial first orientation
    rows = []
    for a in angles:
        quat = pin.Quaternion(R0 @ pin.exp3(a * axis))
        qpos = system.mj_model.qpos0.copy()
        qpos[3:7] = [quat.w, quat.x, quat.y, quat.z]
        rows.append(qpos)
    # relative rotation R0^T R = exp(a axis): its angle is a (float round-off ~1e-12 deg)
    assert np.allclose(base_attitude_deg(system, np.array(rows)), np.degrees(angles), atol=1e-9)
    assert np.allclose(base_attitude_deg(system, np.array(rows), "base"), np.degrees(angles), atol=1e-9)
