"""Figures of the S6 balance scenarios (sims/balance.py): stick-figure snapshots and time series.

``plant``: a :class:`rnsqp.sims.balance.Plant` (scenario, axis, sign, soles, push site and direction, liftleg).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from rnsqp.sim import plots
from rnsqp.sim.record import Run
from rnsqp.system import System
from rnsqp.trajectory import ForcePulse


def _box(body: str, cx: float, cy: float, z0: float, hx: float, hy: float, axis: int) -> tuple:
    """Outline of a sole box in the plane of the balance axis."""
    if axis == 0:
        pts = [(cx - hx, cy, z0), (cx + hx, cy, z0), (cx + hx, cy, z0 + 0.02), (cx - hx, cy, z0 + 0.02)]
    else:
        pts = [(cx, cy - hy, z0), (cx, cy + hy, z0), (cx, cy + hy, z0 + 0.02), (cx, cy - hy, z0 + 0.02)]
    return tuple((body, p) for p in pts + pts[:1])


# stick figures: polylines of (body, local point) per scenario
LINES = {
    "balance-sagittal": (_box("foot", 0, 0, 0, 0.0475, 0.0325, 0),
         (("leg", (0, 0, 0)), ("upper_body", (0, 0, 0))),
         (("upper_body", (0, 0, 0)), ("upper_body", (-0.0965, 0, 0.145)), ("upper_body", (0.008, 0, 0.219))),
         (("upper_body", (0, 0, 0)), ("upper_body", (0.063, 0, 0.145)), ("upper_body", (0.008, 0, 0.219))),
         (("upper_body", (0, 0, 0.145)), ("upper_body", (0, 0, -0.056)))),
    "balance-frontal": (_box("foot", 0, 0, 0, 0.0475, 0.0715, 1),
         (("legs", (0, 0.039, 0)), ("upper_body", (0, 0.039, 0)), ("upper_body", (0, -0.039, 0)), ("legs", (0, -0.039, 0))),
         (("upper_body", (0, 0, 0)), ("upper_body", (0, 0, 0.145)), ("upper_body", (0.008, 0, 0.219))),
         (("upper_body", (0, -0.0995, -0.056)), ("upper_body", (0, -0.0995, 0.145)), ("upper_body", (0, 0.0995, 0.145)),
          ("upper_body", (0, 0.0995, -0.056))),
         (("upper_body", (0, -0.067, 0.0435)), ("upper_body", (0, 0.067, 0.0435)))),
    "balance-frontal-liftleg": (_box("foot", 0, 0, 0, 0.0475, 0.0325, 1),
         _box("l_foot", 0.01, 0, -0.0405, 0.0475, 0.0325, 1),
         (("r_leg", (0, 0, 0)), ("upper_body", (0, 0, 0)), ("l_leg", (0, 0, 0)), ("l_foot", (0, 0, 0)),
          ("l_foot", (0.01, 0, -0.0205))),
         (("upper_body", (0, 0.039, 0)), ("upper_body", (0, 0.039, 0.145)), ("upper_body", (0.008, 0.039, 0.219))),
         (("upper_body", (0, -0.0605, -0.056)), ("upper_body", (0, -0.0605, 0.145)), ("upper_body", (0, 0.1385, 0.145)),
          ("upper_body", (0, 0.1385, -0.056)))),
}


def _points(system: System, plant, data: mujoco.MjData, line) -> np.ndarray:
    m = system.mj_model
    out = []
    for body, p in line:
        b = m.body(body).id
        out.append(data.xpos[b] + data.xmat[b].reshape(3, 3) @ np.asarray(p, float))
    return np.array(out)


def plot_snapshots(run: Run, plant, path: Path, push: ForcePulse, times: list[float] | None = None) -> Path:
    """Stick figures at several instants side by side (like Figs. 11-12): push arrow, CoM and CoP on the floor."""
    from matplotlib.patches import Circle

    system = run.system
    t = run.t
    if times is None:
        t0, d, r = push.t0, push.duration, push.ramp
        times = [0.0, t0 + 0.5 * r, t0 + r, t0 + 0.5 * d, t0 + d - r, t0 + d, t0 + d + 0.5,
                 float(t[-1])]
    times = [x for x in times if x <= t[-1] + 1e-9]
    data = mujoco.MjData(system.mj_model)
    gap = 0.3 if plant.axis == 0 else 0.4
    fig, ax = plots.figure((1.6 * len(times) + 1.0, 3.6))
    for k, tk in enumerate(times):
        i = int(min(np.searchsorted(t, tk), len(t) - 1))
        data.qpos[:] = run.log["qpos"][i]
        mujoco.mj_kinematics(system.mj_model, data)
        mujoco.mj_comPos(system.mj_model, data)
        off = k * gap
        for line in LINES[plant.scenario]:
            P = _points(system, plant, data, line)
            ax.plot(P[:, plant.axis] + off, P[:, 2], "-", color="0.2", lw=1.6)
        head = _points(system, plant, data, ((plant.push_body, (0.008, 0.039 if plant.liftleg else 0.0, 0.219)),))[0]
        ax.add_patch(Circle((head[plant.axis] + off, head[2]), 0.038, fill=False, color="0.2", lw=1.4))
        com = data.subtree_com[0]
        ax.plot(com[plant.axis] + off, com[2], "o", color="tab:blue", ms=5)
        ax.plot(com[plant.axis] + off, 0.0, "^", color="tab:blue", ms=5)
        cop = run.log["cop_axis_m"][i]
        centre = data.site_xpos[system.mj_model.site(plant.soles[0].site).id]
        if np.isfinite(cop):
            ax.plot(centre[plant.axis] + cop + off, -0.004, "s", color="tab:red", ms=4)
        P = float(run.log["push_N"][i])
        if P > 0.05:
            sid = system.mj_model.site(plant.push_site).id
            x = data.site_xpos[sid]
            d = np.asarray(plant.push_dir, float)[plant.axis] * 0.006 * P
            ax.annotate("", xy=(x[plant.axis] + off, x[2]), xytext=(x[plant.axis] + off - d, x[2]),
                        arrowprops=dict(arrowstyle="->", color="tab:orange", lw=1.8))
        ax.text(off, -0.05, f"{run.t[i]:.2f} s\n{P:.1f} N", ha="center", va="top", fontsize=8)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_aspect("equal")
    ax.set_ylim(-0.1, 0.55)
    ax.set_xlabel(f"{'x' if plant.axis == 0 else 'y'} [m] (frames offset by {gap} m)")
    ax.set_ylabel("z [m]")
    m = run.metrics
    ax.set_title(f"{plant.scenario} / {run.controller_name}: push {plant.nominal_push_N:g} N at '{plant.push_site}' "
                 f"({'survived' if m.get('survived') else 'fell'}); blue: CoM and its floor projection, red: CoP",
                 fontsize=9)
    return plots.save(fig, path, 110)


def plot_timeseries(run: Run, plant, path: Path, tilt_limit_deg: float) -> Path:
    """Push [N], foot tilt [deg], CoP along the balance axis [m] (with the sole edges), joint angles [deg]."""
    system, t, lg = run.system, run.t, run.log
    fig, axs = plots.figure((9, 9), 4, 1, sharex=True)
    axs[0].plot(t, lg["push_N"], color="tab:orange")
    plots.label(axs[0], ylabel="push [N]")
    axs[1].plot(t, lg["foot_tilt_deg"], color="tab:red")
    axs[1].axhline(tilt_limit_deg, color="0.4", ls="--", lw=0.8, label=f"{tilt_limit_deg} deg (fell)")
    axs[1].set_yscale("symlog", linthresh=0.05)
    plots.label(axs[1], ylabel="foot tilt [deg]", legend=7)
    ax = axs[2]
    ax.plot(t, lg["cop_axis_m"], label="CoP (MuJoCo contacts)", color="tab:red")
    if "com_u_m" in lg:
        s = plant.sign
        ax.plot(t, s * lg["com_u_m"], label="CoM (projection)", color="tab:blue")
        ax.plot(t, s * lg["com_u_ref_m"], label="CoM lean reference", color="tab:blue", ls=":")
    half = plant.half
    for e in (-half, half):
        ax.axhline(e, color="0.3", lw=0.8)
    if plant.liftleg:
        ax.axhline(0.078 + half, color="0.6", lw=0.8, ls="--")
        ax.axhline(0.078 - half, color="0.6", lw=0.8, ls="--", label="left sole edges")
        ss = lg.get("single_support")
        if ss is not None:
            for a in axs:
                a.fill_between(t, 0, 1, where=np.asarray(ss) > 0.5, color="tab:green", alpha=0.08,
                               transform=a.get_xaxis_transform(), label=None)
    plots.label(ax, ylabel=f"{'x' if plant.axis == 0 else 'y'} from sole centre [m]", legend=7, ncol=2)
    q = np.degrees(np.array([system.joint_positions(qq)[system.actuated] for qq in lg["q"]]))
    for j, n in enumerate(system.actuator_names):
        axs[3].plot(t, q[:, j], label=n)
    plots.label(axs[3], "time [s]", "joint angle [deg]", legend=7)
    m = run.metrics
    fig.suptitle(f"{plant.scenario} / {run.controller_name}: push {plant.nominal_push_N:g} N — "
                 f"{'survived' if m.get('survived') else 'fell'}, tilt max {m.get('foot_tilt_max_deg', float('nan')):.3f} deg"
                 + (" (shaded: single support)" if plant.liftleg else ""), fontsize=10)
    return plots.save(fig, path, 110)
