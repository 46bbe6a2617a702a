"""S7 (sims/cleaning.py) from a run's log: the metrics and the Fig.-14-like panels."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rnsqp.sim import plots
from rnsqp.sim.metrics import base_attitude_deg, finite_max, finite_min, finite_rms, free_body_motion
from rnsqp.sim.record import Run
from rnsqp.system import System


def metrics(run: Run, system: System, line, plane, force_ref, transient: float, t_ramp: float, settle: float,
            sole: tuple[float, float]) -> dict:
    """S7's metrics (docs/systems/S7-cleaning.md); its derived signals go into ``run.log`` (saved and plotted with it).

    ``line``: the hand point's reference (``sample(t)``); ``plane``: the wall (``gap``, ``n`` toward the robot);
    ``force_ref``: the normal force's reference; force errors after ``transient`` [s], the CoP after the ramp
    ``t_ramp`` [s], peaks and margins after the soles' first contact resolution ``settle`` [s]; ``sole``: the
    soles' (length, width) [m].
    """
    s, log, t = system, run.log, run.t
    ref = np.array([line.sample(tt)[0] for tt in t]) if len(t) else np.zeros((0, 3))
    p = log["hand_pos"]
    m = {}
    err_yz = np.linalg.norm((p - ref)[:, 1:], axis=1) * 1e3
    log["path_error_mm"] = err_yz
    m["path_error_rms_mm"] = finite_rms(err_yz)
    m["path_error_max_mm"] = finite_max(err_yz)
    m["hand_travel_z_mm"] = float((p[0, 2] - p[-1, 2]) * 1e3) if len(p) else None
    m["normal_deviation_max_mm"] = finite_max(np.abs(plane.gap(p[0]) - np.array([plane.gap(x) for x in p])) * 1e3)
    fn = log["hand_force"] @ plane.n  # the wall pushes the robot along n
    log["hand_normal_force_N"] = fn
    fref = np.array([force_ref.sample(tt)[0][0] for tt in t])
    log["hand_force_ref_N"] = fref
    late = t >= transient
    m["force_error_rms_N"] = finite_rms((fn - fref)[late])
    m["force_error_max_N"] = finite_max(np.abs(fn - fref)[late])
    m["hand_force_mean_N"] = float(np.mean(fn[late])) if np.any(late) else None
    ft = log["hand_force"] - fn[:, None] * plane.n
    m["hand_friction_mean_N"] = float(np.mean(np.linalg.norm(ft, axis=1)[late])) if np.any(late) else None
    tilt, yaw, slip = free_body_motion(s, log["qpos"], "foot_free")
    slip = slip * 1e3
    log["foot_tilt_deg"], log["foot_yaw_deg"], log["foot_slip_mm"] = tilt, yaw, slip
    m["foot_tilt_max_deg"] = finite_max(tilt)
    m["foot_yaw_max_deg"] = finite_max(np.abs(yaw))
    m["foot_slip_max_mm"] = finite_max(slip)
    m["foot_rotation_max_deg"] = finite_max(base_attitude_deg(s, log["qpos"], "foot_free"))
    cop = log["cop"] * 1e3  # the sole centre is the foot's origin, at the world origin at home
    log["cop_mm"] = cop
    after = t >= t_ramp
    m["cop_x_mm"], m["cop_y_mm"] = (float(cop[-1, 0]), float(cop[-1, 1])) if len(cop) else (None, None)
    m["cop_x_abs_max_mm"] = finite_max(np.abs(cop[after, 0]))
    margin = np.minimum(sole[0] / 2 * 1e3 - np.abs(cop[:, 0]), sole[1] / 2 * 1e3 - np.abs(cop[:, 1]))
    m["cop_margin_min_mm"] = finite_min(margin[t >= settle])
    # peaks after MuJoCo's first contact resolution of the soles (settle); its spike is reported apart
    joints = [sl.start for n, sl in s.dof_slices.items() if sl.stop - sl.start == 1]
    settled = t >= settle
    speeds = np.abs(log["v"][:, joints])
    m["joint_speed_peak_rad_s"] = finite_max(speeds[settled])
    m["joint_speed_peak_active_rad_s"] = finite_max(np.abs(log["v"][settled][:, list(s.actuated)]))
    m["joint_speed_peak_settling_rad_s"] = finite_max(speeds[~settled])
    m["tau_peak_Nm"] = finite_max(np.abs(log["tau"][settled]))
    m["tau_peak_settling_Nm"] = finite_max(np.abs(log["tau"][~settled]))
    ax = log["hand_x_axis"]
    tilt_h = np.degrees(np.arccos(np.clip(ax @ -plane.n, -1, 1)))
    log["hand_axis_tilt_deg"] = tilt_h
    m["hand_axis_tilt_max_deg"] = finite_max(tilt_h)  # the ball rolls: its axis turns; the pad stays flat
    m["hand_contacts_min"] = int(np.min(log["hand_contacts"][late])) if np.any(late) else None
    m["eq38_vs_eom_max_Nm"] = finite_max(log["eq38_vs_eom_Nm"])  # Eq. 38 vs the actuated EoM rows (law's ticks)
    return m


def plot_fig14(run: Run, system: System, line, hand: str, out: Path, f_ref: float, sole_length: float) -> Path:
    """Fig. 14-like panels: hand path (y-z; ``line``: its reference, ``hand``: the hand's name), normal force
    (``f_ref`` [N]), path error, CoP (the sole's ``sole_length`` [m]), joint speeds, torques."""
    s, log, t = system, run.log, run.t
    fig, axs = plots.figure((13, 7.5), 2, 3)
    scen = run.metrics.get("scenario", "cleaning")
    fig.suptitle(f"{scen} / {run.controller_name}: hand ({hand}) 30 mm down the wall, {f_ref:g} N normal force (MuJoCo)")
    ref = np.array([line.sample(tt)[0] for tt in t])
    ax = axs[0, 0]
    ax.plot(ref[:, 1] * 1e3, ref[:, 2] * 1e3, "k--", lw=1, label="reference")
    ax.plot(log["hand_pos"][:, 1] * 1e3, log["hand_pos"][:, 2] * 1e3, lw=1.2, label="MuJoCo")
    ax.set_aspect("equal", adjustable="datalim")
    plots.label(ax, "hand y [mm]", "hand z [mm]", "hand path in the wall plane", legend=8)
    ax = axs[0, 1]
    ax.plot(t, log["hand_force_ref_N"], "k--", lw=1, label="reference")
    ax.plot(t, log["hand_normal_force_N"], lw=1, label="MuJoCo contact")
    ax.plot(t, log["planned_f_n"], lw=1, alpha=0.7, label="controller f_n")
    plots.label(ax, "time [s]", "normal force [N]", "hand force on the wall (normal)", legend=8)
    axs[0, 2].plot(t, log["path_error_mm"], lw=1)
    plots.label(axs[0, 2], "time [s]", "path error y-z [mm]", "hand path error")
    ax = axs[1, 0]
    ax.plot(t, log["cop_mm"][:, 0], lw=1, label="CoP x")
    ax.plot(t, log["cop_mm"][:, 1], lw=1, label="CoP y")
    ax.axhline(-sole_length / 2 * 1e3, color="k", lw=0.8, ls=":", label="sole edge (x)")
    plots.label(ax, "time [s]", "CoP - sole centre [mm]", "foot centre of pressure (MuJoCo)", legend=8)
    for n, sl in s.dof_slices.items():
        if sl.stop - sl.start == 1:
            axs[1, 1].plot(t, log["v"][:, sl.start], lw=1, label=n)
    plots.label(axs[1, 1], "time [s]", "joint speed [rad/s]", "joint speeds", legend=7, ncol=2)
    for k, n in enumerate(s.actuator_names):
        axs[1, 2].plot(t, log["tau"][:, k], lw=1, label=n)
    plots.label(axs[1, 2], "time [s]", "joint torque [N·m]", "joint torques", legend=7, ncol=2)
    return plots.save(fig, out / "fig14.png", 110)
