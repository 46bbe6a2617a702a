"""``talos-balance`` and ``talos-standing``: the RNS balance of S6 on the real humanoid (Talos), in MuJoCo.

Talos (example-robot-data's talos_reduced, 90.3 kg, 32 motors) stands at ``half_sitting`` on MuJoCo's floor on
its URDF foot meshes (nothing welded), physics and controller at 1 kHz. Partition ``support`` (the feet + floor
are the unfixed base; rows: the centroidal angular momentum); stack ``qp``: ImposedForceFeedback(support,
:class:`~rnsqp.laws.balance.SupportBalance`) / CenterOfMass(rest + lean) / right hand / posture, plus a joint
damping (:class:`~rnsqp.hooks.JointImpedance`); ``none``: a stiff posture plus a joint impedance. Design,
measurements (why the joint impedance) and definitions: docs/systems/S6-balance.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import mujoco
import numpy as np

import rnsqp
from rnsqp.controller import Controller
from rnsqp.hooks import JointImpedance
from rnsqp.laws.balance import LeanTarget, SupportBalance
from rnsqp.sim.bisection import PushTrials
from rnsqp.sim.disturbance import Disturbance, turned_about_vertical
from rnsqp.sim.loop import settled_state as settled, simulate
from rnsqp.sim.metrics import finite_or_none
from rnsqp.sim.mujoco_reference_talos import support_certificates
from rnsqp.sim.probes import contact_friction, flat_sole_rectangle
from rnsqp.sim.record import Run
from rnsqp.sim.scenario import Scenario, Setup
from rnsqp.system import State, System
from rnsqp.tasks import CenterOfMass, EndLinkMotion, ImposedForceFeedback, PlanarContact, Posture

from .balance import GIVE_UP_DEG, PUSH_DURATION, PUSH_RAMP, PUSH_T0, SETTLE_S, TILT_LIMIT_DEG, full_duration, push_profile
from .balance_monitors import MeshFootMonitor

CONTROLLERS = ("qp", "none")
ROBOT = "talos"
SOLES = ("left_sole_link", "right_sole_link")  # sole frames (bodies in MuJoCo: fixed links are kept)
FEET = ("leg_left_6_link", "leg_right_6_link")  # the bodies whose collision meshes touch the floor
HAND = "gripper_right_base_link"
LIMIT_HORIZON = 0.02  # s: the joint-limit rows look this far ahead, not one period (docs/systems/S6-balance.md)

PUSH_BODY = "torso_2_link"
PUSH_DIR = (1.0, 0.0, 0.0)  # on the back, forwards
DT = 1e-3  # s, physics timestep (the URDF import's default is 2 ms)

STIFF_KP, STIFF_KD = 100.0, 20.0  # none: 10 rad/s, critical (S6's 400/40 is unstable here: docs/systems/S6-balance.md)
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
    """(length, width) [m] of the soles' planar contact: :func:`rnsqp.sim.probes.flat_sole_rectangle` at the
    home key (Talos: a flat bottom x in [-0.103, 0.092], y in [-0.055, 0.062] about the left sole frame)."""
    d = system.make_mujoco_data(system.keyframe())
    mujoco.mj_kinematics(system.mj_model, d)
    return flat_sole_rectangle(system.mj_model, d, FEET, SOLES, FLAT_TOL)


def contacts(system: System, kd: float = CONTACT_KD, sole: tuple[float, float] | None = None) -> list[PlanarContact]:
    """The soles as PlanarContacts: ``sole`` (length, width) [m] (None: :func:`sole_rectangle`), the floor's
    friction, ``kd`` [1/s] on their drift."""
    length, width = sole_rectangle(system) if sole is None else sole
    mu = contact_friction(system.mj_model, "floor", FEET)
    return [PlanarContact(s, length=length, width=width, mu=mu, name=f"contact:{s}", kd=kd) for s in SOLES]


# ---- the controllers ----------------------------------------------------------------------------------
@dataclass
class Parts:
    """The scenario's Controller and its balance feedback (None for ``none``), which the monitor logs."""

    ctrl: Controller
    balance: SupportBalance | None = None


def make_controller(controller: str, system: System | None = None, sole: tuple[float, float] | None = None) -> Parts:
    """The scenario's controller, ``qp`` or ``none`` (docs/systems/S6-balance.md); ``sole``: as :func:`contacts`."""
    if controller not in CONTROLLERS:
        raise ValueError(f"Talos balance: controller must be one of {CONTROLLERS}, got {controller!r}")
    system = system or load_talos()
    cs = contacts(system, sole=sole)
    if controller == "none":
        ctrl = Controller(system, Posture(kp=STIFF_KP, kd=STIFF_KD, name="posture"), contacts=cs,
                          limit_horizon=LIMIT_HORIZON, hooks=[JointImpedance(system, JOINT_K, JOINT_D)])
        return Parts(ctrl)
    st = system.keyframe()
    dyn = system.dynamics(st.q, st.v)
    p = system.make_partition("support", base="root_joint[3:6]", eliminate="root_joint[0:3]", active="*")
    feet = np.array([dyn.frame_placement(s).translation for s in SOLES])
    length, width = cs[0].length, cs[0].width
    centre = np.r_[feet[:, :2].mean(axis=0), 0.0]
    half = np.array([0.5 * length, 0.5 * abs(feet[0, 1] - feet[1, 1]) + 0.5 * width])
    target = LeanTarget(dyn.com)
    balance = SupportBalance(system, p, target, half, centre, SOLES, [c.name for c in cs], k_o=K_O, kd_l=KD_L,
                             lean_gain=LEAN_GAIN, lean_margin=LEAN_MARGIN)
    hand = EndLinkMotion(HAND, dyn.frame_placement(HAND), kp=HAND_KP, kd=HAND_KD, rows="pose", name="hand")
    stack = (ImposedForceFeedback(p, balance, name="support_moment")
             / CenterOfMass(target, kp=COM_KP, kd=COM_KD, name="com")
             / hand
             / Posture(kp=POSTURE_KP, kd=POSTURE_KD, name="posture"))
    # qp gets the joint damping only: a joint stiffness would oppose the lean
    hooks = [JointImpedance(system, 0.0, JOINT_D), balance]
    return Parts(Controller(system, stack, contacts=cs, limit_horizon=LIMIT_HORIZON, hooks=hooks), balance)


# ---- runs ---------------------------------------------------------------------------------------------
def settled_state() -> State:
    """half_sitting after SETTLE_S of ``none`` from the home key (the soft contact sunk in), time reset to 0:
    settled once per physics step, settling time and model error (:func:`rnsqp.sim.loop.settled_state`)."""
    def settle():
        system = load_talos()
        return simulate(system, make_controller("none", system).ctrl, SETTLE_S, progress=False)

    return settled(("talos", ROBOT, DT, SETTLE_S), settle)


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


def _outcome(push_N: float, run: Run | None, mon: MeshFootMonitor) -> Outcome:
    if run is None:  # aborted at the tilt limit
        return Outcome(push_N, False, mon.tilt_max, finite_or_none(mon.margin_min), False, mon.relaxed_ticks, mon.com_drift_max)
    system = run.system
    survived = (mon.tilt_max <= TILT_LIMIT_DEG and not mon.lost_contact and run.metrics["nan_ticks"] == 0
                and not mon.parts.ctrl.halted)
    home = system.joint_positions(system.keyframe().q)[system.actuated]
    q_end = system.joint_positions(run.log["q"][-1])[system.actuated]
    err = float(np.degrees(np.max(np.abs(q_end - home))))
    off = float(np.linalg.norm(run.log["com_mujoco_m"][-1][:2] - mon.com0[:2]))
    recovered = bool(survived and off <= RECOVERED_COM_M and err <= RECOVERED_DEG)
    return Outcome(push_N, bool(survived), mon.tilt_max, finite_or_none(mon.margin_min), recovered, mon.relaxed_ticks,
                   mon.com_drift_max, off, err)


def push_direction(heading_deg: float) -> tuple[float, float, float]:
    """PUSH_DIR turned by ``heading_deg`` [deg] about the vertical (0: on the back, forwards; 90: towards +y)."""
    return turned_about_vertical(PUSH_DIR, heading_deg)


def build_push(controller: str, push_N: float, abort: bool = False, heading_deg: float = 0.0) -> Setup:
    """A run with a push of ``push_N`` [N] on the torso from the settled stance, along :func:`push_direction`;
    ``abort``: raise Fell beyond the tilt limit (a bisection trial: no certificate). ``context``: the
    :class:`MeshFootMonitor`; ``metrics``: the push's description; ``certificates``: MuJoCo's reference (qp)."""
    system = load_talos()
    length, width = sole_rectangle(system)
    parts = make_controller(controller, system, (length, width))
    mon = MeshFootMonitor(system, parts, FEET, SOLES, length, width, contact_min_n=CONTACT_MIN_N,
                          cop_filter_s=COP_FILTER_S, give_up_deg=GIVE_UP_DEG, tilt_limit_deg=TILT_LIMIT_DEG, abort=abort)
    push = push_profile(push_N, push_direction(heading_deg))
    dist = Disturbance(PUSH_BODY, lambda t: (push.force(t), np.zeros(3)), t0=push.t0, t1=push.t1)
    described = {"push_N": push_N, "push_body": PUSH_BODY, "push_direction": list(push.direction),
                 "push_heading_deg": heading_deg, "push_t0_s": PUSH_T0, "push_duration_s": PUSH_DURATION,
                 "push_ramp_s": PUSH_RAMP, "sole_rectangle_m": [length, width]}
    return Setup(system, parts.ctrl, settled_state(), [dist], mon, metrics=described, context=mon,
                 certificates=[] if abort else support_certificates(parts.ctrl, parts.balance),
                 signals=("tau", "residual", "timing", "sole_tilt_deg", "cop_margin_m"))


def trials(heading_deg: float = 0.0) -> PushTrials:
    """``.run(controller, push_N, ...)`` -> (run, Outcome); the bisection over the push in [0, BISECT_HI_N] N,
    along :func:`push_direction`."""
    return PushTrials("talos-balance", partial(build_push, heading_deg=heading_deg), _outcome, full_duration(),
                      BISECT_HI_N, BISECT_ITERS, outcome_type=Outcome, robot=ROBOT,
                      key={"push_body": PUSH_BODY, "push_direction": list(push_direction(heading_deg)), "push_t0_s": PUSH_T0,
                           "push_duration_s": PUSH_DURATION, "push_ramp_s": PUSH_RAMP, "tilt_limit_deg": TILT_LIMIT_DEG,
                           "dt_s": DT})


TRIALS = trials()


# ---- scenarios ------------------------------------------------------------------------------------------
def metrics(run: Run, setup: Setup) -> dict:
    """The run's outcome from MuJoCo (survived, tilt, CoP margin, relaxed ticks, CoM drift, recovery)."""
    oc = _outcome(setup.metrics["push_N"], run, setup.context)
    return {
        "survived": oc.survived, "foot_tilt_max_deg": oc.sole_tilt_max_deg, "cop_margin_min_m": oc.cop_margin_min_m,
        "recovered": oc.recovered, "relaxed_ticks": oc.relaxed_ticks, "com_drift_max_m": oc.com_drift_max_m,
        "com_offset_final_m": oc.com_offset_final_m, "joint_error_final_deg": oc.joint_error_final_deg,
        "fell_definition": f"a sole tilts > {TILT_LIMIT_DEG} deg, or carries < {CONTACT_MIN_N} N, or a NaN tick",
        "recovered_definition": f"survived and, at the end, CoM within {RECOVERED_COM_M} m of its rest place "
                                f"(horizontal) and every actuated joint within {RECOVERED_DEG} deg of half_sitting",
        "max_push_survived_N": None,  # bisection: full-length talos-balance runs only
    }


def metrics_pushed(run: Run, setup: Setup) -> dict:
    """:func:`metrics`; full length: + the bisection over the push."""
    m = metrics(run, setup)
    if setup.full_length:
        m.update(trials(setup.metrics["push_heading_deg"]).bisection(run.controller_name, setup.progress,
                                                                     runner=setup.trial_runner,
                                                                     trials_file=setup.trials_file)[0])
    return m


def pushed(controller: str, push_N: float = NOMINAL_PUSH_N, push_heading_deg: float = 0.0) -> Setup:
    """talos-balance's run: ``push_N`` [N] along :func:`push_direction` (sweep parameters; a full-length run
    bisects along the same direction)."""
    return build_push(controller, float(push_N), heading_deg=float(push_heading_deg))


SCENARIOS = [  # the targets and reported metrics: jobs/claims.py
    Scenario("talos-balance", ROBOT, CONTROLLERS, full_duration(), 2.0, metrics=metrics_pushed,
             build=pushed,
             description="Talos on MuJoCo's floor, 2 s push on the torso: reactionless w.r.t. the feet, CoM lean, "
                         "hand, posture", trials=True),
    Scenario("talos-standing", ROBOT, CONTROLLERS, STANDING_S, 1.0, metrics=metrics,
             build=lambda controller: build_push(controller, 0.0),
             description="Talos standing on MuJoCo's floor, no push: no relaxed tick, CoM still, soles flat"),
]
