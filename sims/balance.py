"""S6 — humanoid balance under a continuous push (Nenchev 2013, Sect. 6.1, Eqs. 40–41, Figs. 11–12), in MuJoCo.

HOAP-2-class planar models (7.16 kg, gravity on, torque limits ±9 N·m) stand on MuJoCo's floor: the soles are
boxes touching a plane with friction 1, nothing is welded. The stance foot is the unfixed base (planar
unactuated joints); partition ``foot-moment`` keeps only the foot's rotation row (M_fm is 1 x n, Sect. 6.1).

Scenarios (controllers ``qp``, ``closed-form``, ``none``):

* ``balance-sagittal`` (robot ``balance-sagittal``: foot, leg, upper body; ankle, hip): a horizontal push on
  the back (site ``back``, towards +x), hip strategy by reactionless motion w.r.t. the foot moment, recovery
  upright after the push (Fig. 11).
* ``balance-frontal`` (robot ``balance-frontal-ankle``: feet, parallel legs, upper body; ankle_roll,
  hip_roll): a push on the left shoulder towards -y, ankle strategy (Fig. 12 a-c).
* ``balance-frontal-liftleg`` (robot ``balance-frontal-liftleg``: right foot + r_ankle_roll, r_hip_roll,
  l_hip_roll): ankle phase on both feet, then lift-leg phase on the right foot when the push persists
  (Fig. 12 d-h); switching rule below.

The push (:class:`Push`): magnitude P [N] along a fixed world direction, applied at the site (the point moves
with the body), from ``PUSH_T0`` for ``PUSH_DURATION`` = 2 s: raised-cosine rise over ``PUSH_RAMP`` = 0.5 s,
hold, raised-cosine fall over the last 0.5 s (a hand pushing; how fast the push rises matters for the RNS
controller, which has to lean before the push peaks, not for the stiff one). Runs start from a settled stance
(0.3 s of stiff posture control from the home key, so the soft contact has sunk in) and last
``PUSH_T0 + PUSH_DURATION + RECOVERY`` = 4.8 s.

Controllers. ``none``: a stiff posture controller, ``Posture(kp=400, kd=40)`` (joint PD as computed torque with
the sole's PlanarContact in the model, no RNS; on the lift-leg model both soles are in the model, the chain is
then locked and the stiffness is added as joint torque, 200 N m/rad and 20 N m s/rad). ``qp`` (strict priority
``/``)::

    1. ImposedForceFeedback(foot-moment, F_ref)     M_fm ddtheta + dM_fm/dt dtheta = F_ref      (Eq. 17)
    2. Posture(home, kp=50, kd=14)                  ddtheta_a, acts in ker M_fm only              (Eq. 41)

with ``PlanarContact`` on each sole in contact (unilateral, friction pyramid, CoP in the sole) and the ±9 N·m
torque limits as hard constraints. ``closed-form``: Eq. 41 with the posture's acceleration as ddtheta_a plus
the feedback in the pseudoinverse component, ``ddtheta = -M_fm^+ dM_fm/dt dtheta + P_fm ddtheta_a +
M_fm^+ F_ref`` (Eq. 18's form; with F_ref = 0 it is Eq. 41 term by term); it ignores the limits.

Why level 1 carries the feedback (the paper's "dual task", last paragraph of Sect. 6.1). With F_ref = 0 the
stack is exactly Eq. 41, and it cannot stand a continuous push: the push adds ``mu = M_fm M_m^-1 J_e^T F_e``
to the rate of the angular momentum about the foot axis (foot at rest: the coupling momentum M_fm dtheta,
Eq. 9), whatever the lower levels do (they act in ker M_fm), so L grows as the integral of mu and the robot
rotates about its sole until it falls (:func:`pure_eq41_drift`, test_pure_eq41_cannot_stand_a_continuous_push).
A lower-level CoM or foot-rotation feedback cannot stop that: the foot is flat (its rotation is zero until it is
too late) and the CoM direction that matters is the row space of M_fm, which level 1 owns. So the feedback is
the imposed foot moment itself (:class:`FootBalance`):

    F_ref = -mu_hat - m z KP_COM (u - u_ref) - KD_L L,   clipped so that u - F_ref/(m g) stays in the sole

* ``L``: the angular momentum about the foot axis, the foot row of M times v (the coupling momentum plus the
  base's own term: with the joint part alone the observer also sees the soft contact's foot rocking, and the
  loop oscillated tick by tick — measured).
* ``mu_hat``: a disturbance observer, ``mu_hat = K_O (L - L_0 - integral of (F_applied + mu_hat) dt)`` with
  F_applied = M_fm ddtheta + dM_fm/dt dtheta of the previous tick's command — the paper's "feedback loop on the
  full CRB dynamics": the CRB row predicts dL/dt, MuJoCo's state shows what happened, the difference is the
  unknown push moment (only MuJoCo's state is read; K_O = 100/s).
* ``u``: the CoM along the balance axis relative to the stance sole centre, signed so that the gravity moment
  about the foot axis is ``+m g u`` (u = x for pitch, u = -y for roll); z the CoM height above the sole.
* lean: ``u_ref = u_rest - mu_hat/(m g)``, clipped ``LEAN_MARGIN`` inside the sole: the robot leans into the
  push so that gravity balances its moment and the centre of pressure returns towards the sole centre (static
  balance: u_cop = u + P h/(m g) - dL/dt/(m g)). u_rest is the home CoM.
* the clip: the model's CoP, ``u - F_ref/(m g)``, is kept ``COP_MARGIN`` inside the sole edge. When the push
  asks for more, the remainder goes into the body's rotation (compliance) rather than into the foot. (Clipping
  in the law rather than leaving it to the QP's PlanarContact CoP rows matters: when those rows bind with
  level 1 fixed, the only way left to meet them is a larger normal force, i.e. a vertical CoM acceleration,
  which near the straight stance costs kernel accelerations of hundreds of rad/s²: measured, it chatters.)

The kernel (1-D for two joints) is the hip strategy itself: upper body forward, legs backward, zero foot
moment; the push's component there is resisted only by the soft posture (kp = 50), so the hips bend under the
push and straighten when it ends.

Frontal lift-leg (``balance-frontal-liftleg``), the simplest version that follows Fig. 12 d-h. Double support:
both soles as PlanarContacts (kd = 20/s on their drift); with two flat soles and no left ankle joint the
four-link chain is locked through the floor, so the QP only chooses the contact forces and the floor takes the
push. Switching rule (scenario level; the sole forces are read from MuJoCo as HOAP-2's foot force sensors would
give them): once the measured CoP of both soles has moved ``SWITCH_SHIFT`` = 25 mm from the settled stance's
towards the push, the left contact is released (the single-support Controller has the right sole only) and the
CoM's rest place moves over the right sole centre in ``SHIFT_S`` (the paper's "shifting the CoM further over the
right foot"; the observer's lean is off meanwhile: the left foot's floor reaction is not a push); once the left
sole carries < 10 % of the weight, level 2 lifts it ``LIFT_HEIGHT`` = 6 mm (EndLinkMotion row z: without a knee
or a left ankle, lifting the foot rolls the pelvis, and keeping the sole flat as well rolled the trunk ~20 deg,
measured), the lean is back on, and level 3 holds the posture (kp = 200: at kp = 50 the trunk yields to the
push and takes the CoM out of the stance sole, measured). The foot is lowered once |mu_hat| has stayed below
``MU_GONE`` for 0.3 s (the push is gone); touch-down (left sole > 10 % of the weight) returns to double support.
Closed form in single support: Eq. 41 + M_fm^+ F_ref with ddtheta_a the lower levels' pseudoinverse solution in
ker M_fm (lifted sole, then posture); double support has no closed form (the loop is closed through the floor),
the QP runs it for every controller. What this model cannot do: shift its CoM on both feet (locked chain), so
it cannot return to the home stance after a lift (``recovered`` is false by construction there).

"Fell": the stance foot tilts more than ``TILT_LIMIT_DEG`` = 0.5 deg at any tick (MuJoCo's foot joint), or the
stance sole loses all contact, or a NaN tick. Beyond ``GIVE_UP_DEG`` = 2 deg the controller stops (zero
torque): the run is a fall, and the QP of a tipping robot can take a minute per tick (engine note in the
report). The Controller keeps every tick's torques within the motor limits (Command.saturated names the clipped ones). ``recovered``: survived, and at
the end of the run every actuated joint within 0.5 deg of home and the foot within 0.5 deg of flat.
``cop_margin_min_m``: the smallest distance of MuJoCo's centre of pressure (``mj_contactForce`` over the soles'
contacts, forces and moments summed over ``COP_FILTER_S`` = 10 ms: the box's corner contacts come and go tick
by tick near an edge) to the edge of the soles in contact; ``cop_margin_min_raw_m`` tick by tick.
``max_push_survived_N``: bisection over P (``BISECT_ITERS`` = 6 runs in ``[0, BISECT_HI_N]`` = [0, 24] N, full
length, each stopped at the first tick beyond 0.5 deg), only for full-length runs (``duration`` None or the full length).

Units: SI; angles in degrees where the key says so.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

import rnsqp
from rnsqp import closed_form as cf
from rnsqp.controller import Controller
from rnsqp.rns import coupling, pinv, reactionless_projector
from rnsqp.sim.disturbance import Disturbance
from rnsqp.sim.loop import simulate
from rnsqp.sim.probes import centre_of_pressure, normal_loads
from rnsqp.sim.record import Run
from rnsqp.system import State, System
from rnsqp.trajectory import smoothstep
from rnsqp.tasks import EndLinkMotion, PlanarContact, Posture, Reactionless
from rnsqp.tasks.imposed_force_feedback import ImposedForceFeedback

from .scenario import Scenario

CONTROLLERS = ("qp", "closed-form", "none")
G = 9.81  # m/s^2, the models' gravity

PUSH_T0 = 0.3  # s, push start (after the settled start)
PUSH_DURATION = 2.0  # s, rise + hold + fall
PUSH_RAMP = 0.5  # s, raised-cosine rise and fall
RECOVERY = 2.5  # s after the push
TILT_LIMIT_DEG = 0.5  # "foot flat": survived iff the stance foot never tilts more
RECOVERED_DEG = 0.5  # "upright": joints within this of home at the end
GIVE_UP_DEG = 2.0  # the controller stops beyond this tilt (a fall)
SETTLE_S = 0.3  # s of stiff posture control from the home key before a run starts

STIFF_KP, STIFF_KD = 400.0, 40.0  # none: 20 rad/s, critically damped
POSTURE_KP, POSTURE_KD = 50.0, 14.0  # qp level 2 (the kernel): ~7 rad/s, critically damped
KP_COM, KD_L = 64.0, 16.0  # 1/s^2 on the CoM offset, 1/s on the coupling momentum (8 rad/s, critical)
K_O = 100.0  # 1/s, disturbance observer bandwidth (10 ms)
COP_MARGIN = 0.005  # m, the law keeps the model CoP this far inside the sole edge
LEAN_MARGIN = 0.0125  # m, the lean keeps the CoM this far inside the sole edge

# lift-leg switching (balance-frontal-liftleg)
TOUCHDOWN_FRACTION = 0.10  # touch-down when the left sole carries this fraction of the weight
SS_MIN_S = 0.2  # s in single support before a touch-down counts
LIFT_HEIGHT = 0.006  # m, left sole lifted this much (no knee, no left ankle: lifting it rolls the pelvis)
LIFT_ROWS = (2,)  # the left sole's height only (with its roll too, the trunk rolls ~20 deg: measured)
SS_POSTURE_KP, SS_POSTURE_KD = 200.0, 28.0  # single support: a stiffer trunk (with kp = 50 it yields to the push and
# leans the CoM out of the stance sole: measured)
SHIFT_S = 0.8  # s: after a switch the CoM's rest place moves over the new support in this time (smoothstep)
SWITCH_SHIFT = 0.025  # m: lift off once the measured CoP of both soles has moved this far towards the push
KD_DS = 20.0  # 1/s, damping of the soles' drift in the double-support model (PlanarContact kd)
SS_LEAN_LO = None  # single support: the lean stays inside the right sole (LEAN_MARGIN), as for the others
MU_GONE = 0.2  # N m: |mu_hat| below this for 0.3 s = the push is gone, lower the left foot
CONTACT_MIN_N = 1.0  # N: a sole carrying less is not in the support polygon
COP_FILTER_S = 0.01  # s: the CoP metric is the CoP of the contact forces summed over this window

BISECT_HI_N = 24.0
BISECT_ITERS = 6  # resolution 24 / 2^6 = 0.375 N


# ---- the plants ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sole:
    site: str
    geom: str
    length: float  # m, along x
    width: float  # m, along y


@dataclass(frozen=True)
class Plant:
    """One balance model: robot, balance axis, soles, push, and the stick figure of the snapshots."""

    scenario: str
    robot: str
    tilt_joint: str  # the stance foot's rotation joint
    axis: int  # world axis of the balance coordinate (0: x, sagittal; 1: y, frontal)
    sign: float  # u = sign * (CoM - sole centre)[axis]: +1 about y (pitch), -1 about x (roll)
    soles: tuple[Sole, ...]  # soles[0] is the stance sole (the partition's base)
    push_body: str
    push_site: str
    push_dir: tuple[float, float, float]
    nominal_push_N: float  # the push of the logged run
    lines: tuple  # stick figure: polylines of (body, local point)
    liftleg: bool = False

    @property
    def half(self) -> float:
        """Half-extent of the stance sole along the balance axis [m]."""
        s = self.soles[0]
        return 0.5 * (s.length if self.axis == 0 else s.width)


def _box(body: str, cx: float, cy: float, z0: float, hx: float, hy: float, axis: int) -> tuple:
    """Outline of a sole box in the plane of the balance axis."""
    if axis == 0:
        pts = [(cx - hx, cy, z0), (cx + hx, cy, z0), (cx + hx, cy, z0 + 0.02), (cx - hx, cy, z0 + 0.02)]
    else:
        pts = [(cx, cy - hy, z0), (cx, cy + hy, z0), (cx, cy + hy, z0 + 0.02), (cx, cy - hy, z0 + 0.02)]
    return tuple((body, p) for p in pts + pts[:1])


SAGITTAL = Plant(
    "balance-sagittal", "balance-sagittal", "foot_pitch", 0, +1.0,
    (Sole("sole_center", "sole", 0.095, 0.065),), "upper_body", "back", (1.0, 0.0, 0.0), 11.0,
    (_box("foot", 0, 0, 0, 0.0475, 0.0325, 0),
     (("leg", (0, 0, 0)), ("upper_body", (0, 0, 0))),
     (("upper_body", (0, 0, 0)), ("upper_body", (-0.0965, 0, 0.145)), ("upper_body", (0.008, 0, 0.219))),
     (("upper_body", (0, 0, 0)), ("upper_body", (0.063, 0, 0.145)), ("upper_body", (0.008, 0, 0.219))),
     (("upper_body", (0, 0, 0.145)), ("upper_body", (0, 0, -0.056)))),
)
FRONTAL = Plant(
    "balance-frontal", "balance-frontal-ankle", "foot_roll", 1, -1.0,
    (Sole("sole_center", "sole", 0.095, 0.143),), "upper_body", "shoulder", (0.0, -1.0, 0.0), 15.0,
    (_box("foot", 0, 0, 0, 0.0475, 0.0715, 1),
     (("legs", (0, 0.039, 0)), ("upper_body", (0, 0.039, 0)), ("upper_body", (0, -0.039, 0)), ("legs", (0, -0.039, 0))),
     (("upper_body", (0, 0, 0)), ("upper_body", (0, 0, 0.145)), ("upper_body", (0.008, 0, 0.219))),
     (("upper_body", (0, -0.0995, -0.056)), ("upper_body", (0, -0.0995, 0.145)), ("upper_body", (0, 0.0995, 0.145)),
      ("upper_body", (0, 0.0995, -0.056))),
     (("upper_body", (0, -0.067, 0.0435)), ("upper_body", (0, 0.067, 0.0435)))),
)
LIFTLEG = Plant(
    "balance-frontal-liftleg", "balance-frontal-liftleg", "foot_roll", 1, -1.0,
    (Sole("sole_center", "sole", 0.095, 0.065), Sole("l_sole_center", "l_sole", 0.095, 0.065)),
    "upper_body", "shoulder", (0.0, -1.0, 0.0), 6.0,
    (_box("foot", 0, 0, 0, 0.0475, 0.0325, 1),
     _box("l_leg", 0.01, 0, -0.2405, 0.0475, 0.0325, 1),
     (("r_leg", (0, 0, 0)), ("upper_body", (0, 0, 0)), ("l_leg", (0, 0, 0)), ("l_leg", (0.01, 0, -0.2205))),
     (("upper_body", (0, 0.039, 0)), ("upper_body", (0, 0.039, 0.145)), ("upper_body", (0.008, 0.039, 0.219))),
     (("upper_body", (0, -0.0605, -0.056)), ("upper_body", (0, -0.0605, 0.145)), ("upper_body", (0, 0.1385, 0.145)),
      ("upper_body", (0, 0.1385, -0.056)))),
    liftleg=True,
)
PLANTS = {p.scenario: p for p in (SAGITTAL, FRONTAL, LIFTLEG)}


def total_mass(system: System) -> float:
    return float(sum(system.model.inertias[i].mass for i in range(1, system.model.njoints)))


def balance_coordinate(plant: Plant, dyn) -> tuple[float, float]:
    """(u, z): CoM along the balance axis relative to the stance sole centre (signed, see module doc), height [m]."""
    c = dyn.com - dyn.frame_placement(plant.soles[0].site).translation
    return float(plant.sign * c[plant.axis]), float(c[2])


# ---- the push ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Push:
    """P [N] along ``direction`` from t0 for ``duration`` s, raised-cosine rise and fall of ``ramp`` s."""

    magnitude: float
    direction: tuple[float, float, float]
    t0: float = PUSH_T0
    duration: float = PUSH_DURATION
    ramp: float = PUSH_RAMP

    @property
    def t1(self) -> float:
        return self.t0 + self.duration

    def level(self, t: float) -> float:
        s = t - self.t0
        if s <= 0.0 or s >= self.duration:
            return 0.0
        r = min(self.ramp, 0.5 * self.duration)
        if s < r:
            return 0.5 - 0.5 * math.cos(math.pi * s / r)
        if s > self.duration - r:
            return 0.5 - 0.5 * math.cos(math.pi * (self.duration - s) / r)
        return 1.0

    def force(self, t: float) -> np.ndarray:
        return self.magnitude * self.level(t) * np.asarray(self.direction, float)


class SitePush(Disturbance):
    """The push applied at a site of a body: force at the site, so the moment follows the body's rotation.

    The runner's ``point`` is a fixed world offset; here the offset is the site's current one, read from the
    MjData that :meth:`bind` receives (the monitor binds it on the first tick, before the push starts).
    """

    def __init__(self, system: System, body: str, site: str, push: Push):
        super().__init__(body=body, force=np.zeros(3), t0=push.t0, t1=push.t1)
        m = system.mj_model
        self.push = push
        self.bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        self.sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
        if self.sid < 0:
            raise KeyError(f"robot {system.name!r} has no site {site!r}")
        self.data: mujoco.MjData | None = None

    def bind(self, data: mujoco.MjData) -> None:
        self.data = data

    def wrench(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        f = self.push.force(t)
        if self.data is None or not np.any(f):
            return f, np.zeros(3)
        r = self.data.site_xpos[self.sid] - self.data.xipos[self.bid]  # site minus the body's CoM
        return f, np.cross(r, f)


# ---- the controller --------------------------------------------------------------------------------
class FootBalance:
    """Level 1's reference F_ref (module doc): coupling-momentum observer, CoM lean, CoP clip.

    Evaluated once per tick (cached by time): the QP task and the closed-form law see the same value.
    """

    def __init__(self, system: System, plant: Plant, partition, lean_lo: float | None = None,
                 lean_hi: float | None = None):
        self.system, self.plant, self.p = system, plant, partition
        self.act = list(partition.active)
        self.mass = total_mass(system)
        st = system.keyframe()
        self.u_home, _ = balance_coordinate(plant, system.dynamics(st.q, st.v))
        half = plant.half
        self.lean_lo = -(half - LEAN_MARGIN) if lean_lo is None else lean_lo
        self.lean_hi = (half - LEAN_MARGIN) if lean_hi is None else lean_hi
        self.u_rest = self.u_home  # CoM target without push
        self.shift: tuple[float, float, float] | None = None  # (t0, from, to): u_rest moves smoothly over SHIFT_S
        self.lean = 1.0  # 0 while the lift-leg weight shift runs (the left foot's support is not a push)
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self.integral, self.L0, self.mu, self.applied, self.t_prev = 0.0, None, 0.0, 0.0, None
        self.F = np.zeros(1)
        self.F_raw = self.u = self.u_ref = self.L = 0.0
        self.clipped = False
        self._c = None

    def __call__(self, ctx) -> np.ndarray:
        if self._t == ctx.t and self._c is not None:
            return self.F
        c = coupling(ctx.dyn, self.p)
        # coupling momentum (Eq. 9) plus the base's own term: the angular momentum about the foot axis. With the
        # joint part alone the observer also sees the soft contact's foot rocking, tick-alternating (measured)
        L = float(ctx.dyn.M[self.p.base[0]] @ ctx.state.v)
        if self.L0 is None:
            self.L0, self.t_prev = L, ctx.t
        else:
            self.integral += (ctx.t - self.t_prev) * (self.applied + self.mu)
            self.t_prev = ctx.t
        self.mu = K_O * (L - self.L0 - self.integral)
        u, z = balance_coordinate(self.plant, ctx.dyn)
        mg = self.mass * G
        if self.shift is not None:
            t0, a, b = self.shift
            self.u_rest = a + smoothstep((ctx.t - t0) / SHIFT_S, b - a)
        u_ref = min(max(self.u_rest - self.lean * self.mu / mg, self.lean_lo), self.lean_hi)
        F = -self.mu - self.mass * z * KP_COM * (u - u_ref) - KD_L * L
        half = self.plant.half - COP_MARGIN
        lo, hi = mg * (u - half), mg * (u + half)  # model CoP u - F/(m g) inside [-half, half]
        self.F_raw, self.clipped = F, not lo <= F <= hi
        F = min(max(F, lo), hi)
        self._t, self._c = ctx.t, c
        self.F, self.u, self.u_ref, self.L = np.array([F]), u, u_ref, L
        return self.F

    def note(self, ddq: np.ndarray | None, v: np.ndarray) -> None:
        """Record the imposed force the sent command produces (the observer's prediction for the next tick)."""
        if self._c is None or ddq is None:
            return
        self.applied = float(self._c.M_bm[0] @ ddq[self.act] + self._c.Mdot_bm[0] @ v[self.act])


def _law(partition, balance: FootBalance, posture: Posture, nv: int):
    """Closed form: Eq. 41 + M_fm^+ F_ref, ddtheta_a = the posture's PD acceleration (NaN where physics decides)."""
    act = list(partition.active)

    def law(ctx):
        c = coupling(ctx.dyn, partition)
        a = np.zeros(nv)
        a[posture.idx] = posture.rows(ctx).b
        dd = cf.eq41_reactionless_acceleration(c.M_bm, c.Mdot_bm, ctx.state.v[act], a[act]) + pinv(c.M_bm) @ balance(ctx)
        out = np.full(nv, np.nan)
        out[act] = dd
        return out

    return law


class _JointStiffness:
    """A controller plus a joint-torque PD, ``tau += K (q_home - q) - D dq``, clipped to the motor limits.

    The stiff posture on a locked (hyperstatic) stance: K = 200 N m/rad, D = 20 N m s/rad per joint (about
    ``STIFF_KP`` times the joints' inertia, ~0.5 kg m^2). The inner controller gives the static torques.
    """

    K, D = 200.0, 20.0

    @property
    def contact_frames(self) -> list[str]:
        return self.ctrl.contact_frames

    def __init__(self, ctrl: Controller):
        self.ctrl, self.system = ctrl, ctrl.system
        self.home = self.system.joint_positions(self.system.keyframe().q)[self.system.actuated]

    def step(self, state: State):
        cmd = self.ctrl.step(state)
        s = self.system
        q = s.joint_positions(state.q)[s.actuated]
        cmd.tau = np.clip(cmd.tau + self.K * (self.home - q) - self.D * state.v[s.actuated], s.torque_lower, s.torque_upper)
        return cmd


def _law_single_support(partition, balance: FootBalance, foot: "EndLinkMotion", posture: Posture, nv: int):
    """Closed form of the single-support stack: Eq. 41 + M_fm^+ F_ref, with ddtheta_a the lower levels' solution
    in ker M_fm (the lifted sole's row, then the posture), each by the pseudoinverse in the remaining null space."""
    act = list(partition.active)

    def law(ctx):
        c = coupling(ctx.dyn, partition)
        th = ctx.state.v[act]
        x1 = cf.eq41_reactionless_acceleration(c.M_bm, c.Mdot_bm, th) + pinv(c.M_bm) @ balance(ctx)
        P1 = reactionless_projector(c.M_bm)
        rows = foot.rows(ctx)
        A, b = rows.A[:, act], rows.b  # the stance foot does not accelerate: only the joints' columns act
        AP = A @ P1
        Api = pinv(AP)
        x2 = x1 + P1 @ (Api @ (b - A @ x1))
        P2 = P1 - Api @ AP
        a = np.zeros(nv)
        a[posture.idx] = posture.rows(ctx).b
        dd = x2 + P2 @ (a[act] - x2)
        out = np.full(nv, np.nan)
        out[act] = dd
        return out

    return law


class _Idle:
    """The command after a fall: zero torque, no solve."""

    def __init__(self, nu: int):
        self.tau = np.zeros(nu)
        self.ddq = None


class _Fell(Exception):
    """Raised in a bisection run at the first tick beyond the tilt limit (the run is a fall)."""


class _Lift:
    """Height of the left sole above its home height [m]: a smoothstep from the current value to a goal."""

    def __init__(self, duration: float = 0.25):
        self.duration = duration
        self.reset()

    def reset(self) -> None:
        self.t0, self.start, self.goal = 0.0, 0.0, 0.0

    def go(self, t: float, goal: float) -> None:
        self.start, self.goal, self.t0 = self.height(t), goal, t

    def height(self, t: float) -> float:
        return self.start + smoothstep((t - self.t0) / self.duration, self.goal - self.start)


class BalanceController:
    """The controller the runner sees: phases (double/single support) over rnsqp Controllers, fall detection."""

    @property
    def contact_frames(self) -> list[str]:
        """The active phase's planned contact frames (for the runner's unplanned-contact probe)."""
        return self.controllers[self.phase].contact_frames if hasattr(self, "phase") else []

    def __init__(self, system: System, plant: Plant, controllers: dict[str, Controller], balance: FootBalance | None,
                 phase: str = "stance", lift: _Lift | None = None, abort_deg: float | None = None):
        self.system, self.plant, self.controllers, self.balance = system, plant, controllers, balance
        self.initial_phase = phase
        self.lift = lift
        jid = mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_JOINT, plant.tilt_joint)
        self.tilt_q = int(system.mj_model.jnt_qposadr[jid])  # hinge: same index in MuJoCo qpos and Pinocchio q
        self.abort = None if abort_deg is None else math.radians(abort_deg)
        self.give_up = math.radians(GIVE_UP_DEG)
        self.reset()

    def reset(self) -> None:
        self.phase = self.initial_phase
        self.requested: str | None = None
        self.fell_at: float | None = None
        self.abort_tilt_deg = 0.0
        self.switches: list[tuple[float, str]] = []
        self.phase_since = 0.0
        self.mu_quiet_since: float | None = None
        self.lowering = False
        self.lifted = False
        if self.lift is not None:
            self.lift.reset()
        if self.balance is not None:
            self.balance.reset()
            self.balance.u_rest, self.balance.shift = self.balance.u_home, None

    def lift_leg(self, t: float) -> None:
        """The left sole is unloaded: lift it, and lean against the push from now on."""
        if self.phase == "single" and not self.lifted and not self.lowering:
            self.lift.go(t, LIFT_HEIGHT)
            self.lifted = True
            self.balance.lean = 1.0
            self.switches.append((t, "lift"))

    def request(self, phase: str, t: float) -> None:
        if phase != self.phase:
            self.requested = phase

    def step(self, state: State):
        tilt = abs(state.q[self.tilt_q])
        if self.abort is not None and tilt > self.abort:
            self.abort_tilt_deg = math.degrees(tilt)
            raise _Fell
        if self.fell_at is None and tilt > self.give_up:
            self.fell_at = state.t
        if self.fell_at is not None:
            return _Idle(self.system.nu)
        if self.requested is not None:
            self.phase, self.requested, self.phase_since = self.requested, None, state.t
            self.switches.append((state.t, self.phase))
            if self.phase == "single" and self.lift is not None:
                self.lift.reset()  # the left foot stays down until it is unloaded (Monitor: lift request)
                self.lifted = self.lowering = False
                self.balance.lean = 0.0
                # single support: the CoM's rest place moves (smoothly) over the stance sole centre
                self.balance.shift = (state.t, self.balance.u_rest, 0.0)
            elif self.balance is not None:
                self.balance.shift = (state.t, self.balance.u_rest, self.balance.u_home)
                self.balance.lean = 1.0
        cmd = self.controllers[self.phase].step(state)  # torques within the motor limits (Controller._fallback)
        if self.balance is not None:
            self.balance.note(cmd.ddq, state.v)
            self._lower_when_push_gone(state.t)
        return cmd

    def _lower_when_push_gone(self, t: float) -> None:
        if self.phase != "single" or self.lift is None or self.lowering or not self.lifted:
            return
        if abs(self.balance.mu) < MU_GONE:
            self.mu_quiet_since = t if self.mu_quiet_since is None else self.mu_quiet_since
            if t - self.mu_quiet_since > 0.3 and t - self.phase_since > 0.3:
                self.lift.go(t, -0.005)  # down to the floor (5 mm into it: the touch-down is sure)
                self.lowering = True
        else:
            self.mu_quiet_since = None


def _contacts(plant: Plant, soles, kd: float = 0.0) -> list:
    return [PlanarContact(s.site, length=s.length, width=s.width, mu=1.0, name=f"contact:{s.geom}", kd=kd)
            for s in soles]


def make_controller(plant: Plant, controller: str, system: System | None = None,
                    abort_deg: float | None = None) -> BalanceController:
    """The controller of a scenario (``qp``, ``closed-form`` or ``none``), see the module doc."""
    if controller not in CONTROLLERS:
        raise ValueError(f"scenario {plant.scenario!r}: controller must be one of {CONTROLLERS}, got {controller!r}")
    system = system or rnsqp.load(plant.robot)
    if controller == "none":
        # every sole in the model. On two soles the lift-leg chain is locked: the posture's accelerations are fixed
        # by the contacts, so the stiffness is added as joint torque (_JointStiffness). With the stance sole alone
        # the model puts the whole weight on it and the robot tilts 1.5 deg unpushed (measured)
        ctrl = Controller(system, Posture(kp=STIFF_KP, kd=STIFF_KD, name="posture"),
                          contacts=_contacts(plant, plant.soles, kd=KD_DS if len(plant.soles) > 1 else 0.0))
        if len(plant.soles) > 1:
            ctrl = _JointStiffness(ctrl)
        return BalanceController(system, plant, {"stance": ctrl}, None, "stance", abort_deg=abort_deg)
    p = system.partition("foot-moment")
    mode = "qp" if controller == "qp" else "closed-form"
    if not plant.liftleg:
        balance = FootBalance(system, plant, p)
        posture = Posture(kp=POSTURE_KP, kd=POSTURE_KD, name="posture")
        ctrl = Controller(system, ImposedForceFeedback(p, balance, name="foot_moment") / posture,
                          contacts=_contacts(plant, plant.soles), closed_form=_law(p, balance, posture, system.nv), mode=mode)
        return BalanceController(system, plant, {"stance": ctrl}, balance, "stance", abort_deg=abort_deg)
    # lift-leg: double support (locked by the two soles; Eq. 41 has no meaning there, so the QP runs it in
    # both modes), single support on the right foot (the left sole lifted and kept flat at level 2)
    balance = FootBalance(system, plant, p, lean_lo=SS_LEAN_LO)
    posture_ds = Posture(kp=POSTURE_KP, kd=POSTURE_KD, name="posture")
    ds = Controller(system, ImposedForceFeedback(p, balance, name="foot_moment") / posture_ds,
                    contacts=_contacts(plant, plant.soles, kd=KD_DS))
    lift = _Lift()
    st = system.keyframe()
    pose = system.dynamics(st.q, st.v).frame_placement("l_sole_center")
    foot = _LiftedSole(pose, lift)
    posture_ss = Posture(kp=SS_POSTURE_KP, kd=SS_POSTURE_KD, name="posture")
    ss = Controller(system, ImposedForceFeedback(p, balance, name="foot_moment") / foot / posture_ss,
                    contacts=_contacts(plant, plant.soles[:1]),
                    closed_form=_law_single_support(p, balance, foot, posture_ss, system.nv),
                    mode=mode)
    return BalanceController(system, plant, {"double": ds, "single": ss}, balance, "double", lift=lift,
                             abort_deg=abort_deg)


class _LiftedSole(EndLinkMotion):
    """Left sole height above its home height (target[0], m) and roll (flat), rows z and rx of EndLinkMotion."""

    def __init__(self, home_pose, target: _Lift):
        super().__init__("l_sole_center", target=home_pose, kp=100.0, kd=20.0, rows=LIFT_ROWS, name="left_sole")
        self.home_z = float(home_pose.translation[2])
        self.lift = target

    def compute_error(self, ctx):
        e, v, a = super().compute_error(ctx)
        e = e.copy()
        e[0] = ctx.dyn.frame_placement(self.frame).translation[2] - (self.home_z + self.lift.height(ctx.t))
        return e, v, a


# ---- measuring in MuJoCo ----------------------------------------------------------------------------
class Monitor:
    """on_tick: MuJoCo's centre of pressure, foot tilt and support margin; drives the lift-leg switches.

    Running extremes are kept for every tick (the bisection logs sparsely).
    """

    def __init__(self, system: System, plant: Plant, push: SitePush, ctrl: BalanceController):
        self.system, self.plant, self.push, self.ctrl = system, plant, push, ctrl
        m = system.mj_model
        self.geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, s.geom) for s in plant.soles]
        self.floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s.site) for s in plant.soles]
        self.weight = total_mass(system) * G
        self.tilt_max = 0.0
        self.margin_min = self.margin_min_raw = math.inf
        self.window: deque = deque(maxlen=max(1, int(round(COP_FILTER_S / system.mj_model.opt.timestep))))
        self.last_moment = np.zeros(3)
        self.lost_contact = False
        self.cop_rest: np.ndarray | None = None

    def sole_forces(self, data) -> tuple[np.ndarray, np.ndarray]:
        """Normal force [N] per sole and the CoP of all sole contacts [world, m] (NaN if none)."""
        sole_of = {g: k for k, g in enumerate(self.geoms)}
        fn, moment = normal_loads(self.system.mj_model, data, self.floor, sole_of, len(self.geoms))
        self.last_moment = moment
        return fn, centre_of_pressure(moment, fn.sum())

    def support_margin(self, data, fn: np.ndarray, cop: np.ndarray) -> float:
        """Distance [m] of the CoP to the edge of the bounding rectangle of the soles in contact (>0 inside)."""
        m = self.system.mj_model
        corners = []
        for k, g in enumerate(self.geoms):
            if fn[k] < CONTACT_MIN_N:
                continue
            hx, hy = m.geom_size[g][:2]
            R, p = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
            corners += [p + R @ np.array([sx * hx, sy * hy, 0.0]) for sx in (-1, 1) for sy in (-1, 1)]
        if not corners or not np.all(np.isfinite(cop)):
            return math.nan
        c = np.array(corners)
        lo, hi = c.min(axis=0), c.max(axis=0)
        return float(min(cop[0] - lo[0], hi[0] - cop[0], cop[1] - lo[1], hi[1] - cop[1]))

    def __call__(self, t, state, command, data) -> dict:
        self.push.bind(data)
        fn, cop = self.sole_forces(data)
        raw = self.support_margin(data, fn, cop)
        # CoP over the last COP_FILTER_S (sums of f p and f): MuJoCo's four box-corner contacts come and go
        # tick by tick near an edge (the CoP jumps to the edge for one tick while the foot stays flat)
        self.window.append((self.last_moment.copy(), float(fn.sum())))
        M = sum(w[0] for w in self.window)
        F = sum(w[1] for w in self.window)
        cop_f = centre_of_pressure(M, F)
        margin = self.support_margin(data, fn, cop_f)
        tilt = math.degrees(abs(state.q[self.ctrl.tilt_q]))
        self.tilt_max = max(self.tilt_max, tilt)
        if fn[0] < CONTACT_MIN_N:
            self.lost_contact = True
        self.margin_min = min(self.margin_min, margin if math.isfinite(margin) else 0.0)
        self.margin_min_raw = min(self.margin_min_raw, raw if math.isfinite(raw) else 0.0)
        centre = data.site_xpos[self.sites[0]]
        out = {"push_N": float(self.push.push.magnitude * self.push.push.level(t)), "foot_tilt_deg": tilt,
               "cop_axis_m": float(cop_f[self.plant.axis] - centre[self.plant.axis]), "cop_margin_m": margin,
               "cop_axis_raw_m": float(cop[self.plant.axis] - centre[self.plant.axis]),
               "sole_force_N": fn.copy()}
        b = self.ctrl.balance
        if b is not None and b._t is not None:
            out.update(mu_hat_Nm=b.mu, F_ref_Nm=float(b.F[0]), com_u_m=b.u, com_u_ref_m=b.u_ref,
                       coupling_momentum=b.L, F_clipped=float(b.clipped))
        if self.plant.liftleg:
            out["single_support"] = float(self.ctrl.phase == "single")
            self._switch(t, fn, cop)
        return out

    def _switch(self, t: float, fn: np.ndarray, cop: np.ndarray) -> None:
        ctrl = self.ctrl
        if not ctrl.controllers.get("single") or ctrl.fell_at is not None:
            return
        if ctrl.phase == "double":
            shift = float(np.dot(cop - self.cop_rest, self.plant.push_dir)) if self.cop_rest is not None else 0.0
            if self.cop_rest is None and np.all(np.isfinite(cop)):
                self.cop_rest = cop.copy()  # the settled stance's CoP (first tick)
            if shift >= SWITCH_SHIFT:
                ctrl.request("single", t)
        elif ctrl.phase == "single" and not ctrl.lifted and not ctrl.lowering:
            if fn[1] < TOUCHDOWN_FRACTION * self.weight:
                ctrl.lift_leg(t)
        elif (ctrl.phase == "single" and ctrl.lowering and fn[1] > TOUCHDOWN_FRACTION * self.weight
              and t - ctrl.phase_since > SS_MIN_S):
            ctrl.request("double", t)


# ---- runs --------------------------------------------------------------------------------------------
_SETTLED: dict[str, State] = {}


def settled_state(plant: Plant) -> State:
    """The home stance after SETTLE_S of stiff posture control (the soft contact sunk in), time reset to 0."""
    if plant.robot not in _SETTLED:
        system = rnsqp.load(plant.robot)
        stiff = Controller(system, Posture(kp=STIFF_KP, kd=STIFF_KD, name="posture"), contacts=_contacts(plant, plant.soles))
        run = simulate(system, stiff, SETTLE_S, progress=False)
        _SETTLED[plant.robot] = State(q=run.log["q"][-1].copy(), v=run.log["v"][-1].copy(), t=0.0)
    s = _SETTLED[plant.robot]
    return State(q=s.q.copy(), v=s.v.copy(), t=0.0)


@dataclass
class Outcome:
    """What one push does: survived (foot flat), extremes, recovery."""

    push_N: float
    survived: bool
    foot_tilt_max_deg: float
    cop_margin_min_m: float | None
    recovered: bool
    cop_margin_min_raw_m: float | None = None
    fell_at_s: float | None = None
    joint_error_final_deg: float | None = None
    switches: list = field(default_factory=list)


def _outcome(system: System, plant: Plant, push_N: float, run: Run | None, mon: Monitor,
             ctrl: BalanceController) -> Outcome:
    raw = mon.margin_min_raw if math.isfinite(mon.margin_min_raw) else None
    if run is None:  # aborted at the tilt limit (the tick the controller saw, before the monitor's)
        return Outcome(push_N, False, max(mon.tilt_max, ctrl.abort_tilt_deg), mon.margin_min if math.isfinite(mon.margin_min) else None, False,
                       raw, fell_at_s=None, switches=list(ctrl.switches))
    survived = (mon.tilt_max <= TILT_LIMIT_DEG and not mon.lost_contact and run.metrics["nan_ticks"] == 0
                and ctrl.fell_at is None)
    q_end = run.log["q"][-1]
    home = system.joint_positions(system.keyframe().q)
    err = np.degrees(np.abs(system.joint_positions(q_end) - home)[system.actuated])
    tilt_end = math.degrees(abs(q_end[ctrl.tilt_q]))
    recovered = bool(survived and float(err.max()) <= RECOVERED_DEG and tilt_end <= RECOVERED_DEG)
    return Outcome(push_N, bool(survived), mon.tilt_max, mon.margin_min if math.isfinite(mon.margin_min) else None,
                   recovered, raw, fell_at_s=ctrl.fell_at, joint_error_final_deg=float(err.max()), switches=list(ctrl.switches))


def run_push(plant: Plant, controller: str, push_N: float, duration: float | None = None, progress: bool = False,
             log_every: int = 1, abort: bool = False) -> tuple[Run | None, Outcome]:
    """One closed-loop run with a push of ``push_N``; ``abort``: stop at the first tick beyond the tilt limit."""
    system = rnsqp.load(plant.robot)
    ctrl = make_controller(plant, controller, system, abort_deg=TILT_LIMIT_DEG if abort else None)
    push = SitePush(system, plant.push_body, plant.push_site, Push(push_N, plant.push_dir))
    mon = Monitor(system, plant, push, ctrl)
    duration = full_duration() if duration is None else duration
    try:
        run = simulate(system, ctrl, duration, state=settled_state(plant), disturbances=[push], on_tick=mon,
                       progress=progress, controller_name=controller, log_every=log_every)
    except _Fell:
        return None, _outcome(system, plant, push_N, None, mon, ctrl)
    return run, _outcome(system, plant, push_N, run, mon, ctrl)


def full_duration() -> float:
    return PUSH_T0 + PUSH_DURATION + RECOVERY


def max_push_survived(plant: Plant, controller: str, hi: float = BISECT_HI_N, iters: int = BISECT_ITERS,
                      progress: bool = False) -> tuple[float, float, list[Outcome]]:
    """Bisection over the push magnitude: (largest survived, smallest fallen, the trials)."""
    lo, trials = 0.0, []
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        _, oc = run_push(plant, controller, mid, log_every=1000, abort=True)
        trials.append(oc)
        if progress:
            print(f"  {plant.scenario}/{controller}: push {mid:.3f} N -> {'survived' if oc.survived else 'fell'}",
                  flush=True)
        if oc.survived:
            lo = mid
        else:
            hi = mid
    return lo, hi, trials


def pure_eq41_drift(plant: Plant, push_N: float, duration: float = 0.6) -> dict:
    """Eq. 41 alone (F_ref = 0, posture below) under the push: the coupling momentum grows at mu (module doc).

    Returns the coupling momentum at the end, the push's mean mu (from the model), and the foot tilt.
    """
    system = rnsqp.load(plant.robot)
    p = system.partition("foot-moment")
    posture = Posture(kp=POSTURE_KP, kd=POSTURE_KD, name="posture")
    inner = Controller(system, Reactionless(p, name="foot_moment") / posture, contacts=_contacts(plant, plant.soles[:1]))
    ctrl = BalanceController(system, plant, {"stance": inner}, None, "stance")
    push = SitePush(system, plant.push_body, plant.push_site, Push(push_N, plant.push_dir, t0=0.0, ramp=0.0))
    mon = Monitor(system, plant, push, ctrl)
    act = list(p.active)
    rows = []

    def on_tick(t, st, cmd, data):
        out = mon(t, st, cmd, data)
        dyn = system.dynamics(st.q, st.v)
        c = coupling(dyn, p)
        L = float(c.M_bm[0] @ st.v[act])
        J = dyn.frame_jacobian(plant.push_site)[:3]
        tau_e = J.T @ push.push.force(t)
        Mm = dyn.M[np.ix_(act, act)]
        mu = float(c.M_bm[0] @ np.linalg.solve(Mm, tau_e[act]))
        rows.append((t, L, mu))
        out["coupling_momentum"] = L
        return out

    run = simulate(system, ctrl, duration, state=settled_state(plant), disturbances=[push], on_tick=on_tick,
                   progress=False, controller_name="eq41-only", log_every=10)
    t, L, mu = (np.array(x) for x in zip(*rows))
    return {"t_s": float(t[-1]), "L_end": float(L[-1]), "mu_mean": float(np.mean(mu)), "L_predicted": float(np.trapezoid(mu, t)),
            "foot_tilt_max_deg": mon.tilt_max, "run": run}


# ---- plots -------------------------------------------------------------------------------------------
def _points(system: System, plant: Plant, data: mujoco.MjData, line) -> np.ndarray:
    m = system.mj_model
    out = []
    for body, p in line:
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        out.append(data.xpos[b] + data.xmat[b].reshape(3, 3) @ np.asarray(p, float))
    return np.array(out)


def plot_snapshots(run: Run, plant: Plant, path: Path, times: list[float] | None = None) -> Path:
    """Stick figures at several instants side by side (like Figs. 11-12): push arrow, CoM and CoP on the floor."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    system = run.system
    t = run.t
    if times is None:
        times = [0.0, PUSH_T0 + 0.5 * PUSH_RAMP, PUSH_T0 + PUSH_RAMP, PUSH_T0 + 0.5 * PUSH_DURATION,
                 PUSH_T0 + PUSH_DURATION - PUSH_RAMP, PUSH_T0 + PUSH_DURATION, PUSH_T0 + PUSH_DURATION + 0.5,
                 float(t[-1])]
    times = [x for x in times if x <= t[-1] + 1e-9]
    data = mujoco.MjData(system.mj_model)
    gap = 0.3 if plant.axis == 0 else 0.4
    fig = Figure(figsize=(1.6 * len(times) + 1.0, 3.6), layout="constrained")
    ax = fig.add_subplot()
    for k, tk in enumerate(times):
        i = int(min(np.searchsorted(t, tk), len(t) - 1))
        data.qpos[:] = run.log["qpos"][i]
        mujoco.mj_kinematics(system.mj_model, data)
        mujoco.mj_comPos(system.mj_model, data)
        off = k * gap
        for line in plant.lines:
            P = _points(system, plant, data, line)
            ax.plot(P[:, plant.axis] + off, P[:, 2], "-", color="0.2", lw=1.6)
        head = _points(system, plant, data, ((plant.push_body, (0.008, 0.039 if plant.liftleg else 0.0, 0.219)),))[0]
        ax.add_patch(Circle((head[plant.axis] + off, head[2]), 0.038, fill=False, color="0.2", lw=1.4))
        com = data.subtree_com[0]
        ax.plot(com[plant.axis] + off, com[2], "o", color="tab:blue", ms=5)
        ax.plot(com[plant.axis] + off, 0.0, "^", color="tab:blue", ms=5)
        cop = run.log["cop_axis_m"][i]
        centre = data.site_xpos[mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_SITE, plant.soles[0].site)]
        if np.isfinite(cop):
            ax.plot(centre[plant.axis] + cop + off, -0.004, "s", color="tab:red", ms=4)
        P = float(run.log["push_N"][i])
        if P > 0.05:
            sid = mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_SITE, plant.push_site)
            x = data.site_xpos[sid]
            d = np.asarray(plant.push_dir, float)[plant.axis] * 0.006 * P
            ax.annotate("", xy=(x[plant.axis] + off, x[2]), xytext=(x[plant.axis] + off - d, x[2]),
                        arrowprops=dict(arrowstyle="->", color="tab:orange", lw=1.8))
        ax.text(off, -0.05, f"{run.t[i]:.2f} s\n{P:.1f} N", ha="center", va="top", fontsize=8)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_aspect("equal")
    ax.set_ylim(-0.1, 0.55)
    ax.set_xlabel(f"{'x' if plant.axis == 0 else 'y'} [m] (frames offset by {gap} m)")
    ax.set_ylabel("z [m]")
    m = run.metrics
    ax.set_title(f"{plant.scenario} / {run.controller_name}: push {plant.nominal_push_N:g} N at '{plant.push_site}' "
                 f"({'survived' if m.get('survived') else 'fell'}); blue: CoM and its floor projection, red: CoP",
                 fontsize=9)
    fig.savefig(path, dpi=110)
    return path


def plot_timeseries(run: Run, plant: Plant, path: Path) -> Path:
    """Push [N], foot tilt [deg], CoP along the balance axis [m] (with the sole edges), joint angles [deg]."""
    from matplotlib.figure import Figure

    system, t, lg = run.system, run.t, run.log
    fig = Figure(figsize=(9, 9), layout="constrained")
    axs = fig.subplots(4, 1, sharex=True)
    axs[0].plot(t, lg["push_N"], color="tab:orange")
    axs[0].set_ylabel("push [N]")
    axs[1].plot(t, lg["foot_tilt_deg"], color="tab:red")
    axs[1].axhline(TILT_LIMIT_DEG, color="0.4", ls="--", lw=0.8, label=f"{TILT_LIMIT_DEG} deg (fell)")
    axs[1].set_ylabel("foot tilt [deg]")
    axs[1].set_yscale("symlog", linthresh=0.05)
    axs[1].legend(fontsize=7)
    ax = axs[2]
    ax.plot(t, lg["cop_axis_m"], label="CoP (MuJoCo contacts)", color="tab:red")
    if "com_u_m" in lg:
        s = plant.sign
        ax.plot(t, s * lg["com_u_m"], label="CoM (projection)", color="tab:blue")
        ax.plot(t, s * lg["com_u_ref_m"], label="CoM lean reference", color="tab:blue", ls=":")
    half = plant.half
    for e in (-half, half):
        ax.axhline(e, color="0.3", lw=0.8)
    if plant.liftleg:
        ax.axhline(0.078 + half, color="0.6", lw=0.8, ls="--")
        ax.axhline(0.078 - half, color="0.6", lw=0.8, ls="--", label="left sole edges")
        ss = lg.get("single_support")
        if ss is not None:
            for a in axs:
                a.fill_between(t, 0, 1, where=np.asarray(ss) > 0.5, color="tab:green", alpha=0.08,
                               transform=a.get_xaxis_transform(), label=None)
    ax.set_ylabel(f"{'x' if plant.axis == 0 else 'y'} from sole centre [m]")
    ax.legend(fontsize=7, ncol=2)
    names = [system.actuator_names[i] for i in range(system.nu)]
    q = np.degrees(np.array([system.joint_positions(qq)[system.actuated] for qq in lg["q"]]))
    for j, n in enumerate(names):
        axs[3].plot(t, q[:, j], label=n)
    axs[3].set_ylabel("joint angle [deg]")
    axs[3].set_xlabel("time [s]")
    axs[3].legend(fontsize=7)
    for a in axs:
        a.grid(True, alpha=0.3)
    m = run.metrics
    fig.suptitle(f"{plant.scenario} / {run.controller_name}: push {plant.nominal_push_N:g} N — "
                 f"{'survived' if m.get('survived') else 'fell'}, tilt max {m.get('foot_tilt_max_deg', float('nan')):.3f} deg"
                 + (" (shaded: single support)" if plant.liftleg else ""), fontsize=10)
    fig.savefig(path, dpi=110)
    return path


# ---- scenarios -----------------------------------------------------------------------------------------
def _finish(run: Run, plant: Plant, oc: Outcome, controller: str, full: bool, out: Path | None,
            progress: bool) -> Run:
    m = run.metrics
    m["scenario"] = plant.scenario
    system = run.system
    q = np.array([system.joint_positions(qq)[system.actuated] for qq in run.log["q"]])
    home = system.joint_positions(system.keyframe().q)[system.actuated]
    m.update({
        "push_N": plant.nominal_push_N, "push_site": plant.push_site, "push_direction": list(plant.push_dir),
        "push_t0_s": PUSH_T0, "push_duration_s": PUSH_DURATION, "push_ramp_s": PUSH_RAMP, "recovery_s": RECOVERY,
        "survived": oc.survived, "fell_at_s": oc.fell_at_s, "foot_tilt_max_deg": oc.foot_tilt_max_deg,
        "cop_margin_min_m": oc.cop_margin_min_m, "cop_margin_min_raw_m": oc.cop_margin_min_raw_m,
        "cop_margin_definition": (f"distance of MuJoCo's CoP (mj_contactForce over the soles' contacts, summed over "
                                  f"{COP_FILTER_S * 1e3:.0f} ms) to the edge of the soles in contact; _raw: tick by tick"),
        "recovered": oc.recovered,
        "joint_error_final_deg": oc.joint_error_final_deg,
        "joint_excursion_max_deg": {n: float(np.degrees(np.nanmax(np.abs(q[:, j] - home[j]))))
                                    for j, n in enumerate(system.actuator_names)},
        "fell_definition": f"stance-foot tilt > {TILT_LIMIT_DEG} deg at any tick, or stance sole without contact, or NaN",
        "recovered_definition": f"survived and, at the end, every actuated joint within {RECOVERED_DEG} deg of home "
                                f"and the foot within {RECOVERED_DEG} deg of flat",
    })
    if oc.fell_at_s is not None:  # after the fall the ticks cost nothing (zero torque): the cost while controlling
        tt = np.asarray(run.log["tick_time_s"], float)[run.t < oc.fell_at_s]
        m["tick_us_median_until_fall"] = float(np.nanmedian(tt) * 1e6) if tt.size else None
    if "com_u_m" in run.log:
        u = np.asarray(run.log["com_u_m"], float)
        m["com_lean_max_m"] = float(np.nanmax(u[0] - u)) if u.size else None  # towards -u (into the push)
        m["mu_hat_max_Nm"] = float(np.nanmax(np.abs(run.log["mu_hat_Nm"])))
        m["F_ref_clipped_ticks"] = int(np.nansum(run.log["F_clipped"]))
    if plant.liftleg:
        m["phase_switches"] = [[float(a), b] for a, b in oc.switches]
        m["switching_rule"] = (f"single support when MuJoCo's CoP of both soles has moved {SWITCH_SHIFT * 1e3:.0f} mm from "
                               f"the settled stance's towards the push (CoM then shifted over the right sole in "
                               f"{SHIFT_S} s); left sole lifted {LIFT_HEIGHT * 1e3:.0f} mm once it carries < "
                               f"{TOUCHDOWN_FRACTION:.0%} of the weight; lowered when |mu_hat| < {MU_GONE} N m for 0.3 s; "
                               f"double support again at touch-down (> {TOUCHDOWN_FRACTION:.0%} of the weight)")
    if full:
        lo, hi, trials = max_push_survived(plant, controller, progress=progress)
        m["max_push_survived_N"] = lo
        m["max_push_fell_N"] = hi
        m["bisection"] = [{"push_N": o.push_N, "survived": o.survived, "foot_tilt_max_deg": o.foot_tilt_max_deg,
                           "cop_margin_min_m": o.cop_margin_min_m, "recovered": o.recovered} for o in trials]
        best = [o for o in trials if o.survived and o.push_N == lo]
        if best:
            m["foot_tilt_max_deg_at_max_push"] = best[0].foot_tilt_max_deg
            m["cop_margin_min_m_at_max_push"] = best[0].cop_margin_min_m
            m["recovered_at_max_push"] = best[0].recovered
    else:
        m["max_push_survived_N"] = None  # bisection: full-length runs only (rnsqp run without --duration)
    if out is not None:
        out = Path(out)
        run.save(out)
        run.plot(out, signals=["tau", "residual", "timing"])
        plot_snapshots(run, plant, out / "snapshots.png")
        plot_timeseries(run, plant, out / "balance.png")
    return run


def _run(plant: Plant, controller: str, duration: float | None, out, progress: bool) -> Run:
    full = duration is None or duration >= full_duration() - 1e-9  # `rnsqp run` and the full report bisect
    run, oc = run_push(plant, controller, plant.nominal_push_N, duration, progress=progress)
    return _finish(run, plant, oc, controller, full, out, progress)


def run_balance_sagittal(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                         progress: bool = True) -> Run:
    """S6 sagittal: push on the back, hip strategy (reactionless w.r.t. the foot moment), recovery upright."""
    return _run(SAGITTAL, controller, duration, out, progress)


def run_balance_frontal(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                        progress: bool = True) -> Run:
    """S6 frontal, ankle strategy (3 links, 2 joints): push on the left shoulder towards -y."""
    return _run(FRONTAL, controller, duration, out, progress)


def run_balance_frontal_liftleg(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                                progress: bool = True) -> Run:
    """S6 frontal, ankle phase on both feet then lift-leg on the right foot (4 links, 3 joints)."""
    return _run(LIFTLEG, controller, duration, out, progress)


DURATIONS = {p.scenario: full_duration() for p in PLANTS.values()}  # s, full length (+ the bisection)
QUICK_DURATIONS = {p.scenario: 2.0 for p in PLANTS.values()}  # s, no bisection

_COMMON_TARGETS = {
    "max_push_survived_N": ">= 1.2 x none's (bisection, 2 s push)",
    "foot_tilt_max_deg": "<= 0.5 deg at the pushes survived",
    "cop_margin_min_m": "reported (> 0: CoP inside the support polygon)",
    "recovered": "reported",
    "survived": "at the nominal push",
}
TARGETS = {
    "balance-sagittal": {**_COMMON_TARGETS, "recovered": "true (qp)"},
    "balance-frontal": dict(_COMMON_TARGETS),
    "balance-frontal-liftleg": dict(_COMMON_TARGETS),
}


def _scenario(plant: Plant, fn: Callable, description: str) -> Scenario:
    return Scenario(plant.scenario, plant.robot, CONTROLLERS, fn, DURATIONS[plant.scenario],
                    QUICK_DURATIONS[plant.scenario], description, TARGETS[plant.scenario])


SCENARIOS = [
    _scenario(SAGITTAL, run_balance_sagittal,
              "S6: push on the back, hip strategy by reactionless motion w.r.t. the foot moment (Eq. 41), recovery"),
    _scenario(FRONTAL, run_balance_frontal, "S6: push on the shoulder (frontal), ankle strategy (3 links, 2 joints)"),
    _scenario(LIFTLEG, run_balance_frontal_liftleg,
              "S6: frontal, ankle phase on both feet then lift-leg on the right foot when the push persists"),
]
