"""Measuring the S6 balance scenarios in MuJoCo (sims/balance.py, sims/talos.py): what both share.

The monitors (``on_tick``) of the planar models (:class:`BoxSoleMonitor`) and of Talos (:class:`MeshFootMonitor`),
built on the runner's probes (:mod:`rnsqp.sim.probes`: sole loads, windowed CoP, support margins), and the
push trials (:class:`PushTrials`: one run at a push, the bisection over the push of
:mod:`rnsqp.sim.bisection`; the push itself: :class:`rnsqp.sim.disturbance.SitePush`).
Definitions: docs/systems/S6-balance.md.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass, field, is_dataclass
from functools import lru_cache, partial
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from rnsqp.laws.balance import Fell
from rnsqp.sim.bisection import TrialRunner, bisect_push
from rnsqp.sim.trialstore import TrialStore
from rnsqp.sim.record import Run
from rnsqp.sim.disturbance import SitePush
from rnsqp.sim.probes import (CopWindow, box_corners, centre_of_pressure, hull, normal_loads, polygon_margin,
                              rectangle_margin)
from rnsqp.system import System

from .scenario import Setup


class BoxSoleMonitor:
    """on_tick of the planar models: MuJoCo's CoP, foot tilt (the FallGuard's joint) and support margin (the
    bounding rectangle of the box soles carrying >= ``contact_min_n``); feeds the lift-leg switching rule.
    ``parts``: .ctrl, .guard, .balance, .switch (sims/balance.py). Running extremes are kept for every tick."""

    def __init__(self, system: System, plant, push: SitePush, parts, contact_min_n: float, cop_filter_s: float):
        self.system, self.plant, self.push, self.parts, self.contact_min_n = system, plant, push, parts, contact_min_n
        m = system.mj_model
        self.geoms = [m.geom(s.geom).id for s in plant.soles]
        self.geom_sole = {g: k for k, g in enumerate(self.geoms)}
        self.floor = m.geom("floor").id
        self.sites = [m.site(s.site).id for s in plant.soles]
        self.tilt_max = 0.0
        self.margin_min = self.margin_min_raw = math.inf
        self.cop_window = CopWindow(cop_filter_s, m.opt.timestep)
        self.lost_contact = False

    def support_corners(self, data, fn: np.ndarray) -> np.ndarray:
        """The corners (world, m) of the box soles carrying >= ``contact_min_n`` (normal loads ``fn`` [N])."""
        return np.array([c for k, g in enumerate(self.geoms) if fn[k] >= self.contact_min_n
                         for c in box_corners(self.system.mj_model, data, g)])

    @staticmethod
    def support_margin(corners: np.ndarray, cop: np.ndarray) -> float:
        """Distance [m] of the CoP to the edge of the bounding rectangle of ``corners`` (>0 inside; NaN: none)."""
        if not len(corners) or not np.all(np.isfinite(cop)):
            return math.nan
        return rectangle_margin(corners, cop)

    def __call__(self, t, state, command, data) -> dict:
        self.push.bind(data)
        fn, moment = normal_loads(self.system.mj_model, data, self.floor, self.geom_sole, len(self.geoms))
        cop = centre_of_pressure(moment, fn.sum())
        corners = self.support_corners(data, fn)
        raw = self.support_margin(corners, cop)
        cop_f = self.cop_window.add(moment, float(fn.sum()))
        margin = self.support_margin(corners, cop_f)
        tilt = self.parts.guard.tilt_deg(state.q)
        self.tilt_max = max(self.tilt_max, tilt)
        if fn[0] < self.contact_min_n:
            self.lost_contact = True
        self.margin_min = min(self.margin_min, margin if math.isfinite(margin) else 0.0)
        self.margin_min_raw = min(self.margin_min_raw, raw if math.isfinite(raw) else 0.0)
        centre, axis = data.site_xpos[self.sites[0]], self.plant.axis
        out = {"push_N": float(self.push.push.magnitude * self.push.push.level(t)), "foot_tilt_deg": tilt,
               "cop_axis_m": float(cop_f[axis] - centre[axis]), "cop_margin_m": margin,
               "cop_axis_raw_m": float(cop[axis] - centre[axis]), "sole_force_N": fn.copy()}
        b = self.parts.balance
        if b is not None and b._t is not None:
            out.update(mu_hat_Nm=b.mu, F_ref_Nm=float(b.F[0]), com_u_m=b.u, com_u_ref_m=b.u_ref,
                       coupling_momentum=b.L, F_clipped=float(b.clipped))
        if self.plant.liftleg:
            out["single_support"] = float(self.parts.ctrl.phase == "single")
            if self.parts.switch is not None:
                self.parts.switch.observe(self.parts.ctrl, t, fn[1], cop)
        return out


class MeshFootMonitor:
    """on_tick of Talos: MuJoCo's sole loads (the foot bodies' meshes), CoP, support margin (the convex hull of the
    sole rectangles carrying >= ``contact_min_n``) and sole tilts (angle of the sole body's z axis to the
    vertical); the fall rule: beyond ``give_up_deg`` ``parts.ctrl.halt()``, with ``abort`` :class:`Fell` beyond
    ``tilt_limit_deg`` or a lost sole. Counts the ticks with a relaxed level."""

    def __init__(self, system: System, parts, feet, soles, length: float, width: float, *, contact_min_n: float,
                 cop_filter_s: float, give_up_deg: float, tilt_limit_deg: float, abort: bool = False):
        self.system, self.parts, self.abort = system, parts, abort
        self.contact_min_n, self.give_up, self.tilt_limit = contact_min_n, give_up_deg, tilt_limit_deg
        m = system.mj_model
        self.floor = m.geom("floor").id
        bodies = [m.body(f).id for f in feet]
        self.geom_foot = {g: k for g in range(m.ngeom) for k, b in enumerate(bodies) if m.geom_bodyid[g] == b}
        self.soles = [m.body(s).id for s in soles]
        self.corners = np.array([[sx * 0.5 * length, sy * 0.5 * width, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
        self.cop_window = CopWindow(cop_filter_s, m.opt.timestep)
        self.tilt_max = 0.0
        self.margin_min = math.inf
        self.lost_contact = False
        self.com0: np.ndarray | None = None
        self.com_drift_max = 0.0
        self.relaxed_ticks = 0

    def __call__(self, t, state, command, data) -> dict:
        if any(lv.status == "relaxed" for lv in command.levels):
            self.relaxed_ticks += 1
        fn, moment = normal_loads(self.system.mj_model, data, self.floor, self.geom_foot, len(self.soles))
        cop = self.cop_window.add(moment, float(fn.sum()))
        tilt = max(math.degrees(math.acos(min(1.0, float(data.xmat[b][8])))) for b in self.soles)  # R_zz
        self.tilt_max = max(self.tilt_max, tilt)
        if np.any(fn < self.contact_min_n):
            self.lost_contact = True
        corners = [data.xpos[b][:2] + (data.xmat[b].reshape(3, 3) @ self.corners.T).T[:, :2]
                   for k, b in enumerate(self.soles) if fn[k] >= self.contact_min_n]
        margin = polygon_margin(hull(np.vstack(corners)), cop[:2]) if corners and np.all(np.isfinite(cop)) else 0.0
        self.margin_min = min(self.margin_min, margin)
        com = data.subtree_com[0].copy()
        if self.com0 is None:
            self.com0 = com
        self.com_drift_max = max(self.com_drift_max, float(np.linalg.norm(com[:2] - self.com0[:2])))
        if tilt > self.give_up:
            self.parts.ctrl.halt()  # from the next tick: zero torque, no solve
        if self.abort and (tilt > self.tilt_limit or self.lost_contact):
            raise Fell
        out = {"sole_tilt_deg": tilt, "sole_force_N": fn, "cop_x_m": float(cop[0]), "cop_y_m": float(cop[1]),
               "cop_margin_m": margin, "com_mujoco_m": com}
        b = self.parts.balance
        if b is not None and b._t is not None:
            out.update(mu_hat_Nm=b.mu.copy(), lean_m=b.lean.copy(), L_G=b.L.copy(), F_ref_Nm=b.F.copy())
        return out


def finite(x: float) -> float | None:
    """x, or None if it is not finite (a metric never measured)."""
    return float(x) if math.isfinite(x) else None


def model_error_key() -> tuple[float, int] | None:
    """The active controller-model error as (percent, seed) (:func:`rnsqp.model_error`), None without one: part
    of the key of anything cached or saved that the controller's model changes (a settled stance, a trial)."""
    from rnsqp.model_error import active

    spec = active()
    return None if spec is None else (spec.percent, spec.seed)


@lru_cache(maxsize=None)
def code_fingerprint(robot: str) -> str:
    """What a trial's outcome may change with beyond its key, as 12 hex digits of a SHA-1: every ``.py`` of
    rnsqp's engine, tasks and sims, the robot's model file, and the MuJoCo and Pinocchio versions (a saved
    trial is not reused after any of them changed)."""
    import importlib.util

    import mujoco
    import pinocchio

    from rnsqp.system import robot_path

    h = hashlib.sha1(f"mujoco {mujoco.__version__} pinocchio {pinocchio.__version__}\n".encode())
    for pkg in ("rnsqp", "rnsqp.tasks", "rnsqp.sims"):
        for root in importlib.util.find_spec(pkg).submodule_search_locations:
            for f in sorted(Path(root).rglob("*.py")):
                h.update(f"{pkg}/{f.relative_to(root).as_posix()}\n".encode())
                h.update(f.read_bytes())
    h.update(robot_path(robot).read_bytes())
    return h.hexdigest()[:12]


@dataclass(frozen=True)
class PushTrials:
    """The push trials of a balance scenario: one run at a push, and the bisection over the push.

    ``build(controller, push_N, abort)``: the run's :class:`Setup`, its ``context`` the monitor; ``outcome(push_N, run, monitor)``: what the run did (``run`` None: it aborted, :class:`Fell`);
    ``duration`` [s]: the full-length run; the bisection tries ``iters`` pushes in [0, ``hi``] [N].
    ``outcome_type``: the outcome's dataclass (a saved trial is read back as one); ``robot``: the robot's name
    (its model file is part of :func:`code_fingerprint`); ``key``: what else determines a trial's outcome besides
    the scenario, controller, duration, push, model error and code (the push's direction, where it acts, its
    profile, the fall rule), for the saved trials' key.
    """

    label: str
    build: Callable[[str, float, bool], Setup]
    outcome: Callable[[float, Run | None, Any], Any]
    duration: float
    hi: float
    iters: int
    outcome_type: type | None = None
    robot: str | None = None
    key: Mapping[str, Any] = field(default_factory=dict)

    def run(self, controller: str, push_N: float, duration: float | None = None, progress: bool = False,
            log_every: int = 1, abort: bool = False) -> tuple[Run | None, Any]:
        """One closed-loop run with a push of ``push_N`` [N] (None duration: full length); run None if it aborted."""
        setup = self.build(controller, push_N, abort)
        try:
            run = setup.simulate(controller, self.duration if duration is None else duration, progress, log_every)
        except Fell:
            run = None
        return run, self.outcome(push_N, run, setup.context)

    def trial(self, controller: str, push_N: float) -> Any:
        """One bisection trial: the outcome of an aborted full-length run at ``push_N`` [N] (picklable as a bound
        method: a runner may send it to worker processes)."""
        return self.run(controller, push_N, log_every=1000, abort=True)[1]

    def trial_key(self, controller: str) -> dict:
        """Everything that determines a trial of ``controller`` but its push (the saved trials' key): scenario,
        controller, duration [s], the model error active now (percent, seed; None: none), the code
        (:func:`code_fingerprint`) and :attr:`key`."""
        if self.robot is None:
            raise TypeError(f"{self.label}: saving trials needs PushTrials.robot (its model file is in the key)")
        error = model_error_key()
        return {"scenario": self.label, "controller": controller, "duration_s": float(self.duration),
                "model_error_pct": None if error is None else error[0],
                "model_error_seed": None if error is None else error[1], "abort": True,
                "code": code_fingerprint(self.robot), **self.key}

    def store(self, controller: str, path: str | Path) -> TrialStore:
        """The saved trials of ``controller``'s bisection in the JSON-lines file ``path`` (see :meth:`trial_key`)."""
        if self.outcome_type is None or not is_dataclass(self.outcome_type):
            raise TypeError(f"{self.label}: saving trials needs PushTrials.outcome_type, the outcome's dataclass")
        return TrialStore(path, self.trial_key(controller), asdict, lambda d: self.outcome_type(**d))

    def max_survived(self, controller: str, progress: bool = False, runner: TrialRunner | None = None,
                     trials_file: str | Path | None = None) -> tuple[float, float, list]:
        """The bisection over the push (aborted trials, ``runner.width`` at once; None: one after the other here):
        (largest survived, smallest fallen [N], the outcomes). ``trials_file``: each trial saved there as it
        finishes, and the trials saved there with the same key read back instead of run (the search resumes)."""
        store = None if trials_file is None else self.store(controller, trials_file)
        return bisect_push(partial(self.trial, controller), self.hi, self.iters, f"{self.label}/{controller}",
                           progress, runner, store)

    def bisection(self, controller: str, progress: bool = False, fields: Sequence[str] | None = None,
                  runner: TrialRunner | None = None, trials_file: str | Path | None = None) -> tuple[dict, list]:
        """The bisection's metrics (``max_push_survived_N``, ``max_push_fell_N``, ``bisection``: each trial's
        outcome, its ``fields`` or all) and the outcomes."""
        lo, hi, trials = self.max_survived(controller, progress, runner, trials_file)
        rows = [dict(vars(o)) if fields is None else {k: getattr(o, k) for k in fields} for o in trials]
        return {"max_push_survived_N": lo, "max_push_fell_N": hi, "bisection": rows}, trials
