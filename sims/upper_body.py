"""S4 — humanoid upper body on a flexible base (Nenchev 2013, Sect. 4.3, Eqs. 28–30), closed loop in MuJoCo.

Robot ``upper-body`` (Rollin' Justin class, gravity on): a 150 kg platform on two elastic hinges
(``base_pitch`` ~2.9 Hz, ``base_roll`` ~3.5 Hz, damping ratio 0.05; the home key is the static
equilibrium), torso t1..t3, right arm r1..r7, left arm l1..l7. The right hand moves REACH_M forward along a
minimum-jerk line in REACH_TIME_S, from a start posture 20 cm behind its home position to the home
position (see :func:`start_state`: a forward reach from home ends at the edge of the workspace); the
start is the static equilibrium of that posture. The other joints react according to the controller:

* scenario ``upper-body`` (partition ``compensate-left``, degree of redundancy 7 - 2 = 5): the left arm
  compensates the right arm's reaction on the base and injects damping (Eq. 30); the torso is held.
* scenario ``upper-body-torso`` (``compensate-left-torso``, 10 - 2 = 8): torso and left arm compensate.
* controller ``none`` (both scenarios, the same run): the same right-hand reach with torso and left arm
  held by a stiff posture PD: no compensation, the base takes the whole reaction.
* controller ``qp-balance``: ``qp`` whose RNS input ddq_ca also holds the static load (see Gravity).

Stack of ``qp`` / ``closed-form`` / ``qp-balance`` (strict priority ``/``; ``+`` within a level):

    1. EndLinkMotion(right_hand, MinJerkLine, position)  [+ Posture(torso), upper-body only]
    2. CompensatingSubsystem(partition, task_joints = [torso +] right arm, G_c, nonlinear="coriolis")
    3. NullSpacePosture.of_frame(right_hand, right arm)     (I - J_r^+ J_r) ddq_ra   [+ StaticBalance]
    4. NullSpacePosture.of_coupling(partition)              P_bc ddq_ca of Eq. 30

and of ``none``: 1. hand + Posture(torso + left arm); 2. the right-arm null-space posture.

Closed form (:func:`eq30_law`): Eq. 30, ``ddq_c = M_bc^+ (G_c V_b - M_br ddq_r - N) + P_bc ddq_ca``, with
the task arm's ``ddq_r`` from the resolved-acceleration law of its hand, ``ddq_r = J_r^+ (a_hand - J_b dV_b
- J_h ddq_h - J_c ddq_c) + (I - J_r^+ J_r) ddq_ra``: the same hand rows as level 1 (PD on the min-jerk
reference, drift dJ/dt v, world Jacobian J), the base acceleration that Eq. 29 predicts once Eq. 30 holds,
``M_b dV_b = -h_b - (G_c V_b - N)``, and the held torso's PD acceleration ddq_h. In ``upper-body-torso``
the torso is in the compensating set and carries the right shoulder (J_c != 0): ddq_r and ddq_c are solved
together (a 7 x 7 linear solve). ``ddq_ca`` is the compensating posture's PD acceleration (``qp-balance``:
corrected inside ker M_bc to meet the StaticBalance rows, the same least-squares problem as levels 3–4).
Why this is the *fair* comparison: it is the one point that meets every row of the QP stack (hand 3 +
torso 3 + Eq. 30's 2 + ker J_r 4 + ker M_bc 5 = 17 free accelerations in ``upper-body``; 3 + 2 + 4 + 8 =
17 in ``upper-body-torso``), so with no inequality binding the QP must return it to round-off, and
``qp_vs_closed_form_max`` counts every tick (the robot file has no joint or torque limits: nothing binds).
Plain postures at levels 3–4 would be another problem (the torso, which carries the hand, would serve the
right-arm posture; the compensating posture would see the right arm's reaction): tasks/nullspace_posture.py.

Gravity (``nonlinear="coriolis"``): N in Eq. 30 is the Coriolis/centrifugal part of the base rows only.
The static gravity moment changes as the arms move (their centres of mass move); cancelling a *static*
moment with joint *accelerations* would need an acceleration that never ends, so in ``qp`` the springs take
the static load and Eq. 30 cancels the dynamic reaction. The base then closes as
``M_b dV_b + (D_b + G_c) V_b + K_b dX_b + Δg_b(q) = 0`` (Eq. 24 with a slowly changing gravity load): it
follows the quasi-static sag of the current posture. Metrics report the raw deflection (from the start)
and the deflection about the quasi-static equilibrium of the measured posture (computed with MuJoCo:
base angles where the springs balance gravity, :class:`QuasiStatic`) — the dynamic part Eq. 30 acts on.
Two measured consequences: (1) Eq. 30's damping term integrates to a coupling momentum of the joints
``~ G_c (X_b - X_b0)``, so while the base sits off its start (a static sag) the compensating arm keeps
creeping (0.1–0.3 rad/s here) and the sag drifts slowly after the reach; (2) reactionless motion imposes
no inertial force but does move the centre of mass, so the RNS input can carry the static load:
``qp-balance`` spends it on :class:`~tasks.static_balance.StaticBalance` (frozen-base CoM x, y held), and
the base keeps its start equilibrium — at the price of larger compensating excursions.

Units: SI; angles in degrees where the key says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

import rnsqp
from rnsqp import closed_form as cf
from rnsqp.controller import Controller
from rnsqp.rns import coupling_inertia_of, pinv, reactionless_projector
from rnsqp.sim.loop import simulate
from rnsqp.sim.record import Run, sibling_runs
from rnsqp.system import State, System
from rnsqp.trajectory import MinJerkLine
from tasks import CompensatingSubsystem, EndLinkMotion, Posture
from tasks.nullspace_posture import NullSpacePosture
from tasks.static_balance import StaticBalance

from .scenario import Scenario

CONTROLLERS = ("qp", "closed-form", "none", "qp-balance")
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


# ---- model helpers -----------------------------------------------------------------------------
def damping_gain(system: System, zeta: float = ZETA_TARGET) -> np.ndarray:
    """G_c (2 x 2 diagonal, N·m·s/rad) that raises each base mode's damping ratio to ``zeta`` (Eq. 24).

    Eq. 24's closed loop ``M_b dV_b + (D_b + G_c) V_b + K_b dX_b = 0`` per axis at home (M_b diagonal
    to 1e-19 here): ``zeta = (D + G) / (2 sqrt(K M))`` so ``G = 2 zeta sqrt(K M) - D``.
    """
    b = [system.dof_slices[j].start for j in BASE]
    st = system.keyframe()
    M = system.dynamics(st.q, st.v).M[np.ix_(b, b)]
    K, D = system.stiffness[b], system.damping[b]
    return np.diag(2.0 * zeta * np.sqrt(K * np.diag(M)) - D)


def damping_ratio_open(system: System) -> np.ndarray:
    """Damping ratio of each base mode at home without injection, ``D / (2 sqrt(K M))``."""
    b = [system.dof_slices[j].start for j in BASE]
    st = system.keyframe()
    M = np.diag(system.dynamics(st.q, st.v).M[np.ix_(b, b)])
    return system.damping[b] / (2.0 * np.sqrt(system.stiffness[b] * M))


class QuasiStatic:
    """Base angles [rad] at which the springs balance gravity for given joint angles (MuJoCo's model).

    Newton on the base rows of ``qfrc_passive - qfrc_bias`` at zero velocity (springs minus gravity),
    with the 2 x 2 Jacobian taken once at home by central differences; converges to 1e-12 rad in 2–3
    steps for the milliradian sags here.
    """

    def __init__(self, system: System):
        self.m = system.mj_model
        self.d = mujoco.MjData(self.m)
        self.qadr = [int(self.m.jnt_qposadr[mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in BASE]
        self.vadr = [int(self.m.jnt_dofadr[mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in BASE]
        home = system.bridge.qpos_from_q(system.keyframe().q)
        self.Jinv = np.linalg.inv(self._jacobian(home))

    def _residual(self, qpos: np.ndarray) -> np.ndarray:
        d = self.d
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.m, d)
        return (d.qfrc_passive - d.qfrc_bias)[self.vadr]

    def _jacobian(self, qpos: np.ndarray, eps: float = 1e-6) -> np.ndarray:
        J = np.zeros((2, 2))
        for k, a in enumerate(self.qadr):
            qp, qm = qpos.copy(), qpos.copy()
            qp[a] += eps
            qm[a] -= eps
            J[:, k] = (self._residual(qp) - self._residual(qm)) / (2 * eps)
        return J

    def __call__(self, qpos: np.ndarray, iters: int = 6, tol: float = 1e-12) -> np.ndarray:
        q = np.array(qpos, dtype=float)
        for _ in range(iters):
            step = -self.Jinv @ self._residual(q)
            q[self.qadr] += step
            if np.max(np.abs(step)) < tol:
                break
        return q[self.qadr].copy()


# ---- the closed-form law -----------------------------------------------------------------------
def eq30_law(system: System, partition, hand: EndLinkMotion, hold: Posture | None, comp: CompensatingSubsystem,
             right_posture: NullSpacePosture, comp_posture: NullSpacePosture, balance: StaticBalance | None):
    """Eq. 30 with the task arm's acceleration from its hand law and ddq_ca from the static balance (module doc).

    Returns a law ``ctx -> nv-vector`` (NaN on the base rows, which the physics completes).
    """
    nv = system.nv
    b = list(partition.base)
    c = list(partition.active)
    r = [system.dof_slices[j].start for j in RIGHT]
    h = [] if hold is None else list(hold.idx)  # held joints (torso in upper-body): prescribed, not compensating
    R = tuple(h + r)  # Eq. 30's "r": every joint whose acceleration is prescribed before the compensation

    def law(ctx):
        dyn, v = ctx.dyn, ctx.state.v
        V_b = v[b]
        N = comp.base_nonlinear(ctx)
        rhs = comp.G @ V_b - N  # Eq. 30's wanted base-row force of (task + compensating) joints
        dV_b = np.linalg.solve(dyn.M[np.ix_(b, b)], -dyn.h[b] - rhs)  # Eq. 29 once Eq. 30 holds
        rows = hand.rows(ctx)  # J dv = a_hand (PD + feedforward - drift): the QP's level-1 rows
        J, a_hand = rows.A[:, :nv], rows.b
        a_h = hold.rows(ctx).b if hold is not None else np.zeros(0)
        a_rp = Posture.rows(right_posture, ctx).b  # the plain PD accelerations that the projectors act on
        a_ca = Posture.rows(comp_posture, ctx).b
        J_r, J_c = J[:, r], J[:, c]
        Jr_pinv = pinv(J_r)
        M_bc, _ = coupling_inertia_of(dyn, partition, tuple(c))
        M_bR, _ = coupling_inertia_of(dyn, partition, R)
        M_bh, M_br = M_bR[:, : len(h)], M_bR[:, len(h) :]
        Mbc_pinv, P_bc = pinv(M_bc), reactionless_projector(M_bc)
        # task arm: ddq_r = u0 - X ddq_c; Eq. 30: ddq_c = w0 - Y ddq_r + P_bc xi (xi = ddq_ca)
        a_task = a_hand - J[:, b] @ dV_b - (J[:, h] @ a_h if h else 0.0)
        u0 = Jr_pinv @ a_task + reactionless_projector(J_r) @ a_rp
        X = Jr_pinv @ J_c  # zero unless the compensating set carries the hand (the torso in upper-body-torso)
        Y = Mbc_pinv @ M_br
        w0 = Mbc_pinv @ (rhs - M_bh @ a_h)
        S = np.linalg.inv(np.eye(len(r)) - X @ Y)
        r0, Rx = S @ (u0 - X @ w0), -S @ X @ P_bc  # ddq_r = r0 + Rx xi
        c0, Cx = w0 - Y @ r0, P_bc - Y @ Rx  # ddq_c = c0 + Cx xi
        xi = P_bc @ a_ca  # Eq. 30's RNS input: the compensating posture ...
        if balance is not None:  # ... corrected, inside ker M_bc, to hold the static load (StaticBalance rows)
            g = balance.rows(ctx)
            Jg = g.A[:, :nv]
            A = Jg[:, r] @ Rx + Jg[:, c] @ Cx
            resid = g.b - (Jg[:, h] @ a_h if h else 0.0) - Jg[:, r] @ r0 - Jg[:, c] @ c0 - A @ xi
            xi = xi + pinv(A) @ resid
        ddq_r = r0 + Rx @ xi
        ddq_c = cf.eq30_compensating_acceleration(M_bc, M_bR, np.concatenate([a_h, ddq_r]), N, comp.G, V_b, xi)
        out = np.full(nv, np.nan)
        out[h] = a_h
        out[r] = ddq_r
        out[c] = ddq_c
        return out

    return law


# ---- the scenarios -----------------------------------------------------------------------------
@dataclass
class _Setup:
    system: System
    controller: Controller
    reference: MinJerkLine
    state: State
    metrics: dict = field(default_factory=dict)


def start_state(system: System) -> State:
    """The reach's start: right hand REACH_M behind its home position, everything else at home, at rest,
    the base at the static equilibrium of that posture (so nothing moves before the reach).

    Why not start at home: home has the right hand 0.69 m from the shoulder of a 0.9 m arm; a 20 cm
    forward reach from there ends at 0.89 m, at the edge of the workspace (the right arm's smallest
    Jacobian singular value falls towards 0, and in ``upper-body-torso`` the compensating torso yaw pulls
    the shoulder back and the run diverged at 0.78 s). Starting 20 cm back makes the reach end at the
    home hand position (0.51 -> 0.69 m from the shoulder). The right arm's start posture is found by
    Gauss–Newton on the hand position with a null-space pull to the home posture (converged to 1e-12 m).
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
    qs = QuasiStatic(system)
    qpos = system.bridge.qpos_from_q(q)
    b = [system.dof_slices[j].start for j in BASE]
    q[b] = qs(qpos)  # base angles [rad] (hinges: Pinocchio q = MuJoCo qpos, no ref offsets in this file)
    return State(q=q, v=z.copy())


def hand_reference(system: System, state: State) -> MinJerkLine:
    """Min-jerk line from the hand's start position, REACH_M along REACH_DIR (world)."""
    p0 = system.dynamics(state.q, state.v).frame_placement(HAND).translation.copy()
    return MinJerkLine(p0, p0 + REACH_M * REACH_DIR, REACH_TIME_S, t0=REACH_T0_S)


def build(scenario: str, controller: str) -> _Setup:
    """Robot, stack, closed form and controller of one scenario and controller."""
    if controller not in CONTROLLERS:
        raise ValueError(f"scenario {scenario!r}: controller must be one of {CONTROLLERS}, got {controller!r}")
    pname = {"upper-body": "compensate-left", "upper-body-torso": "compensate-left-torso"}[scenario]
    system = rnsqp.load(ROBOT)
    p = system.partition(pname)
    state = start_state(system)
    ref = hand_reference(system, state)
    G = damping_gain(system)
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
        "damping_ratio_open": damping_ratio_open(system).tolist(),
    }
    if controller == "none":
        hold = Posture(at_start(TORSO + LEFT), kp=HOLD_KP, kd=HOLD_KD, joints=TORSO + LEFT, name="hold_torso_left")
        ctrl = Controller(system, (hand + hold) / right_posture)
        metrics["none_motion"] = "same hand reach; torso and left arm held by a posture PD; no compensation"
        return _Setup(system, ctrl, ref, state, metrics)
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
    balance = StaticBalance(BASE, reference_q=state.q, kp=BAL_KP, kd=BAL_KD) if controller == "qp-balance" else None
    # level 3: the right arm's redundancy (rank 4) [+ the static load: 2 rows, met inside ker M_bc]; level 4:
    # what is left of ker M_bc goes to the compensating posture (met exactly in qp, in least squares with
    # the static balance, which took 2 of its dimensions)
    level3 = right_posture + balance if balance is not None else right_posture
    stack = level1 / comp / level3 / comp_posture
    for t in stack.tasks:  # the law reads the tasks' bound indices and rows (Controller binds them again)
        t.bind(system)
    law = eq30_law(system, p, hand, hold, comp, right_posture, comp_posture, balance)
    metrics["static_balance"] = balance is not None
    ctrl = Controller(system, stack, mode="closed-form" if controller == "closed-form" else "qp", closed_form=law)
    return _Setup(system, ctrl, ref, state, metrics)


def _mj_indices(system: System):
    m = system.mj_model
    qadr = [int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in BASE]
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, HAND)
    return qadr, sid


def _run(scenario: str, controller: str, duration: float | None, out, progress: bool) -> Run:
    setup = build(scenario, controller)
    system, ref = setup.system, setup.reference
    duration = DURATIONS[scenario] if duration is None else duration
    qadr, sid = _mj_indices(system)

    def on_tick(t, st, command, data):
        return {"hand_pos": data.site_xpos[sid].copy(), "hand_ref": ref.sample(t)[0]}

    run = simulate(system, setup.controller, duration, state=setup.state, on_tick=on_tick, progress=progress,
                   controller_name=controller)
    _metrics(run, system, ref, qadr)
    return _finish(run, scenario, setup, out)


def _metrics(run: Run, system: System, ref: MinJerkLine, qadr) -> None:
    """Scenario keys from the MuJoCo log (module doc); writes base_* signals into run.log.

    Base deflection = base (pitch, roll) measured in MuJoCo minus its value at t = 0 (the start is the
    static equilibrium of the start posture); its norm over the two axes in degrees. Quasi-static sag =
    the equilibrium base angles of each measured joint posture (:class:`QuasiStatic`), same reference.
    """
    qpos = run.log["qpos"]
    base = qpos[:, qadr]
    qs = QuasiStatic(system)
    eq = np.array([qs(x) for x in qpos])  # equilibrium base angles of each measured posture [rad]
    defl = np.degrees(base - base[0])
    sag = np.degrees(eq - base[0])
    dyn = defl - sag
    run.log["base_deflection_deg"], run.log["base_static_sag_deg"] = defl, sag
    norm = np.linalg.norm(defl, axis=1)
    err = np.linalg.norm(run.log["hand_pos"] - run.log["hand_ref"], axis=1)
    m = run.metrics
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


def _finish(run: Run, scenario: str, setup: _Setup, out) -> Run:
    run.metrics["scenario"] = scenario
    run.metrics.update(setup.metrics)
    if out is not None:
        out = Path(out)
        run.save(out)
        run.plot(out, signals=["q", "v", "tau", "residual", "timing", "closed_form_diff"]
                 if run.metrics.get("qp_vs_closed_form_max") is not None else ["q", "v", "tau", "residual", "timing"])
        plot_comparison(out, scenario)
    return run


def plot_comparison(out: Path, scenario: str) -> list[Path]:
    """Base pitch/roll vs time and the hand path for every controller of ``scenario`` found next to ``out``.

    Reads ``<out.parent>/<scenario>-<controller>/log.npz`` (the layout of ``rnsqp run`` and ``rnsqp report``),
    so after running all three controllers the last run's folder holds the full comparison.
    """
    from matplotlib.figure import Figure

    out = Path(out)
    keys = ("t", "base_deflection_deg", "base_static_sag_deg", "hand_pos", "hand_ref")
    logs = {c: r.log for c, r in sibling_runs(out, scenario, CONTROLLERS, keys).items()}
    if not logs:
        return []
    colors = {"qp": "C0", "closed-form": "C2", "none": "C3", "qp-balance": "C1"}
    fig = Figure(figsize=(9, 6), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    for k, (ax, label) in enumerate(zip(axes, ("pitch", "roll"))):
        for c, lg in logs.items():
            ls = "--" if c == "closed-form" else "-"
            ax.plot(lg["t"], lg["base_deflection_deg"][:, k], ls, color=colors[c], lw=1.2, label=f"{c}")
            ax.plot(lg["t"], lg["base_static_sag_deg"][:, k], ":", color=colors[c], lw=1.0,
                    label=f"{c}: quasi-static sag")
        ax.set_ylabel(f"base {label} [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=3)
    axes[1].set_xlabel("time [s]")
    axes[0].set_title(f"{scenario}: base deflection (MuJoCo), right hand reaches {REACH_M * 100:.0f} cm in {REACH_TIME_S:g} s")
    paths = [out / "base_compare.png"]
    fig.savefig(paths[0], dpi=110)

    fig = Figure(figsize=(12, 4.2), layout="constrained")
    axes = fig.subplots(1, 3)
    first = next(iter(logs.values()))
    p0, p1 = first["hand_ref"][0], first["hand_ref"][-1]
    d = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-12)  # the line's direction
    for c, lg in logs.items():
        ls = "--" if c == "closed-form" else "-"
        rel = lg["hand_pos"] - p0
        along = rel @ d
        off = np.linalg.norm(rel - np.outer(along, d), axis=1)  # distance from the straight line
        err = np.linalg.norm(lg["hand_pos"] - lg["hand_ref"], axis=1)
        axes[0].plot(along * 100, off * 1e3, ls, color=colors[c], lw=1.0, label=c)
        axes[1].plot(lg["t"], along * 100, ls, color=colors[c], lw=1.0, label=c)
        axes[2].plot(lg["t"], err * 1e3, ls, color=colors[c], lw=1.0, label=c)
    axes[1].plot(first["t"], (first["hand_ref"] - p0) @ d * 100, "k:", lw=1.0, label="reference")
    axes[0].set_xlabel("hand position along the line [cm]")
    axes[0].set_ylabel("distance from the line [mm]")
    axes[0].set_title(f"{scenario}: right hand path")
    axes[1].set_xlabel("time [s]")
    axes[1].set_ylabel("hand position along the line [cm]")
    axes[1].set_title("progress (min-jerk reference)")
    axes[2].set_xlabel("time [s]")
    axes[2].set_ylabel("|hand - reference| [mm]")
    axes[2].set_title("tracking error (MuJoCo site)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    paths.append(out / "hand_path.png")
    fig.savefig(paths[1], dpi=110)
    return paths


def run_upper_body(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                   progress: bool = True) -> Run:
    """S4: the right hand reaches; the left arm compensates (Eq. 30), torso held."""
    return _run("upper-body", controller, duration, out, progress)


def run_upper_body_torso(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                         progress: bool = True) -> Run:
    """S4: the right hand reaches; torso and left arm compensate (Eq. 30)."""
    return _run("upper-body-torso", controller, duration, out, progress)


DURATIONS = {"upper-body": 3.0, "upper-body-torso": 3.0}  # s: reach 0.1–1.1 s, then ~2 s of base settling
QUICK_DURATIONS = {"upper-body": 1.2, "upper-body-torso": 1.2}  # s: the whole reach

_TARGETS = {
    "base_deflection_peak_deg": "<= 20% of none (raw, from the start; static sag included)",
    "base_deflection_dynamic_peak_deg": "<= 20% of none (about the quasi-static sag of the posture)",
    "base_static_sag_final_deg": "reported (equilibrium of the end posture)",
    "task_error_final_m": "reported",
    "torso_excursion_max_rad": "reported",
    "left_arm_excursion_max_rad": "reported",
}
TARGETS = {
    "upper-body": {**_TARGETS, "degree_of_redundancy": "5"},
    "upper-body-torso": {**_TARGETS, "degree_of_redundancy": "8"},
}

SCENARIOS = [
    Scenario("upper-body", ROBOT, CONTROLLERS, run_upper_body, DURATIONS["upper-body"], QUICK_DURATIONS["upper-body"],
             "S4: right hand reaches 20 cm in 1 s; the left arm compensates (Eq. 30), torso held", TARGETS["upper-body"]),
    Scenario("upper-body-torso", ROBOT, CONTROLLERS, run_upper_body_torso, DURATIONS["upper-body-torso"],
             QUICK_DURATIONS["upper-body-torso"],
             "S4: right hand reaches 20 cm in 1 s; torso and left arm compensate (Eq. 30)", TARGETS["upper-body-torso"]),
]
