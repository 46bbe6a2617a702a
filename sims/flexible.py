"""S2 and S3 — damping injection on a flexible base (Nenchev 2013, Sects. 4.1–4.2, Eqs. 20–27), closed loop in MuJoCo.

Two scenarios, each with the controllers ``qp`` (prioritised QP, the closed form computed beside it),
``closed-form`` (the closed form sends the torques) and ``none`` (no damping injection):

* ``flexible-base`` (S2, robot ``flexible-base``, partition ``base``: 6 elastic base rows bx by bz brx bry brz,
  7 arm joints, gravity on). The base is released, at rest, from its first (rocking) mode shape scaled to
  1 deg of tilt about y (:func:`flexible_base_deflection`: bry 1 deg, bx +1.9 mm, brz -0.10 deg); the arm
  starts at home, at rest. ``qp``/``closed-form``: the arm injects damping (Eqs. 22–23) while its
  remaining freedom holds the posture. ``none``: the arm is held by the same posture PD, no injection.
* ``macro-mini`` (S3, robot ``macro-mini``, partition ``macro``: 3 passive elastic macro joints q1..q3, 9 mini
  joints, zero gravity). Every macro joint starts deflected by MM_DEFLECTION_MRAD; the mini arm makes a
  reactionless motion (a swing along a kernel direction of M_Mm, tracked through the RNS) throughout.
  ``qp``/``closed-form``: the mini arm damps the macro vibration (Eq. 27). ``none``: the same swing with
  zero imposed force (``Reactionless``), no injection.

Stacks (strict priority ``/``) and closed forms:

    flexible-base:  CenteredInertialDamping(base, G_b, rank 4, equilibrium E, centering) / Posture
                    ddtheta = M_r^+ (G_b V_Y - dM/dt dtheta) + P_r ddtheta_a + M_r^+ F_c      (Eq. 23)
    macro-mini:     CenteredInertialDamping(macro, G_M, centering) / Posture(swing)
                    ddq_m = M_Mm^+ (G_M dq_M - dM_Mm/dt dq_m) + P_Mm ddq_ma + M_Mm^+ F_c      (Eq. 27)

with ``ddtheta_a`` the posture's PD acceleration (the lower level), and :mod:`tasks.centered_damping`'s three
additions, all measured necessary here: (1) flexible-base's 6x7 coupling inertia is ill-conditioned
(singular values 4.48 2.11 0.99 0.19 0.0093 0.0035 at home; of M_bm + M_b E: 4.99 2.35 0.99 0.19 0.0093
0.0035): only the rows of the 4 strongest left singular directions
are imposed (M_r = rank-4 truncation; the two weak directions are the base's sway/yaw, which this arm can
hardly push: 0.0093 and 0.0035 kg·m per rad/s²); (2) gravity: the base's static equilibrium moves with the arm,
``X_eq = E (theta - theta_home)``, so the damped quantity is the deflection from it, ``Y = X_b - E dtheta``, and
the coupling inertia is ``M_bm + M_b E`` (Eq. 21 written in Y; with this the base closes as Eq. 24 in Y exactly
to first order); (3) centering: Eq. 22 integrates to a coupling momentum ``G (X_b - X_b0)`` that the arm keeps
forever, so a slow posture PD (0.24 Hz here, 0.06 Hz on macro-mini) also acts in the row space.
Measured without them (flexible-base, this G_b and deflection; MuJoCo): Eq. 23 as printed (all 6 rows) hits
joint limits from 0.65 s (62 rad/s at 1 s); rank 4 alone: the arm's weight shift runs away (base tilt -5.3 deg
at 2.5 s, limits from 1.7 s); rank 4 and E, no centering: the arm drifts with the kept momentum, limits from 3.05 s.
macro-mini with Eq. 27 as printed (no centering; its 3x9 M_Mm is well conditioned, 272/154/97, and there is
no gravity): the macro vibration is damped as well (|q_M| 0.03 mrad at 8 s), but the mini arm keeps the absorbed
momentum and drifts ~0.2 rad/s, 1.2 rad from home at 8 s and growing.

Deflection (flexible-base; the issue says "1 cm / 1 deg"): 1 deg of tilt along the rocking mode (bx follows
at 1.9 mm). Translation excites the sway modes (2.15/2.17 Hz), whose shapes lie mostly in the two weak
directions of M_bm: this arm cannot damp them (Eq. 24 with this G_b: zeta 0.041/0.036 vs 0.035 open). Measured
(MuJoCo, qp) with ``run_flexible_base(initial=...)``: bx 1 cm + bry 1 deg: zeta 0.395 (Eq. 24: 0.382), settling
4.67 s (the sway rings on); bry 1 deg alone: zeta 0.361, settling 2.59 s; the rocking shape: see metrics.

Damping ratio (flexible-base): predicted from Eq. 24, ``M_b dV + (D_b + G_b) V + K_b dX = 0`` with M_b the base
CRB inertia at home (``coupling(...).M_b``), D_b the file's dampers, K_b the base rows' stiffness at home
(springs plus the gravity stiffness dg_b/dX_b, which lowers the rocking stiffness from 700 to 631 N·m/rad);
eigenvalue of the pencil whose eigenvector matches the measured mode's shape. Measured: modal coordinate
``eta_k = phi_k^T M_b Y(t)`` of the dominant undamped mode (largest initial modal energy; phi_k mass-normalised
from (M_b, K_b), independent of G_b) fitted over a window by ``A e^(-s t) cos(w_d t + p) + c0 + c1 t + c2 t^2``
(nonlinear least squares in s, w_d; the polynomial absorbs the slow centering drift); ``zeta = s / |s + i w_d|``.
Window: from release until the envelope of |eta_k| has fallen below 5% of its start, at least 3 periods of
the undamped mode.

Units: SI; base deflections in cm and deg, macro deflections in mrad where the key says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import pinocchio as pin
import scipy.linalg as sla
from scipy.optimize import least_squares

import rnsqp
from rnsqp import closed_form as cf
from rnsqp.controller import Controller
from rnsqp.rns import coupling, kernel_basis, pinv
from rnsqp.sim.loop import simulate
from rnsqp.sim.metrics import decay_amplitude, settling_time
from rnsqp.sim.record import Run, sibling_runs
from rnsqp.system import State, System
from tasks import Posture, Reactionless
from tasks.centered_damping import CenteredInertialDamping

from .scenario import Scenario

CONTROLLERS = ("qp", "closed-form", "none")

# ---- flexible-base (S2) ------------------------------------------------------------------------
FB_TILT_DEG = 1.0  # initial tilt of the base about y along its first mode shape
FB_RANK = 4  # rows imposed: the 4 strongest left singular directions of M_bm + M_b E (gap s4/s5 ~ 20)
# Added modal damping on the two rocking modes (1.35 Hz, nearly degenerate: about x and about y), before
# the rank-4 restriction. Eq. 24 then predicts 0.38 (the y-rocking mode that is excited) and 0.31: in
# the 0.3-0.7 range, and the impulse the arm absorbs, G_b X0 ~ 0.8 N·m·s, moves its joints < 0.1 rad.
FB_DELTA_ZETA = 0.24
FB_DAMPED_MODES = (0, 1)
# Centering: a slow posture PD in the row space (0.24 Hz, well below the 1.35 Hz rocking, zeta_c 0.85);
# its force at the rocking frequency is ~(kp + i w kd)/w^2 = 4% (in phase) of the damping force. Faster
# centering returns the arm (and its gravity load on the base) sooner but perturbs Eq. 24 more:
# linear-model scan, kd/w ~ 0.3 moves the rocking zeta by ~10%.
FB_CENTER_W, FB_CENTER_ZETA = 1.5, 0.85  # rad/s, -
FB_CENTERING = (FB_CENTER_W**2, 2.0 * FB_CENTER_ZETA * FB_CENTER_W)  # (kp 1/s^2, kd 1/s)
POSTURE_KP, POSTURE_KD = 25.0, 10.0  # 1/s^2, 1/s: the arm's posture PD (lower level; `none` holds the arm with it)
FB_SETTLE_BAND = 0.05  # 5% band (issue)
# Deflection norm: slides in cm, hinges in deg, so that "1 cm / 1 deg" both count as 1.
FB_SCALE = np.array([0.01, 0.01, 0.01, math.radians(1.0), math.radians(1.0), math.radians(1.0)])

# ---- macro-mini (S3) ---------------------------------------------------------------------------
MM_DEFLECTION_MRAD = 2.0  # initial deflection of each macro joint
# Added modal damping per macro mode (0.30, 0.37, 0.78 Hz): most on the slowest, which dominates the
# amplitude at 10 s. The absorbed impulse G_M X0 makes the mini arm swing out ~0.5 rad under centering.
MM_DELTA_ZETA = (0.25, 0.20, 0.15)
MM_CENTER_W, MM_CENTER_ZETA = 0.4, 0.85  # rad/s (0.06 Hz, below the 1.89 rad/s slowest macro mode), -
MM_CENTERING = (MM_CENTER_W**2, 2.0 * MM_CENTER_ZETA * MM_CENTER_W)
MM_SWING_RAD = 0.3  # peak-to-peak joint-space amplitude of the reactionless swing (along a unit kernel vector)
MM_SWING_PERIOD_S = 4.0
MM_AMPLITUDE_AT_S = 10.0  # issue: amplitude at 10 s over the initial


# ---- the linearised flexible base ----------------------------------------------------------------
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


def _gravity_jacobian(system: System, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """d g / d q at q by central differences of Pinocchio's generalized gravity (no free joint)."""
    model, data = system.model, system.model.createData()
    J = np.zeros((system.nv, system.nv))
    for j in range(system.nv):
        qp, qm = q.copy(), q.copy()
        qp[j] += eps
        qm[j] -= eps
        J[:, j] = (pin.computeGeneralizedGravity(model, data, qp) - pin.computeGeneralizedGravity(model, data, qm)) / (2 * eps)
    return J


def base_model(system: System, partition) -> BaseModel:
    """Linearise the partition's base rows at the home keyframe (see :class:`BaseModel`)."""
    st = system.keyframe()
    if system.nq != system.nv:
        raise ValueError(f"robot {system.name!r}: base_model needs a robot without free joints")
    b, a = list(partition.base), list(partition.active)
    c = coupling(system.dynamics(st.q, st.v), partition, with_derivative=False)
    dg = _gravity_jacobian(system, st.q)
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


# ---- damping-ratio measurement ------------------------------------------------------------------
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


# ---- flexible-base: design and run ----------------------------------------------------------------
@dataclass
class FlexibleBaseDesign:
    """Everything chosen for flexible-base (computed from the model at home; see the module doc)."""

    model: BaseModel
    G_b: np.ndarray
    U_r: np.ndarray  # the kept left singular directions of M_bm + M_b E at home
    coupling_singular_values: np.ndarray  # of M_bm at home
    X0: np.ndarray  # initial deflection (base coordinates, m and rad)
    mode: int  # dominant undamped mode of X0 (the one measured)
    eq24_frequency_hz: np.ndarray
    eq24_zeta: np.ndarray
    eq24_index: int  # the Eq. 24 mode matched to `mode`


def flexible_base_deflection(model: BaseModel, tilt_deg: float = FB_TILT_DEG) -> np.ndarray:
    """The rocking-about-y shape: the combination of the two rocking modes (0, 1) with brx = 0, bry = tilt."""
    R = model.Phi[:, :2]
    x = R @ np.array([R[3, 1], -R[3, 0]])  # zero brx
    return math.radians(tilt_deg) * x / x[4]


def flexible_base_design(system: System, partition) -> FlexibleBaseDesign:
    model = base_model(system, partition)
    Mt = model.M_bm + model.M_b @ model.E
    U = np.linalg.svd(Mt)[0][:, :FB_RANK]
    dz = np.zeros(len(model.omega))
    dz[list(FB_DAMPED_MODES)] = FB_DELTA_ZETA
    G = modal_gain(model, dz, subspace=U)
    X0 = flexible_base_deflection(model)
    energy = model.omega**2 * (model.Phi.T @ model.M_b @ X0) ** 2
    mode = int(np.argmax(energy))
    f24, z24, shapes = eq24_modes(model, G)
    return FlexibleBaseDesign(model=model, G_b=G, U_r=U, coupling_singular_values=np.linalg.svd(model.M_bm, compute_uv=False),
                              X0=X0, mode=mode, eq24_frequency_hz=f24, eq24_zeta=z24, eq24_index=matched_mode(model, shapes, mode))


def _check_active_is_actuated(system: System, partition) -> None:
    if list(partition.active) != list(system.actuated):
        raise ValueError(f"robot {system.name!r}: the closed forms here need active joints == actuated joints in order")


def eq23_law(task: CenteredInertialDamping, posture: Posture, G: np.ndarray, macro: bool = False) -> Callable:
    """Eq. 23 (Eq. 27 with ``macro``) on the task's terms, ddtheta_a = the posture's PD acceleration.

    ``ddtheta = M_r^+ (G V - dM/dt dtheta) + P_r ddtheta_a + M_r^+ F_c`` (the last term: the centering
    force, see tasks/centered_damping.py). Returns the active joints' accelerations (actuator order).
    """
    law_fn = cf.eq27_macro_damping_acceleration if macro else cf.eq23_damping_acceleration

    def law(ctx):
        d = task.terms(ctx)
        th = ctx.state.v[list(task.partition.active)]
        a = posture.rows(ctx).b  # the lower level's wanted acceleration over the same joints
        return law_fn(d.M_r, d.Mdot, G, d.V, th, a) + pinv(d.M_r) @ d.F_c

    return law


@dataclass
class _Setup:
    system: System
    partition: object
    controller: object
    state: State
    task: CenteredInertialDamping | None
    metrics: dict = field(default_factory=dict)


def _check_controller(scenario: str, controller: str) -> None:
    if controller not in CONTROLLERS:
        raise ValueError(f"scenario {scenario!r}: controller must be one of {CONTROLLERS}, got {controller!r}")


def _flexible_setup(controller: str, initial=None) -> tuple[_Setup, FlexibleBaseDesign]:
    system = rnsqp.load("flexible-base")
    p = system.partition("base")
    _check_active_is_actuated(system, p)
    des = flexible_base_design(system, p)
    if initial is not None:  # another initial deflection (m, rad); the measured mode follows its modal energy
        des.X0 = np.asarray(initial, dtype=float).reshape(p.n_base)
        des.mode = int(np.argmax(des.model.omega**2 * (des.model.Phi.T @ des.model.M_b @ des.X0) ** 2))
        des.eq24_index = matched_mode(des.model, eq24_modes(des.model, des.G_b)[2], des.mode)
    st = system.keyframe()
    q0 = st.q.copy()
    q0[list(p.base)] += des.X0  # home is the static equilibrium (springref); the deflection is from it
    state = State(q=q0, v=np.zeros(system.nv))
    posture = Posture(kp=POSTURE_KP, kd=POSTURE_KD)
    metrics = {"partition": "base", "posture_kp_per_s2": POSTURE_KP, "posture_kd_per_s": POSTURE_KD}
    if controller == "none":
        ctrl = Controller(system, posture)
        metrics["none_motion"] = "arm held at home by the posture PD alone, no damping injection"
        return _Setup(system, p, ctrl, state, None, metrics), des
    task = CenteredInertialDamping(p, des.G_b, rank=FB_RANK, equilibrium=des.model.E, centering=FB_CENTERING)
    ctrl = Controller(system, task / posture, closed_form=eq23_law(task, posture, des.G_b), mode=controller)
    metrics.update({"rank": FB_RANK, "centering_kp_per_s2": FB_CENTERING[0], "centering_kd_per_s": FB_CENTERING[1],
                    "delta_zeta_nominal": FB_DELTA_ZETA, "damped_modes": list(FB_DAMPED_MODES)})
    return _Setup(system, p, ctrl, state, task, metrics), des


def _sv_logger(task: CenteredInertialDamping | None):
    def on_tick(t, state, command, data):
        sv = task.last_singular_values if task is not None else None
        return {"coupling_sv": sv.copy()} if sv is not None else {}

    return on_tick


def run_flexible_base(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                      progress: bool = True, initial=None) -> Run:
    """S2: the base released from a 1-deg rocking deflection; damping injection by the arm (Eqs. 22–24).

    ``initial``: another initial base deflection (bx by bz [m], brx bry brz [rad], from the equilibrium),
    e.g. ``[0.01, 0, 0, 0, math.radians(1), 0]`` (1 cm and 1 deg: it also excites the sway mode, which lies
    in the weak directions of M_bm and is left undamped).
    """
    scenario = "flexible-base"
    _check_controller(scenario, controller)
    duration = DURATIONS[scenario] if duration is None else duration
    setup, des = _flexible_setup(controller, initial)
    system, p = setup.system, setup.partition
    run = simulate(system, setup.controller, duration, state=setup.state, on_tick=_sv_logger(setup.task),
                   progress=progress, controller_name=controller)
    _flexible_metrics(run, setup, des, controller)
    return _finish(run, scenario, setup, out)


def _flexible_metrics(run: Run, setup: _Setup, des: FlexibleBaseDesign, controller: str) -> None:
    system, p, model, m = setup.system, setup.partition, des.model, run.metrics
    b, a = list(p.base), list(p.active)
    q = run.log["q"]
    X = q[:, b]
    th = q[:, a]
    th_home = system.joint_positions(system.keyframe().q)[a]
    Y = X - (th - th_home) @ model.E.T
    run.log["base_deflection"] = X / FB_SCALE  # cm, cm, cm, deg, deg, deg
    run.log["base_deflection_from_equilibrium"] = Y / FB_SCALE
    e, eY = np.linalg.norm(X / FB_SCALE, axis=1), np.linalg.norm(Y / FB_SCALE, axis=1)
    run.log["deflection_norm"] = e
    G = des.G_b if controller != "none" else np.zeros_like(des.G_b)
    f24, z24, shapes = eq24_modes(model, G)
    j = matched_mode(model, shapes, des.mode)
    m.update({
        "base_deflection_initial_cm_deg": (des.X0 / FB_SCALE).tolist(),
        "deflection": (f"first (rocking) mode shape scaled to {FB_TILT_DEG:g} deg of tilt about y, from the static equilibrium"
                       if np.allclose(des.X0, flexible_base_deflection(model)) else "given (run_flexible_base(initial=...))"),
        "base_modes_hz": model.frequencies_hz.tolist(),
        "coupling_singular_values_home": des.coupling_singular_values.tolist(),
        "G_b": G.tolist(),
        "K_b": model.K_b.tolist(),
        "damped_mode_index": des.mode,
        "damping_ratio_predicted": float(z24[j]),
        "damping_ratio_predicted_frequency_hz": float(f24[j]),
        "damping_ratio_predicted_all_modes": z24.tolist(),
        "damping_ratio_predicted_springs_only_K": _eq24_springs_only(system, p, model, G, des.mode),
        "damping_measurement": ("fit of A e^-st cos(w_d t + p) + quadratic to the modal coordinate phi_k^T M_b Y(t), "
                                "Y = base deflection from the static equilibrium of the current arm posture"),
    })
    # measured damping ratio of the dominant mode
    eta = Y @ model.M_b @ model.Phi[:, des.mode]
    period = 2 * math.pi / model.omega[des.mode]
    ok = np.isfinite(eta)
    t = run.t[ok]
    if t.size > 20 and t[-1] - t[0] >= 2.0 * period:
        end = fit_window(t, eta[ok], period)
        sel = t <= end
        fit = fit_damped_oscillation(t[sel], eta[ok][sel])
        m["damping_ratio_measured"] = fit["zeta"]
        m["damping_ratio_measured_frequency_hz"] = fit["frequency_hz"]
        m["damping_fit_window_s"] = end
        m["damping_fit_rms_rel"] = fit["rms_rel"]
        m["damping_ratio_error_rel"] = fit["zeta"] / float(z24[j]) - 1.0
    else:
        m["damping_ratio_measured"] = None
    # settling: last time outside 5% of the initial deflection (norm, to the home equilibrium)
    settled = bool(e[-1] <= FB_SETTLE_BAND * e[0])
    m["settling_time_s"] = settling_time(run.t, e, FB_SETTLE_BAND, final=0.0) if settled else None
    m["settled"] = settled
    m["settling_band"] = FB_SETTLE_BAND
    m["vibration_settling_time_s"] = (settling_time(run.t, eY, FB_SETTLE_BAND, final=0.0)
                                      if eY[-1] <= FB_SETTLE_BAND * eY[0] else None)
    m["base_deflection_final_norm"] = float(e[-1])
    m["base_tilt_extreme_deg"] = float(np.degrees(np.min(X[:, 4])))
    v = run.log["v"][:, a]
    m["arm_excursion_max_rad"] = float(np.nanmax(np.abs(th - th_home)))
    m["arm_joint_speed_peak_rad_s"] = float(np.nanmax(np.abs(v)))
    m["arm_torque_peak_Nm"] = float(np.nanmax(np.abs(run.log["tau"])))
    if "coupling_sv" in run.log:
        sv = run.log["coupling_sv"]
        m["coupling_sv_gap_min"] = float(np.nanmin(sv[:, FB_RANK - 1] / sv[:, FB_RANK]))  # s_r / s_(r+1) over the run


def _eq24_springs_only(system: System, p, model: BaseModel, G: np.ndarray, mode: int) -> float:
    """Eq. 24's prediction with K_b = the springs alone (no gravity stiffness), for comparison."""
    b = list(p.base)
    K = np.diag(system.stiffness[b])
    alt = BaseModel(model.M_b, model.M_bm, K, model.D_b, model.E, model.omega, model.Phi)
    f, z, shapes = eq24_modes(alt, G)
    return float(z[matched_mode(model, shapes, mode)])


# ---- macro-mini: design and run --------------------------------------------------------------------
@dataclass(frozen=True)
class Swing:
    """``q_ref(t) = q0 + A sin^2(pi t / T) d``: a smooth back-and-forth joint motion (starts at rest)."""

    q0: np.ndarray
    direction: np.ndarray
    amplitude: float
    period: float

    def sample(self, t: float):
        w = 2 * math.pi / self.period
        s = 0.5 * self.amplitude
        return (self.q0 + s * (1 - math.cos(w * t)) * self.direction, s * w * math.sin(w * t) * self.direction,
                s * w * w * math.cos(w * t) * self.direction)


def swing_direction(system: System, partition) -> np.ndarray:
    """Unit vector of ker M_Mm at home: the projection of (1, ..., 1) onto the RNS (any kernel vector would do)."""
    st = system.keyframe()
    K = kernel_basis(coupling(system.dynamics(st.q, st.v), partition, with_derivative=False).M_bm)
    d = K @ (K.T @ np.ones(partition.n_active))
    return d / np.linalg.norm(d)


def macro_mini_gain(model: BaseModel) -> np.ndarray:
    return modal_gain(model, MM_DELTA_ZETA)


def _macro_setup(controller: str) -> tuple[_Setup, BaseModel]:
    system = rnsqp.load("macro-mini")
    p = system.partition("macro")
    _check_active_is_actuated(system, p)
    model = base_model(system, p)
    st = system.keyframe()
    q0 = st.q.copy()
    q0[list(p.base)] += 1e-3 * MM_DEFLECTION_MRAD
    state = State(q=q0, v=np.zeros(system.nv))
    th_home = system.joint_positions(st.q)[list(p.active)]
    swing = Swing(th_home, swing_direction(system, p), MM_SWING_RAD, MM_SWING_PERIOD_S)
    posture = Posture(target=swing, kp=POSTURE_KP, kd=POSTURE_KD, name="swing")
    metrics = {"partition": "macro", "swing_amplitude_rad": MM_SWING_RAD, "swing_period_s": MM_SWING_PERIOD_S,
               "swing_direction": swing.direction.tolist(), "posture_kp_per_s2": POSTURE_KP, "posture_kd_per_s": POSTURE_KD}
    if controller == "none":
        ctrl = Controller(system, Reactionless(p) / posture)
        metrics["none_motion"] = "the same swing through the RNS (zero imposed force on the macro joints), no damping injection"
        return _Setup(system, p, ctrl, state, None, metrics), model
    G = macro_mini_gain(model)
    task = CenteredInertialDamping(p, G, centering=MM_CENTERING)
    ctrl = Controller(system, task / posture, closed_form=eq23_law(task, posture, G, macro=True), mode=controller)
    metrics.update({"centering_kp_per_s2": MM_CENTERING[0], "centering_kd_per_s": MM_CENTERING[1],
                    "delta_zeta_nominal": list(MM_DELTA_ZETA)})
    return _Setup(system, p, ctrl, state, task, metrics), model


def run_macro_mini(controller: str = "qp", duration: float | None = None, out: Path | None = None,
                   progress: bool = True) -> Run:
    """S3: macro vibration from a 2-mrad deflection damped by the mini arm (Eq. 27) during a reactionless swing."""
    scenario = "macro-mini"
    _check_controller(scenario, controller)
    duration = DURATIONS[scenario] if duration is None else duration
    setup, model = _macro_setup(controller)
    run = simulate(setup.system, setup.controller, duration, state=setup.state, progress=progress,
                   controller_name=controller)
    _macro_metrics(run, setup, model, controller)
    return _finish(run, scenario, setup, out)


def _macro_metrics(run: Run, setup: _Setup, model: BaseModel, controller: str) -> None:
    system, p, m = setup.system, setup.partition, run.metrics
    b, a = list(p.base), list(p.active)
    qM = run.log["q"][:, b]
    run.log["macro_deflection_mrad"] = 1e3 * qM
    nrm = 1e3 * np.linalg.norm(qM, axis=1)
    run.log["macro_deflection_norm_mrad"] = nrm
    G = macro_mini_gain(model) if controller != "none" else np.zeros((len(b), len(b)))
    f24, z24, _ = eq24_modes(model, G)
    period = 2 * math.pi / model.omega.min()  # the slowest macro mode (3.3 s)
    m.update({
        "macro_modes_hz": model.frequencies_hz.tolist(),
        "G_M": G.tolist(),
        "damping_ratio_predicted_all_modes": z24.tolist(),  # Eq. 27's closed loop, Eq. 24 form
        "macro_amplitude_initial_mrad": float(nrm[0]),
        "macro_amplitude_method": (f"max |q_M| (norm of q1..q3) in a window of one period of the slowest macro mode "
                                   f"({period:.2f} s) centred at {MM_AMPLITUDE_AT_S:g} s, over |q_M(0)| (runner.decay_amplitude)"),
    })
    if run.t.size and run.t[-1] >= MM_AMPLITUDE_AT_S:
        amp = decay_amplitude(run.t, nrm, MM_AMPLITUDE_AT_S, period=period)
        m["macro_amplitude_10s_mrad"] = amp
        m["macro_amplitude_ratio_10s"] = amp / float(nrm[0])
    else:
        m["macro_amplitude_10s_mrad"] = m["macro_amplitude_ratio_10s"] = None
    # settled: inside the band over the last period of the slowest mode (a norm can touch zero mid-swing)
    last = run.t >= run.t[-1] - period
    settled = bool(run.t[-1] >= period and np.all(nrm[last] <= FB_SETTLE_BAND * nrm[0]))
    m["settling_time_s"] = settling_time(run.t, nrm, FB_SETTLE_BAND, final=0.0) if settled else None
    m["settled"] = settled
    m["settling_band"] = FB_SETTLE_BAND
    th = run.log["q"][:, a]
    th_home = system.joint_positions(system.keyframe().q)[a]
    m["mini_joint_speed_peak_rad_s"] = float(np.nanmax(np.abs(run.log["v"][:, a])))
    m["mini_torque_peak_Nm"] = float(np.nanmax(np.abs(run.log["tau"])))
    m["mini_excursion_max_rad"] = float(np.nanmax(np.abs(th - th_home)))
    res = run.log.get("residual/swing")
    if res is not None:
        m["swing_residual_median"] = float(np.nanmedian(res))


# ---- output ----------------------------------------------------------------------------------------
_PLOT_SIGNAL = {
    "flexible-base": ("deflection_norm", "base deflection |X_b| [1 cm or 1 deg = 1]", "base_deflection", 4, "bry tilt [deg]"),
    "macro-mini": ("macro_deflection_norm_mrad", "macro deflection |q_M| [mrad]", "macro_deflection_mrad", 0, "q1 [mrad]"),
}
_COLORS = {"qp": "tab:blue", "closed-form": "tab:orange", "none": "tab:gray"}
_STYLES = {"qp": {"lw": 2.2}, "closed-form": {"lw": 1.0, "ls": "--"}, "none": {"lw": 1.0}}  # qp and closed-form coincide


def plot_comparison(scenario: str, runs: Mapping[str, object], path: str | Path) -> Path:
    """One PNG comparing controllers: the deflection norm (with the 5% band) and one coordinate vs time.

    ``runs``: controller name -> a :class:`Run` or anything with ``t`` and ``log`` (e.g. :func:`rnsqp.sim.record.sibling_runs`).
    """
    from matplotlib.figure import Figure

    key, label, comp_key, col, comp_label = _PLOT_SIGNAL[scenario]
    fig = Figure(figsize=(9, 6.5), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    e0 = None
    for name, r in runs.items():
        t, log = np.asarray(r.t), r.log
        e = np.asarray(log[key])
        e0 = e[0] if e0 is None else e0
        style = _STYLES.get(name, {"lw": 1.0})
        ax1.plot(t, e, label=name, color=_COLORS.get(name), **style)
        ax2.plot(t, np.asarray(log[comp_key])[:, col], label=name, color=_COLORS.get(name), **style)
        if scenario == "flexible-base" and name != "none" and "base_deflection_from_equilibrium" in log:
            ax2.plot(t, np.asarray(log["base_deflection_from_equilibrium"])[:, col], color=_COLORS.get(name), lw=0.8,
                     ls=":", label=f"{name}: from the static equilibrium of the arm posture")
    if e0 is not None:
        ax1.axhline(FB_SETTLE_BAND * e0, color="k", lw=0.7, ls="--", label="5% of initial")
    ax1.set_ylabel(label)
    ax2.set_ylabel(comp_label)
    ax2.set_xlabel("time [s]")
    ax1.set_title(f"{scenario}: deflection after release, by controller")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _finish(run: Run, scenario: str, setup: _Setup, out: Path | None) -> Run:
    run.metrics["scenario"] = scenario
    run.metrics.update(setup.metrics)
    if out is not None:
        out = Path(out)
        run.save(out)
        run.plot(out)
        # comparison with the sibling runs of the other controllers, when they exist (out/<scenario>-<c>/)
        runs = {c: r for c, r in sibling_runs(out, scenario, CONTROLLERS).items() if c != run.controller_name}
        runs[run.controller_name] = run
        plot_comparison(scenario, dict(sorted(runs.items(), key=lambda kv: CONTROLLERS.index(kv[0]))),
                        out / "comparison.png")
    return run


DURATIONS = {"flexible-base": 15.0, "macro-mini": 12.0}  # s: none settles in ~12.4 s; amplitude at 10 s (+ half a period)
QUICK_DURATIONS = {"flexible-base": 2.0, "macro-mini": 2.0}

TARGETS = {
    "flexible-base": {
        "damping_ratio_predicted": "Eq. 24 with the chosen G_b (dominant mode)",
        "damping_ratio_measured": "within 10% of predicted",
        "settling_time_s": "5% band; >= 5x shorter than none",
    },
    "macro-mini": {
        "macro_amplitude_ratio_10s": "<= 10% of the none value",
        "settling_time_s": "5% band (reported)",
        "mini_joint_speed_peak_rad_s": "reported",
        "mini_torque_peak_Nm": "reported",
    },
}

SCENARIOS = [
    Scenario("flexible-base", "flexible-base", CONTROLLERS, run_flexible_base, DURATIONS["flexible-base"],
             QUICK_DURATIONS["flexible-base"], "S2: flexible base released from a 1-deg rocking deflection, damping injection (Eqs. 22-24)",
             TARGETS["flexible-base"]),
    Scenario("macro-mini", "macro-mini", CONTROLLERS, run_macro_mini, DURATIONS["macro-mini"],
             QUICK_DURATIONS["macro-mini"], "S3: macro vibration damped by the mini arm (Eq. 27) during a reactionless swing",
             TARGETS["macro-mini"]),
]
