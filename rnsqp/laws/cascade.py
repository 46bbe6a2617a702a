"""The pseudoinverse cascade: strict priority by successive null-space projection (Siciliano–Slotine form).

The closed-form reference of a prioritised stack, written as in the paper (Eqs. 18, 30, 37, 41): level k's
least-squares solution is sought in the null space left by levels 1..k-1,

    x_k = x_{k-1} + (A_k P_{k-1})^+ (b_k - A_k x_{k-1}),    P_k = P_{k-1} - (A_k P_{k-1})^+ (A_k P_{k-1}),

with P_0 = I (or a given orthogonal projector, e.g. the reaction null space's P_bm; the recursion keeps P_k an
orthogonal projector only if P_0 is one) and x_0 a given particular solution. The code applies the step as
``x + P (A P)^+ r``, equal to ``x + (A P)^+ r`` for an orthogonal P.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from ..rns import pinv


def pseudoinverse_cascade(levels: Iterable[tuple[np.ndarray, np.ndarray]], x0: np.ndarray,
                          P0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(x, P): the cascade's solution and the null-space projector left after the last level.

    Args:
        levels: (A_k, b_k) per level in priority order, each A_k of shape (r_k, n), b_k of shape (r_k,).
        x0: particular solution the cascade starts from (n,), e.g. Eq. 41's reactionless term.
        P0: orthogonal projector onto the space the levels may use (n, n), e.g. P_bm; default the identity.
    """
    x = np.array(x0, dtype=float)
    n = x.shape[0]
    P = np.eye(n) if P0 is None else np.array(P0, dtype=float)
    for k, (A, b) in enumerate(levels):
        A, b = np.atleast_2d(np.asarray(A, dtype=float)), np.asarray(b, dtype=float)
        if A.shape[1] != n or b.shape != (A.shape[0],):
            raise ValueError(f"pseudoinverse_cascade: level {k + 1} has A{A.shape}, b{b.shape}; expected A (r, {n}), b (r,)")
        AP = A @ P
        APi = pinv(AP)
        x = x + P @ (APi @ (b - A @ x))
        P = P - APi @ AP
    return x, P
