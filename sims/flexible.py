"""S2 and S3 — damping injection on a flexible base (Nenchev 2013, Sects. 4.1–4.2, Eqs. 20–27), closed loop in MuJoCo.

``flexible-base`` (S2): the base is released from 1 deg of its rocking mode; the arm injects damping (Eq. 23,
:class:`rnsqp.laws.damping.DampingInjectionLaw`) through ``CenteredInertialDamping`` (rank 4, moving
equilibrium, centering) / ``Posture``. ``macro-mini`` (S3): the mini arm damps the macro joints' vibration
(Eq. 27) during a reactionless swing. Controllers ``qp``, ``closed-form``, ``none`` (no injection). Eq. 24's
prediction and the damping-ratio fit: :mod:`rnsqp.laws.modes`. Design, measurements and why each addition to
Eq. 23 is needed: docs/systems/S2-flexible-base.md and docs/systems/S3-macro-mini.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import rnsqp
from rnsqp.controller import Controller
from rnsqp.laws.damping import DampingInjectionLaw
from rnsqp.laws.modes import (BaseModel, base_model, dominant_mode, eq24_mode, eq24_modes, measured_damping_ratio,
                              modal_gain)
from rnsqp.laws.references import SineSquaredSwing
from rnsqp.rns import coupling, reactionless_vector_field
from rnsqp.sim import plots
from rnsqp.sim.metrics import decay_amplitude, settling_time
from rnsqp.sim.mujoco_reference import MujocoDampingInjection, ReferenceCertificate
from rnsqp.sim.record import Run, sibling_runs
from rnsqp.sim.scenario import Scenario, Setup
from rnsqp.system import State, System
from rnsqp.tasks import Posture, Reactionless
from rnsqp.tasks.centered_damping import CenteredInertialDamping

CONTROLLERS = ("qp", "closed-form", "none")

# ---- flexible-base (S2) ------------------------------------------------------------------------
FB_TILT_DEG = 1.0  # initial tilt of the base about y along its first mode shape
FB_RANK = 4  # rows imposed: the 4 strongest left singular directions of M_bm + M_b E (gap s4/s5 ~ 20)
FB_DELTA_ZETA, FB_DAMPED_MODES = 0.24, (0, 1)  # added modal damping on the two rocking modes (docs: why)
FB_CENTER_W, FB_CENTER_ZETA = 1.5, 0.85  # rad/s, -: the slow centering PD (0.24 Hz, below the 1.35 Hz rocking)
FB_CENTERING = (FB_CENTER_W**2, 2.0 * FB_CENTER_ZETA * FB_CENTER_W)  # (kp 1/s^2, kd 1/s)
POSTURE_KP, POSTURE_KD = 25.0, 10.0  # 1/s^2, 1/s: the arm's posture PD (lower level; `none` holds the arm with it)
FB_SETTLE_BAND = 0.05  # 5% band (issue)
FB_SCALE = np.array([0.01, 0.01, 0.01, math.radians(1.0), math.radians(1.0), math.radians(1.0)])  # 1 cm ~ 1 deg

# ---- macro-mini (S3) ---------------------------------------------------------------------------
MM_DEFLECTION_MRAD = 2.0  # initial deflection of each macro joint
MM_DELTA_ZETA = (0.25, 0.20, 0.15)  # added modal damping per macro mode (0.30, 0.37, 0.78 Hz)
MM_CENTER_W, MM_CENTER_ZETA = 0.4, 0.85  # rad/s (0.06 Hz, below the 1.89 rad/s slowest macro mode), -
MM_CENTERING = (MM_CENTER_W**2, 2.0 * MM_CENTER_ZETA * MM_CENTER_W)
MM_SWING_RAD = 0.3  # peak-to-peak joint-space amplitude of the reactionless swing (along a unit kernel vector)
MM_SWING_PERIOD_S = 4.0
MM_AMPLITUDE_AT_S = 10.0  # issue: amplitude at 10 s over the initial


# ---- flexible-base: design, build, metrics -----------------------------------------------------------
@dataclass
class FlexibleBaseDesign:
    """Everything chosen for flexible-base (computed from the model at home; see the module doc)."""

    model: BaseModel
    G_b: np.ndarray
    U_r: np.ndarray  # the kept left singular directions of M_bm + M_b E at home
    coupling_singular_values: np.ndarray  # of M_bm at home
    X0: np.ndarray  # initial deflection (base coordinates, m and rad)
    mode: int  # dominant undamped mode of X0 (the one measured)

    @property
    def eq24(self) -> tuple[float, float, np.ndarray]:
        """Eq. 24's (frequency [Hz], damping ratio) of the measured mode with G_b, and every mode's ratio."""
        return eq24_mode(self.model, self.G_b, self.mode)


def flexible_base_deflection(model: BaseModel, tilt_deg: float = FB_TILT_DEG) -> np.ndarray:
    """The rocking-about-y shape: the combination of the two rocking modes (0, 1) with brx = 0, bry = tilt."""
    R = model.Phi[:, :2]
    x = R @ np.array([R[3, 1], -R[3, 0]])  # zero brx
    return math.radians(tilt_deg) * x / x[4]


def flexible_base_design(system: System, partition) -> FlexibleBaseDesign:
    model = base_model(system, partition)
    U = np.linalg.svd(model.M_bm + model.M_b @ model.E)[0][:, :FB_RANK]
    dz = np.zeros(len(model.omega))
    dz[list(FB_DAMPED_MODES)] = FB_DELTA_ZETA
    G = modal_gain(model, dz, subspace=U)
    X0 = flexible_base_deflection(model)
    return FlexibleBaseDesign(model=model, G_b=G, U_r=U, coupling_singular_values=np.linalg.svd(model.M_bm, compute_uv=False),
                              X0=X0, mode=dominant_mode(model, X0))


def build_flexible_base(controller: str, initial=None) -> Setup:
    """S2: the base released from a 1-deg rocking deflection; damping injection by the arm (Eqs. 22–24).

    ``initial``: another initial base deflection (bx by bz [m], brx bry brz [rad], from the equilibrium),
    e.g. ``[0.01, 0, 0, 0, math.radians(1), 0]`` (1 cm and 1 deg: it also excites the sway mode, which lies
    in the weak directions of M_bm and is left undamped). ``context``: the :class:`FlexibleBaseDesign`.
    """
    system = rnsqp.load("flexible-base")
    p = system.partition("base")
    des = flexible_base_design(system, p)
    if initial is not None:  # another initial deflection (m, rad); the measured mode follows its modal energy
        des.X0 = np.asarray(initial, dtype=float).reshape(p.n_base)
        des.mode = dominant_mode(des.model, des.X0)
    st = system.keyframe()
    q0 = st.q.copy()
    q0[list(p.base)] += des.X0  # home is the static equilibrium (springref); the deflection is from it
    state = State(q=q0, v=np.zeros(system.nv))
    posture = Posture(kp=POSTURE_KP, kd=POSTURE_KD)
    metrics = {"partition": "base", "posture_kp_per_s2": POSTURE_KP, "posture_kd_per_s": POSTURE_KD}
    if controller == "none":
        metrics["none_motion"] = "arm held at home by the posture PD alone, no damping injection"
        return Setup(system, Controller(system, posture), state, metrics=metrics, context=des)
    task = CenteredInertialDamping(p, des.G_b, rank=FB_RANK, equilibrium=des.model.E, centering=FB_CENTERING)
    ctrl = Controller(system, task / posture, closed_form=DampingInjectionLaw(task, posture, des.G_b), mode=controller)
    metrics.update({"rank": FB_RANK, "centering_kp_per_s2": FB_CENTERING[0], "centering_kd_per_s": FB_CENTERING[1],
                    "delta_zeta_nominal": FB_DELTA_ZETA, "damped_modes": list(FB_DAMPED_MODES)})

    def on_tick(t, state, command, data):  # the coupling's singular values of each tick (the rank-r gap)
        return {} if task.last_singular_values is None else {"coupling_sv": task.last_singular_values.copy()}

    # the independent certificate: Eq. 23 with the same additions, from MuJoCo's matrices (rnsqp/sim/mujoco_reference.py)
    home = system.keyframe().q[system.mj_model.jnt_qposadr[system.mj_model.dof_jntid[list(p.active)]]]
    ref = MujocoDampingInjection(system, p, des.G_b, lambda t: (home, 0.0, 0.0), POSTURE_KP, POSTURE_KD, rank=FB_RANK,
                                 E=des.model.E, centering=FB_CENTERING)
    return Setup(system, ctrl, state, on_tick=on_tick, metrics=metrics, context=des,
                 certificates=[ReferenceCertificate(ref)])


def flexible_base_metrics(run: Run, setup: Setup) -> dict:
    """Deflection, Eq. 24's prediction and the measured damping ratio, settling (module doc); logs the deflections."""
    system, des, m = setup.system, setup.context, {}
    p, model = system.partition("base"), des.model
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
    G = des.G_b if run.controller_name != "none" else np.zeros_like(des.G_b)
    f24, z24, z_all = eq24_mode(model, G, des.mode)
    m.update({
        "base_deflection_initial_cm_deg": (des.X0 / FB_SCALE).tolist(),
        "deflection": (f"first (rocking) mode shape scaled to {FB_TILT_DEG:g} deg of tilt about y, from the static equilibrium"
                       if np.allclose(des.X0, flexible_base_deflection(model)) else "given (parameter initial)"),
        "base_modes_hz": model.frequencies_hz.tolist(),
        "coupling_singular_values_home": des.coupling_singular_values.tolist(),
        "G_b": G.tolist(),
        "K_b": model.K_b.tolist(),
        "damped_mode_index": des.mode,
        "damping_ratio_predicted": z24,
        "damping_ratio_predicted_frequency_hz": f24,
        "damping_ratio_predicted_all_modes": z_all.tolist(),
        "damping_ratio_predicted_springs_only_K": eq24_mode(model, G, des.mode, K_b=np.diag(system.stiffness[b]))[1],
        "damping_measurement": ("fit of A e^-st cos(w_d t + p) + quadratic to the modal coordinate phi_k^T M_b Y(t), "
                                "Y = base deflection from the static equilibrium of the current arm posture"),
    })
    fit = measured_damping_ratio(run.t, Y, model, des.mode)  # the dominant mode's free decay
    m["damping_ratio_measured"] = None if fit is None else fit["zeta"]
    if fit is not None:
        m.update({"damping_ratio_measured_frequency_hz": fit["frequency_hz"], "damping_fit_window_s": fit["window_s"],
                  "damping_fit_rms_rel": fit["rms_rel"], "damping_ratio_error_rel": fit["zeta"] / z24 - 1.0})
    # settling: last time outside 5% of the initial deflection (norm, to the home equilibrium)
    settled = bool(e[-1] <= FB_SETTLE_BAND * e[0])
    m.update(settling_time_s=settling_time(run.t, e, FB_SETTLE_BAND, final=0.0) if settled else None, settled=settled,
             settling_band=FB_SETTLE_BAND)
    m["vibration_settling_time_s"] = (settling_time(run.t, eY, FB_SETTLE_BAND, final=0.0)
                                      if eY[-1] <= FB_SETTLE_BAND * eY[0] else None)
    m["base_deflection_final_norm"] = float(e[-1])
    m["base_tilt_extreme_deg"] = float(np.degrees(np.min(X[:, 4])))
    m["arm_excursion_max_rad"] = float(np.nanmax(np.abs(th - th_home)))
    m["arm_joint_speed_peak_rad_s"] = float(np.nanmax(np.abs(run.log["v"][:, a])))
    m["arm_torque_peak_Nm"] = float(np.nanmax(np.abs(run.log["tau"])))
    if "coupling_sv" in run.log:
        sv = run.log["coupling_sv"]
        m["coupling_sv_gap_min"] = float(np.nanmin(sv[:, FB_RANK - 1] / sv[:, FB_RANK]))  # s_r / s_(r+1) over the run
    return m


# ---- macro-mini: design, build, metrics --------------------------------------------------------------
def swing_direction(system: System, partition) -> np.ndarray:
    """Unit vector of ker M_Mm at home: the projection of (1, ..., 1) onto the RNS (any kernel vector would do)."""
    st = system.keyframe()
    M_Mm = coupling(system.dynamics(st.q, st.v), partition, with_derivative=False).M_bm
    return reactionless_vector_field(M_Mm, preferred=np.ones(partition.n_active))


def build_macro_mini(controller: str) -> Setup:
    """S3: macro vibration from a 2-mrad deflection damped by the mini arm (Eq. 27) during a reactionless swing.

    ``context``: the macro joints' linear model (:class:`BaseModel`) and the gain G_M injected (adding
    MM_DELTA_ZETA to each macro mode; zero for ``none``).
    """
    system = rnsqp.load("macro-mini")
    p = system.partition("macro")
    model = base_model(system, p)
    st = system.keyframe()
    q0 = st.q.copy()
    q0[list(p.base)] += 1e-3 * MM_DEFLECTION_MRAD
    state = State(q=q0, v=np.zeros(system.nv))
    th_home = system.joint_positions(st.q)[list(p.active)]
    swing = SineSquaredSwing(th_home, swing_direction(system, p), MM_SWING_RAD, MM_SWING_PERIOD_S)
    posture = Posture(target=swing, kp=POSTURE_KP, kd=POSTURE_KD, name="swing")
    metrics = {"partition": "macro", "swing_amplitude_rad": MM_SWING_RAD, "swing_period_s": MM_SWING_PERIOD_S,
               "swing_direction": swing.direction.tolist(), "posture_kp_per_s2": POSTURE_KP, "posture_kd_per_s": POSTURE_KD}
    if controller == "none":
        metrics["none_motion"] = "the same swing through the RNS (zero imposed force on the macro joints), no damping injection"
        return Setup(system, Controller(system, Reactionless(p) / posture), state, metrics=metrics,
                     context=(model, np.zeros((p.n_base, p.n_base))))
    G = modal_gain(model, MM_DELTA_ZETA)
    task = CenteredInertialDamping(p, G, centering=MM_CENTERING)
    ctrl = Controller(system, task / posture, closed_form=DampingInjectionLaw(task, posture, G, macro=True), mode=controller)
    metrics.update({"centering_kp_per_s2": MM_CENTERING[0], "centering_kd_per_s": MM_CENTERING[1],
                    "delta_zeta_nominal": list(MM_DELTA_ZETA)})
    ref = MujocoDampingInjection(system, p, G, swing.sample, POSTURE_KP, POSTURE_KD, centering=MM_CENTERING)
    return Setup(system, ctrl, state, metrics=metrics, context=(model, G), certificates=[ReferenceCertificate(ref)])


def macro_mini_metrics(run: Run, setup: Setup) -> dict:
    """Macro deflection [mrad], its amplitude at 10 s and settling, the mini arm's effort (module doc)."""
    system, (model, G), m = setup.system, setup.context, {}
    p = system.partition("macro")
    b, a = list(p.base), list(p.active)
    qM = run.log["q"][:, b]
    run.log["macro_deflection_mrad"] = 1e3 * qM
    nrm = 1e3 * np.linalg.norm(qM, axis=1)
    run.log["macro_deflection_norm_mrad"] = nrm
    z24 = eq24_modes(model, G)[1]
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
    m.update(settling_time_s=settling_time(run.t, nrm, FB_SETTLE_BAND, final=0.0) if settled else None, settled=settled,
             settling_band=FB_SETTLE_BAND)
    th_home = system.joint_positions(system.keyframe().q)[a]
    m["mini_joint_speed_peak_rad_s"] = float(np.nanmax(np.abs(run.log["v"][:, a])))
    m["mini_torque_peak_Nm"] = float(np.nanmax(np.abs(run.log["tau"])))
    m["mini_excursion_max_rad"] = float(np.nanmax(np.abs(run.log["q"][:, a] - th_home)))
    res = run.log.get("residual/swing")
    if res is not None:
        m["swing_residual_median"] = float(np.nanmedian(res))
    return m


# ---- output ----------------------------------------------------------------------------------------
_PLOT_SIGNAL = {
    "flexible-base": ("deflection_norm", "base deflection |X_b| [1 cm or 1 deg = 1]", "base_deflection", 4, "bry tilt [deg]"),
    "macro-mini": ("macro_deflection_norm_mrad", "macro deflection |q_M| [mrad]", "macro_deflection_mrad", 0, "q1 [mrad]"),
}
# qp and closed-form coincide: qp drawn wide, closed-form dashed over it
_STYLES = {"qp": {"color": "tab:blue", "lw": 2.2}, "closed-form": {"color": "tab:orange", "lw": 1.0, "ls": "--"},
           "none": {"color": "tab:gray", "lw": 1.0}}
_FROM_EQUILIBRIUM = "base_deflection_from_equilibrium"


def figures(run: Run, setup: Setup, out: Path) -> Path:
    """``comparison.png``: this run and the sibling runs of the other controllers that exist (out/../<scenario>-<c>/),
    the deflection norm (with the 5% band) and one coordinate vs time."""
    scenario = run.metrics["scenario"]
    runs = sibling_runs(out, scenario, [c for c in CONTROLLERS if c != run.controller_name])
    runs[run.controller_name] = run
    logs = {c: runs[c].log for c in CONTROLLERS if c in runs}
    key, label, comp_key, col, comp_label = _PLOT_SIGNAL[scenario]
    fig, (ax1, ax2) = plots.figure((9, 6.5), 2, 1, sharex=True)
    plots.by_controller(ax1, logs, plots.Series(lambda lg: np.asarray(lg[key])), _STYLES)
    coordinate = [plots.Series(lambda lg: np.asarray(lg[comp_key])[:, col])]
    if scenario == "flexible-base":  # the same coordinate about the moving equilibrium the arm posture sets
        coordinate.append(plots.Series(lambda lg: np.asarray(lg[_FROM_EQUILIBRIUM])[:, col] if _FROM_EQUILIBRIUM in lg
                                       else None, "{c}: from the static equilibrium of the arm posture",
                                       {"lw": 0.8, "ls": ":"}, controllers=("qp", "closed-form")))
    plots.by_controller(ax2, logs, coordinate, _STYLES)
    ax1.axhline(FB_SETTLE_BAND * np.asarray(next(iter(logs.values()))[key])[0], color="k", lw=0.7, ls="--",
                label="5% of initial")
    plots.label(ax1, ylabel=label, title=f"{scenario}: deflection after release, by controller", legend=8)
    plots.label(ax2, "time [s]", comp_label, legend=8)
    return plots.save(fig, out / "comparison.png", 110)


SCENARIOS = [
    # flexible-base 15 s: none settles in ~12.4 s; macro-mini 12 s: the amplitude at 10 s (+ half a period).
    # The targets and reported metrics: jobs/claims.py
    Scenario("flexible-base", "flexible-base", CONTROLLERS, 15.0, 2.0, build=build_flexible_base,
             metrics=flexible_base_metrics, figures=figures,
             description="S2: flexible base released from a 1-deg rocking deflection, damping injection (Eqs. 22-24)"),
    Scenario("macro-mini", "macro-mini", CONTROLLERS, 12.0, 2.0, build=build_macro_mini, metrics=macro_mini_metrics,
             figures=figures,
             description="S3: macro vibration damped by the mini arm (Eq. 27) during a reactionless swing"),
]
