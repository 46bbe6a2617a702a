"""A macro/mini manipulator (S3, Sect. 4.2): the mini arm damps the vibration of the elastic macro joints.

The macro arm's 3 joints are passive springs; every one starts deflected by 2 mrad. Level 1 imposes on
them, through the mini arm's coupling inertia, the force F_ref = G dq_M (inertial damping, Eq. 27 with
the sign of Eq. 23: a positive G adds to the macro joints' damping, Eq. 24); level 2 holds the mini arm
near home. The baseline holds the mini arm still (posture only). MuJoCo judges the macro amplitude.

    .venv/bin/python examples/macro_mini_damping.py [duration_s]
"""

import sys

import numpy as np

import rnsqp
from rnsqp.tasks import InertialDamping, Posture

DEFLECTION = 2e-3  # rad, initial deflection of each macro joint
GAIN = 1.0e4  # N·m·s/rad per macro joint: the macro arm is heavy (modes at 1.9-4.9 rad/s)


def macro_amplitude(damping: bool, duration: float) -> tuple[float, float]:
    """(initial, last-period) largest |macro deflection| [rad], from MuJoCo's joint positions."""
    robot = rnsqp.load("macro-mini")  # partition "macro": base rows q1 q2 q3 (passive), the 9 mini joints active
    p = robot.partition("macro")
    home = robot.keyframe()
    q = home.q.copy()
    q[list(p.base)] += DEFLECTION  # no free joint: velocity and configuration indices agree
    posture = Posture(kp=4.0, kd=4.0)
    stack = InertialDamping(p, gain=GAIN) / posture if damping else posture
    run = rnsqp.simulate(robot, rnsqp.Controller(robot, stack), duration=duration,
                         state=rnsqp.State(q, home.v), progress=False)
    macro = np.abs(run.log["q"][:, list(p.base)] - home.q[list(p.base)]).max(axis=1)
    last_second = run.log["t"] >= run.log["t"][-1] - 3.3
    return float(macro[0]), float(macro[last_second].max())


def main(duration: float = 8.0) -> dict:
    out = {"damped": macro_amplitude(True, duration), "mini_held_still": macro_amplitude(False, duration)}
    for k, (a0, a1) in out.items():
        print(f"{k:>16}: macro deflection {a0 * 1e3:.2f} mrad at release, {a1 * 1e3:.3f} mrad over the last 3.3 s (one period of the slowest mode)")
    return out


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 8.0)
