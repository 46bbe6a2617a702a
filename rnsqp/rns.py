"""The Reaction Null Space algebra (Nenchev 2013, Sects. 3–4), for any partition.

Notation: b = base rows of the partition, m = its active columns, e = unforced free coordinates
solved out of the base equation. With e empty the coupling inertia is the block ``M[b, m]``
(Eqs. 4–8; Pinocchio's free-flyer rows are in the base frame, linear first). With e given, the
free coordinates obey ``M_ee a_e + M_eb a_b + M_em a_m + ... = 0`` and are eliminated:

    M_bm = M[b, m] - M[b, e] M[e, e]^-1 M[e, m]        (Schur complement)

e.g. for a free-floating robot with only attitude controlled (b = angular rows, e = linear rows)
this is the coupling of the angular momentum about the system CoM, whose kernel (rank n-3) keeps
the base attitude still in physics, which the plain angular rows would not.

All functions are pure: they take a :class:`~rnsqp.dynamics.Dynamics` snapshot (or matrices)
and a :class:`~rnsqp.partition.Partition`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import Dynamics
from .partition import Partition, index_array, index_or_slice

RANK_TOL = 1e-9  # relative singular-value threshold for rank decisions


@dataclass(frozen=True)
class Coupling:
    """The coupling inertia of a partition at one state and its time derivative.

    Attributes:
        M_bm: coupling inertia (n_base x n_active) [kg·m or kg·m² per unit joint rate].
        Mdot_bm: its time derivative along the motion.
        M_b: the base (CRB) inertia over the base rows, free coordinates eliminated.
        partition: the partition it belongs to.
    """

    M_bm: np.ndarray
    Mdot_bm: np.ndarray
    M_b: np.ndarray
    partition: Partition


def _block(M: np.ndarray, rows, cols) -> np.ndarray:
    """``M[rows][:, cols]`` as a new array; rows and cols index arrays or slices (:func:`index_or_slice`). In the
    memory order numpy's column gather gives (Fortran), so that the products with it round as before."""
    if isinstance(rows, slice) and isinstance(cols, slice):
        return M[rows, cols].copy(order="F")
    return M[rows][:, cols]


def _schur(M: np.ndarray, Md: np.ndarray | None, rows, cols, elim):
    """``M[r,c] - M[r,e] M[e,e]^-1 M[e,c]`` and (if Md is given) its time derivative."""
    A = _block(M, rows, cols)
    dA = None if Md is None else _block(Md, rows, cols)
    if len(elim) == 0:
        return A, dA
    Mre, Mee, Mec = M[np.ix_(rows, elim)], M[np.ix_(elim, elim)], M[np.ix_(elim, cols)]
    X = np.linalg.solve(Mee, Mec)  # Mee^-1 Mec
    Y = np.linalg.solve(Mee, Mre.T).T  # Mre Mee^-1
    A = A - Mre @ X
    if Md is None:
        return A, None
    dMre, dMee, dMec = Md[np.ix_(rows, elim)], Md[np.ix_(elim, elim)], Md[np.ix_(elim, cols)]
    dA = dA - dMre @ X + Y @ dMee @ X - Y @ dMec
    return A, dA


def coupling(dyn: Dynamics, partition: Partition, with_derivative: bool = True) -> Coupling:
    """Coupling inertia M_bm (Eqs. 4–8), its derivative, and the base inertia M_b."""
    e = index_array(partition.eliminate)
    if len(e) == 0:  # no Schur complement: plain blocks, by slices where the indices are contiguous
        b, m = index_or_slice(partition.base), index_or_slice(partition.active)
    else:
        b, m = index_array(partition.base), index_array(partition.active)
    Md = dyn.Mdot if with_derivative else None
    M_bm, Mdot_bm = _schur(dyn.M, Md, b, m, e)
    M_b, _ = _schur(dyn.M, None, b, b, e)
    if Mdot_bm is None:
        Mdot_bm = np.full_like(M_bm, np.nan)
    return Coupling(M_bm=M_bm, Mdot_bm=Mdot_bm, M_b=M_b, partition=partition)


def coupling_inertia(dyn: Dynamics, partition: Partition) -> np.ndarray:
    """M_bm (n_base x n_active), Eqs. 4–8, free coordinates eliminated (see module doc)."""
    return coupling(dyn, partition, with_derivative=False).M_bm


def coupling_inertia_of(dyn: Dynamics, partition: Partition, cols: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Coupling inertia and derivative between the partition's base rows and any columns.

    Used for subsystems that are not the partition's active set, e.g. M_br of the task arm in Eq. 30.
    """
    return _schur(dyn.M, dyn.Mdot, index_array(partition.base), index_array(cols), index_array(partition.eliminate))


def coupling_bias(dyn: Dynamics, partition: Partition, forces: np.ndarray | None = None) -> np.ndarray:
    """Bias of the base rows with the free coordinates eliminated: ``h_b - M_be M_ee^-1 h_e``.

    ``forces`` defaults to the full bias h (Coriolis, gravity, springs, dampers); pass e.g. the
    Coriolis part only. This is C_b (+ G_b, elastic terms) of Eqs. 15–18 in the partition's rows.
    """
    h = dyn.h if forces is None else forces
    b, e = index_array(partition.base), index_array(partition.eliminate)
    if len(e) == 0:
        return h[b].copy()
    return h[b] - dyn.M[np.ix_(b, e)] @ np.linalg.solve(dyn.M[np.ix_(e, e)], h[e])


def coupling_momentum(M_bm: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """Coupling momentum L_bm = M_bm dtheta (Eq. 9), in the base rows' coordinates."""
    return M_bm @ dtheta


def imposed_force(c: Coupling, ddtheta: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """Imposed force F_bm = M_bm ddtheta + dM_bm/dt dtheta (Eq. 17) [N, N·m]."""
    return c.M_bm @ ddtheta + c.Mdot_bm @ dtheta


def coupling_kinetic_energy(V_b: np.ndarray, M_bm: np.ndarray, dtheta: np.ndarray) -> float:
    """Coupling kinetic energy V_b^T M_bm dtheta [J] (Sect. 3.1)."""
    return float(V_b @ M_bm @ dtheta)


def pinv(A: np.ndarray, rtol: float = RANK_TOL) -> np.ndarray:
    """Moore–Penrose pseudoinverse; singular values below ``rtol * s_max`` are treated as zero."""
    return np.linalg.pinv(A, rcond=rtol)


def damped_pinv(A: np.ndarray, damping: float) -> np.ndarray:
    """Damped least-squares inverse ``A^T (A A^T + damping^2 I)^-1`` for algorithmic singularities.

    ``damping`` has the units of A's singular values; 0 gives the plain pseudoinverse of a
    full-row-rank A.
    """
    if damping < 0:
        raise ValueError(f"damping must be >= 0, got {damping}")
    if damping == 0:
        return pinv(A)
    return A.T @ np.linalg.inv(A @ A.T + damping**2 * np.eye(A.shape[0]))


def reactionless_projector(M_bm: np.ndarray, rtol: float = RANK_TOL) -> np.ndarray:
    """RNS projector P_bm = I - M_bm^+ M_bm (symmetric, idempotent, rank n - rank M_bm)."""
    n = M_bm.shape[1]
    return np.eye(n) - pinv(M_bm, rtol) @ M_bm


def rank(A: np.ndarray, rtol: float = RANK_TOL) -> int:
    """Numerical rank with the same threshold as :func:`pinv`."""
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > rtol * (s[0] if s.size else 0.0)))


def kernel_basis(M_bm: np.ndarray, rtol: float = RANK_TOL) -> np.ndarray:
    """Orthonormal basis of ker M_bm (n x dim), from the SVD."""
    _, s, vt = np.linalg.svd(M_bm)
    r = int(np.sum(s > rtol * (s[0] if s.size else 0.0)))
    return vt[r:].T.copy()


def reactionless_vector_field(
    M_bm: np.ndarray,
    previous: np.ndarray | None = None,
    preferred: np.ndarray | None = None,
) -> np.ndarray:
    """Unit reactionless vector n_bm in ker M_bm (Eq. 13), with its sign kept continuous.

    For a one-dimensional RNS this is the kernel vector; for a larger one, the projection of
    ``preferred`` (default: ``previous``, else the first kernel vector) onto the kernel. The sign is
    chosen so that ``n_bm . previous >= 0`` (continuity along a path).
    """
    K = kernel_basis(M_bm)
    if K.shape[1] == 0:
        raise ValueError(f"the coupling inertia ({M_bm.shape[0]}x{M_bm.shape[1]}) has a trivial kernel: no reactionless motion")
    if K.shape[1] == 1:
        n = K[:, 0]
    else:
        d = preferred if preferred is not None else previous
        n = K @ (K.T @ d) if d is not None else K[:, 0]
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            n = K[:, 0]
        else:
            n = n / norm
    if previous is not None and n @ previous < 0:
        n = -n
    return n
