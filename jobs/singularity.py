"""Algorithmic singularities of S1–S4: the coupling inertia M_bm loses rank on a joint-space path.

For each robot and partition (:data:`CASES`):

1. :func:`find_singular` minimises the relative smallest singular value ``sigma_min / sigma_max`` of
   M_bm over the partition's active joints (Nelder–Mead from the home keyframe, inside the joint
   ranges), giving a configuration q* where M_bm is (numerically) rank deficient;
2. :func:`path_states` samples a straight joint path through q* (direction home -> q*), as a 1 kHz
   loop moving at ``speed`` along it would see it: one state per tick, the closest one half a tick
   step from q*, joint velocity ``speed`` along the path, base velocity per :class:`Case`;
3. :func:`sweep` runs, at each state, a one-level stack that needs M_bm's pseudoinverse (an imposed
   force, inertial damping on a moving base, or S1's attitude feedback) through the Controller
   (default solver ``"hqp"``) and, on the same tick, the undamped closed-form law
   ``ddtheta = M_bm^+ (F_ref - dM_bm/dt dtheta)`` with a pseudoinverse of tiny threshold
   (:data:`UNDAMPED_RTOL`), and records sigma_min, |ddtheta| and |tau| of both.

No robot of S1–S4 has motor torque limits in its model, so nothing but the solver's rank threshold
and the joint-limit rows can bound the QP: :func:`sweep` reports what it does.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

import rnsqp
from rnsqp.controller import Controller
from rnsqp.laws.reactionless import PseudoinverseLaw
from rnsqp.laws.singularities import find_singular as _find_singular
from rnsqp.laws.singularities import q_index, relative_sigma_min
from rnsqp.rns import coupling_bias
from rnsqp.system import State, System
from rnsqp.tasks import BaseAttitude, ImposedForce
from rnsqp.tasks.damping import InertialDamping

from rnsqp.sims.space import ATT_AXIS, ATT_KD, ATT_KP, rotated_home

UNDAMPED_RTOL = 1e-15  # the undamped law's pseudoinverse threshold (relative): only round-off is cut
SPEED = 0.5  # rad/s along the path
DT = 1e-3  # s, control period: the path is sampled once per tick
HALF_WIDTH = 0.1  # rad, the path runs this far either side of q*
RANGE_MARGIN = 0.05  # rad kept from each joint limit by the search


@dataclass(frozen=True)
class Case:
    """One robot/partition and the stack that needs M_bm's pseudoinverse there.

    ``kind``: "force" (ImposedForce with ``value`` = F_ref, base-row units N, N·m), "damping"
    (InertialDamping with gain ``value`` [N·s/m, N·m·s/rad], base moving at ``base_speed`` on every
    base coordinate), or "attitude" (BaseAttitude: S1's Eq. 18 feedback, the base ``value`` deg off).
    Free-floating robots get the base velocity of zero total momentum.
    """

    robot: str
    partition: str
    kind: str
    value: float
    base_speed: float = 0.0
    label: str = ""
    damping: float = 0.0  # the damped variant's factor [units of M_bm's singular values]; 0: none offered
    attitude_axis: tuple[float, ...] = field(default=tuple(ATT_AXIS))

    @property
    def name(self) -> str:
        return f"{self.robot}/{self.partition}"


CASES: tuple[Case, ...] = (
    Case("space-arm7", "base", "force", 1.0, label="S1, full base partition: ImposedForce F_ref = 1 N·m about base z",
         damping=2.0),
    Case("space-arm7", "attitude", "attitude", 1.0, label="S1, attitude partition: BaseAttitude (Eq. 18), base 1 deg off"),
    Case("space-ets7", "attitude", "force", 1.0, label="S1 (ETS-VII), attitude partition: ImposedForce 1 N·m about base z",
         damping=1.5),
    Case("flexible-base", "base", "damping", 50.0, 0.01, "S2: InertialDamping G = 50, base swaying at 0.01 m/s, rad/s",
         damping=0.05),
    Case("macro-mini", "macro", "damping", 50.0, 0.05, "S3: InertialDamping G = 50, macro joints at 0.05 rad/s", damping=3.0),
    Case("upper-body", "compensate-left", "damping", 20.0, 0.02, "S4: InertialDamping G = 20 on the left arm, base at 0.02 rad/s",
         damping=0.03),
)


def find_singular(system: System, partition, starts: int = 3, seed: int = 0) -> np.ndarray:
    """:func:`rnsqp.laws.singularities.find_singular` with this study's margin from the joint limits."""
    return _find_singular(system, partition, starts, seed, RANGE_MARGIN)


def _base_velocity(system: System, partition, q: np.ndarray, v: np.ndarray, case: Case) -> np.ndarray:
    if system.bridge.free:  # zero total momentum: the base moves as the joint motion makes it
        f = system.bridge.free[0]
        b = np.arange(f.vadr, f.vadr + 6)
        M = system.dynamics(q, np.zeros(system.nv)).M
        v = v.copy()
        v[b] = -np.linalg.solve(M[np.ix_(b, b)], M[b] @ v)
        return v
    v = v.copy()
    v[list(partition.base)] = case.base_speed
    return v


def path_states(system: System, partition, q_star: np.ndarray, case: Case, speed: float = SPEED,
                dt: float = DT, half_width: float = HALF_WIDTH) -> tuple[np.ndarray, list[State]]:
    """States on the straight joint path through q* (direction home -> q*), one per tick.

    Returns (s, states): s [rad] the signed distance from q* along the path (|dq| = 1 per rad), the
    samples at ``(k + 1/2) speed dt`` so the closest is half a step from q*.
    """
    home = system.keyframe("home").q
    qi = q_index(system, partition.active)
    d = q_star[qi] - home[qi]
    d = d / np.linalg.norm(d)
    h = speed * dt
    n = int(round(half_width / h))
    s = (np.arange(-n, n) + 0.5) * h
    states = []
    for k, sk in enumerate(s):
        q = q_star.copy()
        q[qi] = q_star[qi] + sk * d
        v = np.zeros(system.nv)
        v[list(partition.active)] = speed * d
        states.append(State(q=q, v=_base_velocity(system, partition, q, v, case), t=k * dt))
    return s, states


def make_stack(system: System, case: Case, damping: float = 0.0):
    """The case's one-level stack (its rows damped by ``damping``) and the undamped closed-form law."""
    p = system.partition(case.partition)
    act = list(p.active)
    if case.kind == "attitude":
        if damping:
            raise ValueError(f"case {case.name}: BaseAttitude has no damped variant")
        _, R_ref = rotated_home(system, -case.value, np.asarray(case.attitude_axis))
        task = BaseAttitude(target=R_ref, kp=ATT_KP, kd=ATT_KD)

        def rhs(ctx, c):  # Eq. 18, F_ext = 0: the wanted base acceleration through the base rows
            return -c.M_b @ task.rows(ctx).b - coupling_bias(ctx.dyn, p)
    else:
        if case.kind == "force":
            F = np.zeros(p.n_base)
            F[-1] = case.value
            task = ImposedForce(p, F, name="imposed_force", damping=damping)
        elif case.kind == "damping":
            task = InertialDamping(p, case.value, damping=damping)
        else:
            raise ValueError(f"case {case.name}: unknown kind {case.kind!r}")

        def rhs(ctx, c):  # Eqs. 17, 23: F_ref - dM_bm/dt dtheta
            return task.imposed_force_reference(ctx) - c.Mdot_bm @ ctx.state.v[act]

    law = PseudoinverseLaw(system, p, rhs, UNDAMPED_RTOL)  # zero on actuated joints outside the partition, as the QP
    return task, law


@dataclass
class Sweep:
    """Per-tick values along the path (arrays of len(s)). Accelerations [rad/s²], torques [N·m]."""

    case: Case
    s: np.ndarray
    sigma_rel: np.ndarray  # sigma_min / sigma_max of M_bm
    sigma: np.ndarray  # sigma_min [kg·m or kg·m²]
    qp_ddq: np.ndarray  # max |ddtheta| over the active joints, QP
    qp_tau: np.ndarray  # max |tau|, QP
    cf_ddq: np.ndarray  # the undamped law
    cf_tau: np.ndarray
    qp_residual: np.ndarray  # the stack's level-1 residual, QP
    binding: np.ndarray  # ticks on which a limit bound (bool)
    nominal_ddq: float  # max |ddtheta| of the law at the path's ends (|s| = half width)
    nominal_tau: float

    def summary(self) -> dict:
        i = int(np.argmin(self.sigma_rel))
        return {"case": self.case.name, "sigma_rel_min": float(self.sigma_rel[i]), "sigma_min": float(self.sigma[i]),
                "s_at_min_rad": float(self.s[i]), "sigma_rel_ends": float(min(self.sigma_rel[0], self.sigma_rel[-1])),
                "qp_ddq_peak": float(np.max(self.qp_ddq)), "qp_tau_peak": float(np.max(self.qp_tau)),
                "cf_ddq_peak": float(np.max(self.cf_ddq)), "cf_tau_peak": float(np.max(self.cf_tau)),
                "nominal_ddq": self.nominal_ddq, "nominal_tau": self.nominal_tau,
                "binding_ticks": int(self.binding.sum()), "ticks": int(self.s.size),
                "qp_residual_max": float(np.max(self.qp_residual))}


def sweep(case: Case, q_star: np.ndarray | None = None, system: System | None = None, damping: float = 0.0,
          controller: Callable | None = None, **path_kw) -> Sweep:
    """Run the case's stack (Controller, default solver; rows damped by ``damping``) and the undamped law
    along the path."""
    system = rnsqp.load(case.robot) if system is None else system
    p = system.partition(case.partition)
    q_star = find_singular(system, p) if q_star is None else q_star
    s, states = path_states(system, p, q_star, case, **path_kw)
    task, law = make_stack(system, case, damping)
    ctrl = Controller(system, task, closed_form=law) if controller is None else controller(system, task, law)
    act = list(p.active)
    rows = {k: np.zeros(s.size) for k in ("sr", "sg", "qd", "qt", "cd", "ct", "res")}
    binding = np.zeros(s.size, dtype=bool)
    for k, st in enumerate(states):
        rows["sr"][k], rows["sg"][k] = relative_sigma_min(system, p, st.q)
        cmd = ctrl.step(st)
        rows["qd"][k] = np.max(np.abs(cmd.ddq[act]))
        rows["qt"][k] = np.max(np.abs(cmd.tau))
        rows["cd"][k] = np.max(np.abs(cmd.closed_form_ddq[act]))
        rows["ct"][k] = np.max(np.abs(cmd.closed_form_tau))
        rows["res"][k] = cmd.levels[0].residual
        binding[k] = bool(cmd.binding)
    return Sweep(case, s, rows["sr"], rows["sg"], rows["qd"], rows["qt"], rows["cd"], rows["ct"], rows["res"], binding,
                 float(max(rows["cd"][0], rows["cd"][-1])), float(max(rows["ct"][0], rows["ct"][-1])))


def main() -> None:  # pragma: no cover - the study behind docs/singularities.md
    for case in CASES:
        system = rnsqp.load(case.robot)
        q_star = find_singular(system, system.partition(case.partition))
        print(case.label)
        for lam in (0.0, case.damping) if case.damping else (0.0,):
            r = sweep(case, q_star, system, damping=lam).summary()
            print(f"  damping={lam}: " + ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                                                for k, v in r.items() if k != "case"))


if __name__ == "__main__":  # pragma: no cover
    main()
