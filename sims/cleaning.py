"""S7 — a HOAP-2-class humanoid cleaning a vertical wall (Nenchev 2013, Sect. 6.2, Eqs. 33–39, Figs. 13–14).

The robot of ``robots/cleaning.xml`` stands on its free foot (end-link B) and presses its hand (end-link A,
behind a passive U-joint) on a wall while the hand moves 30 mm down at 5 N normal force; MuJoCo judges.
Scenarios ``cleaning`` (Eq. 37's RNS term damped) and ``cleaning-balance`` (that freedom used for foot pitch
balance); controllers ``qp`` (the stack below) and ``closed-form`` (:class:`rnsqp.laws.endlink.Eq37Law`,
free B, its own Eq. 38 torques and Lagrange multipliers). The hand (why a ball), the QP, the closed form,
the timeline and the metric keys: docs/systems/S7-cleaning.md.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from rnsqp.controller import Controller
from rnsqp.laws.endlink import Eq37Law, NullSpaceDamping
from rnsqp.sim.metrics import finite_max
from rnsqp.sim.mujoco_reference_cleaning import free_base_certificates
from rnsqp.sim.probes import contacts_world
from rnsqp.sim.record import Run
from rnsqp.sim.scenario import Scenario, Setup
from rnsqp.sim.variant import model_variant
from rnsqp.system import System, robot_path
from rnsqp.trajectory import MinJerkLine
from rnsqp.tasks.contact import PlanarContact
from rnsqp.tasks.cop_centering import CopCentering
from rnsqp.tasks.endlink import EndLinkMotion
from rnsqp.tasks.endlink_reactionless import EndLinkReactionless
from rnsqp.tasks.force import ContactForce
from rnsqp.tasks.pad_tilt import PadTilt
from rnsqp.tasks.sliding_contact import Plane, SlidingContact
from rnsqp.tasks.sliding_contact_feedforward import FeedforwardSlidingContact

from . import cleaning_report as report

ROBOT = "cleaning"
LINK_A, FOOT = "hand_link", "sole_center"
HANDS = ("ball", "pad")  # the scenario's hands; "sphere": only for run_sphere_check
POINT = {"ball": "ball_center", "pad": "hand", "sphere": "hand"}  # the point that follows the line
CONTACT_FRAME = {"ball": "ball_center", "pad": "pad_center", "sphere": "hand"}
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
BALL_RADIUS = 0.046  # m: the ball geom hand_ball of robots/cleaning.xml (on the U-joint centre)
SPHERE_RADIUS = 0.01  # m: run_sphere_check's hand sphere (_SPHERE_XML)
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


# ---- the model: the robot file's ball hand, or a generated copy with another hand -----------------------
# the hand the robot file had before the ball (radius 0.01 m, centre 0.036 m beyond the U-joint centre, at the
# site "hand"): only for run_sphere_check, which shows why the file's hand is the ball
_SPHERE_XML = ('<geom name="hand_sphere" type="sphere" size="0.01" pos="0.036 0 0" contype="2" conaffinity="2" '
               'condim="3" friction="0.3 0.005 0.0001" solref="0.005 1" rgba="0.9 0.2 0.2 1" />')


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
    """robots/cleaning.xml (the ball), or a generated copy with its ball geom replaced (``pad``, ``sphere``)."""
    if hand == "ball":
        return robot_path(ROBOT)
    hands = {"pad": _pad_xml, "sphere": lambda: _SPHERE_XML}
    if hand not in hands:
        raise ValueError(f"hand must be one of {HANDS}, got {hand!r}")
    return model_variant(robot_path(ROBOT), {"hand_ball": hands[hand]()})


def scenario_system(hand: str = "ball") -> System:
    """The cleaning robot with the scenario's hand: the robot file (ball) or a generated copy (pad)."""
    if hand not in HANDS:
        raise ValueError(f"hand must be one of {HANDS}, got {hand!r}")
    return System(_model_file(hand), partition="endlink", name=f"cleaning-{hand}")


def wall_plane(system: System) -> Plane:
    """The wall face that the robot touches, from the MuJoCo model (box ``wall``): a Plane, normal toward the robot."""
    m = system.mj_model
    gid = m.geom("wall").id
    if m.geom_type[gid] != mujoco.mjtGeom.mjGEOM_BOX:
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


# ---- the controller ---------------------------------------------------------------------------------
def hand_wrenches(contact: SlidingContact, force_ref):
    """The wall's expected force on the robot for the CoP-centring task: F_ref along the contact's force direction."""

    def wrenches(ctx):
        g = contact.geometry(ctx)
        return [(g["p"], force_ref.sample(ctx.t)[0][0] * contact.force_direction(ctx))]

    return wrenches


def build(controller: str = "qp", balance: bool = False, hand: str = "ball", null_damping: float = NULL_DAMPING,
          system: System | None = None, solver: str = SOLVER) -> Setup:
    """System, contacts, stack, closed-form law (``setup.controller.closed_form``), controller and MuJoCo logger
    of ``cleaning`` (or, ``balance``, ``cleaning-balance``); ``setup.context``: (the hand point's line, the wall)."""
    system = system or scenario_system(hand)
    plane = wall_plane(system)
    point, cframe = POINT[hand], CONTACT_FRAME[hand]
    line, ramp = hand_line(system, point), force_ramp()
    foot = PlanarContact(FOOT, length=SOLE_LENGTH, width=SOLE_WIDTH, mu=FLOOR_MU, name="foot", kd=KD_FOOT)
    motion = EndLinkMotion(point, line, kp=KP_HAND, kd=KD_HAND, rows=(1, 2), name="hand_yz")
    force = ContactForce("wall", ramp, rows=(0,), name="hand_force")
    if hand != "pad":  # a ball: the surface of its centre, a normal-only contact
        radius = BALL_RADIUS if hand == "ball" else SPHERE_RADIUS
        surface = Plane(plane.point + radius * plane.n, plane.n)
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
        null = NullSpaceDamping(null_damping)
        last = EndLinkReactionless("endlink", acceleration=null, name="null_space_damping")
    stack = (motion + force) / level2 / last
    law = Eq37Law(system, LINK_A, force, null, foot=foot, hand_contacts=hand_contacts, hand_rows=[motion, level2])
    ctrl = Controller(system, stack, contacts=[foot] + hand_contacts, solver=solver, mode=controller, closed_form=law)
    certs = free_base_certificates(system, "endlink", foot, motion, level2, wall, force, null,
                                   pad=hand_contacts[1] if hand == "pad" else None)
    measure = _measurements(system, point)

    def on_tick(t, state, command, data):
        row = measure(data)
        row["planned_f_n"] = float(command.forces["wall"][0])
        row["planned_foot_moment"] = command.forces["foot"][3:5].copy()
        gap = command.law_torque_gap if controller == "closed-form" else None
        row["eq38_vs_eom_Nm"] = math.nan if gap is None else gap
        return row

    metrics = {"hand": hand, "hand_contact": ("ball of radius 46 mm on the U-joint centre (the robot file's hand; a "
                                              "sphere beyond the U-joint tips the passive wrist over, see "
                                              "docs/systems/S7-cleaning.md)"
                                              if hand == "ball" else "flat pad 50 x 50 mm (generated model copy)"),
               "path_point": point, "force_ref_N": F_REF, "drop_mm": DROP * 1e3, "t_path_s": T_PATH, "mu_wall": MU_WALL,
               "solver": solver, "null_damping_per_s": None if balance else null_damping,
               "stack": [lvl.names for lvl in ctrl.stack.levels], "balance": balance}
    return Setup(system, ctrl, state=system.keyframe(), on_tick=on_tick, metrics=metrics, context=(line, plane),
                 signals=["q", "v", "tau", "residual", "timing", "closed_form_diff"], certificates=certs)


def _measurements(system: System, point: str):
    """``data -> dict``: what MuJoCo says at a tick: the hand point, hand-wall and sole-floor contact forces, CoP."""
    m = system.mj_model
    site = m.site(point).id
    wall = m.geom("wall").id
    floor = m.geom("floor").id
    link = m.body(LINK_A).id
    foot = m.body("foot").id
    hand_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == link and m.geom_contype[g]}
    sole_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == foot and m.geom_contype[g]}

    def measure(data) -> dict:
        _, fh = contacts_world(m, data, hand_geoms, wall)
        pf, ff = contacts_world(m, data, sole_geoms, floor)
        fz = float(ff[:, 2].sum()) if len(ff) else 0.0
        cop = (pf[:, :2] * ff[:, 2:3]).sum(axis=0) / fz if fz > 1e-9 else np.full(2, np.nan)
        return {"hand_pos": data.site_xpos[site].copy(), "hand_force": fh.sum(axis=0) if len(fh) else np.zeros(3),
                "hand_contacts": float(len(fh)), "cop": cop, "floor_force_z": fz,
                "hand_x_axis": data.xmat[link].reshape(3, 3)[:, 0].copy()}

    return measure


def metrics(run: Run, setup: Setup) -> dict:
    """S7's metrics (sims/cleaning_report.py; it adds its derived signals to ``run.log``, saved with it)."""
    line, plane = setup.context
    return report.metrics(run, setup.system, line, plane, force_ramp(), TRANSIENT, T_RAMP, SETTLE,
                          (SOLE_LENGTH, SOLE_WIDTH))


def figures(run: Run, setup: Setup, out: Path) -> None:
    """fig14.png (the Fig.-14-like panels)."""
    report.plot_fig14(run, setup.system, setup.context[0], setup.metrics["hand"], out, F_REF, SOLE_LENGTH)


def _cleaning(controller: str, hand: str = "ball", null_damping: float = NULL_DAMPING) -> Setup:
    """``cleaning``: Eq. 37 with the pseudoinverse, the RNS term damped (``null_damping`` K_N [1/s])."""
    return build(controller, False, hand, null_damping)


def _cleaning_balance(controller: str, hand: str = "ball") -> Setup:
    """``cleaning-balance``: the RNS w.r.t. the hand used for foot pitch balance (CoP centred by the CoM)."""
    return build(controller, True, hand)


def run_sphere_check(duration: float = 0.4, progress: bool = False) -> Run:
    """The robot file with its ball replaced by a hand sphere 0.036 m beyond the U-joint (the file's hand before
    the ball): the same QP, a normal-only contact on the sphere centre. Documents why the robot's hand is the
    ball (docs/systems/S7-cleaning.md): the wrist tips over."""
    system = System(_model_file("sphere"), partition="endlink", name="cleaning-sphere")
    run = build("qp", hand="sphere", system=system).simulate("qp", duration, progress)
    w2 = system.dof_slices["w2"].start
    q = np.array([system.joint_positions(x)[w2] for x in run.log["q"]])
    run.metrics["scenario"] = "cleaning-sphere-check"
    run.metrics["w2_excursion_max_rad"] = finite_max(np.abs(q - q[0]))
    return run


DURATION, QUICK_DURATION = 3.0, 1.0  # s: ramp 0-0.3, line 0.5-2.5, hold 0.5; the targets: jobs/claims.py

SCENARIOS = [
    Scenario("cleaning", ROBOT, CONTROLLERS, DURATION, QUICK_DURATION, _cleaning, metrics, figures,
             "S7: hand 30 mm down a wall at 5 N, end-link RNS (Eq. 37, pseudoinverse, RNS term damped)"),
    Scenario("cleaning-balance", ROBOT, CONTROLLERS, DURATION, QUICK_DURATION, _cleaning_balance, metrics, figures,
             "S7 with the RNS w.r.t. the hand used for foot pitch balance (CoP centred)"),
]
