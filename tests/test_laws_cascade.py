"""rnsqp.laws.cascade.pseudoinverse_cascade against an independent lexicographic solve.

The physical fact: a prioritised stack solved by successive null-space projection is the lexicographic
optimum — level 1 met exactly when it is consistent (least squares otherwise), level 2 the least-squares
solution inside level 1's null space, and so on — and of all such optima the one closest to x0 (each
correction is minimum norm). The reference solves the same problem another way: orthonormal null-space
bases from scipy's SVD (``null_space``) and ``numpy.linalg.lstsq``'s minimum-norm solutions, no projector.

Tolerance: every matrix a level sees (A_k times the basis left by the levels above) has a condition number of
its nonzero singular values below COND_MAX (checked); a least-squares solution then carries a relative round-off
error of order cond² · eps ≈ 1e3² · 2.2e-16 ≈ 2e-10, so 1e-8 relative leaves a margin of 50. The rank-deficient
levels are exact products of thin factors: their zero singular values are ~1e-16 relative, their nonzero ones
above 1e-3 relative, both far from the 1e-9 rank threshold that pinv and the reference share.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space

from rnsqp.laws.cascade import pseudoinverse_cascade

COND_MAX = 1e3
RTOL = 1e-8
RANK_RTOL = 1e-9  # rnsqp.rns.RANK_TOL


def _low_rank(rng, r: int, n: int, k: int) -> np.ndarray:
    """An r x n matrix of rank k (product of random thin factors)."""
    return rng.normal(size=(r, k)) @ rng.normal(size=(k, n))


def _reference(levels, x0, basis):
    """Lexicographic solve on the deviation d = x - x0 with explicit null-space bases (SVD) and lstsq."""
    x, N = np.array(x0, float), basis
    for A, b in levels:
        M = A @ N
        s = np.linalg.svd(M, compute_uv=False)
        nz = s[s > RANK_RTOL * s[0]] if s.size and s[0] > 0 else s[:0]
        assert nz.size == 0 or nz[0] / nz[-1] < COND_MAX, f"level conditioning {nz[0] / nz[-1]:.3g} too large for RTOL"
        z = np.linalg.lstsq(M, b - A @ x, rcond=RANK_RTOL)[0]
        x = x + N @ z
        K = null_space(M, rcond=RANK_RTOL)
        N = N @ K
    return x, N


def _close(a, b):
    return np.linalg.norm(a - b) <= RTOL * max(1.0, np.linalg.norm(b))


@pytest.mark.parametrize("seed", range(6))
def test_matches_the_lexicographic_optimum_full_rank_and_rank_deficient(seed):
    rng = np.random.default_rng(seed)
    n = 9
    # level 1: 3 rows of rank 2, consistent (b in its range): 7 dims left; level 2: 4 rows of rank 4: 3 left;
    # level 3: 5 rows of rank 2 (rank deficient, inconsistent): least squares, 1 dim left
    A1 = _low_rank(rng, 3, n, 2)
    b1 = A1 @ rng.normal(size=n)
    A2 = rng.normal(size=(4, n))
    b2 = rng.normal(size=4)
    A3 = _low_rank(rng, 5, n, 2)
    b3 = rng.normal(size=5)
    x0 = rng.normal(size=n)
    levels = [(A1, b1), (A2, b2), (A3, b3)]
    x, P = pseudoinverse_cascade(levels, x0)
    x_ref, N = _reference(levels, x0, np.eye(n))
    assert np.linalg.norm(A1 @ x - b1) <= RTOL * np.linalg.norm(b1)  # level 1 consistent: met exactly
    assert _close(x, x_ref)
    assert _close(P, N @ N.T)  # the projector left is onto the null space left by all levels
    assert N.shape[1] == n - 2 - 4 - 2


@pytest.mark.parametrize("seed", range(4))
def test_inconsistent_first_level_and_a_restricted_start(seed):
    """Level 1 inconsistent (least squares); the levels may use only range(P0) (e.g. P_bm), from x0."""
    rng = np.random.default_rng(100 + seed)
    n = 8
    B = np.linalg.qr(rng.normal(size=(n, 6)))[0]  # orthonormal basis of the allowed subspace
    P0 = B @ B.T
    A1 = _low_rank(rng, 4, n, 3)
    b1 = rng.normal(size=4)  # generically not in range(A1 P0)
    A2 = rng.normal(size=(2, n))
    b2 = rng.normal(size=2)
    x0 = rng.normal(size=n)
    levels = [(A1, b1), (A2, b2)]
    x, P = pseudoinverse_cascade(levels, x0, P0)
    x_ref, N = _reference(levels, x0, B)
    assert _close(x, x_ref)
    assert _close(P, N @ N.T)
    assert np.linalg.norm(x - x0 - P0 @ (x - x0)) <= RTOL * np.linalg.norm(x - x0)  # moved only inside range(P0)
    # level 1 is a least-squares optimum over that subspace: the residual is orthogonal to range(A1 P0)
    r = A1 @ x - b1
    assert np.linalg.norm((A1 @ P0).T @ r) <= RTOL * np.linalg.norm(A1) * np.linalg.norm(r) * COND_MAX


def test_a_level_of_the_wrong_width_is_named():
    with pytest.raises(ValueError, match="level 2"):
        pseudoinverse_cascade([(np.eye(3), np.zeros(3)), (np.ones((1, 4)), np.zeros(1))], np.zeros(3))
