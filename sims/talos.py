"""``talos-balance`` and ``talos-standing``: the RNS balance of S6 on the real humanoid (Talos), in MuJoCo.

Talos (example-robot-data's talos_reduced, 90.3 kg, nv 38, 32 motors with the URDF efforts as torque limits)
stands at ``half_sitting`` on MuJoCo's floor on its URDF foot collision meshes: real contacts, friction 1 (the
floor's and the feet's geom friction), nothing welded. The physics runs at 1 kHz (the URDF import's default
timestep is 2 ms; the runner's judge needs 1 ms or less), the controller at 1 kHz.

The partition (RNS w.r.t. the feet). The feet + floor are the unfixed base; for a free-flyer robot whose every
joint is actuated, the free-flyer rows carry the whole robot's momentum. Partition ``support`` =
``base=root_joint[3:6]; eliminate=root_joint[0:3]; active=*`` (README "Eliminated coordinates"): its rows are
the angular momentum about the system CoM (base axes), ``L = M_b omega_b + M_bm dtheta``, whose rate is the
moment the support (the floor through the soles) and the push apply about the CoM. Level 1 imposes
``M_bm ddtheta + dM_bm/dt dtheta = F_ref`` (Eq. 17) with the balance feedback ``F_ref = -KD_L L``
(:class:`SupportBalance`): the joints' reaction on the composite body is the one that damps the centroidal
angular momentum, so that the robot does not rotate as a whole about its soles (the foot moment of S6, in 3-D).

Where S6's :class:`~sims.balance.FootBalance` is planar (one row, one balance axis, a CoP clip along it) this
module writes the general version: the lean and the push observer act on the horizontal CoM in both axes, and
the CoM is its own task (level 2) instead of a term of F_ref. That is possible here because the centroidal
rows do not constrain the CoM (its acceleration is the linear momentum rate, left to the contact forces),
whereas S6's foot row owns the CoM direction that matters. No clip of F_ref: the soles' CoP rows are hard, and
with 32 joints for 3 rows level 1 never has to trade against them (relaxed/unmet ticks are reported).

* the push observer: ``mu_hat`` [N m, world] is the unknown moment about the fixed support point O (the soles'
  centre at the start, on the floor), ``mu_hat = K_O (L_O - L_O(0) - integral of (tau_pred + mu_hat) dt)``,
  ``L_O = L_G + (c - O) x m dc`` from MuJoCo's state, ``tau_pred`` the moment about O of gravity and of the
  previous command's contact wrenches (the CRB model's prediction; the difference is the push). K_O = 100/s.
* the lean: the CoM's horizontal target is the rest place plus ``LEAN_GAIN (-mu_y, mu_x) / (m g)``: gravity then
  balances (that share of) the push's moment and the CoP returns towards the soles' centre, clipped
  ``LEAN_MARGIN`` inside the rectangle that bounds the two soles. LEAN_GAIN = 0.5: the observer reads about twice
  the push's moment (measured: mu_y 82 N m for 40 N at ~1.1 m, and a spurious mu_x of 58 N m), because its
  prediction uses the commanded contact wrenches, which the joint damping below and the rocking mesh feet make
  differ from MuJoCo's; with the full lean (1.0) qp fell at 40 N, with none (0) too, with 0.5 it stands (measured).

Why a joint impedance beside the QP (measured, the main finding). The model's soles are rigid flat rectangles;
MuJoCo's feet are convex hulls of the URDF meshes whose bottoms are flat only to +-0.5 mm, touching the floor on
3 vertices per foot that change as the foot rocks. With the computed torques alone (S6's ``none``,
``Posture(400, 40)``, or the qp stack, PlanarContact kd 0 or 20) Talos collapses within 0.3 s from the home key:
at tick 0 the planned ddq is 0 but MuJoCo's ankle accelerations are ~500 rad/s^2 (the light feet rock on the
heel vertices), the next tick's posture/contact rows turn those ankle speeds into whole-body accelerations and the
hip/knee torques saturate (reproducer: tests/test_sims_talos.py::test_computed_torque_alone_collapses). With
posture 100/20 and contact kd 20 the computed torques alone stood 0.3 s unpushed (measured late; the push runs
and the bisection were measured with the impedance only). The same torques of tick 0 held by a joint PD alone stand. So both controllers add a joint damping
``-JOINT_D dq`` (20 N m s/rad, the motor servo's; ~ the ankle's rocking mode critically damped) and ``none`` also a
stiffness ``JOINT_K (q_home - q)`` (200 N m/rad, S6's ``_JointStiffness``) to the QP's torques, and the soles'
PlanarContact kd is 20/s; then both stand (tilt 0.2 deg, no relaxed tick). qp gets no joint stiffness: it would
oppose the lean. ``none``'s posture is ``Posture(100, 20)``: with S6's 400/40 it is unstable even with the impedance.

The stack (``qp``, strict priority ``/``; contacts, torque limits and joint limits hard)::

    1. ImposedForceFeedback(support, F_ref = -KD_L L)   3 rows, KD_L = 10/s
    2. CenterOfMass(rest + lean, kp 25, kd 10)           3 rows: 5 rad/s, critically damped, faster than the
                                                          stance's pendulum (sqrt(g/z) = 3.3 rad/s) so the lean
                                                          is done within the 0.5 s rise of the push
    3. EndLinkMotion(right hand holds its pose, kp 100, kd 20)   6 rows: 10 rad/s, critical
    4. Posture(half_sitting, kp 25, kd 10)               5 rad/s, critical: the kernel's soft posture

``none``: ``Posture(kp=100, kd=20)`` (10 rad/s, critical) plus the joint impedance, same contacts and limits. Both soles are :class:`~tasks.PlanarContact` s of the rectangle centred on the sole frame inside the
collision mesh's flat bottom (:func:`sole_rectangle`), mu = the floor's friction.

The push (:class:`~sims.balance.Push`): horizontal, towards +x (on the back), at the CoM of ``torso_2_link``
(``xfrc_applied``), 2 s long with 0.5 s raised-cosine rise and fall, from t = 0.3 s after a settled start
(0.3 s of ``none`` from the home key); runs last 4.8 s (``talos-standing``: no push, 2 s).

"Fell" (S6's rule for two stance feet): a sole tilts more than 0.5 deg (MuJoCo's sole body, angle of its z axis
to the vertical), or a sole carries less than 1 N, or a NaN tick; beyond 2 deg the controller stops (zero
torque). ``recovered``: survived, and at the end the CoM within ``RECOVERED_COM_M`` of its rest place
(horizontal) and every actuated joint within ``RECOVERED_DEG`` of half_sitting. ``cop_margin_min_m``: smallest
distance of MuJoCo's CoP (all sole contacts, summed over 10 ms) to the edge of the convex hull of the soles'
rectangles in contact. ``max_push_survived_N``: bisection (``BISECT_ITERS`` runs in [0, ``BISECT_HI_N``]),
each run stopped at the first tick beyond 0.5 deg.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

import rnsqp
from rnsqp.controller import Controller
from rnsqp.sim.disturbance import Disturbance
from rnsqp.sim.loop import simulate
from rnsqp.sim.probes import centre_of_pressure, normal_loads
from rnsqp.sim.record import Run
from rnsqp.system import State, System
from rnsqp.tasks import CenterOfMass, EndLinkMotion, PlanarContact, Posture
from rnsqp.tasks.imposed_force_feedback import ImposedForceFeedback

from .balance import G, GIVE_UP_DEG, PUSH_DURATION, PUSH_RAMP, PUSH_T0, RECOVERY, SETTLE_S, TILT_LIMIT_DEG, Push, total_mass
from .scenario import Scenario

CONTROLLERS = ("qp", "none")
ROBOT = "talos"
SOLES = ("left_sole_link", "right_sole_link")  # sole frames (bodies in MuJoCo: fixed links are kept)
FEET = ("leg_left_6_link", "leg_right_6_link")  # the bodies whose collision meshes touch the floor
HAND = "gripper_right_base_link"
# joint-limit rows (rnsqp/formulation.py) look this far ahead instead of one control period: with the
# one-period rows Talos fell standing (measured 2026-12-15: joints resting at their range end at half_sitting
# — grippers, wrists — are pulled back at the braking rate tick by tick, and the chatter tips the robot over)
LIMIT_HORIZON = 0.02  # s

PUSH_BODY = "torso_2_link"
PUSH_DIR = (1.0, 0.0, 0.0)  # on the back, forwards
DT = 1e-3  # s, physics timestep (the URDF import's default is 2 ms)

STIFF_KP, STIFF_KD = 100.0, 20.0  # none: 10 rad/s, critical (S6's 400/40 is unstable here, see module doc)
JOINT_K, JOINT_D = 200.0, 20.0  # none: joint impedance added to the torques; qp: the damping only
CONTACT_KD = 20.0  # 1/s, damping of the soles' drift in the model (PlanarContact kd)
KD_L = 10.0  # 1/s, centroidal angular momentum damping (level 1)
COM_KP, COM_KD = 25.0, 10.0  # level 2
HAND_KP, HAND_KD = 100.0, 20.0  # level 3
POSTURE_KP, POSTURE_KD = 25.0, 10.0  # level 4
K_O = 100.0  # 1/s, push observer bandwidth
LEAN_GAIN = 0.5  # fraction of the observed push moment the lean balances (1.0 fell at 40 N: measured, see doc)
LEAN_MARGIN = 0.02  # m, the lean keeps the CoM this far inside the soles' bounding rectangle
FLAT_TOL = 1e-3  # m, a mesh vertex this close to the lowest one is on the sole's flat bottom
CONTACT_MIN_N = 1.0  # N: a sole carrying less is not in the support polygon (and the stance is lost)
COP_FILTER_S = 0.01  # s
RECOVERED_COM_M = 0.01  # m
RECOVERED_DEG = 1.0  # deg
NOMINAL_PUSH_N = 40.0  # N, the logged run's push: none falls (0.57 deg), qp survives (0.23 deg), measured
STANDING_S = 2.0  # s
BISECT_HI_N = 320.0
BISECT_ITERS = 5  # resolution 10 N


def load_talos() -> System:
    """Talos from example-robot-data, physics at ``DT``."""
    system = rnsqp.load(ROBOT)
    system.mj_model.opt.timestep = DT
    return system


def sole_rectangle(system: System) -> tuple[float, float]:
    """(length, width) [m] of the largest rectangle centred on the sole frame inside the foot mesh's flat bottom.

    The flat bottom: the mesh vertices within ``FLAT_TOL`` of the lowest one at the home key (Talos: x in
    [-0.103, 0.092], y in [-0.055, 0.062] about the left sole frame). The rectangle is symmetric because
    PlanarContact's CoP rows are; the smaller half-extent of the two feet is kept.
    """
    m = system.mj_model
    d = system.make_mujoco_data(system.keyframe())
    mujoco.mj_kinematics(m, d)
    hx = hy = math.inf
    for foot, sole in zip(FEET, SOLES):
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, foot)
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == bid and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
        if not geoms:
            raise ValueError(f"robot {system.name!r}: foot body {foot!r} has no collision mesh")
        g = geoms[0]
        k = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[k]: m.mesh_vertadr[k] + m.mesh_vertnum[k]]
        w = d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T
        sb = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, sole)
        r = (w - d.xpos[sb]) @ d.xmat[sb].reshape(3, 3)  # sole axes
        bottom = r[r[:, 2] < r[:, 2].min() + FLAT_TOL]
        hx = min(hx, -bottom[:, 0].min(), bottom[:, 0].max())
        hy = min(hy, -bottom[:, 1].min(), bottom[:, 1].max())
    return 2.0 * hx, 2.0 * hy


def floor_friction(system: System) -> float:
    """Sliding friction of the sole-floor contacts: MuJoCo takes the larger of the two geoms' coefficients."""
    m = system.mj_model
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f) for f in FEET]
    mus = [max(m.geom_friction[floor][0], m.geom_friction[g][0]) for g in range(m.ngeom) if m.geom_bodyid[g] in feet]
    return float(min(mus))


def contacts(system: System, kd: float | None = None) -> list[PlanarContact]:
    length, width = sole_rectangle(system)
    mu = floor_friction(system)
    kd = CONTACT_KD if kd is None else kd
    return [PlanarContact(s, length=length, width=width, mu=mu, name=f"contact:{s}", kd=kd) for s in SOLES]


# ---- the balance feedback ----------------------------------------------------------------------------
class LeanTarget:
    """The CoM task's reference (a trajectory object): the rest place plus the lean, set by SupportBalance."""

    def __init__(self, rest: np.ndarray):
        self.value = np.asarray(rest, float).copy()
        self._zero = np.zeros(3)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.value, self._zero, self._zero


class SupportBalance:
    """Level 1's F_ref (centroidal angular momentum damping) and level 2's CoM target (rest + lean), module doc.

    Called by level 1 once per tick (cached by time); level 2's :class:`LeanTarget` is sampled after it (the
    Controller builds the levels in order). ``note(cmd)`` records the sent contact wrenches: the observer's
    prediction for the next tick.
    """

    def __init__(self, system: System, partition, target: LeanTarget, half_extent: np.ndarray, centre: np.ndarray):
        self.system, self.p, self.target = system, partition, target
        self.base, self.act = list(partition.base), list(partition.active)
        self.mass = total_mass(system)
        self.half = np.asarray(half_extent, float)  # half-extents (x, y) of the soles' bounding rectangle [m]
        self.O = np.asarray(centre, float)  # support point O on the floor [m, world]
        self.rest = target.value.copy()
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self.L0: np.ndarray | None = None
        self.integral, self.mu, self.pred = np.zeros(3), np.zeros(3), np.zeros(3)
        self.t_prev = 0.0
        self.F, self.L, self.lean = np.zeros(3), np.zeros(3), np.zeros(2)
        self.target.value = self.rest.copy()
        self._points: dict[str, np.ndarray] = {}
        self._com = self.rest.copy()

    def __call__(self, ctx) -> np.ndarray:
        if self._t == ctx.t:
            return self.F
        dyn, q, v = ctx.dyn, ctx.state.q, ctx.state.v
        c = ctx.coupling(self.p)
        L = c.M_b @ v[self.base] + c.M_bm @ v[self.act]  # angular momentum about the CoM, base axes
        R = _rotation(q[3:7])
        com, vcom = dyn.com, dyn.com_jacobian @ v
        L_O = R @ L + np.cross(com - self.O, self.mass * vcom)  # about O, world axes
        self._com = com
        if self.L0 is None:
            self.L0, self.t_prev = L_O.copy(), ctx.t
            self.pred = self._gravity_moment()
        else:
            self.integral += (ctx.t - self.t_prev) * (self.pred + self.mu)
            self.t_prev = ctx.t
        self.mu = K_O * (L_O - self.L0 - self.integral)
        lean = LEAN_GAIN * np.array([-self.mu[1], self.mu[0]]) / (self.mass * G)  # gravity balances the push moment
        lim = self.half - LEAN_MARGIN
        xy = np.clip(self.rest[:2] + lean, self.O[:2] - lim, self.O[:2] + lim)
        self.lean = xy - self.rest[:2]
        self.target.value = np.r_[xy, self.rest[2]]
        self.F = -KD_L * L
        self.L, self._t = L, ctx.t
        self._points = {s: dyn.frame_placement(s).translation.copy() for s in SOLES}
        return self.F

    def _gravity_moment(self) -> np.ndarray:
        return np.cross(self._com - self.O, np.array([0.0, 0.0, -self.mass * G]))

    def note(self, cmd) -> None:
        """The model's moment about O for the next tick: gravity + the command's contact wrenches (world axes)."""
        if self._t is None:
            return
        tau = self._gravity_moment()
        for s in SOLES:
            w = cmd.forces[f"contact:{s}"]
            tau = tau + np.cross(self._points[s] - self.O, w[:3]) + w[3:]
        self.pred = tau


def _rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion in Pinocchio's (x, y, z, w) order."""
    x, y, z, w = quat_xyzw
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class _Fell(Exception):
    """Raised in a bisection run at the first tick beyond the tilt limit (the run is a fall)."""


class _Idle:
    """The command after a fall: zero torque, no solve."""

    def __init__(self, nu: int):
        self.tau, self.ddq, self.levels, self.infeasible = np.zeros(nu), None, [], False


class TalosBalance:
    """What the runner drives: a Controller, the balance's observer update, and the fall rule's give-up."""

    def __init__(self, system: System, ctrl: Controller, balance: SupportBalance | None, stiffness: float,
                 damping: float):
        self.system, self.ctrl, self.balance = system, ctrl, balance
        self.K, self.D = stiffness, damping  # joint impedance added to the torques [N m/rad, N m s/rad]
        self.home = system.joint_positions(system.keyframe().q)[system.actuated]
        self.fallen = False  # set by the Monitor (MuJoCo's sole tilt beyond GIVE_UP_DEG)
        self.relaxed_ticks = 0

    @property
    def contact_frames(self) -> list[str]:
        """The soles the controller plans (the runner's probe counts other contacts as unplanned)."""
        return self.ctrl.contact_frames

    def reset(self) -> None:
        self.fallen, self.relaxed_ticks = False, 0
        self.ctrl.reset()
        if self.balance is not None:
            self.balance.reset()

    def step(self, state: State):
        if self.fallen:
            return _Idle(self.system.nu)
        cmd = self.ctrl.step(state)
        if any(lv.status == "relaxed" for lv in cmd.levels):
            self.relaxed_ticks += 1
        s = self.system
        tau = cmd.tau + self.K * (self.home - s.joint_positions(state.q)[s.actuated]) - self.D * state.v[s.actuated]
        # the motors saturate (a relaxed tick's least-squares torques can be huge; the impedance adds to the QP's)
        cmd.tau = np.clip(tau, s.torque_lower, s.torque_upper)
        if self.balance is not None:
            self.balance.note(cmd)
        return cmd


def make_controller(controller: str, system: System | None = None) -> TalosBalance:
    """The scenario's controller, ``qp`` or ``none`` (module doc)."""
    if controller not in CONTROLLERS:
        raise ValueError(f"scenario talos-balance: controller must be one of {CONTROLLERS}, got {controller!r}")
    system = system or load_talos()
    cs = contacts(system)
    if controller == "none":
        ctrl = Controller(system, Posture(kp=STIFF_KP, kd=STIFF_KD, name="posture"), contacts=cs,
                          limit_horizon=LIMIT_HORIZON)
        return TalosBalance(system, ctrl, None, JOINT_K, JOINT_D)
    st = system.keyframe()
    dyn = system.dynamics(st.q, st.v)
    p = system.make_partition("support", base="root_joint[3:6]", eliminate="root_joint[0:3]", active="*")
    feet = np.array([dyn.frame_placement(s).translation for s in SOLES])
    length, width = cs[0].length, cs[0].width
    centre = np.r_[feet[:, :2].mean(axis=0), 0.0]
    half = np.array([0.5 * length, 0.5 * abs(feet[0, 1] - feet[1, 1]) + 0.5 * width])
    target = LeanTarget(dyn.com)
    balance = SupportBalance(system, p, target, half, centre)
    hand = EndLinkMotion(HAND, dyn.frame_placement(HAND), kp=HAND_KP, kd=HAND_KD, rows="pose", name="hand")
    stack = (ImposedForceFeedback(p, balance, name="support_moment")
             / CenterOfMass(target, kp=COM_KP, kd=COM_KD, name="com")
             / hand
             / Posture(kp=POSTURE_KP, kd=POSTURE_KD, name="posture"))
    return TalosBalance(system, Controller(system, stack, contacts=cs, limit_horizon=LIMIT_HORIZON), balance, 0.0, JOINT_D)


# ---- measuring in MuJoCo ----------------------------------------------------------------------------
def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points, counter-clockwise (monotone chain)."""
    pts = sorted(map(tuple, points))
    if len(pts) < 3:
        return np.array(pts)

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def polygon_margin(hull: np.ndarray, p: np.ndarray) -> float:
    """Signed distance [m] of p to the edge of a counter-clockwise convex polygon (> 0 inside)."""
    d = math.inf
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        e = b - a
        d = min(d, float((e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])) / np.linalg.norm(e)))
    return d


class Monitor:
    """on_tick: MuJoCo's sole forces, CoP, support margin and sole tilts; the fall rule (module doc)."""

    def __init__(self, system: System, ctrl: TalosBalance, length: float, width: float, abort: bool = False):
        self.system, self.ctrl, self.abort = system, ctrl, abort
        m = system.mj_model
        self.floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f) for f in FEET]
        self.geom_foot = {g: k for g in range(m.ngeom) for k, b in enumerate(feet) if m.geom_bodyid[g] == b}
        self.soles = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, s) for s in SOLES]
        self.corners = np.array([[sx * 0.5 * length, sy * 0.5 * width, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
        self.window: deque = deque(maxlen=max(1, int(round(COP_FILTER_S / m.opt.timestep))))
        self.tilt_max = 0.0
        self.margin_min = math.inf
        self.lost_contact = False
        self.com0: np.ndarray | None = None
        self.com_drift_max = 0.0

    def __call__(self, t, state, command, data) -> dict:
        fn, moment = normal_loads(self.system.mj_model, data, self.floor, self.geom_foot, 2)
        self.window.append((moment, float(fn.sum())))
        M, F = sum(w[0] for w in self.window), sum(w[1] for w in self.window)
        cop = centre_of_pressure(M, F)
        tilts = [math.degrees(math.acos(min(1.0, float(data.xmat[b][8])))) for b in self.soles]  # R_zz
        tilt = max(tilts)
        self.tilt_max = max(self.tilt_max, tilt)
        if np.any(fn < CONTACT_MIN_N):
            self.lost_contact = True
        corners = [data.xpos[b][:2] + (data.xmat[b].reshape(3, 3) @ self.corners.T).T[:, :2]
                   for k, b in enumerate(self.soles) if fn[k] >= CONTACT_MIN_N]
        margin = polygon_margin(_hull(np.vstack(corners)), cop[:2]) if corners and np.all(np.isfinite(cop)) else 0.0
        self.margin_min = min(self.margin_min, margin)
        com = data.subtree_com[0].copy()
        if self.com0 is None:
            self.com0 = com
        self.com_drift_max = max(self.com_drift_max, float(np.linalg.norm(com[:2] - self.com0[:2])))
        if tilt > GIVE_UP_DEG:
            self.ctrl.fallen = True
        if self.abort and (tilt > TILT_LIMIT_DEG or self.lost_contact):
            raise _Fell
        out = {"sole_tilt_deg": tilt, "sole_force_N": fn, "cop_x_m": float(cop[0]), "cop_y_m": float(cop[1]),
               "cop_margin_m": margin, "com_mujoco_m": com}
        b = self.ctrl.balance
        if b is not None and b._t is not None:
            out.update(mu_hat_Nm=b.mu.copy(), lean_m=b.lean.copy(), L_G=b.L.copy(), F_ref_Nm=b.F.copy())
        return out


# ---- runs ---------------------------------------------------------------------------------------------
_SETTLED: list[State] = []


def settled_state() -> State:
    """half_sitting after SETTLE_S of ``none`` from the home key (the soft contact sunk in), time reset to 0."""
    if not _SETTLED:
        system = load_talos()
        run = simulate(system, make_controller("none", system), SETTLE_S, progress=False)
        _SETTLED.append(State(q=run.log["q"][-1].copy(), v=run.log["v"][-1].copy(), t=0.0))
    s = _SETTLED[0]
    return State(q=s.q.copy(), v=s.v.copy(), t=0.0)


@dataclass
class Outcome:
    """What one run does, from MuJoCo: survived, extremes, recovery."""

    push_N: float
    survived: bool
    sole_tilt_max_deg: float
    cop_margin_min_m: float | None
    recovered: bool
    relaxed_ticks: int
    com_drift_max_m: float
    com_offset_final_m: float | None = None
    joint_error_final_deg: float | None = None


def full_duration() -> float:
    return PUSH_T0 + PUSH_DURATION + RECOVERY


def run_push(controller: str, push_N: float, duration: float | None = None, progress: bool = False,
             log_every: int = 1, abort: bool = False) -> tuple[Run | None, Outcome]:
    """One closed-loop run with a push of ``push_N`` [N]; ``abort``: stop at the first tick beyond the tilt limit."""
    system = load_talos()
    ctrl = make_controller(controller, system)
    length, width = sole_rectangle(system)
    mon = Monitor(system, ctrl, length, width, abort=abort)
    push = Push(push_N, PUSH_DIR)
    dist = Disturbance(PUSH_BODY, lambda t: (push.force(t), np.zeros(3)), t0=push.t0, t1=push.t1)
    duration = full_duration() if duration is None else duration
    try:
        run = simulate(system, ctrl, duration, state=settled_state(), disturbances=[dist], on_tick=mon,
                       progress=progress, controller_name=controller, log_every=log_every)
    except _Fell:
        return None, Outcome(push_N, False, mon.tilt_max, _finite(mon.margin_min), False, ctrl.relaxed_ticks,
                             mon.com_drift_max)
    survived = (mon.tilt_max <= TILT_LIMIT_DEG and not mon.lost_contact and run.metrics["nan_ticks"] == 0
                and not ctrl.fallen)
    home = system.joint_positions(system.keyframe().q)[system.actuated]
    q_end = system.joint_positions(run.log["q"][-1])[system.actuated]
    err = float(np.degrees(np.max(np.abs(q_end - home))))
    off = float(np.linalg.norm(run.log["com_mujoco_m"][-1][:2] - mon.com0[:2]))
    recovered = bool(survived and off <= RECOVERED_COM_M and err <= RECOVERED_DEG)
    return run, Outcome(push_N, bool(survived), mon.tilt_max, _finite(mon.margin_min), recovered, ctrl.relaxed_ticks,
                        mon.com_drift_max, off, err)


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def max_push_survived(controller: str, hi: float = BISECT_HI_N, iters: int = BISECT_ITERS,
                      progress: bool = False) -> tuple[float, float, list[Outcome]]:
    """Bisection over the push magnitude [N]: (largest survived, smallest fallen, the trials)."""
    lo, trials = 0.0, []
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        _, oc = run_push(controller, mid, log_every=1000, abort=True)
        trials.append(oc)
        if progress:
            print(f"  talos-balance/{controller}: push {mid:.1f} N -> {'survived' if oc.survived else 'fell'}", flush=True)
        lo, hi = (mid, hi) if oc.survived else (lo, mid)
    return lo, hi, trials


# ---- scenarios ------------------------------------------------------------------------------------------
def _finish(run: Run, oc: Outcome, scenario: str, push_N: float, controller: str, bisect: bool,
            out: Path | None, progress: bool) -> Run:
    m = run.metrics
    m.update({
        "scenario": scenario, "push_N": push_N, "push_body": PUSH_BODY, "push_direction": list(PUSH_DIR),
        "push_t0_s": PUSH_T0, "push_duration_s": PUSH_DURATION, "push_ramp_s": PUSH_RAMP,
        "survived": oc.survived, "foot_tilt_max_deg": oc.sole_tilt_max_deg, "cop_margin_min_m": oc.cop_margin_min_m,
        "recovered": oc.recovered, "relaxed_ticks": oc.relaxed_ticks, "com_drift_max_m": oc.com_drift_max_m,
        "com_offset_final_m": oc.com_offset_final_m, "joint_error_final_deg": oc.joint_error_final_deg,
        "sole_rectangle_m": list(sole_rectangle(run.system)),
        "fell_definition": f"a sole tilts > {TILT_LIMIT_DEG} deg, or carries < {CONTACT_MIN_N} N, or a NaN tick",
        "recovered_definition": f"survived and, at the end, CoM within {RECOVERED_COM_M} m of its rest place "
                                f"(horizontal) and every actuated joint within {RECOVERED_DEG} deg of half_sitting",
    })
    if bisect:
        lo, hi, trials = max_push_survived(controller, progress=progress)
        m["max_push_survived_N"], m["max_push_fell_N"] = lo, hi
        m["bisection"] = [vars(o) for o in trials]
    else:
        m["max_push_survived_N"] = None  # bisection: full-length talos-balance runs only
    if out is not None:
        run.save(Path(out))
        run.plot(Path(out), signals=["tau", "residual", "timing", "sole_tilt_deg", "cop_margin_m"])
    return run


def run_talos_balance(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                      progress: bool = True) -> Run:
    """Talos on the floor, a 2 s push on the torso's back; reactionless w.r.t. the feet, CoM, hand, posture."""
    full = duration is None or duration >= full_duration() - 1e-9
    run, oc = run_push(controller, NOMINAL_PUSH_N, duration, progress=progress)
    return _finish(run, oc, "talos-balance", NOMINAL_PUSH_N, controller, full, out, progress)


def run_talos_standing(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                       progress: bool = True) -> Run:
    """Talos standing on the floor, no push: the stack holds it (no relaxed tick, CoM still, soles flat)."""
    run, oc = run_push(controller, 0.0, STANDING_S if duration is None else duration, progress=progress)
    return _finish(run, oc, "talos-standing", 0.0, controller, False, out, progress)


_TARGETS = {"relaxed_ticks": "0 (qp)", "foot_tilt_max_deg": "<= 0.5 deg", "cop_margin_min_m": "reported (> 0)",
            "tick_us_median": "reported"}
SCENARIOS = [
    Scenario("talos-balance", ROBOT, CONTROLLERS, run_talos_balance, full_duration(), 2.0,
             "Talos on MuJoCo's floor, 2 s push on the torso: reactionless w.r.t. the feet, CoM lean, hand, posture",
             {**_TARGETS, "max_push_survived_N": "qp > none (bisection, 2 s push)", "survived": "at the nominal push"}),
    Scenario("talos-standing", ROBOT, CONTROLLERS, run_talos_standing, STANDING_S, 1.0,
             "Talos standing on MuJoCo's floor, no push: no relaxed tick, CoM still, soles flat",
             {**_TARGETS, "com_drift_max_m": "small (< 5 mm)"}),
]
