"""Strict priority in one solver call: the whole stack as one hierarchical least-squares problem (DAQP).

DAQP solves a lexicographic hierarchy of two-sided rows ``bl_k <= A_k y <= bu_k`` in one C call
(``break_points`` separate the levels; the first level is hard). The stack maps onto it as

    level 0 (hard):  E x = f,  l <= C x <= u,  and the residual definitions below
    level k:         the rows of stack level k (equalities ``A x = b``, inequalities ``A x <= b``)
    last level:      x = 0 (the minimum-norm choice among what is left, as in the paper's pseudoinverses)

so every lower level keeps each higher level's optimal residual (strict priority), and with nothing
binding the result is the paper's pseudoinverse law.

Why residual variables: DAQP normalises every row before it measures a residual, so a level's least
squares are ``sum_i (a_i x - b_i)^2 / |a_i|^2``, not ``|A x - b|^2`` (measured: the two minimisers differ
by O(1) on random levels). They agree when every row of a level is a unit row and the weights are
equal (posture and joint-acceleration rows, ``TaskRows.unit_rows``). Any other level gets residual
variables e: the hard row ``sqrt(w) (A x - b) - e = 0`` (``<= 0`` for an inequality) and the level row
``e = 0`` (``e <= 0``), whose unit rows make DAQP's metric the plain weighted one.

The problem's shape (rows per task, which levels carry residual variables) is fixed for a given stack,
so its template — the constant identity blocks and bounds — is built once and each tick only writes
the task, physics and limit rows into it.

DAQP's hierarchy is strict only up to its soft-constraint weight ``rho_soft``: a higher level gives
way by ~rho times the pull of the levels below (measured: 1e-9 to 1e-7 relative in q-dot-dot against
the paper's laws with rho = 1e-9, more with DAQP's default 1e-6; below 1e-10 DAQP stops converging on
some stacks, and 1e-9 broke Talos's physics rows on some ticks). So DAQP is used
for what an active-set method is for — which limits bind — and the answer is then made exact on that
active set: the limits at their bound become equalities, and the equality hierarchy is solved by
successive null spaces (an SVD per level, minimum norm last), as the paper's pseudoinverse laws are.
The exact point is kept if it keeps every limit (within 1e-9 relative); otherwise DAQP's point is.

If the hard level is infeasible (limits that cannot be kept together with the physics), the tick is
solved again with the limits moved to a least-squares level just below the physics rows, and
reported as ``relaxed``; if the physics rows themselves are inconsistent they too become least squares.
DAQP's hierarchical mode starts each call from an empty active set: marking last tick's active rows
did not reduce its iterations (measured), so there is no warm start to keep.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .qp import HardConstraints, Level, Solution, report_solution

_BIG = 1e30  # DAQP's infinity
_EPS_REL = 1e-9  # minimum-norm regularisation of the objective, relative to its largest diagonal entry


@dataclass
class _Slot:
    """Where one block of rows lives in the DAQP problem."""

    start: int
    stop: int
    kind: str  # "eq" or "ineq"
    scale: float = 1.0  # sqrt(weight) for residual-variable rows, 1 otherwise


class _Template:
    """The DAQP problem for one shape of stack: constant blocks written once, slots for the rest.

    The last stack level, when it has equality rows only, is DAQP's objective ``1/2 y^T H y + f^T y``
    (``H = sum_i w_i A_i^T A_i + eps I``: its plain weighted least squares, and the minimum-norm choice
    through eps) rather than soft rows: measured on Talos (50 variables, one weighted level), DAQP's
    dense QP took 58 µs where the same level as soft rows plus a minimum-norm level took 3 ms.
    """

    def __init__(self, nx: int, n_f: int, n_c: int, levels: list[Level], relax: int):
        self.nx = nx
        # level numbers: 0 hard; when relaxed, the limits (1) and the physics (1, limits 2) come first
        lv_E = 0 if relax < 2 else 1
        lv_C = 0 if relax == 0 else lv_E + 1
        first = max(lv_E, lv_C) + 1
        live = [k for k, lvl in enumerate(levels) if any(r.A.shape[0] for _, r, _ in lvl)]
        last = live[-1] if live else None
        self.objective = last is not None and all(r.kind == "eq" for _, r, _ in levels[last])
        soft_levels = [k for k in range(len(levels)) if not (self.objective and k == last)]
        plan: list[tuple[int, str, object]] = []  # (DAQP level, role, payload)
        if n_f:
            plan.append((lv_E, "E", n_f))
        if n_c:
            plan.append((lv_C, "C", n_c))
        e_off = 0
        for k in soft_levels:
            level = levels[k]
            resid = not _plain(level)
            for name, rows, w in level:
                r = rows.A.shape[0]
                if not r:
                    continue
                if resid:  # hard definition rows over [x, e] and the level's unit rows on e
                    plan.append((0, "def", (name, r, rows.kind, float(np.sqrt(w)), e_off)))
                    plan.append((first + k, "e", (name, r, rows.kind, e_off)))
                    e_off += r
                else:
                    plan.append((first + k, "rows", (name, r, rows.kind)))
        n_levels = first + len(levels)
        if not self.objective:  # minimum norm as the last soft level
            plan.append((n_levels, "x", nx))
            n_levels += 1
        ny = nx + e_off
        self.objective_tasks = [(name, w) for name, r, w in levels[last] if r.A.shape[0]] if self.objective else []
        order = sorted(range(len(plan)), key=lambda i: plan[i][0])  # stable: order inside a level kept
        m = sum(_nrows(plan[i]) for i in order)
        self.A = np.zeros((m, ny))
        self.bl, self.bu = np.zeros(m), np.zeros(m)
        self.H, self.f = np.zeros((ny, ny)), np.zeros(ny)
        counts = np.zeros(n_levels, dtype=np.int32)
        self.E_rows = self.C_rows = None
        rows_slot: dict[str, _Slot] = {}
        i = 0
        for j in order:
            lv, role, pay = plan[j]
            r = _nrows(plan[j])
            sl = slice(i, i + r)
            if role == "E":
                self.E_rows = sl
            elif role == "C":
                self.C_rows = sl
            elif role == "x":
                self.A[sl, :nx] = np.eye(nx)
            elif role == "def":
                name, _, kind, sw, off = pay
                self.A[np.arange(i, i + r), nx + off + np.arange(r)] = -1.0
                if kind == "ineq":
                    self.bl[sl] = -_BIG
                rows_slot[name] = _Slot(i, i + r, kind, sw)
            elif role == "e":
                name, _, kind, off = pay
                self.A[np.arange(i, i + r), nx + off + np.arange(r)] = 1.0
                if kind == "ineq":
                    self.bl[sl] = -_BIG
            else:  # plain task rows
                name, _, kind = pay
                if kind == "ineq":
                    self.bl[sl] = -_BIG
                rows_slot[name] = _Slot(i, i + r, kind)
            counts[lv] += r
            i += r
        self.rows_slot = rows_slot
        # trailing empty levels would make DAQP expect rows that are not there
        while counts.size > 1 and counts[-1] == 0:
            counts = counts[:-1]
        self.break_points = np.cumsum(counts).astype(np.int32)
        self.sense = np.zeros(m, dtype=np.int32)
        self.diag = np.arange(ny)

    def fill(self, hard: HardConstraints, levels: list[Level]) -> None:
        A, bl, bu, nx = self.A, self.bl, self.bu, self.nx
        if self.E_rows is not None:
            A[self.E_rows, :nx] = hard.E
            bl[self.E_rows] = hard.f
            bu[self.E_rows] = hard.f
        if self.C_rows is not None:
            A[self.C_rows, :nx] = hard.C
            np.clip(hard.l, -_BIG, _BIG, out=bl[self.C_rows])
            np.clip(hard.u, -_BIG, _BIG, out=bu[self.C_rows])
        objective = []
        for level in levels:
            for name, rows, w in level:
                s = self.rows_slot.get(name)
                if s is None:
                    if rows.A.shape[0]:
                        objective.append((rows, w))
                    continue
                if s.scale == 1.0:
                    A[s.start : s.stop, :nx] = rows.A
                    bu[s.start : s.stop] = rows.b
                else:
                    np.multiply(rows.A, s.scale, out=A[s.start : s.stop, :nx])
                    np.multiply(rows.b, s.scale, out=bu[s.start : s.stop])
                if s.kind == "eq":
                    bl[s.start : s.stop] = bu[s.start : s.stop]
        H, f = self.H, self.f
        H[:nx, :nx] = 0.0
        f[:nx] = 0.0
        for rows, w in objective:
            H[:nx, :nx] += w * (rows.A.T @ rows.A)
            f[:nx] -= w * (rows.A.T @ rows.b)
        # eps: the minimum-norm choice (made exact afterwards) without spoiling H's conditioning
        eps = _EPS_REL * max(1.0, float(H.diagonal()[:nx].max()) if objective else 1.0)
        H[self.diag, self.diag] += eps


def _nrows(entry) -> int:
    _, role, pay = entry
    return pay if isinstance(pay, int) else pay[1]


def _plain(level: Level) -> bool:
    """Unit rows and one weight: DAQP's normalised least squares are then the plain ones."""
    live = [(rows, w) for _, rows, w in level if rows.A.shape[0]]
    return all(rows.unit_rows for rows, _ in live) and len({w for _, w in live}) <= 1


class OneCallHierarchy:
    """The default solver: the whole strict hierarchy in one DAQP call per tick (see module doc)."""

    name = "hqp"

    def __init__(self, primal_tol: float = 1e-9, rho_soft: float = 1e-6, exact: bool = True):
        import daqp

        self._daqp = daqp
        # DAQP keeps a higher level's rows only up to a give of ~rho_soft; the exact step removes it. A
        # smaller rho is not better: with 1e-9, DAQP's point broke Talos's physics rows by 2e-6 relative
        # on 5 of 100 ticks (measured); its default, 1e-6, kept them to 1e-15.
        self.primal_tol, self.rho_soft, self.exact = primal_tol, rho_soft, exact
        self._templates: dict[tuple, _Template] = {}

    def solve(self, hard: HardConstraints, levels: list[Level]) -> Solution:
        t_start = time.perf_counter()
        nx = hard.nx if hard.nx is not None else next(r.A.shape[1] for lvl in levels for _, r, _ in lvl)
        status = "ok"
        y, flag, iters = self._call(hard, levels, nx, relax=0)
        if flag < 0:  # the hard rows cannot all be kept: limits first, then the physics, as least squares
            status = "relaxed"
            y, flag, iters = self._call(hard, levels, nx, relax=1)
            if flag < 0:
                y, flag, iters = self._call(hard, levels, nx, relax=2)
        failed = flag < 0 or not np.all(np.isfinite(y))
        x = np.zeros(nx) if failed else y[:nx]
        if not failed and status == "ok" and self.exact:
            x = exact_on_active_set(x, hard, levels)
        return report_solution(x, hard, levels, time.perf_counter() - t_start, iters, "failed" if failed else status)

    def _call(self, hard: HardConstraints, levels: list[Level], nx: int, relax: int):
        key = (relax, nx, hard.E.shape[0], hard.C.shape[0],
               tuple(tuple((n, r.A.shape[0], r.kind, r.unit_rows, w) for n, r, w in lvl) for lvl in levels))
        tpl = self._templates.get(key)
        if tpl is None:
            tpl = self._templates[key] = _Template(nx, hard.E.shape[0], hard.C.shape[0], levels, relax)
        tpl.fill(hard, levels)
        y, _, flag, info = self._daqp.solve(tpl.H, tpl.f, tpl.A, tpl.bu, tpl.bl, tpl.sense,
                                            break_points=tpl.break_points, primal_tol=self.primal_tol,
                                            rho_soft=self.rho_soft)
        return np.asarray(y), int(flag), int(info.get("iterations", 0))


_RANK_RTOL = 1e-10  # relative singular-value threshold (as the cascade's null spaces)
_ACTIVE_RTOL = 1e-7  # a limit within this (relative to 1 + |bound|) of its bound counts as active
_KEEP_RTOL = 1e-9  # the exact point must keep every limit to this (relative to 1 + |bound|)


def _lstsq_null(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-norm least-squares solution of ``A z = b`` and an orthonormal basis of ker A (one SVD)."""
    U, s, Vt = np.linalg.svd(A, full_matrices=True)
    r = int(np.count_nonzero(s > _RANK_RTOL * s[0])) if s.size and s[0] > 0 else 0
    z = Vt[:r].T @ ((U[:, :r].T @ b) / s[:r])
    return z, Vt[r:].T


def exact_on_active_set(x: np.ndarray, hard: HardConstraints, levels: list[Level], repairs: int = 4) -> np.ndarray:
    """The lexicographic minimum-norm solution with the limits active at ``x`` held at their bounds.

    Inequality task rows that ``x`` leaves tight or violated are least-squares rows of their level;
    the others are dropped. If the exact point breaks a limit that ``x`` did not hold (DAQP's active
    set was off, e.g. on a badly conditioned tick), that limit joins the active set and the point is
    recomputed, up to ``repairs`` times; if it still breaks a limit, ``x`` itself is returned.
    """
    nC = hard.C.shape[0]
    at_hi = at_lo = np.zeros(nC, dtype=bool)
    if nC:
        fl, fu = np.isfinite(hard.l), np.isfinite(hard.u)
        lo = np.where(fl, hard.l, -np.inf)
        hi = np.where(fu, hard.u, np.inf)
        scale = 1.0 + np.abs(np.where(fl, hard.l, 0.0)) + np.abs(np.where(fu, hard.u, 0.0))
        cx = hard.C @ x
        at_hi = fu & (hi - cx <= _ACTIVE_RTOL * scale)
        at_lo = fl & (cx - lo <= _ACTIVE_RTOL * scale) & ~at_hi
    for _ in range(repairs + 1):
        xe = _exact(x, hard, levels, at_hi, at_lo)
        if not nC:
            return xe
        cx = hard.C @ xe
        over, under = cx > hi + _KEEP_RTOL * scale, cx < lo - _KEEP_RTOL * scale
        if not (over.any() or under.any()):
            return xe
        at_hi, at_lo = at_hi | over, (at_lo | under) & ~(at_hi | over)
    return x


def _exact(x: np.ndarray, hard: HardConstraints, levels: list[Level], at_hi: np.ndarray, at_lo: np.ndarray) -> np.ndarray:
    """Successive null spaces over the physics rows and the limits held at their bounds (see above)."""
    rows0, rhs0 = [hard.E], [hard.f]
    act = at_hi | at_lo
    if act.any():
        rows0.append(hard.C[act])
        rhs0.append(np.where(at_hi, hard.u, hard.l)[act])
    A0 = np.vstack(rows0) if len(rows0) > 1 else rows0[0]
    b0 = np.concatenate(rhs0) if len(rhs0) > 1 else rhs0[0]
    nx = x.size
    if A0.shape[0]:
        xe, N = _lstsq_null(A0, b0)
    else:
        xe, N = np.zeros(nx), np.eye(nx)
    for level in levels:
        if not N.shape[1]:
            break
        blocks_A, blocks_b = [], []
        for _, rows, w in level:
            if not rows.A.shape[0]:
                continue
            A, b = rows.A, rows.b
            if rows.kind == "ineq":
                tight = A @ x >= b - _ACTIVE_RTOL * (1.0 + np.abs(b))
                A, b = A[tight], b[tight]
            sw = np.sqrt(w)
            blocks_A.append(sw * A if sw != 1.0 else A)
            blocks_b.append(sw * b if sw != 1.0 else b)
        if not blocks_A:
            continue
        A = np.vstack(blocks_A) if len(blocks_A) > 1 else blocks_A[0]
        b = np.concatenate(blocks_b) if len(blocks_b) > 1 else blocks_b[0]
        if not A.shape[0]:
            continue
        z, K = _lstsq_null(A @ N, b - A @ xe)
        xe = xe + N @ z
        N = N @ K
    return xe
