"""S7 — a HOAP-2-class humanoid cleaning a vertical wall (Nenchev 2013, Sect. 6.2, Eqs. 33–39, Figs. 13–14).

The robot of ``robots/cleaning.xml`` (7.16 kg, gravity on) stands on the MuJoCo floor on its free foot
(``foot_free``, end-link B; the soles collide with the floor) and presses its hand (end-link A, body
``hand_link`` behind the passive U-joint w1 w2) on the wall in front of it (face x = 0.2155 m, normal -x
toward the robot, friction 0.3). The hand moves 30 mm straight down (-z) in the wall plane (minimum
jerk, :class:`rnsqp.trajectory.MinJerkLine`) while regulating a 5 N normal force (the paper writes
"5 Nm"; it is a force). MuJoCo judges: no welded foot, no welded hand.

**The hand.** The passive U-joint carries the hand link with its centre of mass on the joint centre, so
the arm can push on the hand only through that point: the wall's force must pass through it, or the
hand turns about the U-joint with nothing to stop it but the wall. Three hands were run in MuJoCo:

* the file's hand sphere (radius 1 cm, centre 0.036 m beyond the U-joint centre): the normal force has a
  destabilising moment about the U-joint (a pinned link in compression: ``sqrt(N L / I)`` ~ 77 rad/s,
  N = 5 N, L = 0.036 m, I = 3e-5 kg m²) and kinetic friction adds 0.3 x 5 N x 0.036 m at once; the wrist
  folds (w2 0.49 -> 1.06 rad by 0.25 s), the foot lifts at 0.3 s and MuJoCo declares the simulation
  unstable at 0.33 s (:func:`run_sphere_check`, the QP below with a normal-only contact on the sphere);
* a flat pad (the paper's "loop closure": the wall holds the hand flat; four contact spheres at
  ±25 mm, the CoP inside the pad, :class:`tasks.pad_tilt.PadTilt`, Coulomb friction fed forward against
  the planned sliding velocity): over the full 3 s path error 0.54 mm RMS, but the 4-point contact on
  the 3e-5 kg m² hand sticks and slips while it slides, corners lift, and the force chatters between
  0 and 8 N (1.0 N RMS after 0.5 s). In 1.3 s trials (before the null-space damping below) neither pad
  half-sizes of 25–45 mm, three or nine contact points, contact margins, an elliptic cone, a 0.25 ms
  physics step nor other gains removed the chatter (force 0.7–1.4 N RMS); only a sponge-soft pad
  (contact time constant 50 ms instead of 5) brought the RMS to 0.2–0.4 N, with force spikes of 3–4 N
  and the path error up to 0.8–1.1 mm — ``run_cleaning(hand="pad")`` keeps the 5 ms pad runnable;
* **a ball centred on the U-joint centre** (radius 0.046 m, so that its surface reaches where the file's
  sphere tip was; the same contact bit, friction 0.3 and solref): the wall's force always passes
  through the U-joint centre, the ball *rolls* down the wall (the U-joint angles follow the rolling),
  friction stays small and no moment reaches the passive wrist. This is the scenario's hand.

The scenario therefore loads a generated copy of the robot file (:func:`scenario_system`) whose hand
sphere is replaced by that ball, with a site ``ball_center`` at the U-joint centre (the point the path
is for; the wall contact point has the same y-z). Bodies, joints, inertias, actuators, the wall, the
floor and the keyframe are untouched (the tests check M and the bias against the robot file).

**The QP** (controller ``qp``): x = [dv; f_foot (6); f_n (1)], solver daqp. (proxsuite, the engine's default,
needs 250–900 iterations on level 1 of this stack, from the hand's 3e-5 kg m² rows, and doubles the tick
time; with the file's sphere and the foot's CoP limit binding its ticks took up to 3.2 s.) Hard rows: the unactuated rows of the
equation of motion (B's six CRB rows of Eq. 33 and the two passive U-joint rows), the foot
:class:`tasks.contact.PlanarContact` on ``sole_center`` (its 6-D spatial force = the Lagrange multiplier
F_B; unilateral, friction pyramid, CoP inside the two-sole rectangle 0.095 x 0.143 m), the hand's
:class:`tasks.sliding_contact.SlidingContact` (the ball centre keeps its wall distance: normal
acceleration zero, damped; unilateral normal force; frictionless model: the ball rolls), torque
limits ±9 N·m. Stack:

    level 1: ball centre y, z on the line (EndLinkMotion)  +  f_n = F_ref (ContactForce, Eq. 35's S-perp)
    level 2: hand roll about its own axis damped (EndLinkMotion on hand_link, local x, Kd only)
    level 3: ``cleaning``: P_Am (ddθ - ddθ_a) = 0, ddθ_a = -K_N dθ  (EndLinkReactionless: Eq. 37's RNS term)
             ``cleaning-balance``: CoM x to the point where the foot's CoP is centred (CopCentering)

After the hard rows 5 directions are free (the 5 motor torques): level 1 takes 3, level 2 one, and the
last one lies in the Reaction Null Space w.r.t. the hand (ker M_Am, M_Am 6 x 7 over all joints).
``ddθ_a``: the paper uses ddθ_a = 0 ("no null-space motion"). In MuJoCo that lets the self-motion drift:
the elbow opens steadily, the largest joint speed grows (0.3 rad/s at 1.0 s, 0.9 at 1.5 s, 5.0 at 2.0 s)
and MuJoCo declares the simulation unstable at 2.16 s
(``run_cleaning(null_damping=0)``). ``cleaning`` therefore damps the reactionless component,
ddθ_a = -K_N dθ (K_N = :data:`NULL_DAMPING`), which leaves Eq. 37's pseudoinverse part untouched and only
removes the drift; ``cleaning-balance`` gives the same freedom to foot pitch balance instead.

**The closed form** (controller ``closed-form``, and beside the QP on every ``qp`` tick): :class:`Eq37Law`,
Eq. 37 with the pseudoinverse in end-link coordinates (:class:`rnsqp.endlink.EndLinkModel`, A = the hand
link, B = the foot). The hand's rows (line y, z; roll; the contact's normal row) fix dV_A up to the two
directions that the passive U-joint leaves free; F_A is the wall force (f_n = F_ref), F_B the foot wrench.
F_B and dV_A's free part are the Lagrange-multiplier unknowns: the foot stays still (6 rows) and the
U-joint is torque-free (2 rows, lower part of Eq. 33), with ddθ = M_Am^+ (F_A - M_A dV_A + A_T_B^T F_B -
C_A - G_A) + P_Am ddθ_a substituted — an 8 x 8 linear system. ``cleaning``: ddθ_a = -K_N dθ (the same
as the QP's level 3); ``cleaning-balance``: ddθ_a = s n (n spanning ker M_Am) with s the one that gives
the balance task's CoM acceleration. The closed-form controller sends the torques of Eq. 38 (lower part
of Eq. 33, ``rnsqp.closed_form.eq38_endlink_torque``).

No ``none`` controller: the paper compares nothing here (Fig. 14 shows the RNS controller alone), and a
joint-space PD holding the home posture with a J^T F feedforward does not follow the line — its path error
would be the 30 mm by construction, a number that restates its definition.

Timeline: the normal force ramps 1 -> 5 N (minimum jerk) over ``T_RAMP`` with the hand still, the hand
descends over [T_START, T_START + T_PATH] and holds until the end (``DURATIONS``).

Keys (metrics.json, besides the runner's): ``path_error_rms_mm`` / ``_max_mm`` (MuJoCo's ball centre vs
the reference in the wall plane, y-z, whole run), ``hand_travel_z_mm``, ``normal_deviation_max_mm``,
``force_error_rms_N`` / ``_max_N`` after 0.5 s (MuJoCo's hand-wall contact forces, ``mj_contactForce``
rotated to world, summed, along the wall normal, minus F_ref), ``hand_friction_mean_N``,
``foot_tilt_max_deg`` (MuJoCo's foot: its z axis from the vertical), ``foot_yaw_max_deg`` and
``foot_slip_max_mm`` (MuJoCo's soft friction lets the foot creep under the wall's yaw moment),
``joint_speed_*`` and ``tau_peak_Nm`` after the soles' first 10 ms of contact settling (``*_settling_*``: within it),
``cop_x_mm`` / ``cop_y_mm`` (final CoP from the floor contact forces, relative to the sole centre),
``cop_x_abs_max_mm`` after the ramp, ``cop_margin_min_mm`` (to the edge of the two-sole rectangle, after
the first 10 ms of settling), ``joint_speed_peak_rad_s`` (all seven joints) and ``_active_rad_s``,
``tau_peak_Nm`` (the runner's ``qp_vs_closed_form_max`` is normalised by the run's largest |q̈_CF|), and
for the closed-form controller ``eq38_vs_eom_max_Nm`` (Eq. 38's torque vs the actuated EoM rows at the
same accelerations and forces).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from rnsqp import closed_form as cf
from rnsqp.controller import Controller
from rnsqp.endlink import EndLinkModel
from rnsqp.qp import null_basis
from rnsqp.rns import kernel_basis, pinv, reactionless_projector
from rnsqp.sim.loop import simulate
from rnsqp.sim.metrics import base_attitude_deg
from rnsqp.sim.probes import contacts_world
from rnsqp.sim.record import Run
from rnsqp.sim.variant import model_variant
from rnsqp.system import System, load, robot_path
from rnsqp.trajectory import MinJerkLine
from tasks.contact import PlanarContact
from tasks.cop_centering import CopCentering
from tasks.endlink import EndLinkMotion
from tasks.endlink_reactionless import EndLinkReactionless, endlink_dynamics
from tasks.force import ContactForce
from tasks.pad_tilt import PadTilt
from tasks.sliding_contact import Plane, SlidingContact
from tasks.sliding_contact_feedforward import FeedforwardSlidingContact

from .scenario import Scenario

ROBOT = "cleaning"
LINK_A, FOOT = "hand_link", "sole_center"
HANDS = ("ball", "pad")
POINT = {"ball": "ball_center", "pad": "hand"}  # the point that follows the line
CONTACT_FRAME = {"ball": "ball_center", "pad": "pad_center"}
CONTROLLERS = ("qp", "closed-form")
F_REF = 5.0  # N, normal force on the wall
# N: the ramp's start. Not zero: at f_n = 0 the pad's CoP box admits no tilt moment (the pad variant's last
# level then goes unmet); the ball does not need it, one ramp serves both
F_START = 1.0
DROP = 0.030  # m, the hand's straight line down (-z)
T_RAMP, T_START, T_PATH = 0.3, 0.5, 2.0  # s: force ramp; line from T_START over T_PATH
TRANSIENT = 0.5  # s: force errors are taken after it (the "after a 0.5 s transient")
SETTLE = 0.01  # s: MuJoCo's first contact resolution of the soles (the CoP margin is taken after it)
MU_WALL = 0.3  # the wall's and the hand's friction in the robot file
BALL_RADIUS = 0.046  # m (chosen): the ball's surface reaches the file's sphere tip (0.036 + 0.01 m)
PAD_HALF, PAD_SPHERE, PAD_FACE = 0.025, 0.004, 0.046  # m (chosen): the pad variant's contact spheres
SLIP_SPEED = 0.001  # m/s: the pad variant's friction-direction smoothing (of the planned velocity)
SOLE_LENGTH, SOLE_WIDTH = 0.095, 0.143  # m: the two soles' convex hull (0.095 x 0.065 each at y = +-0.039)
FLOOR_MU = 1.0  # the floor's friction in the robot file
KP_HAND, KD_HAND = 900.0, 60.0  # 1/s^2, 1/s: hand y-z PD, critically damped at 30 rad/s
KD_ROLL = 10.0  # 1/s: damping of the ball hand's roll about its own axis
KP_SPIN, KD_SPIN = 100.0, 20.0  # the pad variant's spin PD about the wall normal
KP_COM, KD_COM = 16.0, 8.0  # 1/s^2, 1/s: CoP-centring CoM PD, critically damped at 4 rad/s
NULL_DAMPING = 20.0  # 1/s: K_N of ddθ_a = -K_N dθ (see the module doc)
KD_NORMAL = 20.0  # 1/s: the hand contact damps the measured normal speed of its point
KD_FOOT = 20.0  # 1/s: the foot contact damps the foot's measured velocity
SOLVER = "daqp"


# ---- the model: the robot file with another hand ----------------------------------------------------
def _ball_xml() -> str:
    return (f'<geom name="hand_ball" type="sphere" size="{BALL_RADIUS}" pos="0 0 0" contype="2" conaffinity="2" '
            'condim="3" friction="0.3 0.005 0.0001" solref="0.005 1" rgba="0.9 0.2 0.2 0.6" />\n'
            '                    <site name="ball_center" pos="0 0 0" size="0.004" />')


def _pad_xml() -> str:
    geoms = [f'<geom name="hand_pad" type="box" size="0.002 {PAD_HALF + PAD_SPHERE} {PAD_HALF + PAD_SPHERE}" '
             f'pos="{PAD_FACE - 0.002 - 2 * PAD_SPHERE} 0 0" rgba="0.9 0.2 0.2 1" />']
    for k, (sy, sz) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        geoms.append(f'<geom name="hand_pad{k}" type="sphere" size="{PAD_SPHERE}" pos="{PAD_FACE - PAD_SPHERE} '
                     f'{sy * PAD_HALF} {sz * PAD_HALF}" contype="2" conaffinity="2" condim="3" '
                     'friction="0.3 0.005 0.0001" solref="0.005 1" rgba="0.9 0.2 0.2 1" />')
    geoms.append(f'<site name="pad_center" pos="{PAD_FACE} 0 0" size="0.003" />')
    return "\n                    ".join(geoms)


@lru_cache(maxsize=None)
def _model_file(hand: str) -> Path:
    """A generated copy of robots/cleaning.xml with the hand sphere replaced (see module doc)."""
    if hand not in HANDS:
        raise ValueError(f"hand must be one of {HANDS}, got {hand!r}")
    return model_variant(robot_path(ROBOT), {"hand_sphere": _ball_xml() if hand == "ball" else _pad_xml()})


def scenario_system(hand: str = "ball") -> System:
    """The cleaning robot with the scenario's hand (a generated copy of the robot file)."""
    return System(_model_file(hand), partition="endlink", name=f"cleaning-{hand}")


def wall_plane(system: System) -> Plane:
    """The wall face that the robot touches, from the MuJoCo model (box ``wall``): a Plane, normal toward the robot."""
    m = system.mj_model
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wall")
    if gid < 0 or m.geom_type[gid] != mujoco.mjtGeom.mjGEOM_BOX:
        raise KeyError(f"robot {system.name!r}: no box geom 'wall'")
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    R, c, half = d.geom_xmat[gid].reshape(3, 3), d.geom_xpos[gid].copy(), m.geom_size[gid]
    n = -R[:, 0]  # the box face on its -x side faces the robot (checked below)
    plane = Plane(c + half[0] * n, n)
    st = system.keyframe()
    if plane.gap(system.dynamics(st.q, st.v).frame_placement(LINK_A).translation) <= 0:
        raise RuntimeError(f"robot {system.name!r}: the hand is not on the robot's side of the wall")
    return plane


# ---- references -----------------------------------------------------------------------------------
def hand_line(system: System, point: str) -> MinJerkLine:
    """The hand point's reference: 30 mm straight down from home, minimum jerk over [T_START, T_START + T_PATH]."""
    st = system.keyframe()
    p0 = system.dynamics(st.q, st.v).frame_placement(point).translation.copy()
    return MinJerkLine(p0, p0 + np.array([0.0, 0.0, -DROP]), T_PATH, t0=T_START)


def force_ramp() -> MinJerkLine:
    """Normal-force reference [N] (1-vector): minimum jerk F_START -> F_REF over [0, T_RAMP], then constant."""
    return MinJerkLine([F_START], [F_REF], T_RAMP)


class NullDamping:
    """``ddθ_a = -K_N dθ`` over all seven joints (Eq. 37's null-space input; K_N = 0 is the paper's ddθ_a = 0)."""

    def __init__(self, gain: float):
        self.gain = float(gain)

    def __call__(self, ctx) -> np.ndarray:
        return -self.gain * ctx.state.v[6:]


# ---- the closed form: Eq. 37 with the Lagrange-multiplier foot force --------------------------------
@dataclass
class Eq37Solution:
    """One tick of :class:`Eq37Law` (end-link coordinates; contact forces in world axes at their points)."""

    dv: np.ndarray  # generalized acceleration (Pinocchio coordinates)
    dV_A: np.ndarray  # hand link's spatial acceleration (its frame, linear first)
    ddtheta: np.ndarray  # all seven joints
    F_B: np.ndarray  # foot wrench at sole_center (world axes) = the Lagrange multiplier
    hand_forces: np.ndarray  # the hand contacts' force variables (f_n first)
    tau: np.ndarray  # Eq. 38, actuated joints
    tau_passive: np.ndarray  # Eq. 38 on the passive joints (zero by construction)
    ddtheta_a: np.ndarray
    tau_rows: np.ndarray  # the actuated rows of the EoM (Pinocchio coordinates) at dv and these forces


class Eq37Law:
    """Eq. 37 for S7 with F_B and the hand's free acceleration from the Lagrange-multiplier conditions.

    ``ddθ = M_Am^+ (F_A - M_A dV_A + A_T_B^T F_B - C_A - G_A) + P_Am ddθ_a`` (module doc). ``foot``: the foot
    contact; ``hand_contacts``: the hand's contacts, the first one's force variable 0 being f_n (given by
    ``force``), every other force variable unknown; ``hand_rows``: the motion tasks that act on A only.
    ``null``: None (ddθ_a = 0), a callable ``ctx -> ddθ_a`` (7,), or a one-row task whose wanted value picks
    ddθ_a = s n in ker M_Am (balance). Called as a ``closed_form=`` law it returns dv; ``last`` keeps the tick.
    """

    def __init__(self, system: System, foot: PlanarContact, hand_contacts, hand_rows, force, null=None):
        self.system, self.foot, self.hand_contacts = system, foot, list(hand_contacts)
        self.hand_rows, self.force, self.null = list(hand_rows), force, null
        self.model = EndLinkModel(system, LINK_A)
        self.n = self.model.n
        self.passive = [i - 6 for i in system.unactuated if i >= 6]  # θ indices of w1, w2
        self.actuated = system.actuated - 6
        self.last: Eq37Solution | None = None

    def reset(self) -> None:
        self.last = None

    def _setup(self, ctx) -> dict:
        nv = self.system.nv
        e = endlink_dynamics(ctx, self.model)
        T = e.T
        # v̇ = T ẇ + d with d = [-X_BA a_A; 0], a_A the hand link's spatial acceleration (own frame) at ẇ = 0
        acc = ctx.dyn.frame_drift(LINK_A, "local")
        V = ctx.dyn.frame_velocity(LINK_A, "local")
        a_A = acc.copy()
        a_A[:3] -= np.cross(V[3:], V[:3])  # classical -> spatial
        d = np.zeros(nv)
        d[:6] = -T[:6, :6] @ a_A
        # the hand's rows (tasks + contact constraints) act on dV_A only: A dv = b, dv = T ẇ + d, A T = [W, 0]
        rows = [t.rows(ctx) for t in self.hand_rows] + [c.constraint(ctx) for c in self.hand_contacts]
        A = np.vstack([r.A[:, :nv] for r in rows])
        b = np.concatenate([r.b for r in rows])
        AT = A @ T
        if np.abs(AT[:, 6:]).max() > 1e-9 * max(1.0, np.abs(AT).max()):
            raise RuntimeError("Eq37Law: a hand row acts on joints, not on the hand link only")
        W = AT[:, :6]
        dV0 = np.linalg.lstsq(W, b - A @ d, rcond=None)[0]
        Nh, rank = null_basis(W)
        if rank != W.shape[0]:
            raise RuntimeError(f"Eq37Law: the {W.shape[0]} hand rows have rank {rank}")
        # contact forces in end-link coordinates: Q_w = T^T J_c^T lambda, lambda = [F_B (6); hand forces]
        JcT = np.hstack([self.foot.jacobian_transpose(ctx)] + [c.jacobian_transpose(ctx) for c in self.hand_contacts])
        return dict(e=e, T=T, d=d, dV0=dV0, Nh=Nh, Phi=T.T @ JcT, JcT=JcT, f_n=float(self.force.rows(ctx).b[0]),
                    foot=self.foot.constraint(ctx))

    def _solve(self, ctx, S: dict, ddtheta_a: np.ndarray | None) -> Eq37Solution:
        e, T, d, dV0, Nh, Phi, f_n, foot = S["e"], S["T"], S["d"], S["dV0"], S["Nh"], S["Phi"], S["f_n"], S["foot"]
        n, nv = self.n, self.system.nv
        a = np.zeros(n) if ddtheta_a is None else np.asarray(ddtheta_a, float)
        nl, nxi = Phi.shape[1], Nh.shape[1]
        # unknowns u = [F_B (6); other hand forces; xi (free part of dV_A)]; f_n given
        nu_ = 6 + (nl - 7) + nxi
        if nu_ != 6 + len(self.passive):
            raise RuntimeError(f"Eq37Law: {nu_} unknowns for {6 + len(self.passive)} conditions")
        Sl = np.zeros((nl, nu_))
        Sl[:6, :6] = np.eye(6)
        Sl[7:, 6 : 6 + nl - 7] = np.eye(nl - 7)
        l0 = np.zeros(nl)
        l0[6] = f_n
        Sx = np.zeros((nxi, nu_))
        Sx[:, nu_ - nxi :] = np.eye(nxi)
        Mi = pinv(e.M_Am)
        P = reactionless_projector(e.M_Am)
        # Eq. 37: ddθ = g0 + G u, dV_A = dV0 + Nh Sx u
        g0 = Mi @ (Phi[:6] @ l0 - e.M_A @ dV0 - e.h[:6]) + P @ a
        G = Mi @ (Phi[:6] @ Sl - e.M_A @ Nh @ Sx)
        w0, Wu = np.concatenate([dV0, g0]), np.vstack([Nh @ Sx, G])
        Af = foot.A[:, :nv] @ T  # foot still: A_f (T ẇ + d) = b_f
        K1, k1 = Af @ Wu, foot.b - foot.A[:, :nv] @ d - Af @ w0
        r = [6 + p for p in self.passive]  # U-joint torque-free: lower part of Eq. 33
        K2 = e.M[r] @ Wu - Phi[r] @ Sl
        k2 = -(e.M[r] @ w0 + e.h[r] - Phi[r] @ l0)
        u = np.linalg.solve(np.vstack([K1, K2]), np.concatenate([k1, k2]))
        lam = l0 + Sl @ u
        dV_A = dV0 + Nh @ (Sx @ u)
        F_B = lam[:6]
        # Eq. 37 as printed (rnsqp.closed_form), with the multipliers now known
        g_A = e.g[:6]
        ddtheta = cf.eq37_endlink_acceleration(e.M_Am, e.M_A, Phi[:6, 6:] @ lam[6:], dV_A, Phi[:6, :6] @ F_B,
                                               e.h[:6] - g_A, g_A, a)
        dv = T @ np.concatenate([dV_A, ddtheta]) + d
        # Eq. 38: tau = M_Am^T dV_A + M_m ddθ + c_m + g_m - J^T F_B (the hand's force is on A: no joint rows)
        tau_all = (cf.eq38_endlink_torque(e.M_Am, e.M_m, e.h[6:] - e.g[6:], e.g[6:], Phi[6:, :6].T, dV_A, ddtheta, F_B)
                   - Phi[6:, 6:] @ lam[6:])
        gen = ctx.dyn.M @ dv + ctx.dyn.h - S["JcT"] @ lam
        return Eq37Solution(dv=dv, dV_A=dV_A, ddtheta=ddtheta, F_B=F_B, hand_forces=lam[6:], tau=tau_all[self.actuated],
                            tau_passive=tau_all[self.passive], ddtheta_a=a, tau_rows=gen[self.system.actuated])

    def solve(self, ctx, ddtheta_a: np.ndarray | None = None) -> Eq37Solution:
        """The law at a tick for a given ddθ_a (None: zero)."""
        return self._solve(ctx, self._setup(ctx), ddtheta_a)

    def __call__(self, ctx) -> np.ndarray:
        S = self._setup(ctx)
        if self.null is None or (callable(self.null) and not hasattr(self.null, "rows")):
            sol = self._solve(ctx, S, None if self.null is None else self.null(ctx))
        else:
            # ddθ_a = s n in ker M_Am: the solution is affine in s; pick s for the balance task's wanted value
            nk = kernel_basis(S["e"].M_Am)[:, 0]
            rows = self.null.rows(ctx)
            c = rows.A[0, : self.system.nv]
            y0, y1 = c @ self._solve(ctx, S, None).dv, c @ self._solve(ctx, S, nk).dv
            if abs(y1 - y0) < 1e-12:
                raise RuntimeError("Eq37Law: the RNS w.r.t. the hand does not move the balance task's row")
            sol = self._solve(ctx, S, (rows.b[0] - y0) / (y1 - y0) * nk)
        self.last = sol
        return sol.dv


# ---- the controller ---------------------------------------------------------------------------------
@dataclass
class Setup:
    system: System
    controller: "CleaningController"
    law: Eq37Law
    line: MinJerkLine
    plane: Plane
    hand: str
    contacts: list
    metrics: dict = field(default_factory=dict)


class CleaningController:
    """The Controller; in closed-form mode it sends the torques of Eq. 38 from the law's tick.

    Why not the Controller's own closed-form torques: given only the law's accelerations,
    ``Controller.closed_form_solution`` completes the contact forces from the *hard* equalities
    (``complete_acceleration``). Here the wall force is fixed by a task (f_n = F_ref) and the foot/wall split of
    the 7 force variables is not determined by B's 6 CRB rows (the ball's force has no moment on the U-joint),
    so least squares would return the minimum-norm split (off by ~0.36 N·m). A law may return the full
    x = [dv; lambda] to avoid that; this class keeps the law's own Lagrange multipliers and Eq. 38 directly.
    """

    @property
    def contact_frames(self) -> list[str]:
        """The inner controller's planned contact frames (for the runner's unplanned-contact probe)."""
        return self.ctrl.contact_frames

    def __init__(self, ctrl: Controller, law: Eq37Law, mode: str):
        self.ctrl, self.law, self.mode, self.system = ctrl, law, mode, ctrl.system
        self.eq38_diffs: list[float] = []

    def reset(self) -> None:
        self.law.reset()
        self.eq38_diffs = []

    def _offsets(self) -> list[int]:
        """Start of each hand contact's forces in the law's lambda = [F_B (6); hand forces]."""
        out, k = [], 6
        for c in self.law.hand_contacts:
            out.append(k)
            k += c.force_dim
        return out

    def step(self, state):
        cmd = self.ctrl.step(state)
        if self.mode == "closed-form" and self.law.last is not None:
            sol = self.law.last
            self.eq38_diffs.append(float(np.max(np.abs(sol.tau - sol.tau_rows))))
            cmd.tau = sol.tau.copy()
            cmd.forces = {"foot": sol.F_B.copy(), **{c.name: sol.hand_forces[s - 6 : s - 6 + c.force_dim].copy()
                                                     for c, s in zip(self.law.hand_contacts, self._offsets())}}
        return cmd


def hand_wrenches(contact: SlidingContact, force_ref):
    """The wall's expected force on the robot for the CoP-centring task: F_ref along the contact's force direction."""

    def wrenches(ctx):
        g = contact.geometry(ctx)
        return [(g["p"], force_ref.sample(ctx.t)[0][0] * contact.force_direction(ctx))]

    return wrenches


def build(controller: str = "qp", balance: bool = False, hand: str = "ball", null_damping: float = NULL_DAMPING,
          system: System | None = None, solver: str = SOLVER) -> Setup:
    """System, contacts, stack, closed-form law and controller of ``cleaning`` (or ``cleaning-balance``)."""
    if controller not in CONTROLLERS:
        raise ValueError(f"scenario cleaning: controller must be one of {CONTROLLERS}, got {controller!r}")
    system = system or scenario_system(hand)
    plane = wall_plane(system)
    point, cframe = POINT[hand], CONTACT_FRAME[hand]
    line, ramp = hand_line(system, point), force_ramp()
    foot = PlanarContact(FOOT, length=SOLE_LENGTH, width=SOLE_WIDTH, mu=FLOOR_MU, name="foot", kd=KD_FOOT)
    motion = EndLinkMotion(point, line, kp=KP_HAND, kd=KD_HAND, rows=(1, 2), name="hand_yz")
    force = ContactForce("wall", ramp, rows=(0,), name="hand_force")
    if hand == "ball":
        surface = Plane(plane.point + BALL_RADIUS * plane.n, plane.n)  # the ball centre's surface
        wall = SlidingContact(cframe, surface, mu=0.0, name="wall", kd=KD_NORMAL)
        hand_contacts = [wall]
        level2 = EndLinkMotion(LINK_A, None, kp=0.0, kd=KD_ROLL, rows=(3,), reference="local", name="hand_roll")
    else:
        wall = FeedforwardSlidingContact(cframe, plane, line, mu=MU_WALL, slip_speed=SLIP_SPEED, name="wall", kd=KD_NORMAL)
        hand_contacts = [wall, PadTilt(cframe, plane.n, "wall", (PAD_HALF, PAD_HALF), name="pad_tilt")]
        level2 = EndLinkMotion(point, None, kp=KP_SPIN, kd=KD_SPIN, rows=(3,), name="hand_spin")
    if balance:
        last = CopCentering(FOOT, hand_wrenches(wall, ramp), rows=(0,), kp=KP_COM, kd=KD_COM, name="cop_centering")
        null = last
    else:
        null = NullDamping(null_damping)
        last = EndLinkReactionless("endlink", acceleration=null, name="null_space_damping")
    stack = (motion + force) / level2 / last
    contacts = [foot] + hand_contacts
    law = Eq37Law(system, foot, hand_contacts, [motion, level2], force, null=null)
    ctrl = Controller(system, stack, contacts=contacts, solver=solver, mode=controller, closed_form=law)
    metrics = {"hand": hand, "hand_contact": ("ball of radius 46 mm on the U-joint centre (generated model copy; the "
                                              "file's hand sphere tips the passive wrist over, see sims/cleaning.py)"
                                              if hand == "ball" else "flat pad 50 x 50 mm (generated model copy)"),
               "path_point": point, "force_ref_N": F_REF, "drop_mm": DROP * 1e3, "t_path_s": T_PATH, "mu_wall": MU_WALL,
               "solver": solver, "null_damping_per_s": None if balance else null_damping,
               "stack": [lvl.names for lvl in ctrl.stack.levels], "balance": balance}
    return Setup(system, CleaningController(ctrl, law, controller), law, line, plane, hand, contacts, metrics)


# ---- MuJoCo measurements ------------------------------------------------------------------------------
class _Probe:
    """What MuJoCo says at a tick: the hand point, hand-wall and sole-floor contact forces, CoP."""

    def __init__(self, system: System, point: str):
        m = system.mj_model
        name = lambda t, s: mujoco.mj_name2id(m, t, s)  # noqa: E731
        self.m = m
        self.site = name(mujoco.mjtObj.mjOBJ_SITE, point)
        self.wall = name(mujoco.mjtObj.mjOBJ_GEOM, "wall")
        self.floor = name(mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.link = name(mujoco.mjtObj.mjOBJ_BODY, LINK_A)
        hand_body = self.link
        self.hand_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == hand_body and m.geom_contype[g]}
        foot_body = name(mujoco.mjtObj.mjOBJ_BODY, "foot")
        self.sole_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == foot_body and m.geom_contype[g]}

    def contacts(self, data, other: int, mine: set[int]):
        """(points, world forces on the robot) of the contacts between geom ``other`` and the geoms ``mine``."""
        return contacts_world(self.m, data, mine, other)

    def __call__(self, data) -> dict:
        _, fh = self.contacts(data, self.wall, self.hand_geoms)
        pf, ff = self.contacts(data, self.floor, self.sole_geoms)
        fz = float(ff[:, 2].sum()) if len(ff) else 0.0
        cop = (pf[:, :2] * ff[:, 2:3]).sum(axis=0) / fz if fz > 1e-9 else np.full(2, np.nan)
        return {"hand_pos": data.site_xpos[self.site].copy(), "hand_force": fh.sum(axis=0) if len(fh) else np.zeros(3),
                "hand_contacts": float(len(fh)), "cop": cop, "floor_force_z": fz,
                "hand_x_axis": data.xmat[self.link].reshape(3, 3)[:, 0].copy()}


def foot_motion(system: System, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row of MuJoCo qpos: the foot's tilt (its z axis from the vertical, roll/pitch only) [deg], its yaw
    relative to the first row [deg], and its horizontal slip from the first row [mm]."""
    a = system.mj_model.jnt_qposadr[mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_JOINT, "foot_free")]
    tilt, yaw = np.zeros(len(qpos)), np.zeros(len(qpos))
    R = np.zeros(9)
    for i, row in enumerate(qpos):
        mujoco.mju_quat2Mat(R, row[a + 3 : a + 7] / np.linalg.norm(row[a + 3 : a + 7]))
        tilt[i] = math.degrees(math.acos(min(1.0, R[8])))
        yaw[i] = math.degrees(math.atan2(R[3], R[0]))
    slip = np.linalg.norm(qpos[:, a : a + 2] - qpos[0, a : a + 2], axis=1) * 1e3
    return tilt, yaw - yaw[0], slip


def _rms(x) -> float | None:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else None


def _min(x) -> float | None:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.min(x)) if x.size else None


def _max(x) -> float | None:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.max(x)) if x.size else None


def _metrics(run: Run, setup: Setup) -> None:
    s, log, t = setup.system, run.log, run.t
    ref = np.array([setup.line.sample(tt)[0] for tt in t]) if len(t) else np.zeros((0, 3))
    p = log["hand_pos"]
    m = run.metrics
    err_yz = np.linalg.norm((p - ref)[:, 1:], axis=1) * 1e3
    log["path_error_mm"] = err_yz
    m["path_error_rms_mm"] = _rms(err_yz)
    m["path_error_max_mm"] = _max(err_yz)
    m["hand_travel_z_mm"] = float((p[0, 2] - p[-1, 2]) * 1e3) if len(p) else None
    m["normal_deviation_max_mm"] = _max(np.abs(setup.plane.gap(p[0]) - np.array([setup.plane.gap(x) for x in p])) * 1e3)
    fn = log["hand_force"] @ setup.plane.n  # the wall pushes the robot along n
    log["hand_normal_force_N"] = fn
    fref = np.array([force_ramp().sample(tt)[0][0] for tt in t])
    log["hand_force_ref_N"] = fref
    late = t >= TRANSIENT
    m["force_error_rms_N"] = _rms((fn - fref)[late])
    m["force_error_max_N"] = _max(np.abs(fn - fref)[late])
    m["hand_force_mean_N"] = float(np.mean(fn[late])) if np.any(late) else None
    ft = log["hand_force"] - fn[:, None] * setup.plane.n
    m["hand_friction_mean_N"] = float(np.mean(np.linalg.norm(ft, axis=1)[late])) if np.any(late) else None
    tilt, yaw, slip = foot_motion(s, log["qpos"])
    log["foot_tilt_deg"], log["foot_yaw_deg"], log["foot_slip_mm"] = tilt, yaw, slip
    m["foot_tilt_max_deg"] = _max(tilt)
    m["foot_yaw_max_deg"] = _max(np.abs(yaw))
    m["foot_slip_max_mm"] = _max(slip)
    m["foot_rotation_max_deg"] = _max(base_attitude_deg(s, log["qpos"], "foot_free"))
    cop = log["cop"] * 1e3  # the sole centre is the foot's origin, at the world origin at home
    log["cop_mm"] = cop
    after = t >= T_RAMP
    m["cop_x_mm"], m["cop_y_mm"] = (float(cop[-1, 0]), float(cop[-1, 1])) if len(cop) else (None, None)
    m["cop_x_abs_max_mm"] = _max(np.abs(cop[after, 0]))
    margin = np.minimum(SOLE_LENGTH / 2 * 1e3 - np.abs(cop[:, 0]), SOLE_WIDTH / 2 * 1e3 - np.abs(cop[:, 1]))
    m["cop_margin_min_mm"] = _min(margin[t >= SETTLE])
    # peaks after MuJoCo's first contact resolution of the soles (SETTLE); its spike is reported apart
    joints = [sl.start for n, sl in s.dof_slices.items() if sl.stop - sl.start == 1]
    settled = t >= SETTLE
    speeds = np.abs(log["v"][:, joints])
    m["joint_speed_peak_rad_s"] = _max(speeds[settled])
    m["joint_speed_peak_active_rad_s"] = _max(np.abs(log["v"][settled][:, list(s.actuated)]))
    m["joint_speed_peak_settling_rad_s"] = _max(speeds[~settled])
    m["tau_peak_Nm"] = _max(np.abs(log["tau"][settled]))
    m["tau_peak_settling_Nm"] = _max(np.abs(log["tau"][~settled]))
    ax = log["hand_x_axis"]
    tilt_h = np.degrees(np.arccos(np.clip(ax @ -setup.plane.n, -1, 1)))
    log["hand_axis_tilt_deg"] = tilt_h
    m["hand_axis_tilt_max_deg"] = _max(tilt_h)  # the ball rolls: its axis turns; the pad stays flat
    m["hand_contacts_min"] = int(np.min(log["hand_contacts"][late])) if np.any(late) else None
    ctrl = setup.controller
    m["eq38_vs_eom_max_Nm"] = max(ctrl.eq38_diffs) if ctrl.eq38_diffs else None


def plot_fig14(run: Run, setup: Setup, out: Path) -> Path:
    """Fig. 14-like panels: hand path (y-z), normal force, path error, CoP, joint speeds, torques."""
    from matplotlib.figure import Figure

    s, log, t = setup.system, run.log, run.t
    fig = Figure(figsize=(13, 7.5), layout="constrained")
    axs = fig.subplots(2, 3)
    scen = run.metrics.get("scenario", "cleaning")
    fig.suptitle(f"{scen} / {run.controller_name}: hand ({setup.hand}) 30 mm down the wall, {F_REF:g} N normal force (MuJoCo)")
    ref = np.array([setup.line.sample(tt)[0] for tt in t])
    ax = axs[0, 0]
    ax.plot(ref[:, 1] * 1e3, ref[:, 2] * 1e3, "k--", lw=1, label="reference")
    ax.plot(log["hand_pos"][:, 1] * 1e3, log["hand_pos"][:, 2] * 1e3, lw=1.2, label="MuJoCo")
    ax.set_xlabel("hand y [mm]")
    ax.set_ylabel("hand z [mm]")
    ax.set_title("hand path in the wall plane")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax = axs[0, 1]
    ax.plot(t, log["hand_force_ref_N"], "k--", lw=1, label="reference")
    ax.plot(t, log["hand_normal_force_N"], lw=1, label="MuJoCo contact")
    ax.plot(t, log["planned_f_n"], lw=1, alpha=0.7, label="controller f_n")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("normal force [N]")
    ax.set_title("hand force on the wall (normal)")
    ax.legend(fontsize=8)
    ax = axs[0, 2]
    ax.plot(t, log["path_error_mm"], lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("path error y-z [mm]")
    ax.set_title("hand path error")
    ax2 = axs[1, 0]
    ax2.plot(t, log["cop_mm"][:, 0], lw=1, label="CoP x")
    ax2.plot(t, log["cop_mm"][:, 1], lw=1, label="CoP y")
    ax2.axhline(-SOLE_LENGTH / 2 * 1e3, color="k", lw=0.8, ls=":", label="sole edge (x)")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("CoP - sole centre [mm]")
    ax2.set_title("foot centre of pressure (MuJoCo)")
    ax2.legend(fontsize=8)
    names = [n for n, sl in s.dof_slices.items() if sl.stop - sl.start == 1]
    joints = [s.dof_slices[n].start for n in names]
    ax = axs[1, 1]
    for n, j in zip(names, joints):
        ax.plot(t, log["v"][:, j], lw=1, label=n)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint speed [rad/s]")
    ax.set_title("joint speeds")
    ax.legend(fontsize=7, ncol=2)
    ax = axs[1, 2]
    for k, n in enumerate(s.actuator_names):
        ax.plot(t, log["tau"][:, k], lw=1, label=n)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint torque [N·m]")
    ax.set_title("joint torques")
    ax.legend(fontsize=7, ncol=2)
    for a in axs.flat:
        a.grid(True, alpha=0.3)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "fig14.png"
    fig.savefig(path, dpi=110)
    return path


def _run(scenario: str, balance: bool, controller: str, duration: float | None, out: Path | None, progress: bool,
         hand: str = "ball", null_damping: float = NULL_DAMPING) -> Run:
    if controller not in CONTROLLERS:
        raise ValueError(f"scenario {scenario!r}: controller must be one of {CONTROLLERS}, got {controller!r}")
    duration = DURATIONS[scenario] if duration is None else duration
    setup = build(controller, balance, hand=hand, null_damping=null_damping)
    probe = _Probe(setup.system, POINT[hand])

    def on_tick(t, state, command, data):
        row = probe(data)
        row["planned_f_n"] = float(command.forces["wall"][0])
        row["planned_foot_moment"] = command.forces["foot"][3:5].copy()
        return row

    run = simulate(setup.system, setup.controller, duration, state=setup.system.keyframe(), on_tick=on_tick,
                   progress=progress, controller_name=controller)
    run.metrics["scenario"] = scenario
    run.metrics.update(setup.metrics)
    _metrics(run, setup)
    if out is not None:
        out = Path(out)
        run.save(out)
        run.plot(out, signals=["q", "v", "tau", "residual", "timing", "closed_form_diff"])
        plot_fig14(run, setup, out)
    return run


def run_cleaning(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                 progress: bool = True, hand: str = "ball", null_damping: float = NULL_DAMPING) -> Run:
    """S7: hand 30 mm down the wall at 5 N, Eq. 37 with the pseudoinverse, the RNS term only damped."""
    return _run("cleaning", False, controller, duration, out, progress, hand, null_damping)


def run_cleaning_balance(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                         progress: bool = True, hand: str = "ball") -> Run:
    """S7 with the RNS w.r.t. the hand used for foot pitch balance (CoP centred by the CoM)."""
    return _run("cleaning-balance", True, controller, duration, out, progress, hand)


def run_sphere_check(duration: float = 0.4, progress: bool = False) -> Run:
    """The robot file as is (hand sphere 0.036 m beyond the U-joint): the same QP, a normal-only contact on the
    sphere centre. Documents why the scenario changes the hand (module doc): the wrist tips over."""
    system = load(ROBOT, partition="endlink")
    plane = wall_plane(system)
    surface = Plane(plane.point + 0.01 * plane.n, plane.n)  # the sphere centre's surface (radius 0.01 m)
    foot = PlanarContact(FOOT, length=SOLE_LENGTH, width=SOLE_WIDTH, mu=FLOOR_MU, name="foot", kd=KD_FOOT)
    wall = SlidingContact("hand", surface, mu=0.0, name="wall", kd=KD_NORMAL)
    stack = ((EndLinkMotion("hand", hand_line(system, "hand"), kp=KP_HAND, kd=KD_HAND, rows=(1, 2), name="hand_yz")
              + ContactForce("wall", force_ramp(), rows=(0,), name="hand_force"))
             / EndLinkMotion(LINK_A, None, kp=0.0, kd=KD_ROLL, rows=(3,), reference="local", name="hand_roll")
             / EndLinkReactionless("endlink", acceleration=NullDamping(NULL_DAMPING), name="null_space_damping"))
    ctrl = Controller(system, stack, contacts=[foot, wall], solver=SOLVER)
    w2 = system.dof_slices["w2"].start
    run = simulate(system, ctrl, duration, progress=progress, controller_name="qp")
    q = np.array([system.joint_positions(x)[w2] for x in run.log["q"]])
    run.metrics["scenario"] = "cleaning-sphere-check"
    run.metrics["w2_excursion_max_rad"] = _max(np.abs(q - q[0]))
    return run


DURATIONS = {"cleaning": 3.0, "cleaning-balance": 3.0}  # s: ramp 0-0.3, line 0.5-2.5, hold 0.5
QUICK_DURATIONS = {"cleaning": 1.0, "cleaning-balance": 1.0}

TARGETS = {
    "cleaning": {
        "path_error_rms_mm": "<= 1 mm (qp)",
        "force_error_rms_N": "<= 0.5 N after 0.5 s (qp)",
        "foot_tilt_max_deg": "reported (foot flat)",
        "joint_speed_peak_rad_s": "reported",
        "tau_peak_Nm": "reported (limit 9)",
    },
    "cleaning-balance": {
        "path_error_rms_mm": "<= 1 mm (qp)",
        "force_error_rms_N": "<= 0.5 N after 0.5 s (qp)",
        "foot_tilt_max_deg": "reported",
        "cop_x_mm": "reported: vs cleaning (CoP centred)",
        "joint_speed_peak_rad_s": "reported",
        "tau_peak_Nm": "reported (limit 9)",
    },
}

SCENARIOS = [
    Scenario("cleaning", ROBOT, CONTROLLERS, run_cleaning, DURATIONS["cleaning"], QUICK_DURATIONS["cleaning"],
             "S7: hand 30 mm down a wall at 5 N, end-link RNS (Eq. 37, pseudoinverse, RNS term damped)",
             TARGETS["cleaning"]),
    Scenario("cleaning-balance", ROBOT, CONTROLLERS, run_cleaning_balance, DURATIONS["cleaning-balance"],
             QUICK_DURATIONS["cleaning-balance"],
             "S7 with the RNS w.r.t. the hand used for foot pitch balance (CoP centred)", TARGETS["cleaning-balance"]),
]
