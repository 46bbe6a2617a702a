"""The record of a run: :class:`Run` (tick log and metrics) with save, load and plot; runs read back from disk.

A saved run is a folder holding ``log.npz`` (every logged signal, compressed) and ``metrics.json`` (NaN and
inf as null). :func:`read_run` reads one back without a robot (:class:`SavedRun`), :func:`sibling_runs` the
runs of the other controllers of a scenario saved beside one (``rnsqp run``'s layout,
``PARENT/<scenario>-<controller>/``). Units: SI; log times in s.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..system import System

__all__ = ["Run", "SavedRun", "json_safe", "read_run", "sibling_runs"]


_UNITS = {
    "qpos": "qpos [rad | m | quat]",
    "qvel": "qvel [rad/s | m/s]",
    "q": "q [rad | m | quat]",
    "v": "v [rad/s | m/s]",
    "tau": "τ [N·m | N]",
    "ctrl": "ctrl [actuator units]",
    "ddq": "q̈ [rad/s² | m/s²]",
    "qacc": "qacc [rad/s² | m/s²]",
    "closed_form_ddq": "q̈ [rad/s² | m/s²]",
    "timing": "wall time [µs]",
    "closed_form_diff": "relative |q̈_QP − q̈_CF| / |q̈_CF| of the tick [–]",
    "residual": "residual norm [task units]",
    "n_binding": "binding constraints [count]",
    "infeasible": "infeasible [0/1]",
    "unplanned_limit": "unplanned joint-limit force [0/1]",
    "unplanned_contact": "unplanned contact [0/1]",
    "n_saturated": "saturated actuators [count]",
    "fallback": "fallback [0/1]",
    "disturbance": "wrench [N | N·m]",
}


PLOT_BINS = 2000  # a signal plot keeps each bin's min and max: <= 4000 points a line, ~4 per pixel at 110 dpi


def envelope_indices(y: np.ndarray, bins: int) -> np.ndarray:
    """Indices (sorted) of ``y`` that keep its envelope: the first and last sample and, in each of ``bins`` equal
    bins (the remainder in a last one), where it is smallest and largest (NaN ignored). All indices if ``y`` has
    at most ``2 bins`` samples. A plot of these looks like the plot of all at a few points per pixel, and never
    loses a peak."""
    y = np.asarray(y, dtype=float)
    n = len(y)
    if n <= 2 * bins:
        return np.arange(n)
    k = n // bins
    m = k * bins
    lo = np.where(np.isnan(y), np.inf, y)
    hi = np.where(np.isnan(y), -np.inf, y)
    start = np.arange(0, m, k)
    keep = [np.array([0, n - 1]), start + np.argmin(lo[:m].reshape(bins, k), axis=1),
            start + np.argmax(hi[:m].reshape(bins, k), axis=1)]
    if m < n:
        keep += [np.array([m + int(np.argmin(lo[m:])), m + int(np.argmax(hi[m:]))])]
    return np.unique(np.concatenate(keep))


def json_safe(x: Any) -> Any:
    """JSON-safe copy: numpy scalars/arrays to Python, NaN and ±inf to None."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, Path):
        return str(x)
    return x


@dataclass
class Run:
    """The result of :func:`simulate`: the tick log (one row per logged controller tick) and metrics.

    ``log`` keys: ``t`` (s), ``qpos``, ``qvel``, ``qacc`` (MuJoCo; qacc is MuJoCo's acceleration under the
    tick's command), ``q``, ``v`` (Pinocchio), ``ctrl``, ``tau``, ``ddq`` (planned),
    ``solve_time_s``, ``tick_time_s``, ``infeasible``, ``nan``, ``closed_form_diff`` (NaN when None),
    ``closed_form_ddq`` (if ever given), ``residual/<task>``, ``n_binding``, ``unplanned_limit`` and
    ``unplanned_contact`` (a MuJoCo joint-limit force, or a contact the controller did not plan, acted
    during the tick's physics steps; :mod:`rnsqp.sim.probes`), ``n_saturated`` (actuators clipped to their
    motor limits), ``fallback`` (the tick used a fallback: ``Command.fallback``), ``disturbance/<body>``
    ([f; m] at the CoM, world axes), and the ``on_tick`` extras. Values missing on a tick are NaN.
    """

    system: System
    controller_name: str
    t: np.ndarray
    log: dict[str, np.ndarray]
    metrics: dict

    def ddq_mujoco(self, rows: np.ndarray | None = None) -> np.ndarray:
        """MuJoCo's acceleration at each logged tick in Pinocchio coordinates (compare with ``log["ddq"]``).

        Converted after the run through the bridge (the one owner of conversions); the conversion costs
        ~0.1 ms a row for a free-floating model, too much to pay inside the loop.
        ``rows``: a boolean mask of the logged ticks to convert (the others stay NaN); default all.
        """
        q, v, qacc = self.log["q"], self.log["v"], self.log["qacc"]
        out = np.full(qacc.shape, np.nan)
        for i in (range(len(out)) if rows is None else np.flatnonzero(rows)):
            if np.all(np.isfinite(q[i])) and np.all(np.isfinite(v[i])) and np.all(np.isfinite(qacc[i])):
                out[i] = self.system.bridge.a_from_qacc(q[i], v[i], qacc[i])
        return out

    def save(self, out_dir: str | Path) -> None:
        """Write ``out_dir/log.npz`` (compressed) and ``out_dir/metrics.json`` (NaN and inf as null)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out / "log.npz", **self.log)
        text = json.dumps(json_safe(self.metrics), indent=2, allow_nan=False)
        (out / "metrics.json").write_text(text + "\n")

    @classmethod
    def load(cls, folder: str | Path, system: System) -> "Run":
        """The run :meth:`save` wrote to ``folder``, for ``system`` (the robot it ran; its sizes are checked).

        Metrics come back as JSON holds them (NaN and inf as None); the log is read into memory."""
        saved = read_run(folder)
        if saved is None:
            raise FileNotFoundError(f"{folder}: no saved run (log.npz and metrics.json) in it")
        q = saved.log.get("q")
        if q is not None and q.ndim == 2 and q.shape[1] != system.nq:
            raise ValueError(f"{folder}: the saved q has {q.shape[1]} columns, robot {system.name!r} has nq = {system.nq}")
        return cls(system=system, controller_name=saved.controller_name, t=saved.t, log=saved.log, metrics=saved.metrics)

    # -- plots --
    def _groups(self, signals: list[str] | None) -> dict[str, list[str]]:
        skip = {"t", "nan"}
        keys = [k for k in self.log if k not in skip]
        if signals is None:  # default: the Pinocchio-side signals, nothing duplicated, nothing empty
            dup = {"qpos", "qvel", "ctrl", "qacc", "plan_sent"}
            keys = [k for k in keys if k not in dup and np.any(np.isfinite(np.asarray(self.log[k], dtype=float)))
                    and not (k in ("infeasible", "n_binding") and not np.any(np.asarray(self.log[k], dtype=float) > 0))]
        if signals is not None:
            wanted = []
            for s in signals:
                match = [k for k in keys if k == s or k.startswith(s + "/")]
                if not match and s not in ("timing",):
                    raise KeyError(f"no logged signal {s!r} (have: {', '.join(keys)})")
                wanted += match if s != "timing" else ["solve_time_s", "tick_time_s"]
            keys = list(dict.fromkeys(wanted))
        groups: dict[str, list[str]] = {}
        for k in keys:
            if k in ("solve_time_s", "tick_time_s"):
                g = "timing"
            elif "/" in k:
                g = k.split("/", 1)[0]
            else:
                g = k
            groups.setdefault(g, []).append(k)
        return groups

    def _labels(self, key: str, width: int) -> list[str]:
        s = self.system
        if key in ("tau", "ctrl") and width == s.nu:
            return list(s.actuator_names)
        if key in ("v", "qvel", "qacc", "ddq", "closed_form_ddq") and width == s.nv:
            out = [""] * s.nv
            for name, sl in s.dof_slices.items():
                for i in range(sl.start, sl.stop):
                    out[i] = name if sl.stop - sl.start == 1 else f"{name}[{i - sl.start}]"
            return out
        if key in ("q", "qpos") and width == s.nq:
            out = []
            for name, sl in s.dof_slices.items():
                n = 7 if sl.stop - sl.start == 6 else 1
                out += [name] if n == 1 else [f"{name}[{i}]" for i in range(n)]
            return out if len(out) == width else [f"{key}[{i}]" for i in range(width)]
        if key.startswith("disturbance/") and width == 6:
            return ["fx", "fy", "fz", "mx", "my", "mz"]
        return [key] if width == 1 else [f"{key}[{i}]" for i in range(width)]

    def plot(self, out_dir: str | Path, signals: list[str] | None = None) -> list[Path]:
        """Time-series PNGs, one figure per signal group (``q``, ``v``, ``tau``, ``residual``, ``timing``...).

        ``signals`` picks log keys or group prefixes (e.g. ``["q", "residual", "timing"]``); default: every
        signal but the MuJoCo-coordinate duplicates (qpos, qvel, qacc, ctrl), all-NaN ones, and
        ``infeasible``/``n_binding`` when always zero.
        Uses matplotlib's Agg canvas directly (no pyplot, no display). Returns the written paths.
        """
        from matplotlib.figure import Figure  # lazy: plotting is optional for a run

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        robot = self.system.name
        scen = self.metrics.get("scenario")
        head = f"{scen} — " if scen else ""
        for group, keys in self._groups(signals).items():
            fig = Figure(figsize=(9, 4.5), layout="constrained")
            ax = fig.add_subplot()
            nlines = 0
            for k in keys:
                y = np.asarray(self.log[k], dtype=float)
                if y.ndim == 1:
                    y = y[:, None]
                y = y.reshape(len(self.t), -1)
                if group == "timing":
                    y = y * 1e6
                labels = self._labels(k, y.shape[1]) if len(keys) == 1 else (
                    [k.split("/", 1)[-1]] if y.shape[1] == 1 else [f"{k.split('/', 1)[-1]}[{i}]" for i in range(y.shape[1])])
                for i in range(y.shape[1]):
                    keep = envelope_indices(y[:, i], PLOT_BINS)  # a long run's plot costs what a short one's does
                    ax.plot(self.t[keep], y[keep, i], lw=1.0, label=labels[i])
                    nlines += 1
            if group in ("residual", "closed_form_diff", "timing"):
                vals = np.concatenate([np.ravel(np.asarray(self.log[k], dtype=float)) for k in keys])
                if np.any(vals[np.isfinite(vals)] > 0):
                    ax.set_yscale("log")
            ax.set_xlabel("time [s]")
            ax.set_ylabel(_UNITS.get(group, f"{group} [as logged]"))
            ax.set_title(f"{head}{robot} / {self.controller_name}: {group}")
            ax.grid(True, alpha=0.3)
            if 1 < nlines <= 16:
                ax.legend(fontsize=7, ncol=2 if nlines > 8 else 1, loc="best")
            path = out / f"{group.replace('/', '_')}.png"
            fig.savefig(path, dpi=110)
            paths.append(path)
        return paths

    def __repr__(self) -> str:
        m = self.metrics
        return (f"Run({self.system.name!r}, {self.controller_name!r}, {m.get('duration_s', 0):.3f} s, "
                f"ticks={m.get('ticks')}, nan_ticks={m.get('nan_ticks')}, infeasible_ticks={m.get('infeasible_ticks')})")


@dataclass
class SavedRun:
    """A run read back from its folder without a robot: ``t`` [s], ``log`` (arrays in memory), ``metrics``."""

    folder: Path
    t: np.ndarray
    log: dict[str, np.ndarray]
    metrics: dict

    @property
    def controller_name(self) -> str:
        """The controller recorded in the metrics, else the folder's name."""
        return self.metrics.get("controller", self.folder.name)


def read_run(folder: str | Path, keys: Iterable[str] | None = None) -> SavedRun | None:
    """The run saved in ``folder`` (:meth:`Run.save`'s ``log.npz`` and ``metrics.json``), or None if either
    file is missing, or if ``keys`` (log signals to read; default all) names one the log does not hold."""
    folder = Path(folder)
    if not (folder / "log.npz").is_file() or not (folder / "metrics.json").is_file():
        return None
    with np.load(folder / "log.npz") as z:
        names = z.files if keys is None else list(keys)
        if not set(names) <= set(z.files):
            return None
        log = {k: z[k] for k in names}
    metrics = json.loads((folder / "metrics.json").read_text())
    return SavedRun(folder, log["t"] if "t" in log else np.zeros(0), log, metrics)


def sibling_runs(out: str | Path, scenario: str, controllers: Iterable[str],
                 keys: Iterable[str] | None = None) -> dict[str, SavedRun]:
    """The runs of ``scenario`` saved beside the folder ``out`` (``out.parent/<scenario>-<controller>/``), by
    controller in the order of ``controllers``, those that exist (:func:`read_run`, with ``keys``)."""
    parent = Path(out).parent
    found = {}
    for c in controllers:
        saved = read_run(parent / f"{scenario}-{c}", keys)
        if saved is not None:
            found[c] = saved
    return found
