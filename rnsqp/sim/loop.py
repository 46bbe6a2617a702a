"""The closed loop: a controller drives MuJoCo's physics, MuJoCo judges (DESIGN "MuJoCo is the judge").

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

What the loop writes lives beside it: the record (:mod:`rnsqp.sim.record`), the tick log
(:mod:`rnsqp.sim.ticklog`), the counters and certificate (:mod:`rnsqp.sim.tally`), the measurements
(:mod:`rnsqp.sim.probes`), the disturbances (:mod:`rnsqp.sim.disturbance`); the signal metrics the
scenarios share are in :mod:`rnsqp.sim.metrics`. Units: SI; times in s, tick costs in µs in the metrics.
"""

from __future__ import annotations

import math
import sys
import time
from array import array
from typing import Any, Callable, Iterable

import mujoco
import numpy as np

from ..system import State, System
from .disturbance import Disturbance, Disturber
from .probes import ConstraintProbe
from .record import Run
from .tally import Tally, TickFacts, closed_form_metric
from .ticklog import DiskLog, MemoryLog
from .trialstore import model_error_key

__all__ = ["simulate", "settled_state"]

_MAX_DT = 1e-3  # s: "torque actuators, 1 kHz or faster"
_BAD_STATE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,  # MuJoCo zeroes a ctrl beyond 1e10: the command was not applied
)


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
        :class:`Run` with the log and the core metrics (:data:`rnsqp.sim.tally.CORE_METRICS`) plus ``rate_hz``,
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

    disturber = Disturber(system, disturbances)
    data = system.make_mujoco_data(state if state is not None else system.keyframe())
    t_start = float(data.time)
    n_ticks = max(0, math.ceil(duration * rate_hz - 1e-9))
    if hasattr(controller, "reset"):
        controller.reset()

    bar = _Progress(duration, progress)
    log = DiskLog() if log_store == "disk" else MemoryLog()
    tick_times = array("d")  # 8 bytes a tick: the median and p99 need them all
    tally = Tally()
    probe = ConstraintProbe(model)
    planned_frames: tuple = ()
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
        facts = TickFacts.of(command)
        tally.add_command(t, command, facts, is_nan)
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
                "tick_time_s": tick_s, "infeasible": facts.infeasible, "nan": is_nan,
                "closed_form_diff": math.nan if facts.closed_form_diff is None else float(facts.closed_form_diff),
                "n_binding": float(len(facts.binding)) if command is not None else math.nan,
                "n_saturated": float(len(facts.saturated)), "fallback": bool(facts.fallback),
                "plan_sent": _plan_sent(command, tau),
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
        tally.add_physics(lim_now, con_now)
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
        "qp_vs_closed_form_max": closed_form_metric(tally.cf_abs_max, tally.cf_norm_max),
        "qp_vs_closed_form_abs_max": tally.cf_abs_max,
        "closed_form_ddq_norm_max": tally.cf_norm_max if tally.cf_abs_max is not None else None,
        "nan_ticks": int(tally.nan_ticks),
        "infeasible_ticks": int(tally.infeasible_ticks),
        "rate_hz": float(rate_hz),
        "physics_dt_s": dt,
        "steps_per_tick": steps,
        "stopped_on_nan": stopped,
        "first_nan_t": first_nan_t,
        "binding_ticks": tally.binding_ticks,
        "unplanned_limit_ticks": int(tally.limit_ticks),
        "unplanned_contact_ticks": int(tally.contact_ticks),
        "unplanned_limit_joints": tally.limit_joints,
        "unplanned_contact_pairs": tally.contact_pairs,
        "saturated_ticks": int(tally.saturated_ticks),
        "fallback_ticks": int(tally.fallback_ticks),
        "fallbacks": tally.fallbacks,
        "wall_time_s": time.perf_counter() - wall0,
        # the controller's model error (rnsqp.model_error; MuJoCo simulates the file as written)
        "model_error_pct": system.model_error.percent if system.model_error is not None else 0.0,
        "model_error_seed": system.model_error.seed if system.model_error is not None else None,
    }
    run = Run(system=system, controller_name=controller_name, t=arrays.get("t", np.zeros(0)), log=arrays, metrics=metrics)
    metrics["plan_vs_mujoco_max"], metrics["plan_vs_mujoco_abs_max"] = plan_vs_mujoco(run)
    metrics["plan_sent_ticks"] = int(np.sum(arrays["plan_sent"])) if "plan_sent" in arrays else 0
    return run


def _plan_sent(command, tau: np.ndarray) -> bool:
    """True if the torques sent are the plan's: no hook changed them and no motor limit clipped them."""
    plan = getattr(command, "tau_plan", None)
    if plan is None:  # a controller without hooks (e.g. the operational-space one): its tau is its plan
        return command is not None
    return bool(plan.shape == tau.shape and np.all(np.abs(plan - tau) <= 1e-12 * (1.0 + np.abs(plan))))


def plan_vs_mujoco(run: Run) -> tuple[float | None, float | None]:
    """The certificate from MuJoCo's own physics: (relative, absolute) largest gap between the planned q̈ and
    MuJoCo's q̈ under the torques sent (its mass matrix, bias and constraint forces, ``mj_forward``), over the
    logged ticks that have both and sent the plan's own torques (ticks where a hook, e.g. a joint impedance, or
    a motor limit changed them are left out: the plan is not what MuJoCo got); relative to the run's largest
    planned |q̈|. Small where MuJoCo realises the plan (no unplanned force, rigid-enough contacts); large where
    it does not, e.g. a soft contact sinking. (None, None) if no tick qualifies."""
    if "qacc" not in run.log or "ddq" not in run.log or not len(run.t):
        return None, None
    plan = np.asarray(run.log["ddq"], dtype=float)
    ok = np.all(np.isfinite(plan), axis=1) & np.all(np.isfinite(run.log["qacc"]), axis=1)
    if "plan_sent" in run.log:
        ok &= np.asarray(run.log["plan_sent"], dtype=bool)
    if not ok.any():
        return None, None
    gap = np.linalg.norm(run.ddq_mujoco(rows=ok)[ok] - plan[ok], axis=1)  # convert only the ticks compared
    scale = float(np.max(np.linalg.norm(plan[ok], axis=1)))
    abs_max = float(np.max(gap))
    return abs_max / max(scale, 1e-12), abs_max


_SETTLED: dict[tuple, State] = {}  # settled_state's cache: one settling per key and process


def settled_state(key: tuple, settle: Callable[[], Run]) -> State:
    """The last state of a settling run (``settle()``, e.g. stiff posture control from the home key while a soft
    contact sinks in), time reset to 0; settled once per ``key`` in a process. ``key`` names everything the
    settling depends on (robot, contacts, duration, gains); the active model error (:func:`rnsqp.model_error`) is
    added to it, as the controller that settles plans with it and the stance it settles in moves."""
    key = (*key, model_error_key())
    if key not in _SETTLED:
        run = settle()
        _SETTLED[key] = State(q=run.log["q"][-1].copy(), v=run.log["v"][-1].copy(), t=0.0)
    s = _SETTLED[key]
    return State(q=s.q.copy(), v=s.v.copy(), t=0.0)
