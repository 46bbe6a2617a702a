"""QP backends by name: ``minimize 1/2 y^T H y + g^T y  s.t.  l <= C y <= u``.

``"proxsuite"`` (default): a persistent proxsuite dense solver per level, warm-started from the
previous tick's solution, rebuilt only when the dimensions change. Any other name is passed to
qpsolvers (``"osqp"``, ``"daqp"``, ``"proxqp"``, ...), cold or with ``initvals``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class QPResult:
    y: np.ndarray | None
    ok: bool
    status: str
    iterations: int | None


class Backend:
    """One solver instance per priority level (so warm starts stay level-local)."""

    name = "backend"

    def solve(self, H: np.ndarray, g: np.ndarray, C: np.ndarray, l: np.ndarray, u: np.ndarray) -> QPResult:
        raise NotImplementedError


class ProxsuiteBackend(Backend):
    """Persistent proxsuite dense QP, warm-started with the previous result."""

    name = "proxsuite"

    def __init__(self, eps_abs: float = 1e-9, max_iter: int = 1_000, max_iter_in: int = 150):
        import proxsuite

        self._px = proxsuite.proxqp
        self.eps_abs = eps_abs
        # bounded work per tick: a warm start on an infeasible level once ran 10,000 x 1,500 iterations (55 s)
        self.max_iter, self.max_iter_in = max_iter, max_iter_in
        self._qp = None
        self._dims: tuple[int, int] | None = None

    def _new(self, n: int, m: int, H, g, C, l, u, precondition: bool):
        qp = self._px.dense.QP(n, 0, m)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.max_iter
        qp.settings.max_iter_in = self.max_iter_in
        qp.settings.initial_guess = self._px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.init(H, g, None, None, C, l, u, compute_preconditioner=precondition)
        return qp

    def solve(self, H, g, C, l, u) -> QPResult:
        n, m = H.shape[0], C.shape[0]
        Cm, lm, um = (C, l, u) if m else (None, None, None)
        if self._dims != (n, m):
            self._qp, self._dims = self._new(n, m, H, g, Cm, lm, um, True), (n, m)
        else:
            self._qp.update(H, g, None, None, Cm, lm, um)
        self._qp.solve()
        iters = int(self._qp.results.info.iter)
        if self._qp.results.info.status != self._px.QPSolverOutput.PROXQP_SOLVED:
            # badly scaled Hessians (eigenvalues 1e-9 next to 0.2) can make the equilibration report a
            # spurious dual infeasibility: retry once, cold, without the preconditioner
            retry = self._new(n, m, H, g, Cm, lm, um, False)
            retry.solve()
            iters += int(retry.results.info.iter)
            if retry.results.info.status == self._px.QPSolverOutput.PROXQP_SOLVED:
                self._qp = retry
        info = self._qp.results.info
        ok = info.status == self._px.QPSolverOutput.PROXQP_SOLVED
        return QPResult(self._qp.results.x.copy() if ok else None, ok, str(info.status).split(".")[-1], iters)


class QpsolversBackend(Backend):
    """Any qpsolvers solver by name; warm-started through ``initvals`` where the solver takes it."""

    def __init__(self, solver: str):
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            raise ValueError(_unavailable_message(solver, qpsolvers))
        self._qps = qpsolvers
        self.name = solver
        self._last: np.ndarray | None = None

    def solve(self, H, g, C, l, u) -> QPResult:
        fin_u, fin_l = np.isfinite(u), np.isfinite(l)
        G = np.vstack([C[fin_u], -C[fin_l]]) if C.shape[0] else None
        h = np.concatenate([u[fin_u], -l[fin_l]]) if C.shape[0] else None
        if G is not None and G.shape[0] == 0:
            G = h = None
        init = self._last if self._last is not None and self._last.shape == g.shape else None
        kwargs = {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True, "verbose": False} if self.name == "osqp" else {}
        problem = self._qps.Problem(H, g, G, h)
        sol = self._qps.solve_problem(problem, solver=self.name, initvals=init, **kwargs)
        ok = bool(sol.found) and sol.x is not None
        self._last = sol.x if ok else None
        iters = None
        extras = getattr(sol, "extras", {}) or {}
        for key in ("iter", "iterations", "info"):
            if key in extras:
                val = extras[key]
                iters = getattr(val, "iter", val) if not isinstance(val, (int, np.integer)) else int(val)
                break
        return QPResult(sol.x if ok else None, ok, "solved" if ok else "failed", iters if isinstance(iters, int) else None)


def _unavailable_message(solver: str, qpsolvers) -> str:
    """Why a solver name cannot be used: unknown to rnsqp and qpsolvers, or known but not installed."""
    from qpsolvers import solvers as known_mod

    known = sorted(n[: -len("_solve_problem")] for n in dir(known_mod) if n.endswith("_solve_problem"))
    usable = ", ".join(["hqp", "proxsuite", *qpsolvers.available_solvers])
    if solver in known:
        return (f"QP solver {solver!r} is known to qpsolvers but not installed in this environment "
                f"(usable here: {usable})")
    return f"unknown QP solver {solver!r} (usable here: {usable}; qpsolvers also knows: {', '.join(known)})"


def make_backend(name: str) -> Backend:
    """A fresh backend instance by name."""
    if name == "proxsuite":
        return ProxsuiteBackend()
    return QpsolversBackend(name)
