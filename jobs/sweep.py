"""``rnsqp sweep SPEC.toml [--out DIR] [--workers N] [--scheduler ADDRESS]``: a grid of scenario runs.

The spec names the grid; every combination is one run (a *point*)::

    [grid]
    scenario = ["space-attitude"]          # one or more scenario names
    controller = ["qp", "none"]            # default: each scenario's own controllers
    duration = [1.0, 2.0]                  # simulated seconds (default: the scenario's quick duration); "full":
                                           # the scenario's full length, with its push bisection where it has one
    model_error = [0, 5]                   # % error of the controller's inertial parameters (rnsqp.model_error)
    seed = [0, 1]                          # its random draw (with model_error only)
    [grid.params]                          # keyword arguments of the scenario's run function, each a list
    null_damping = [10.0, 20.0]
    [output]
    metrics = ["base_attitude_final_deg"]  # table columns (default: every numeric metric)
    plot = ["base_attitude_final_deg"]     # one PNG per metric, against the first axis that varies

Points run in local worker processes (``--workers``, default 2) or, with ``--scheduler tcp://HOST:PORT``,
on a Dask distributed cluster (the workers must have rnsqp installed). Each point writes
``DIR/points/<id>/metrics.json``; a point whose file exists is not run again (the sweep resumes), its id
a hash of the point, so editing the grid keeps the points already done. A point that fails is run once
more (a point whose worker process died counts as failed); a point that fails twice is reported (stderr, ``DIR/failures.json`` and a ``failed`` row in the CSV
with the error) and the command exits 1 — nothing is dropped silently. Results: ``DIR/sweep.csv`` (or with
``--format parquet`` ``DIR/sweep.parquet``, typed columns, nulls where the CSV has empty cells), one row per
point in grid order, and ``DIR/<metric>.png``. The execution (:class:`.executor.Executor`) is the one the
push bisections use for their trials (``rnsqp run NAME --workers N``).
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import sys
import time
import tomllib
import traceback
from pathlib import Path

from .executor import Executor, lost_result

AXES = ("scenario", "controller", "duration", "model_error", "seed")  # model_error [%], seed: rnsqp.model_error
FULL = "full"  # a duration: the scenario's full length


def read_spec(path: str | Path) -> dict:
    """The spec file as a dict, checked (:func:`check_spec`)."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the sweep spec ({exc})") from exc
    return check_spec(doc, str(path))


def check_spec(doc: dict, path: str = "sweep spec") -> dict:
    """A spec (the TOML's tables as a dict) checked: unknown keys, scenarios, controllers and parameters are
    errors naming them and ``path`` (where the spec comes from)."""
    from rnsqp.sims.registry import SCENARIOS  # here, not at import: every `rnsqp` command registers this module
    for k in doc:
        if k not in ("grid", "output"):
            raise ValueError(f"{path}: unknown table [{k}] (have [grid], [output])")
    grid = dict(doc.get("grid", {}))
    for k in grid:
        if k not in (*AXES, "params"):
            raise ValueError(f"{path}: [grid] has no key {k!r} (keys: {', '.join(AXES)}, params)")
    if "scenario" not in grid:
        raise ValueError(f"{path}: [grid] needs scenario = [...]")
    for k in AXES:
        if k in grid and not isinstance(grid[k], list):
            grid[k] = [grid[k]]
    for v in grid.get("duration", []):
        if not (v == FULL or isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0):
            raise ValueError(f"{path}: [grid] duration values are seconds > 0 or {FULL!r}, got {v!r}")
    for v in grid.get("model_error", []):
        if not (isinstance(v, (int, float)) and 0 <= v < 100):
            raise ValueError(f"{path}: [grid] model_error values are percentages in [0, 100), got {v!r}")
    for s in grid["scenario"]:
        if s not in SCENARIOS:
            raise ValueError(f"{path}: no scenario {s!r} (scenarios: {', '.join(SCENARIOS)})")
    params = grid.get("params", {})
    for p, vals in params.items():
        if not isinstance(vals, list) or not vals:
            raise ValueError(f"{path}: [grid.params] {p} must be a non-empty list")
    out = doc.get("output", {})
    for k in out:
        if k not in ("metrics", "plot"):
            raise ValueError(f"{path}: [output] has no key {k!r} (keys: metrics, plot)")
    return {"grid": grid, "output": out}


def points(spec: dict) -> list[dict]:
    """Every point of the grid, in order: {"scenario", "controller", "duration", "params"}."""
    from rnsqp.sims.registry import SCENARIOS
    grid = spec["grid"]
    params = grid.get("params", {})
    names = list(params)
    out = []
    for scen in grid["scenario"]:
        controllers = grid.get("controller") or list(SCENARIOS[scen].controllers)
        for c in controllers:
            if c not in SCENARIOS[scen].controllers:
                raise ValueError(f"scenario {scen!r} has no controller {c!r} (controllers: "
                                 f"{', '.join(SCENARIOS[scen].controllers)})")
        durations = grid.get("duration") or [SCENARIOS[scen].quick_duration_s]
        errors = grid.get("model_error") or [None]  # None: no model-error axis (the point id stays as before)
        seeds = grid.get("seed") or [0]
        for c, d, e, seed, combo in itertools.product(controllers, durations, errors, seeds,
                                                      itertools.product(*(params[n] for n in names))):
            p = {"scenario": scen, "controller": c, "duration": d if d == FULL else float(d),
                 "params": dict(zip(names, combo))}
            if e is not None:
                p["model_error"], p["seed"] = float(e), int(seed)
            out.append(p)
    return out


def point_id(p: dict) -> str:
    text = json.dumps(p, sort_keys=True)
    return f"{p['scenario']}-{p['controller']}-" + hashlib.sha1(text.encode()).hexdigest()[:10]


def run_point(p: dict, out_dir: str) -> dict:
    """Run one point into ``out_dir/points/<id>/``; returns {"id", "ok", "metrics" | "error"}. Never raises."""
    import os
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from .runall import run_one

    pid = point_id(p)
    folder = Path(out_dir) / "points" / pid
    try:
        error = (p["model_error"], p["seed"]) if "model_error" in p else None
        full = p["duration"] == FULL  # run_one's full length: duration None, not quick (a bisection if any)
        m = run_one(p["scenario"], p["controller"], folder, quick=not full, duration=None if full else p["duration"],
                    params=p["params"], progress=False, render=False, model_error=error)
        return {"id": pid, "ok": True, "metrics": m}
    except Exception as exc:
        return {"id": pid, "ok": False, "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}


def _done(out: Path, p: dict) -> dict | None:
    f = out / "points" / point_id(p) / "metrics.json"
    if f.is_file():
        try:
            return json.loads(f.read_text())
        except json.JSONDecodeError:
            return None  # a half-written file: run the point again
    return None


def _execute(todo: list[dict], out: Path, workers: int, scheduler: str | None) -> list[dict]:
    """Run ``todo`` (points) and return their results in order, locally or on the Dask scheduler."""
    with Executor(workers, scheduler) as ex:
        return ex.map(run_point, todo, str(out), lost=lambda p, why: {"id": point_id(p), **lost_result(p, why)})


def run_sweep(spec_path: str | Path, out: str | Path | None = None, workers: int = 2, scheduler: str | None = None,
              progress: bool = True, fmt: str = "csv") -> tuple[int, Path]:
    """Run the sweep of ``spec_path`` into ``out`` (default: next to the spec, ``<spec stem>-sweep/``); the table
    as ``fmt``: ``csv`` (``sweep.csv``) or ``parquet`` (``sweep.parquet``).

    Returns (exit code, path of the table): 0 when every point ran, 1 when a point failed twice.
    """
    spec = read_spec(spec_path)
    out = Path(out) if out else Path(spec_path).with_suffix("").parent / (Path(spec_path).stem + "-sweep")
    return run_grid(spec, out, workers, scheduler, progress, fmt)


def run_grid(spec: dict, out: str | Path, workers: int = 2, scheduler: str | None = None, progress: bool = True,
             fmt: str = "csv") -> tuple[int, Path]:
    """:func:`run_sweep` for a checked spec (:func:`check_spec`) into ``out``."""
    if fmt not in ("csv", "parquet"):
        raise ValueError(f"table format must be csv or parquet, got {fmt!r}")
    pts = points(spec)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict] = {}
    for p in pts:
        m = _done(out, p)
        if m is not None:
            results[point_id(p)] = {"ok": True, "metrics": m}
    todo = [p for p in pts if point_id(p) not in results]
    t0 = time.perf_counter()
    if progress:
        print(f"sweep: {len(pts)} points, {len(pts) - len(todo)} already done, {len(todo)} to run "
              f"({'scheduler ' + scheduler if scheduler else f'{workers} local worker(s)'})", file=sys.stderr)
    errors: dict[str, list[str]] = {}
    for attempt in (1, 2):  # a failing point is retried once
        res = _execute(todo, out, workers, scheduler)
        retry = []
        for p, r in zip(todo, res):
            if r["ok"]:
                results[r["id"]] = r
            else:
                errors.setdefault(r["id"], []).append(r["error"])
                print(f"sweep: point {r['id']} failed (attempt {attempt}): {r['error']}", file=sys.stderr)
                retry.append(p)
        todo = retry
        if not todo:
            break
    failed = {point_id(p): errors[point_id(p)] for p in todo}
    (out / "failures.json").write_text(json.dumps(failed, indent=2) + "\n")
    csv_path = write_table(out, pts, results, failed, spec["output"].get("metrics"), fmt)
    for metric in spec["output"].get("plot", []):
        plot_metric(out, pts, results, metric)
    if progress:
        print(f"sweep: {len(pts) - len(failed)}/{len(pts)} points in {time.perf_counter() - t0:.0f} s; "
              f"table {csv_path}" + (f"; {len(failed)} FAILED (see failures.json)" if failed else ""), file=sys.stderr)
    return (1 if failed else 0), csv_path


def _numeric(x) -> bool:
    return isinstance(x, (int, float, bool)) and (not isinstance(x, float) or math.isfinite(x))


def table_rows(pts: list[dict], results: dict, failed: dict, metrics: list[str] | None) -> tuple[list[str], list[list]]:
    """The table's header and rows: the point's id, axes and parameters, status, error, then the metrics (None:
    not measured, a failed point, or an axis the point has not)."""
    param_names = list(dict.fromkeys(k for p in pts for k in p["params"]))
    if metrics is None:
        metrics = list(dict.fromkeys(k for r in results.values() for k, v in r["metrics"].items()
                                     if _numeric(v) and k != "run_all_wall_s"))
    header = ["id", *AXES, *param_names, "status", "error", *metrics]
    rows = []
    for p in pts:
        pid = point_id(p)
        r = results.get(pid)
        row = [pid, *(p.get(a) for a in AXES), *(p["params"].get(n) for n in param_names)]
        if r is None:
            row += ["failed", " | ".join(failed.get(pid, ["not run"]))] + [None] * len(metrics)
        else:
            row += ["ok", ""] + [r["metrics"].get(m) for m in metrics]
        rows.append(row)
    return header, rows


def write_table(out: Path, pts: list[dict], results: dict, failed: dict, metrics: list[str] | None,
                fmt: str = "csv") -> Path:
    """``out/sweep.csv`` (empty cell: None) or ``out/sweep.parquet`` (typed columns, None as null)."""
    header, rows = table_rows(pts, results, failed, metrics)
    if fmt == "parquet":
        return write_parquet(out / "sweep.parquet", header, rows)
    if fmt != "csv":
        raise ValueError(f"table format must be csv or parquet, got {fmt!r}")
    path = out / "sweep.csv"
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([["" if v is None else v for v in row] for row in rows])
    return path


def write_parquet(path: Path, header: list[str], rows: list[list]) -> Path:
    """One Parquet file, a column per header entry, its type inferred from the values (pyarrow); a column whose
    values share no type (e.g. a metric that is a bool in one run, a number in another) is written as text,
    with a warning naming it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = {}
    for k, name in enumerate(header):
        values = [row[k] for row in rows]
        try:
            columns[name] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            print(f"sweep: column {name!r} mixes types; written to {path.name} as text", file=sys.stderr)
            columns[name] = pa.array([None if v is None else json.dumps(v) for v in values], pa.string())
    pq.write_table(pa.table(columns), path)
    return path


def plot_metric(out: Path, pts: list[dict], results: dict, metric: str) -> Path | None:
    """``metric`` against the first varying numeric axis (duration, model error, a parameter), one line per other
    combination."""
    from matplotlib.figure import Figure

    rows = []
    for p in pts:
        r = results.get(point_id(p))
        if r is not None:
            rows.append({**{a: p[a] for a in AXES if a in p}, **p["params"], "_y": r["metrics"].get(metric)})
    keys = [k for k in rows[0] if k != "_y"] if rows else []
    varying = [k for k in keys if len({json.dumps(r[k]) for r in rows}) > 1]
    numeric_axes = [k for k in varying if all(isinstance(r[k], (int, float)) for r in rows)]
    if not rows or not numeric_axes:
        return None
    x = numeric_axes[0]
    fig = Figure(figsize=(6.4, 4), layout="constrained")
    ax = fig.add_subplot()
    groups: dict[str, list] = {}
    for r in rows:
        label = ", ".join(f"{r[k]}" for k in varying if k != x) or metric
        groups.setdefault(label, []).append(r)
    for label, rs in groups.items():
        rs = sorted(rs, key=lambda r: r[x])
        ys = [r["_y"] if _numeric(r["_y"]) else float("nan") for r in rs]
        ax.plot([r[x] for r in rs], ys, "o-", label=label)
    ax.set_xlabel(x)
    ax.set_ylabel(metric)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    path = out / f"{metric}.png"
    fig.savefig(path, dpi=90)
    return path


def cmd_sweep(args) -> int:
    try:
        code, _ = run_sweep(args.spec, args.out, workers=args.workers, scheduler=args.scheduler, fmt=args.format)
    except ValueError as exc:
        print(f"rnsqp sweep: {exc}", file=sys.stderr)
        return 2
    return code


def register(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="a grid of scenario runs (local processes or a Dask cluster) -> CSV or Parquet, plots")
    p.add_argument("spec", metavar="SPEC.toml", help="the grid (see jobs/sweep.py)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: <spec>-sweep/ next to the spec)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv",
                   help="the table: DIR/sweep.csv (default) or DIR/sweep.parquet (typed columns)")
    p.set_defaults(func=cmd_sweep)
