"""Property tests of the RNS algebra (rnsqp/rns.py) over random models, partitions and states.

Models are random serial chains written as MJCF in code (one joint per body, robots/CONVENTIONS.md):
a free-floating or a fixed base, 2–6 hinges about random axes, random link offsets, masses and
box-like inertias. Partitions are random: base rows a slice of the free joint (optionally with the
linear rows eliminated, the attitude partition) or the first hinges of a fixed-base chain; the active
joints a random non-empty subset of the rest, the others passive. Checked at random states:

- the reactionless projector P = I - M_bm^+ M_bm is symmetric and idempotent, and M_bm P = 0;
- the kernel basis is orthonormal, spans ker M_bm (dimension n_active - rank) and M_bm K = 0;
- the reactionless vector field is a unit vector in ker M_bm;
- dM_bm/dt from Pinocchio's Coriolis matrix (Dynamics.Mdot, Schur complement differentiated)
  equals the central finite difference of M_bm along the motion.

Tolerances are relative to the size of the matrices (round-off of an SVD is ~1e-15 |M|; 1e-9 leaves
room for the conditioning of M_bm^+, which rank decisions cap at 1e9 by RANK_TOL).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rnsqp import rns
from rnsqp.system import System

SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
_TMP = Path(tempfile.mkdtemp(prefix="rnsqp-prop-"))


def _inertial(mass: float, dims) -> str:
    a, b, c = dims
    I = (mass / 12.0 * (b * b + c * c), mass / 12.0 * (a * a + c * c), mass / 12.0 * (a * a + b * b))
    return f'<inertial pos="0 0 0" mass="{mass:.6g}" diaginertia="{I[0]:.6g} {I[1]:.6g} {I[2]:.6g}"/>'


@st.composite
def chains(draw):
    """(MJCF text, free base?, hinge names)."""
    free = draw(st.booleans())
    n = draw(st.integers(2, 6))
    unit = st.floats(-1.0, 1.0)
    root_joint = '<freejoint name="root"/>' if free else ""
    body = (f'<body name="b0" pos="0 0 1">{root_joint}'
            f'{_inertial(draw(st.floats(1.0, 50.0)), [draw(st.floats(0.1, 1.0)) for _ in range(3)])}')
    close = "</body>"
    names = []
    for i in range(n):
        axis = [draw(unit) for _ in range(3)]
        if np.linalg.norm(axis) < 0.1:
            axis = [0.0, 0.0, 1.0]
        pos = [draw(st.floats(-0.4, 0.4)) for _ in range(3)]
        names.append(f"j{i}")
        body += (f'<body name="l{i}" pos="{pos[0]:.4g} {pos[1]:.4g} {pos[2]:.4g}">'
                 f'<joint name="j{i}" type="hinge" axis="{axis[0]:.4g} {axis[1]:.4g} {axis[2]:.4g}"/>'
                 f'{_inertial(draw(st.floats(0.2, 5.0)), [draw(st.floats(0.05, 0.5)) for _ in range(3)])}')
        close += "</body>"
    motors = "".join(f'<motor name="{j}" joint="{j}"/>' for j in names)
    xml = (f'<mujoco><compiler angle="radian" inertiafromgeom="false"/><option timestep="0.001" gravity="0 0 0"/>'
           f'<worldbody>{body}{close}</worldbody><actuator>{motors}</actuator></mujoco>')
    return xml, free, names


@st.composite
def cases(draw):
    """A loaded System, a random partition of it and a random state."""
    xml, free, names = draw(chains())
    path = _TMP / f"chain{abs(hash(xml))}.xml"
    path.write_text(xml)
    system = System(path)
    if free:
        attitude = draw(st.booleans())
        if attitude:  # the attitude partition: angular rows, linear rows solved out
            lo = draw(st.integers(3, 5))
            hi = draw(st.integers(lo + 1, 6))
            base, eliminate = [f"root[{lo}:{hi}]"], ["root[0:3]"]
        else:
            lo = draw(st.integers(0, 5))
            hi = draw(st.integers(lo + 1, 6))
            base, eliminate = [f"root[{lo}:{hi}]"], []
        rest = names
    else:
        k = draw(st.integers(1, len(names) - 1))
        base, eliminate, rest = names[:k], [], names[k:]
    mask = draw(st.lists(st.booleans(), min_size=len(rest), max_size=len(rest)))
    if not any(mask):
        mask[0] = True
    active = [j for j, m in zip(rest, mask) if m]
    passive = [j for j, m in zip(rest, mask) if not m]
    part = system.make_partition("random", base=base, active=active, passive=passive, eliminate=eliminate)
    seed = draw(st.integers(0, 2**32 - 1))
    state = system.random_state(np.random.default_rng(seed), speed=draw(st.floats(0.1, 3.0)))
    return system, part, state


@SETTINGS
@given(cases())
def test_projector_kernel_and_vector_field(case):
    system, part, state = case
    M_bm = rns.coupling(system.dynamics(state.q, state.v), part).M_bm
    scale = max(1.0, np.linalg.norm(M_bm, 2))
    P = rns.reactionless_projector(M_bm)
    assert np.allclose(P @ P, P, atol=1e-9), "projector not idempotent"
    assert np.allclose(P, P.T, atol=1e-9), "projector not symmetric"
    assert np.linalg.norm(M_bm @ P) <= 1e-9 * scale, "M_bm P != 0"
    K = rns.kernel_basis(M_bm)
    assert K.shape == (part.n_active, part.n_active - rns.rank(M_bm))
    assert np.allclose(K.T @ K, np.eye(K.shape[1]), atol=1e-10), "kernel basis not orthonormal"
    assert np.linalg.norm(M_bm @ K) <= 1e-9 * scale, "kernel basis not in ker M_bm"
    assert np.allclose(P, K @ K.T, atol=1e-8), "projector is not the orthogonal projector onto the kernel"
    if K.shape[1]:
        n = rns.reactionless_vector_field(M_bm, preferred=np.ones(part.n_active))
        assert abs(np.linalg.norm(n) - 1.0) < 1e-12
        assert np.linalg.norm(M_bm @ n) <= 1e-9 * scale, "vector field not in the Reaction Null Space"


@SETTINGS
@given(cases())
def test_coupling_derivative_matches_finite_differences(case):
    """Central difference with h = 1e-6 s: truncation O(h^2 |d^3 M_bm/dt^3|) ~ 1e-12, round-off
    ~ eps |M_bm| / h ~ 2e-10 |M_bm|; 1e-6 of |M_bm| (1 + |v|) is far above both and far below an error
    in the formula (a missing term is of order |M_bm| |v|)."""
    system, part, state = case
    q, v = state.q, state.v
    dM = rns.coupling(system.dynamics(q, v), part).Mdot_bm
    h = 1e-6
    plus = rns.coupling(system.dynamics(pin.integrate(system.model, q, h * v), v), part, with_derivative=False).M_bm
    minus = rns.coupling(system.dynamics(pin.integrate(system.model, q, -h * v), v), part, with_derivative=False).M_bm
    fd = (plus - minus) / (2 * h)
    M_bm = rns.coupling(system.dynamics(q, v), part, with_derivative=False).M_bm
    tol = 1e-6 * max(1.0, np.linalg.norm(M_bm)) * (1.0 + np.linalg.norm(v))
    assert np.linalg.norm(dM - fd) <= tol, f"|dM_bm/dt - FD| = {np.linalg.norm(dM - fd):.3e} > {tol:.1e} ({part.spec})"
