"""The controller: each tick, stack + physics + limits -> prioritised QP -> torques.

    ctrl = rnsqp.Controller(robot, stack, contacts=[...])   # solver="hqp": DAQP, exact on its active set
    cmd = ctrl.step(state)          # cmd.tau for MuJoCo's actuators, plus diagnostics

With ``closed_form=law`` the paper's law for the same scenario runs on the same tick (``law(ctx)``
returns joint accelerations: an nu-vector for the actuated joints, an nv-vector with NaN where the
physics decides, or a full x = [dv; lambda] with NaN where the physics decides, when the law also
sets contact forces); ``mode="closed-form"`` sends its torques instead of the QP's, and solves the QP
beside it only with ``compare=True``. A law that computes its own torques (Eq. 38) returns a
:class:`LawResult` with them; closed-form mode then sends those.

Hooks instead of wrappers (one Controller per robot, whatever the scenario needs):

* **phases**: ``Controller(robot, phases={"double": Phase(stack2, feet2), "single": Phase(stack1, feet1)})``
  and ``ctrl.switch("single")`` (e.g. double -> single support); each phase keeps its own solver warm start;
* **hooks**: objects with ``after_step(state, cmd)`` (runs after the solve, before the motor limits: it may
  add torques, e.g. :class:`rnsqp.hooks.JointImpedance`, or update a stateful task) and/or ``reset()``;
* ``reset()`` before a new run: fresh solvers, the first phase, and ``reset()`` of every task, contact,
  law and hook that has one (a task resets its stateful references, :meth:`rnsqp.task.Task.reset`);
* ``halt()``: zero torque and no solve until ``reset()`` (e.g. after a fall);
* ``saturate=False``: torques beyond the motor limits are sent as planned (still named in ``cmd.saturated``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from .dynamics import Workspace
from .formulation import LimitTables, as_inequality_rows, complete_acceleration, hard_constraints, torques
from .qp import UNMET_TOL, HardConstraints, LevelReport, Solution, report_solution
from .solvers import DEFAULT_SOLVER, make_solver
from .stack import Stack, as_stack
from .system import State, System
from .task import Contact, Layout, TaskError, TaskRows, TickContext, is_kept_selection, reset_once

ClosedFormLaw = Callable[[TickContext], np.ndarray]
_add_all = np.add.reduce  # x.sum() without its Python wrapper (a finiteness screen on every tick's rows)
MODES = ("qp", "closed-form")


@dataclass
class Command:
    """One tick's output. Accelerations in Pinocchio coordinates; torques in actuator order [N·m]."""

    tau: np.ndarray
    ddq: np.ndarray | None  # None on a halted tick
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
    saturated: list[str] = field(default_factory=list)  # actuators beyond their motor limit (clipped unless saturate=False)
    fallback: str | None = None  # what the tick did instead of the plain solve (see Controller._fallback)
    phase: str | None = None  # the controller's phase on this tick (None: a controller without phases)
    law_torque_gap: float | None = None  # max |tau_law - tau from the equation of motion| [N·m], for a law's own torques
    halted: bool = False  # zero torque, no solve (Controller.halt); ddq is None then
    tau_plan: np.ndarray | None = None  # the plan's torques [N·m], before the hooks and the motor limits changed tau

    @property
    def status(self) -> list[tuple[int, str, float]]:
        """(level, status, residual) per level."""
        return [(lv.index, lv.status, lv.residual) for lv in self.levels]


@dataclass
class LawResult:
    """What a closed-form law may return instead of bare accelerations.

    ``ddq``: as a bare law's return (an nu-vector, an nv-vector with NaN where the physics decides, or
    x = [dv; lambda]); ``tau``: the law's own torques in actuator order [N·m] (e.g. Eq. 38), sent in
    closed-form mode instead of those of the equation of motion; ``forces``: contact name -> the law's own
    contact force (in the contact's frame and order), replacing the ones completed from the physics rows in the
    command of a closed-form-mode tick.
    """

    ddq: np.ndarray
    tau: np.ndarray | None = None
    forces: Mapping[str, np.ndarray] | None = None


@dataclass
class Phase:
    """One phase of a controller (e.g. single support): its stack, planned contacts and closed-form law."""

    stack: object
    contacts: Sequence[Contact] = ()
    closed_form: ClosedFormLaw | None = None


class _Plan:
    """A phase bound to the system: its layout of variables and its own solvers (their warm starts)."""

    def __init__(self, name: str, system: System, phase: Phase, solver: str):
        self.name = name
        self.stack: Stack = as_stack(phase.stack)
        self.stack.check_names()
        self.contacts = list(phase.contacts)
        self.closed_form = phase.closed_form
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
        self.fresh_solvers()

    def fresh_solvers(self) -> None:
        self.qp = make_solver(self.solver_name)
        self.backup = self.soft = None


class Controller:
    """Prioritised-QP RNS controller (and the closed-form reference on the same tick)."""

    def __init__(self, system: System, stack=None, contacts: list[Contact] | tuple = (), solver: str = DEFAULT_SOLVER,
                 mode: str = "qp", closed_form: ClosedFormLaw | None = None, torque_limits: bool = True,
                 joint_limits: bool = True, dt: float = 1e-3, limit_horizon: float | None = None, compare: bool | None = None,
                 phases: Mapping[str, Phase] | None = None, hooks: Sequence[object] = (), saturate: bool = True):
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
            phases: instead of ``stack``/``contacts``/``closed_form``: named phases, the first one active;
                :meth:`switch` changes phase.
            hooks: objects with ``after_step(state, cmd)`` and/or ``reset()`` (see the module docstring).
            saturate: clip the torques to the motor limits (default); False sends them as planned.
        """
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if phases is not None:
            if stack is not None or contacts or closed_form is not None:
                raise ValueError("give either phases or stack/contacts/closed_form, not both")
            if not phases:
                raise ValueError("phases is empty: give at least one Phase")
            bad = [n for n, p in phases.items() if not isinstance(p, Phase)]
            if bad:
                raise TypeError(f"phases {bad}: each value must be an rnsqp.Phase(stack, contacts, closed_form)")
            named = dict(phases)
        elif stack is None:
            raise ValueError("Controller needs a stack (or phases)")
        else:
            named = {"main": Phase(stack, tuple(contacts), closed_form)}
        if mode == "closed-form":
            missing = [n for n, p in named.items() if p.closed_form is None]
            if missing:
                raise ValueError("mode 'closed-form' needs a closed_form law" + (f" in phase(s) {missing}" if phases else ""))
        for h in hooks:
            if not (callable(getattr(h, "after_step", None)) or callable(getattr(h, "reset", None))):
                raise TypeError(f"hook {h!r} has neither after_step(state, cmd) nor reset()")
        self.system = system
        self.mode = mode
        self.torque_limits, self.joint_limits = torque_limits, joint_limits
        self.dt, self.limit_horizon = dt, limit_horizon
        self.solver_name = solver
        self._plans = {n: _Plan(n, system, p, solver) for n, p in named.items()}
        self._first = next(iter(self._plans))
        self._plan = self._plans[self._first]
        self._has_phases = phases is not None
        self.hooks = list(hooks)
        self.saturate = saturate
        self.halted = False
        self.compare = (mode == "qp") if compare is None else bool(compare)
        self.workspace = Workspace(system.model)  # Pinocchio Data reused every tick
        self.limits = LimitTables(system)
        # the motor limits the torques are clipped to, read now as the limit rows are; round-off past a
        # bound the QP kept (~1e-15 N·m, measured) is clipped but is no saturation: the scale of that test
        self._tau_lo, self._tau_hi = system.torque_lower.copy(), system.torque_upper.copy()
        with np.errstate(invalid="ignore"):
            self._tau_tol = 1e-9 * (1.0 + np.maximum(np.abs(np.where(np.isfinite(self._tau_lo), self._tau_lo, 0.0)),
                                                     np.abs(np.where(np.isfinite(self._tau_hi), self._tau_hi, 0.0))))
        # no motor with a finite limit (the space robots): nothing can be clipped or named saturated, whatever tau is
        self._motor_limited = bool(np.isfinite(self._tau_lo).any() or np.isfinite(self._tau_hi).any())

    # ---- the active phase ------------------------------------------------------------------------
    @property
    def phase(self) -> str:
        """Name of the active phase ("main" for a controller made from one stack)."""
        return self._plan.name

    @property
    def _phase_label(self) -> str | None:
        """The phase a Command reports: None for a controller made from one stack."""
        return self.phase if self._has_phases else None

    @property
    def phases(self) -> tuple[str, ...]:
        return tuple(self._plans)

    def switch(self, phase: str) -> None:
        """Make ``phase`` the active one from the next tick (its solver keeps its own warm start)."""
        if phase not in self._plans:
            raise KeyError(f"no phase {phase!r}; this controller has {list(self._plans)}")
        self._plan = self._plans[phase]

    @property
    def stack(self) -> Stack:
        return self._plan.stack

    @property
    def contacts(self) -> list[Contact]:
        return self._plan.contacts

    @property
    def layout(self) -> Layout:
        return self._plan.layout

    @property
    def closed_form(self) -> ClosedFormLaw | None:
        return self._plan.closed_form

    @property
    def qp(self):
        """The active phase's solver."""
        return self._plan.qp

    @qp.setter
    def qp(self, solver) -> None:
        self._plan.qp = solver

    def halt(self) -> None:
        """From the next tick: zero torque and no solve (``cmd.halted``), until :meth:`reset`."""
        self.halted = True

    def context(self, state: State) -> TickContext:
        """The tick context at a state (validates the state). Valid until the next call."""
        dyn = self.system.dynamics(state.q, state.v, self.workspace)
        return TickContext(self.system, state, dyn, self.layout, self.dt, limits=self.limits)

    def _check_rows(self, ctx: TickContext, task, rows: TaskRows) -> None:
        nx = self.layout.nx
        if rows.A.ndim != 2 or rows.A.shape[1] != nx or rows.b.shape != (rows.A.shape[0],):
            raise TaskError(f"task {task.name!r}: rows have shapes A{rows.A.shape}, b{rows.b.shape}; expected A (r, {nx}), b (r,)")
        # one sum is cheaper than two isfinite scans; a non-finite sum (or an overflow) gets the exact test. A kept
        # selection matrix (a posture's, the joint limits') is finite by construction: its b alone is summed
        b_sum = float(_add_all(rows.b, None))
        total = b_sum if is_kept_selection(rows.A) else float(_add_all(rows.A, None)) + b_sum
        if not math.isfinite(total) and not (np.isfinite(rows.A).all() and np.isfinite(rows.b).all()):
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
        if self.halted:
            return self._halted_command()
        t0 = time.perf_counter()
        ctx = self.context(state)
        t1 = time.perf_counter()
        hard = hard_constraints(ctx, self.contacts, self.torque_limits, self.joint_limits, self.limit_horizon)
        t2 = time.perf_counter()
        levels = self._task_rows(ctx)
        t3 = time.perf_counter()
        timing = {"dynamics": t1 - t0, "hard_rows": t2 - t1, "task_rows": t3 - t2}
        x_cf = law_out = None
        if self.closed_form is not None:
            x_cf, law_out = self._closed_form(ctx, hard)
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
            unmet=sol.unmet, timing=timing, phase=self._phase_label,
        )
        if x_cf is not None:
            cmd.closed_form_ddq = x_cf[:nv]
            cmd.closed_form_tau = cmd.tau if sol.x is x_cf else torques(ctx, self.contacts, x_cf)
            if sol.x is not x_cf and not sol.binding:
                cmd.closed_form_abs_diff = float(np.linalg.norm(cmd.ddq - cmd.closed_form_ddq))
                cmd.closed_form_diff = cmd.closed_form_abs_diff / max(float(np.linalg.norm(cmd.closed_form_ddq)), 1e-12)
            forces = {n: x_cf[s].copy() for n, s in self.layout.contacts.items()}
            if law_out is not None and law_out.tau is not None:  # the law's own torques (e.g. Eq. 38)
                tau_law = np.asarray(law_out.tau, dtype=float)
                if tau_law.shape != (self.system.nu,):
                    raise TaskError(f"closed-form law returned tau of shape {tau_law.shape}; expected ({self.system.nu},)")
                cmd.law_torque_gap = float(np.max(np.abs(tau_law - cmd.closed_form_tau))) if tau_law.size else 0.0
                cmd.closed_form_tau = tau_law.copy()
            if law_out is not None and law_out.forces is not None:
                unknown = set(law_out.forces) - set(forces)
                if unknown:
                    raise TaskError(f"closed-form law returned forces of {sorted(unknown)}; the contacts are {sorted(forces)}")
                forces.update({n: np.asarray(f, dtype=float).copy() for n, f in law_out.forces.items()})
            if self.mode == "closed-form":
                cmd.tau, cmd.ddq = cmd.closed_form_tau, cmd.closed_form_ddq
                cmd.forces = forces
                cmd.solve_time_s = timing["closed_form"]
        cmd.tau_plan = cmd.tau.copy()
        for h in self.hooks:
            after = getattr(h, "after_step", None)
            if after is not None:
                after(state, cmd)
        self._fallback(cmd, fallback)
        return cmd

    def _halted_command(self) -> Command:
        return Command(tau=np.zeros(self.system.nu), ddq=None, forces={}, residuals={}, binding=[], levels=[],
                       infeasible=False, solve_time_s=0.0, phase=self._phase_label, halted=True)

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
            self._plan.qp = make_solver(self.solver_name)  # warm start reset: the next tick starts clean
            backup = self._backup_solver()
            sol2, why2 = self._try(backup, hard, levels)
            notes.append(f"{self.solver_name} failed ({why}); warm start reset; solved by {backup_name(self.solver_name)}"
                         + ("" if why2 is None else f", which failed too ({why2}): zero acceleration"))
            sol = sol2 if why2 is None else report_solution(np.zeros(self.layout.nx), hard, levels, 0.0, None, "failed")
        # "hqp" checks its exact answers against every limit itself (and they keep the physics rows)
        broken = [] if getattr(self.qp, "last_verified", False) and why is None else hard_violations(sol.x, hard)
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
        if not math.isfinite(float(_add_all(sol.x, None))) and not np.all(np.isfinite(sol.x)):  # a finite sum: all finite
            return sol, "non-finite solution"
        if any(lv.status == "failed" for lv in sol.levels):
            return sol, "solver status failed"
        return sol, None

    def _backup_solver(self):
        if self._plan.backup is None:
            self._plan.backup = make_solver(backup_name(self.solver_name))
        return self._plan.backup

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
        if self._plan.soft is None:
            self._plan.soft = make_solver(self.solver_name)
        sol, why = self._try(self._plan.soft, kept, [[("joint_limits", rows, 1.0)]] + list(levels))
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
        lo, hi = self._tau_lo, self._tau_hi
        if self._motor_limited:
            excess = np.maximum(cmd.tau - hi, lo - cmd.tau)
            if self.saturate and excess.max(initial=0.0) > 0.0:
                cmd.tau = np.clip(cmd.tau, lo, hi)
            over = excess > self._tau_tol
        if self._motor_limited and over.any():
            cmd.saturated = [self.system.actuator_names[i] for i in np.flatnonzero(over)]
            worst = float(np.max(excess))
            if self.saturate:
                notes.append(f"torques clipped to the motor limits ({', '.join(cmd.saturated)}; by up to {worst:.3g} N·m); "
                             "ddq is the plan before clipping")
            else:
                notes.append(f"torques beyond the motor limits sent unclipped (saturate=False: {', '.join(cmd.saturated)}; "
                             f"by up to {worst:.3g} N·m)")
        if notes:
            cmd.fallback = "; ".join(notes)
            if any(lv.status in ("relaxed", "failed") for lv in cmd.levels):
                cmd.infeasible = True

    @property
    def contact_frames(self) -> list[str]:
        """Frames of the contacts this controller plans (the runner's probe counts other contacts as unplanned)."""
        return [f for f in (getattr(c, "frame", None) for c in self.contacts) if f]

    def reset(self) -> None:
        """Before a new run: fresh solvers (no warm start), the first phase, not halted, and ``reset()`` of every
        task, contact, closed-form law and hook that has one (each object once)."""
        for plan in self._plans.values():
            plan.fresh_solvers()
        self._plan = self._plans[self._first]
        self.halted = False
        seen: set[int] = set()
        for plan in self._plans.values():
            for obj in [*plan.stack.tasks, *plan.contacts, plan.closed_form]:
                reset_once(obj, seen)
        for h in self.hooks:
            reset_once(h, seen)

    def closed_form_solution(self, ctx: TickContext, hard=None) -> np.ndarray:
        """x = [dv; lambda] of the closed-form law, completed by the physics (base rows, contacts)."""
        return self._closed_form(ctx, hard)[0]

    def _closed_form(self, ctx: TickContext, hard=None) -> tuple[np.ndarray, LawResult | None]:
        if hard is None:
            hard = hard_constraints(ctx, self.contacts, self.torque_limits, self.joint_limits, self.limit_horizon)
        out = self.closed_form(ctx)
        law_out = out if isinstance(out, LawResult) else None
        dd = np.asarray(out.ddq if law_out is not None else out, dtype=float)
        nv, nu = self.layout.nv, self.system.nu
        if dd.shape == (nu,):
            full = np.full(nv, np.nan)
            full[self.system.actuated] = dd
        elif dd.shape in ((nv,), (self.layout.nx,)):
            full = dd
        else:
            raise TaskError(f"closed-form law returned shape {dd.shape}; expected ({nu},), ({nv},) or ({self.layout.nx},)")
        return complete_acceleration(hard, full, self.layout), law_out

    def describe(self) -> str:
        """The active phase's stack as a table, with row counts from the home state."""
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
