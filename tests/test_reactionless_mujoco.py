"""MuJoCo judges the RNS: a reactionless joint velocity leaves a free-floating base's attitude still.

Zero gravity, space-arm7 (7-DOF arm on a satellite), RK4 at 1 ms, 3 s. The joint velocity follows the
reactionless vector field (Eq. 13) of the full 6-row partition; a joint-space computed-torque loop
tracks it with its feedback projected onto the RNS (Eq. 18 with F_ext = 0, dV_b = 0). A joint velocity
of the same norm from the complementary (pseudoinverse) subspace, tracked by the same loop without
projection, turns the base by degrees.
"""

import mujoco
import numpy as np
import pinocchio as pin

import rnsqp
from rnsqp import closed_form as cf
from rnsqp.rns import coupling, reactionless_vector_field

SPEED = 0.6  # rad/s, joint-speed norm of the commanded motion
DURATION = 3.0  # s
KV = 40.0  # 1/s, joint-velocity feedback gain


def _torque(system, dyn, active, ddtheta):
    """Joint torques that realise ddtheta with the base unactuated (base rows of the EoM)."""
    u = system.unactuated
    a = np.zeros(system.nv)
    a[active] = ddtheta
    a[u] = -np.linalg.solve(dyn.M[np.ix_(u, u)], dyn.M[np.ix_(u, active)] @ ddtheta + dyn.h[u])
    return (dyn.M @ a + dyn.h)[system.actuated]


def _base_rotation_deg(system, d0_quat, data):
    R0 = pin.Quaternion(*d0_quat).matrix()
    R = pin.Quaternion(*data.qpos[3:7]).matrix()
    return np.degrees(np.linalg.norm(pin.log3(R0.T @ R)))


def _run(reactionless: bool):
    system = rnsqp.load("space-arm7")
    part = system.partition("base")
    act = list(part.active)
    assert system.mj_model.opt.gravity.tolist() == [0.0, 0.0, 0.0]
    m = system.mj_model
    d = system.make_mujoco_data()
    quat0 = d.qpos[3:7].copy()
    prev = None
    fixed_dir = None
    steps = int(DURATION / m.opt.timestep)
    worst = 0.0
    for k in range(steps):
        st = system.state_from_mujoco(d)
        dyn = system.dynamics(st.q, st.v)
        c = coupling(dyn, part)
        th = st.v[act]
        if reactionless:
            n = reactionless_vector_field(c.M_bm, previous=prev)
            prev = n
            ref = SPEED * n
            # Eq. 18 with F_ext = 0, dV_b = 0: only the RNS component carries the velocity feedback
            dd = cf.eq18_joint_acceleration(c.M_bm, c.M_b, np.zeros(6), np.zeros(6), c.Mdot_bm @ th, KV * (ref - th))
        else:
            if fixed_dir is None:
                # the unit joint velocity (row space of M_bm, orthogonal to the RNS) that turns the
                # base fastest: top right-singular vector of dtheta -> omega_b at zero momentum
                to_omega = -np.linalg.solve(dyn.M[:6, :6], dyn.M[:6, 6:])[3:6]
                fixed_dir = np.linalg.svd(to_omega)[2][0]
            ref = SPEED * fixed_dir
            dd = KV * (ref - th)
        if k == 0:  # start on the reference velocity (the momentum stays zero: base velocity too)
            v = np.zeros(system.nv)
            v[act] = ref
            u = system.unactuated
            v[u] = -np.linalg.solve(dyn.M[np.ix_(u, u)], dyn.M[np.ix_(u, act)] @ ref)
            system.state_to_mujoco(rnsqp.State(st.q, v), d)
            mujoco.mj_forward(m, d)
            continue
        d.ctrl[:] = system.torque_to_ctrl(_torque(system, dyn, act, dd))
        mujoco.mj_step(m, d)
        worst = max(worst, _base_rotation_deg(system, quat0, d))
    st = system.state_from_mujoco(d)
    travel = np.linalg.norm(st.q[7:] - system.keyframe().q[7:])
    return worst, travel


def test_reactionless_motion_keeps_the_base_still_in_mujoco():
    rl, travel_rl = _run(True)
    other, travel_other = _run(False)
    print(f"\nbase rotation over {DURATION} s: reactionless {rl:.3e} deg (joint travel {travel_rl:.2f} rad), "
          f"non-reactionless {other:.3f} deg (joint travel {travel_other:.2f} rad)")
    assert travel_rl > 0.5 * SPEED * DURATION  # the arm really moved
    assert rl < 1e-3  # issue target: within 1e-3 degrees
    assert other > 1.0  # same speed outside the RNS: degrees
