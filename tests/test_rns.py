"""The RNS algebra (Sects. 3–4) for every robot and partition, at random states."""

import numpy as np
import pinocchio as pin
import pytest

import rnsqp
from rnsqp import closed_form as cf
from rnsqp.rns import (coupling, damped_pinv, imposed_force, kernel_basis, pinv, rank,
                       reactionless_projector, reactionless_vector_field)

from conftest import robots_with_partitions

PAIRS = robots_with_partitions()


def _states(system, rng, k=5):
    return [system.random_state(rng, speed=0.5) for _ in range(k)]


@pytest.mark.parametrize("name,pname", PAIRS)
def test_projector_properties(name, pname, rng):
    system = rnsqp.load(name)
    part = system.partition(pname)
    for st in _states(system, rng):
        c = coupling(system.dynamics(st.q, st.v), part)
        P = reactionless_projector(c.M_bm)
        scale = np.abs(c.M_bm).max()
        # RNS: the projector's range is in the kernel of the coupling inertia
        assert np.abs(c.M_bm @ P).max() <= 1e-10 * scale
        # symmetric and idempotent up to round-off amplified by cond(M_bm) (~1e6 at worst here)
        tol = 1e-15 * np.linalg.cond(c.M_bm) * 100
        np.testing.assert_allclose(P, P.T, atol=max(tol, 1e-12))
        np.testing.assert_allclose(P @ P, P, atol=max(tol, 1e-12))
        # rank n minus the base rows (at a generic random state M_bm has full rank); a projector's
        # eigenvalues are 0 or 1, so its rank is its trace
        r = min(part.n_base, part.n_active)
        assert rank(c.M_bm) == r
        assert round(float(np.trace(P))) == part.n_active - r
        assert kernel_basis(c.M_bm).shape == (part.n_active, part.n_active - r)


@pytest.mark.parametrize("name,pname", PAIRS)
def test_eq11_components_are_orthogonal(name, pname, rng):
    system = rnsqp.load(name)
    part = system.partition(pname)
    for st in _states(system, rng):
        c = coupling(system.dynamics(st.q, st.v), part)
        V_b = rng.normal(size=part.n_base)
        dtheta_a = rng.normal(size=part.n_active)
        u, w = cf.eq11_joint_velocity(c.M_bm, c.M_b, V_b, dtheta_a)
        assert abs(u @ w) <= 1e-10 * np.linalg.norm(u) * np.linalg.norm(dtheta_a)
        # the particular component imposes exactly -M_b V_b (when M_bm has full row rank); the
        # null component imposes nothing
        if part.n_active >= part.n_base:
                np.testing.assert_allclose(c.M_bm @ u, -c.M_b @ V_b, rtol=1e-8, atol=1e-10 * np.abs(c.M_b @ V_b).max())
        assert np.abs(c.M_bm @ w).max() <= 1e-10 * np.abs(c.M_bm).max() * np.linalg.norm(dtheta_a)


@pytest.mark.parametrize("name,pname", PAIRS)
def test_coupling_derivative_equals_finite_difference(name, pname, rng):
    # dM_bm/dt dtheta (from Pinocchio's Coriolis matrix) equals a central difference of M_bm along v.
    system = rnsqp.load(name)
    part = system.partition(pname)
    eps = 1e-6
    for st in _states(system, rng, k=3):
        c = coupling(system.dynamics(st.q, st.v), part)
        qp = pin.integrate(system.model, st.q, eps * st.v)
        qm = pin.integrate(system.model, st.q, -eps * st.v)
        zero = np.zeros(system.nv)
        dM = (coupling(system.dynamics(qp, zero), part, False).M_bm
              - coupling(system.dynamics(qm, zero), part, False).M_bm) / (2 * eps)
        # central difference: truncation O(eps^2) plus round-off O(1e-16/eps) relative to |M_bm|
        np.testing.assert_allclose(c.Mdot_bm, dM, rtol=1e-5, atol=1e-6 * np.abs(c.M_bm).max())
        th = st.v[list(part.active)]
        F = imposed_force(c, np.zeros(part.n_active), th)
        np.testing.assert_allclose(F, dM @ th, rtol=1e-5, atol=1e-6 * np.abs(c.M_bm).max() * np.abs(th).max())


def test_attitude_partition_is_angular_momentum_about_the_com():
    # With linear rows eliminated, M_bm dtheta is the angular momentum the joints impose about the CoM:
    # a reactionless joint velocity then leaves the base angular velocity at zero (zero total momentum).
    system = rnsqp.load("space-arm7")
    part = system.partition("attitude")
    st = system.keyframe()
    dyn = system.dynamics(st.q, st.v)
    c = coupling(dyn, part)
    n = reactionless_vector_field(c.M_bm, preferred=np.ones(part.n_active))
    v = np.zeros(system.nv)
    v[list(part.active)] = n
    # base velocity from zero momentum (6 base rows)
    v[:6] = -np.linalg.solve(dyn.M[:6, :6], dyn.M[:6, 6:] @ n)
    assert np.abs(v[3:6]).max() < 1e-12 * np.abs(v[:3]).max() + 1e-14
    assert np.abs(v[:3]).max() > 1e-4  # the base translates: only attitude is reactionless


def test_vector_field_sign_is_continuous(rng):
    system = rnsqp.load("space-arm7")
    part = system.partition("base")
    st = system.keyframe()
    prev = None
    q = st.q
    for _ in range(20):
        c = coupling(system.dynamics(q, np.zeros(system.nv)), part, False)
        n = reactionless_vector_field(c.M_bm, previous=prev)
        if prev is not None:
            assert n @ prev > 0.9  # small step: the field turns little and never flips
        prev = n
        v = np.zeros(system.nv)
        v[list(part.active)] = 0.01 * n
        q = pin.integrate(system.model, q, v)


def test_damped_inverse_is_bounded_at_an_algorithmic_singularity():
    A = np.array([[1.0, 0.0, 0.0], [0.0, 1e-9, 0.0]])  # rank loss of the coupling inertia
    assert np.abs(damped_pinv(A, 1e-3)).max() < 1e3
    np.testing.assert_allclose(damped_pinv(A, 0.0), pinv(A))
    with pytest.raises(ValueError):
        damped_pinv(A, -1.0)


def test_integrated_reactionless_path_conserves_zero_coupling_momentum():
    # Eq. 13 integrated with RK4: along the path M_bm dtheta stays 0 and the base does not turn,
    # while the joints move at the commanded speed (the tool's path is printed).
    from rnsqp.paths import integrate_reactionless_path

    system = rnsqp.load("space-arm7")
    part = system.partition("base")
    path = integrate_reactionless_path(system, part, system.keyframe(), speed=0.5, duration=1.0, dt=0.01, frame="tool")
    for q, v in zip(path.q[::10], path.v[::10]):
        c = coupling(system.dynamics(q, v), part, False)
        assert np.abs(c.M_bm @ v[list(part.active)]).max() < 1e-10
    R0 = pin.Quaternion(*path.q[0, 3:7]).matrix()
    R1 = pin.Quaternion(*path.q[-1, 3:7]).matrix()
    assert np.degrees(np.linalg.norm(pin.log3(R0.T @ R1))) < 1e-9
    travel = np.sum(np.linalg.norm(np.diff(path.frame_positions, axis=0), axis=1))
    print(f"tool travel along the reactionless path: {travel:.3f} m")
    joint_travel = np.sum(np.linalg.norm(np.diff(path.q[:, 7:], axis=0), axis=1))
    assert abs(joint_travel - 0.5 * 1.0) < 1e-3  # |dtheta| = speed, so the joint path length is speed * T
