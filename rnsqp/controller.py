"""The controller: each tick, stack + physics + limits -> prioritised QP -> torques.

    ctrl = rnsqp.Controller(robot, stack, contacts=[...], solver="proxsuite")
    cmd = ctrl.step(state)          # cmd.tau for MuJoCo's actuators, plus diagnostics

With ``closed_form=law`` the paper's law for the same scenario runs on the same tick (``law(ctx)``
returns joint accelerations: an nu-vector for the actuated joints, an nv-vector with NaN where the
physics decides, or a full x = [dv; lambda] with NaN where the physics decides, when the law also
sets contact forces); ``mode="closed-form"`` sends its torques instead of the QP's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .formulation import complete_acceleration, hard_constraints, torques
from .qp import HierarchicalQP, LevelReport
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
    closed_form_diff: float | None = None
    rows: dict[str, int] = field(default_factory=dict)
    unmet: list[int] = field(default_factory=list)  # levels met only in least squares

    @property
    def status(self) -> list[tuple[int, str, float]]:
        """(level, status, residual) per level."""
        return [(lv.index, lv.status, lv.residual) for lv in self.levels]


class Controller:
    """Prioritised-QP RNS controller (and the closed-form reference on the same tick)."""

    def __init__(self, system: System, stack, contacts: list[Contact] | tuple = (), solver: str = "proxsuite",
                 mode: str = "qp", closed_form: ClosedFormLaw | None = None, torque_limits: bool = True,
                 joint_limits: bool = True, dt: float = 1e-3, limit_horizon: float = 0.02):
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
        self.qp = HierarchicalQP(solver)

    def context(self, state: State) -> TickContext:
        """The tick context at a state (validates the state)."""
        dyn = self.system.dynamics(state.q, state.v)
        return TickContext(self.system, state, dyn, self.layout, self.dt)

    def _rows(self, ctx: TickContext, task) -> TaskRows:
        rows = task.rows(ctx)
        nx = self.layout.nx
        if rows.A.ndim != 2 or rows.A.shape[1] != nx or rows.b.shape != (rows.A.shape[0],):
            raise TaskError(f"task {task.name!r}: rows have shapes A{rows.A.shape}, b{rows.b.shape}; expected A (r, {nx}), b (r,)")
        if not (np.all(np.isfinite(rows.A)) and np.all(np.isfinite(rows.b))):
            raise TaskError(f"task {task.name!r}: its rows are not finite at t={ctx.t:.4f} s (check its reference and gains)")
        return rows

    def step(self, state: State) -> Command:
        """One control tick at a measured state. Raises on bad input, never on an infeasible level."""
        ctx = self.context(state)
        hard = hard_constraints(ctx, self.contacts, self.torque_limits, self.joint_limits, self.limit_horizon)
        levels = [[(t.name, self._rows(ctx, t), t.weight) for t in lvl.tasks] for lvl in self.stack.levels]
        sol = self.qp.solve(hard, levels)
        tau = torques(ctx, self.contacts, sol.x)
        cmd = Command(
            tau=tau, ddq=sol.x[: self.layout.nv].copy(), forces={n: sol.x[s].copy() for n, s in self.layout.contacts.items()},
            residuals=sol.residuals, binding=sol.binding, levels=sol.levels, infeasible=sol.infeasible,
            solve_time_s=sol.solve_time_s, rows={n: r.A.shape[0] for lvl in levels for n, r, _ in lvl},
            unmet=sol.unmet,
        )
        if self.closed_form is not None:
            t0 = time.perf_counter()
            x_cf = self.closed_form_solution(ctx, hard)
            cmd.closed_form_ddq = x_cf[: self.layout.nv]
            cmd.closed_form_tau = torques(ctx, self.contacts, x_cf)
            if not sol.binding:
                cmd.closed_form_diff = float(np.linalg.norm(cmd.ddq - cmd.closed_form_ddq)
                                             / max(np.linalg.norm(cmd.closed_form_ddq), 1e-12))
            if self.mode == "closed-form":
                cmd.tau, cmd.ddq = cmd.closed_form_tau, cmd.closed_form_ddq
                cmd.forces = {n: x_cf[s].copy() for n, s in self.layout.contacts.items()}
                cmd.solve_time_s = time.perf_counter() - t0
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
        return self.stack.table(rows)
