"""The paper's closed-form laws (Nenchev 2013) as plain functions of matrices.

Every acceleration-level law has one shape: a generalized-inverse component that imposes a wanted
force on the base, plus an RNS component that is reactionless,

    ddtheta = M_bm^# (wanted imposed force - dM_bm/dt dtheta) + P_bm ddtheta_a,

so :func:`rns_acceleration` carries it once and each equation only builds its right-hand side.
Units follow the inputs (SI). Where the printed equation has an evident typo, the docstring says
what is implemented and why.
"""

from __future__ import annotations

import numpy as np

from .rns import pinv, reactionless_projector


def rns_acceleration(M_bm: np.ndarray, rhs: np.ndarray, ddtheta_a: np.ndarray | None = None,
                     inverse: np.ndarray | None = None, projector: np.ndarray | None = None) -> np.ndarray:
    """``M_bm^# rhs + P_bm ddtheta_a`` with the pseudoinverse (or a given generalized inverse) and the RNS
    projector (or a given one, e.g. the tick's cached ``I - M_bm^+ M_bm``: no second SVD)."""
    Minv = pinv(M_bm) if inverse is None else inverse
    out = Minv @ rhs
    if ddtheta_a is not None:
        out = out + (reactionless_projector(M_bm) if projector is None else projector) @ ddtheta_a
    return out


# ---- Sect. 3.1: velocity level --------------------------------------------------------------
def eq10_joint_velocity(M_bm: np.ndarray, M_b: np.ndarray, V_b: np.ndarray) -> np.ndarray:
    """Eq. 10: ``dtheta = -M_bm^-1 M_b V_b`` for a square (non-redundant) coupling inertia."""
    if M_bm.shape[0] != M_bm.shape[1]:
        raise ValueError(f"Eq. 10 needs a square coupling inertia, got {M_bm.shape}")
    return -np.linalg.solve(M_bm, M_b @ V_b)


def eq11_joint_velocity(M_bm: np.ndarray, M_b: np.ndarray, V_b: np.ndarray,
                        dtheta_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 11: the two components ``(-M_bm^+ M_b V_b, P_bm dtheta_a)``; their sum is dtheta.

    With the pseudoinverse the two are orthogonal (the RNS decomposition).
    """
    return -pinv(M_bm) @ (M_b @ V_b), reactionless_projector(M_bm) @ dtheta_a


# ---- Sect. 3.2: free-floating dynamics --------------------------------------------------------
def eq18_joint_acceleration(M_bm: np.ndarray, M_b: np.ndarray, F_ext: np.ndarray, dV_b: np.ndarray,
                            C_b: np.ndarray, ddtheta_a: np.ndarray | None = None) -> np.ndarray:
    """Eq. 18: ``ddtheta = M_bm^+ (F_ext - M_b dV_b - C_b) + P_bm ddtheta_a``.

    ``C_b`` is the CRB nonlinear force of the base rows (Eq. 16) and ``dV_b`` the wanted base
    acceleration (e.g. attitude feedback).
    """
    return rns_acceleration(M_bm, F_ext - M_b @ dV_b - C_b, ddtheta_a)


def eq19_joint_torque(M_bm: np.ndarray, M_m: np.ndarray, c_m: np.ndarray, dV_b: np.ndarray,
                      ddtheta: np.ndarray, J: np.ndarray | None = None, F_e: np.ndarray | None = None) -> np.ndarray:
    """Eq. 19 (first line): ``tau = M_bm^T dV_b + M_m ddtheta - J^T F_e + c_m``.

    ``c_m`` holds every joint-row bias term (Coriolis, gravity, springs, dampers).
    """
    tau = M_bm.T @ dV_b + M_m @ ddtheta + c_m
    if F_e is not None:
        tau = tau - J.T @ F_e
    return tau


# ---- Sect. 4: flexible base, macro/mini, compensating subsystem ----------------------------
def eq23_damping_acceleration(M_bm: np.ndarray, Mdot_bm: np.ndarray, G_b: np.ndarray, V_b: np.ndarray,
                              dtheta: np.ndarray, ddtheta_a: np.ndarray | None = None) -> np.ndarray:
    """Eq. 23: ``ddtheta = M_bm^+ (G_b V_b - dM_bm/dt dtheta) + P_bm ddtheta_a``.

    Imposes ``F_bm = G_b V_b`` (Eq. 22), so that the base closes as Eq. 24:
    ``M_b dV_b + (D_b + G_b) V_b + K_b dX_b = 0``.
    """
    return rns_acceleration(M_bm, G_b @ V_b - Mdot_bm @ dtheta, ddtheta_a)


def eq27_macro_damping_acceleration(M_Mm: np.ndarray, Mdot_Mm: np.ndarray, G_M: np.ndarray, dq_M: np.ndarray,
                                    dq_m: np.ndarray, ddq_ma: np.ndarray | None = None) -> np.ndarray:
    """Eq. 27, macro/mini inertial damping: ``ddq_m = M_Mm^+ (G_M dq_M - dM_Mm/dt dq_m) + P_Mm ddq_ma``.

    As printed, Eq. 27 reads ``-M_Mm^+ (G_M dq_M + M_Mm dq_m)``. Two things are read as typos:
    ``M_Mm dq_m`` must be the derivative term ``dM_Mm/dt dq_m`` (dimensions of Eq. 23), and with a
    positive-definite ``G_M`` the leading minus would, through Eq. 26 (``tau_M = -M_Mm ddq_m - c_M``),
    inject *negative* damping. We keep Eq. 23's form, which gives the macro closed loop
    ``M_M ddq_M + (D_M + G_M) dq_M + K_M dq_M = 0`` for positive ``G_M``.
    """
    return eq23_damping_acceleration(M_Mm, Mdot_Mm, G_M, dq_M, dq_m, ddq_ma)


def eq30_compensating_acceleration(M_bc: np.ndarray, M_br: np.ndarray, ddq_r: np.ndarray, N: np.ndarray,
                                   G_c: np.ndarray, V_b: np.ndarray, ddq_ca: np.ndarray | None = None) -> np.ndarray:
    """Eq. 30: ``ddq_c = M_bc^+ (G_c V_b - M_br ddq_r - N) + P_bc ddq_ca``.

    The compensating subsystem (left arm, or left arm + torso) cancels what the task arm imposes on
    the flexible base and injects damping. The paper prints ``G_c dq_c``; the damping term must be
    a base-row force (M_bc^+ acts on base forces), so it is read as ``G_c V_b`` as in Eq. 22.
    ``N`` collects the base rows' nonlinear (and, if wanted, gravity) terms (Eq. 29).
    """
    return rns_acceleration(M_bc, G_c @ V_b - M_br @ ddq_r - N, ddq_ca)


# ---- Sect. 5: end-link dynamics ---------------------------------------------------------------
def eq37_endlink_acceleration(M_Am: np.ndarray, M_A: np.ndarray, F_A: np.ndarray, dV_A: np.ndarray,
                              F_B_at_A: np.ndarray, C_A: np.ndarray, G_A: np.ndarray,
                              ddtheta_a: np.ndarray | None = None, inverse: np.ndarray | None = None,
                              projector: np.ndarray | None = None) -> np.ndarray:
    """Eq. 37: ``ddtheta = M_Am^# (F_A - M_A dV_A + A_T_B^T F_B - C_A - G_A) + P_Am ddtheta_a``.

    ``F_B_at_A`` is the base force already mapped to A (``A_T_B^T F_B``).
    """
    return rns_acceleration(M_Am, F_A - M_A @ dV_A + F_B_at_A - C_A - G_A, ddtheta_a, inverse, projector)


def eq38_endlink_torque(M_Am: np.ndarray, M_m: np.ndarray, c_m: np.ndarray, g_m: np.ndarray, J: np.ndarray,
                        dV_A: np.ndarray, ddtheta: np.ndarray, F_B: np.ndarray) -> np.ndarray:
    """Eqs. 38–39 through the lower part of Eq. 33: ``tau = M_Am^T dV_A + M_m ddtheta + c_m + g_m - J^T F_B``.

    With ``ddtheta`` from Eq. 37 this is ``tau_n + tau_rl`` of Eq. 38 (``tau_rl = M_m P_Am ddtheta_a``).
    """
    return M_Am.T @ dV_A + M_m @ ddtheta + c_m + g_m - J.T @ F_B


def eq39_nominal_torque(M_Am: np.ndarray, M_A: np.ndarray, M_m: np.ndarray, c_m: np.ndarray, g_m: np.ndarray,
                        J: np.ndarray, A_T_B: np.ndarray, dV_A: np.ndarray, F_A: np.ndarray, F_B: np.ndarray,
                        C_A: np.ndarray, G_A: np.ndarray) -> np.ndarray:
    """Eq. 39, the nominal torque tau_n, term by term as printed (pseudoinverse as M_Am^#)."""
    Mi = pinv(M_Am)
    return ((M_Am.T - M_m @ Mi @ M_A) @ dV_A + M_m @ Mi @ F_A + (M_m @ Mi @ A_T_B.T - J.T) @ F_B
            + c_m + g_m - M_m @ Mi @ (C_A + G_A))


# ---- Sect. 6.1: balance ---------------------------------------------------------------------
def eq41_reactionless_acceleration(M_fm: np.ndarray, Mdot_fm: np.ndarray, dtheta: np.ndarray,
                                   ddtheta_a: np.ndarray | None = None) -> np.ndarray:
    """Eq. 41: ``ddtheta = -M_fm^+ dM_fm/dt dtheta + P_fm ddtheta_a`` (zero imposed foot moment)."""
    return rns_acceleration(M_fm, -Mdot_fm @ dtheta, ddtheta_a)
