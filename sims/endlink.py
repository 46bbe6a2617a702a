"""S5 — end-link RNS vs the Operational Space formulation (Nenchev 2013, Sect. 5, Eqs. 31–39, Figs. 9–10).

The planar arm of ``robots/endlink-planar.xml`` (a1 a2 a3 actuated, passive p4 carrying the end-link A,
zero gravity) slides its hand (site ``hand``, the centre of a 1 cm sphere at the end-link's tip) half way
round a cylinder on a semicircle (:class:`rnsqp.trajectory.Arc`) while pressing a wanted normal force
on it. MuJoCo judges. Two scenarios: ``endlink-osf`` (a path well inside the workspace) and
``endlink-osf-near-singular`` (the arm starts stretched to 99.5 % of its reach).

The surface (a generated copy of the model file, :func:`scenario_system`; the arm's bodies, joints,
inertias and its hand sphere are untouched):

* **A cylinder, not the wall.** The arm moves in the x-z plane; the robot file's wall is the plane
  x = 0.711 m, whose trace in that plane is a straight line: a planar arm cannot follow a semicircle on
  it. The wall box is replaced by a fixed cylinder (axis y, solref 0.005 1 as the wall); the hand presses
  on the side that faces the arm, the force normal to the path — the task of Fig. 10.
* **Frictionless** (condim 1, priority 1 so that it rules the sphere's friction 0.5). With friction 0.5
  the hand does not slide: the sphere sits 5 cm from the passive joint, so the end-link can only push
  it along the surface by leaning past the friction angle (atan 0.5 = 27 deg); a controller that ignores
  the end-link's orientation (Fig. 9) never leans it, the contact sticks and the path error grows
  (measured with ``run_endlink(..., mu=0.5)``: 86 mm after 1.5 s of path for qp and osf alike, then qp
  diverges). Every controller's contact model (:class:`tasks.sliding_contact.SlidingContact`, kinetic
  friction model) is given the surface's friction, here zero.

Timeline: the normal force ramps 0 -> ``F_REF`` (minimum jerk) over ``T_RAMP`` with the hand at rest,
the hand sweeps the semicircle in ``T_PATH`` (minimum-jerk timing) and holds for ``T_HOLD``.

Controllers (the same motion/force task, gains and contact model):

* ``qp`` — RNS end-link formulation in the strict-priority QP (Eqs. 33–39, pseudoinverse, no null-space
  motion). Hard: p4's equation of motion, the sliding contact (the hand's normal acceleration keeps it
  on the surface, unilateral normal force). Level 1: :class:`tasks.endlink_rns.EndLinkRNS` (the hand's
  tangential acceleration through Eq. 34, with the base force F_B as the Lagrange multiplier of the fixed
  base) + :class:`tasks.force.ContactForce` (normal force = F_ref, Eq. 35's S-perp part). Level 2:
  :class:`tasks.endlink_reactionless.EndLinkReactionless`, ``P_Am (ddθ - ddθ_a) = 0`` with ddθ_a = 0.
* ``closed-form`` — Eq. 37 with the pseudoinverse (``rnsqp.closed_form.eq37_endlink_acceleration``) and
  the torques of Eq. 38 (``eq38_endlink_torque``) drive MuJoCo; see :class:`Eq37Law`: Eq. 37 needs F_B and
  the whole end-link acceleration dV_A, of which the task fixes only the hand's linear part (orientation
  ignored); F_B (Lagrange multiplier of V_B = 0) and A's angular acceleration are solved so that the
  base stays fixed and p4 takes no torque.
* ``osf`` — operational space (Eqs. 31–32, 35–36, τ_a = 0), :class:`OperationalSpaceController`; p4 is
  unactuated, so the operational-space inertia and Jacobian are those of the actuated joints with p4's
  free motion solved out (they are Eq. 32's M_e and the dynamically consistent J_M# when all joints are
  actuated).

A property of this robot that decides the RNS behaviour: the ground link B is the world body and has no
mass. With A held, joint a1 only moves B, so M_Am's a1 column is zero, the Reaction Null Space w.r.t.
the end-link is span(e_a1) and P_Am = e_a1 e_a1^T: "pseudoinverse, no null-space motion" means
ddθ_a1 = 0. Under the RNS controllers the shoulder stays where it starts and links 2–3 with the passive
end-link do the whole task; the paths are laid out for that sub-arm (:data:`PATHS`), with the links
clear of the cylinder (links do not collide in the model).

Keys (metrics.json, besides the runner's): ``path_error_rms_mm`` / ``_max_mm`` (|p_hand - p_ref(t)|,
MuJoCo's site position, whole run), ``force_error_rms_N`` / ``_max_N`` (MuJoCo's contact force on the hand
sphere — ``mj_contactForce`` rotated to world — along the surface normal, minus the reference),
``joint_speed_peak_rad_s`` and ``joint_excursion_max_rad`` (largest |q(t) - q(0)|) over the actuated
joints; ``a1_excursion_rad`` (the shoulder), ``joint_speed_after_path_rad_s`` (actuated joint speeds once
the hand has stopped: self-motion), the same for the passive joint, ``tau_peak_Nm``, ``reach_max`` (p4's
distance from the shoulder over the reach 1.05 m), ``jacobian_sigma_min_m`` (smallest singular value of
the hand's 2x3 Jacobian of a1–a3: the distance to the kinematic singularity), ``link_clearance_min_mm``,
``endlink_tilt_max_deg`` (end-link vs the surface normal), ``contact_lost_ticks``, ``Lambda_cond_max``
(osf) and ``eq38_vs_eom_max_Nm`` (closed-form). Plots: the runner's time series, ``snapshots.png`` and,
when the qp and osf runs of a scenario are both in ``out/``, ``fig10.png`` (Fig. 10: snapshots side by side).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from rnsqp import closed_form as cf
from rnsqp.controller import Controller
from rnsqp.sim.loop import simulate
from rnsqp.sim.probes import contact_force_world
from rnsqp.sim.record import Run, read_run
from rnsqp.sim.variant import model_variant
from rnsqp.system import State, System, robot_path
from rnsqp.trajectory import Arc, min_jerk
from tasks._endlink_terms import cross, skew
from tasks.endlink_reactionless import EndLinkReactionless
from tasks.endlink_rns import EndLinkRNS
from tasks.force import ContactForce
from tasks.sliding_contact import Cylinder, SlidingContact

from .scenario import Scenario

ROBOT = "endlink-planar"
HAND, SPHERE = "hand", "hand_sphere"
SPHERE_RADIUS = 0.01  # m, the hand sphere of the robot file
AXIS = np.array([0.0, 1.0, 0.0])  # the arm's joint axes; the cylinder's axis
REACH = 0.40 + 0.35 + 0.30  # m, shoulder to p4 with the arm stretched
CONTROLLERS = ("qp", "closed-form", "osf")
F_REF = 5.0  # N, wanted normal force
# friction of the surface (it rules the contact in MuJoCo, priority 1) and of every controller's contact model:
# zero; the module doc says why, run_endlink(..., mu=0.5) shows what friction does
SURFACE_MU = 0.0
SLIP_SPEED = 0.005  # m/s: friction-direction smoothing of the model near rest
KP, KD = 400.0, 40.0  # 1/s^2, 1/s: hand PD along the path (critically damped at 20 rad/s)
KD_NORMAL = 20.0  # 1/s: damping of the normal gap rate (contact constraint; OSF's normal acceleration)
T_RAMP, T_PATH, T_HOLD = 0.5, 3.0, 0.5  # s
# QP backend: the default. This stack's level-1 Hessian has near-null directions (eigenvalues ~1e-9 and ~3e-6
# against ~0.2, from the end-link's small inertia in p4's row), on which proxsuite's preconditioner reports a
# spurious dual infeasibility; rnsqp/backends.py retries such a solve without the preconditioner.
SOLVER = "proxsuite"


@dataclass(frozen=True)
class PathSpec:
    """A semicircle on the side of a cylinder (axis y) that faces the arm.

    ``center`` (x, z) [m] and ``radius`` [m] of the cylinder; the hand centre runs on the circle of radius
    ``radius + SPHERE_RADIUS`` from angle ``psi0`` to ``psi1`` [rad] (x-z plane, angle from +x toward +z).
    ``seed``: joint angles (a1 a2 a3 p4) [rad]: a1 is the start's shoulder angle, the rest starts the inverse
    kinematics (the sign of a3 picks the elbow branch).
    """

    name: str
    center: tuple[float, float]
    radius: float
    psi0: float
    psi1: float
    seed: tuple[float, float, float, float]
    description: str = ""

    @property
    def center3(self) -> np.ndarray:
        return np.array([self.center[0], 0.0, self.center[1]])

    @property
    def hand_radius(self) -> float:
        return self.radius + SPHERE_RADIUS


PATHS = {
    # Both paths were laid out for the sub-arm a2-a3 from a fixed shoulder (the RNS controllers hold a1, see
    # the module doc), with the links clear of the cylinder (links do not collide in the model: a link
    # crossing the cylinder would pass through it unseen; ``link_clearance_min_mm`` reports the margin).
    # inner: link 1 at 60 deg, the cylinder 0.55 m from the elbow at -30 deg; p4 within 54-71 % of the reach,
    # the sub-arm within 68-86 % of its reach
    "inner": PathSpec("inner", (0.6763, 0.0714), 0.05, math.radians(60.0), math.radians(240.0),
                      (-math.pi / 3, 1.2, 1.2, 0.0), "semicircle of radius 6 cm, p4 within 54-71 % of the reach"),
    # near the singularity: link 1 at 20 deg, the arm starts stretched to 99.5 % of its reach (sub-arm 99 %)
    # and the hand sweeps the semicircle inward, to 83-88 % of the reach
    "near-singular": PathSpec("near-singular", (0.9471, 0.2531), 0.05, math.radians(71.51), math.radians(251.51),
                              (-math.radians(20.0), -0.3, -0.3, 0.0),
                              "semicircle of radius 6 cm starting with the arm stretched to 99.5 % of its reach"),
}


# ---- the scenario's model and references ---------------------------------------------------------
@lru_cache(maxsize=None)
def _model_file(center: tuple[float, float], radius: float, mu: float) -> Path:
    """A generated copy of the robot file with the wall replaced by the path's cylinder (friction ``mu``)."""
    # priority 1: the surface's condim and friction rule the sphere-surface contact (MuJoCo otherwise takes the
    # larger of the two geoms'); frictionless: condim 1 (a condim-3 pyramid with mu = 0 is degenerate: its four
    # edges coincide with the normal and the contact then sits at zero penetration, where it flickers on and off)
    condim = 1 if mu == 0 else 3
    geom = (f'<geom name="surface" type="cylinder" size="{radius} 0.2" pos="{center[0]} 0 {center[1]}" zaxis="0 1 0" '
            f'contype="1" conaffinity="1" condim="{condim}" priority="1" friction="{mu} 0 0" solref="0.005 1" '
            'rgba="0.6 0.5 0.4 0.6"/>')
    return model_variant(robot_path(ROBOT), {"wall": geom})


def scenario_system(spec: PathSpec, mu: float | None = None) -> System:
    """The robot with the wall replaced by the path's cylinder (a generated copy of the model file)."""
    return System(_model_file(spec.center, spec.radius, SURFACE_MU if mu is None else float(mu)), partition="endlink",
                  name=ROBOT)


def hand_path(spec: PathSpec) -> Arc:
    """The hand centre's reference: the semicircle, minimum-jerk over [T_RAMP, T_RAMP + T_PATH]."""
    return Arc(spec.center3, spec.hand_radius, [1.0, 0, 0], [0, 0, 1.0], spec.psi0, spec.psi1, T_PATH, t0=T_RAMP)


class ForceRamp:
    """Normal-force reference [N]: minimum-jerk 0 -> F over [0, t_ramp], then constant."""

    def __init__(self, force: float = F_REF, t_ramp: float = T_RAMP):
        self.force, self.t_ramp = force, t_ramp

    def sample(self, t: float):
        s, ds, dds = min_jerk(t / self.t_ramp)
        if not 0.0 <= t <= self.t_ramp:
            ds = dds = 0.0
        return (np.array([self.force * s]), np.array([self.force * ds / self.t_ramp]),
                np.array([self.force * dds / self.t_ramp**2]))


def surface(spec: PathSpec) -> Cylinder:
    """The surface the hand centre slides on: the cylinder grown by the sphere radius."""
    return Cylinder(spec.center3, AXIS, spec.hand_radius)


def initial_state(system: System, spec: PathSpec, tol: float = 1e-12) -> State:
    """At rest, hand centre on the path's start, end-link along the surface normal (pointing at the axis).

    a1 is held at ``spec.seed[0]``; Newton's method on p4's position and the end-link angle solves for
    a2 a3 p4 from the seed (whose a3 sign picks the elbow branch).
    """
    n0 = np.array([math.cos(spec.psi0), 0.0, math.sin(spec.psi0)])
    hand = spec.center3 + spec.hand_radius * n0
    st0 = system.keyframe()
    d0 = system.dynamics(st0.q, st0.v)
    L = np.linalg.norm(d0.frame_placement(HAND).translation - d0.frame_placement("endlink").translation)
    p4 = hand + L * n0
    ang = math.atan2(-n0[2], -n0[0])
    q = np.array(spec.seed, float)
    for _ in range(100):
        d = system.dynamics(q, np.zeros(system.nv))
        M = d.frame_placement("endlink")
        e = np.r_[(p4 - M.translation)[[0, 2]], math.remainder(ang - math.atan2(M.rotation[2, 0], M.rotation[0, 0]), 2 * math.pi)]
        if np.linalg.norm(e) < tol:
            break
        J = d.frame_jacobian("endlink")[[0, 2, 4]][:, 1:]
        J[2] *= -1.0  # the x-z angle turns against the y axis
        q[1:] += np.linalg.solve(J, e)
    else:
        raise RuntimeError(f"path {spec.name!r}: inverse kinematics did not converge (residual {np.linalg.norm(e):.2e})")
    return State(q=q, v=np.zeros(system.nv))


# ---- the RNS controllers --------------------------------------------------------------------------
@dataclass
class RNSSetup:
    system: System
    spec: PathSpec
    contact: SlidingContact
    motion: EndLinkRNS
    force: ContactForce
    null: EndLinkReactionless

    @property
    def stack(self):
        return (self.motion + self.force) / self.null


def rns_setup(system: System, spec: PathSpec, null_space_input=None, path=None, force_ref=None,
              mu: float = SURFACE_MU) -> RNSSetup:
    """Contact, tasks and stack of the RNS end-link controllers for a path."""
    contact = SlidingContact(HAND, surface(spec), mu=mu, slip_speed=SLIP_SPEED, name="hand", kd=KD_NORMAL)

    def tangent(ctx):
        return cross(AXIS, contact.geometry(ctx)["n"])[None, :]

    motion = EndLinkRNS(HAND, hand_path(spec) if path is None else path, tangent, partition="endlink",
                        contacts=[contact], kp=KP, kd=KD, name="hand_path")
    force = ContactForce("hand", ForceRamp() if force_ref is None else force_ref, rows=(0,), name="hand_force")
    null = EndLinkReactionless("endlink", acceleration=null_space_input, name="no_null_space_motion")
    return RNSSetup(system, spec, contact, motion, force, null)


class Eq37Law:
    """Eq. 37 with the pseudoinverse, F_B by the Lagrange-multiplier method, Eqs. 38–39 for the torque.

    Unknowns: A's angular acceleration α (the task leaves the end-link's orientation free) and the base
    force F_B (6). With ``dV_A(α) = [R_A^T ddp - ω x (v + ω x r) + r x α; α]`` (ddp: the hand's wanted
    acceleration: the PD along the path, and along the normal what keeps it on the surface) and F_A the
    modelled contact wrench (normal force = its reference, kinetic friction),

        ddθ(α, F_B) = M_Am^+ (F_A - M_A dV_A + A_T_B^T F_B - C_A - G_A) + P_Am ddθ_a     (Eq. 37)

    must satisfy the fixed base, ``J_rel ddθ + a_A = dV_A`` (6 rows: V_B stays zero), and the passive
    joint, ``[M_Am^T dV_A + M_m ddθ + c_m + g_m - J^T F_B]_p4 = 0`` (the lower part of Eq. 33 with τ_p4 = 0).
    The system is affine in (α, F_B); it is solved in least squares (the planar model's out-of-plane
    components are structurally free and come out zero) and its residual is kept in ``last``.
    ``last`` also holds dV_A, F_B and the torque of Eq. 38 (``eq38_endlink_torque``).
    """

    def __init__(self, setup: RNSSetup):
        self.s = setup
        self.passive = list(setup.system.unactuated)
        self.last: dict = {}

    def wanted_hand_acceleration(self, ctx) -> np.ndarray:
        S = self.s.motion.S(ctx)
        a = self.s.motion.desired_acceleration(ctx)
        n = self.s.contact.geometry(ctx)["n"]
        return S.T @ np.linalg.solve(S @ S.T, S @ a) + n * self.s.contact.normal_acceleration(ctx)

    def __call__(self, ctx) -> np.ndarray:
        tm = self.s.motion.terms(ctx)
        r = tm.point_offset(HAND)
        ddp = self.wanted_hand_acceleration(ctx)
        f_n = float(self.s.force.target.sample(ctx.t)[0][0])
        lam = np.zeros(ctx.layout.nx)
        lam[ctx.layout.force(self.s.contact.name)] = f_n
        F_A = tm.X_T @ tm.JcB_T @ lam
        dd_a = self.s.null.null_space_input(ctx)
        P, Mi = tm.P_Am(), tm.M_Am_pinv
        p = self.passive

        def solve(u):  # (α, F_B) -> (dV_A, ddθ) by Eq. 37
            alpha, F_B = u[:3], u[3:]
            dV_A = tm.endlink_velocity_for_point(r, ddp, alpha)
            ddth = cf.eq37_endlink_acceleration(tm.M_Am, tm.M_A, F_A, dV_A, tm.X_T @ F_B, tm.h_A, np.zeros(6),
                                                ddtheta_a=dd_a if np.any(dd_a) else None, inverse=Mi)
            return dV_A, ddth

        def residual(u):  # fixed base (6 rows) and passive joint (lower part of Eq. 33, τ_p = 0)
            dV_A, ddth = solve(u)
            base = tm.J_rel @ ddth + tm.a_A - dV_A
            lower = tm.M_Am.T @ dV_A + tm.M_m @ ddth + tm.h_m - tm.J_B.T @ u[3:]
            return np.concatenate([base, lower[p]])

        # the residual's linear part, from the same expressions without their constant terms:
        # dV_A = E α, ddθ = M_Am^+ (-M_A E α + A_T_B^T F_B)
        E = np.vstack([skew(r), np.eye(3)])
        D_alpha, D_F = Mi @ (-tm.M_A @ E), Mi @ tm.X_T
        K = np.block([[tm.J_rel @ D_alpha - E, tm.J_rel @ D_F],
                      [(tm.M_Am.T @ E + tm.M_m @ D_alpha)[p], (tm.M_m @ D_F - tm.J_B.T)[p]]])
        u = np.linalg.lstsq(K, -residual(np.zeros(9)), rcond=1e-12)[0]
        u = u + np.linalg.lstsq(K, -residual(u), rcond=1e-12)[0]  # one step of iterative refinement
        dV_A, ddth = solve(u)
        F_B = u[3:]
        tau = cf.eq38_endlink_torque(tm.M_Am, tm.M_m, tm.h_m, np.zeros_like(tm.h_m), tm.J_B, dV_A, ddth, F_B)
        self.last = dict(t=ctx.t, dV_A=dV_A, F_B=F_B, tau=tau, ddtheta=ddth, F_A=F_A, P_Am=P,
                         residual=float(np.linalg.norm(residual(u))))
        return ddth


class ClosedFormController:
    """The closed-form law drives MuJoCo: ddθ of Eq. 37, torques of Eq. 38 (the QP runs beside it)."""

    @property
    def contact_frames(self) -> list[str]:
        """The inner controller's planned contact frames (for the runner's unplanned-contact probe)."""
        return self.ctrl.contact_frames

    def __init__(self, setup: RNSSetup):
        self.law = Eq37Law(setup)
        self.ctrl = Controller(setup.system, setup.stack, contacts=[setup.contact], closed_form=self.law,
                               mode="closed-form", joint_limits=False, solver=SOLVER)
        self.system = setup.system

    def step(self, state):
        cmd = self.ctrl.step(state)
        tau38 = self.law.last["tau"][self.system.actuated]
        cmd.eq38_vs_eom_Nm = float(np.max(np.abs(tau38 - cmd.tau)))  # Eq. 38 vs the engine's actuated rows
        cmd.tau = tau38
        return cmd


# ---- operational space --------------------------------------------------------------------------
@dataclass
class OSFCommand:
    tau: np.ndarray
    ddq: np.ndarray
    solve_time_s: float
    Lambda_cond: float
    residuals: dict = field(default_factory=dict)
    binding: list = field(default_factory=list)
    infeasible: bool = False


class OperationalSpaceController:
    """Khatib's motion/force controller (Eqs. 31–32, 35–36 with τ_a = 0) for the hand.

    Operational space: the hand centre's in-plane position x (world x and z; the planar model's other
    rows are structurally zero). Eq. 35 with S = t t^T (motion along the surface tangent t) and
    S-perp = n n^T:

        F_ref = Λ (S ddx_ref + dS/dt V) + μ + p + S-perp F_c,ref

    where ``Λ (S ddx_ref + dS/dt V)`` is written as Λ ddx* with ddx* = t (t . a_PD) + n a_n (a_n: the normal
    acceleration that keeps the hand on the surface, = dS/dt V on the circle, plus the gap-rate damping),
    μ + p = Λ (J M^-1 h - dJ/dt dq) and the contact term is the modelled contact force's reaction,
    ``-Λ J M^-1 J^T f_c`` with ``f_c = (n + mu t_f) F_ref`` (= -f_c for all joints actuated: the commanded
    force on the surface, plus the kinetic friction's compensation). Joint torques ``τ = J*^T F_ref``.

    The passive joint p4 takes no torque, so J and Λ are those of the actuated joints with p4's free
    motion solved out: ``J* = J M^-1 S^T Φ^-1``, ``Φ = S M^-1 S^T``, ``Λ = (J* Φ J*^T)^-1``. With S = I they are
    the manipulator Jacobian and Eq. 32's M_e, and J*^T Λ = (J_M#)^T ... i.e. the dynamically consistent
    inverse (Khatib 1995; the underactuated form of Sentis and Khatib). No null-space torque (τ_a = 0).
    """

    def __init__(self, system: System, spec: PathSpec, path=None, force_ref=None, mu: float = SURFACE_MU):
        self.system, self.spec, self.mu = system, spec, mu
        self.path = hand_path(spec) if path is None else path
        self.force_ref = ForceRamp() if force_ref is None else force_ref
        self.surface = surface(spec)
        self.rows = [0, 2]  # in-plane rows of the hand's linear Jacobian (y is structurally zero)
        self.S = system.S

    def step(self, state: State) -> OSFCommand:
        t0 = time.perf_counter()
        sys_ = self.system
        dyn = sys_.dynamics(state.q, state.v)
        M, h = dyn.M, dyn.h
        J3 = dyn.frame_jacobian(HAND)[:3]
        drift3 = dyn.frame_drift(HAND)[:3]
        p = dyn.frame_placement(HAND).translation
        dp = J3 @ state.v
        n3 = self.surface.normal(p)
        t3 = cross(AXIS, n3)
        v_t = dp - (n3 @ dp) * n3
        f_c3 = (n3 - self.mu * v_t / np.sqrt(v_t @ v_t + SLIP_SPEED**2)) * float(self.force_ref.sample(state.t)[0][0])
        pr, vr, ar = self.path.sample(state.t)
        a_pd = ar + KD * (vr - dp) + KP * (pr - p)
        a_n = -float(dp @ self.surface.hessian(p) @ dp) - KD_NORMAL * float(n3 @ dp)
        ddx = (t3 * (t3 @ a_pd) + n3 * a_n)[self.rows]
        J, drift, f_c = J3[self.rows], drift3[self.rows], f_c3[self.rows]
        Minv = np.linalg.inv(M)
        Phi = self.S @ Minv @ self.S.T
        Jstar = J @ Minv @ self.S.T @ np.linalg.inv(Phi)
        Lam = np.linalg.inv(Jstar @ Phi @ Jstar.T)
        F = Lam @ (ddx - drift + J @ Minv @ (h - J.T @ f_c))
        tau = Jstar.T @ F
        ddq = Minv @ (self.S.T @ tau + J.T @ f_c - h)
        return OSFCommand(tau=tau, ddq=ddq, solve_time_s=time.perf_counter() - t0, Lambda_cond=float(np.linalg.cond(Lam)))


# ---- runs -----------------------------------------------------------------------------------------
def make_controller(system: System, spec: PathSpec, controller: str, mu: float = SURFACE_MU):
    """(controller, closed-form law or None) by name; ``mu``: the friction of the contact model."""
    if controller == "osf":
        return OperationalSpaceController(system, spec, mu=mu), None
    setup = rns_setup(system, spec, mu=mu)
    if controller == "closed-form":
        c = ClosedFormController(setup)
        return c, c.law
    law = Eq37Law(setup)
    return Controller(system, setup.stack, contacts=[setup.contact], closed_form=law, joint_limits=False, solver=SOLVER), law


def _hand_geom(system: System) -> int:
    gid = mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_GEOM, SPHERE)
    if gid < 0:
        raise KeyError(f"robot {system.name!r} has no geom {SPHERE!r}")
    return gid


def segment_clearance(a: np.ndarray, b: np.ndarray, c: np.ndarray, radius: float) -> float:
    """Distance [m] from the segment a-b (x, z) to the disk of the given radius about c (negative: it crosses)."""
    ab = b - a
    s = float(np.clip((c - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(a + s * ab - c)) - radius


LINK_RADII = (0.025, 0.022, 0.02)  # m, the capsule radii of links 1-3 in the robot file


def _logger(system: System, spec: PathSpec, path: Arc, force_ref: ForceRamp):
    sid = mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_SITE, HAND)
    bid = mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_BODY, "endlink")
    chain = [mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_BODY, b) for b in ("link1", "link2", "link3", "endlink")]
    c2 = np.asarray(spec.center, float)
    gid = _hand_geom(system)
    surf = surface(spec)

    def on_tick(t, state, command, data):
        p = data.site_xpos[sid].copy()
        f = contact_force_world(system.mj_model, data, gid)
        n = surf.normal(p)
        dyn = system.dynamics(state.q, state.v)
        sv = np.linalg.svd(dyn.frame_jacobian(HAND)[[0, 2]][:, list(system.actuated)], compute_uv=False)
        R = data.xmat[bid].reshape(3, 3)
        tilt = math.degrees(math.atan2(np.linalg.norm(cross(R[:, 0], -n)), float(R[:, 0] @ -n)))
        pts = [data.xpos[b][[0, 2]] for b in chain]  # shoulder, elbow, wrist, p4
        clear = min(segment_clearance(pts[i], pts[i + 1], c2, spec.radius) - LINK_RADII[i] for i in range(3))
        out = {
            "link_clearance_mm": 1e3 * clear,
            "hand_pos": p, "hand_ref": path.sample(t)[0], "contact_force": f, "normal_force": float(n @ f),
            "normal_force_ref": float(force_ref.sample(t)[0][0]), "gap_mm": 1e3 * surf.gap(p),
            "jacobian_sigma_min": float(sv[-1]), "p4_reach": float(np.linalg.norm(data.xpos[bid])) / REACH,
            "endlink_tilt_deg": tilt,
        }
        if hasattr(command, "eq38_vs_eom_Nm"):
            out["eq38_vs_eom_Nm"] = command.eq38_vs_eom_Nm
        if hasattr(command, "Lambda_cond"):
            out["Lambda_cond"] = command.Lambda_cond
        return out

    return on_tick


def _metrics(run: Run, system: System) -> dict:
    lg = run.log
    act, pas = list(system.actuated), list(system.unactuated)
    err = np.linalg.norm(lg["hand_pos"] - lg["hand_ref"], axis=1)
    ferr = lg["normal_force"] - lg["normal_force_ref"]
    qd = np.array([system.joint_positions(q) for q in lg["q"]])
    dq = qd - qd[0]
    m = {
        "path_error_rms_mm": 1e3 * float(np.sqrt(np.mean(err**2))),
        "path_error_max_mm": 1e3 * float(np.max(err)),
        "force_error_rms_N": float(np.sqrt(np.mean(ferr**2))),
        "force_error_max_N": float(np.max(np.abs(ferr))),
        "joint_speed_peak_rad_s": float(np.max(np.abs(lg["v"][:, act]))),
        "joint_excursion_max_rad": float(np.max(np.abs(dq[:, act]))),
        "passive_speed_peak_rad_s": float(np.max(np.abs(lg["v"][:, pas]))),
        "passive_excursion_max_rad": float(np.max(np.abs(dq[:, pas]))),
        "tau_peak_Nm": float(np.max(np.abs(lg["tau"]))),
        "reach_max": float(np.max(lg["p4_reach"])),
        "jacobian_sigma_min_m": float(np.min(lg["jacobian_sigma_min"])),
        "endlink_tilt_max_deg": float(np.max(lg["endlink_tilt_deg"])),
        "contact_lost_ticks": int(np.sum((lg["normal_force"] <= 0.0) & (lg["normal_force_ref"] > 0.0))),
        "link_clearance_min_mm": float(np.min(lg["link_clearance_mm"])),
        "a1_excursion_rad": float(np.max(np.abs(dq[:, act[0]]))),
    }
    after = run.t >= T_RAMP + T_PATH + 0.1  # the hand is at rest on the path's end: what still moves is self-motion
    m["joint_speed_after_path_rad_s"] = float(np.max(np.abs(lg["v"][after][:, act]))) if np.any(after) else None
    if "eq38_vs_eom_Nm" in lg:
        m["eq38_vs_eom_max_Nm"] = float(np.nanmax(lg["eq38_vs_eom_Nm"]))
    if "Lambda_cond" in lg:
        m["Lambda_cond_max"] = float(np.nanmax(lg["Lambda_cond"]))
    return m


def run_endlink(scenario: str, path_name: str, controller: str = "qp", duration: float | None = None,
                out: Path | None = None, progress: bool = True, mu: float | None = None) -> Run:
    if controller not in CONTROLLERS:
        raise ValueError(f"scenario {scenario!r}: controller must be one of {CONTROLLERS}, got {controller!r}")
    spec = PATHS[path_name]
    duration = DURATIONS.get(scenario, T_RAMP + T_PATH + T_HOLD) if duration is None else duration
    mu = SURFACE_MU if mu is None else float(mu)
    system = scenario_system(spec, mu)
    state = initial_state(system, spec)
    ctrl, _ = make_controller(system, spec, controller, mu)
    run = simulate(system, ctrl, duration, state=state, on_tick=_logger(system, spec, hand_path(spec), ForceRamp()),
                   progress=progress, controller_name=controller)
    run.metrics["scenario"] = scenario
    run.metrics.update(_metrics(run, system))
    run.metrics.update({"path": path_name, "path_description": spec.description, "force_ref_N": F_REF, "mu": mu,
                        "kp_per_s2": KP, "kd_per_s": KD, "surface": f"cylinder r={spec.radius} m at (x, z)={spec.center}"
                        " replacing the robot file's wall (see sims/endlink.py)"})
    if out is not None:
        out = Path(out)
        run.save(out)
        run.plot(out)
        write_figures(run, out, spec)
    return run


# ---- plots ---------------------------------------------------------------------------------------
def arm_points(system: System, q: np.ndarray) -> np.ndarray:
    """(x, z) of shoulder, elbow, wrist, p4 and hand at q."""
    d = system.dynamics(q, np.zeros(system.nv))
    names = ["link1", "link2", "link3", "endlink", HAND]
    return np.array([d.frame_placement(nm).translation[[0, 2]] for nm in names])


@dataclass
class Trace:
    """What a snapshot panel needs from a run (a Run or a saved log.npz + metrics.json)."""

    label: str
    t: np.ndarray
    q: np.ndarray
    hand: np.ndarray
    metrics: dict

    @classmethod
    def of(cls, run: Run) -> "Trace":
        return cls(run.controller_name, run.t, run.log["q"], run.log["hand_pos"], run.metrics)

    @classmethod
    def load(cls, folder: Path) -> "Trace | None":
        saved = read_run(folder, ("t", "q", "hand_pos"))
        return None if saved is None else cls(saved.controller_name, saved.t, saved.log["q"], saved.log["hand_pos"],
                                              saved.metrics)


def plot_snapshots(traces: list[Trace], path: Path, spec: PathSpec, system: System, times: int = 7) -> Path:
    """Fig.-10-like snapshots: the arm's stick figure at several times along the path, one panel per run.

    Blue arrows: the wanted hand velocity (direction) at the reference point; red: the wanted force the hand
    presses on the surface (direction), at the contact.
    """
    from matplotlib import cm
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    pts_all = [arm_points(system, tr.q[j]) for tr in traces for j in (0, len(tr.t) - 1)]
    lo = np.min([p.min(axis=0) for p in pts_all] + [np.asarray(spec.center) - spec.radius, np.zeros(2)], axis=0) - 0.05
    hi = np.max([p.max(axis=0) for p in pts_all] + [np.asarray(spec.center) + spec.radius], axis=0) + 0.05
    width = 4.6
    height = max(2.5, width * (hi[1] - lo[1]) / (hi[0] - lo[0])) + 1.6
    fig = Figure(figsize=(width * len(traces), height), layout="constrained")
    ref = hand_path(spec)
    c = np.asarray(spec.center, float)
    pr = np.array([ref.sample(t)[0][[0, 2]] for t in np.linspace(T_RAMP, T_RAMP + T_PATH, 100)])
    for k, tr in enumerate(traces):
        ax = fig.add_subplot(1, len(traces), k + 1)
        ax.add_patch(Circle(tuple(c), spec.radius, facecolor="0.85", edgecolor="0.4", zorder=0, label="surface"))
        ax.plot(pr[:, 0], pr[:, 1], "k--", lw=0.8, label="hand reference")
        ax.plot(tr.hand[:, 0], tr.hand[:, 2], color="tab:green", lw=1.0, label="hand (MuJoCo)")
        for i, t in enumerate(np.linspace(T_RAMP, min(tr.t[-1], T_RAMP + T_PATH), times)):
            j = int(np.argmin(np.abs(tr.t - t)))
            pts = arm_points(system, tr.q[j])
            ax.plot(pts[:, 0], pts[:, 1], "-o", color=cm.viridis(i / max(times - 1, 1)), ms=3, lw=2,
                    label=f"t = {tr.t[j]:.2f} s")
            p, v, _ = ref.sample(tr.t[j])
            if np.linalg.norm(v) > 1e-6:
                d = 0.04 * v[[0, 2]] / np.linalg.norm(v)
                ax.arrow(p[0], p[2], d[0], d[1], color="tab:blue", width=0.0015, head_width=0.008, zorder=5)
            n = (pts[-1] - c) / np.linalg.norm(pts[-1] - c)
            q0 = pts[-1] - SPHERE_RADIUS * n
            ax.arrow(q0[0], q0[1], -0.025 * n[0], -0.025 * n[1], color="tab:red", width=0.0015, head_width=0.008, zorder=5)
        ax.plot([0], [0], "ks", ms=7, label="shoulder (fixed base)")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        m = tr.metrics
        ax.set_title(f"{m.get('scenario')} / {tr.label}: joint speed peak {m.get('joint_speed_peak_rad_s', float('nan')):.2f} "
                     f"rad/s,\nexcursion {m.get('joint_excursion_max_rad', float('nan')):.2f} rad, "
                     f"shoulder a1 moved {m.get('a1_excursion_rad', float('nan')):.3f} rad", fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=6, fontsize=6)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def write_figures(run: Run, out: Path, spec: PathSpec) -> list[Path]:
    """snapshots.png of this run, and fig10.png (qp beside osf) when the sibling run's folder exists.

    ``rnsqp run NAME --controller C`` writes to out/NAME-C; with out/NAME-qp and out/NAME-osf both present
    the comparison of Fig. 10 is drawn into each of them.
    """
    out = Path(out)
    paths = [plot_snapshots([Trace.of(run)], out / "snapshots.png", spec, run.system)]
    scenario = run.metrics.get("scenario")
    if run.controller_name in ("qp", "osf") and out.name == f"{scenario}-{run.controller_name}":
        other = "osf" if run.controller_name == "qp" else "qp"
        sib = Trace.load(out.parent / f"{scenario}-{other}")
        if sib is not None and sib.metrics.get("duration_s") == run.metrics.get("duration_s"):
            pair = [Trace.of(run), sib] if run.controller_name == "qp" else [sib, Trace.of(run)]
            for folder in (out, out.parent / f"{scenario}-{other}"):
                paths.append(plot_snapshots(pair, folder / "fig10.png", spec, run.system))
    return paths


def run_endlink_osf(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                    progress: bool = True) -> Run:
    """S5, inner path: semicircle + 5 N normal force, RNS end-link (qp, closed-form) vs operational space (osf)."""
    return run_endlink("endlink-osf", "inner", controller, duration, out, progress)


def run_endlink_osf_near_singular(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                                  progress: bool = True) -> Run:
    """S5, the same task on a path that starts with the arm stretched to 98 % of its reach."""
    return run_endlink("endlink-osf-near-singular", "near-singular", controller, duration, out, progress)


DURATIONS = {"endlink-osf": T_RAMP + T_PATH + T_HOLD, "endlink-osf-near-singular": T_RAMP + T_PATH + T_HOLD}
QUICK_DURATIONS = {"endlink-osf": 1.5, "endlink-osf-near-singular": 1.5}
_KEYS_REPORTED = {
    "joint_speed_peak_rad_s": "reported (qp vs osf)",
    "joint_excursion_max_rad": "reported (qp vs osf)",
    "a1_excursion_rad": "reported: the shoulder's motion (qp holds it, see module doc)",
    "joint_speed_after_path_rad_s": "reported: self-motion left when the hand has stopped",
}
TARGETS = {
    "endlink-osf": {
        "path_error_rms_mm": "<= 1 mm (qp)",
        "force_error_rms_N": "<= 0.5 N (qp)",
        **_KEYS_REPORTED,
    },
    "endlink-osf-near-singular": {
        "path_error_rms_mm": "reported",
        "force_error_rms_N": "reported",
        "jacobian_sigma_min_m": "reported: distance to the singularity",
        **_KEYS_REPORTED,
    },
}

SCENARIOS = [
    Scenario("endlink-osf", ROBOT, CONTROLLERS, run_endlink_osf, DURATIONS["endlink-osf"], QUICK_DURATIONS["endlink-osf"],
             "S5: planar arm, hand slides a semicircle round a cylinder pressing 5 N; RNS end-link (Eqs. 33-39) vs "
             "operational space (Eqs. 31-36)", TARGETS["endlink-osf"]),
    Scenario("endlink-osf-near-singular", ROBOT, CONTROLLERS, run_endlink_osf_near_singular,
             DURATIONS["endlink-osf-near-singular"], QUICK_DURATIONS["endlink-osf-near-singular"],
             "S5: the same task starting with the arm stretched to 99.5 % of its reach", TARGETS["endlink-osf-near-singular"]),
]
