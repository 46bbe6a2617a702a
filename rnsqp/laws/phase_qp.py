"""A phase without a closed form, in a closed-form Controller: its "law" is the phase's own prioritised QP.

``Controller(mode="closed-form", phases=...)`` needs a law in every phase. Some phases have none: e.g. a
humanoid's double support on two flat soles without an ankle on one leg, where the chain is locked through the
floor and Eq. 41 has no meaning (S6 lift-leg). :class:`PhaseQP` solves that phase's stack and contacts with
its own solver (its own warm start, fresh on ``reset()``), exactly as a QP-mode Controller of that phase would
without its fallbacks, and hands the solution x = [dv; lambda] over as the phase's law.
Give it the very stack and contact objects of the phase (the Controller binds them).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..formulation import hard_constraints
from ..solvers import DEFAULT_SOLVER, make_solver
from ..stack import as_stack
from ..task import Contact, TickContext


class PhaseQP:
    """The phase's prioritised QP as a closed-form law: ``law(ctx) -> x = [dv; lambda]``.

    Args:
        stack: the phase's stack (the same task objects as in its :class:`rnsqp.Phase`).
        contacts: the phase's planned contacts (the same objects).
        solver: as the Controller's (``"hqp"`` by default).
        torque_limits, joint_limits, limit_horizon: as the Controller's [limit_horizon in s, None: one period].
    """

    def __init__(self, stack, contacts: Sequence[Contact], solver: str = DEFAULT_SOLVER, torque_limits: bool = True,
                 joint_limits: bool = True, limit_horizon: float | None = None):
        self.stack = as_stack(stack)
        self.contacts = list(contacts)
        self.solver_name = solver
        self.torque_limits, self.joint_limits, self.limit_horizon = torque_limits, joint_limits, limit_horizon
        self.reset()

    def reset(self) -> None:
        """A fresh solver (no warm start), before a new run."""
        self.qp = make_solver(self.solver_name)

    def __call__(self, ctx: TickContext) -> np.ndarray:
        hard = hard_constraints(ctx, self.contacts, self.torque_limits, self.joint_limits, self.limit_horizon)
        levels = [[(t.name, t.rows(ctx), t.weight) for t in lvl.tasks] for lvl in self.stack.levels]
        x = self.qp.solve(hard, levels).x
        if not np.all(np.isfinite(x)):
            raise ArithmeticError(f"PhaseQP: the {self.solver_name!r} solve of this phase is not finite at t={ctx.t:.4f} s")
        return x
