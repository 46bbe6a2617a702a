"""A 7-DOF arm on a free-floating satellite (S1, Sect. 3): joint motion that does not turn the base.

Level 1 keeps the reaction on the satellite at zero (Reactionless: M_bm ddtheta + dM_bm/dt dtheta = 0,
Eq. 17 with F = 0); level 2 asks the joints to move at 0.5 rad/s along the reactionless vector field
n_bm (the unit kernel vector of M_bm, Eq. 13). The baseline: the same speed on the shoulder joint alone,
no level 1 (a joint motion outside the RNS).
MuJoCo judges: the base attitude is read from its state, not from the controller's model.

    .venv/bin/python examples/free_floating_arm.py [duration_s]
"""

import sys

import numpy as np

import rnsqp
from rnsqp.rns import reactionless_vector_field
from rnsqp.sim.metrics import base_attitude_deg
from tasks import JointAcceleration, Reactionless

SPEED, KV = 0.5, 40.0  # rad/s joint-speed norm; 1/s joint-velocity loop gain


def joint_velocity_loop(partition, direction=None):
    """Joint acceleration [rad/s²] servoing the joint velocity to SPEED along ``direction`` (default: n_bm,
    its sign kept continuous), ramped up over 0.2 s."""
    previous = {"n": None}

    def acceleration(ctx):
        n = direction
        if n is None:
            n = previous["n"] = reactionless_vector_field(ctx.coupling(partition).M_bm, previous=previous["n"])
        return KV * (SPEED * min(ctx.t / 0.2, 1.0) * n - ctx.state.v[list(partition.active)])

    return acceleration


def base_turn_deg(reactionless: bool, duration: float) -> float:
    robot = rnsqp.load("space-arm7")  # partition "base": the satellite's 6 rows, the arm's 7 joints
    p = robot.partition("base")
    if reactionless:
        stack = Reactionless(p) / JointAcceleration(joint_velocity_loop(p), name="along_n_bm")
    else:
        shoulder = np.eye(p.n_active)[0]
        stack = JointAcceleration(joint_velocity_loop(p, shoulder), name="shoulder_only")
    run = rnsqp.simulate(robot, rnsqp.Controller(robot, stack), duration=duration, progress=False)
    return float(np.nanmax(base_attitude_deg(robot, run.log["qpos"])))


def main(duration: float = 1.0) -> dict:
    out = {"reactionless_deg": base_turn_deg(True, duration), "shoulder_only_deg": base_turn_deg(False, duration)}
    print(f"base rotation after {duration} s: reactionless {out['reactionless_deg']:.2e} deg, "
          f"same speed on the shoulder alone {out['shoulder_only_deg']:.2e} deg")
    return out


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 1.0)
