"""S5 (sims/endlink.py) from a run's log: the metrics, the links' clearance, Fig.-10-like stick-figure snapshots."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from rnsqp.sim import plots
from rnsqp.sim.record import Run, sibling_runs
from rnsqp.system import System


def arm_points(system: System, q: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """(x, z) of the frames ``names`` (shoulder to hand) at q."""
    d = system.dynamics(q, np.zeros(system.nv))
    return np.array([d.frame_placement(nm).translation[[0, 2]] for nm in names])


def segment_clearance(a: np.ndarray, b: np.ndarray, c: np.ndarray, radius: float) -> float:
    """Distance [m] from the segment a-b (x, z) to the disk of the given radius about c (negative: it crosses)."""
    ab = b - a
    s = float(np.clip((c - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(a + s * ab - c)) - radius


def metrics(run: Run, system: System, t_still: float) -> dict:
    """S5's metrics from the logger's signals (docs/systems/S5-endlink.md); ``t_still`` [s]: from then on the hand
    is at rest on the path's end, what still moves is self-motion."""
    lg = run.log
    act, pas = list(system.actuated), list(system.unactuated)
    err = np.linalg.norm(lg["hand_pos"] - lg["hand_ref"], axis=1)
    ferr = lg["normal_force"] - lg["normal_force_ref"]
    qd = np.array([system.joint_positions(q) for q in lg["q"]])
    dq = qd - qd[0]
    m = {
        "path_error_rms_mm": 1e3 * float(np.sqrt(np.mean(err**2))),
        "path_error_max_mm": 1e3 * float(np.max(err)),
        "force_error_rms_N": float(np.sqrt(np.mean(ferr**2))),
        "force_error_max_N": float(np.max(np.abs(ferr))),
        "joint_speed_peak_rad_s": float(np.max(np.abs(lg["v"][:, act]))),
        "joint_excursion_max_rad": float(np.max(np.abs(dq[:, act]))),
        "passive_speed_peak_rad_s": float(np.max(np.abs(lg["v"][:, pas]))),
        "passive_excursion_max_rad": float(np.max(np.abs(dq[:, pas]))),
        "tau_peak_Nm": float(np.max(np.abs(lg["tau"]))),
        "reach_max": float(np.max(lg["p4_reach"])),
        "jacobian_sigma_min_m": float(np.min(lg["jacobian_sigma_min"])),
        "endlink_tilt_max_deg": float(np.max(lg["endlink_tilt_deg"])),
        "contact_lost_ticks": int(np.sum((lg["normal_force"] <= 0.0) & (lg["normal_force_ref"] > 0.0))),
        "link_clearance_min_mm": float(np.min(lg["link_clearance_mm"])),
        "a1_excursion_rad": float(np.max(np.abs(dq[:, act[0]]))),
    }
    after = run.t >= t_still
    m["joint_speed_after_path_rad_s"] = float(np.max(np.abs(lg["v"][after][:, act]))) if np.any(after) else None
    if "eq38_vs_eom_Nm" in lg:
        m["eq38_vs_eom_max_Nm"] = float(np.nanmax(lg["eq38_vs_eom_Nm"]))
    if "Lambda_cond" in lg:
        m["Lambda_cond_max"] = float(np.nanmax(lg["Lambda_cond"]))
    return m


def plot_snapshots(runs: list, path: Path, spec, system: System, ref, window: tuple[float, float],
                   names: Sequence[str], sphere_radius: float, times: int = 7) -> Path:
    """Fig.-10-like snapshots: the arm's stick figure (frames ``names``) at several times of ``window`` [s],
    one panel per run (a :class:`Run` or a :class:`SavedRun` with ``t``, ``q``, ``hand_pos``), round the
    cylinder of ``spec`` (``center`` (x, z), ``radius`` [m]).

    Blue arrows: the wanted hand velocity (direction) at the reference point of ``ref``; red: the wanted
    force the hand presses on the surface (direction), at the contact of the hand sphere (``sphere_radius``).
    """
    from matplotlib import cm
    from matplotlib.patches import Circle

    pts_all = [arm_points(system, r.log["q"][j], names) for r in runs for j in (0, len(r.t) - 1)]
    lo = np.min([p.min(axis=0) for p in pts_all] + [np.asarray(spec.center) - spec.radius, np.zeros(2)], axis=0) - 0.05
    hi = np.max([p.max(axis=0) for p in pts_all] + [np.asarray(spec.center) + spec.radius], axis=0) + 0.05
    width = 4.6
    height = max(2.5, width * (hi[1] - lo[1]) / (hi[0] - lo[0])) + 1.6
    fig, axs = plots.figure((width * len(runs), height), 1, len(runs), squeeze=False)
    c = np.asarray(spec.center, float)
    pr = np.array([ref.sample(t)[0][[0, 2]] for t in np.linspace(window[0], window[1], 100)])
    for k, r in enumerate(runs):
        ax = axs[0, k]
        ax.add_patch(Circle(tuple(c), spec.radius, facecolor="0.85", edgecolor="0.4", zorder=0, label="surface"))
        ax.plot(pr[:, 0], pr[:, 1], "k--", lw=0.8, label="hand reference")
        ax.plot(r.log["hand_pos"][:, 0], r.log["hand_pos"][:, 2], color="tab:green", lw=1.0, label="hand (MuJoCo)")
        for i, t in enumerate(np.linspace(window[0], min(r.t[-1], window[1]), times)):
            j = int(np.argmin(np.abs(r.t - t)))
            pts = arm_points(system, r.log["q"][j], names)
            ax.plot(pts[:, 0], pts[:, 1], "-o", color=cm.viridis(i / max(times - 1, 1)), ms=3, lw=2,
                    label=f"t = {r.t[j]:.2f} s")
            p, v, _ = ref.sample(r.t[j])
            if np.linalg.norm(v) > 1e-6:
                d = 0.04 * v[[0, 2]] / np.linalg.norm(v)
                ax.arrow(p[0], p[2], d[0], d[1], color="tab:blue", width=0.0015, head_width=0.008, zorder=5)
            n = (pts[-1] - c) / np.linalg.norm(pts[-1] - c)
            q0 = pts[-1] - sphere_radius * n
            ax.arrow(q0[0], q0[1], -0.025 * n[0], -0.025 * n[1], color="tab:red", width=0.0015, head_width=0.008, zorder=5)
        ax.plot([0], [0], "ks", ms=7, label="shoulder (fixed base)")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        plots.label(ax, "x [m]", "z [m]")
        m = r.metrics
        ax.set_title(f"{m.get('scenario')} / {r.controller_name}: joint speed peak {m.get('joint_speed_peak_rad_s', float('nan')):.2f} "
                     f"rad/s,\nexcursion {m.get('joint_excursion_max_rad', float('nan')):.2f} rad, "
                     f"shoulder a1 moved {m.get('a1_excursion_rad', float('nan')):.3f} rad", fontsize=8)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=6, fontsize=6)
    return plots.save(fig, path, 120)


def write_figures(run: Run, out: Path, draw: Callable[[list, Path], Path]) -> list[Path]:
    """snapshots.png of this run, and fig10.png (qp beside osf) when the sibling run's folder exists;
    ``draw(runs, path)`` draws one figure (:func:`plot_snapshots` with the scenario's geometry).

    ``rnsqp run NAME --controller C`` writes to out/NAME-C; with out/NAME-qp and out/NAME-osf both present
    the comparison of Fig. 10 is drawn into each of them.
    """
    out = Path(out)
    paths = [draw([run], out / "snapshots.png")]
    scenario = run.metrics.get("scenario")
    if run.controller_name in ("qp", "osf") and out.name == f"{scenario}-{run.controller_name}":
        other = "osf" if run.controller_name == "qp" else "qp"
        sib = sibling_runs(out, scenario, [other], ("t", "q", "hand_pos")).get(other)
        if sib is not None and sib.metrics.get("duration_s") == run.metrics.get("duration_s"):
            pair = [run, sib] if run.controller_name == "qp" else [sib, run]
            for folder in (out, out.parent / f"{scenario}-{other}"):
                paths.append(draw(pair, folder / "fig10.png"))
    return paths
