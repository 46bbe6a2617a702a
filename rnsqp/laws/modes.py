"""The flexible base's modes (Eq. 24), the damping gains that place them, and a damping-ratio fit.

With the joints imposing ``F_bm = G V_b`` (Eq. 22), the base rows close as Eq. 24,

    M_b dV_b + (D_b + G) V_b + K_b dX_b = 0,

linearised at the home keyframe (:func:`base_model`; ``K_b`` includes the gravity stiffness). Here: the
undamped modes of (M_b, K_b), a modal damping gain (:func:`modal_gain`), Eq. 24's frequencies and damping
ratios (:func:`eq24_modes`), the per-axis gain of a diagonal base (:func:`axis_damping_gain`), and the
measurement of a damping ratio from a modal coordinate's free decay (:func:`fit_damped_oscillation`).
Units: SI (kg, kg·m², N/m, N·m/rad, N·s/m, N·m·s/rad); frequencies in Hz where the name says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
import pinocchio as pin
import scipy.linalg as sla
from scipy.optimize import least_squares

from ..rns import coupling


# ---- the linearised base and Eq. 24 ------------------------------------------------------------
@dataclass(frozen=True)
class BaseModel:
    """The base rows linearised at home: ``M_b dV + D_b V + K_b dX = -F_bm`` and the gravity shift E.

    ``K_b`` = spring stiffness + gravity stiffness ``dg_b/dX_b``; ``E = -K_b^-1 dg_b/dtheta`` moves the static
    equilibrium with the arm (zero without gravity). ``omega`` [rad/s], ``Phi`` (columns mass-normalised,
    ``Phi^T M_b Phi = I``): the undamped modes of (M_b, K_b) with the arm locked. ``M_bm``: the coupling
    inertia at home (Eq. 7).
    """

    M_b: np.ndarray
    M_bm: np.ndarray
    K_b: np.ndarray
    D_b: np.ndarray
    E: np.ndarray
    omega: np.ndarray
    Phi: np.ndarray

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2 * math.pi)


def gravity_jacobian(system, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """d g / d q at q by central differences of Pinocchio's generalized gravity (no free joint)."""
    model, data = system.model, system.model.createData()
    J = np.zeros((system.nv, system.nv))
    for j in range(system.nv):
        qp, qm = q.copy(), q.copy()
        qp[j] += eps
        qm[j] -= eps
        J[:, j] = (pin.computeGeneralizedGravity(model, data, qp) - pin.computeGeneralizedGravity(model, data, qm)) / (2 * eps)
    return J


def base_model(system, partition) -> BaseModel:
    """Linearise the partition's base rows at the home keyframe (see :class:`BaseModel`)."""
    st = system.keyframe()
    if system.nq != system.nv:
        raise ValueError(f"robot {system.name!r}: base_model needs a robot without free joints")
    b, a = list(partition.base), list(partition.active)
    c = coupling(system.dynamics(st.q, st.v), partition, with_derivative=False)
    dg = gravity_jacobian(system, st.q)
    K = np.diag(system.stiffness[b]) + dg[np.ix_(b, b)]
    K = 0.5 * (K + K.T)
    E = -np.linalg.solve(K, dg[np.ix_(b, a)])
    w2, Phi = sla.eigh(K, c.M_b)
    return BaseModel(M_b=c.M_b, M_bm=c.M_bm, K_b=K, D_b=np.diag(system.damping[b]), E=E, omega=np.sqrt(w2), Phi=Phi)


def modal_gain(model: BaseModel, delta_zeta, subspace: np.ndarray | None = None) -> np.ndarray:
    """G = M_b Phi diag(2 dzeta_k omega_k) Phi^T M_b (adds dzeta_k to mode k), optionally ``P G P``.

    ``subspace``: orthonormal columns (n x r); the gain is restricted to their span (P = U U^T) so that it only
    asks for forces the arm can impose well.
    """
    dz = np.asarray(delta_zeta, dtype=float)
    G = model.M_b @ model.Phi @ np.diag(2.0 * dz * model.omega) @ model.Phi.T @ model.M_b
    if subspace is not None:
        P = subspace @ subspace.T
        G = P @ G @ P
    return 0.5 * (G + G.T)


def eq24_modes(model: BaseModel, G: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 24, ``M_b dV + (D_b + G) V + K_b dX = 0``: natural frequencies [Hz], damping ratios, mode shapes.

    From the eigenvalues ``lambda`` of the first-order form (one of each conjugate pair, ascending
    |lambda|): ``f = |lambda| / 2 pi``, ``zeta = -Re(lambda) / |lambda|``; shapes are the displacement parts.
    """
    n = model.M_b.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(model.M_b, model.K_b), -np.linalg.solve(model.M_b, model.D_b + G)]])
    lam, V = np.linalg.eig(A)
    keep = lam.imag > 0
    lam, V = lam[keep], V[:n, keep]
    order = np.argsort(np.abs(lam))
    lam, V = lam[order], V[:, order]
    return np.abs(lam) / (2 * math.pi), -lam.real / np.abs(lam), V


def matched_mode(model: BaseModel, shapes: np.ndarray, k: int) -> int:
    """Index of the (complex) shape closest to undamped mode k (mass-weighted modal assurance criterion)."""
    f = model.M_b @ model.Phi[:, k]
    mac = [abs(np.vdot(f, shapes[:, j])) ** 2 / np.vdot(shapes[:, j], model.M_b @ shapes[:, j]).real
           for j in range(shapes.shape[1])]
    return int(np.argmax(mac))



def dominant_mode(model: BaseModel, X0: np.ndarray) -> int:
    """The undamped mode with the largest initial modal energy ``omega_k^2 (phi_k^T M_b X0)^2`` for a release from X0."""
    return int(np.argmax(model.omega**2 * (model.Phi.T @ model.M_b @ X0) ** 2))


def eq24_mode(model: BaseModel, G: np.ndarray, mode: int, K_b: np.ndarray | None = None) -> tuple[float, float, np.ndarray]:
    """Eq. 24's (frequency [Hz], damping ratio) of the mode matched to undamped mode ``mode``, and all ratios.

    ``K_b``: another stiffness to predict with (e.g. the springs alone), the match still to ``model``'s modes.
    """
    f, z, shapes = eq24_modes(model if K_b is None else replace(model, K_b=K_b), G)
    j = matched_mode(model, shapes, mode)
    return float(f[j]), float(z[j]), z


def axis_damping_gain(system, joints: Sequence[str], zeta: float) -> np.ndarray:
    """G (diagonal, N·m·s/rad per hinge) that gives each base axis the damping ratio ``zeta`` (Eq. 24 per axis).

    For a base whose inertia at home is diagonal over ``joints`` (each axis its own mode):
    ``zeta = (D + G) / (2 sqrt(K M))``, so ``G = 2 zeta sqrt(K M) - D`` with K, D the file's springs and dampers.
    """
    b = [system.dof_slices[j].start for j in joints]
    st = system.keyframe()
    M = system.dynamics(st.q, st.v).M[np.ix_(b, b)]
    K, D = system.stiffness[b], system.damping[b]
    return np.diag(2.0 * zeta * np.sqrt(K * np.diag(M)) - D)


def axis_damping_ratio(system, joints: Sequence[str]) -> np.ndarray:
    """Damping ratio of each base axis at home without injection, ``D / (2 sqrt(K M))``."""
    b = [system.dof_slices[j].start for j in joints]
    st = system.keyframe()
    M = np.diag(system.dynamics(st.q, st.v).M[np.ix_(b, b)])
    return system.damping[b] / (2.0 * np.sqrt(system.stiffness[b] * M))


# ---- measuring a damping ratio --------------------------------------------------------------------
def fit_damped_oscillation(t: np.ndarray, y: np.ndarray) -> dict:
    """Fit ``A e^(-s t) cos(w_d t + p) + c0 + c1 t + c2 t^2`` to y(t); returns zeta, frequency, residual.

    Variable projection: the 5 linear coefficients are solved by least squares for each (s, w_d), which
    scipy's ``least_squares`` optimises from several starts (zero-crossing estimate of w_d, s from 0.3 to
    6 /s). ``zeta = s / sqrt(s^2 + w_d^2)``, ``frequency_hz = sqrt(s^2 + w_d^2) / 2 pi`` (undamped natural
    frequency of the fitted pole), ``rms_rel`` = residual rms over max |y|.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size < 20:
        raise ValueError("fit_damped_oscillation needs at least 20 samples")
    span = t[-1] - t[0]
    tau = (t - t[0]) / span

    def basis(s, wd):
        e = np.exp(-s * (t - t[0]))
        return np.stack([e * np.cos(wd * (t - t[0])), e * np.sin(wd * (t - t[0])), np.ones_like(t), tau, tau**2], axis=1)

    def residual(p):
        B = basis(*p)
        coef, *_ = np.linalg.lstsq(B, y, rcond=None)
        return B @ coef - y

    yc = y - np.polyval(np.polyfit(tau, y, 2), tau)
    zc = np.flatnonzero(np.diff(np.sign(yc)) != 0)
    wd0 = math.pi / float(np.median(np.diff(t[zc]))) if zc.size > 2 else 2 * math.pi / span
    best = None
    for s0 in (0.3, 1.0, 3.0, 6.0):
        for wf in (0.8, 1.0, 1.25):
            r = least_squares(residual, [s0, wd0 * wf], bounds=([0.0, 0.1], [200.0, 500.0]))
            if best is None or r.cost < best.cost:
                best = r
    s, wd = best.x
    wn = math.hypot(s, wd)
    return {"zeta": s / wn, "frequency_hz": wn / (2 * math.pi),
            "rms_rel": float(np.sqrt(np.mean(best.fun**2)) / max(np.max(np.abs(y)), 1e-300))}


def fit_window(t: np.ndarray, y: np.ndarray, period: float, band: float = 0.05, min_periods: float = 3.0) -> float:
    """End of the fit window [s]: the envelope of |y| (running max over one period, looking ahead) first
    falls below ``band`` of its start, but not before ``min_periods`` periods; clipped to the record."""
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(y, dtype=float))
    dt = float(np.median(np.diff(t)))
    n = max(1, int(round(period / dt)))
    env = np.array([a[i : i + n].max() for i in range(0, a.size)])
    below = np.flatnonzero(env < band * env[0])
    end = t[below[0]] if below.size else t[-1]
    return float(min(max(end, t[0] + min_periods * period), t[-1]))


def measured_damping_ratio(t: np.ndarray, Y: np.ndarray, model: BaseModel, mode: int) -> dict | None:
    """Damping ratio of undamped mode ``mode`` measured from base deflections Y(t) (rows: samples, m and rad).

    Modal coordinate ``eta = phi_k^T M_b Y``, fitted (:func:`fit_damped_oscillation`) over :func:`fit_window`
    (the envelope's fall to 5 %, at least 3 periods). Returns ``zeta``, ``frequency_hz``, ``window_s``,
    ``rms_rel``; None when the record is shorter than two periods (or than 20 finite samples).
    """
    eta = Y @ model.M_b @ model.Phi[:, mode]
    period = 2 * math.pi / model.omega[mode]
    ok = np.isfinite(eta)
    t = np.asarray(t)[ok]
    if not (t.size > 20 and t[-1] - t[0] >= 2.0 * period):
        return None
    end = fit_window(t, eta[ok], period)
    sel = t <= end
    fit = fit_damped_oscillation(t[sel], eta[ok][sel])
    return {"zeta": fit["zeta"], "frequency_hz": fit["frequency_hz"], "window_s": end, "rms_rel": fit["rms_rel"]}


# ---- poles: a shared-pole fit, and Eq. 24 with the centering filter -----------------------------------
def fit_poles(t: np.ndarray, y: np.ndarray, poles0) -> dict:
    """Least-squares poles of ``y(t) = c + sum_k e^(s_k t) (a_k cos w_k t + b_k sin w_k t)`` (per channel).

    ``y``: samples (n,) or (n, channels) sharing the poles; ``poles0``: starting (s_k [1/s], w_k [rad/s]) pairs,
    s_k < 0 for a decay. Variable projection: the linear coefficients (constant and two per pole, per channel)
    by least squares inside scipy's ``least_squares`` over the poles. Returns ``poles`` (k x 2: sigma, omega_d),
    ``rms_rel`` (residual rms over max |y|) and ``sd`` (k x 2, the linearised standard errors; white-noise
    assumption, so a floor, not the fit's uncertainty: compare windows for that).
    """
    t = np.asarray(t, dtype=float)
    Y = np.asarray(y, dtype=float).reshape(t.size, -1)
    p0 = np.asarray(poles0, dtype=float).reshape(-1, 2)
    if t.size < 5 * (1 + 2 * len(p0)):
        raise ValueError(f"fit_poles: {t.size} samples are too few for {len(p0)} poles")
    tt = t - t[0]

    def basis(p):
        cols = [np.ones_like(tt)]
        for s, w in p.reshape(-1, 2):
            e = np.exp(s * tt)
            cols += [e * np.cos(w * tt), e * np.sin(w * tt)]
        return np.stack(cols, axis=1)

    def residual(p):
        B = basis(p)
        coef, *_ = np.linalg.lstsq(B, Y, rcond=None)
        return (B @ coef - Y).ravel()

    r = least_squares(residual, p0.ravel())
    dof = max(r.fun.size - r.x.size, 1)
    cov = (2.0 * r.cost / dof) * np.linalg.pinv(r.jac.T @ r.jac)
    return {"poles": r.x.reshape(-1, 2), "sd": np.sqrt(np.abs(np.diag(cov))).reshape(-1, 2),
            "rms_rel": float(np.sqrt(2.0 * r.cost / r.fun.size) / max(np.abs(Y).max(), 1e-300))}


def eq24_centered_poles(model: BaseModel, G: np.ndarray, centering: tuple[float, float]) -> np.ndarray:
    """Poles [1/s] of Eq. 24 when the arm's row-space motion is also centred by a PD (kp [1/s²], kd [1/s]).

    The arm's row-space coordinate w (M_r (theta - theta_home)) obeys ``w'' + kd w' + kp w = G V``, so the
    imposed force is ``F_bm = w'' = G V s^2 / (s^2 + kd s + kp)`` instead of Eq. 22's ``G V``: the base closes as
    ``(M_b s^2 + D_b s + K_b)(s^2 + kd s + kp) + G s^3 = 0`` (Eq. 24 for kp = kd = 0). Returns the roots with
    positive imaginary part (the oscillatory ones), ascending |s|.
    """
    kp, kd = centering
    M, D, K = model.M_b, model.D_b, model.K_b
    n = M.shape[0]
    coeffs = [K * kp, D * kp + K * kd, M * kp + D * kd + K, M * kd + D + G]  # s^0 .. s^3; s^4: M
    Z, I = np.zeros((n, n)), np.eye(n)
    top = np.block([[Z, I, Z, Z], [Z, Z, I, Z], [Z, Z, Z, I]])
    C = np.vstack([top, np.hstack([-np.linalg.solve(M, c) for c in coeffs])])
    lam = np.linalg.eigvals(C)
    lam = lam[lam.imag > 1e-9]
    return lam[np.argsort(np.abs(lam))]
