"""What a run counts tick by tick, and the certificate ``qp_vs_closed_form_max``: the loop's metrics.

:class:`Tally` gathers, over every controller tick (logged or not), the counts the metrics report: nan,
infeasible, saturated and fallback ticks, the binding constraints, the unplanned limit forces and contacts
(:class:`rnsqp.sim.probes.ConstraintProbe`), and the closed-form gap (accelerations in rad/s² | m/s²,
Pinocchio coordinates). :data:`CORE_METRICS` names the metrics every run has.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["CORE_METRICS", "TickFacts", "Tally", "closed_form_gap", "closed_form_metric"]

CORE_METRICS = (
    "scenario",
    "robot",
    "controller",
    "duration_s",
    "ticks",
    "tick_us_median",
    "tick_us_p99",
    "qp_vs_closed_form_max",
    "nan_ticks",
    "infeasible_ticks",
    "unplanned_limit_ticks",
    "unplanned_contact_ticks",
    "saturated_ticks",
    "fallback_ticks",
)


@dataclass
class TickFacts:
    """What the loop reads off one tick's command (duck-typed: a missing attribute reads as nothing)."""

    infeasible: bool
    closed_form_diff: float | None
    binding: list[str]
    saturated: list[str]
    fallback: str | None

    @classmethod
    def of(cls, command: Any) -> "TickFacts":
        return cls(infeasible=bool(getattr(command, "infeasible", False)),
                   closed_form_diff=getattr(command, "closed_form_diff", None),
                   binding=list(getattr(command, "binding", None) or []),
                   saturated=list(getattr(command, "saturated", None) or []),
                   fallback=getattr(command, "fallback", None))


@dataclass
class Tally:
    """The run's counters (see module doc); the loop adds each tick's command and physics steps."""

    nan_ticks: int = 0
    infeasible_ticks: int = 0
    saturated_ticks: int = 0
    fallback_ticks: int = 0
    limit_ticks: int = 0
    contact_ticks: int = 0
    binding_ticks: dict[str, int] = field(default_factory=dict)
    fallbacks: dict[str, dict] = field(default_factory=dict)  # kind -> first time, ticks, first text (20 kinds)
    limit_joints: dict[str, int] = field(default_factory=dict)
    contact_pairs: dict[str, int] = field(default_factory=dict)
    cf_abs_max: float | None = None  # max over compared ticks of |q̈_QP − q̈_CF| (NaN propagates)
    cf_norm_max: float = 0.0  # max over compared ticks of |q̈_CF|: the run's scale of the closed form

    def add_command(self, t: float, command: Any, facts: TickFacts, is_nan: bool) -> None:
        """Count one tick's command (``command`` may be None: the state was bad) at simulation time t [s]."""
        if facts.closed_form_diff is not None:
            d_abs, n_cf = closed_form_gap(command)
            self.cf_norm_max = max(self.cf_norm_max, n_cf) if math.isfinite(n_cf) else math.nan
            # NaN propagates, as np.max over all ticks would
            if (self.cf_abs_max is None or math.isnan(d_abs)
                    or (not math.isnan(self.cf_abs_max) and d_abs > self.cf_abs_max)):
                self.cf_abs_max = d_abs
        for b in facts.binding:
            self.binding_ticks[b] = self.binding_ticks.get(b, 0) + 1
        self.nan_ticks += is_nan
        self.infeasible_ticks += facts.infeasible
        self.saturated_ticks += bool(facts.saturated)
        fb = facts.fallback
        if fb:
            self.fallback_ticks += 1
            key = _fallback_kind(fb)
            if key in self.fallbacks:
                self.fallbacks[key]["ticks"] += 1
            elif len(self.fallbacks) < 20:
                self.fallbacks[key] = {"first_t": t, "ticks": 1, "text": fb}

    def add_physics(self, limits: set[str], contacts: set[str]) -> None:
        """Count what the probe saw during one tick's physics steps: joints with a limit force, contact pairs."""
        self.limit_ticks += bool(limits)
        self.contact_ticks += bool(contacts)
        for j in limits:
            self.limit_joints[j] = self.limit_joints.get(j, 0) + 1
        for c in contacts:
            self.contact_pairs[c] = self.contact_pairs.get(c, 0) + 1


def _fallback_kind(text: str) -> str:
    """A fallback text without its numbers and names in parentheses: one key per kind of fallback."""
    out, depth = [], 0
    for ch in text:
        depth += ch == "("
        if not depth and not ch.isdigit():
            out.append(ch)
        depth -= ch == ")" and depth > 0
    return "".join(out)


def closed_form_gap(command) -> tuple[float, float]:
    """(|q̈_QP − q̈_CF|, |q̈_CF|) of one compared tick, 2-norms over the nv accelerations [rad/s² | m/s²].

    Read from ``command.closed_form_abs_diff`` when the command carries it (:class:`rnsqp.Command`: in
    closed-form mode its ``ddq`` is the law's, so the QP's is gone), else from ``ddq - closed_form_ddq``."""
    cf_ddq = getattr(command, "closed_form_ddq", None)
    if cf_ddq is None:
        raise ValueError("the command gives closed_form_diff but no closed_form_ddq: "
                         "qp_vs_closed_form_max is normalised by the run's largest |closed_form_ddq|")
    cf_ddq = np.asarray(cf_ddq, dtype=float)
    d_abs = getattr(command, "closed_form_abs_diff", None)
    if d_abs is None:
        d_abs = np.linalg.norm(np.asarray(command.ddq, dtype=float) - cf_ddq)
    if math.isnan(float(command.closed_form_diff)):
        d_abs = math.nan
    return float(d_abs), float(np.linalg.norm(cf_ddq))


def closed_form_metric(abs_max: float | None, norm_max: float) -> float | None:
    """``qp_vs_closed_form_max``: max over ticks |q̈_QP − q̈_CF| / max over ticks |q̈_CF| (see :func:`rnsqp.sim.loop.simulate`)."""
    if abs_max is None:
        return None
    if math.isnan(abs_max) or math.isnan(norm_max):
        return math.nan
    if norm_max == 0.0:  # the closed form asked for no motion on any tick: any difference is all of it
        return 0.0 if abs_max == 0.0 else math.inf
    return abs_max / norm_max
