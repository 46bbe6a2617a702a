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
from .formulation import LimitTables, complete_acceleration, hard_constraints, torques
from .qp import DEFAULT_SOLVER, LevelReport, make_solver, report_solution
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
    unmet: list[int] = field(default_factory=list)  # levels met only in least squares
    timing: dict[str, float] = field(default_factory=dict)  # seconds per part: dynamics, hard_rows, task_rows, solve, closed_form

    @property
    def status(self) -> list[tuple[int, str, float]]:
        """(level, status, residual) per level."""
        return [(lv.index, lv.status, lv.residual) for lv in self.levels]


class Controller:
    """Prioritised-QP RNS controller (and the closed-form reference on the same tick)."""

    def __init__(self, system: System, stack, contacts: list[Contact] | tuple = (), solver: str = DEFAULT_SOLVER,
                 mode: str = "qp", closed_form: ClosedFormLaw | None = None, torque_limits: bool = True,
                 joint_limits: bool = True, dt: float = 1e-3, limit_horizon: float = 0.02, compare: bool | None = None):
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
            dt: control period [s]; limit_horizon: look-ahead of the joint-limit rows [s].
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
        if self.mode == "qp" or self.compare:
            sol = self.qp.solve(hard, levels)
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
        return cmd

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
