"""Closed-loop MuJoCo runner: a controller drives the physics, MuJoCo judges (DESIGN "MuJoCo is the judge").

The loop, at each controller tick k (every ``n = 1 / (rate_hz * dt)`` physics steps, dt the model's timestep):

1. read the state from MuJoCo only: ``state = system.state_from_mujoco(data)``;
2. ``command = controller.step(state)`` (wall time measured: ``tick_time_s``);
3. ``data.ctrl = system.torque_to_ctrl(command.tau)``, held for the ``n`` physics steps (zero-order hold);
4. ``mj_forward`` at the tick's state with the new ctrl and the disturbances at time t (on logged ticks
   and whenever ``on_tick`` is given): MuJoCo's own acceleration under the command is logged as
   ``qacc`` (MuJoCo coordinates; :meth:`Run.ddq_mujoco` converts it for comparison with the planned
   ``ddq``), and ``on_tick(t, state, command, data)`` sees a consistent ``data``;
5. ``n`` calls of ``mj_step``; disturbances are re-evaluated before every physics step.

The controller is duck-typed (anything with ``.step(state) -> command`` and optionally ``.system`` and
``.reset()``). The command needs ``tau`` (actuator order, N·m); ``ddq``, ``residuals``, ``binding``,
``infeasible``, ``solve_time_s``, ``closed_form_ddq``, ``closed_form_diff`` and ``closed_form_abs_diff`` are
read when present (``qp_vs_closed_form_max``: see :func:`simulate`).

NaN handling: a tick whose MuJoCo state is not finite (or after which MuJoCo reported a bad qpos/qvel/qacc,
whereupon it silently resets the data, or a bad ctrl, which it silently zeroes), or whose command has a non-finite ``tau`` or ``ddq``, is a
*nan tick*. A non-finite torque is never sent: the previous ctrl is held. With ``stop_on_nan`` the run
stops at the first nan tick (logged, counted in the metrics); nothing raises.

The module also holds the metric helpers the scenarios share: :func:`base_attitude_deg`,
:func:`settling_time`, :func:`decay_amplitude`. Units: SI; times in s, tick costs in µs in the metrics.
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import mujoco
import numpy as np

from .probe import ConstraintProbe
from .system import State, System

__all__ = [
    "CORE_METRICS",
    "Disturbance",
    "Run",
    "base_attitude_deg",
    "decay_amplitude",
    "settling_time",
    "simulate",
]

CORE_METRICS = (
    "scenario",
    "robot",
    "controller",
    "duration_s",
    "ticks",
    "tick_us_median",
    "tick_us_p99",
    "qp_vs_closed_form_max",
    "nan_ticks",
    "infeasible_ticks",
    "unplanned_limit_ticks",
    "unplanned_contact_ticks",
    "saturated_ticks",
    "fallback_ticks",
)

_MAX_DT = 1e-3  # s: "torque actuators, 1 kHz or faster"
_BAD_STATE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,  # MuJoCo zeroes a ctrl beyond 1e10: the command was not applied
)


# ---- disturbances ------------------------------------------------------------------------------
@dataclass
class Disturbance:
    """An external wrench on a body, in world axes, active during ``[t0, t1)`` (simulation time, s).

    ``force`` [N] and ``torque`` [N·m] are 3-vectors, or ``force`` is a callable ``t -> (force, torque)``
    evaluated at the absolute simulation time (``torque`` is then ignored). Without ``point`` the force
    acts at the body's centre of mass (MuJoCo's ``xfrc_applied`` convention). With ``point`` (a
    world-axes offset of the application point from the body's origin, m) the runner adds the moment
    ``r x f`` with ``r = x_body + point - x_com``, so the wrench is that of the force applied at that point.
    """

    body: str
    force: np.ndarray | Callable[[float], tuple[np.ndarray, np.ndarray]]
    torque: np.ndarray = field(default_factory=lambda: np.zeros(3))
    t0: float = 0.0
    t1: float = math.inf
    point: np.ndarray | None = None

    def active(self, t: float) -> bool:
        return self.t0 <= t < self.t1

    def wrench(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(force, torque) at time t, world axes (zero outside ``[t0, t1)``), before the point moment."""
        if not self.active(t):
            return np.zeros(3), np.zeros(3)
        if callable(self.force):
            f, m = self.force(t)
        else:
            f, m = self.force, self.torque
        f = np.asarray(f, dtype=float).reshape(3)
        m = np.zeros(3) if m is None else np.asarray(m, dtype=float).reshape(3)
        return f, m


class _Disturber:
    """Writes the active disturbances into ``data.xfrc_applied`` (only the rows of their bodies)."""

    def __init__(self, system: System, disturbances: Iterable[Disturbance]):
        self.items: list[tuple[int, Disturbance]] = []
        m = system.mj_model
        for d in disturbances:
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, d.body)
            if bid < 0:
                bodies = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody)]
                raise KeyError(f"disturbance on body {d.body!r}: robot {system.name!r} has no such body "
                               f"(bodies: {', '.join(b for b in bodies if b)})")
            if d.point is not None and np.shape(d.point) != (3,):
                raise ValueError(f"disturbance on body {d.body!r}: point must be a 3-vector, got shape {np.shape(d.point)}")
            if not callable(d.force) and np.shape(d.force) != (3,):
                raise ValueError(f"disturbance on body {d.body!r}: force must be a 3-vector or a callable")
            self.items.append((bid, d))
        self.bodies = sorted({bid for bid, _ in self.items})
        self.needs_kinematics = any(d.point is not None for _, d in self.items)
        self.names = {bid: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, bid) for bid in self.bodies}

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData, t: float) -> dict[int, np.ndarray]:
        """Set the xfrc rows of the disturbed bodies for time t; returns body id -> wrench [f; m] at the CoM."""
        if not self.items:
            return {}
        if self.needs_kinematics and any(d.point is not None and d.active(t) for _, d in self.items):
            mujoco.mj_kinematics(model, data)  # xpos/xipos at the current qpos (mj_step leaves them one step old)
        out = {bid: np.zeros(6) for bid in self.bodies}
        for bid, d in self.items:
            f, m = d.wrench(t)
            if d.point is not None and d.active(t):
                r = data.xpos[bid] + np.asarray(d.point, dtype=float) - data.xipos[bid]
                m = m + np.cross(r, f)
            out[bid][:3] += f
            out[bid][3:] += m
        for bid, w in out.items():
            data.xfrc_applied[bid] = w
        return out


# ---- the run -----------------------------------------------------------------------------------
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


def _json_clean(x: Any) -> Any:
    """JSON-safe copy: numpy scalars/arrays to Python, NaN and ±inf to None."""
    if isinstance(x, dict):
        return {str(k): _json_clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_clean(x.tolist())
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
    during the tick's physics steps; :mod:`rnsqp.probe`), ``n_saturated`` (actuators clipped to their
    motor limits), ``fallback`` (the tick used a fallback: ``Command.fallback``), ``disturbance/<body>``
    ([f; m] at the CoM, world axes), and the ``on_tick`` extras. Values missing on a tick are NaN.
    """

    system: System
    controller_name: str
    t: np.ndarray
    log: dict[str, np.ndarray]
    metrics: dict

    def ddq_mujoco(self) -> np.ndarray:
        """MuJoCo's acceleration at each logged tick in Pinocchio coordinates (compare with ``log["ddq"]``).

        Converted after the run through the bridge (the one owner of conversions); the conversion costs
        ~0.1 ms a row for a free-floating model, too much to pay inside the loop.
        """
        q, v, qacc = self.log["q"], self.log["v"], self.log["qacc"]
        out = np.full(qacc.shape, np.nan)
        for i in range(len(out)):
            if np.all(np.isfinite(q[i])) and np.all(np.isfinite(v[i])) and np.all(np.isfinite(qacc[i])):
                out[i] = self.system.bridge.a_from_qacc(q[i], v[i], qacc[i])
        return out

    def save(self, out_dir: str | Path) -> None:
        """Write ``out_dir/log.npz`` (compressed) and ``out_dir/metrics.json`` (NaN and inf as null)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out / "log.npz", **self.log)
        text = json.dumps(_json_clean(self.metrics), indent=2, allow_nan=False)
        (out / "metrics.json").write_text(text + "\n")

    # -- plots --
    def _groups(self, signals: list[str] | None) -> dict[str, list[str]]:
        skip = {"t", "nan"}
        keys = [k for k in self.log if k not in skip]
        if signals is None:  # default: the Pinocchio-side signals, nothing duplicated, nothing empty
            dup = {"qpos", "qvel", "ctrl", "qacc"}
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
                    ax.plot(self.t, y[:, i], lw=1.0, label=labels[i])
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


class _Log:
    """Column store: each key a list of rows; keys that appear late are back-filled with NaN."""

    def __init__(self):
        self.cols: dict[str, list] = {}
        self.n = 0

    def add(self, row: dict[str, Any]) -> None:
        for k, v in row.items():
            v = np.array(v, dtype=bool if isinstance(v, (bool, np.bool_)) else float)
            col = self.cols.get(k)
            if col is None:
                fill = np.full(v.shape, np.nan) if v.dtype != bool else np.zeros(v.shape, dtype=bool)
                col = self.cols[k] = [fill] * self.n
            col.append(v)
        self.n += 1
        for k, col in self.cols.items():
            if len(col) < self.n:  # missing on this row
                ref = col[-1]
                col.append(np.zeros(ref.shape, dtype=bool) if ref.dtype == bool else np.full(ref.shape, np.nan))

    def arrays(self) -> dict[str, np.ndarray]:
        out = {}
        for k, col in self.cols.items():
            try:
                out[k] = np.stack(col) if col else np.zeros(0)
            except ValueError as exc:
                raise ValueError(f"logged signal {k!r} changes shape between ticks") from exc
        return out


class _DiskLog:
    """The tick log streamed to disk: rows are gathered in a :class:`_Log` of ``chunk`` rows, then each
    column is appended to its own raw file, so the process holds at most one chunk whatever the run's
    length. :meth:`arrays` returns copy-on-write memory maps of the files (read lazily by the OS, never
    written back); the files are unlinked as soon as they are mapped, so nothing is left on disk.
    Same semantics as :class:`_Log`: a key that appears late is back-filled with NaN (False for flags),
    a key missing on a row gets NaN, a key whose shape changes raises naming it.
    """

    def __init__(self, chunk: int = 256, directory: str | Path | None = None):
        self.chunk = chunk
        self.dir = Path(tempfile.mkdtemp(prefix="rnsqp-log-", dir=directory))
        self.buf = _Log()
        self.n = 0  # rows on disk
        self.cols: dict[str, tuple[Any, tuple[int, ...], np.dtype]] = {}  # key -> (file, row shape, dtype)

    def add(self, row: dict[str, Any]) -> None:
        self.buf.add(row)
        if self.buf.n >= self.chunk:
            self._flush()

    def _flush(self) -> None:
        rows = self.buf.n
        if not rows:
            return
        block = self.buf.arrays()
        for k, a in block.items():
            entry = self.cols.get(k)
            if entry is None:
                f = open(self.dir / f"{len(self.cols)}.bin", "wb")
                entry = self.cols[k] = (f, a.shape[1:], a.dtype)
                if self.n:  # a key first seen after earlier chunks: back-fill them on disk
                    fill = np.zeros((self.n, *a.shape[1:]), dtype=bool) if a.dtype == bool else np.full((self.n, *a.shape[1:]), np.nan)
                    f.write(fill.tobytes())
            f, shape, dtype = entry
            if a.shape[1:] != shape:
                raise ValueError(f"logged signal {k!r} changes shape between ticks")
            f.write(np.ascontiguousarray(a, dtype=dtype).tobytes())
        for k, (f, shape, dtype) in self.cols.items():
            if k not in block:  # a key absent for a whole chunk
                fill = np.zeros((rows, *shape), dtype=bool) if dtype == bool else np.full((rows, *shape), np.nan)
                f.write(fill.tobytes())
        self.n += rows
        self.buf = _Log()

    def arrays(self) -> dict[str, np.ndarray]:
        self._flush()
        out: dict[str, np.ndarray] = {}
        for k, (f, shape, dtype) in self.cols.items():
            f.close()
            if self.n and int(np.prod(shape, dtype=int)) > 0:
                out[k] = np.memmap(f.name, dtype=dtype, mode="c", shape=(self.n, *shape))
            else:  # mmap cannot map an empty file
                out[k] = np.zeros((self.n, *shape), dtype=dtype)
            Path(f.name).unlink()  # the mapping keeps the data; the disk space goes when it is released
        self.dir.rmdir()
        return out


class _Progress:
    def __init__(self, total: float, enabled: bool, width: int = 30):
        self.total, self.enabled, self.width = total, enabled, width
        self.last = -math.inf

    def update(self, t: float, tick_s: float, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self.last < 0.1:
            return
        self.last = now
        frac = min(max(t / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        done = int(round(self.width * frac))
        sys.stderr.write(f"\r[{'#' * done}{'.' * (self.width - done)}] {t:.2f}/{self.total:.2f} s  tick {tick_s * 1e6:.0f} us ")
        sys.stderr.flush()

    def close(self, t: float, tick_s: float) -> None:
        if self.enabled:
            self.update(t, tick_s, force=True)
            sys.stderr.write("\n")
            sys.stderr.flush()


def _fallback_kind(text: str) -> str:
    """A fallback text without its numbers and names in parentheses: one key per kind of fallback."""
    out, depth = [], 0
    for ch in text:
        depth += ch == "("
        if not depth and not ch.isdigit():
            out.append(ch)
        depth -= ch == ")" and depth > 0
    return "".join(out)


def _finite(x) -> bool:
    # one reduction instead of isfinite + all: a NaN or inf anywhere makes the sum non-finite (values
    # near 1e308 that overflow the sum count as non-finite too: no physical state is that large)
    return x is not None and math.isfinite(np.asarray(x, dtype=float).sum())


def _float_or_nan(x) -> float:
    return math.nan if x is None else float(x)


class _BadStateCounter:
    """Sum of MuJoCo's bad-state warning counters (the structs are live views; cached for speed)."""

    def __init__(self, data: mujoco.MjData):
        self.stats = [data.warning[int(w)] for w in _BAD_STATE_WARNINGS]

    def __call__(self) -> int:
        return sum(w.number for w in self.stats)


def simulate(
    system: System,
    controller,
    duration: float,
    rate_hz: float = 1000.0,
    state: State | None = None,
    disturbances: Iterable[Disturbance] = (),
    on_tick: Callable[[float, State, Any, mujoco.MjData], dict | None] | None = None,
    progress: bool = True,
    controller_name: str = "qp",
    log_every: int = 1,
    stop_on_nan: bool = True,
    log_store: str = "disk",
) -> Run:
    """Run ``controller`` in closed loop against MuJoCo for ``duration`` seconds of simulated time.

    Args:
        system: the robot; its ``mj_model`` is the physics (timestep at most 1 ms).
        controller: ``.step(state) -> command`` (see module doc); ``.reset()`` is called first if present.
        duration: simulated time [s]; the run makes ``ceil(duration * rate_hz)`` controller ticks.
        rate_hz: controller rate; must divide the physics rate (1/timestep) to within 1e-9.
        state: initial state (Pinocchio coordinates); default ``system.keyframe()``.
        disturbances: :class:`Disturbance` wrenches, evaluated before every physics step.
        on_tick: ``callable(t, state, command, data) -> dict`` of extra values to log (called every tick,
            after the command is applied and ``mj_forward`` has run; logged on logged ticks).
        progress: progress bar on stderr (refreshed at most 10 times a second).
        controller_name: recorded in ``metrics["controller"]``.
        log_every: log one tick in ``log_every`` (nan ticks are always logged); metrics use every tick.
        stop_on_nan: stop at the first nan tick (it is logged and counted); never raises for NaN.
        log_store: ``"disk"`` (default) streams the log to a temporary file per signal in chunks of 256
            rows and hands back memory maps, so a run's memory does not grow with its length (~6 KB a
            tick otherwise); ``"memory"`` keeps every row in memory (the same arrays).

    Returns:
        :class:`Run` with the log and the core metrics (:data:`CORE_METRICS`) plus ``rate_hz``,
        ``physics_dt_s``, ``steps_per_tick``, ``stopped_on_nan``, ``first_nan_t``, ``binding_ticks``
        (constraint name -> ticks it bound), ``unplanned_limit_joints`` and ``unplanned_contact_pairs``
        (name -> ticks), ``fallbacks`` (the first distinct ``Command.fallback`` texts with their first
        time and count) and ``wall_time_s``.

        ``qp_vs_closed_form_max`` (the certificate, one definition for every scenario): over the ticks
        where the command compared the QP with the closed form (``closed_form_diff`` not None: a law is
        given and nothing bound), ``max_k |q̈_QP,k − q̈_CF,k| / max_k |q̈_CF,k|`` (2-norms over the nv
        accelerations, Pinocchio coordinates). Normalised by the run's largest closed-form acceleration,
        not tick by tick: a resting tick (|q̈| ~ 1e-13) would otherwise report round-off as an O(1)
        disagreement. ``qp_vs_closed_form_abs_max`` [rad/s² | m/s²] and ``closed_form_ddq_norm_max`` are its
        numerator and denominator; all None when no tick was compared, NaN if a compared tick was NaN.
    """
    model = system.mj_model
    dt = float(model.opt.timestep)
    if dt > _MAX_DT * (1 + 1e-9):
        raise ValueError(f"robot {system.name!r}: physics timestep {dt * 1e3:g} ms is longer than 1 ms; "
                         "the judge runs at 1 kHz or faster")
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    ratio = 1.0 / (rate_hz * dt)
    steps = int(round(ratio))
    if steps < 1 or abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"controller rate {rate_hz:g} Hz does not divide the physics rate {1 / dt:g} Hz "
                         f"(ratio {ratio:.12g}); choose a rate 1/(k*dt)")
    if log_every < 1:
        raise ValueError(f"log_every must be >= 1, got {log_every}")
    if log_store not in ("disk", "memory"):
        raise ValueError(f"log_store must be 'disk' or 'memory', got {log_store!r}")
    csys = getattr(controller, "system", None)
    if csys is not None and (csys.nq, csys.nv, csys.nu) != (system.nq, system.nv, system.nu):
        raise ValueError(f"controller's system {getattr(csys, 'name', '?')!r} (nq={csys.nq}, nv={csys.nv}, nu={csys.nu}) "
                         f"does not match {system.name!r} (nq={system.nq}, nv={system.nv}, nu={system.nu})")

    disturber = _Disturber(system, disturbances)
    data = system.make_mujoco_data(state if state is not None else system.keyframe())
    t_start = float(data.time)
    n_ticks = max(0, math.ceil(duration * rate_hz - 1e-9))
    if hasattr(controller, "reset"):
        controller.reset()

    bar = _Progress(duration, progress)
    log = _DiskLog() if log_store == "disk" else _Log()
    tick_times = array("d")  # 8 bytes a tick: the median and p99 need them all
    cf_abs_max: float | None = None  # max over compared ticks of |q̈_QP − q̈_CF| (NaN propagates)
    cf_norm_max = 0.0  # max over compared ticks of |q̈_CF|: the run's scale of the closed form
    binding_ticks: dict[str, int] = {}
    nan_ticks = infeasible_ticks = 0
    probe = ConstraintProbe(model)
    planned_frames: tuple = ()
    limit_joints: dict[str, int] = {}
    contact_pairs: dict[str, int] = {}
    fallbacks: dict[str, dict] = {}
    limit_ticks = contact_ticks = saturated_ticks = fallback_ticks = 0
    first_nan_t = None
    stopped = False
    bad_count = _BadStateCounter(data)
    bad_seen = bad_count()
    t_prev = -math.inf
    nan_vec_v, nan_vec_u = np.full(system.nv, np.nan), np.full(system.nu, np.nan)
    wall0 = time.perf_counter()
    ticks_done = 0
    t_reached = float(data.time)  # latest simulated time; a MuJoCo autoreset sets data.time back to 0

    for k in range(n_ticks):
        t = float(data.time)
        qpos, qvel = data.qpos.copy(), data.qvel.copy()
        bad = bad_count()
        # MuJoCo's autoreset also sets time back to 0: a tick whose time went backwards is not physics
        state_ok = _finite(qpos) and _finite(qvel) and bad == bad_seen and t > t_prev
        bad_seen, t_prev = bad, t
        command = None
        tick_s = math.nan
        if state_ok:
            st = system.state_from_mujoco(data)
            w0 = time.perf_counter()
            command = controller.step(st)
            tick_s = time.perf_counter() - w0
            tick_times.append(tick_s)
        elif _finite(qpos) and _finite(qvel):  # MuJoCo flagged a bad state and reset the data
            st = system.state_from_mujoco(data)
        else:
            st = State(q=np.full(system.nq, np.nan), v=np.full(system.nv, np.nan), t=t)

        tau = np.asarray(getattr(command, "tau", nan_vec_u), dtype=float)
        ddq = getattr(command, "ddq", None)
        cmd_ok = command is not None and _finite(tau) and (ddq is None or _finite(ddq))
        ddq = nan_vec_v if ddq is None else np.asarray(ddq, dtype=float)
        if cmd_ok:
            data.ctrl[:] = system.torque_to_ctrl(tau)  # raises on a wrong shape: a contract violation
        is_nan = not (state_ok and cmd_ok)
        infeasible = bool(getattr(command, "infeasible", False))
        cfd = getattr(command, "closed_form_diff", None)
        if cfd is not None:
            d_abs, n_cf = _closed_form_gap(command)
            cf_norm_max = max(cf_norm_max, n_cf) if math.isfinite(n_cf) else math.nan
            # NaN propagates, as np.max over all ticks would
            if cf_abs_max is None or math.isnan(d_abs) or (not math.isnan(cf_abs_max) and d_abs > cf_abs_max):
                cf_abs_max = d_abs
        binding = list(getattr(command, "binding", None) or [])
        for b in binding:
            binding_ticks[b] = binding_ticks.get(b, 0) + 1
        nan_ticks += is_nan
        infeasible_ticks += infeasible
        saturated = list(getattr(command, "saturated", None) or [])
        fb = getattr(command, "fallback", None)
        saturated_ticks += bool(saturated)
        if fb:
            fallback_ticks += 1
            key = _fallback_kind(fb)
            if key in fallbacks:
                fallbacks[key]["ticks"] += 1
            elif len(fallbacks) < 20:
                fallbacks[key] = {"first_t": t, "ticks": 1, "text": fb}
        frames = tuple(getattr(controller, "contact_frames", ()) or ())
        if frames != planned_frames:
            probe.set_planned(frames)
            planned_frames = frames
        if is_nan and first_nan_t is None:
            first_nan_t = t if t > t_reached - 0.5 * dt * steps else t_reached

        wrenches = disturber.apply(model, data, t)
        extras = None
        logged = k % log_every == 0 or is_nan
        qacc = nan_vec_v
        if state_ok and (logged or on_tick is not None):
            mujoco.mj_forward(model, data)  # pure: recomputes derived quantities, leaves the state alone
            qacc = data.qacc.copy()  # MuJoCo's acceleration under this command (see Run.ddq_mujoco)
            if on_tick is not None and command is not None:
                extras = on_tick(t, st, command, data)

        if logged:
            row = {
                "t": t, "qpos": qpos, "qvel": qvel, "q": st.q, "v": st.v, "ctrl": data.ctrl.copy(),
                "tau": tau if tau.shape == (system.nu,) else nan_vec_u, "ddq": ddq if ddq.shape == (system.nv,) else nan_vec_v,
                "qacc": qacc,
                "solve_time_s": _float_or_nan(getattr(command, "solve_time_s", None)),
                "tick_time_s": tick_s, "infeasible": infeasible, "nan": is_nan,
                "closed_form_diff": math.nan if cfd is None else float(cfd),
                "n_binding": float(len(binding)) if command is not None else math.nan,
                "n_saturated": float(len(saturated)), "fallback": bool(fb),
            }
            cf_ddq = getattr(command, "closed_form_ddq", None)
            if cf_ddq is not None:
                row["closed_form_ddq"] = cf_ddq
            for name, r in (getattr(command, "residuals", None) or {}).items():
                row[f"residual/{name}"] = _float_or_nan(r)
            for bid, w in wrenches.items():
                row[f"disturbance/{disturber.names[bid]}"] = w
            for name, val in (extras or {}).items():
                if name in row:
                    raise ValueError(f"on_tick extra {name!r} collides with a core log key")
                row[name] = val
            pending = row  # added after the physics steps, with what the probe saw during them
        ticks_done += 1
        if is_nan and stop_on_nan:
            if logged:
                log.add(pending)
            stopped = True
            break

        lim_now: set[str] = set()
        con_now: set[str] = set()
        for s in range(steps):
            if s:
                disturber.apply(model, data, float(data.time))
            mujoco.mj_step(model, data)
            if data.nefc:
                lj, cp = probe(data)
                lim_now.update(lj)
                con_now.update(cp)
        limit_ticks += bool(lim_now)
        contact_ticks += bool(con_now)
        for j in lim_now:
            limit_joints[j] = limit_joints.get(j, 0) + 1
        for c in con_now:
            contact_pairs[c] = contact_pairs.get(c, 0) + 1
        if logged:
            pending["unplanned_limit"], pending["unplanned_contact"] = bool(lim_now), bool(con_now)
            log.add(pending)
        t_reached = max(t_reached, float(data.time))
        bar.update(float(data.time) - t_start, tick_times[-1] if tick_times else math.nan)

    bar.close(float(data.time) - t_start, float(np.median(tick_times)) if tick_times else math.nan)
    arrays = log.arrays()
    tt = np.frombuffer(tick_times, dtype=float) * 1e6 if tick_times else np.zeros(0)
    metrics = {
        "scenario": None,
        "robot": system.name,
        "controller": controller_name,
        "duration_s": t_reached - t_start,
        "ticks": ticks_done,
        "tick_us_median": float(np.median(tt)) if tt.size else None,
        "tick_us_p99": float(np.percentile(tt, 99)) if tt.size else None,
        "qp_vs_closed_form_max": _closed_form_metric(cf_abs_max, cf_norm_max),
        "qp_vs_closed_form_abs_max": cf_abs_max,
        "closed_form_ddq_norm_max": cf_norm_max if cf_abs_max is not None else None,
        "nan_ticks": int(nan_ticks),
        "infeasible_ticks": int(infeasible_ticks),
        "rate_hz": float(rate_hz),
        "physics_dt_s": dt,
        "steps_per_tick": steps,
        "stopped_on_nan": stopped,
        "first_nan_t": first_nan_t,
        "binding_ticks": binding_ticks,
        "unplanned_limit_ticks": int(limit_ticks),
        "unplanned_contact_ticks": int(contact_ticks),
        "unplanned_limit_joints": limit_joints,
        "unplanned_contact_pairs": contact_pairs,
        "saturated_ticks": int(saturated_ticks),
        "fallback_ticks": int(fallback_ticks),
        "fallbacks": fallbacks,
        "wall_time_s": time.perf_counter() - wall0,
    }
    return Run(system=system, controller_name=controller_name, t=arrays.get("t", np.zeros(0)), log=arrays, metrics=metrics)


def _closed_form_gap(command) -> tuple[float, float]:
    """(|q̈_QP − q̈_CF|, |q̈_CF|) of one compared tick, 2-norms over the nv accelerations [rad/s² | m/s²].

    Read from ``command.closed_form_abs_diff`` when the command carries it (:class:`rnsqp.Command`: in
    closed-form mode its ``ddq`` is the law's, so the QP's is gone), else from ``ddq - closed_form_ddq``."""
    cf_ddq = getattr(command, "closed_form_ddq", None)
    if cf_ddq is None:
        raise ValueError("the command gives closed_form_diff but no closed_form_ddq: "
                         "qp_vs_closed_form_max is normalised by the run's largest |closed_form_ddq|")
    cf_ddq = np.asarray(cf_ddq, dtype=float)
    d_abs = getattr(command, "closed_form_abs_diff", None)
    if d_abs is None:
        d_abs = np.linalg.norm(np.asarray(command.ddq, dtype=float) - cf_ddq)
    if math.isnan(float(command.closed_form_diff)):
        d_abs = math.nan
    return float(d_abs), float(np.linalg.norm(cf_ddq))


def _closed_form_metric(abs_max: float | None, norm_max: float) -> float | None:
    """``qp_vs_closed_form_max``: max over ticks |q̈_QP − q̈_CF| / max over ticks |q̈_CF| (see :func:`simulate`)."""
    if abs_max is None:
        return None
    if math.isnan(abs_max) or math.isnan(norm_max):
        return math.nan
    if norm_max == 0.0:  # the closed form asked for no motion on any tick: any difference is all of it
        return 0.0 if abs_max == 0.0 else math.inf
    return abs_max / norm_max


# ---- shared metric helpers ---------------------------------------------------------------------
def _free_joint_qadr(system: System, which: int | str) -> int:
    m = system.mj_model
    free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if not free:
        raise ValueError(f"robot {system.name!r} has no free joint")
    if isinstance(which, (int, np.integer)):
        if not 0 <= which < len(free):
            raise IndexError(f"robot {system.name!r} has {len(free)} free joint(s); index {which} is out of range")
        return int(m.jnt_qposadr[free[which]])
    for j in free:
        jname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        bname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.jnt_bodyid[j])
        if which in (jname, bname):
            return int(m.jnt_qposadr[j])
    raise KeyError(f"robot {system.name!r}: no free joint or free body named {which!r}")


def base_attitude_deg(system: System, qpos_log: np.ndarray, body_or_free_joint_index: int | str = 0) -> np.ndarray:
    """Rotation angle [deg] of a free joint's orientation relative to its first sample, per row.

    ``qpos_log`` is MuJoCo qpos (rows = samples; world quaternions w-first). ``body_or_free_joint_index``:
    the index among the free joints (0 = the first) or the name of the free joint or of its body.
    The angle is that of ``R_0^T R_k``: ``2 atan2(|vec(q_0^* q_k)|, |w(q_0^* q_k)|)`` in [0, 180].
    """
    qpos_log = np.atleast_2d(np.asarray(qpos_log, dtype=float))
    a = _free_joint_qadr(system, body_or_free_joint_index)
    quat = qpos_log[:, a + 3 : a + 7]
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    w0, v0 = quat[0, 0], -quat[0, 1:]  # conjugate of the first sample
    w, v = quat[:, 0], quat[:, 1:]
    rw = w0 * w - v @ v0
    rv = w0 * v + w[:, None] * v0 + np.cross(v0, v)
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(rv, axis=1), np.abs(rw)))


def settling_time(t: np.ndarray, signal: np.ndarray, band: float, final: float | None = None) -> float:
    """Last time [s] at which ``|signal - final| > band * |signal[0] - final|``.

    ``final`` defaults to the last sample. Returns 0.0 if the signal never leaves the band and ``t[-1]``
    if it is still outside at the end (not settled). Resolution: one sample (the time of the last
    sample outside the band is returned, so the true crossing lies within the next sample interval).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(signal, dtype=float)
    if t.shape != x.shape or t.ndim != 1 or t.size == 0:
        raise ValueError(f"settling_time: t and signal must be equal-length 1-D arrays, got {t.shape} and {x.shape}")
    final = x[-1] if final is None else float(final)
    limit = band * abs(x[0] - final)
    outside = np.flatnonzero(np.abs(x - final) > limit)
    if outside.size == 0:
        return 0.0
    return float(t[outside[-1]])


def dominant_period(t: np.ndarray, signal: np.ndarray) -> float:
    """Period [s] of the largest non-DC peak of the (mean-removed, Hann-windowed, 8x zero-padded) spectrum."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(signal, dtype=float)
    if t.size < 4:
        raise ValueError("dominant_period needs at least 4 samples")
    dt = float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    y = np.interp(grid, t, x)  # uniform grid (a no-op for a uniformly sampled log)
    y = (y - y.mean()) * np.hanning(y.size)
    nfft = 8 * int(2 ** math.ceil(math.log2(y.size)))
    spec = np.abs(np.fft.rfft(y, nfft))
    freqs = np.fft.rfftfreq(nfft, dt)
    spec[freqs < 1.0 / (t[-1] - t[0] + dt)] = 0.0  # ignore DC and sub-record drift
    i = int(np.argmax(spec))
    if spec[i] == 0.0:
        raise ValueError("dominant_period: the signal has no oscillation")
    return float(1.0 / freqs[i])


def decay_amplitude(t: np.ndarray, signal: np.ndarray, t_at: float, period: float | None = None) -> float:
    """Oscillation amplitude near ``t_at``: the peak ``|signal|`` in a window of one period centred at ``t_at``.

    Method: the dominant period T comes from :func:`dominant_period` (largest peak of the mean-removed,
    Hann-windowed, zero-padded FFT of the whole record) unless ``period`` is given; the window
    ``[t_at - T/2, t_at + T/2]`` is clipped to the record. A period-wide window always holds one positive
    and one negative half-wave crest, so for ``A e^{-σt} sin(ωt)`` the result lies between
    ``A e^{-σ(t_at + T/2)}`` and ``A e^{-σ(t_at - T/2)}``. Subtract any offset (equilibrium) first.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(signal, dtype=float)
    T = dominant_period(t, x) if period is None else float(period)
    sel = (t >= t_at - 0.5 * T) & (t <= t_at + 0.5 * T)
    if not np.any(sel):
        raise ValueError(f"decay_amplitude: no sample within one period ({T:g} s) of t = {t_at:g} s")
    return float(np.max(np.abs(x[sel])))
