"""A 7-DOF arm on a free-floating satellite (S1): move the tool without turning the base.

Level 1 keeps the reaction on the base's attitude at zero (the Reaction Null Space of the attitude-only
partition, rank n-3: the satellite may drift, not turn; Sect. 3), level 2 moves the tool 2 cm along x in
1 s, level 3 holds the rest near home. (With the full 6-row partition "base" the RNS of this 7-DOF arm is
1-D, mostly wrist roll: the tool could hardly move.) MuJoCo judges: the base attitude is read from its
state, not from the controller's model.

    .venv/bin/python examples/free_floating_arm.py [duration_s]
"""

import sys

import numpy as np

import rnsqp
from tasks import EndLinkMotion, Posture, Reactionless


class Ramp:
    """Tool position reference [m, world]: from p0 to p0 + d along a smoothstep over T seconds."""

    def __init__(self, p0, d, T):
        self.p0, self.d, self.T = np.asarray(p0, float), np.asarray(d, float), T

    def sample(self, t):
        s = min(max(t / self.T, 0.0), 1.0)
        ds = 0.0 if t >= self.T else 6 * s * (1 - s) / self.T
        dds = 0.0 if t >= self.T else (6 - 12 * s) / self.T**2
        return self.p0 + self.d * s * s * (3 - 2 * s), self.d * ds, self.d * dds


def main(duration: float = 1.5) -> dict:
    robot = rnsqp.load("space-arm7")  # partition "attitude": the satellite's 3 angular rows, linear ones eliminated
    home = robot.keyframe()
    tool0 = robot.dynamics(home.q, home.v).frame_placement("tool").translation
    stack = (Reactionless("attitude")
             / EndLinkMotion("tool", target=Ramp(tool0, [0.02, 0.0, 0.0], 1.0), kp=100.0, kd=20.0)
             / Posture(kp=5.0, kd=4.0))
    ctrl = rnsqp.Controller(robot, stack)
    print(ctrl.describe())
    run = rnsqp.simulate(robot, ctrl, duration=duration, progress=False)
    attitude = rnsqp.runner.base_attitude_deg(robot, run.log["qpos"])  # MuJoCo's base attitude [deg]
    tool = [robot.dynamics(q, np.zeros(robot.nv)).frame_placement("tool").translation for q in run.log["q"][::50]]
    out = {"base_attitude_max_deg": float(np.nanmax(attitude)),
           "tool_moved_m": float(np.linalg.norm(tool[-1] - tool0)),
           "tick_us_median": run.metrics["tick_us_median"]}
    print(out)
    return out


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 1.5)
