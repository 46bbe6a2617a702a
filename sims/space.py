"""S1 — free-floating space robots in zero gravity (Nenchev 2013, Sect. 3), closed loop against MuJoCo.

Scenarios ``space-arm7`` (7-DOF arm, full partition ``base``, RNS dimension 1), ``space-ets7`` (ETS-VII-class
6-DOF arm, partition ``attitude``, RNS dimension 3): the joints follow the reactionless vector field (Eq. 13,
:mod:`rnsqp.laws.vector_field`) under ``Reactionless``; closed form Eq. 41's form
(:class:`rnsqp.laws.reactionless.ReactionlessLaw`); space-arm7's ``none`` makes the same tool motion (the
reactionless path, :class:`rnsqp.laws.vector_field.ReactionlessPath`) with a plain end-link controller.
``space-attitude``: a 1-deg base attitude error removed by Eq. 18
(:class:`~rnsqp.laws.reactionless.BaseAccelerationLaw`) during a null-space motion. Controllers ``qp``,
``closed-form``, ``none`` (no RNS). Stacks, the ``none`` motions and measurements: docs/systems/S1-space.md.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
import pinocchio as pin

import rnsqp
from rnsqp.controller import Controller
from rnsqp.laws.reactionless import BaseAccelerationLaw, ReactionlessLaw
from rnsqp.laws.references import SineSpeed, SmoothRamp
from rnsqp.laws.vector_field import FixedDirectionField, ReactionlessPath, ReactionlessVectorField
from rnsqp.rns import coupling, reactionless_vector_field
from rnsqp.sim.metrics import base_attitude_deg, path_length, settling_time
from rnsqp.sim.mujoco_reference import JointBounds, MujocoBaseAcceleration, MujocoReactionless, ReferenceCertificate
from rnsqp.sim.record import Run
from rnsqp.sim.scenario import Scenario, Setup
from rnsqp.system import State, System
from rnsqp.tasks import BaseAttitude, EndLinkMotion, JointAcceleration, Posture, Reactionless

CONTROLLERS = ("qp", "closed-form", "none")
SPEED = 0.6  # rad/s: joint-speed norm of space-attitude's null-space motion (as tests/test_reactionless_mujoco.py)
RAMP = 0.3  # s: space-attitude's speed profile rises smoothly from 0 to SPEED over this time
# space-arm7/space-ets7: b(t) = SWING_SPEED sin(2 pi t / SWING_PERIOD), a back-and-forth swing along the
# reactionless path (why a swing, and its excursions: docs/systems/S1-space.md, "The swings")
SWING_SPEED = 2.0  # rad/s, peak joint-speed norm
SWING_PERIOD = 2 * math.pi * 3.2 / (2 * SWING_SPEED)  # s (5.03 s): joint excursion 3.2 rad per half-period
KV = 40.0  # 1/s: joint-velocity feedback gain (time constant 25 ms)
PATH_STEP = 0.01  # s: RK4 step of the reactionless path (vs 2.5 ms: 1e-13 m, 1e-6 m/s^2 apart over 16 s)
TOOL_KP, TOOL_KD = 100.0, 20.0  # 1/s^2, 1/s: space-arm7 none's tool PD, critically damped at 10 rad/s
POSTURE_KP, POSTURE_KD = 5.0, 4.0  # 1/s^2, 1/s: its posture PD on the 4 dofs the tool position leaves free
ATT_KP, ATT_KD = 16.0, 8.0  # 1/s^2, 1/s: base attitude PD, critically damped at 4 rad/s (1% at ~1.7 s)
ATT_ERROR_DEG = 1.0  # initial base attitude error of space-attitude
ATT_AXIS = np.array([1.0, 2.0, -1.0]) / math.sqrt(6.0)  # axis of the initial attitude error (any axis)


speed_profile = SmoothRamp(SPEED, RAMP)  # space-attitude's b(t): 0 to SPEED over RAMP seconds
swing_profile = SineSpeed(SWING_SPEED, SWING_PERIOD)
# space-ets7: a slower swing (docs/systems/S1-space.md, "The swings")
ETS7_SWING = SineSpeed(0.6, 2 * math.pi * 1.5 / (2 * 0.6))  # joint excursion 1.5 rad per half-period (7.85 s)


# ---- the scenarios -----------------------------------------------------------------------------
def build_reactionless(robot: str, partition_name: str, controller: str) -> Setup:
    """space-arm7 / space-ets7: the joints follow the reactionless vector field.

    ``none``: on space-arm7 the same tool motion without the RNS (the tool tracks the reactionless path);
    on space-ets7 the joint with the largest share of the initial direction alone, same speed profile.
    """
    system = rnsqp.load(robot)
    p = system.partition(partition_name)
    state = system.keyframe()
    swing = swing_profile if robot == "space-arm7" else ETS7_SWING
    metrics = {"partition": partition_name, "rns_dim_full": system.nu - 6, "rns_dim_orientation": system.nu - 3,
               "swing_speed_rad_s": swing.speed, "swing_period_s": swing.period, "kv_per_s": KV}
    # the full partition keeps the base still, so the perfect reactionless motion is known from kinematics alone:
    # the integral curve of Eq. 13 from home, the base held; the tool's image of it is the reference of both runs
    path = None if partition_name != "base" else ReactionlessPath(
        system, p, swing, "tool", state, initial=initial_direction(system, p, robot), h=PATH_STEP)
    if controller == "none" and path is not None:
        # a plain end-link controller, no RNS level: the tool point tracks the reactionless path (world frame, its
        # acceleration fed forward); the 4 dofs the 3 position rows leave free are held near home by a posture PD
        ctrl = Controller(system, EndLinkMotion("tool", target=path, kp=TOOL_KP, kd=TOOL_KD)
                          / Posture(kp=POSTURE_KP, kd=POSTURE_KD))
        metrics["none_motion"] = ("the same tool motion without the RNS: the tool point tracks the reactionless "
                                  "path (EndLinkMotion, position rows, feedforward) over a posture PD; no RNS level")
    elif controller == "none":
        # the plain joint motion closest to the reactionless one: the joint with the largest share of the
        # initial reactionless direction n_bm (j7 on space-arm7, ~99%) alone, same signed speed profile
        dyn = system.dynamics(state.q, state.v)
        n = reactionless_vector_field(coupling(dyn, p, with_derivative=False).M_bm,
                                      previous=initial_direction(system, p, robot))
        k = int(np.argmax(np.abs(n)))
        d = np.zeros(p.n_active)
        d[k] = np.sign(n[k])
        ctrl = Controller(system, JointAcceleration(FixedDirectionField(p.active, d, KV, swing), name="joint_velocity"))
        joint = system.joint_names[[i for i, sl in enumerate(system.dof_slices.values()) if sl.start == p.active[k]][0]]
        metrics["none_motion"] = (f"plain joint-velocity loop on joint {joint} alone (the largest component, "
                                  f"{abs(n[k]):.3f}, of the initial reactionless direction), same speed profile, no RNS level")
    else:
        # start toward the side with the most joint range: on space-arm7 that is j7 decreasing (from 0.6 rad)
        vf = ReactionlessVectorField(p, KV, swing, initial=initial_direction(system, p, robot))
        ctrl = Controller(system, Reactionless(p) / JointAcceleration(vf, name="ddtheta_a"),
                          closed_form=ReactionlessLaw(p, vf), mode=controller)
        # the independent certificate: Eq. 41's form from MuJoCo's matrices, same references (b(t), kv, n at t=0)
        ref = MujocoReactionless(system, p, KV, swing, initial=_initial_reference(system, p, robot, vf))
        return Setup(system, ctrl, state, on_tick=_tool_logger(system), metrics=metrics, context=path,
                     certificates=[ReferenceCertificate(ref, bounds=JointBounds.of(ctrl))])
    return Setup(system, ctrl, state, on_tick=_tool_logger(system), metrics=metrics, context=path)


def _initial_reference(system: System, p, robot: str, vf: ReactionlessVectorField):
    """The MuJoCo reference's choice of n_bm at t = 0: the scenario's sign hint where it has one; else (a kernel
    of dimension > 1 and no hint, where the engine takes its SVD's first kernel vector) the direction the
    controller's field chose at t = 0, read once: a reference input, like b(t), not a matrix of the physics."""
    hint = initial_direction(system, p, robot)
    return hint if hint is not None else (lambda: vf.prev.copy())


def initial_direction(system: System, p, robot: str) -> np.ndarray | None:
    """Sign hint for n_bm at t = 0: on space-arm7, j7 decreasing (3.6 rad of range that way from 0.6 rad)."""
    if robot != "space-arm7":
        return None
    initial = np.zeros(p.n_active)
    initial[list(p.active).index(system.dof_slices["j7"].start)] = -1.0
    return initial


def _tool_logger(system: System):
    sid = system.mj_model.site("tool").id  # KeyError naming the site if the robot has none

    def on_tick(t, state, command, data):
        return {"tool_pos": data.site_xpos[sid].copy()}

    return on_tick


def reactionless_metrics(run: Run, setup: Setup) -> dict:
    """Base attitude change [deg] (MuJoCo's base quaternion; logged as ``base_attitude_deg``) and the tool [m]:
    path length, final and largest distance from its start, and (space-arm7) the largest distance from the
    reactionless path at the same time (``tool_path_error_max_m``, MuJoCo's tool site vs the kinematic path)."""
    att = base_attitude_deg(setup.system, run.log["qpos"])
    run.log["base_attitude_deg"] = att
    tool = run.log["tool_pos"]
    reach = np.linalg.norm(tool - tool[0], axis=1)
    out = {"base_attitude_max_deg": float(np.nanmax(att)) if att.size else None,
           "base_attitude_final_deg": float(att[-1]) if att.size else None,
           "ee_travel_m": path_length(tool), "ee_displacement_m": float(reach[-1]),
           "ee_reach_max_m": float(np.nanmax(reach))}
    if setup.context is not None:  # NaN ticks (a diverged run) make the error NaN, never hide it
        ref = np.array([setup.context.sample(t)[0] for t in run.t])
        out["tool_path_error_max_m"] = float(np.max(np.linalg.norm(tool - ref, axis=1)))
    return out


def rotated_home(system: System, angle_deg: float, axis: np.ndarray) -> tuple[State, np.ndarray]:
    """The home state with the base rotated by ``angle_deg`` about ``axis`` (world), and the home rotation."""
    st = system.keyframe()
    dR = pin.exp3(math.radians(angle_deg) * np.asarray(axis, float))
    return State(q=system.bridge.rotate_base(st.q, dR), v=st.v.copy()), system.bridge.base_rotation(st.q)


def build_attitude(controller: str) -> Setup:
    """space-attitude: a 1 deg base attitude error removed by Eq. 18 (``none``: the motion, no attitude feedback)."""
    system = rnsqp.load("space-arm7")
    p = system.partition("attitude")
    state, R_home = rotated_home(system, ATT_ERROR_DEG, ATT_AXIS)
    vf = ReactionlessVectorField(p, KV, speed_profile)
    metrics = {"partition": "attitude", "rns_dim_full": system.nu - 6, "rns_dim_orientation": system.nu - 3,
               "attitude_kp_per_s2": ATT_KP, "attitude_kd_per_s": ATT_KD, "speed_rad_s": SPEED}
    certificates: list = []
    if controller == "none":
        ctrl = Controller(system, Reactionless(p) / JointAcceleration(vf, name="ddtheta_a"))
        metrics["none_motion"] = "the same null-space motion with no attitude feedback"
    else:
        task = BaseAttitude(target=R_home, kp=ATT_KP, kd=ATT_KD)
        law = BaseAccelerationLaw(p, task, vf)  # Eq. 18, F_ext = 0, dV_b from the attitude PD
        ctrl = Controller(system, task / JointAcceleration(vf, name="ddtheta_a"), closed_form=law, mode=controller)
        ref = MujocoBaseAcceleration(system, p, R_home, ATT_KP, ATT_KD, KV, speed_profile,
                                     initial=lambda: vf.prev.copy())
        certificates.append(ReferenceCertificate(ref, bounds=JointBounds.of(ctrl)))

    def on_tick(t, st, command, data):
        R = system.bridge.base_rotation(st.q)
        return {"attitude_error_deg": math.degrees(np.linalg.norm(pin.log3(R_home.T @ R)))}

    return Setup(system, ctrl, state, on_tick=on_tick, metrics=metrics, certificates=certificates)


def attitude_metrics(run: Run, setup: Setup) -> dict:
    """The attitude error [deg]: initial, final, max, and its settling time to 1% of the initial (None if never)."""
    err = run.log["attitude_error_deg"]
    settled = np.abs(err) <= 0.01 * err[0]
    # settling: last time the error is outside 1% of its initial value (to zero); None if never inside
    return {"attitude_error_initial_deg": float(err[0]), "base_attitude_final_deg": float(err[-1]),
            "attitude_error_max_deg": float(np.nanmax(err)),
            "attitude_settling_time_s": settling_time(run.t, err, 0.01, final=0.0) if settled[-1] else None,
            "attitude_settled": bool(settled[-1])}


# durations [s]: full-length run, then `run all --quick`; the targets: jobs/claims.py
SCENARIOS = [
    Scenario("space-arm7", "space-arm7", CONTROLLERS, 16.0, 1.0,
             build=partial(build_reactionless, "space-arm7", "base"), metrics=reactionless_metrics,
             description="S1: 7-DOF arm, full spatial RNS (dim 1), reactionless end-effector motion (Eq. 13)"),
    Scenario("space-ets7", "space-ets7", CONTROLLERS, 8.0, 1.0,
             build=partial(build_reactionless, "space-ets7", "attitude"), metrics=reactionless_metrics,
             description="S1: ETS-VII-class 6-DOF arm, orientation-only RNS (dim 3)"),
    Scenario("space-attitude", "space-arm7", CONTROLLERS, 4.0, 2.0, build=build_attitude, metrics=attitude_metrics,
             description="S1: 1 deg base attitude error removed by Eq. 18 during a null-space motion"),
]
