"""Algorithmic singularities: configurations where the coupling inertia M_bm of a partition loses rank.

Near them the pseudoinverse laws (Eqs. 18, 23, 30) ask for unbounded joint accelerations; the study of S1–S4
(jobs/singularity.py, docs/singularities.md) finds one per robot with :func:`find_singular` and runs the laws
through it. ``sigma`` are singular values of M_bm [kg·m or kg·m²]; configurations in Pinocchio coordinates.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from ..rns import coupling


def q_index(system, dofs) -> np.ndarray:
    """Configuration indices of scalar dofs (velocity indices; after any free joint's quaternion)."""
    return np.array([d + system._q_offset(d) for d in dofs], dtype=int)


def relative_sigma_min(system, partition, q: np.ndarray) -> tuple[float, float]:
    """(sigma_min / sigma_max, sigma_min) of M_bm at q (zero velocity)."""
    M = coupling(system.dynamics(q, np.zeros(system.nv)), partition, with_derivative=False).M_bm
    s = np.linalg.svd(M, compute_uv=False)
    return float(s[-1] / s[0]), float(s[-1])


def find_singular(system, partition, starts: int = 3, seed: int = 0, range_margin: float = 0.05) -> np.ndarray:
    """A configuration where M_bm is rank deficient: minimise sigma_min/sigma_max over the active joints.

    Nelder–Mead from the home keyframe and from ``starts - 1`` seeded perturbations of it (N(0, 0.5 rad)),
    inside the joint ranges less ``range_margin`` [rad]; the best is returned (a full configuration).
    """
    home = system.keyframe("home").q
    qi = q_index(system, partition.active)
    lo = system.model.lowerPositionLimit[qi] + range_margin
    hi = system.model.upperPositionLimit[qi] - range_margin
    rng = np.random.default_rng(seed)

    def f(x):
        q = home.copy()
        q[qi] = x
        return relative_sigma_min(system, partition, q)[0]

    best = None
    for k in range(starts):
        x0 = home[qi] if k == 0 else np.clip(home[qi] + rng.normal(0.0, 0.5, qi.size), lo, hi)
        res = minimize(f, x0, method="Nelder-Mead", bounds=list(zip(lo, hi)),
                       options={"maxiter": 4000, "xatol": 1e-10, "fatol": 1e-15})
        if best is None or res.fun < best.fun:
            best = res
    q = home.copy()
    q[qi] = best.x
    return q
