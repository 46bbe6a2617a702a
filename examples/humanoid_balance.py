"""Talos (example-robot-data) balancing on MuJoCo's floor under a push on its torso (S6-style, Sect. 6.1).

Both soles are planar contacts (CoP inside the sole, friction cone); level 1 holds the CoM over the feet,
level 2 a soft posture; a joint damping hook (20 N m s/rad) adds what the motor servos would. A 40 N push
on the torso's back for 0.5 s. MuJoCo judges: the sole tilt and the CoM are read from its state.

    .venv/bin/python examples/humanoid_balance.py [push_N]
"""

import sys

import mujoco
import numpy as np

import rnsqp
from rnsqp.sim.disturbance import Disturbance
from rnsqp.tasks import CenterOfMass, PlanarContact, Posture

SOLES = ("left_sole_link", "right_sole_link")


def sole_tilt_deg(model, data, soles) -> float:
    """Largest angle [deg] between a sole's normal and the vertical, from MuJoCo's state."""
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, s) for s in soles]
    return max(np.degrees(np.arccos(np.clip(data.xmat[i].reshape(3, 3)[2, 2], -1, 1))) for i in ids)


def main(push_N: float = 40.0, duration: float = 2.0) -> dict:
    robot = rnsqp.load("talos")  # nv 38, home = half_sitting with the soles on z = 0
    robot.mj_model.opt.timestep = 1e-3
    feet = [PlanarContact(s, length=0.20, width=0.10, mu=0.3, name=s, kd=20.0) for s in SOLES]
    com0 = robot.dynamics(robot.keyframe().q, np.zeros(robot.nv)).com
    stack = CenterOfMass(com0, kp=25.0, kd=10.0) / Posture(kp=25.0, kd=10.0)
    ctrl = rnsqp.Controller(robot, stack, contacts=feet, limit_horizon=0.02,
                            hooks=[rnsqp.JointImpedance(robot, stiffness=0.0, damping=20.0)])
    push = Disturbance("torso_2_link", lambda t: (np.array([push_N, 0.0, 0.0]), np.zeros(3)), t0=0.5, t1=1.0)
    tilt = []
    run = rnsqp.simulate(robot, ctrl, duration, disturbances=[push], progress=False,
                         on_tick=lambda t, st, cmd, data: tilt.append(sole_tilt_deg(robot.mj_model, data, SOLES)))
    com = np.array([robot.dynamics(q, np.zeros(robot.nv)).com for q in run.log["q"][::100]])
    out = {"sole_tilt_max_deg": max(tilt), "com_offset_final_m": float(np.linalg.norm(com[-1, :2] - com0[:2])),
           "nan_ticks": run.metrics["nan_ticks"], "infeasible_ticks": run.metrics["infeasible_ticks"]}
    print(f"{push_N:.0f} N push: sole tilt max {out['sole_tilt_max_deg']:.2f} deg, CoM back within "
          f"{out['com_offset_final_m'] * 1e3:.1f} mm, {out['infeasible_ticks']} infeasible ticks")
    return out


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 40.0)
