"""A humanoid wiping a wall (S7, Sect. 6.2): the hand slides 30 mm down the wall while pressing 5 N on it.

The robot stands on one flat foot (a planar contact); its ball hand slides on the wall (a sliding contact,
normal force only). Level 1: the hand's in-plane motion and its normal force (Eq. 35); level 2: damp the
ball's roll; level 3: damp what is left in the reaction null space w.r.t. the hand (Eq. 37 with
ddtheta_a = -20 dtheta). MuJoCo judges: its contact force on the ball and the ball's position.

    .venv/bin/python examples/wiping_hand.py [duration_s]
"""

import sys

import mujoco
import numpy as np

import rnsqp
from rnsqp.laws.endlink import NullSpaceDamping
from rnsqp.sim.probes import contact_force_world
from rnsqp.tasks import ContactForce, EndLinkMotion, EndLinkReactionless, PlanarContact, SlidingContact
from rnsqp.tasks.sliding_contact import Plane
from rnsqp.trajectory import MinJerkLine



def wall(robot) -> Plane:
    """The wall's face toward the robot (box geom ``wall``), moved out by the ball's radius: the ball centre's plane."""
    m, d = robot.mj_model, mujoco.MjData(robot.mj_model)
    mujoco.mj_kinematics(m, d)
    g, ball = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("wall", "hand_ball"))
    n = -d.geom_xmat[g].reshape(3, 3)[:, 0]
    return Plane(d.geom_xpos[g] + (m.geom_size[g][0] + m.geom_size[ball][0]) * n, n)


def main(duration: float = 2.5, robot=None) -> dict:
    robot = robot or rnsqp.load("cleaning")  # 5 active joints + a passive U-joint wrist, ball hand
    p0 = robot.dynamics(robot.keyframe().q, np.zeros(robot.nv)).frame_placement("ball_center").translation.copy()
    line = MinJerkLine(p0, p0 + [0.0, 0.0, -0.030], 2.0, t0=0.5)  # 30 mm down over 2 s
    foot = PlanarContact("sole_center", length=0.095, width=0.143, mu=1.0, name="foot", kd=20.0)
    hand = SlidingContact("ball_center", wall(robot), mu=0.0, name="wall", kd=20.0)
    stack = ((EndLinkMotion("ball_center", line, kp=900.0, kd=60.0, rows=(1, 2), name="hand_yz")
              + ContactForce("wall", MinJerkLine([1.0], [5.0], 0.3), rows=(0,), name="hand_force"))
             / EndLinkMotion("hand_link", None, kp=0.0, kd=10.0, rows=(3,), reference="local", name="hand_roll")
             / EndLinkReactionless("endlink", acceleration=NullSpaceDamping(20.0), name="null_damping"))
    ctrl = rnsqp.Controller(robot, stack, contacts=[foot, hand], solver="daqp")
    ball = mujoco.mj_name2id(robot.mj_model, mujoco.mjtObj.mjOBJ_GEOM, "hand_ball")
    run = rnsqp.simulate(robot, ctrl, duration, progress=False, on_tick=lambda t, st, cmd, data: {
        "normal_N": float(contact_force_world(robot.mj_model, data, ball) @ hand.surface.n),
        "ball_z": float(data.site_xpos[mujoco.mj_name2id(robot.mj_model, mujoco.mjtObj.mjOBJ_SITE, "ball_center")][2])})
    late = run.t > 0.5
    out = {"normal_force_mean_N": float(np.mean(run.log["normal_N"][late])), "drop_m": float(p0[2] - run.log["ball_z"][-1]),
           "nan_ticks": run.metrics["nan_ticks"]}
    print(f"hand pressed {out['normal_force_mean_N']:.2f} N on the wall (mean after 0.5 s), moved "
          f"{out['drop_m'] * 1e3:.1f} mm down")
    return out


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 2.5)
