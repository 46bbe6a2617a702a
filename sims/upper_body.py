"""S4 — humanoid upper body on a flexible base (Nenchev 2013, Sect. 4.3, Eqs. 28–30), closed loop in MuJoCo.

Robot ``upper-body`` (a platform on two elastic hinges, torso, two 7-DOF arms): the right hand reaches REACH_M
forward along a minimum-jerk line. Scenario ``upper-body``: the left arm compensates the reaction on the base
and injects damping (Eq. 30, :class:`rnsqp.laws.compensation.CompensationLaw`), torso held; ``upper-body-torso``:
torso and left arm compensate, and Eq. 30's RNS input also holds the static load (``STATIC_BALANCE``,
issue 10). Controllers ``qp``, ``closed-form``, ``none`` (no compensation); ``upper-body`` adds ``qp-balance``
(its qp with the static balance), ``upper-body-torso`` adds ``qp-no-balance`` (its qp without it). Stacks, the
closed form, gravity and measurements: docs/systems/S4-upper-body.md.
"""

from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np

import rnsqp
from rnsqp.controller import Controller
from rnsqp.laws.compensation import CompensationLaw
from rnsqp.laws.equilibrium import QuasiStatic
from rnsqp.laws.modes import axis_damping_gain, axis_damping_ratio
from rnsqp.rns import pinv
from rnsqp.sim import plots
from rnsqp.sim.mujoco_reference_upper import compensation_certificates
from rnsqp.sim.record import Run, sibling_runs
from rnsqp.sim.scenario import Scenario, Setup
from rnsqp.system import State, System
from rnsqp.trajectory import MinJerkLine
from rnsqp.tasks import CompensatingSubsystem, EndLinkMotion, Posture
from rnsqp.tasks.nullspace_posture import NullSpacePosture
from rnsqp.tasks.static_balance import StaticBalance

SCENARIO_CONTROLLERS = {"upper-body": ("qp", "closed-form", "none", "qp-balance"),
                        "upper-body-torso": ("qp", "closed-form", "none", "qp-no-balance")}
CONTROLLERS = ("qp", "closed-form", "none", "qp-balance", "qp-no-balance")  # every name either scenario runs
# the runs whose Eq. 30 RNS input also holds the static load (StaticBalance, level 3); upper-body-torso's qp
# misses its raw-peak target without it (29 % of none, all static sag; issue 10, docs/systems/S4-upper-body.md)
STATIC_BALANCE = {("upper-body", "qp-balance"), ("upper-body-torso", "qp"), ("upper-body-torso", "closed-form")}
ROBOT = "upper-body"
TORSO = ("t1", "t2", "t3")
RIGHT = tuple(f"r{i}" for i in range(1, 8))
LEFT = tuple(f"l{i}" for i in range(1, 8))
BASE = ("base_pitch", "base_roll")
HAND = "right_hand"

REACH_M = 0.20  # m, hand travel (issue 4)
REACH_TIME_S = 1.0  # s (issue 4)
REACH_T0_S = 0.1  # s: the reach starts after 0.1 s at rest (the plots show the base still before)
REACH_DIR = np.array([1.0, 0.0, 0.0])  # world x = forward
HAND_KP, HAND_KD = 400.0, 40.0  # 1/s^2, 1/s: hand PD around the min-jerk feedforward, critically damped at 20 rad/s
HOLD_KP, HOLD_KD = 400.0, 40.0  # torso hold (upper-body) and torso + left arm hold (none), same loop
NS_KP, NS_KD = 10.0, 2.0 * math.sqrt(10.0)  # null-space postures (right-arm redundancy, Eq. 30's ddq_ca)
BAL_KP, BAL_KD = 100.0, 20.0  # 1/s^2, 1/s: static balance (CoM x, y with the base frozen), critically damped
ZETA_TARGET = 0.3  # damping ratio of each base mode with Eq. 30's G_c injected (file: 0.05)


# ---- the scenarios -----------------------------------------------------------------------------
def start_state(system: System) -> State:
    """The reach's start: right hand REACH_M behind its home position, everything else at home, at rest,
    the base at the static equilibrium of that posture (so nothing moves before the reach; why not home:
    docs/systems/S4-upper-body.md). The right arm's posture: Gauss–Newton on the hand position with a
    null-space pull to home (converged to 1e-12 m).
    """
    if system.nq != system.nv:
        raise ValueError(f"robot {system.name!r}: start_state assumes one coordinate per dof")
    home = system.keyframe()
    q = home.q.copy()
    r = [system.dof_slices[j].start for j in RIGHT]
    z = np.zeros(system.nv)
    target = system.dynamics(q, z).frame_placement(HAND).translation - REACH_M * REACH_DIR
    for _ in range(200):
        dyn = system.dynamics(q, z)
        e = target - dyn.frame_placement(HAND).translation
        if np.linalg.norm(e) < 1e-12:
            break
        J = dyn.frame_jacobian(HAND)[:3][:, r]
        Jp = pinv(J)
        q[r] += Jp @ e + 0.5 * (np.eye(len(r)) - Jp @ J) @ (home.q[r] - q[r])
    else:
        raise RuntimeError(f"start_state: hand IK did not converge (error {np.linalg.norm(e):.2e} m)")
    qs = QuasiStatic(system, BASE)
    qpos = system.bridge.qpos_from_q(q)
    b = [system.dof_slices[j].start for j in BASE]
    q[b] = qs(qpos)  # base angles [rad] (hinges: Pinocchio q = MuJoCo qpos, no ref offsets in this file)
    return State(q=q, v=z.copy())


def hand_reference(system: System, state: State) -> MinJerkLine:
    """Min-jerk line from the hand's start position, REACH_M along REACH_DIR (world)."""
    p0 = system.dynamics(state.q, state.v).frame_placement(HAND).translation.copy()
    return MinJerkLine(p0, p0 + REACH_M * REACH_DIR, REACH_TIME_S, t0=REACH_T0_S)


def build(scenario: str, controller: str) -> Setup:
    """Robot, stack, closed form and controller of one scenario and controller (``context``: the hand's reference)."""
    pname = {"upper-body": "compensate-left", "upper-body-torso": "compensate-left-torso"}[scenario]
    system = rnsqp.load(ROBOT)
    p = system.partition(pname)
    state = start_state(system)
    ref = hand_reference(system, state)
    G = axis_damping_gain(system, BASE, ZETA_TARGET)
    q0 = system.joint_positions(state.q)

    def at_start(joints):  # posture targets: the start posture (the arms are at rest there)
        return q0[[system.dof_slices[j].start for j in joints]]

    hand = EndLinkMotion(HAND, ref, kp=HAND_KP, kd=HAND_KD, rows="position", name="right_hand")
    right_posture = NullSpacePosture.of_frame(HAND, RIGHT, rows="position", target=at_start(RIGHT), kp=NS_KP,
                                              kd=NS_KD, name="right_posture")
    metrics = {
        "partition": pname,
        "degree_of_redundancy": p.rns_dimension,  # active dim minus base rows (Sect. 4.3: 5 and 8)
        "degree_of_redundancy_all": system.partition("all").rns_dimension,  # 17 - 2 = 15
        "reach_m": REACH_M, "reach_time_s": REACH_TIME_S, "reach_direction": REACH_DIR.tolist(),
        "G_c_Nms_per_rad": np.diag(G).tolist(), "damping_ratio_target": ZETA_TARGET,
        "damping_ratio_open": axis_damping_ratio(system, BASE).tolist(),
    }
    if controller == "none":
        hold = Posture(at_start(TORSO + LEFT), kp=HOLD_KP, kd=HOLD_KD, joints=TORSO + LEFT, name="hold_torso_left")
        ctrl = Controller(system, (hand + hold) / right_posture)
        metrics["none_motion"] = "same hand reach; torso and left arm held by a posture PD; no compensation"
        return _setup(system, ctrl, ref, state, metrics)
    if pname == "compensate-left":
        hold = Posture(at_start(TORSO), kp=HOLD_KP, kd=HOLD_KD, joints=TORSO, name="hold_torso")
        level1 = hand + hold
        task_joints = TORSO + RIGHT
    else:
        hold, level1, task_joints = None, hand, RIGHT
    comp = CompensatingSubsystem(p, task_joints=task_joints, gain=G, nonlinear="coriolis", name="compensating")
    c_joints = [n for n, sl in system.dof_slices.items() if sl.start in p.active]
    comp_posture = NullSpacePosture.of_coupling(p, joints=c_joints, target=at_start(c_joints), kp=NS_KP, kd=NS_KD,
                                                name="compensating_posture")
    balance = StaticBalance(BASE, reference_q=state.q, kp=BAL_KP, kd=BAL_KD) \
        if (scenario, controller) in STATIC_BALANCE else None
    # level 3: the right arm's redundancy (rank 4) [+ the static load: 2 rows, met inside ker M_bc]; level 4:
    # what is left of ker M_bc goes to the compensating posture (met exactly in qp, in least squares with
    # the static balance, which took 2 of its dimensions)
    level3 = right_posture + balance if balance is not None else right_posture
    stack = level1 / comp / level3 / comp_posture
    for t in stack.tasks:  # the law reads the tasks' bound indices and rows (Controller binds them again)
        t.bind(system)
    r = [system.dof_slices[j].start for j in RIGHT]
    law = CompensationLaw(system, p, r, hand, comp, right_posture.pd_acceleration, comp_posture.pd_acceleration,
                          hold=hold, balance=balance)
    metrics["static_balance"] = balance is not None
    ctrl = Controller(system, stack, mode="closed-form" if controller == "closed-form" else "qp", closed_form=law)
    certs = compensation_certificates(system, p, hand, G, right_posture, comp_posture, hold, balance)  # MuJoCo Eq. 30
    return _setup(system, ctrl, ref, state, metrics, certs)


def _setup(system: System, ctrl: Controller, ref: MinJerkLine, state: State, metrics: dict, certs=()) -> Setup:
    """The run logs MuJoCo's hand site and the reference of each tick; ``certs``: the run's certificates."""
    sid = system.mj_model.site(HAND).id

    def on_tick(t, st, command, data):
        return {"hand_pos": data.site_xpos[sid].copy(), "hand_ref": ref.sample(t)[0]}

    return Setup(system, ctrl, state, on_tick=on_tick, metrics=metrics, context=ref,
                 signals=["q", "v", "tau", "residual", "timing", "closed_form_diff"], certificates=list(certs))


def reach_metrics(run: Run, setup: Setup) -> dict:
    """Scenario keys from the MuJoCo log (module doc); writes base_* signals into run.log.

    Base deflection = base (pitch, roll) measured in MuJoCo minus its value at t = 0 (the start is the
    static equilibrium of the start posture); its norm over the two axes in degrees. Quasi-static sag =
    the equilibrium base angles of each measured joint posture (:class:`QuasiStatic`), same reference.
    """
    system, m = setup.system, {}
    qadr = [int(system.mj_model.jnt_qposadr[system.mj_model.joint(j).id]) for j in BASE]
    qpos = run.log["qpos"]
    base = qpos[:, qadr]
    qs = QuasiStatic(system, BASE)
    eq = np.array([qs(x) for x in qpos])  # equilibrium base angles of each measured posture [rad]
    defl = np.degrees(base - base[0])
    sag = np.degrees(eq - base[0])
    dyn = defl - sag
    run.log["base_deflection_deg"], run.log["base_static_sag_deg"] = defl, sag
    norm = np.linalg.norm(defl, axis=1)
    err = np.linalg.norm(run.log["hand_pos"] - run.log["hand_ref"], axis=1)
    m["base_deflection_peak_deg"] = float(np.max(norm))
    m["base_pitch_peak_deg"] = float(np.max(np.abs(defl[:, 0])))
    m["base_roll_peak_deg"] = float(np.max(np.abs(defl[:, 1])))
    m["base_deflection_dynamic_peak_deg"] = float(np.max(np.linalg.norm(dyn, axis=1)))  # about the current sag
    m["base_static_sag_final_deg"] = float(np.linalg.norm(sag[-1]))  # equilibrium of the end posture
    m["base_deflection_overshoot_deg"] = float(np.max(norm) - np.linalg.norm(sag[-1]))  # peak beyond the final sag
    m["base_deflection_final_deg"] = float(norm[-1])
    m["base_start_equilibrium_deg"] = np.degrees(base[0]).tolist()  # (pitch, roll) of the start, from home
    m["task_error_final_m"] = float(err[-1])
    m["task_error_max_m"] = float(np.max(err))
    m["hand_travel_m"] = float(np.linalg.norm(run.log["hand_pos"][-1] - run.log["hand_pos"][0]))
    q = run.log["q"]  # the price of the compensation: how far torso and left arm move [rad]
    for group, joints in (("torso", TORSO), ("left_arm", LEFT), ("right_arm", RIGHT)):
        idx = [system.dof_slices[j].start for j in joints]  # hinges: q index = v index in this model
        m[f"{group}_excursion_max_rad"] = float(np.max(np.abs(q[:, idx] - q[0, idx])))
    return m


def reach_figures(run: Run, setup: Setup, out: Path) -> list[Path]:
    """``base_compare.png`` (base pitch/roll vs time) and ``hand_path.png`` (the hand path) for every controller
    of the scenario found next to ``out``, this run's included (saved before its figures).

    Reads ``<out.parent>/<scenario>-<controller>/log.npz`` (the layout of ``rnsqp run`` and ``rnsqp report``),
    so after running all three controllers the last run's folder holds the full comparison.
    """
    out, scenario = Path(out), run.metrics["scenario"]
    keys = ("t", "base_deflection_deg", "base_static_sag_deg", "hand_pos", "hand_ref")
    logs = {c: r.log for c, r in sibling_runs(out, scenario, CONTROLLERS, keys).items()}
    if not logs:
        return []
    fig, axes = plots.figure((9, 6), 2, 1, sharex=True)
    for k, (ax, label) in enumerate(zip(axes, ("pitch", "roll"))):
        plots.by_controller(ax, logs, [
            plots.Series(lambda lg, k=k: lg["base_deflection_deg"][:, k], style={"lw": 1.2}),
            plots.Series(lambda lg, k=k: lg["base_static_sag_deg"][:, k], "{c}: quasi-static sag", {"ls": ":", "lw": 1.0})])
        plots.label(ax, ylabel=f"base {label} [deg]", legend=7, ncol=3)
    axes[1].set_xlabel("time [s]")
    axes[0].set_title(f"{scenario}: base deflection (MuJoCo), right hand reaches {REACH_M * 100:.0f} cm in {REACH_TIME_S:g} s")
    paths = [plots.save(fig, out / "base_compare.png", 110)]

    fig, axes = plots.figure((12, 4.2), 1, 3)
    first = next(iter(logs.values()))
    p0, p1 = first["hand_ref"][0], first["hand_ref"][-1]
    d = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-12)  # the line's direction

    def along(lg):  # hand position along the line [m]
        return (lg["hand_pos"] - p0) @ d

    def off(lg):  # distance from the straight line [m]
        return np.linalg.norm(lg["hand_pos"] - p0 - np.outer(along(lg), d), axis=1)

    plots.by_controller(axes[0], logs, plots.Series(lambda lg: off(lg) * 1e3, style={"lw": 1.0}, x=lambda lg: along(lg) * 100))
    plots.by_controller(axes[1], logs, plots.Series(lambda lg: along(lg) * 100, style={"lw": 1.0}))
    plots.by_controller(axes[2], logs, plots.Series(lambda lg: np.linalg.norm(lg["hand_pos"] - lg["hand_ref"], axis=1) * 1e3,
                                                    style={"lw": 1.0}))
    axes[1].plot(first["t"], (first["hand_ref"] - p0) @ d * 100, "k:", lw=1.0, label="reference")
    plots.label(axes[0], "hand position along the line [cm]", "distance from the line [mm]",
                f"{scenario}: right hand path", legend=7)
    plots.label(axes[1], "time [s]", "hand position along the line [cm]", "progress (min-jerk reference)", legend=7)
    plots.label(axes[2], "time [s]", "|hand - reference| [mm]", "tracking error (MuJoCo site)", legend=7)
    paths.append(plots.save(fig, out / "hand_path.png", 110))
    return paths


def _scenario(name: str, description: str) -> Scenario:
    # 3 s: reach 0.1–1.1 s, then ~2 s of base settling; quick 1.2 s: the whole reach. Targets: jobs/claims.py
    return Scenario(name, ROBOT, SCENARIO_CONTROLLERS[name], 3.0, 1.2, build=partial(build, name),
                    metrics=reach_metrics, figures=reach_figures, description=description)


SCENARIOS = [
    _scenario("upper-body", "S4: right hand reaches 20 cm in 1 s; the left arm compensates (Eq. 30), torso held"),
    _scenario("upper-body-torso", "S4: right hand reaches 20 cm in 1 s; torso and left arm compensate (Eq. 30), "
                                  "the RNS input holding the static load"),
]
