"""Strict-priority QP: the shared problem and report types, and the level-by-level cascade.

The default solver is :mod:`rnsqp.hqp` (DAQP, exact on its active set); the cascade below, one QP per
level over successive null spaces, stays as the ``solver=`` option for proxsuite or any qpsolvers
backend, and as an independent second implementation of the same strict priority.

Hard constraints come first: equalities ``E x = f`` (unactuated rows of the equation of motion,
contacts) and inequalities ``l <= C x <= u`` (torque, joint and friction limits). Their equality
solution set is ``x = x0 + Z z`` (SVD null-space basis Z). Each level k then solves, over z,

    min 1/2 |A_k Z z - (b_k - A_k x)|_W^2 + 1/2 eps |z|^2 + 1/2 |s|_Ws^2
    s.t. l - C x <= C Z z <= u - C x,   G_k Z z - s <= h_k - G_k x,   s >= 0,
         and the inequality tasks of higher levels at their achieved slack,

updates ``x += Z z``, and restricts the lower levels to ``Z <- Z null(A_k Z)``, so every lower level
keeps each higher level's residual vector exactly (strict priority). A level whose rows cannot all
be met ends with a least-squares residual and is named; lower levels still solve.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .backends import Backend, make_backend
from .task import TaskRows

UNMET_TOL = 1e-6  # a level's residual above this (relative to 1 + |b|) counts as unmet
BINDING_TOL = 1e-7


@dataclass
class LevelReport:
    """How one priority level went."""

    index: int
    tasks: list[str]
    status: str  # "ok", "unmet" (least-squares residual), "relaxed" (limits dropped), "failed", "empty"
    residual: float
    solve_time_s: float
    iterations: int | None
    dof_left: int | None  # dimension of the free space after this level (cascade only; None for "hqp")


@dataclass
class Solution:
    x: np.ndarray
    levels: list[LevelReport]
    residuals: dict[str, float]
    binding: list[str]
    hard_residual: float  # |E x - f| / (1 + |f|): the physics and contact rows, relative
    solve_time_s: float

    @property
    def infeasible(self) -> bool:
        """The physics or the limits could not be kept this tick (a level relaxed/failed, or the hard
        equalities inconsistent). A level met only in least squares is reported in ``unmet``."""
        return any(lv.status in ("relaxed", "failed") for lv in self.levels) or self.hard_residual > UNMET_TOL

    @property
    def unmet(self) -> list[int]:
        """Levels met only in least squares (normal for a lower level with more rows than freedom)."""
        return [lv.index for lv in self.levels if lv.status == "unmet"]


@dataclass
class HardConstraints:
    """What every tick must keep: ``E x = f`` (physics, contacts) and ``l <= C x <= u`` (limits, friction)."""

    E: np.ndarray
    f: np.ndarray
    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    labels: list[str] = field(default_factory=list)

    def bound_magnitudes(self) -> tuple[np.ndarray, np.ndarray]:
        """``(|l|, |u|)`` per limit row, an infinite bound counted as 0: the scale of every relative tolerance on
        the limits (the solver's and the binding report's), computed once for these rows (the arrays are the
        tick's: no one changes them after they are made)."""
        got = self.__dict__.get("_bound_abs")
        if got is None:
            l, u = self.l, self.u
            got = self.__dict__["_bound_abs"] = (np.abs(np.where(np.isfinite(l), l, 0.0)),
                                                 np.abs(np.where(np.isfinite(u), u, 0.0)))
        return got

    @property
    def nx(self) -> int | None:
        """Number of QP variables, if any hard row tells it."""
        if self.E.shape[0]:
            return self.E.shape[1]
        return self.C.shape[1] if self.C.shape[0] else None


Level = list[tuple[str, TaskRows, float]]  # (task name, its rows this tick, its weight)


def task_residuals(x: np.ndarray, level: Level, residuals: dict[str, float]) -> float:
    """Each task's residual norm at x (into ``residuals``); the level's largest, relative to 1 + |b|."""
    worst = 0.0
    for n, rows, _ in level:
        if not rows.A.shape[0]:
            residuals[n] = 0.0
            continue
        d = rows.A.dot(x) - rows.b
        if rows.kind != "eq":
            d = np.maximum(d, 0.0)
        rv = math.sqrt(float(d.dot(d)))
        residuals[n] = rv
        worst = max(worst, rv / (1.0 + math.sqrt(float(rows.b.dot(rows.b)))))
    return worst


def binding_rows(x: np.ndarray, hard: HardConstraints, task_ineqs: list[tuple[np.ndarray, np.ndarray, list[str]]],
                 cx: np.ndarray | None = None) -> list[str]:
    """Names of the limit rows at a bound (``:lower``/``:upper``, ``(violated)`` past it) and binding inequality tasks.

    ``cx``: ``hard.C @ x`` if the caller has it already."""
    binding: list[str] = []
    if hard.C.shape[0]:
        l, u = hard.l, hard.u
        cx = hard.C.dot(x) if cx is None else cx
        al, au = hard.bound_magnitudes()
        tol = BINDING_TOL * (1.0 + np.maximum(al, au))
        lo_gap, hi_gap = cx - l, u - cx
        hit = (lo_gap <= tol) | (hi_gap <= tol)
        for i in (np.flatnonzero(hit) if hit.any() else ()):
            lab = hard.labels[i]
            if lo_gap[i] <= tol[i]:
                binding.append(f"{lab}:lower" if lo_gap[i] >= -tol[i] else f"{lab}:lower(violated)")
            else:
                binding.append(f"{lab}:upper" if hi_gap[i] >= -tol[i] else f"{lab}:upper(violated)")
    for G, hh, names in task_ineqs:
        if np.any(G.dot(x) - hh >= -BINDING_TOL * (1 + np.abs(hh))):
            binding.extend(f"task:{n}" for n in names)
    return binding


def hard_residual(x: np.ndarray, hard: HardConstraints) -> float:
    """|E x - f| / (1 + |f|): how far x is from the physics and contact rows, relative."""
    if not hard.E.shape[0]:
        return 0.0
    d = hard.E.dot(x) - hard.f
    return math.sqrt(float(d.dot(d))) / (1.0 + math.sqrt(float(hard.f.dot(hard.f))))


def report_solution(x: np.ndarray, hard: HardConstraints, levels: list[Level], solve_time_s: float,
                    iterations: int | None, status: str = "ok", cx: np.ndarray | None = None) -> Solution:
    """The Solution at a point x found without the cascade (``"hqp"``, a closed form): per-level status from
    the residuals (``status`` overrides "ok"); every level reports the whole solve's time and iterations.
    ``cx``: ``hard.C @ x`` if the caller has it already."""
    hard_res = hard_residual(x, hard)
    residuals: dict[str, float] = {}
    reports = []
    for k, level in enumerate(levels):
        worst = task_residuals(x, level, residuals)
        st = status if status != "ok" else ("unmet" if worst > UNMET_TOL else "ok")
        reports.append(LevelReport(k + 1, [n for n, _, _ in level], st, worst, solve_time_s, iterations, None))
    ineqs = [(r.A, r.b, [n]) for level in levels for n, r, _ in level if r.kind == "ineq" and r.A.shape[0]]
    return Solution(x, reports, residuals, binding_rows(x, hard, ineqs, cx), hard_res, solve_time_s)


def null_basis(A: np.ndarray, rtol: float = 1e-10) -> tuple[np.ndarray, int]:
    """Orthonormal basis of ker A and the rank of A (SVD, relative threshold)."""
    n = A.shape[1]
    if A.shape[0] == 0:
        return np.eye(n), 0
    _, s, vt = np.linalg.svd(A)
    r = int(np.sum(s > rtol * max(s[0], 1e-300))) if s.size else 0
    return vt[r:].T.copy(), r


def polish(y: np.ndarray, L: np.ndarray, c: np.ndarray, C: np.ndarray, l: np.ndarray, u: np.ndarray,
           tol: float = 1e-7) -> np.ndarray:
    """Exact minimum-norm solution of ``min |L y - c|^2`` on the backend's active set.

    The backend (tight tolerances, tiny regularisation) finds which inequality rows are active;
    the equality-constrained least-squares problem on that set is then solved by SVD, so that
    with nothing active the answer is the pseudoinverse solution of the paper's closed forms.
    Kept only if it stays feasible; otherwise the backend's y is returned.
    """
    if C.shape[0]:
        cy = C @ y
        scale = 1.0 + np.abs(np.where(np.isfinite(u), u, 0.0)) + np.abs(np.where(np.isfinite(l), l, 0.0))
        act_u = np.isfinite(u) & (u - cy <= tol * scale)
        act_l = np.isfinite(l) & (cy - l <= tol * scale) & ~act_u
        Ca = C[act_u | act_l]
        ba = np.where(act_u, u, l)[act_u | act_l]
    else:
        Ca, ba = np.zeros((0, y.size)), np.zeros(0)
    if Ca.shape[0]:
        y0 = np.linalg.lstsq(Ca, ba, rcond=None)[0]
        N, _ = null_basis(Ca)
    else:
        y0, N = np.zeros_like(y), np.eye(y.size)
    w = np.linalg.lstsq(L @ N, c - L @ y0, rcond=1e-12)[0] if N.shape[1] else np.zeros(0)
    yp = y0 + N @ w
    if C.shape[0]:
        cy = C @ yp
        scale = 1.0 + np.abs(np.where(np.isfinite(u), u, 0.0)) + np.abs(np.where(np.isfinite(l), l, 0.0))
        if np.any(cy > u + 10 * tol * scale) or np.any(cy < l - 10 * tol * scale):
            return y
    return yp


class CascadeQP:
    """Solves a stack level by level; one backend instance per level (warm starts stay level-local)."""

    def __init__(self, solver: str = "proxsuite", regularization: float = 1e-9):
        self.solver = solver
        self.regularization = regularization
        self._backends: dict[int, Backend] = {}

    def _backend(self, k: int) -> Backend:
        if k not in self._backends:
            self._backends[k] = make_backend(self.solver)
        return self._backends[k]

    def solve(self, hard: HardConstraints, levels: list[Level]) -> Solution:
        t_start = time.perf_counter()
        E, f = hard.E, hard.f
        nx = hard.nx
        if nx is None:
            nx = next(rows.A.shape[1] for lvl in levels for _, rows, _ in lvl)
        x = np.linalg.lstsq(E, f, rcond=None)[0] if E.shape[0] else np.zeros(nx)
        hard_res = hard_residual(x, hard)
        Z, _ = null_basis(E)
        C, l, u = hard.C, hard.l, hard.u
        reports: list[LevelReport] = []
        residuals: dict[str, float] = {}
        kept: list[tuple[np.ndarray, np.ndarray, list[str]]] = []  # inequality tasks of higher levels
        for k, level in enumerate(levels):
            t0 = time.perf_counter()
            eqs = [(n, r, w) for n, r, w in level if r.kind == "eq" and r.A.shape[0]]
            ineqs = [(n, r, w) for n, r, w in level if r.kind == "ineq" and r.A.shape[0]]
            A = np.vstack([np.sqrt(w) * r.A for _, r, w in eqs]) if eqs else np.zeros((0, nx))
            b = np.concatenate([np.sqrt(w) * r.b for _, r, w in eqs]) if eqs else np.zeros(0)
            G = np.vstack([r.A for _, r, _ in ineqs]) if ineqs else np.zeros((0, nx))
            h = np.concatenate([r.b for _, r, _ in ineqs]) if ineqs else np.zeros(0)
            ws = np.concatenate([np.full(r.A.shape[0], w) for _, r, w in ineqs]) if ineqs else np.zeros(0)
            nz, ns = Z.shape[1], G.shape[0]
            status, iters = "ok", None
            if nz == 0 or (A.shape[0] == 0 and ns == 0):
                status = "empty" if nz == 0 else "ok"
                z, s = np.zeros(nz), np.zeros(ns)
            else:
                Az, r = A @ Z, b - A @ x
                eps = self.regularization * max(1.0, float(np.max(np.sum(Az * Az, axis=0))) if Az.size else 1.0)
                H = np.zeros((nz + ns, nz + ns))
                H[:nz, :nz] = Az.T @ Az + eps * np.eye(nz)
                H[nz:, nz:] = np.diag(ws)
                g = np.concatenate([-Az.T @ r, np.zeros(ns)])
                Crow = [np.hstack([C @ Z, np.zeros((C.shape[0], ns))])]
                lo, hi = [l - C @ x], [u - C @ x]
                for Gk, hk, _ in kept:
                    Crow.append(np.hstack([Gk @ Z, np.zeros((Gk.shape[0], ns))]))
                    lo.append(np.full(Gk.shape[0], -np.inf))
                    hi.append(hk - Gk @ x)
                if ns:
                    Crow.append(np.hstack([G @ Z, -np.eye(ns)]))
                    lo.append(np.full(ns, -np.inf))
                    hi.append(h - G @ x)
                    Crow.append(np.hstack([np.zeros((ns, nz)), np.eye(ns)]))
                    lo.append(np.zeros(ns))
                    hi.append(np.full(ns, np.inf))
                Cq, lq, uq = np.vstack(Crow), np.concatenate(lo), np.concatenate(hi)
                res = self._backend(k).solve(H, g, Cq, lq, uq)
                iters = res.iterations
                if res.ok:
                    L = np.zeros((Az.shape[0] + ns, nz + ns))
                    L[: Az.shape[0], :nz] = Az
                    L[Az.shape[0] :, nz:] = np.diag(np.sqrt(ws))
                    y = polish(res.y, L, np.concatenate([r, np.zeros(ns)]), Cq, lq, uq)
                else:  # never die on a tick: least squares without the limits, reported as relaxed
                    y = np.concatenate([np.linalg.lstsq(Az, r, rcond=None)[0] if Az.size else np.zeros(nz), np.zeros(ns)])
                    status = "relaxed"
                z, s = y[:nz], y[nz:]
            x = x + Z @ z
            if ns:
                kept.append((G, h + np.maximum(s, 0.0), [n for n, _, _ in ineqs]))
            res_norm = task_residuals(x, level, residuals)
            if status == "ok" and res_norm > UNMET_TOL:
                status = "unmet"
            if A.shape[0] and Z.shape[1]:
                N, _ = null_basis(A @ Z)
                Z = Z @ N
            reports.append(LevelReport(k + 1, [n for n, _, _ in level], status, res_norm,
                                       time.perf_counter() - t0, iters, Z.shape[1]))
        binding = binding_rows(x, hard, kept)
        return Solution(x, reports, residuals, binding, hard_res, time.perf_counter() - t_start)
