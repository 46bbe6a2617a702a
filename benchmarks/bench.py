"""``rnsqp bench``: what one control tick costs, measured (never asserted).

Every variant of a case runs in one process, interleaved in blocks (``block`` ticks of each variant in
turn, repeated until each has ``ticks`` timed ticks) so that the host's slow spells hit every variant
alike; each variant first runs ``warmup`` untimed ticks. A tick is ``ctrl.step(state)`` (or the peer
library's equivalent) over a fixed sequence of states, the same for every variant: the home keyframe
followed by the states of a short MuJoCo closed-loop run (seeded random joint velocities at the start).
In the same rotation run three probes: Pinocchio's ``crba + nonLinearEffects`` (the baseline of the
ratios), ``system.dynamics(q, v)`` alone (the ``dynamics`` part) and the stack's task rows alone (the
``task_rows`` part). ``solve`` is the median of ``Command.solve_time_s``; a ``Command.timing`` dict
(part -> seconds), where the engine provides one, replaces and extends these parts.

Cases: ``space-arm7`` (S1 stack), ``cleaning`` (the S7 scenario's stack), ``talos`` (against PlaCo's
``DynamicsSolver``, same robot, state and stack), ``chain-N`` (free-floating serial chains of N hinges,
S1 stack; the tick time's exponent in nv is fitted). Units: microseconds (``*_us``), MB (``*_mb``).
"""

from __future__ import annotations

import contextlib
import inspect
import math
import os
import resource
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import pinocchio as pin

import rnsqp
from rnsqp.system import State, System
from rnsqp.tasks import EndLinkMotion, Posture, Reactionless

CHAINS = {"chain-7": 7, "chain-14": 14, "chain-28": 28, "chain-56": 56}
CASES = ("space-arm7", "cleaning", "talos", *CHAINS)
VARIANTS = ("qp", "qp-strict", "closed-form", "proxsuite", "daqp", "osqp", "placo", "tsid")
DEFAULT_CASES = CASES


@dataclass(frozen=True)
class Settings:
    """How long to measure: timed ticks per variant, block length, untimed warm-up ticks, state count."""

    ticks: int
    block: int
    warmup: int
    states: int


FULL = Settings(ticks=2000, block=100, warmup=200, states=300)
QUICK = Settings(ticks=300, block=50, warmup=50, states=100)


def default_solver() -> Any:
    """The solver ``rnsqp.Controller`` uses when none is given (the ``qp`` variant)."""
    return inspect.signature(rnsqp.Controller).parameters["solver"].default


# ---- the S1 stack and the scaling chains -----------------------------------------------------------
def s1_stack():
    """S1: impose nothing on the base / the tool holds its pose / stay near home."""
    return Reactionless("base") / EndLinkMotion("tool", kp=100.0, kd=20.0) / Posture(kp=5.0, kd=4.0)


CHAIN_AXES = ("0 0 1", "0 1 0", "1 0 0")  # hinge axes z, y, x, alternating along the chain
LINK_LENGTH, LINK_MASS, LINK_RADIUS = 0.1, 1.0, 0.02  # m, kg, m (chosen)
BASE_MASS, BASE_HALF = 20.0, 0.15  # kg, m: a 0.3 m cube (chosen)


def chain_xml(n: int) -> str:
    """MJCF text of a free-floating serial chain of ``n`` hinges on a box base (robots/CONVENTIONS.md).

    Base: 20 kg solid cube of 0.3 m; links: 1 kg, 0.1 m uniform rods (radius 0.02 m) along their local z,
    hinge axes z, y, x in turn, one motor per hinge (no torque limit), site ``tool`` at the tip, zero
    gravity, partition ``base`` (full spatial base), home keyframe with every hinge at +-0.3 rad (a bent,
    non-singular chain).
    """
    if n < 1:
        raise ValueError(f"chain: need at least one hinge, got {n}")
    ib = BASE_MASS * (2 * BASE_HALF) ** 2 / 6.0
    ixx = LINK_MASS * (3 * LINK_RADIUS**2 + LINK_LENGTH**2) / 12.0
    izz = LINK_MASS * LINK_RADIUS**2 / 2.0
    bodies, closing = [], []
    for i in range(n):
        pad = "  " * (i + 3)
        pos = f"0 0 {BASE_HALF}" if i == 0 else f"0 0 {LINK_LENGTH}"
        bodies.append(
            f'{pad}<body name="link{i + 1}" pos="{pos}">\n'
            f'{pad}  <joint name="j{i + 1}" type="hinge" axis="{CHAIN_AXES[i % 3]}"/>\n'
            f'{pad}  <inertial pos="0 0 {LINK_LENGTH / 2}" mass="{LINK_MASS}" diaginertia="{ixx:.6g} {ixx:.6g} {izz:.6g}"/>\n'
            f'{pad}  <geom type="capsule" fromto="0 0 0 0 0 {LINK_LENGTH}" size="{LINK_RADIUS}"/>')
        closing.append(f"{pad}</body>")
    tip = "  " * (n + 3) + f'<site name="tool" pos="0 0 {LINK_LENGTH}" size="0.01"/>'
    motors = "\n".join(f'    <motor name="j{i + 1}" joint="j{i + 1}" gear="1"/>' for i in range(n))
    home = " ".join(f"{0.3 * (-1) ** i:g}" for i in range(n))
    return f"""<mujoco model="chain-{n}">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 0"/>
  <default><geom contype="0" conaffinity="0" density="0"/></default>
  <worldbody>
    <body name="base" pos="0 0 0">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="{BASE_MASS}" diaginertia="{ib:.6g} {ib:.6g} {ib:.6g}"/>
      <geom type="box" size="{BASE_HALF} {BASE_HALF} {BASE_HALF}"/>
{chr(10).join(bodies)}
{tip}
{chr(10).join(reversed(closing))}
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
  <custom>
    <text name="rnsqp:partition:base" data="base=root; active=*"/>
  </custom>
  <keyframe>
    <key name="home" qpos="0 0 0 1 0 0 0  {home}"/>
  </keyframe>
</mujoco>
"""


def chain_system(n: int, folder: Path | None = None) -> System:
    """The ``chain-n`` robot (:func:`chain_xml`) written into ``folder`` (default: a new temp dir) and loaded."""
    folder = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="rnsqp-bench-"))
    path = folder / f"chain-{n}.xml"
    path.write_text(chain_xml(n))
    return System(path, name=f"chain-{n}")


def fit_exponent(n: Sequence[float], t: Sequence[float]) -> tuple[float, float]:
    """Least-squares fit of ``log t = log c + p log n``: returns (p, c). Needs two distinct positive n."""
    n, t = np.asarray(n, float), np.asarray(t, float)
    if n.shape != t.shape or n.size < 2 or np.unique(n).size < 2:
        raise ValueError(f"fit_exponent: need >= 2 distinct sizes and as many times, got n={n.tolist()}, t={t.tolist()}")
    if np.any(n <= 0) or np.any(t <= 0) or not (np.all(np.isfinite(n)) and np.all(np.isfinite(t))):
        raise ValueError(f"fit_exponent: sizes and times must be positive and finite, got n={n.tolist()}, t={t.tolist()}")
    X = np.column_stack([np.ones(n.size), np.log(n)])
    (logc, p), *_ = np.linalg.lstsq(X, np.log(t), rcond=None)
    return float(p), float(math.exp(logc))


# ---- states --------------------------------------------------------------------------------------
def moving_states(system: System, controller, count: int, seed: int = 0, joint_speed: float = 0.3,
                  start: State | None = None) -> list[State]:
    """``count`` states: ``start`` (default the home keyframe) and the states of a MuJoCo closed-loop run of
    ``controller`` from it, the actuated joints starting with N(0, ``joint_speed``) rad/s (0: at rest).

    Falls back to random velocities at ``start`` (warned) if the run ends early (NaN).
    """
    st0 = start or system.keyframe()
    rng = np.random.default_rng(seed)
    v0 = st0.v.copy()
    if joint_speed > 0:
        v0[system.actuated] += rng.normal(0.0, joint_speed, system.nu)
    states = [State(st0.q.copy(), st0.v.copy(), st0.t)]
    if count > 1:
        run = rnsqp.simulate(system, controller, (count - 1) * 1e-3, state=State(st0.q.copy(), v0, st0.t),
                             progress=False, controller_name="bench-states")
        qs, vs, ts = run.log["q"], run.log["v"], run.t
        for q, v, t in zip(qs, vs, ts):
            if np.all(np.isfinite(q)) and np.all(np.isfinite(v)):
                states.append(State(np.array(q, float), np.array(v, float), float(t)))
        if len(states) < count:
            print(f"bench: {system.name}: closed-loop run gave {len(states) - 1} finite states of {count - 1}; "
                  "the rest are random velocities at the start state", file=sys.stderr)
        while len(states) < count:
            v = st0.v.copy()
            v[system.actuated] += rng.normal(0.0, max(joint_speed, 0.1), system.nu)
            states.append(State(st0.q.copy(), v, st0.t))
    return states[:count]


# ---- variants and cases ----------------------------------------------------------------------------
@dataclass
class Runner:
    """One timed thing: ``fn(state) -> output``; ``parts(output) -> {part: seconds}`` read after the tick."""

    name: str
    fn: Callable[[State], Any]
    parts: Callable[[Any], dict[str, float]] | None = None
    meta: dict = field(default_factory=dict)
    times: list[float] = field(default_factory=list)
    part_times: dict[str, list[float]] = field(default_factory=dict)
    last: Any = None
    error: str | None = None


def command_parts(cmd) -> dict[str, float]:
    """Parts of a tick the Command reports: ``solve`` (``solve_time_s``) and every ``timing`` entry [s]."""
    out: dict[str, float] = {}
    st = getattr(cmd, "solve_time_s", None)
    if st is not None and np.isfinite(st):
        out["solve"] = float(st)
    timing = getattr(cmd, "timing", None)
    if isinstance(timing, dict):
        out.update({str(k): float(v) for k, v in timing.items() if v is not None and np.isfinite(v)})
    return out


def controller_runner(name: str, ctrl, meta: dict | None = None) -> Runner:
    return Runner(name, ctrl.step, command_parts, dict(meta or {}))


@dataclass
class Case:
    """A benchmark case: robot, states, variant builders (name -> () -> Runner), probes, analysis."""

    name: str
    system: System
    states: list[State]
    variants: dict[str, Callable[[], Runner]]
    defaults: tuple[str, ...]
    rows_probe: Callable[[], Callable[[State], Any]] | None = None
    meta: dict = field(default_factory=dict)
    analyse: Callable[["Case", dict[str, Runner]], dict] | None = None


def _rows_probe(make_ctrl: Callable[[], Any]) -> Callable[[], Callable[[State], Any]] | None:
    """The stack's task rows alone at a state (after the tick context), on a controller of its own."""

    def build():
        ctrl = make_ctrl()
        inner = getattr(ctrl, "ctrl", ctrl)  # scenario wrappers keep the Controller as .ctrl
        if not hasattr(inner, "context") or not hasattr(inner, "stack"):
            raise AttributeError("the Controller has no context()/stack: task rows are not measurable from outside")
        tasks_ = list(inner.stack.tasks)

        def rows(state: State):
            ctx = inner.context(state)
            t0 = time.perf_counter()
            for t in tasks_:
                t.rows(ctx)
            return time.perf_counter() - t0  # the probe times only the rows, not the context

        return rows

    return build


def _s1_law(system: System):
    """The S1 law of the space-arm7 scenario (Eq. 41's form on the reactionless vector field) for ``closed_form=``."""
    from rnsqp.laws.reactionless import ReactionlessLaw
    from rnsqp.laws.vector_field import ReactionlessVectorField

    from rnsqp.sims.space import KV, initial_direction, swing_profile

    p = system.partition("base")
    initial = initial_direction(system, p, system.name) if system.name == "space-arm7" else None
    return ReactionlessLaw(p, ReactionlessVectorField(p, KV, swing_profile, initial=initial))


def s1_case(name: str, system: System, settings: Settings) -> Case:
    """space-arm7 or a chain with the S1 stack."""

    def make(solver=None, mode="qp"):
        kw = {} if solver is None else {"solver": solver}
        if mode == "closed-form":
            kw.update(mode="closed-form", closed_form=_s1_law(system))
        return rnsqp.Controller(system, s1_stack(), **kw)

    variants = {
        "qp": lambda: controller_runner("qp", make(), {"solver": str(default_solver())}),
        "closed-form": lambda: controller_runner("closed-form", make(mode="closed-form"),
                                                 {"law": "rnsqp.laws.reactionless.ReactionlessLaw (Eq. 41 form) on the reactionless vector field, as space-arm7"}),
        **{s: (lambda s=s: controller_runner(s, make(s), {"solver": s})) for s in ("proxsuite", "daqp", "osqp")},
    }
    states = moving_states(system, make(), settings.states)
    defaults = ("qp", "closed-form", "proxsuite", "daqp", "osqp") if name == "space-arm7" else ("qp", "proxsuite", "daqp")
    return Case(name, system, states, variants, defaults, _rows_probe(make),
                {"stack": "Reactionless(base) / EndLinkMotion(tool, kp=100, kd=20) / Posture(kp=5, kd=4)",
                 "states": f"home + MuJoCo closed loop (qp) from home with N(0, 0.3 rad/s) joint speeds, {len(states)} states"})


def cleaning_case(settings: Settings) -> Case:
    """S7 ``cleaning``: the scenario's own builder (sims/cleaning.py), its states from its own run."""
    from rnsqp.sims import cleaning

    system = cleaning.scenario_system("ball")

    def make(controller="qp", solver=None):
        return cleaning.build(controller, system=system, solver=default_solver() if solver is None else solver).controller

    variants = {
        "qp": lambda: controller_runner("qp", make(), {"solver": str(default_solver())}),
        "closed-form": lambda: controller_runner("closed-form", make("closed-form"),
                                                 {"law": "rnsqp.laws.endlink.Eq37Law, as the cleaning scenario", "solver": cleaning.SOLVER}),
        **{s: (lambda s=s: controller_runner(s, make(solver=s), {"solver": s})) for s in ("proxsuite", "daqp", "osqp")},
    }
    states = moving_states(system, make(solver=cleaning.SOLVER), settings.states, joint_speed=0.0)
    return Case("cleaning", system, states, variants, ("qp", "closed-form", "proxsuite", "daqp", "osqp"),
                _rows_probe(make),
                {"stack": "(hand_yz + hand_force) / hand_roll / null_space_damping; contacts foot (planar), wall (sliding)",
                 "states": f"home + the scenario's closed loop (daqp), {len(states)} states"})


# ---- measurement ------------------------------------------------------------------------------------
def _progress(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()


def _baseline(system: System) -> Callable[[State], Any]:
    model = system.model
    data = model.createData()  # once: createData is expensive (see DESIGN.md)

    def fn(state: State):
        pin.crba(model, data, state.q)
        pin.nonLinearEffects(model, data, state.q, state.v)

    return fn


@contextlib.contextmanager
def quiet_stdout():
    """Send file descriptor 1 to /dev/null (solver libraries print from C, e.g. OSQP's polish notes)."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def run_interleaved(runners: list[Runner], states: list[State], settings: Settings,
                    label: str = "", progress: Callable[[str], None] | None = _progress) -> None:
    """Warm up every runner, then time them in turn, ``settings.block`` ticks each, until each has ``ticks``.

    Every runner sees the same state sequence (state ``i % len(states)`` at its i-th timed tick). A runner that
    raises is dropped from the rotation with its error kept (``runner.error``); the others go on.
    """
    n = len(states)
    for r in runners:
        try:
            for i in range(settings.warmup):
                r.last = r.fn(states[i % n])
        except Exception as exc:  # noqa: BLE001 - a failing variant is reported, not fatal
            r.error = f"{type(exc).__name__}: {exc}"
            if progress:
                progress(f"bench: {label}/{r.name}: failed in warm-up ({r.error}); left out")
    live = [r for r in runners if r.error is None]
    blocks = max(1, math.ceil(settings.ticks / settings.block))
    clock = time.perf_counter
    t_report = clock()
    for b in range(blocks):
        for r in live:
            if r.error is not None:
                continue
            fn, times = r.fn, r.times
            try:
                for k in range(settings.block):
                    st = states[(b * settings.block + k) % n]
                    t0 = clock()
                    out = fn(st)
                    times.append(clock() - t0)
                    if r.parts is not None:
                        for key, val in r.parts(out).items():
                            r.part_times.setdefault(key, []).append(val)
                r.last = out
            except Exception as exc:  # noqa: BLE001
                r.error = f"{type(exc).__name__}: {exc}"
                if progress:
                    progress(f"bench: {label}/{r.name}: failed at block {b} ({r.error}); left out")
        if progress and (clock() - t_report > 2.0 or b == blocks - 1):
            t_report = clock()
            progress(f"bench: {label}: block {b + 1}/{blocks}")


def _us(x: Sequence[float], q: float = 50.0) -> float:
    return float(np.percentile(np.asarray(x, float), q) * 1e6)


def peak_rss_mb() -> float:
    """The process's peak resident set so far [MB] (Linux ru_maxrss is in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure_case(case: Case, variants: Sequence[str], settings: Settings,
                 progress: Callable[[str], None] | None = _progress) -> list[dict]:
    """Time the requested variants of a case with the probes in the same rotation; one JSON row per variant."""
    runners: list[Runner] = []
    rows_out: list[dict] = []
    for v in variants:
        try:
            runners.append(case.variants[v]())
        except Exception as exc:  # noqa: BLE001
            msg = f"{type(exc).__name__}: {exc}"
            if progress:
                progress(f"bench: {case.name}/{v}: could not be built ({msg}); left out")
            rows_out.append({"name": case.name, "variant": v, "error": msg})
    probes = [Runner("baseline", _baseline(case.system)), Runner("dynamics", lambda s, d=case.system.dynamics: d(s.q, s.v))]
    if case.rows_probe is not None:
        try:
            rows_fn = case.rows_probe()
            probes.append(Runner("task_rows", rows_fn, lambda out: {"task_rows": out}))
        except Exception as exc:  # noqa: BLE001
            if progress:
                progress(f"bench: {case.name}: no task_rows probe ({exc})")
    if progress:
        progress(f"bench: {case.name} (nv {case.system.nv}): {', '.join(r.name for r in runners)} "
                 f"+ probes, {settings.ticks} ticks each in blocks of {settings.block}")
    with quiet_stdout():
        run_interleaved(runners + probes, case.states, settings, case.name, progress)
    pr = {p.name: p for p in probes if p.error is None and p.times}
    base_us = _us(pr["baseline"].times) if "baseline" in pr else None
    outside = {}
    if "dynamics" in pr:
        outside["dynamics"] = _us(pr["dynamics"].times)
    if "task_rows" in pr:
        outside["task_rows"] = _us(pr["task_rows"].part_times["task_rows"])
    rss = peak_rss_mb()
    extra = case.analyse(case, {r.name: r for r in runners}) if case.analyse else {}
    for r in runners:
        if r.error is not None or not r.times:
            rows_out.append({"name": case.name, "variant": r.name, "error": r.error or "no ticks"})
            continue
        # parts: the outside probes first, then what the tick itself reports (Command.timing) on top
        parts = {"dynamics": None, "task_rows": None, "solve": None}
        if r.meta.get("rnsqp", True):
            parts.update(outside)
        for key, vals in r.part_times.items():
            parts[key] = _us(vals)
        med = _us(r.times)
        known = [parts[k] for k in ("dynamics", "task_rows", "solve") if parts[k] is not None]
        block_meds = [_us(r.times[i:i + settings.block]) for i in range(0, len(r.times), settings.block)]
        row = {"name": case.name, "variant": r.name, "tick_us_median": med, "tick_us_p99": _us(r.times, 99.0),
               "parts_us": parts, "rest_us": med - sum(known) if len(known) == 3 else None,
               "ticks": len(r.times), "nv": case.system.nv, "peak_rss_mb": rss,
               "baseline_us_median": base_us, "probes_us": dict(outside) if r.meta.get("rnsqp", True) else {},
               "block_medians_us": [round(b, 2) for b in block_meds],
               "states": len(case.states), **{k: v for k, v in r.meta.items() if k != "rnsqp"},
               **case.meta, **extra.get(r.name, {})}
        rows_out.append(row)
    return rows_out


# ---- ratios, scaling, output ------------------------------------------------------------------------
def compute_ratios(rows: list[dict]) -> dict:
    """Per case: every variant's median against ``qp`` (``"<v>/qp"``) and ``qp`` against the baseline."""
    out: dict[str, dict[str, float]] = {}
    by_case: dict[str, dict[str, dict]] = {}
    for r in rows:
        if "tick_us_median" in r:
            by_case.setdefault(r["name"], {})[r["variant"]] = r
    for name, vs in by_case.items():
        rat: dict[str, float] = {}
        qp = vs.get("qp")
        if qp is not None:
            for v, r in vs.items():
                if v != "qp":
                    rat[f"{v}/qp"] = r["tick_us_median"] / qp["tick_us_median"]
            if qp.get("baseline_us_median"):
                rat["qp/baseline"] = qp["tick_us_median"] / qp["baseline_us_median"]
        if "tsid" in vs and "placo" in vs:  # the two peer libraries (tsid measured in its own process)
            rat["tsid/placo"] = vs["tsid"]["tick_us_median"] / vs["placo"]["tick_us_median"]
        if rat:
            out[name] = rat
    return out


def scaling(rows: list[dict]) -> dict:
    """Exponent of tick time vs nv over the chain cases, per variant (and for the baseline)."""
    res: dict[str, dict] = {}
    chain_rows = [r for r in rows if r["name"] in CHAINS and "tick_us_median" in r]
    for v in sorted({r["variant"] for r in chain_rows}):
        pts = sorted((r["nv"], r["tick_us_median"]) for r in chain_rows if r["variant"] == v)
        if len({n for n, _ in pts}) >= 2:
            p, c = fit_exponent([n for n, _ in pts], [t for _, t in pts])
            res[v] = {"exponent": p, "coefficient_us": c, "nv": [n for n, _ in pts], "tick_us_median": [t for _, t in pts]}
    # the probes, same for every variant of a case: Pinocchio's crba + nle, and System.dynamics alone
    for label, get in (("baseline", lambda r: r.get("baseline_us_median")),
                       ("dynamics", lambda r: (r.get("parts_us") or {}).get("dynamics"))):
        pts = {r["nv"]: get(r) for r in chain_rows if get(r)}
        if len(pts) >= 2:
            ns = sorted(pts)
            p, c = fit_exponent(ns, [pts[n] for n in ns])
            res[label] = {"exponent": p, "coefficient_us": c, "nv": ns, "tick_us_median": [pts[n] for n in ns]}
    return res


def plot_scaling(fit: dict, path: Path) -> Path:
    """Log-log tick time vs nv with the fitted power laws (matplotlib, no display)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.subplots()
    for v, f in fit.items():
        ns = np.asarray(f["nv"], float)
        line = ax.loglog(ns, f["tick_us_median"], "o", label=f"{v}: nv^{f['exponent']:.2f}")[0]
        nn = np.geomspace(ns.min(), ns.max(), 50)
        ax.loglog(nn, f["coefficient_us"] * nn ** f["exponent"], "-", color=line.get_color(), lw=1)
    ax.set_xlabel("nv (free-floating chain, 6 + hinges)")
    ax.set_ylabel("median tick [us]")
    ax.set_title("rnsqp bench: tick cost vs size (S1 stack)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _fmt(x, spec=".0f") -> str:
    """``format(x, spec)``, or a dash of the same width for None."""
    width = int("".join(c for c in spec.split(".")[0] if c.isdigit()) or 0)
    return f"{'-':>{width}}" if x is None else format(x, spec)


def print_table(rows: list[dict], ratios: dict, fit: dict, out=None) -> None:
    """The results as a text table (stdout by default)."""
    out = out or sys.stdout
    print(f"{'case':<11} {'variant':<11} {'nv':>3} {'median_us':>10} {'p99_us':>9} {'dyn_us':>7} {'rows_us':>8} "
          f"{'solve_us':>9} {'rest_us':>8} {'vs_qp':>6} {'rss_MB':>7}", file=out)
    for r in rows:
        if "tick_us_median" not in r:
            print(f"{r['name']:<11} {r['variant']:<11} error: {r.get('error')}", file=out)
            continue
        p = r.get("parts_us") or {}
        rat = 1.0 if r["variant"] == "qp" else ratios.get(r["name"], {}).get(f"{r['variant']}/qp")
        print(f"{r['name']:<11} {r['variant']:<11} {r.get('nv', '-'):>3} {r['tick_us_median']:10.1f} {r['tick_us_p99']:9.1f} "
              f"{_fmt(p.get('dynamics'), '7.1f')} {_fmt(p.get('task_rows'), '8.1f')} {_fmt(p.get('solve'), '9.1f')} "
              f"{_fmt(r.get('rest_us'), '8.1f')} {_fmt(rat, '6.2f')} {_fmt(r.get('peak_rss_mb'), '7.0f')}"
              + ("  (stored row, other process)" if r.get("variant") == "tsid" else ""), file=out)
    print("\nratios (median against median, same process; a stored tsid row comes from its own process):", file=out)
    for name, rat in ratios.items():
        print(f"  {name:<11} " + "  ".join(f"{k} {v:.2f}" for k, v in rat.items()), file=out)
    if fit:
        print("\nscaling over the chains (median tick = c nv^p, log-log least squares):", file=out)
        for v, f in fit.items():
            pts = ", ".join(f"{n}: {t:.1f}" for n, t in zip(f["nv"], f["tick_us_median"]))
            print(f"  {v:<11} p = {f['exponent']:.2f}   (nv: us) {pts}", file=out)
