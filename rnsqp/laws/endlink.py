"""Eq. 37 (Nenchev 2013, Sect. 5): the end-link RNS law with the pseudoinverse, for a fixed or a free base B.

    ddθ = M_Am^+ (F_A - M_A dV_A + A_T_B^T F_B - C_A - G_A) + P_Am ddθ_a                   (Eq. 37)
    τ   = M_Am^T dV_A + M_m ddθ + c_m + g_m - J^T F_B                                      (Eq. 38)

in end-link coordinates ``w = [V_A; θ]`` (:class:`rnsqp.endlink.EndLinkModel`; spatial vectors linear first,
A's frame; θ all joints, active and passive). The tasks fix only part of the end-link acceleration dV_A;
the rest, the base force F_B and any unregulated contact force are Lagrange-multiplier unknowns, fixed by
B's condition and by the passive joints taking no torque (the lower part of Eq. 33):

* **B fixed** (an arm on the ground, S5): unknowns A's angular acceleration α (the point task leaves A's
  orientation free) and F_B (6); conditions ``J_rel ddθ + a_A = dV_A`` (V_B stays zero, 6 rows) and the
  passive joints' torque-free rows; solved in least squares with one step of iterative refinement (a
  planar model's out-of-plane components are structurally free and come out zero).
* **B free, held by a contact** (a foot on the floor, S7): the hand's rows (tasks and contact constraints
  acting on A only) fix dV_A up to its free directions ξ; unknowns F_B (the foot wrench), the hand
  contacts' force variables other than the regulated f_n, and ξ; conditions: the foot stays still and
  the passive joints are torque-free — a square linear system.

Called as a ``closed_form=`` law it returns a :class:`rnsqp.LawResult` with Eq. 38's torques (actuator
order [N·m]) and, for a free B, the law's own contact forces (its Lagrange multipliers). ``last`` keeps the
tick's :class:`Eq37Solution`. The engine's ``cmd.law_torque_gap`` is then Eq. 38 vs the equation of motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import closed_form as cf
from ..controller import LawResult
from ..endlink import EndLinkModel, skew
from ..qp import null_basis
from ..rns import kernel_basis
from ..system import System


@dataclass
class Eq37Solution:
    """One tick of :class:`Eq37Law` (end-link coordinates; contact forces in world axes at their points)."""

    dv: np.ndarray  # generalized acceleration (Pinocchio coordinates)
    dV_A: np.ndarray  # A's spatial acceleration (its frame, linear first)
    ddtheta: np.ndarray  # all joints θ
    F_B: np.ndarray  # B's wrench (the Lagrange multiplier): B frame (fixed B) / the foot contact's frame (free B)
    tau: np.ndarray  # Eq. 38, actuated joints [N·m]
    ddtheta_a: np.ndarray | None  # the null-space input used (None: zero)
    hand_forces: np.ndarray | None = None  # free B: the hand contacts' force variables (f_n first)
    tau_passive: np.ndarray | None = None  # Eq. 38 on the passive joints (zero by construction)
    F_A: np.ndarray | None = None  # fixed B: the modelled contact wrench carried to A (A's frame)
    residual: float | None = None  # fixed B: |conditions| at the solution


class NullSpaceDamping:
    """Eq. 37's null-space input ``ddθ_a = -K_N dθ`` [rad/s²] (K_N = ``gain`` [1/s]; 0: the paper's ddθ_a = 0)."""

    def __init__(self, gain: float):
        self.gain = float(gain)

    def __call__(self, ctx) -> np.ndarray:
        return -self.gain * ctx.state.v[6 if ctx.system.bridge.free else 0:]


class Eq37Law:
    """Eq. 37 with the pseudoinverse for end-link A = ``link``, F_B by the Lagrange-multiplier method (module doc).

    Common arguments: ``force``: the task that regulates the hand's normal force (rows over x whose wanted
    value is f_n [N]); ``null``: Eq. 37's null-space input — None (ddθ_a = 0), a callable ``ctx -> ddθ_a``,
    an object with ``null_space_input(ctx)`` (e.g. the end-link reactionless task), or (free B only) a
    one-row task whose wanted value picks ddθ_a = s n in ker M_Am (e.g. balance).

    B fixed (the robot has no free joint): ``point``: the point task on A (``frame``, ``S(ctx)`` its
    tangential directions (k x 3, world), ``desired_acceleration(ctx)`` (3,) [m/s²]); ``contact``: the point's
    sliding contact (``geometry(ctx)["n"]``, ``normal_acceleration(ctx)``, ``name``); contact forces enter as
    their modelled value (f_n along the contact's force direction).

    B free: ``foot``: the contact that holds B (its 6-D wrench is F_B); ``hand_contacts``: A's contacts, the
    first one's force variable 0 being f_n; ``hand_rows``: the motion tasks that act on A only.
    """

    def __init__(self, system: System, link: str, force, null=None, *, point=None, contact=None, foot=None,
                 hand_contacts=(), hand_rows=()):
        self.system, self.force, self.null = system, force, null
        self.model = EndLinkModel(system, link)
        self.n = self.model.n
        self.fixed = self.model.floating_added
        if self.fixed:
            if point is None or contact is None:
                raise ValueError(f"Eq37Law on {system.name!r} (B fixed): give point= (the point task) and contact=")
            self.point, self.contact = point, contact
            self.passive = list(system.unactuated)
        else:
            if foot is None or not hand_contacts:
                raise ValueError(f"Eq37Law on {system.name!r} (B free): give foot= and hand_contacts=")
            self.foot, self.hand_contacts, self.hand_rows = foot, list(hand_contacts), list(hand_rows)
            self.passive = [i - 6 for i in system.unactuated if i >= 6]  # θ indices of the passive joints
            self.actuated = system.actuated - 6
        self.last: Eq37Solution | None = None

    def reset(self) -> None:
        self.last = None

    def __call__(self, ctx) -> LawResult:
        sol = self._fixed(ctx) if self.fixed else self._free(ctx)
        self.last = sol
        if self.fixed:
            return LawResult(sol.ddtheta, tau=sol.tau)
        x = np.full(ctx.layout.nx, np.nan)  # the law's own multipliers: no least-squares split of the forces
        x[: self.system.nv] = sol.dv
        forces = {self.foot.name: sol.F_B}
        k = 0
        for c in self.hand_contacts:
            forces[c.name] = sol.hand_forces[k : k + c.force_dim]
            k += c.force_dim
        for name, f in forces.items():
            x[ctx.layout.force(name)] = f
        return LawResult(x, tau=sol.tau, forces=forces)

    # ---- B fixed ------------------------------------------------------------------------------------
    def wanted_point_acceleration(self, ctx) -> np.ndarray:
        """The point's wanted world acceleration (3,): the task's along S, the contact's along the normal."""
        S = self.point.S(ctx)
        a = self.point.desired_acceleration(ctx)
        n = self.contact.geometry(ctx)["n"]
        return S.T @ np.linalg.solve(S @ S.T, S @ a) + n * self.contact.normal_acceleration(ctx)

    def _null_input(self, ctx):
        if self.null is None:
            return None
        if hasattr(self.null, "null_space_input"):
            return self.null.null_space_input(ctx)
        return self.null(ctx)

    def _fixed(self, ctx) -> Eq37Solution:
        tm = ctx.endlink(self.model)
        ct = tm.contacts(ctx.layout, [self.contact], ctx)
        r = tm.point_offset(self.point.frame)
        ddp = self.wanted_point_acceleration(ctx)
        f_n = float(self.force.target.sample(ctx.t)[0][0])
        lam = np.zeros(ctx.layout.nx)
        lam[ctx.layout.force(self.contact.name)] = f_n
        F_A = tm.X_T @ ct.JcB_T @ lam
        dd_a = self._null_input(ctx)
        dd_a = dd_a if dd_a is not None and np.any(dd_a) else None
        Mi = tm.M_Am_pinv
        p = self.passive

        def solve(u):  # (α, F_B) -> (dV_A, ddθ) by Eq. 37
            alpha, F_B = u[:3], u[3:]
            dV_A = tm.endlink_velocity_for_point(r, ddp, alpha)
            ddth = cf.eq37_endlink_acceleration(tm.M_Am, tm.M_A, F_A, dV_A, tm.X_T @ F_B, tm.h_A, np.zeros(6),
                                                ddtheta_a=dd_a, inverse=Mi, projector=tm.P_Am)
            return dV_A, ddth

        def residual(u):  # fixed base (6 rows) and passive joints (lower part of Eq. 33, τ_p = 0)
            dV_A, ddth = solve(u)
            base = tm.J_rel @ ddth + tm.a_A - dV_A
            lower = tm.M_Am.T @ dV_A + tm.M_m @ ddth + tm.h_m - tm.J_B.T @ u[3:]
            return np.concatenate([base, lower[p]])

        # the residual's linear part, from the same expressions without their constant terms:
        # dV_A = E α, ddθ = M_Am^+ (-M_A E α + A_T_B^T F_B)
        E = np.vstack([skew(r), np.eye(3)])
        D_alpha, D_F = Mi @ (-tm.M_A @ E), Mi @ tm.X_T
        K = np.block([[tm.J_rel @ D_alpha - E, tm.J_rel @ D_F],
                      [(tm.M_Am.T @ E + tm.M_m @ D_alpha)[p], (tm.M_m @ D_F - tm.J_B.T)[p]]])
        u = np.linalg.lstsq(K, -residual(np.zeros(9)), rcond=1e-12)[0]
        u = u + np.linalg.lstsq(K, -residual(u), rcond=1e-12)[0]  # one step of iterative refinement
        dV_A, ddth = solve(u)
        F_B = u[3:]
        tau = cf.eq38_endlink_torque(tm.M_Am, tm.M_m, tm.h_m, np.zeros_like(tm.h_m), tm.J_B, dV_A, ddth, F_B)
        return Eq37Solution(dv=ddth, dV_A=dV_A, ddtheta=ddth, F_B=F_B, tau=tau[self.system.actuated], ddtheta_a=dd_a,
                            tau_passive=tau[p], F_A=F_A, residual=float(np.linalg.norm(residual(u))))

    # ---- B free ---------------------------------------------------------------------------------------
    def _setup(self, ctx) -> dict:
        nv = self.system.nv
        tm = ctx.endlink(self.model)  # the tick's end-link terms: M_Am's pseudoinverse and projector once
        e = tm.e
        T = e.T
        # v̇ = T ẇ + d with d = [-X_BA a_A; 0], a_A A's spatial acceleration (own frame) at ẇ = 0
        acc = ctx.dyn.frame_drift(self.model.link, "local")
        V = ctx.dyn.frame_velocity(self.model.link, "local")
        a_A = acc.copy()
        a_A[:3] -= np.cross(V[3:], V[:3])  # classical -> spatial
        d = np.zeros(nv)
        d[:6] = -T[:6, :6] @ a_A
        # the hand's rows (tasks + contact constraints) act on dV_A only: A dv = b, dv = T ẇ + d, A T = [W, 0]
        rows = [t.rows(ctx) for t in self.hand_rows] + [c.constraint(ctx) for c in self.hand_contacts]
        A = np.vstack([r.A[:, :nv] for r in rows])
        b = np.concatenate([r.b for r in rows])
        AT = A @ T
        if np.abs(AT[:, 6:]).max() > 1e-9 * max(1.0, np.abs(AT).max()):
            raise RuntimeError("Eq37Law: a hand row acts on joints, not on the end-link only")
        W = AT[:, :6]
        dV0 = np.linalg.lstsq(W, b - A @ d, rcond=None)[0]
        Nh, rank = null_basis(W)
        if rank != W.shape[0]:
            raise RuntimeError(f"Eq37Law: the {W.shape[0]} hand rows have rank {rank}")
        # contact forces in end-link coordinates: Q_w = T^T J_c^T lambda, lambda = [F_B (6); hand forces]
        JcT = np.hstack([self.foot.jacobian_transpose(ctx)] + [c.jacobian_transpose(ctx) for c in self.hand_contacts])
        return dict(tm=tm, e=e, T=T, d=d, dV0=dV0, Nh=Nh, Phi=T.T @ JcT, JcT=JcT, f_n=float(self.force.rows(ctx).b[0]),
                    foot=self.foot.constraint(ctx))

    def _solve(self, ctx, S: dict, ddtheta_a: np.ndarray | None) -> Eq37Solution:
        e, T, d, dV0, Nh, Phi, f_n, foot = S["e"], S["T"], S["d"], S["dV0"], S["Nh"], S["Phi"], S["f_n"], S["foot"]
        n, nv = self.n, self.system.nv
        a = np.zeros(n) if ddtheta_a is None else np.asarray(ddtheta_a, float)
        nl, nxi = Phi.shape[1], Nh.shape[1]
        # unknowns u = [F_B (6); other hand forces; xi (free part of dV_A)]; f_n given
        nu_ = 6 + (nl - 7) + nxi
        if nu_ != 6 + len(self.passive):
            raise RuntimeError(f"Eq37Law: {nu_} unknowns for {6 + len(self.passive)} conditions")
        Sl = np.zeros((nl, nu_))
        Sl[:6, :6] = np.eye(6)
        Sl[7:, 6 : 6 + nl - 7] = np.eye(nl - 7)
        l0 = np.zeros(nl)
        l0[6] = f_n
        Sx = np.zeros((nxi, nu_))
        Sx[:, nu_ - nxi :] = np.eye(nxi)
        Mi, P = S["tm"].M_Am_pinv, S["tm"].P_Am
        # Eq. 37: ddθ = g0 + G u, dV_A = dV0 + Nh Sx u
        g0 = Mi @ (Phi[:6] @ l0 - e.M_A @ dV0 - e.h[:6]) + P @ a
        G = Mi @ (Phi[:6] @ Sl - e.M_A @ Nh @ Sx)
        w0, Wu = np.concatenate([dV0, g0]), np.vstack([Nh @ Sx, G])
        Af = foot.A[:, :nv] @ T  # foot still: A_f (T ẇ + d) = b_f
        K1, k1 = Af @ Wu, foot.b - foot.A[:, :nv] @ d - Af @ w0
        r = [6 + p for p in self.passive]  # passive joints torque-free: lower part of Eq. 33
        K2 = e.M[r] @ Wu - Phi[r] @ Sl
        k2 = -(e.M[r] @ w0 + e.h[r] - Phi[r] @ l0)
        u = np.linalg.solve(np.vstack([K1, K2]), np.concatenate([k1, k2]))
        lam = l0 + Sl @ u
        dV_A = dV0 + Nh @ (Sx @ u)
        F_B = lam[:6]
        # Eq. 37 as printed (rnsqp.closed_form), with the multipliers now known
        g_A = e.g[:6]
        ddtheta = cf.eq37_endlink_acceleration(e.M_Am, e.M_A, Phi[:6, 6:] @ lam[6:], dV_A, Phi[:6, :6] @ F_B,
                                               e.h[:6] - g_A, g_A, a, inverse=Mi, projector=P)
        dv = T @ np.concatenate([dV_A, ddtheta]) + d
        # Eq. 38: tau = M_Am^T dV_A + M_m ddθ + c_m + g_m - J^T F_B (the hand's force is on A: no joint rows)
        tau_all = (cf.eq38_endlink_torque(e.M_Am, e.M_m, e.h[6:] - e.g[6:], e.g[6:], Phi[6:, :6].T, dV_A, ddtheta, F_B)
                   - Phi[6:, 6:] @ lam[6:])
        return Eq37Solution(dv=dv, dV_A=dV_A, ddtheta=ddtheta, F_B=F_B, tau=tau_all[self.actuated], ddtheta_a=a,
                            hand_forces=lam[6:], tau_passive=tau_all[self.passive])

    def solve(self, ctx, ddtheta_a: np.ndarray | None = None) -> Eq37Solution:
        """The free-B law at a tick for a given ddθ_a (None: zero)."""
        return self._solve(ctx, self._setup(ctx), ddtheta_a)

    def _free(self, ctx) -> Eq37Solution:
        S = self._setup(ctx)
        if self.null is None or (callable(self.null) and not hasattr(self.null, "rows")):
            return self._solve(ctx, S, self._null_input(ctx))
        # ddθ_a = s n in ker M_Am: the solution is affine in s; pick s for the one-row task's wanted value
        nk = kernel_basis(S["e"].M_Am)[:, 0]
        rows = self.null.rows(ctx)
        c = rows.A[0, : self.system.nv]
        y0, y1 = c @ self._solve(ctx, S, None).dv, c @ self._solve(ctx, S, nk).dv
        if abs(y1 - y0) < 1e-12:
            raise RuntimeError("Eq37Law: the RNS w.r.t. the end-link does not move the null task's row")
        return self._solve(ctx, S, (rows.b[0] - y0) / (y1 - y0) * nk)
