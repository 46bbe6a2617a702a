"""rnsqp.laws.reactionless, .vector_field and .references on space-arm7 at a moving state (no simulation).

Physical facts: Eq. 41's form imposes no force on the base (Eq. 17: M_bm ddtheta + dM_bm/dt dtheta = 0) and
lets the RNS input through unchanged inside ker M_bm; Eq. 18 gives the base the wanted acceleration
(M_b dV_b + M_bm ddtheta + C_b = F_ext); the vector field's direction is a unit kernel vector of M_bm whose
sign follows the previous tick. Tolerance: M_bm of space-arm7 has full row rank at this state (condition
number checked < 1e3), so these pseudoinverse solutions are exact up to cond · eps · scale ≈ 1e-13 relative;
1e-9 relative leaves a wide margin and still fails on any wrong term (those are O(1) relative).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import rnsqp
from rnsqp.laws.reactionless import BaseAccelerationLaw, ReactionlessLaw
from rnsqp.laws.references import SineSpeed, SineSquaredSwing, SmoothRamp
from rnsqp.laws.vector_field import ReactionlessPath, ReactionlessVectorField
from rnsqp.rns import coupling, coupling_bias, reactionless_projector
from rnsqp.system import State
from rnsqp.tasks import Reactionless

TOL = 1e-9


@pytest.fixture(scope="module")
def arm7():
    return rnsqp.load("space-arm7")


def _ctx(system, partition, seed=0, t=0.0):
    rng = np.random.default_rng(seed)
    st = system.keyframe()
    v = st.v.copy()
    v[list(partition.active)] = rng.normal(0.0, 0.5, partition.n_active)
    v[:6] = rng.normal(0.0, 0.05, 6)
    ctx = rnsqp.Controller(system, Reactionless(partition)).context(State(q=st.q.copy(), v=v, t=t))
    s = np.linalg.svd(ctx.coupling(partition).M_bm, compute_uv=False)
    assert s[0] / s[-1] < 1e3
    return ctx


def test_eq41_form_imposes_no_force_and_keeps_the_rns_input(arm7):
    p = arm7.partition("base")
    ctx = _ctx(arm7, p)
    a = np.random.default_rng(1).normal(size=p.n_active)
    dd = ReactionlessLaw(p, lambda ctx: a)(ctx)
    c = ctx.coupling(p)
    th = ctx.state.v[list(p.active)]
    F_bm = c.M_bm @ dd + c.Mdot_bm @ th  # Eq. 17
    assert np.linalg.norm(F_bm) <= TOL * np.linalg.norm(c.Mdot_bm @ th)
    P = reactionless_projector(c.M_bm)
    assert np.linalg.norm(P @ dd - P @ a) <= TOL * np.linalg.norm(a)


def test_eq18_gives_the_base_the_wanted_acceleration(arm7):
    p = arm7.partition("attitude")
    ctx = _ctx(arm7, p, seed=2)
    dV = np.array([0.3, -0.2, 0.1])  # rad/s², base angular acceleration asked by a (stub) attitude task
    F_ext = np.array([0.0, 0.5, 0.0])  # N·m
    law = BaseAccelerationLaw(p, SimpleNamespace(rows=lambda ctx: SimpleNamespace(b=dV)), lambda ctx: np.zeros(p.n_active),
                              F_ext=F_ext)
    dd = law(ctx)
    c = ctx.coupling(p)
    lhs = c.M_b @ dV + c.M_bm @ dd + coupling_bias(ctx.dyn, p)  # the base rows of the equation of motion (Eq. 16)
    assert np.linalg.norm(lhs - F_ext) <= TOL * (np.linalg.norm(c.M_b @ dV) + np.linalg.norm(F_ext))
    with pytest.raises(ValueError, match="F_ext"):
        BaseAccelerationLaw(p, None, None, F_ext=np.zeros(6))


def test_vector_field_direction_is_a_unit_kernel_vector_with_a_continuous_sign(arm7):
    p = arm7.partition("base")
    hint = np.zeros(p.n_active)
    hint[-1] = -1.0
    vf = ReactionlessVectorField(p, kv=40.0, profile=SmoothRamp(0.6, 0.3), initial=hint)
    ctx = _ctx(arm7, p, seed=3, t=0.1)
    n = vf.direction(ctx)
    M = ctx.coupling(p).M_bm
    assert abs(np.linalg.norm(n) - 1.0) <= TOL and np.linalg.norm(M @ n) <= TOL * np.linalg.norm(M)
    assert n @ hint >= 0.0  # the sign follows the hint (then the previous tick)
    th = ctx.state.v[list(p.active)]
    assert np.allclose(vf(ctx), 40.0 * (SmoothRamp(0.6, 0.3)(0.1) * n - th), rtol=0, atol=1e-12)
    vf.prev = -n  # a previous tick pointing the other way: the sign flips with it on the next tick
    ctx2 = _ctx(arm7, p, seed=3, t=0.2)
    assert vf.direction(ctx2) @ n < 0.0
    vf.reset()
    assert vf.direction(ctx2) @ hint >= 0.0
    with pytest.raises(ValueError, match="initial"):
        ReactionlessVectorField(p, kv=1.0, profile=SmoothRamp(1.0, 1.0), initial=np.zeros(3))


def test_references_rates_are_the_derivatives_of_their_values():
    """Central differences, h = 1e-5 s: truncation error ~ h² |d³q| ≈ 1e-10 here, round-off ~ eps/h ≈ 1e-11."""
    sw = SineSquaredSwing(np.array([0.1, -0.2]), np.array([0.6, 0.8]), 0.3, 4.0)
    h = 1e-5
    for t in (0.0, 0.7, 2.9):
        q, dq, ddq = sw.sample(t)
        (qp, dqp, _), (qm, dqm, _) = sw.sample(t + h), sw.sample(t - h)
        assert np.allclose((qp - qm) / (2 * h), dq, atol=1e-8)
        assert np.allclose((dqp - dqm) / (2 * h), ddq, atol=1e-8)
    assert np.allclose(sw.sample(0.0)[0], sw.q0) and np.allclose(sw.sample(2.0)[0], sw.q0 + 0.3 * sw.direction)
    ramp = SmoothRamp(0.6, 0.3)
    assert ramp(-1.0) == 0.0 and ramp(0.3) == pytest.approx(0.6) and ramp(5.0) == pytest.approx(0.6)
    assert ramp(0.15) == pytest.approx(0.3)  # smoothstep is symmetric about the middle
    with pytest.raises(ValueError, match="ramp"):
        SmoothRamp(1.0, 0.0)


def test_reactionless_path_is_the_integral_curve_of_eq13_and_its_tool_image(arm7):
    """ReactionlessPath: theta(t) moves along b(t) n_bm(theta) (so M_bm dtheta = 0: the base stays still) and
    sample(t) is the tool's position on it, with the rate J_tool dtheta.

    Tolerances: RK4 at h = 10 ms on a field that turns on a ~1 s time scale is exact to ~h^4 ~ 1e-8 relative
    over the run; the cubic splines' derivatives are off by ~h^3 |d^4 x| / 24 ~ 1e-7 (|d^4 theta| ~ B w^3 ~ 4
    rad/s^4 at B = 2 rad/s, w = 1.25 rad/s), their values by 5 h^4 |d^4 x| / 384 ~ 1e-12 m, the central
    difference (delta 1e-4 s) by delta^2 |d^3 theta| ~ 1e-8.
    1e-5 relative leaves a margin; a wrong sign, scale or a missing b(t) is O(1)."""
    p, st = arm7.partition("base"), arm7.keyframe()
    b = SineSpeed(2.0, 5.0)
    path = ReactionlessPath(arm7, p, b, "tool", st, h=0.01)
    d = 1e-4
    assert np.allclose(path.theta(0.0), st.q[7:], rtol=0, atol=1e-15)  # starts at the given joints
    for t in (0.8037, 2.1051, 3.7093):  # between the RK4 nodes: the splines interpolate
        th = path.theta(t)
        q = st.q.copy()
        q[7:] = th  # the free joint's 7 coordinates come first
        dyn = arm7.dynamics(q, np.zeros(arm7.nv))
        M = coupling(dyn, p, with_derivative=False).M_bm
        rate = (path.theta(t + d) - path.theta(t - d)) / (2 * d)
        assert np.linalg.norm(M @ rate) <= 1e-5 * np.linalg.norm(M) * np.linalg.norm(rate)  # reactionless
        assert abs(np.linalg.norm(rate) - abs(b(t))) <= 1e-5 * abs(b(t))  # at speed |b(t)| (n_bm is unit)
        x, dx, _ = path.sample(t)
        assert np.allclose(x, dyn.frame_placement("tool").translation, rtol=0, atol=1e-9)
        J = dyn.frame_jacobian("tool")[:3, list(p.active)]
        assert np.linalg.norm(dx - J @ rate) <= 1e-5 * np.linalg.norm(J @ rate)
    with pytest.raises(ValueError, match="t must be"):
        path.sample(-1.0)
