"""Strict priority with DAQP: which limits bind, from one dense QP per level; the answer, exact on them.

Each tick, for a stack of levels 1..K over x = [dv; lambda] (see :mod:`rnsqp.qp` for the hard rows):

1. Unless the last tick needed step 2, first try the exact hierarchy with no limit active (step 3
   with an empty set). If it keeps every limit it is the answer — a feasible unconstrained
   lexicographic optimum is the constrained one — and no QP is solved. If it breaks exactly one limit,
   that limit is active at the optimum (convexity), and the exact hierarchy with it at its bound is the
   answer if it keeps the others. Most ticks end here.
2. Otherwise find the binding limits: level k is DAQP's dense QP
   ``min sum_i w_i |A_i x - b_i|^2 + eps |x|^2`` (inequality tasks with slack variables) subject to the
   hard rows and to every higher level held at what it achieved (its rows fixed at their values, its
   inequality tasks at their achieved slack), so no lower level can trade a higher one away.
3. Make it exact on that active set: the limits at their bound become equalities and the equality
   hierarchy is solved by successive null spaces (a QR or SVD per level, minimum norm last), as the
   paper's pseudoinverse laws are; kept if it keeps every limit (otherwise the QP's point is kept).

Why not DAQP's own hierarchical mode (``break_points``: the whole stack in one call): measured here,
it is strict only up to its soft-constraint weight ``rho_soft`` — with a heavy lower level (Talos's
posture) it gave up a CoM level by 1.9 m/s^2 that could be met (rho 1e-6), and smaller rho broke the
physics rows instead (1e-9) — and on Talos one call took 3 ms where a dense QP of the same size took
58 µs. It also measures a level's least squares in row-normalised form, which changes the weights.

If the hard rows cannot be kept together (limits that the physics cannot meet, e.g. torque limits too
small to hold gravity), the tick is solved again without the limits and reported as ``relaxed``.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.linalg import lapack as _lapack

from .qp import HardConstraints, Level, Solution, hard_residual, report_solution

_BIG = 1e30  # DAQP's infinity
_PHYSICS_TOL = 1e-9  # E x = f counts as inconsistent beyond this residual (relative to 1 + |f|): DAQP's primal tolerance
_EPS_REL = 1e-9  # minimum-norm regularisation of a level's QP, relative to the largest diagonal entry of its Hessian


class SequentialDAQP:
    """The default solver ``"hqp"``: strict priority by one DAQP dense QP per level, exact on its active set."""

    name = "hqp"

    def __init__(self, primal_tol: float = 1e-9, exact: bool = True):
        import daqp

        self._daqp = daqp
        self.primal_tol, self.exact = primal_tol, exact
        self.last_path = ""  # "exact", "exact, one limit" (no QP solved) or "qp", for profiling and the next tick
        # the last answer was checked here against every limit (to _KEEP_RTOL) and keeps the physics rows by
        # construction (an exact step in ker E): the Controller need not check it again
        self.last_verified = False

    def solve(self, hard: HardConstraints, levels: list[Level]) -> Solution:
        t_start = time.perf_counter()
        self.last_verified = False
        nx = hard.nx if hard.nx is not None else next(r.A.shape[1] for lvl in levels for _, r, _ in lvl)
        physics = scale = None
        if self.exact and self.last_path != "qp":
            physics, scale = _physics_stage(hard, nx), _scale(hard)  # shared by both exact attempts
            x = _exact(np.zeros(nx), hard, levels, None, None, inequality_tasks=False, physics=physics)
            cx = hard.C.dot(x) if hard.C.shape[0] else None  # shared by the checks and the report
            if _keeps_limits(x, hard, levels, scale, cx):
                self.last_path, self.last_verified = "exact", True
                return report_solution(x, hard, levels, time.perf_counter() - t_start, 0, "ok", cx)
            one = _one_limit(x, hard, levels, physics, scale, cx)
            if one is not None:
                self.last_path, self.last_verified = "exact, one limit", True
                return report_solution(one[0], hard, levels, time.perf_counter() - t_start, 0, "ok", one[1])
        self.last_path = "qp"
        status = "ok"
        physics = physics if physics is not None else _physics_stage(hard, nx)
        x, iters = self._sequence(hard, levels, nx, physics)
        if x is None:  # the hard rows cannot all be kept: without the limits, reported as relaxed
            status = "relaxed"
            free = HardConstraints(hard.E, hard.f, np.zeros((0, nx)), np.zeros(0), np.zeros(0), [])
            x, more = self._sequence(free, levels, nx, physics)
            iters += more
        if x is None:  # not even the physics rows: their least squares
            status = "failed"
            x = np.linalg.lstsq(hard.E, hard.f, rcond=None)[0] if hard.E.shape[0] else np.zeros(nx)
        cx = None
        if x is not None and status == "ok" and self.exact:
            x, self.last_verified, cx = _exact_on_active_set(x, hard, levels, 4, physics, scale)
        sol = report_solution(x, hard, levels, time.perf_counter() - t_start, iters, status, cx)
        if len(sol.binding) <= 1:  # the next tick tries the exact paths first again
            self.last_path = "qp, at most one limit bound"
        return sol

    def _sequence(self, hard: HardConstraints, levels: list[Level], nx: int, physics: "_Stage") -> tuple[np.ndarray | None, int]:
        """Level by level, each a dense QP with the higher levels held; None if the hard rows are infeasible.

        The QPs are over z in ``x = x_e + N z`` (``physics``: E's minimum-norm solution and orthonormal kernel),
        so the physics rows hold by construction and each QP has nx - rank(E) variables instead of nx
        (Talos in double support: 32 instead of 50; DAQP's set-up grows with the square). The objective is
        the same: ``|x|^2 = |x_e|^2 + |z|^2`` as x_e is orthogonal to ker E."""
        xe, N = physics
        if hard_residual(xe, hard) > _PHYSICS_TOL:  # E x = f inconsistent: no QP over x could keep it either
            return None, 0
        nz = N.shape[1]
        Cz, shift = hard.C.dot(N), hard.C.dot(xe)
        tasks = [[(r.A.dot(N), r.b - r.A.dot(xe), r.kind, w) for _, r, w in lvl if r.A.shape[0]] for lvl in levels]
        if not nz:  # nothing left to choose: x_e, if it keeps the limits
            inside = np.all(shift <= hard.u + _KEEP_RTOL * (1 + np.abs(hard.u))) and np.all(shift >= hard.l - _KEEP_RTOL * (1 + np.abs(hard.l)))
            return (xe.copy() if inside else None), 0
        # the last level solved holds nothing below it: only the levels above it become rows of later QPs
        last = max((k for k, lvl in enumerate(tasks) if lvl), default=-1)
        blocks = [Cz] + [Az for lvl in tasks[:max(last, 0)] for Az, _, _, _ in lvl]
        A = np.concatenate(blocks) if len(blocks) > 1 else Cz  # 2-D blocks: vstack without its wrapper
        m = A.shape[0]
        bl, bu = np.empty(m), np.empty(m)
        nC = Cz.shape[0]
        # np.clip's values (NaN kept), as two ufuncs without clip's Python wrappers
        np.minimum(np.maximum(hard.l - shift, -_BIG), _BIG, out=bl[:nC])
        np.minimum(np.maximum(hard.u - shift, -_BIG), _BIG, out=bu[:nC])
        sense = np.zeros(m, dtype=np.int32)
        held = nC  # rows [0, held) are constraints of the next QP
        z, iters = None, 0
        for k_level, live in enumerate(tasks):
            if not live:
                continue
            H = np.zeros((nz, nz))
            f = np.zeros(nz)
            ineqs = []
            for Az, bz, kind, w in live:
                if kind == "eq":
                    H += w * Az.T.dot(Az)
                    f -= w * Az.T.dot(bz)
                else:
                    ineqs.append((Az, bz, w))
            H.flat[:: nz + 1] += _EPS_REL * max(1.0, float(H.diagonal().max()))  # the diagonal
            if ineqs:
                y, flag, it = self._with_slacks(H, f, A[:held], bu[:held], bl[:held], sense[:held], ineqs)
            else:
                y, _, flag, info = self._daqp.solve(H, f, A[:held], bu[:held], bl[:held], sense[:held],
                                                    primal_tol=self.primal_tol)
                it = int(info.get("iterations", 0))
            iters += it
            if flag < 0:
                if z is None:
                    return None, iters  # the first QP: the hard rows themselves are infeasible
                break  # a lower level's QP failed numerically: keep what the higher levels gave
            z = np.asarray(y)[:nz]
            if k_level == last:
                break
            for Az, bz, kind, _ in live:  # hold this level at what it achieved
                k = Az.shape[0]
                az = Az.dot(z)
                if kind == "eq":
                    bl[held : held + k] = bu[held : held + k] = az
                else:
                    bl[held : held + k] = -_BIG
                    bu[held : held + k] = np.maximum(bz, az)
                held += k
        if z is None:  # no task rows at all: the minimum-norm point of the hard rows
            y, _, flag, info = self._daqp.solve(np.eye(nz), np.zeros(nz), A[:held], bu[:held], bl[:held], sense[:held],
                                                primal_tol=self.primal_tol)
            iters += int(info.get("iterations", 0))
            if flag < 0:
                return None, iters
            z = np.asarray(y)[:nz]
        return xe + N.dot(z), iters

    def _with_slacks(self, H, f, A, bu, bl, sense, ineqs):
        """A level with inequality tasks ``G x <= h`` (``ineqs``: (G, h, weight)): slacks s >= 0 with
        ``G x - s <= h``, ``w |s|^2``."""
        nx = H.shape[0]
        G = np.vstack([g for g, _, _ in ineqs])
        h = np.concatenate([hh for _, hh, _ in ineqs])
        ws = np.concatenate([np.full(g.shape[0], w) for g, _, w in ineqs])
        ns = G.shape[0]
        Hy = np.zeros((nx + ns, nx + ns))
        Hy[:nx, :nx] = H
        Hy[nx:, nx:] = np.diag(ws)
        fy = np.concatenate([f, np.zeros(ns)])
        Ay = np.zeros((A.shape[0] + 2 * ns, nx + ns))
        Ay[: A.shape[0], :nx] = A
        Ay[A.shape[0] : A.shape[0] + ns, :nx] = G
        Ay[A.shape[0] : A.shape[0] + ns, nx:] = -np.eye(ns)
        Ay[A.shape[0] + ns :, nx:] = np.eye(ns)
        buy = np.concatenate([bu, np.clip(h, -_BIG, _BIG), np.full(ns, _BIG)])
        bly = np.concatenate([bl, np.full(ns, -_BIG), np.zeros(ns)])
        y, _, flag, info = self._daqp.solve(Hy, fy, Ay, buy, bly, np.zeros(Ay.shape[0], dtype=np.int32),
                                            primal_tol=self.primal_tol)
        return y, flag, int(info.get("iterations", 0))


_RANK_RTOL = 1e-10  # relative singular-value threshold (as the cascade's null spaces)
_QR_RTOL = 1e-8  # QR's diagonal is no rank test: below this ratio the SVD decides
_GAP_RTOL = 1e-12  # pivoted QR: dropped diagonal entries below this ratio (with kept ones above _QR_RTOL) are a clear gap
_ACTIVE_RTOL = 1e-7  # a limit within this (relative to 1 + |bound|) of its bound counts as active
_KEEP_RTOL = 1e-9  # the exact point must keep every limit to this (relative to 1 + |bound|)


def _lstsq_null(A: np.ndarray, b: np.ndarray, want_null: bool = True,
                floor: float = 0.0) -> tuple[np.ndarray, np.ndarray | None]:
    """Minimum-norm least-squares solution of ``A z = b`` and an orthonormal basis of ker A.

    LAPACK directly (numpy's wrappers cost more than the factorisations at these sizes, measured): a QR
    factorisation when A has full rank; a QR with column pivoting when it does not and its diagonal shows a
    clear rank gap (kept entries above _QR_RTOL, dropped ones below _GAP_RTOL of the largest: an SVD would
    decide the same), which costs a sixth of the SVD on Talos's rank-deficient level; an SVD with a relative
    rank threshold otherwise. ``want_null=False``: the basis is not needed (the last level), None instead.
    ``floor``: an absolute threshold besides the relative ones — a diagonal entry or singular value at or below
    it counts as zero. A level projected into what the levels above it leave can lose all of its rank: its
    product with the kernel basis is then round-off, which relative tests alone would take as full rank."""
    r, n = A.shape
    if 0 < r <= n:  # wide: A^T = Q R, A z = b solved exactly, ker A = the last n - r columns of Q
        qr, tau, _, info = _lapack.dgeqrf(A.T)
        if info == 0 and _well_ranked(qr, floor):
            return _wide_solve(qr, tau, b, r, n, want_null)
    elif r > n > 0:  # tall: A = Q R, least squares, ker A = {0}
        qr, tau, _, info = _lapack.dgeqrf(A)
        if info == 0 and _well_ranked(qr, floor):
            Q, _, _ = _lapack.dorgqr(qr[:, :n], tau)
            z, _ = _lapack.dtrtrs(qr[:n], Q.T.dot(b), lower=0)
            return z, np.zeros((n, 0))
    if not (r and n):
        return np.zeros(n), (np.eye(n) if want_null else None)
    out = _pivoted(A, b, want_null, floor)
    if out is not None:
        return out
    U, s, Vt, info = _lapack.dgesdd(A)  # numpy's svd wrapper costs more than the factorisation here
    if info != 0:
        U, s, Vt = np.linalg.svd(A, full_matrices=True)
    rank = int(np.count_nonzero(s > max(_RANK_RTOL * s[0], floor))) if s.size and s[0] > 0 else 0
    z = Vt[:rank].T @ ((U[:, :rank].T @ b) / s[:rank])
    return z, (Vt[rank:].T if want_null else None)


def _well_ranked(qr: np.ndarray, floor: float = 0.0) -> bool:
    """R's diagonal (in a QR factorisation's output) has no entry at or below _QR_RTOL of its largest or at or
    below ``floor``, and no NaN. As Python floats: at most a few dozen entries, where two numpy reductions cost
    more than the list."""
    d = np.abs(qr.diagonal()).tolist()
    if not math.isfinite(sum(d)):  # NaN or inf: what d.min() > tol * d.max() rejected
        return False
    return min(d) > max(_QR_RTOL * max(d), floor)


def _wide_solve(qr: np.ndarray, tau: np.ndarray, b: np.ndarray, r: int, n: int, want_null: bool):
    """From the QR of A^T (r <= n, full rank): the minimum-norm solution of A z = b and ker A."""
    y, _ = _lapack.dtrtrs(qr[:r], b, lower=0, trans=1)
    if not want_null or n == r:
        Q, _, _ = _lapack.dorgqr(qr, tau)  # the first r columns suffice
        return Q.dot(y), (np.zeros((n, 0)) if want_null else None)
    full = np.zeros((n, n), order="F")  # Fortran order: LAPACK takes it without a copy
    full[:, :r] = qr
    Q, _, _ = _lapack.dorgqr(full, tau, overwrite_a=1)
    return Q[:, :r].dot(y), Q[:, r:]


def _pivoted(A: np.ndarray, b: np.ndarray, want_null: bool, floor: float = 0.0):
    """Rank-deficient A by a QR with column pivoting, ``A P = Q [R1; 0]``, when its diagonal has a clear gap:
    then A z = b in least squares is ``R1 P^T z = (Q^T b)[:rank]``, full row rank, solved as the wide case
    (same minimum-norm solution and kernel). None when the gap is not clear (the caller's SVD decides)."""
    r, n = A.shape
    qr, jpvt, tau, _, info = _lapack.dgeqp3(A)
    d = np.abs(qr.diagonal())
    if info != 0 or not d[0] > 0:
        return None
    keep = max(_QR_RTOL * d[0], floor)
    rank = int(np.count_nonzero(d > keep))
    if not rank:  # every entry at or below the floor: A is round-off, nothing of it is left
        return np.zeros(n), (np.eye(n) if want_null else None)
    # the dropped entries a clear gap below the kept ones: _GAP_RTOL of the largest, or 1e-4 of the floor when the
    # floor decides (the same 1e4 gap as _QR_RTOL / _GAP_RTOL); otherwise the SVD decides
    if np.any(d[:rank] <= keep) or (rank < d.size and d[rank:].max() > max(_GAP_RTOL * d[0], 1e-4 * floor)):
        return None
    qtb, _, info2 = _lapack.dormqr("L", "T", qr[:, : tau.size], tau, b.reshape(-1, 1), max(1, 64 * n))
    if info2 != 0:
        return None
    W = np.zeros((rank, n))
    W[:, jpvt - 1] = np.where(_below_diagonal(rank, n), 0.0, qr[:rank])  # R1 P^T (np.triu, its mask kept)
    qr2, tau2, _, info3 = _lapack.dgeqrf(W.T)
    if info3 != 0:
        return None
    return _wide_solve(qr2, tau2, qtb[:rank, 0], rank, n, want_null)


_BELOW: dict[tuple[int, int], np.ndarray] = {}


def _below_diagonal(r: int, n: int) -> np.ndarray:
    """The r x n mask of the entries below the diagonal (np.triu's, ``np.tri(r, n, -1)``), kept per shape."""
    m = _BELOW.get((r, n))
    if m is None:
        m = _BELOW[(r, n)] = np.tri(r, n, -1, dtype=bool)
        m.flags.writeable = False
    return m


def exact_on_active_set(x: np.ndarray, hard: HardConstraints, levels: list[Level], repairs: int = 4,
                        physics: "_Stage | None" = None, scale: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
    """The lexicographic minimum-norm solution with the limits active at ``x`` held at their bounds, and
    whether it was kept (True: it keeps every limit; False: ``x`` itself is returned, unchecked).

    Inequality task rows that ``x`` leaves tight or violated are least-squares rows of their level;
    the others are dropped. If the exact point breaks a limit that ``x`` did not hold (DAQP's active
    set was off, e.g. on a badly conditioned tick), that limit joins the active set and the point is
    recomputed, up to ``repairs`` times; if it still breaks a limit, ``x`` itself is returned.
    ``physics``/``scale``: this tick's :func:`_physics_stage` and :func:`_scale`, if already computed.
    """
    return _exact_on_active_set(x, hard, levels, repairs, physics, scale)[:2]


def _exact_on_active_set(x, hard, levels, repairs, physics, scale) -> tuple[np.ndarray, bool, np.ndarray | None]:
    """:func:`exact_on_active_set`, and ``hard.C`` times the kept point (None when x itself is returned)."""
    physics = physics if physics is not None else _physics_stage(hard, x.size)
    if not hard.C.shape[0]:
        return _exact(x, hard, levels, None, None, physics=physics), True, None
    # within _ACTIVE_RTOL of a bound counts as at it (an infinite bound never is: its gap is infinite)
    scale = scale if scale is not None else _scale(hard)
    cx = hard.C.dot(x)
    at_hi = hard.u - cx <= _ACTIVE_RTOL * scale
    at_lo = (cx - hard.l <= _ACTIVE_RTOL * scale) & ~at_hi
    for _ in range(repairs + 1):
        xe = _exact(x, hard, levels, at_hi, at_lo, physics=physics)
        cxe = hard.C.dot(xe)
        over, under = _outside(cxe, hard, _KEEP_RTOL, scale)
        if not (over.any() or under.any()):
            return xe, True, cxe
        at_hi, at_lo = at_hi | over, (at_lo | under) & ~(at_hi | over)
    return x, False, None


def _scale(hard: HardConstraints) -> np.ndarray:
    """Per limit row, ``1 + |l| + |u|`` over the finite bounds: the scale of the relative tolerances."""
    al, au = hard.bound_magnitudes()
    return 1.0 + al + au


def _outside(cx: np.ndarray, hard: HardConstraints, rtol: float, scale: np.ndarray):
    """(over, under): rows of ``cx = C x`` beyond their upper / lower bound by more than ``rtol * scale``
    (an infinite bound never is)."""
    tol = rtol * scale
    return cx - hard.u > tol, hard.l - cx > tol


def _no_active(hard: HardConstraints) -> tuple[np.ndarray, np.ndarray]:
    none = np.zeros(hard.C.shape[0], dtype=bool)
    return none, none


def _one_limit(x: np.ndarray, hard: HardConstraints, levels: list[Level], physics: "_Stage",
               scale: np.ndarray, cx: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """The answer when the unconstrained optimum x breaks exactly one limit (and no task is an inequality).

    Then that limit is active at the constrained optimum (were it slack there, the segment towards x would
    improve some level or the norm while keeping every limit: convexity), so the exact hierarchy with it
    held at its bound is the answer if it keeps the other limits. Measured: a joint-limit row binding on
    97 % of the benchmark's 2,000 space-arm7 ticks; before this path each such tick was a DAQP sequence plus an
    exact step.
    Returns (the answer, ``hard.C`` times it) or None; ``cx``: ``hard.C @ x`` if already computed."""
    if not hard.C.shape[0] or any(r.kind != "eq" for lvl in levels for _, r, _ in lvl):
        return None
    over, under = _outside(hard.C.dot(x) if cx is None else cx, hard, _KEEP_RTOL, scale)  # the test _keeps_limits applies
    if int(over.sum() + under.sum()) != 1:
        return None
    x1 = _exact(x, hard, levels, over, under, inequality_tasks=False, physics=physics)
    cx1 = hard.C.dot(x1)
    return (x1, cx1) if _keeps_limits(x1, hard, levels, scale, cx1) else None


def _keeps_limits(x: np.ndarray, hard: HardConstraints, levels: list[Level], scale: np.ndarray,
                  cx: np.ndarray | None = None) -> bool:
    """x keeps every limit and every inequality task (to _KEEP_RTOL relative); ``cx``: ``hard.C @ x`` if known."""
    if hard.C.shape[0]:
        over, under = _outside(hard.C.dot(x) if cx is None else cx, hard, _KEEP_RTOL, scale)
        if over.any() or under.any():
            return False
    for level in levels:
        for _, rows, _ in level:
            if rows.kind == "ineq" and rows.A.shape[0] and np.any(rows.A.dot(x) > rows.b + _KEEP_RTOL * (1.0 + np.abs(rows.b))):
                return False
    return True


def _floor(A: np.ndarray) -> float:
    """The absolute rank floor of a level's rows ``A`` once projected (:func:`_lstsq_null`): _RANK_RTOL of A's
    largest entry, so a direction the levels above took away (left as round-off, ~eps |A|) is not kept."""
    return _RANK_RTOL * float(np.abs(A).max())


_Stage = tuple[np.ndarray, np.ndarray]  # (x_e, N): a particular solution and an orthonormal basis of what is left


def _physics_stage(hard: HardConstraints, nx: int) -> _Stage:
    """The minimum-norm solution of the physics rows ``E x = f`` and an orthonormal basis of ker E: the
    first stage of every exact attempt on a tick, computed once."""
    if hard.E.shape[0]:
        return _lstsq_null(hard.E, hard.f)
    return np.zeros(nx), np.eye(nx)


def _exact(x: np.ndarray, hard: HardConstraints, levels: list[Level], at_hi: np.ndarray | None, at_lo: np.ndarray | None,
           inequality_tasks: bool = True, physics: _Stage | None = None) -> np.ndarray:
    """Successive null spaces (see above): the physics rows, the limits held at their bounds, then the levels.

    The limits come after the physics rows, in their null space: where both can be kept this is the same
    point as taking them together; where they cannot, the physics is kept and the limits met in least
    squares (the caller's checks then reject the point). ``inequality_tasks=False`` leaves the inequality
    tasks out (the caller checks them afterwards). ``at_hi = at_lo = None``: no limit active."""
    xe, N = physics if physics is not None else _physics_stage(hard, x.size)
    act = None if at_hi is None else at_hi | at_lo
    if act is not None and act.any() and N.shape[1]:
        Ca = hard.C[act]
        z, K = _lstsq_null(Ca.dot(N), np.where(at_hi, hard.u, hard.l)[act] - Ca.dot(xe), floor=_floor(Ca))
        xe, N = xe + N.dot(z), N.dot(K)
    stages = []
    for level in levels:
        blocks_A, blocks_b = [], []
        for _, rows, w in level:
            if not rows.A.shape[0]:
                continue
            A, b = rows.A, rows.b
            if rows.kind == "ineq":
                if not inequality_tasks:
                    continue
                tight = A.dot(x) >= b - _ACTIVE_RTOL * (1.0 + np.abs(b))
                A, b = A[tight], b[tight]
            sw = math.sqrt(w)
            blocks_A.append(sw * A if sw != 1.0 else A)
            blocks_b.append(sw * b if sw != 1.0 else b)
        if blocks_A:
            A = np.concatenate(blocks_A) if len(blocks_A) > 1 else blocks_A[0]  # 2-D (checked rows): vstack's result
            if A.shape[0]:
                stages.append((A, np.concatenate(blocks_b) if len(blocks_b) > 1 else blocks_b[0]))
    for k, (A, b) in enumerate(stages):
        if not N.shape[1]:
            break
        last = k == len(stages) - 1  # no lower level: its kernel is not needed
        z, K = _lstsq_null(A.dot(N), b - A.dot(xe), want_null=not last, floor=_floor(A))
        xe = xe + N.dot(z)
        if not last:
            N = N.dot(K)
    return xe
