"""Inertial damping (Eqs. 22–23, 27) for a free vibration: conditioned rows, gravity-consistent deflection, centering.

:class:`~rnsqp.tasks.damping.InertialDamping` imposes ``F_bm = G V_b`` on every base row (Eq. 22). Run as printed on
a flexible base released from a deflection, three things go wrong in MuJoCo (measured on ``flexible-base``
and ``macro-mini``, sims/flexible.py):

1. **Ill-conditioned rows.** The 6x7 coupling inertia of ``flexible-base`` has singular values
   4.48, 2.11, 0.99, 0.19, 0.0093, 0.0035 at home: rows along the last two left singular vectors ask for
   joint accelerations ~300x larger per unit force. Measured with Eq. 23 as printed (InertialDamping, all
   6 rows) and sims/flexible.py's G_b: joint limits bind from 0.65 s, 62 rad/s at 1.0 s.
   ``rank=r`` keeps the rows of the r strongest directions only, ``U_r^T (M ddtheta + dM dtheta - F) = 0``;
   the lower levels then also act along the weak directions (they push the base with at most s_(r+1) times
   their acceleration). The closed form is Eq. 23 with the rank-r truncated ``M_r = U_r S_r V_r^T``.
2. **Gravity.** With gravity the base's static equilibrium moves when the arm moves,
   ``X_eq(theta) = X_home + E (theta - theta_home)``, ``E = -K^-1 dg_b/dtheta`` (K = spring plus gravity
   stiffness of the base rows). Eq. 20's dX_b is the deflection *from the equilibrium*, ``Y = X_b - E dtheta``;
   in Y the base rows read ``M_b dV_Y + D_b V_Y + K Y = -(M_bm + M_b E) ddtheta - ...`` (Eq. 21 with the
   coupling inertia ``M_bm + M_b E``). ``equilibrium=E`` uses that coupling inertia and ``V_Y = V_b - E dtheta``,
   so the base closes exactly as Eq. 24 in Y (to first order). Fed the raw V_b instead, the damping chases
   the arm's own weight shift: the quasi-static loop ``dL/dt = -G K^-1 (dg_b/dtheta) M^+ L`` has eigenvalues
   +0.95 /s; measured (rank 4, no E): base tilt -1.8 deg at 1.5 s, -5.3 deg at 2.5 s, joint limits from 1.7 s.
3. **The absorbed momentum stays in the arm.** ``d/dt(M_bm dtheta) = G V_b`` integrates to
   ``M_bm dtheta = G (X_b - X_b0)``: once the base is still, the joints keep moving with the coupling momentum
   ``-G X_b0`` (the RNS level below cannot change it); measured (rank 4 and E, no centering): the arm
   drifts 0.3–0.8 rad/s, the base tilts with its weight, joint limits from 3.05 s. ``centering=(kp, kd)``
   adds the force a slow posture PD would impose, ``M (-kp (theta - theta_home) - kd dtheta)``, which returns
   the momentum and the posture through the base springs at a bandwidth well below the base modes.

Imposed force and rows (M = M_bm, or M_bm + M_b E with ``equilibrium``; dM/dt likewise):

    F_ref = G V + M a_c,   V = V_b - E dtheta,   a_c = -kp (theta - theta_home) - kd dtheta
    rows:  U_r^T M ddtheta = U_r^T (F_ref - dM/dt dtheta)

With ``rank=None``, ``equilibrium=None`` and ``centering=(0, 0)`` this is InertialDamping exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rnsqp.task import TaskError, TaskRows, TickContext

from .damping import InertialDamping


@dataclass(frozen=True)
class DampingTerms:
    """One tick's terms (see the module doc); the closed form reads them too."""

    M: np.ndarray  # coupling inertia used (n_base x n_active)
    Mdot: np.ndarray  # its time derivative
    M_r: np.ndarray  # rank-r truncation U_r S_r V_r^T (= M for rank None)
    U_r: np.ndarray  # the kept left singular vectors (n_base x r)
    singular_values: np.ndarray  # of M, descending
    V: np.ndarray  # velocity the gain acts on (V_b - E dtheta) [m/s, rad/s]
    F_c: np.ndarray  # centering force M a_c [N, N·m]
    F_ref: np.ndarray  # G V + F_c


class CenteredInertialDamping(InertialDamping):
    """Eq. 22/23 (or 27) with conditioned rows, gravity-consistent deflection and slow centering.

    Args:
        partition: partition (or its name) whose base rows are damped and whose active joints act.
        gain: G (scalar, diagonal vector or n_base x n_base matrix) [N·s/m, N·m·s/rad].
        rank: keep the rows of the ``rank`` strongest left singular directions of M (None: all).
        equilibrium: E (n_base x n_active), ``X_eq = X_home + E (theta - theta_home)``; None: no gravity shift.
        centering: (kp [1/s²], kd [1/s]) of the slow posture whose force is added to F_ref.
        home: active-joint posture the centering returns to (default: the home keyframe).
    """

    def __init__(self, partition=None, gain=1.0, rank: int | None = None, equilibrium=None,
                 centering: tuple[float, float] = (0.0, 0.0), home=None, name: str = "inertial_damping",
                 weight: float = 1.0):
        super().__init__(partition, gain, name, weight)
        self.rank, self.equilibrium, self.centering, self.home = rank, equilibrium, tuple(centering), home
        self.last_singular_values: np.ndarray | None = None

    def bind(self, system) -> None:
        super().bind(system)
        p = self.partition
        self._b, self._a = list(p.base), list(p.active)
        if self.rank is not None and not 1 <= self.rank <= min(p.n_base, p.n_active):
            raise TaskError(f"task {self.name!r}: rank must be in 1..{min(p.n_base, p.n_active)}, got {self.rank}")
        if self.equilibrium is None:
            self.E = None
        else:
            self.E = np.asarray(self.equilibrium, dtype=float)
            if self.E.shape != (p.n_base, p.n_active):
                raise TaskError(f"task {self.name!r}: equilibrium has shape {self.E.shape}, expected ({p.n_base}, {p.n_active})")
        if len(self.centering) != 2 or min(self.centering) < 0:
            raise TaskError(f"task {self.name!r}: centering must be (kp >= 0, kd >= 0), got {self.centering}")
        home = system.joint_positions(system.keyframe().q)[self._a] if self.home is None else np.asarray(self.home, float)
        if home.shape != (p.n_active,):
            raise TaskError(f"task {self.name!r}: home has shape {home.shape}, expected ({p.n_active},)")
        self._home = home

    def terms(self, ctx: TickContext) -> DampingTerms:
        """The tick's terms, computed once per tick (shared with a closed form through ``ctx.memo``)."""
        return ctx.memo(self, lambda: self._terms(ctx))

    def _terms(self, ctx: TickContext) -> DampingTerms:
        c = ctx.coupling(self.partition)
        th = ctx.state.v[self._a]
        V = ctx.state.v[self._b]
        M, Mdot = c.M_bm, c.Mdot_bm
        if self.E is not None:
            Mdot_b = ctx.dyn.Mdot[np.ix_(self._b, self._b)]
            M, Mdot = M + c.M_b @ self.E, Mdot + Mdot_b @ self.E
            V = V - self.E @ th
        U, S, Vt = np.linalg.svd(M, full_matrices=False)
        r = len(S) if self.rank is None else self.rank
        M_r = M if self.rank is None else (U[:, :r] * S[:r]) @ Vt[:r]
        kp, kd = self.centering
        a_c = -kp * (ctx.system.joint_positions(ctx.state.q)[self._a] - self._home) - kd * th
        F_c = M @ a_c
        out = DampingTerms(M=M, Mdot=Mdot, M_r=M_r, U_r=U[:, :r], singular_values=S, V=V, F_c=F_c, F_ref=self.G @ V + F_c)
        self.last_singular_values = S
        return out

    def imposed_force_reference(self, ctx: TickContext) -> np.ndarray:
        return self.terms(ctx).F_ref

    def rows(self, ctx: TickContext) -> TaskRows:
        d = self.terms(ctx)
        A = np.zeros((d.U_r.shape[1], ctx.layout.nx))
        A[:, self._a] = d.U_r.T @ d.M
        return TaskRows(A, d.U_r.T @ (d.F_ref - d.Mdot @ ctx.state.v[self._a]))
