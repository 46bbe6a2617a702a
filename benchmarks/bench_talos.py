"""The ``talos`` case of ``rnsqp bench``: rnsqp against PlaCo's ``DynamicsSolver`` on one shared stack.

The shared Talos stack (benchmarks/tsid_talos.py uses the same numbers): example-robot-data's
talos_reduced.urdf on a free base, state ``half_sitting`` with the soles at z = 0 and v = 0; both soles
in 6-D flat contact (0.20 x 0.10 m, mu 0.3, normal force >= 1 N); one weighted level: CoM to its start
+ (0, 0.02, -0.02) m (kp 100, kd 20, weight 1), right hand frame ``gripper_right_base_link`` (fallback
``arm_right_7_link``) to its start pose + (0.10, 0, 0.10) m in world axes (kp 100, kd 20, weight 1),
posture ``half_sitting`` on the actuated joints (kp 10, kd 2 sqrt(10), weight 1e-3); torque limits from
the URDF efforts; no joint-limit rows (TSID's script has none).

Variants: ``qp`` (that one weighted level), ``qp-strict`` (CoM / hand / posture as three strict levels),
``placo``. Every tick solves the same problem at the same state (the state is written into PlaCo each
tick, as a controller would). The accelerations are compared (|ddq_placo - ddq_rnsqp| / |ddq_rnsqp|) as
a report: the regularisations differ (PlaCo's contact wrench regularisation, no minimum normal force in
PlaCo's planar contact).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pinocchio as pin

import rnsqp
from rnsqp.system import State, System
from rnsqp.tasks import CenterOfMass, EndLinkMotion, PlanarContact, Posture

from .bench import Case, Runner, Settings, _rows_probe, controller_runner, default_solver

SOLES = ("left_sole_link", "right_sole_link")
SOLE_LENGTH, SOLE_WIDTH, MU, MIN_NORMAL = 0.20, 0.10, 0.3, 1.0  # m, m, -, N
COM_OFFSET = np.array([0.0, 0.02, -0.02])  # m, world
COM_KP, COM_KD, COM_WEIGHT = 100.0, 20.0, 1.0
HAND_FRAMES = ("gripper_right_base_link", "arm_right_7_link")  # the first the model has
HAND_OFFSET = np.array([0.10, 0.0, 0.10])  # m, world
HAND_KP, HAND_KD, HAND_WEIGHT = 100.0, 20.0, 1.0
POSTURE_KP, POSTURE_KD, POSTURE_WEIGHT = 10.0, 2.0 * math.sqrt(10.0), 1e-3


def hand_frame(system: System) -> str:
    for f in HAND_FRAMES:
        if system.model.existFrame(f):
            return f
    raise KeyError(f"robot {system.name!r}: none of the hand frames {HAND_FRAMES} exists")


def targets(system: System, state: State) -> tuple[np.ndarray, pin.SE3]:
    """CoM target [m, world] and hand target pose (world) from the start state."""
    dyn = system.dynamics(state.q, state.v)
    M = dyn.frame_placement(hand_frame(system))
    return dyn.com + COM_OFFSET, pin.SE3(M.rotation.copy(), M.translation + HAND_OFFSET)


def rnsqp_controller(system: System, state: State, strict: bool, solver=None) -> rnsqp.Controller:
    com_t, hand_t = targets(system, state)
    com = CenterOfMass(com_t, kp=COM_KP, kd=COM_KD, weight=COM_WEIGHT)
    hand = EndLinkMotion(hand_frame(system), hand_t, kp=HAND_KP, kd=HAND_KD, rows="pose", name="hand", weight=HAND_WEIGHT)
    posture = Posture(system.joint_positions(state.q)[system.actuated], kp=POSTURE_KP, kd=POSTURE_KD,
                      weight=POSTURE_WEIGHT)
    stack = com / hand / posture if strict else com + hand + posture
    contacts = [PlanarContact(f, length=SOLE_LENGTH, width=SOLE_WIDTH, mu=MU, min_normal=MIN_NORMAL) for f in SOLES]
    kw = {} if solver is None else {"solver": solver}
    return rnsqp.Controller(system, stack, contacts=contacts, joint_limits=False, **kw)


class PlacoTick:
    """PlaCo's ``DynamicsSolver`` on the shared stack; ``__call__(state)`` writes the state in and solves."""

    def __init__(self, system: System, state: State):
        import placo

        pkg = str(_erd_robots(system))
        if pkg not in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
            os.environ["ROS_PACKAGE_PATH"] = os.pathsep.join(p for p in (pkg, os.environ.get("ROS_PACKAGE_PATH")) if p)
        self.robot = robot = placo.RobotWrapper(str(system.path), placo.Flags.ignore_collisions)
        names = list(robot.model.names)[1:]
        if names != list(system.joint_names) or robot.model.nv != system.nv:
            raise RuntimeError(f"PlaCo's model of {system.path.name} has joints {names[:3]}... (nv {robot.model.nv}); "
                               f"rnsqp's has {system.joint_names[:3]}... (nv {system.nv}): orders differ")
        self._set(state)
        com_t, hand_t = targets(system, state)
        self.solver = s = placo.DynamicsSolver(robot)
        s.dt = 1e-3
        s.mask_fbase(False)
        s.enable_torque_limits(True)
        s.enable_joint_limits(False)
        s.enable_velocity_limits(False)
        self.contacts = []
        for f in SOLES:
            task = s.add_frame_task(f, robot.get_T_world_frame(f))
            task.configure(f, "hard", 1.0, 1.0)
            task.position().kp = task.position().kd = 0.0  # a pure no-acceleration constraint (as TSID's Kp = Kd = 0)
            task.orientation().kp = task.orientation().kd = 0.0
            c = s.add_planar_contact(task)
            c.length, c.width, c.mu = SOLE_LENGTH, SOLE_WIDTH, MU
            self.contacts.append(c)
        com = s.add_com_task(com_t)
        com.configure("com", "soft", COM_WEIGHT)
        com.kp, com.kd = COM_KP, COM_KD
        hand = s.add_frame_task(hand_frame(system), hand_t.homogeneous)
        hand.configure("hand", "soft", HAND_WEIGHT, HAND_WEIGHT)
        for t in (hand.position(), hand.orientation()):
            t.kp, t.kd = HAND_KP, HAND_KD
        posture = s.add_joints_task()
        qj = system.joint_positions(state.q)
        act = set(system.actuated.tolist())
        posture.set_joints({n: float(qj[sl.start]) for n, sl in system.dof_slices.items()
                            if sl.stop - sl.start == 1 and sl.start in act})
        posture.configure("posture", "soft", POSTURE_WEIGHT)
        posture.kp, posture.kd = POSTURE_KP, POSTURE_KD
        self.last = None

    def _set(self, state: State) -> None:
        self.robot.state.q = state.q
        self.robot.state.qd = state.v
        self.robot.update_kinematics()

    def __call__(self, state: State):
        import time

        t0 = time.perf_counter()
        self._set(state)
        t1 = time.perf_counter()
        res = self.solver.solve(True)
        t2 = time.perf_counter()
        if not res.success:
            raise RuntimeError("PlaCo's DynamicsSolver failed on the talos stack")
        res.timing = {"dynamics": t1 - t0, "solve": t2 - t1}
        return res


def _erd_robots(system: System) -> Path:
    """The ``robots`` folder above the URDF's ``<robot>_data`` package (for ``package://``)."""
    for parent in Path(system.path).resolve().parents:
        if parent.name == "robots" and parent.parent.name == "example-robot-data":
            return parent
    raise FileNotFoundError(f"{system.path}: not inside example-robot-data's robots folder (PlaCo needs it for package://)")


def _placo_parts(res) -> dict[str, float]:
    return dict(res.timing)


def talos_case(settings: Settings) -> Case:
    system = rnsqp.load("talos")
    st = system.keyframe()
    state = State(st.q.copy(), np.zeros(system.nv), 0.0)
    dyn = system.dynamics(state.q, state.v)
    sole_z = [float(dyn.frame_placement(f).translation[2]) for f in SOLES]
    if max(abs(z) for z in sole_z) > 1e-6:
        raise RuntimeError(f"talos home keyframe: soles at z = {sole_z} m, expected 0 (half_sitting on the floor)")

    def placo_runner() -> Runner:
        tick = PlacoTick(system, state)
        return Runner("placo", tick, _placo_parts, {"rnsqp": False, "library": "placo 0.10.2 DynamicsSolver",
                                                    "solver": "PlaCo's own QP"})

    variants = {
        "qp": lambda: controller_runner("qp", rnsqp_controller(system, state, False), {"solver": str(default_solver())}),
        "qp-strict": lambda: controller_runner("qp-strict", rnsqp_controller(system, state, True),
                                               {"solver": str(default_solver()), "levels": "com / hand / posture"}),
        "placo": placo_runner,
    }

    def analyse(case: Case, runners: dict[str, Runner]) -> dict:
        """Acceleration of each variant at the (single) state, and PlaCo's relative difference to qp's."""
        out: dict[str, dict] = {}
        ddq = {}
        for name, r in runners.items():
            if r.error is None and r.last is not None:
                ddq[name] = np.asarray(r.last.qdd if name == "placo" else r.last.ddq, float)
                out[name] = {"ddq": ddq[name].tolist()}
        try:  # each variant's motion-task residuals |A ddq - b| on rnsqp's rows of the shared stack
            ctrl = rnsqp_controller(system, state, False)
            ctx = ctrl.context(state)
            rows = {t.name: t.rows(ctx) for t in ctrl.stack.tasks}
            for name, a in ddq.items():
                out[name]["task_residuals"] = {n: float(np.linalg.norm(r.A[:, : system.nv] @ a - r.b)) for n, r in rows.items()}
        except AttributeError:  # the Controller no longer exposes context()/stack
            pass
        if "qp" in ddq:
            ref = ddq["qp"]
            for name, a in ddq.items():
                if name != "qp":
                    out[name]["ddq_rel_diff_vs_qp"] = float(np.linalg.norm(a - ref) / max(np.linalg.norm(ref), 1e-12))
        return out

    return Case("talos", system, [state], variants, ("qp", "qp-strict", "placo"), _rows_probe(
        lambda: rnsqp_controller(system, state, False)),
        {"hand_frame": hand_frame(system), "sole_z_m": sole_z,
         "stack": "one weighted level: CoM + hand pose + 1e-3 posture; planar soles; torque limits; no joint limits",
         "states": "half_sitting, v = 0 (every tick the same problem)"}, analyse)
