"""S6 — humanoid balance under a continuous push (Nenchev 2013, Sect. 6.1, Eqs. 40–41, Figs. 11–12), in MuJoCo.

HOAP-2-class planar models stand on MuJoCo's floor (nothing welded); the stance foot is the unfixed base
(partition ``foot-moment``). Scenarios ``balance-sagittal`` (hip strategy, push on the back),
``balance-frontal`` (ankle strategy, push on the shoulder) and ``balance-frontal-liftleg`` (ankle phase on both
feet, then lift-leg on the right foot), controllers ``qp``, ``closed-form``, ``none``. The laws are the library's
(:mod:`rnsqp.laws.balance`: FootBalance, Eq41Balance, SingleSupportCascade, FallGuard, LiftLegSwitch); this
module configures them. Design, measurements and definitions: docs/systems/S6-balance.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

import numpy as np

import rnsqp
from rnsqp.controller import Controller, Phase
from rnsqp.hooks import JointImpedance
from rnsqp.laws.balance import GRAVITY as G
from rnsqp.laws.balance import (Eq41Balance, FallGuard, FootBalance, LiftLegSwitch, SingleSupportCascade, support_edges,
                                total_mass)
from rnsqp.laws.phase_qp import PhaseQP
from rnsqp.sim.bisection import PushTrials
from rnsqp.sim.disturbance import SitePush
from rnsqp.sim.loop import settled_state as settled, simulate
from rnsqp.sim.metrics import finite_or_none
from rnsqp.sim.mujoco_reference import ReferenceCertificate
from rnsqp.sim.mujoco_reference_contact import MujocoDoubleSupportBalance, MujocoFootBalance, MujocoLiftedSoleBalance
from rnsqp.sim.record import Run
from rnsqp.sim.scenario import Scenario, Setup
from rnsqp.system import State, System
from rnsqp.trajectory import ForcePulse, SmoothstepMove
from rnsqp.tasks import PlanarContact, Posture
from rnsqp.tasks.force import ContactForce
from rnsqp.tasks.sole_hold import SoleHold
from rnsqp.tasks.imposed_force_feedback import ImposedForceFeedback

from .balance_figures import plot_snapshots, plot_timeseries
from .balance_monitors import BoxSoleMonitor

CONTROLLERS = ("qp", "closed-form", "none")

PUSH_T0 = 0.3  # s, push start (after the settled start)
PUSH_DURATION = 2.0  # s, rise + hold + fall
PUSH_RAMP = 0.5  # s, raised-cosine rise and fall
RECOVERY = 2.5  # s after the push
TILT_LIMIT_DEG = 0.5  # "foot flat": survived iff the stance foot never tilts more
RECOVERED_DEG = 0.5  # "upright": joints within this of home at the end
GIVE_UP_DEG = 2.0  # the controller stops beyond this tilt (a fall)
SETTLE_S = 0.3  # s of stiff posture control from the home key before a run starts

STIFF_KP, STIFF_KD = 400.0, 40.0  # none: 20 rad/s, critically damped
JOINT_K = 200.0  # N m/rad, none on two soles: joint stiffness added to the torques, ~STIFF_KP x the joints' inertia
POSTURE_KP, POSTURE_KD = 50.0, 14.0  # qp level 2 (the kernel): ~7 rad/s, critically damped
KP_COM, KD_L = 64.0, 16.0  # 1/s^2 on the CoM offset, 1/s on the coupling momentum (8 rad/s, critical)
K_O = 100.0  # 1/s, disturbance observer bandwidth (10 ms)
COP_MARGIN = 0.005  # m, the law keeps the model CoP this far inside the sole edge
LEAN_MARGIN = 0.0125  # m, the lean keeps the CoM this far inside the sole edge

# lift-leg switching (balance-frontal-liftleg)
TOUCHDOWN_FRACTION = 0.10  # touch-down when the left sole carries this fraction of the weight
SS_MIN_S = 0.2  # s in single support before a touch-down counts
LIFT_HEIGHT = 0.006  # m, left sole lifted this much (no knee, no left ankle: lifting it rolls the pelvis)
LIFT_S = 0.25  # s, duration of a lift or a lowering (smoothstep)
LOWER_TO = -0.005  # m: lowered 5 mm into the floor (the touch-down is sure)
LIFT_ROWS, LIFT_KP, LIFT_KD = (2,), 100.0, 20.0  # left sole height only (with its roll too the trunk rolls ~20 deg: measured)
HOLD_ROWS, HOLD_KP, HOLD_KD, HOLD_KI = (1, 2, 3), 400.0, 40.0, 2000.0  # hold: the unloaded left sole kept on the floor (y, z, roll)
SS_POSTURE_KP, SS_POSTURE_KD = 200.0, 28.0  # single support: a stiffer trunk (kp = 50 yields to the push: measured)
SHIFT_S = 0.8  # s: after a switch the CoM's rest place moves over the new support in this time (smoothstep)
UNLOAD_N, PERSIST_S, LIFT_REACH = 3.0, 0.6, 0.8  # hold below 3 N on the left; lift after 0.6 s within 0.8 of one sole's reach
HOLD_SHIFT_S = 0.1  # s: hold moves the CoM's rest place onto the stance sole's inner edge (docs/systems/S6-balance.md)
DS_INSET = 0.3  # the double support's edges pulled in by 0.3 x the soles' distance (the left sole stays loaded)
KD_DS = 20.0  # 1/s, damping of the soles' drift in the double-support model (PlanarContact kd)
MU_GONE, QUIET_S = 0.2, 0.3  # N m, s: |mu_hat| below MU_GONE for QUIET_S = the push is gone, lower the left foot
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
    """One balance model: robot, balance axis, soles and push (its stick figure: sims/balance_figures.py)."""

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
    liftleg: bool = False

    @property
    def half(self) -> float:
        """Half-extent of the stance sole along the balance axis [m]."""
        s = self.soles[0]
        return 0.5 * (s.length if self.axis == 0 else s.width)


SAGITTAL = Plant("balance-sagittal", "balance-sagittal", "foot_pitch", 0, +1.0,
                 (Sole("sole_center", "sole", 0.095, 0.065),), "upper_body", "back", (1.0, 0.0, 0.0), 11.0)
FRONTAL = Plant("balance-frontal", "balance-frontal-ankle", "foot_roll", 1, -1.0,
                (Sole("sole_center", "sole", 0.095, 0.143),), "upper_body", "shoulder", (0.0, -1.0, 0.0), 15.0)
LIFTLEG = Plant("balance-frontal-liftleg", "balance-frontal-liftleg", "foot_roll", 1, -1.0,
                (Sole("sole_center", "sole", 0.095, 0.065), Sole("l_sole_center", "l_sole", 0.095, 0.065)),
                "upper_body", "shoulder", (0.0, -1.0, 0.0), 6.0, liftleg=True)


def push_profile(magnitude: float, direction) -> ForcePulse:
    """The scenarios' push: ``magnitude`` [N] from PUSH_T0 for PUSH_DURATION, raised-cosine ramps of PUSH_RAMP."""
    return ForcePulse(magnitude, direction, PUSH_T0, PUSH_DURATION, PUSH_RAMP)


# ---- the controllers ---------------------------------------------------------------------------------
@dataclass
class Parts:
    """A scenario's controller and the hooks the monitor and the outcome read (not a wrapper: the runner gets ctrl)."""

    ctrl: Controller
    guard: FallGuard
    balance: FootBalance | None = None
    switch: LiftLegSwitch | None = None


def sole_contacts(soles, kd: float = 0.0) -> list[PlanarContact]:
    """The soles as PlanarContacts (unilateral, friction pyramid mu = 1, CoP in the sole; kd [1/s] on their drift)."""
    return [PlanarContact(s.site, length=s.length, width=s.width, mu=1.0, name=f"contact:{s.geom}", kd=kd)
            for s in soles]


def make_controller(plant: Plant, controller: str, system: System | None = None,
                    abort_deg: float | None = None) -> Parts:
    """The controller of a scenario (``qp``, ``closed-form`` or ``none``), see docs/systems/S6-balance.md."""
    if controller not in CONTROLLERS:
        raise ValueError(f"scenario {plant.scenario!r}: controller must be one of {CONTROLLERS}, got {controller!r}")
    system = system or rnsqp.load(plant.robot)
    guard = FallGuard(system, plant.tilt_joint, GIVE_UP_DEG, abort_deg)
    if controller == "none":
        # every sole in the model. On two soles the stiffness is also added as joint torque (without it the legs'
        # sway yields: fell at 6 N), with no damping term (explicit at 1 kHz it chattered on the soles' corner
        # contacts: fell at 6.375 N with both soles loaded; docs/systems/S6-balance.md). With the stance sole alone
        # the model puts the whole weight on it and the robot tilts 1.5 deg unpushed (measured)
        two = len(plant.soles) > 1
        hooks = [JointImpedance(system, JOINT_K, 0.0)] if two else []
        ctrl = Controller(system, Posture(kp=STIFF_KP, kd=STIFF_KD, name="posture"),
                          contacts=sole_contacts(plant.soles, kd=KD_DS if two else 0.0), hooks=hooks + [guard])
        return Parts(ctrl, guard.bind(ctrl))
    p = system.partition("foot-moment")
    supports = support_edges(system, [o.site for o in plant.soles], [o.length if plant.axis == 0 else o.width
                                                                     for o in plant.soles], plant.axis, plant.sign, DS_INSET) if plant.liftleg else None
    balance = FootBalance(system, p, plant.soles[0].site, plant.axis, plant.sign, plant.half, kp_com=KP_COM,
                          kd_l=KD_L, k_o=K_O, cop_margin=COP_MARGIN, lean_margin=LEAN_MARGIN, shift_s=SHIFT_S,
                          support=None if supports is None else supports["double"])
    if not plant.liftleg:
        posture = Posture(kp=POSTURE_KP, kd=POSTURE_KD, name="posture")
        ctrl = Controller(system, ImposedForceFeedback(p, balance, name="foot_moment") / posture,
                          contacts=sole_contacts(plant.soles), closed_form=Eq41Balance(p, balance, posture),
                          mode=controller, hooks=[guard, balance])
        return Parts(ctrl, guard.bind(ctrl), balance)
    # lift-leg: double support (locked by the two soles; Eq. 41 has no meaning there, so the QP runs it in both modes:
    # PhaseQP in closed-form mode; its soles' moments kept least at the last level), single support on the right foot
    # (the left sole lifted at level 2) and hold (the unloaded left sole held on the floor at level 2, not planned)
    ds_contacts = sole_contacts(plant.soles, kd=KD_DS)
    mom = [ContactForce(c.name, np.zeros(1), rows=(3,), name=f"moment:{c.name}") for c in ds_contacts]
    ds_stack = ImposedForceFeedback(p, balance, name="foot_moment") / Posture(kp=POSTURE_KP, kd=POSTURE_KD, name="posture") / (mom[0] + mom[1])
    lift, home = SmoothstepMove(LIFT_S), system.dynamics(system.keyframe().q, system.keyframe().v).frame_placement("l_sole_center")
    foot = SoleHold("l_sole_center", home, LIFT_KP, LIFT_KD, LIFT_ROWS, lift=lift, name="left_sole")
    hold = SoleHold("l_sole_center", home, HOLD_KP, HOLD_KD, HOLD_ROWS, ki=HOLD_KI, name="left_sole_hold")
    phases = {"double": Phase(ds_stack, ds_contacts, PhaseQP(ds_stack, ds_contacts) if controller == "closed-form" else None)}
    for name, sole in (("single", foot), ("hold", hold)):
        post = Posture(kp=SS_POSTURE_KP, kd=SS_POSTURE_KD, name="posture")
        phases[name] = Phase(ImposedForceFeedback(p, balance, name="foot_moment") / sole / post,
                             sole_contacts(plant.soles[:1]), SingleSupportCascade(p, balance, sole, post))
    mg = total_mass(system) * G
    switch = LiftLegSwitch(balance, lift, mg, supports=supports, hold_task=hold, unload_n=UNLOAD_N, persist_s=PERSIST_S,
                           mu_lift=LIFT_REACH * mg * (2 * plant.half - LEAN_MARGIN - COP_MARGIN),
                           touchdown_fraction=TOUCHDOWN_FRACTION, lift_height=LIFT_HEIGHT, lower_to=LOWER_TO,
                           mu_gone=MU_GONE, quiet_s=QUIET_S, min_single_s=SS_MIN_S,
                           hold_rest=supports["single"][0] + LEAN_MARGIN, hold_shift_s=HOLD_SHIFT_S)
    ctrl = Controller(system, phases=phases, mode=controller, hooks=[guard, balance, switch])
    return Parts(ctrl, guard.bind(ctrl), balance, switch)


# ---- runs --------------------------------------------------------------------------------------------
def settled_state(plant: Plant) -> State:
    """The home stance after SETTLE_S of stiff posture control (the soft contact sunk in), time reset to 0:
    settled once per robot, soles, settling time, gains and model error (:func:`rnsqp.sim.loop.settled_state`)."""
    def settle():
        system = rnsqp.load(plant.robot)
        stiff = Controller(system, Posture(kp=STIFF_KP, kd=STIFF_KD, name="posture"), contacts=sole_contacts(plant.soles))
        return simulate(system, stiff, SETTLE_S, progress=False)

    return settled(("balance", plant.robot, plant.soles, SETTLE_S, STIFF_KP, STIFF_KD), settle)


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

    def __post_init__(self):
        self.switches = [tuple(s) for s in self.switches]  # (t [s], phase); a saved trial reads back lists


def _outcome(push_N: float, run: Run | None, mon: BoxSoleMonitor) -> Outcome:
    system, parts = mon.system, mon.parts
    guard, raw, margin = parts.guard, finite_or_none(mon.margin_min_raw), finite_or_none(mon.margin_min)
    switches = list(parts.switch.switches) if parts.switch is not None else []
    if run is None:  # aborted at the tilt limit (the tick the controller saw, before the monitor's)
        return Outcome(push_N, False, max(mon.tilt_max, guard.abort_tilt_deg), margin, False, raw, switches=switches)
    survived = (mon.tilt_max <= TILT_LIMIT_DEG and not mon.lost_contact and run.metrics["nan_ticks"] == 0
                and guard.fell_at is None)
    q_end = run.log["q"][-1]
    home = system.joint_positions(system.keyframe().q)
    err = np.degrees(np.abs(system.joint_positions(q_end) - home)[system.actuated])
    recovered = bool(survived and float(err.max()) <= RECOVERED_DEG and guard.tilt_deg(q_end) <= RECOVERED_DEG)
    return Outcome(push_N, bool(survived), mon.tilt_max, margin, recovered, raw, fell_at_s=guard.fell_at,
                   joint_error_final_deg=float(err.max()), switches=switches)


def build_push(plant: Plant, controller: str, push_N: float, abort: bool = False) -> Setup:
    """A run with a push of ``push_N`` [N] from the settled stance; ``abort``: raise Fell beyond the tilt limit.
    ``context``: the :class:`BoxSoleMonitor` (it holds the plant and the controller's parts)."""
    system = rnsqp.load(plant.robot)
    parts = make_controller(plant, controller, system, abort_deg=TILT_LIMIT_DEG if abort else None)
    push = SitePush(system, plant.push_body, plant.push_site, push_profile(push_N, plant.push_dir))
    mon = BoxSoleMonitor(system, plant, push, parts, CONTACT_MIN_N, COP_FILTER_S)
    # the MuJoCo certificate (lift-leg: each phase its cascade, the phase read from the Command); not in a bisection
    p, F = system.partition("foot-moment"), None if parts.balance is None else parts.balance.imposed_at
    free = partial(MujocoLiftedSoleBalance, system, p, F, SS_POSTURE_KP, SS_POSTURE_KD, plant.soles[-1].site)
    certificates = [] if F is None or abort else [ReferenceCertificate({
        "single": free(parts.switch.lift.value, LIFT_KP, LIFT_KD), "double": MujocoDoubleSupportBalance(
            system, p, F, POSTURE_KP, POSTURE_KD, [s.site for s in plant.soles], KD_DS),
        "hold": free(None, HOLD_KP, HOLD_KD, rows=HOLD_ROWS, ki=HOLD_KI, period=parts.ctrl.dt)})
        if plant.liftleg else ReferenceCertificate(MujocoFootBalance(system, p, F, POSTURE_KP, POSTURE_KD))]
    return Setup(system, parts.ctrl, settled_state(plant), [push], mon, context=mon,
                 signals=("tau", "residual", "timing"), certificates=certificates)


def full_duration() -> float:
    """The full-length run [s]: the push and the recovery after it."""
    return PUSH_T0 + PUSH_DURATION + RECOVERY


def trials(plant: Plant) -> PushTrials:
    """The push trials of ``plant``'s scenario: ``.run(controller, push_N, ...)`` -> (run, :class:`Outcome`), and
    the bisection over the push in [0, BISECT_HI_N] N."""
    key = {"push_site": plant.push_site, "push_direction": list(plant.push_dir), "push_t0_s": PUSH_T0,
           "push_duration_s": PUSH_DURATION, "push_ramp_s": PUSH_RAMP, "tilt_limit_deg": TILT_LIMIT_DEG}
    return PushTrials(plant.scenario, partial(build_push, plant), _outcome, full_duration(), BISECT_HI_N, BISECT_ITERS,
                      outcome_type=Outcome, robot=plant.robot, key=key)


def metrics(run: Run, setup: Setup) -> dict:
    """The nominal push's outcome, excursions and law signals; full length: + the push bisection."""
    mon = setup.context
    plant, system = mon.plant, run.system
    oc = _outcome(plant.nominal_push_N, run, mon)
    q = np.array([system.joint_positions(qq)[system.actuated] for qq in run.log["q"]])
    home = system.joint_positions(system.keyframe().q)[system.actuated]
    m = {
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
    }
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
        m["switching_rule"] = (f"hold (the left sole not planned, held on the floor; the CoM's rest place on the right sole's "
                               f"inner edge in {HOLD_SHIFT_S} s) once it carries < {UNLOAD_N} N, double "
                               f"again above {TOUCHDOWN_FRACTION:.0%} of the weight or when the CoP is asked beyond the right "
                               f"sole; lift-leg only after |mu_hat| stayed within {LIFT_REACH} of one sole's reach for "
                               f"{PERSIST_S} s: CoM over the right sole in {SHIFT_S} s, single support and a "
                               f"{LIFT_HEIGHT * 1e3:.0f} mm lift below {TOUCHDOWN_FRACTION:.0%} of the weight; lowered when "
                               f"|mu_hat| < {MU_GONE} N m for {QUIET_S} s; double support again at touch-down")
    if not setup.full_length:
        m["max_push_survived_N"] = None  # bisection: full-length runs only (rnsqp run without --duration)
        return m
    bisection, outcomes = trials(plant).bisection(run.controller_name, setup.progress, (
        "push_N", "survived", "foot_tilt_max_deg", "cop_margin_min_m", "recovered"), setup.trial_runner,
        setup.trials_file)
    m.update(bisection)
    best = [o for o in outcomes if o.survived and o.push_N == bisection["max_push_survived_N"]]
    if best:
        m["foot_tilt_max_deg_at_max_push"] = best[0].foot_tilt_max_deg
        m["cop_margin_min_m_at_max_push"] = best[0].cop_margin_min_m
        m["recovered_at_max_push"] = best[0].recovered
    return m


def figures(run: Run, setup: Setup, out: Path) -> None:
    """snapshots.png (stick figures) and balance.png (push, tilt, CoP, joints)."""
    plant = setup.context.plant
    plot_snapshots(run, plant, out / "snapshots.png", push_profile(plant.nominal_push_N, plant.push_dir))
    plot_timeseries(run, plant, out / "balance.png", TILT_LIMIT_DEG)


def pushed(plant: Plant, controller: str, push_N: float | None = None, push_sign: float = 1.0) -> Setup:
    """A scenario's run: ``push_N`` [N] (None: the plant's nominal push) along ``push_sign`` (+1 or -1) times its
    direction (sweep parameters; the metrics, figures and a full-length bisection use the same push)."""
    if push_sign not in (1, -1):
        raise ValueError(f"scenario {plant.scenario!r}: push_sign must be +1 or -1, got {push_sign!r}")
    plant = replace(plant, nominal_push_N=plant.nominal_push_N if push_N is None else float(push_N),
                    push_dir=tuple(float(push_sign * d) + 0.0 for d in plant.push_dir))  # + 0.0: no -0.0
    return build_push(plant, controller, plant.nominal_push_N)


def _scenario(plant: Plant, description: str) -> Scenario:
    # quick: 2 s, no bisection; the targets and reported metrics: jobs/claims.py
    return Scenario(plant.scenario, plant.robot, CONTROLLERS, full_duration(), 2.0, build=partial(pushed, plant),
                    metrics=metrics, figures=figures, description=description, trials=True)


SCENARIOS = [
    _scenario(SAGITTAL, "S6: push on the back, hip strategy by reactionless motion w.r.t. the foot moment (Eq. 41), recovery"),
    _scenario(FRONTAL, "S6: push on the shoulder (frontal), ankle strategy (3 links, 2 joints)"),
    _scenario(LIFTLEG, "S6: frontal, ankle phase on both feet then lift-leg on the right foot when the push persists"),
]
