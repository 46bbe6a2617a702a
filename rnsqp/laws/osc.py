"""Khatib's operational-space motion/force controller (Nenchev 2013, Eqs. 31–32, 35–36 with τ_a = 0): S5's baseline.

A point (frame ``frame``) slides on a surface along a path while pressing a wanted force on it.
Operational space: the point's world position rows ``rows`` (e.g. x and z of a planar arm; the other rows
structurally zero). Eq. 35 with S = t t^T (motion along the surface tangent t = axis x n) and S-perp = n n^T:

    F_ref = Λ (S ddx_ref + dS/dt V) + μ + p + S-perp F_c,ref

where ``Λ (S ddx_ref + dS/dt V)`` is written as Λ ddx* with ddx* = t (t . a_PD) + n a_n (a_n: the normal
acceleration that keeps the point on the surface, plus the gap-rate damping ``kd_normal``),
μ + p = Λ (J M^-1 h - dJ/dt dq), and the contact term is the modelled contact force's reaction,
``-Λ J M^-1 J^T f_c`` with ``f_c = (n - mu v_t / sqrt(|v_t|² + slip_speed²)) F_ref`` (the commanded force on the
surface plus the kinetic friction's compensation). Joint torques ``τ = J*^T F_ref``.

Unactuated joints take no torque, so J and Λ are those of the actuated joints with the passive joints'
free motion solved out: ``J* = J M^-1 S^T Φ^-1``, ``Φ = S M^-1 S^T``, ``Λ = (J* Φ J*^T)^-1`` (S the actuation
selection). With every joint actuated they are the manipulator Jacobian and Eq. 32's M_e, and J*^T Λ the
dynamically consistent inverse (Khatib 1995; the underactuated form of Sentis and Khatib). No null-space
torque (τ_a = 0).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..controller import Command
from ..endlink import cross
from ..system import State, System


@dataclass
class OSCCommand(Command):
    """A :class:`rnsqp.Command` with the operational-space inertia's condition number (``Lambda_cond``, 2-norm).

    Filled: ``tau`` (actuator order [N·m]), ``ddq`` (the model's acceleration under τ and the modelled contact
    force), ``solve_time_s``; no QP: ``forces``, ``residuals``, ``levels`` empty, never infeasible.
    """

    Lambda_cond: float = float("nan")


class OperationalSpaceController:
    """Motion along a surface with a normal force, in operational space (module doc).

    ``path``, ``force_ref``: references with ``sample(t) -> (p, v, a)`` (the point [m] and the normal force
    [N], a 1-vector); ``surface``: ``normal(p)`` (unit, pointing at the robot's side) and ``hessian(p)`` of its
    gap function; ``axis``: the unit vector with t = axis x n (the plane's normal, world);
    ``kp`` [1/s²], ``kd`` [1/s]: the PD along the path; ``kd_normal`` [1/s]: damping of the normal gap rate;
    ``mu``, ``slip_speed`` [m/s]: the modelled kinetic friction and its smoothing near rest.
    """

    def __init__(self, system: System, frame: str, path, force_ref, surface, axis, *, kp: float, kd: float,
                 kd_normal: float, mu: float = 0.0, slip_speed: float = 0.005, rows: Sequence[int] = (0, 1, 2)):
        if not system.model.existFrame(frame):
            raise KeyError(f"robot {system.name!r} has no frame {frame!r}")
        self.system, self.frame, self.path, self.force_ref, self.surface = system, frame, path, force_ref, surface
        self.axis = np.asarray(axis, float)
        self.kp, self.kd, self.kd_normal, self.mu, self.slip_speed = kp, kd, kd_normal, mu, slip_speed
        self.rows = list(rows)
        self.S = system.S

    def step(self, state: State) -> OSCCommand:
        t0 = time.perf_counter()
        dyn = self.system.dynamics(state.q, state.v)
        M, h = dyn.M, dyn.h
        J3 = dyn.frame_jacobian(self.frame)[:3]
        drift3 = dyn.frame_drift(self.frame)[:3]
        p = dyn.frame_placement(self.frame).translation
        dp = J3 @ state.v
        n3 = self.surface.normal(p)
        t3 = cross(self.axis, n3)
        v_t = dp - (n3 @ dp) * n3
        f_c3 = (n3 - self.mu * v_t / np.sqrt(v_t @ v_t + self.slip_speed**2)) * float(self.force_ref.sample(state.t)[0][0])
        pr, vr, ar = self.path.sample(state.t)
        a_pd = ar + self.kd * (vr - dp) + self.kp * (pr - p)
        a_n = -float(dp @ self.surface.hessian(p) @ dp) - self.kd_normal * float(n3 @ dp)
        ddx = (t3 * (t3 @ a_pd) + n3 * a_n)[self.rows]
        J, drift, f_c = J3[self.rows], drift3[self.rows], f_c3[self.rows]
        Minv = np.linalg.inv(M)
        Phi = self.S @ Minv @ self.S.T
        Jstar = J @ Minv @ self.S.T @ np.linalg.inv(Phi)
        Lam = np.linalg.inv(Jstar @ Phi @ Jstar.T)
        F = Lam @ (ddx - drift + J @ Minv @ (h - J.T @ f_c))
        tau = Jstar.T @ F
        ddq = Minv @ (self.S.T @ tau + J.T @ f_c - h)
        return OSCCommand(tau=tau, ddq=ddq, forces={}, residuals={}, binding=[], levels=[], infeasible=False,
                          solve_time_s=time.perf_counter() - t0, Lambda_cond=float(np.linalg.cond(Lam)))
