"""The controller: each tick, stack + physics + limits -> prioritised QP -> torques.

    ctrl = rnsqp.Controller(robot, stack, contacts=[...])   # solver="hqp": DAQP, exact on its active set
    cmd = ctrl.step(state)          # cmd.tau for MuJoCo's actuators, plus diagnostics

With ``closed_form=law`` the paper's law for the same scenario runs on the same tick (``law(ctx)``
returns joint accelerations: an nu-vector for the actuated joints, an nv-vector with NaN where the
physics decides, or a full x = [dv; lambda] with NaN where the physics decides, when the law also
sets contact forces); ``mode="closed-form"`` sends its torques instead of the QP's, and solves the QP
beside it only with ``compare=True``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .dynamics import Workspace
from .formulation import LimitTables, as_inequality_rows, complete_acceleration, hard_constraints, torques
from .qp import DEFAULT_SOLVER, UNMET_TOL, HardConstraints, LevelReport, Solution, make_solver, report_solution
from .stack import Stack, as_stack
from .system import State, System
from .task import Contact, Layout, TaskError, TaskRows, TickContext

ClosedFormLaw = Callable[[TickContext], np.ndarray]
MODES = ("qp", "closed-form")


@dataclass
class Command:
    """One tick's output. Accelerations in Pinocchio coordinates; torques in actuator order [N·m]."""

    tau: np.ndarray
    ddq: np.ndarray
    forces: dict[str, np.ndarray]
    residuals: dict[str, float]
    binding: list[str]
    levels: list[LevelReport]
    infeasible: bool
    solve_time_s: float
    closed_form_ddq: np.ndarray | None = None
    closed_form_tau: np.ndarray | None = None
    closed_form_diff: float | None = None  # |ddq_QP - ddq_CF| / max(|ddq_CF|, 1e-12) on this tick (None: not compared)
    closed_form_abs_diff: float | None = None  # |ddq_QP - ddq_CF| on this tick [rad/s^2 | m/s^2]
    rows: dict[str, int] = field(default_factory=dict)
    unmet: list[int] = field(default_factory=list)  # levels met only in least squares, numbered from 1 as
    # the stack reads (``levels[k].index == k + 1``; ``levels`` itself is a plain 0-based list)
    timing: dict[str, float] = field(default_factory=dict)  # seconds per part: dynamics, hard_rows, task_rows, solve, closed_form
    saturated: list[str] = field(default_factory=list)  # actuators whose torque was clipped to its motor limit
    fallback: str | None = None  # what the tick did instead of the plain solve (see Controller._fallback)

    @property
    def status(self) -> list[tuple[int, str, float]]:
        """(level, status, residual) per level."""
        return [(lv.index, lv.status, lv.residual) for lv in self.levels]


class Controller:
    """Prioritised-QP RNS controller (and the closed-form reference on the same tick)."""

    def __init__(self, system: System, stack, contacts: list[Contact] | tuple = (), solver: str = DEFAULT_SOLVER,
                 mode: str = "qp", closed_form: ClosedFormLaw | None = None, torque_limits: bool = True,
                 joint_limits: bool = True, dt: float = 1e-3, limit_horizon: float | None = None, compare: bool | None = None):
        """
        Args:
            system: the robot (Pinocchio + MuJoCo).
            stack: tasks in strict priority (``a / b``), weighted inside a level (``a + w * b``).
            contacts: contacts whose forces are QP variables.
            solver: ``"hqp"`` (default: DAQP finds the binding limits, the answer is exact on them), ``"proxsuite"`` or any
                qpsolvers name (level-by-level cascade).
            mode: ``"qp"`` sends the QP's torques, ``"closed-form"`` the law's.
            closed_form: the paper's law for this stack, computed on the same tick.
            torque_limits, joint_limits: keep the System's limits (read now, when the Controller is made).
            dt: control period [s]; limit_horizon: the period [s] the joint-limit rows assume the acceleration
                is held for (None: dt; see :func:`rnsqp.formulation.joint_limit_bounds`).
            compare: also solve the QP in closed-form mode (default False there; QP mode always
                computes a given closed form beside it).
        """
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if mode == "closed-form" and closed_form is None:
            raise ValueError("mode 'closed-form' needs a closed_form law")
        self.system = system
        self.stack: Stack = as_stack(stack)
        self.stack.check_names()
        self.contacts = list(contacts)
        self.mode = mode
        self.closed_form = closed_form
        self.torque_limits, self.joint_limits = torque_limits, joint_limits
        self.dt, self.limit_horizon = dt, limit_horizon
        for c in self.contacts:
            c.bind(system)
        for t in self.stack.tasks:
            t.bind(system)
        off, slices = system.nv, {}
        for c in self.contacts:
            slices[c.name] = slice(off, off + c.force_dim)
            off += c.force_dim
        self.layout = Layout(system.nv, slices)
        self.solver_name = solver
        self.qp = make_solver(solver)
        self.compare = (mode == "qp") if compare is None else bool(compare)
        self.workspace = Workspace(system.model)  # Pinocchio Data reused every tick
        self.limits = LimitTables(system)

    def context(self, state: State) -> TickContext:
        """The tick context at a state (validates the state). Valid until the next call."""
        dyn = self.system.dynamics(state.q, state.v, self.workspace)
        return TickContext(self.system, state, dyn, self.layout, self.dt, limits=self.limits)

    def _check_rows(self, ctx: TickContext, task, rows: TaskRows) -> None:
        nx = self.layout.nx
        if rows.A.ndim != 2 or rows.A.shape[1] != nx or rows.b.shape != (rows.A.shape[0],):
            raise TaskError(f"task {task.name!r}: rows have shapes A{rows.A.shape}, b{rows.b.shape}; expected A (r, {nx}), b (r,)")
        # one sum is cheaper than two isfinite scans; a non-finite sum (or an overflow) gets the exact test
        if not math.isfinite(float(rows.A.sum()) + float(rows.b.sum())) and not (
                np.isfinite(rows.A).all() and np.isfinite(rows.b).all()):
            raise TaskError(f"task {task.name!r}: its rows are not finite at t={ctx.t:.4f} s (check its reference and gains)")

    def _task_rows(self, ctx: TickContext):
        levels = []
        for lvl in self.stack.levels:
            level = []
            for t in lvl.tasks:
                rows = t.rows(ctx)
                self._check_rows(ctx, t, rows)
                level.append((t.name, rows, t.weight))
            levels.append(level)
        return levels

    def step(self, state: State) -> Command:
        """One control tick at a measured state. Raises on bad input, never on an infeasible level."""
        t0 = time.perf_counter()
        ctx = self.context(state)
        t1 = time.perf_counter()
        hard = hard_constraints(ctx, self.contacts, self.torque_limits, self.joint_limits, self.limit_horizon)
        t2 = time.perf_counter()
        levels = self._task_rows(ctx)
        t3 = time.perf_counter()
        timing = {"dynamics": t1 - t0, "hard_rows": t2 - t1, "task_rows": t3 - t2}
        x_cf = None
        if self.closed_form is not None:
            x_cf = self.closed_form_solution(ctx, hard)
            timing["closed_form"] = time.perf_counter() - t3
        fallback: list[str] = []
        if self.mode == "qp" or self.compare:
            sol = self._solve(hard, levels, fallback)
            timing["solve"] = sol.solve_time_s
        else:  # closed-form mode, no comparison: the law's x, reported against the same rows
            sol = report_solution(x_cf, hard, levels, 0.0, None)
        nv = self.layout.nv
        cmd = Command(
            tau=torques(ctx, self.contacts, sol.x), ddq=sol.x[:nv].copy(),
            forces={n: sol.x[s].copy() for n, s in self.layout.contacts.items()},
            residuals=sol.residuals, binding=sol.binding, levels=sol.levels, infeasible=sol.infeasible,
            solve_time_s=sol.solve_time_s, rows={n: r.A.shape[0] for lvl in levels for n, r, _ in lvl},
            unmet=sol.unmet, timing=timing,
        )
        if x_cf is not None:
            cmd.closed_form_ddq = x_cf[:nv]
            cmd.closed_form_tau = cmd.tau if sol.x is x_cf else torques(ctx, self.contacts, x_cf)
            if sol.x is not x_cf and not sol.binding:
                cmd.closed_form_abs_diff = float(np.linalg.norm(cmd.ddq - cmd.closed_form_ddq))
                cmd.closed_form_diff = cmd.closed_form_abs_diff / max(float(np.linalg.norm(cmd.closed_form_ddq)), 1e-12)
            if self.mode == "closed-form":
                cmd.tau, cmd.ddq = cmd.closed_form_tau, cmd.closed_form_ddq
                cmd.forces = {n: x_cf[s].copy() for n, s in self.layout.contacts.items()}
                cmd.solve_time_s = timing["closed_form"]
        self._fallback(cmd, fallback)
        return cmd

    # ---- fallbacks: the loop never dies, the torques stay within the motors' limits -------------
    def _solve(self, hard: HardConstraints, levels, notes: list[str]) -> Solution:
        """The tick's solve with its fallbacks, each noted in ``notes`` (Command.fallback):

        1. a solver failure (failed status, non-finite x, or a backend exception): the warm start is
           reset (a fresh solver) and the tick is solved by the second backend (hqp <-> proxsuite cascade);
        2. hard rows the solution does not keep (an infeasible hard level): solved again with the joint
           limits as the top least-squares level and the torque limits still hard (:meth:`_soft_joint_limits`);
           if even that breaks the torque limits, the first solution is kept and :meth:`_fallback` clips.
        """
        sol, why = self._try(self.qp, hard, levels)
        if why is not None:
            self.qp = make_solver(self.solver_name)  # warm start reset: the next tick starts clean
            backup = self._backup_solver()
            sol2, why2 = self._try(backup, hard, levels)
            notes.append(f"{self.solver_name} failed ({why}); warm start reset; solved by {backup_name(self.solver_name)}"
                         + ("" if why2 is None else f", which failed too ({why2}): zero acceleration"))
            sol = sol2 if why2 is None else report_solution(np.zeros(self.layout.nx), hard, levels, 0.0, None, "failed")
        # the exact hierarchy of "hqp" was already checked against every limit (and keeps the physics rows)
        broken = [] if str(getattr(self.qp, "last_path", "")).startswith("exact") and why is None else hard_violations(sol.x, hard)
        if broken:
            soft = self._soft_joint_limits(hard, levels)
            if soft is not None and not hard_violations(soft[0].x, soft[1]):
                sol, res = soft[0], soft[2]
                notes.append(f"hard rows infeasible ({', '.join(broken[:4])}{', ...' if len(broken) > 4 else ''}): "
                             f"joint limits met in least squares (residual {res:.3g} rad/s²), torque limits kept")
            else:
                notes.append(f"hard rows infeasible ({', '.join(broken[:4])}{', ...' if len(broken) > 4 else ''}): "
                             "limits dropped (least squares)")
            sol.levels = [lv if lv.status in ("relaxed", "failed") else _relabel(lv, "relaxed") for lv in sol.levels]
        return sol

    @staticmethod
    def _try(solver, hard: HardConstraints, levels) -> tuple[Solution | None, str | None]:
        """Solve; (solution, None) or (None/solution, why it failed)."""
        try:
            sol = solver.solve(hard, levels)
        except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:  # backend trouble, not bad input
            return None, f"{type(exc).__name__}: {exc}"
        if not np.all(np.isfinite(sol.x)):
            return sol, "non-finite solution"
        if any(lv.status == "failed" for lv in sol.levels):
            return sol, "solver status failed"
        return sol, None

    def _backup_solver(self):
        if getattr(self, "_backup", None) is None:
            self._backup = make_solver(backup_name(self.solver_name))
        return self._backup

    def _soft_joint_limits(self, hard: HardConstraints, levels):
        """(solution, its hard rows, joint-limit residual): joint-limit rows moved into a top least-squares
        level, every other hard row kept. None if there are no joint-limit rows."""
        is_joint = np.array([lab.startswith("joint_limit:") for lab in hard.labels], dtype=bool)
        if not is_joint.any():
            return None
        keep = ~is_joint
        kept = HardConstraints(hard.E, hard.f, hard.C[keep], hard.l[keep], hard.u[keep],
                               [lab for lab, k in zip(hard.labels, keep) if k])
        rows = as_inequality_rows((hard.C[is_joint], hard.l[is_joint], hard.u[is_joint],
                                   [lab for lab, j in zip(hard.labels, is_joint) if j]))
        if getattr(self, "_soft_qp", None) is None:
            self._soft_qp = make_solver(self.solver_name)
        sol, why = self._try(self._soft_qp, kept, [[("joint_limits", rows, 1.0)]] + list(levels))
        if why is not None:
            return None
        gap = rows.A @ sol.x - rows.b
        res = float(np.linalg.norm(np.maximum(gap, 0.0)))
        sol.levels = [_relabel(lv, lv.status, lv.index - 1) for lv in sol.levels[1:]]
        sol.residuals.pop("joint_limits", None)
        sol.binding = sol.binding + [f"{lab}(least squares)" for lab, g, b in zip(rows.labels, gap, rows.b)
                                     if g > 1e-9 * (1 + abs(b))]
        return sol, kept, res

    def _fallback(self, cmd: Command, notes: list[str]) -> None:
        """Torques within the motor limits, always: clip, name the clipped actuators, say what happened."""
        lo, hi = self.system.torque_lower, self.system.torque_upper
        excess = np.maximum(cmd.tau - hi, lo - cmd.tau)
        if np.any(excess > 0.0):
            cmd.tau = np.clip(cmd.tau, lo, hi)
        # round-off past a bound the QP kept (~1e-15 N·m, measured) is clipped but is no saturation
        with np.errstate(invalid="ignore"):
            scale = 1.0 + np.maximum(np.abs(np.where(np.isfinite(lo), lo, 0.0)), np.abs(np.where(np.isfinite(hi), hi, 0.0)))
        over = excess > 1e-9 * scale
        if over.any():
            cmd.saturated = [self.system.actuator_names[i] for i in np.flatnonzero(over)]
            worst = float(np.max(excess))
            notes.append(f"torques clipped to the motor limits ({', '.join(cmd.saturated)}; by up to {worst:.3g} N·m); "
                         "ddq is the plan before clipping")
        if notes:
            cmd.fallback = "; ".join(notes)
            if any(lv.status in ("relaxed", "failed") for lv in cmd.levels):
                cmd.infeasible = True

    @property
    def contact_frames(self) -> list[str]:
        """Frames of the contacts this controller plans (the runner's probe counts other contacts as unplanned)."""
        return [f for f in (getattr(c, "frame", None) for c in self.contacts) if f]

    def reset(self) -> None:
        """Fresh solvers (no warm start), e.g. before a new run."""
        self.qp = make_solver(self.solver_name)
        self._backup = self._soft_qp = None

    def closed_form_solution(self, ctx: TickContext, hard=None) -> np.ndarray:
        """x = [dv; lambda] of the closed-form law, completed by the physics (base rows, contacts)."""
        if hard is None:
            hard = hard_constraints(ctx, self.contacts, self.torque_limits, self.joint_limits, self.limit_horizon)
        dd = np.asarray(self.closed_form(ctx), dtype=float)
        nv, nu = self.layout.nv, self.system.nu
        if dd.shape == (nu,):
            full = np.full(nv, np.nan)
            full[self.system.actuated] = dd
        elif dd.shape in ((nv,), (self.layout.nx,)):
            full = dd
        else:
            raise TaskError(f"closed-form law returned shape {dd.shape}; expected ({nu},), ({nv},) or ({self.layout.nx},)")
        return complete_acceleration(hard, full, self.layout)

    def describe(self) -> str:
        """The stack as a table, with row counts from the home state."""
        ctx = self.context(self.system.keyframe())
        rows = {t.name: t.rows(ctx).A.shape[0] for t in self.stack.tasks}
        return f"solver: {self.solver_name}\n" + self.stack.table(rows)


def backup_name(solver: str) -> str:
    """The second backend a failed tick is solved by: the proxsuite cascade for "hqp", "hqp" otherwise."""
    return "proxsuite" if solver == "hqp" else "hqp"


_KEEP_TOL = 1e-6  # a hard row counts as broken beyond this, relative to 1 + |bound| (UNMET_TOL's scale)


def hard_violations(x: np.ndarray, hard: HardConstraints) -> list[str]:
    """Labels of the hard rows x breaks: ``physics`` for the equalities, the limit's label for a bound."""
    out = []
    if hard.E.shape[0] and np.linalg.norm(hard.E @ x - hard.f) > UNMET_TOL * (1.0 + np.linalg.norm(hard.f)):
        out.append("physics")
    if hard.C.shape[0]:
        cx = hard.C @ x
        with np.errstate(invalid="ignore"):
            bad = (cx > hard.u + _KEEP_TOL * (1 + np.abs(hard.u))) | (cx < hard.l - _KEEP_TOL * (1 + np.abs(hard.l)))
        out += [f"{hard.labels[i]}" for i in np.flatnonzero(bad)]
    return out


def _relabel(lv: LevelReport, status: str, index: int | None = None) -> LevelReport:
    return LevelReport(lv.index if index is None else index, lv.tasks, status, lv.residual, lv.solve_time_s,
                       lv.iterations, lv.dof_left)
