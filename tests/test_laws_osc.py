"""rnsqp.laws.osc: the operational-space motion/force controller (Eqs. 31-32, 35-36, tau_a = 0) on S5's arm.

Facts checked: under the controller's torques and the modelled contact force, the model's hand acceleration is
the wanted one, ``ddx* = t (t . a_PD) + n a_n`` (t along the surface, n its normal; the planar rows x, z), with the
passive joint p4 unactuated; the command is an ``rnsqp.Command`` carrying Lambda's condition number.
"""

import numpy as np
import pytest

import rnsqp
from rnsqp.laws.osc import OSCCommand, OperationalSpaceController
from sims import endlink as S


@pytest.fixture(scope="module")
def arm():
    spec = S.PATHS["inner"]
    system = S.scenario_system(spec)
    return spec, system, S.initial_state(system, spec)


def test_osc_gives_the_wanted_hand_acceleration(arm, rng):
    spec, system, st0 = arm
    surf, path, ramp = S.surface(spec), S.hand_path(spec), S.force_ramp()
    osc = OperationalSpaceController(system, S.HAND, path, ramp, surf, S.AXIS, kp=S.KP, kd=S.KD, kd_normal=S.KD_NORMAL,
                                     rows=(0, 2))
    for k in range(4):
        st = rnsqp.State(st0.q + rng.uniform(-0.05, 0.05, system.nv), rng.normal(scale=0.5, size=system.nv),
                         t=S.T_RAMP + 0.3 * (k + 1))
        cmd = osc.step(st)
        assert isinstance(cmd, rnsqp.Command) and isinstance(cmd, OSCCommand)
        assert cmd.Lambda_cond >= 1.0 and cmd.tau.shape == (system.nu,)
        d = system.dynamics(st.q, st.v)
        p = d.frame_placement(S.HAND).translation
        dp = d.frame_jacobian(S.HAND)[:3] @ st.v
        acc = d.frame_jacobian(S.HAND)[:3] @ cmd.ddq + d.frame_drift(S.HAND)[:3]  # the hand's world acceleration
        n = surf.normal(p)
        t = np.cross(S.AXIS, n)
        pr, vr, ar = path.sample(st.t)
        a_pd = ar + S.KD * (vr - dp) + S.KP * (pr - p)
        a_n = -dp @ surf.hessian(p) @ dp - S.KD_NORMAL * (n @ dp)
        scale = 1.0 + np.abs(a_pd).max() + abs(a_n)
        # the planar model: round-off of the M^-1 and Lambda products (conditions ~10), 1e-9 of the scale
        assert t @ acc == pytest.approx(t @ a_pd, abs=1e-9 * scale)
        assert n @ acc == pytest.approx(a_n, abs=1e-9 * scale)


def test_eq37_law_names_what_it_misses(arm):
    # B fixed needs the point task and its contact; the error names them instead of failing on first use
    from rnsqp.laws.endlink import Eq37Law

    _, system, _ = arm
    with pytest.raises(ValueError, match="point=.*contact="):
        Eq37Law(system, S.LINK_A, force=None)
