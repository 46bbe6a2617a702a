"""Joint limits that hold in MuJoCo (rnsqp.formulation.joint_limit_bounds) and the runner's probe of
forces the controller did not plan (rnsqp.sim.probes)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import rnsqp
from rnsqp import urdf
from rnsqp.formulation import LIMIT_MARGIN, LimitTables, viable_acceleration_bounds
from rnsqp.sim.loop import simulate
from rnsqp.sim.metrics import base_attitude_deg
from rnsqp.tasks import EndLinkMotion, Posture, Reactionless

CROSS_TOL = 1e-3  # rad (m for prismatic joints): the bound on any crossing of a range end


def _load(name: str) -> rnsqp.System:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # URDF import warnings (dropped friction, mimic)
        if name == "talos_welded":  # Talos with its base welded: all 32 joints, torque-limited, under gravity
            r = urdf.ROBOTS["talos"]
            system = rnsqp.System.from_file(urdf.robots_dir() / r.urdf, srdf=urdf.robots_dir() / r.srdf, home=r.home)
        else:
            system = rnsqp.load(name)
    system.mj_model.opt.timestep = min(system.mj_model.opt.timestep, 1e-3)  # the judge runs at 1 kHz
    return system


def _crossing(system: rnsqp.System, q_log: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Per tick and joint: how far past its range the joint is (negative inside)."""
    jq = np.array([system.joint_positions(q) for q in q_log])[:, idx]
    return np.maximum(jq - system.q_upper[idx], system.q_lower[idx] - jq)


def test_braking_bound_is_viable_for_a_held_acceleration():
    # A double integrator under the worst admissible input (a = hi every tick, i.e. always pushing into
    # the upper end) from random viable states: it never crosses q_max - margin, and full braking
    # (-a_brake) stays admissible every tick, so the bound is never infeasible for a viable joint.
    rng = np.random.default_rng(0)
    T, a_b, q_hi = 1e-3, 10.0, 1.0
    for _ in range(200):
        D = rng.uniform(0.0, 1.0)
        v = rng.uniform(-3.0, 1.0) * np.sqrt(2 * a_b * D)  # inside the viable set v^2 <= 2 a_b D
        q = q_hi - LIMIT_MARGIN - D
        for _ in range(3000):
            lo, hi = viable_acceleration_bounds(np.array([q]), np.array([v]), np.array([-np.inf]), np.array([q_hi]),
                                                np.array([np.inf]), np.array([a_b]), np.array([np.inf]), T)
            assert hi[0] >= -a_b * (1 + 1e-6)  # round-off of the root (cancellation near v1 = 0)
            a = hi[0]
            q, v = q + v * T + 0.5 * a * T * T, v + a * T
            assert q <= q_hi - LIMIT_MARGIN + 1e-9


@pytest.mark.parametrize("rate_limits", [False, True])
def test_limit_tables_bounds_equal_the_reference_function_bit_for_bit(rate_limits):
    # LimitTables.viable_bounds (the controller's per-tick path, the period's constants kept) runs
    # viable_acceleration_bounds' arithmetic with those constants cached: the same bits, on states inside the
    # range, past either end and too fast to stop, with and without speed/acceleration limits and with one
    # joint's range made infinite (its bound must be infinite, not NaN)
    system = rnsqp.load("space-arm7")
    if rate_limits:
        system.set_joint_limits(system.actuator_names[0], velocity=1.5, acceleration=20.0)
        system.set_joint_limits(system.actuator_names[3], velocity=0.7)
    lim = LimitTables(system)
    lim_inf = LimitTables(system)
    lim_inf.q_upper = lim_inf.q_upper.copy()
    lim_inf.q_upper[1] = np.inf
    lim_inf._ends = np.concatenate([lim_inf.q_upper - LIMIT_MARGIN, -(lim_inf.q_lower + LIMIT_MARGIN)])
    lim_inf._finite_ends = np.isfinite(lim_inf._ends)
    rng = np.random.default_rng(3)
    n = lim.joint_dofs.size
    for tables in (lim, lim_inf):
        for T in (1e-3, 2e-3):
            for _ in range(200):
                span = tables.q_upper - tables.q_lower
                mid = np.where(np.isfinite(span), 0.5 * (tables.q_upper + tables.q_lower), 0.0)
                half = np.where(np.isfinite(span), 0.5 * span, 1.0)
                q = mid + half * rng.uniform(-1.05, 1.05, n)  # some past the ends
                v = rng.normal(0.0, 2.0, n)
                got = tables.viable_bounds(q, v, T)
                want = viable_acceleration_bounds(q, v, tables.q_lower, tables.q_upper, tables.v_max, tables.a_brake,
                                                  tables.a_box, T)
                for g, w in zip(got, want):
                    assert np.array_equal(g, w), (g, w)
    assert np.isinf(lim_inf.viable_bounds(np.zeros(n), np.zeros(n), 1e-3)[1][1])


def test_space_arm7_step_target_keeps_the_wrist_inside_and_the_base_still():
    # The reproducer: a 10 cm step of the tool pulls the wrist roll j7 into its lower end. Braking
    # at 10 rad/s^2 from the viable bound stops it LIMIT_MARGIN inside; MuJoCo's limit force never acts
    # (it acts only past the end), so nothing the QP did not plan turns the base: the reactionless level
    # holds it to the integration drift of a reactionless motion (3.4e-6 deg over 3 s at 0.6 rad/s in
    # DESIGN; the wrist here peaks at ~8 rad/s, so 1e-4 deg leaves a margin and still fails for any
    # unplanned torque: one tick of MuJoCo's limit force turned it 6e-5 deg and more before).
    system = rnsqp.load("space-arm7")
    st = system.keyframe()
    p0 = system.dynamics(st.q, st.v).frame_placement("tool").translation
    stack = (Reactionless("base") / EndLinkMotion("tool", target=p0 + np.array([0.1, 0.1, -0.1]), kp=100, kd=20)
             / Posture(kp=5, kd=4))
    run = simulate(system, rnsqp.Controller(system, stack), duration=1.5, progress=False)
    idx = np.arange(6, 13)
    cross = _crossing(system, run.log["q"], idx)
    assert cross.max() <= CROSS_TOL
    assert cross[:, 6].max() > -2 * LIMIT_MARGIN  # j7 did reach its end: the reference is aggressive
    assert run.metrics["unplanned_limit_ticks"] == 0
    assert base_attitude_deg(system, run.log["qpos"]).max() < 1e-4
    assert run.metrics["nan_ticks"] == 0


LIMITED = ["space-arm7", "space-ets7", "flexible-base", "macro-mini", "panda", "talos_welded"]


@pytest.mark.parametrize("name", LIMITED)
def test_posture_beyond_every_limit_is_stopped_at_the_range_ends(name):
    # Every actuated limited joint is driven by a stiff posture (400 1/s^2, 40 1/s) toward a target 0.5
    # beyond its upper (even) or lower (odd) end: the joints run into their ends at speed. Viable bounds stop each
    # one inside: no crossing beyond CROSS_TOL, no MuJoCo joint-limit force on any physics step.
    system = _load(name)
    act = system.actuated
    q0 = system.joint_positions(system.keyframe().q)
    tgt = q0[act].copy()
    for k, a in enumerate(act):
        if np.isfinite(system.q_lower[a]):
            tgt[k] = system.q_upper[a] + 0.5 if k % 2 == 0 else system.q_lower[a] - 0.5
    run = simulate(system, rnsqp.Controller(system, Posture(target=tgt, kp=400.0, kd=40.0)), duration=0.6, progress=False)
    idx = np.array([i for i in range(system.nv) if np.isfinite(system.q_lower[i])], dtype=int)
    cross = _crossing(system, run.log["q"], idx)
    assert run.metrics["nan_ticks"] == 0
    assert cross.max() <= CROSS_TOL
    assert run.metrics["unplanned_limit_ticks"] == 0, run.metrics["unplanned_limit_joints"]
    assert np.max(cross[-1]) > -0.01  # some joint sits at its end: the drive was hard enough to test
    lo, hi = system.torque_lower, system.torque_upper
    assert np.all(run.log["tau"] <= hi + 1e-9) and np.all(run.log["tau"] >= lo - 1e-9)


ARM = """<mujoco model="arm1">
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 0"/>
  <worldbody><body name="link"><joint name="j" type="hinge" axis="0 0 1" range="-1 1"/>
    <inertial pos="0.5 0 0" mass="1" diaginertia="0.01 0.1 0.1"/><geom type="capsule" fromto="0 0 0 1 0 0" size="0.05"/>
  </body></worldbody>
  <actuator><motor name="j" joint="j"/></actuator>
  {custom}
  <keyframe><key name="home" qpos="0"/></keyframe>
</mujoco>"""


def _arm(tmp_path, custom: str = "") -> rnsqp.System:
    path = tmp_path / "arm1.xml"
    path.write_text(ARM.format(custom=custom))
    return rnsqp.System.from_file(path)


def test_mjcf_velocity_and_acceleration_limits_are_read_and_kept(tmp_path):
    # A 1-dof arm told to go 2 rad past its end with kp = 1000: the model's 1.5 rad/s speed limit and
    # 20 rad/s^2 acceleration limit (custom numerics) hold every tick (to the one-tick mismatch between the
    # held acceleration and MuJoCo's integration: 1e-6 relative), and the joint stops inside its range.
    system = _arm(tmp_path, '<custom><numeric name="rnsqp:velocity_limit:j" data="1.5"/>'
                            '<numeric name="rnsqp:acc_limit:j" data="20"/></custom>')
    assert system.velocity_limit[0] == 1.5 and system.acc_limit[0] == 20.0
    ctrl = rnsqp.Controller(system, Posture(target=[3.0], kp=1000.0, kd=60.0))
    run = simulate(system, ctrl, duration=1.5, progress=False)
    v = run.log["v"][:, 0]
    assert np.abs(v).max() <= 1.5 * (1 + 1e-6)
    assert np.abs(run.log["ddq"][:, 0]).max() <= 20.0 * (1 + 1e-9)
    assert run.log["q"][:, 0].max() <= 1.0 and run.log["q"][-1, 0] > 1.0 - 1e-3
    assert run.metrics["unplanned_limit_ticks"] == 0


def test_bad_limit_numerics_name_the_numeric_and_the_joint(tmp_path):
    with pytest.raises(rnsqp.system.ModelError, match="rnsqp:velocity_limit:elbow.*no joint 'elbow'"):
        _arm(tmp_path, '<custom><numeric name="rnsqp:velocity_limit:elbow" data="1"/></custom>')
    with pytest.raises(rnsqp.system.ModelError, match="acceleration limit must be positive"):
        _arm(tmp_path, '<custom><numeric name="rnsqp:acc_limit:j" data="-2"/></custom>')


def test_probe_reports_limit_forces_and_unplanned_contacts(tmp_path):
    # Without joint-limit rows the same drive runs the joint into its end: MuJoCo's limit force acts and
    # the runner reports it per tick (log and metrics) and names the joint.
    system = _arm(tmp_path)
    run = simulate(system, rnsqp.Controller(system, Posture(target=[3.0], kp=100.0, kd=20.0), joint_limits=False),
                   duration=0.5, progress=False)
    assert run.metrics["unplanned_limit_ticks"] > 0
    assert set(run.metrics["unplanned_limit_joints"]) == {"j"}
    assert run.log["unplanned_limit"].sum() == run.metrics["unplanned_limit_ticks"]
    # a ball dropped on a floor under a controller that plans no contact: the contact is unplanned
    path = tmp_path / "ball.xml"
    path.write_text("""<mujoco><compiler angle="radian"/><option timestep="0.001"/><worldbody><geom name="floor" type="plane" size="2 2 .1"/>
      <body name="ball" pos="0 0 0.2"><joint name="z" type="slide" axis="0 0 1" range="-1 1"/>
      <geom type="sphere" size="0.05" mass="1"/></body></worldbody>
      <actuator><motor name="z" joint="z"/></actuator><keyframe><key name="home" qpos="0"/></keyframe></mujoco>""")
    ball = rnsqp.System.from_file(path)
    run = simulate(ball, rnsqp.Controller(ball, Posture(target=[0.0], kp=0.0, kd=0.0), torque_limits=False),
                   duration=0.4, progress=False, state=rnsqp.State(np.zeros(1), np.array([-2.0])))
    assert run.metrics["unplanned_contact_ticks"] > 0
    assert set(run.metrics["unplanned_contact_pairs"]) == {"world|ball"}
