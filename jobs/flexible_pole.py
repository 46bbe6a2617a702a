"""flexible-base (S2): the closed loop's dominant pole, measured in MuJoCo, against Eq. 24 and the linearised loop.

Eq. 24 (``M_b dV + (D_b + G_b) V + K_b dX = 0``) predicts the rocking pole the arm's damping injection gives.
Here (:func:`analyse`; ``python -m rnsqp.jobs.flexible_pole`` prints the table):

* **measured**: MuJoCo's base deflection from the static equilibrium, ``Y = X_b - E dtheta``, projected on the
  dominant undamped mode (``eta = phi_0^T M_b Y``, as sims/flexible.py's metric), fitted by
  :func:`rnsqp.laws.modes.fit_poles` with three poles: the rocking pole, the slow pair of the centering
  (0.2 Hz) and the sway (2.2 Hz), plus a constant. The uncertainty is the spread over :data:`WINDOWS`
  (the largest distance of a window's pole from their mean; the formal errors are 10-100x smaller);
* **linearised loop**: one 1 kHz tick (controller + zero-order hold + MuJoCo's implicitfast step) differentiated
  about home (:func:`rnsqp.sim.linearize.closed_loop_jacobian`), its eigenvalues; and the same fit applied to
  this linear loop's response from the run's initial state, so that measured and modelled poles go through the
  same fit (the other rocking pole, 1.23 Hz, lies close and biases any one-pole fit by ~1 %);
* **isolations**: the linearised loop without centering (``centering=(0, 0)``), in continuous time (no hold),
  with the posture gains scaled; Eq. 24 with the centering's filter (:func:`rnsqp.laws.modes.eq24_centered_poles`);
  MuJoCo runs at 1/10 of the deflection (is the loop linear at 1 deg?) and without centering.
"""

from __future__ import annotations

import math

import numpy as np

import rnsqp
from rnsqp.controller import Controller
from rnsqp.laws.modes import eq24_centered_poles, eq24_modes, fit_poles, matched_mode
from rnsqp.sim.linearize import closed_loop_jacobian, continuous_poles
from rnsqp.system import State
from rnsqp.tasks import Posture
from rnsqp.tasks.centered_damping import CenteredInertialDamping

from rnsqp.sims import flexible as F

WINDOWS = ((0.0, 1.5), (0.0, 2.2), (0.3, 2.5))  # s after release: three fits, their spread is the uncertainty
POLES0 = ((-3.0, 7.0), (-1.3, 0.8), (-0.5, 13.5))  # (sigma 1/s, omega rad/s): rocking, centering pair, sway
DURATION_S = 2.5
SMALL = 0.1  # the small-amplitude runs: 1/10 of the scenario's deflection (0.1 deg)


def _pole(lam: complex) -> tuple[float, float]:
    return float(lam.real), float(lam.imag)


def nearest(poles: np.ndarray, target: tuple[float, float]) -> tuple[float, float]:
    """The pole of ``poles`` (complex, 1/s) nearest to ``target`` (sigma, omega)."""
    return _pole(poles[int(np.argmin(np.abs(poles - complex(*target))))])


def eq24_pole(des) -> tuple[float, float]:
    """Eq. 24's pole (sigma, omega_d) [1/s, rad/s] of the measured mode (matched by shape, as the scenario's metric)."""
    f, z, shapes = eq24_modes(des.model, des.G_b)
    j = matched_mode(des.model, shapes, des.mode)
    wn = 2 * math.pi * f[j]
    return -z[j] * wn, wn * math.sqrt(1 - z[j] ** 2)


def centered_pole(des, centering) -> tuple[float, float]:
    """Eq. 24 with the centering filter, followed by continuation from Eq. 24's pole (kp, kd scaled 0 -> 1)."""
    p = eq24_pole(des)
    for a in np.linspace(0.05, 1.0, 20):
        p = nearest(eq24_centered_poles(des.model, des.G_b, (a * centering[0], a * centering[1])), p)
    return p


def controller(system, des, centering=F.FB_CENTERING, posture=(F.POSTURE_KP, F.POSTURE_KD)) -> Controller:
    """flexible-base's qp controller (sims/flexible.py's stack) with another centering or posture gain."""
    task = CenteredInertialDamping(system.partition("base"), des.G_b, rank=F.FB_RANK, equilibrium=des.model.E,
                                   centering=centering)
    return Controller(system, task / Posture(kp=posture[0], kd=posture[1]))


def modal_coordinate(system, des, q: np.ndarray) -> np.ndarray:
    """eta = phi_k^T M_b Y of the dominant mode k, Y = X_b - E (theta - theta_home), for rows of q."""
    p = system.partition("base")
    b, a = list(p.base), list(p.active)
    th_home = system.joint_positions(system.keyframe().q)[a]
    Y = q[:, b] - (q[:, a] - th_home) @ des.model.E.T
    return Y @ des.model.M_b @ des.model.Phi[:, des.mode]


def fit_pole(t: np.ndarray, eta: np.ndarray) -> dict:
    """The rocking pole fitted over each of :data:`WINDOWS`: mean (sigma, omega) and spread (module doc)."""
    P = []
    for t0, t1 in WINDOWS:
        sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        P.append(fit_poles(t[sel], eta[sel], POLES0)["poles"][0])
    P = np.array(P)
    mean = P.mean(axis=0)
    return {"sigma": float(mean[0]), "omega": float(mean[1]), "u_sigma": float(np.abs(P[:, 0] - mean[0]).max()),
            "u_omega": float(np.abs(P[:, 1] - mean[1]).max()), "windows": P.tolist()}


def linear_response(J: np.ndarray, x0: np.ndarray, x_start: np.ndarray, n: int) -> np.ndarray:
    """n states of the one-tick map ``x_next - x0 = J (x - x0)`` from x_start (rows: ticks)."""
    out, x = np.empty((n, x0.size)), x_start - x0
    for k in range(n):
        out[k] = x
        x = J @ x
    return out + x0


def measured_and_modelled(system, des, ctrl, J, x0, scale: float, duration: float = DURATION_S) -> dict:
    """MuJoCo run from ``scale`` x the scenario's deflection; its fitted pole and the linear loop's, same fit."""
    st = system.keyframe()
    q0 = st.q.copy()
    q0[list(system.partition("base").base)] += scale * des.X0
    run = rnsqp.simulate(system, ctrl, duration, state=State(q=q0, v=np.zeros(system.nv)), progress=False)
    t = np.asarray(run.t)
    lin = linear_response(J, x0, np.concatenate([run.log["q"][0], run.log["v"][0]]), t.size)
    return {"measured": fit_pole(t, modal_coordinate(system, des, run.log["q"])),
            "linear_fit": fit_pole(t, modal_coordinate(system, des, lin[:, : system.nq])),
            "max_dev_from_linear": float(np.abs((run.log["q"] - lin[:, : system.nq])[:, list(system.partition("base").base)]
                                                / (scale * F.FB_SCALE)).max())}


def analyse(runs: bool = True) -> dict:
    """Every pole of the module doc (sigma, omega) [1/s, rad/s]; ``runs=False`` skips the MuJoCo runs."""
    system = rnsqp.load("flexible-base")
    des = F.flexible_base_design(system, system.partition("base"))
    home = system.keyframe()
    dt = 1.0 / 1000.0
    x0 = np.concatenate([system.bridge.qpos_from_q(home.q), np.zeros(system.mj_model.nv)])
    out = {"eq24": eq24_pole(des), "eq24_centered": centered_pole(des, F.FB_CENTERING)}
    ctrl = controller(system, des)
    J = closed_loop_jacobian(system, ctrl, home)
    out["linearised"] = nearest(continuous_poles(J, dt), out["eq24_centered"])
    out["linearised_continuous"] = nearest(continuous_poles(closed_loop_jacobian(system, ctrl, home, continuous=True)),
                                           out["eq24_centered"])
    ctrl0 = controller(system, des, centering=(0.0, 0.0))
    J0 = closed_loop_jacobian(system, ctrl0, home)
    out["linearised_no_centering"] = nearest(continuous_poles(J0, dt), out["eq24"])
    for name, c in (("linearised_centering_kd_only", (0.0, F.FB_CENTERING[1])),
                    ("linearised_centering_kp_only", (F.FB_CENTERING[0], 0.0))):
        out[name] = nearest(continuous_poles(closed_loop_jacobian(system, controller(system, des, centering=c), home), dt),
                            out["linearised"])
    for k in (0.01, 4.0):
        c = controller(system, des, posture=(k * F.POSTURE_KP, math.sqrt(k) * F.POSTURE_KD))
        out[f"linearised_posture_x{k:g}"] = nearest(continuous_poles(closed_loop_jacobian(system, c, home), dt), out["linearised"])
    if runs:
        out["run_1deg"] = measured_and_modelled(system, des, ctrl, J, x0, 1.0)
        out["run_small"] = measured_and_modelled(system, des, ctrl, J, x0, SMALL)
        out["run_small_no_centering"] = measured_and_modelled(system, des, ctrl0, J0, x0, SMALL)
    return out


def _fmt(p) -> str:
    s, w = p
    wn = math.hypot(s, w)
    return f"sigma {s:8.4f} /s  omega_d {w:7.4f} rad/s  (f_n {wn / 2 / math.pi:.4f} Hz, zeta {-s / wn:.4f})"


def main() -> None:
    out = analyse()
    for k, v in out.items():
        if isinstance(v, tuple):
            print(f"{k:32s} {_fmt(v)}")
        else:
            for part in ("measured", "linear_fit"):
                f = v[part]
                print(f"{k + ' ' + part:32s} {_fmt((f['sigma'], f['omega']))}  +- ({f['u_sigma']:.4f}, {f['u_omega']:.4f})")
            print(f"{k + ' base dev. from linear':32s} {v['max_dev_from_linear']:.2e} (of the initial, cm/deg)")


if __name__ == "__main__":
    main()
