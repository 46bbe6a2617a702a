"""S5 — end-link RNS vs the Operational Space formulation (Nenchev 2013, Sect. 5, Eqs. 31–39, Figs. 9–10).

The planar arm of ``robots/endlink-planar.xml`` (passive p4 carrying the end-link A, zero gravity) slides its
hand half way round a cylinder while pressing 5 N on it; MuJoCo judges. Scenarios ``endlink-osf`` and
``endlink-osf-near-singular``; controllers ``qp`` (the RNS end-link stack), ``closed-form`` (Eq. 37/38,
:class:`rnsqp.laws.endlink.Eq37Law`) and ``osf`` (:class:`rnsqp.laws.osc.OperationalSpaceController`).
The surface, the timeline, the controllers, the measurements and the metric keys: docs/systems/S5-endlink.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from rnsqp.controller import Controller
from rnsqp.endlink import cross
from rnsqp.laws.endlink import Eq37Law
from rnsqp.laws.osc import OperationalSpaceController
from rnsqp.sim.mujoco_reference import ReferenceCertificate
from rnsqp.sim.mujoco_reference_contact import MujocoEndLinkPoint
from rnsqp.sim.probes import contact_force_world
from rnsqp.sim.record import Run
from rnsqp.sim.scenario import Scenario, Setup
from rnsqp.sim.variant import model_variant
from rnsqp.system import State, System, robot_path
from rnsqp.trajectory import Arc, MinJerkLine
from rnsqp.tasks.endlink_reactionless import EndLinkReactionless
from rnsqp.tasks.endlink_rns import EndLinkRNS
from rnsqp.tasks.force import ContactForce
from rnsqp.tasks.sliding_contact import Cylinder, SlidingContact

from . import endlink_report as report
from .endlink_report import segment_clearance

ROBOT = "endlink-planar"
HAND, SPHERE, LINK_A = "hand", "hand_sphere", "endlink"
SPHERE_RADIUS = 0.01  # m, the hand sphere of the robot file
AXIS = np.array([0.0, 1.0, 0.0])  # the arm's joint axes; the cylinder's axis
REACH = 0.40 + 0.35 + 0.30  # m, shoulder to p4 with the arm stretched
CONTROLLERS = ("qp", "closed-form", "osf")
F_REF = 5.0  # N, wanted normal force
# friction of the surface (it rules the contact in MuJoCo, priority 1) and of every controller's contact model:
# zero; docs/systems/S5-endlink.md says why, the scenario parameter mu (e.g. 0.5) shows what friction does
SURFACE_MU = 0.0
SLIP_SPEED = 0.005  # m/s: friction-direction smoothing of the model near rest
KP, KD = 400.0, 40.0  # 1/s^2, 1/s: hand PD along the path (critically damped at 20 rad/s)
KD_NORMAL = 20.0  # 1/s: damping of the normal gap rate (contact constraint; OSF's normal acceleration)
T_RAMP, T_PATH, T_HOLD = 0.5, 3.0, 0.5  # s
SOLVER = "proxsuite"  # the QP backend (its near-null level-1 Hessian: docs/systems/S5-endlink.md)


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
    # laid out for the sub-arm a2-a3 from a fixed shoulder, links clear of the cylinder (docs/systems/S5-endlink.md)
    "inner": PathSpec("inner", (0.6763, 0.0714), 0.05, math.radians(60.0), math.radians(240.0),
                      (-math.pi / 3, 1.2, 1.2, 0.0), "semicircle of radius 6 cm, p4 within 54-71 % of the reach"),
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


ARRIVE_SHIFT = 0.004  # m: endlink-osf-singular-end's cylinder moved out, so the hand stops with p4 at 99.91 % of the reach


def arriving(base: PathSpec, shift: float) -> PathSpec:
    """``base`` run backward, its cylinder moved out by ``shift`` [m] along p4's direction at base's start: the
    hand comes to rest where ``base`` starts (the stretched arm). Fig. 10's effect shows when the path ends in
    the singular region, not when it leaves it (docs/systems/S5-endlink.md)."""
    system = scenario_system(base)
    st = initial_state(system, base)
    p4 = system.dynamics(st.q, st.v).frame_placement(LINK_A).translation[[0, 2]]
    c = np.asarray(base.center) + shift * p4 / np.linalg.norm(p4)
    return dataclasses.replace(base, name=f"{base.name} backward, +{shift * 1e3:g} mm", center=(float(c[0]), float(c[1])),
                               psi0=base.psi1, psi1=base.psi0,
                               description=f"{base.name} semicircle run backward, ending with p4 near full reach")


def path_spec(name: str) -> PathSpec:
    """A path of :data:`PATHS` by name, or ``"singular-end"``: the near-singular one arriving (:func:`arriving`)."""
    if name == "singular-end":
        return arriving(PATHS["near-singular"], ARRIVE_SHIFT)
    return PATHS[name]


def scenario_system(spec: PathSpec, mu: float | None = None) -> System:
    """The robot with the wall replaced by the path's cylinder (a generated copy of the model file)."""
    return System(_model_file(spec.center, spec.radius, SURFACE_MU if mu is None else float(mu)), partition="endlink",
                  name=ROBOT)


def hand_path(spec: PathSpec) -> Arc:
    """The hand centre's reference: the semicircle, minimum-jerk over [T_RAMP, T_RAMP + T_PATH]."""
    return Arc(spec.center3, spec.hand_radius, [1.0, 0, 0], [0, 0, 1.0], spec.psi0, spec.psi1, T_PATH, t0=T_RAMP)


def force_ramp() -> MinJerkLine:
    """Normal-force reference [N] (1-vector): minimum jerk 0 -> F_REF over [0, T_RAMP], then constant."""
    return MinJerkLine([0.0], [F_REF], T_RAMP)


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


# ---- the controllers ------------------------------------------------------------------------------
def make_controller(system: System, spec: PathSpec | None, controller: str, mu: float = SURFACE_MU, null_space_input=None,
                    *, path=None, surf=None, damping: float = 0.0,
                    damping_zone: float | None = None):
    """(controller, closed-form law or None) by name; ``mu``: the friction of the contact model.

    The RNS controllers (``qp``, ``closed-form``) share one stack, ``(hand path + normal force) / no null-space
    motion`` (``null_space_input``: ddθ_a of the lower level, default zero); its tasks are the law's
    ``point``, ``force``, ``null`` and ``contact``. ``path`` (``sample(t) -> (p, v, a)``, the hand centre [m])
    and ``surf`` (e.g. a :class:`~rnsqp.tasks.sliding_contact.Plane` grown by the sphere radius) replace the
    spec's semicircle and cylinder (tests/test_singularities_endlink.py: a path through the singularity).
    ``damping``, ``damping_zone`` [m]: the hand task's damped least squares
    (:class:`~rnsqp.tasks.endlink_rns.EndLinkRNS`; 0: exact rows, the scenarios' setting; OSF has none).
    """
    path = hand_path(spec) if path is None else path
    surf = surface(spec) if surf is None else surf
    if controller == "osf":
        return OperationalSpaceController(system, HAND, path, force_ramp(), surf, AXIS, kp=KP, kd=KD,
                                          kd_normal=KD_NORMAL, mu=mu, slip_speed=SLIP_SPEED, rows=(0, 2)), None
    contact = SlidingContact(HAND, surf, mu=mu, slip_speed=SLIP_SPEED, name="hand", kd=KD_NORMAL)

    def tangent(ctx):
        return cross(AXIS, contact.geometry(ctx)["n"])[None, :]

    motion = EndLinkRNS(HAND, path, tangent, partition="endlink", contacts=[contact], kp=KP, kd=KD,
                        name="hand_path", damping=damping, damping_zone=damping_zone)
    force = ContactForce("hand", force_ramp(), rows=(0,), name="hand_force")
    null = EndLinkReactionless("endlink", acceleration=null_space_input, name="no_null_space_motion")
    law = Eq37Law(system, LINK_A, force, null, point=motion, contact=contact)
    return Controller(system, (motion + force) / null, contacts=[contact], closed_form=law, mode=controller,
                      joint_limits=False, solver=SOLVER), law


def hand_geom(system: System) -> int:
    """MuJoCo id of the hand sphere's geom (MuJoCo's KeyError names it if the model has none)."""
    return system.mj_model.geom(SPHERE).id


LINK_RADII = (0.025, 0.022, 0.02)  # m, the capsule radii of links 1-3 in the robot file


def tick_logger(system: System, spec: PathSpec, path: Arc, force_ref: MinJerkLine):
    """An S5 run's on_tick: MuJoCo's hand, contact force, surface gap, link clearance, sigma_min, p4's reach."""
    sid = system.mj_model.site(HAND).id
    bid = system.mj_model.body("endlink").id
    chain = [system.mj_model.body(b).id for b in ("link1", "link2", "link3", "endlink")]
    c2 = np.asarray(spec.center, float)
    gid = hand_geom(system)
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
        if getattr(command, "law_torque_gap", None) is not None:  # Eq. 38 vs the engine's actuated rows
            out["eq38_vs_eom_Nm"] = command.law_torque_gap
        if hasattr(command, "Lambda_cond"):
            out["Lambda_cond"] = command.Lambda_cond
        return out

    return on_tick


# ---- the scenarios: build, metrics, figures -----------------------------------------------------------
def _builder(path_name: str):
    """The build function of the scenario on path ``path_name`` (``mu``: the surface's friction, default 0)."""
    def build(controller: str, mu: float = SURFACE_MU) -> Setup:
        spec, mu = path_spec(path_name), float(mu)
        system = scenario_system(spec, mu)
        ctrl, _ = make_controller(system, spec, controller, mu)
        # the independent certificate (Eq. 37 from MuJoCo's matrices; frictionless only): the RNS controllers
        certificates = [ReferenceCertificate(MujocoEndLinkPoint(
            system, HAND, LINK_A, ["p4"], 3, hand_path(spec), force_ramp(), spec.center3, AXIS, spec.hand_radius,
            KP, KD, KD_NORMAL))] if controller != "osf" and mu == 0.0 else []
        return Setup(system, ctrl, state=initial_state(system, spec), certificates=certificates,
                     on_tick=tick_logger(system, spec, hand_path(spec), force_ramp()), context=spec,
                     metrics={"path": path_name, "path_description": spec.description, "force_ref_N": F_REF, "mu": mu,
                              "kp_per_s2": KP, "kd_per_s": KD, "surface": f"cylinder r={spec.radius} m at (x, z)="
                              f"{spec.center} replacing the robot file's wall (see sims/endlink.py)"})

    return build


def metrics(run: Run, setup: Setup) -> dict:
    """S5's metrics (sims/endlink_report.py); self-motion is what still moves 0.1 s after the path's end."""
    return report.metrics(run, setup.system, T_RAMP + T_PATH + 0.1)


def figures(run: Run, setup: Setup, out: Path) -> None:
    """snapshots.png, and fig10.png (qp beside osf) when the sibling run's folder exists."""
    spec = setup.context
    report.write_figures(run, out, lambda runs, path: report.plot_snapshots(
        runs, path, spec, setup.system, hand_path(spec), (T_RAMP, T_RAMP + T_PATH),
        ["link1", "link2", "link3", LINK_A, HAND], SPHERE_RADIUS))


DURATION = T_RAMP + T_PATH + T_HOLD  # s
QUICK_DURATION = 1.5  # s; the targets and reported metrics: jobs/claims.py
SCENARIOS = [
    Scenario("endlink-osf", ROBOT, CONTROLLERS, DURATION, QUICK_DURATION, _builder("inner"), metrics, figures,
             "S5: planar arm, hand slides a semicircle round a cylinder pressing 5 N; RNS end-link (Eqs. 33-39) vs "
             "operational space (Eqs. 31-36)"),
    Scenario("endlink-osf-near-singular", ROBOT, CONTROLLERS, DURATION, QUICK_DURATION, _builder("near-singular"),
             metrics, figures, "S5: the same task starting with the arm stretched to 99.5 % of its reach"),
    Scenario("endlink-osf-singular-end", ROBOT, CONTROLLERS, DURATION, QUICK_DURATION, _builder("singular-end"),
             metrics, figures, "S5: the near-singular semicircle run backward, the hand coming to rest with the arm "
             "stretched (p4 at 99.91 % of its reach): Fig. 10's setting"),
]
