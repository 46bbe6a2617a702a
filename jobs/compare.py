"""``rnsqp compare BASELINE_DIR RESULTS_DIR [--tolerance FILE] [--update]``: the regression gate.

Both folders have the ``rnsqp run all`` layout (``NAME/CONTROLLER/metrics.json``). Metric by metric, run
by run, a change is *better* or *worse* in the direction jobs/claims.py declares for that metric
(``Claim.better``: "lower", "higher", or "|lower|" for a signed error; plus the common ``nan_ticks``, ``infeasible_ticks``, ``qp_vs_closed_form_max``); a
worse change beyond the tolerance is a **regression** and the command exits 1. A run of the baseline
missing from the results is a regression too. Metrics with no declared direction are listed when they
changed beyond tolerance but never fail; timing metrics (``tick_us_*``, wall times) are never compared —
they measure the machine, not the controller.

Tolerance of a metric: ``max(rel * |baseline|, abs)``. Default ``rel`` = :data:`DEFAULT_REL` (5 %): the
quick runs are deterministic (fixed-step MuJoCo, deterministic solvers, no random seeds), so on one machine
a rerun reproduces every metric exactly; across CPUs, BLAS builds and Python versions round-off changes
them by far less than 1e-6 relative in the smooth scenarios. 5 % is well above that and well below what a
change of behaviour makes (the targets' margins are factors of 5 to 100). ``abs`` defaults to the
metric's round-off floor from jobs/claims.py (e.g. 1e-5 deg for a base attitude that is ~1e-8 deg), so a
metric that is numerically zero cannot fail on noise. A TOML file overrides both::

    [default]
    rel = 0.05
    [metrics]                       # any scenario
    foot_tilt_max_deg = { rel = 0.1, abs = 0.001 }
    ["space-arm7"]                  # one scenario
    base_attitude_max_deg = { abs = 1e-4 }

``--update`` copies RESULTS_DIR's metrics (timing keys removed) over BASELINE_DIR: the one command for a
deliberate change.
"""

from __future__ import annotations

import json
import math
import shutil
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .claims import directions, floors, is_timing

DEFAULT_REL = 0.05


@dataclass(frozen=True)
class Change:
    scenario: str
    controller: str
    metric: str
    baseline: object
    result: object
    verdict: str  # "better", "worse", "REGRESSION", "changed" (no direction), "missing"
    tolerance: float | None


def load(folder: str | Path) -> dict[tuple[str, str], dict]:
    """(scenario, controller) -> metrics of a run-all folder; ValueError naming the folder if it has none."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: no such folder")
    out = {}
    for f in sorted(folder.glob("*/*/metrics.json")):
        try:
            out[(f.parent.parent.name, f.parent.name)] = json.loads(f.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{f}: not JSON ({exc})") from exc
    if not out:
        raise ValueError(f"{folder}: no NAME/CONTROLLER/metrics.json in it (is it a `rnsqp run all` folder?)")
    return out


@dataclass(frozen=True)
class Tolerances:
    rel: float = DEFAULT_REL
    metrics: dict | None = None
    scenarios: dict | None = None

    @staticmethod
    def read(path: str | Path | None) -> "Tolerances":
        if path is None:
            return Tolerances()
        path = Path(path)
        try:
            doc = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ValueError(f"{path}: cannot read the tolerance file ({exc})") from exc
        default = doc.pop("default", {})
        for k in default:
            if k != "rel":
                raise ValueError(f"{path}: [default] takes only rel, not {k!r}")
        metrics = doc.pop("metrics", {})
        for where, table in [("metrics", metrics), *doc.items()]:
            if not isinstance(table, dict):
                raise ValueError(f"{path}: {where!r} must be a table of metric = {{rel, abs}}")
            for m, spec in table.items():
                if not isinstance(spec, dict) or set(spec) - {"rel", "abs"}:
                    raise ValueError(f"{path}: [{where}] {m}: give a table with rel and/or abs")
        return Tolerances(float(default.get("rel", DEFAULT_REL)), metrics, doc)

    def of(self, scenario: str, metric: str) -> tuple[float, float]:
        """(rel, abs) for ``metric`` of ``scenario``."""
        rel, ab = self.rel, floors(scenario).get(metric, 0.0)
        for table in ((self.metrics or {}).get(metric), (self.scenarios or {}).get(scenario, {}).get(metric)):
            if table:
                rel, ab = float(table.get("rel", rel)), float(table.get("abs", ab))
        return rel, ab


def _number(x):
    if isinstance(x, bool):
        return float(x)
    if isinstance(x, (int, float)) and math.isfinite(x):
        return float(x)
    return None


def compare(baseline: dict, results: dict, tol: Tolerances | None = None) -> list[Change]:
    """Every change between two loaded folders (see :func:`load`) that is beyond tolerance, or missing."""
    tol = tol or Tolerances()
    changes = []
    for (scen, ctrl), base in baseline.items():
        res = results.get((scen, ctrl))
        if res is None:
            changes.append(Change(scen, ctrl, "(run)", "present", "missing", "missing", None))
            continue
        dirs = directions(scen)
        for metric, b in base.items():
            if is_timing(metric):
                continue
            bn, r = _number(b), res.get(metric)
            if bn is None:
                continue  # text, lists and null in the baseline: descriptive, not compared
            rn = _number(r)
            direction = dirs.get(metric)
            rel, ab = tol.of(scen, metric)
            t = max(rel * abs(bn), ab)
            if rn is None:  # a number became null (e.g. never settled) or vanished
                changes.append(Change(scen, ctrl, metric, b, r, "REGRESSION" if direction else "changed", t))
                continue
            d = rn - bn
            if abs(d) <= t:
                continue
            if direction is None:
                changes.append(Change(scen, ctrl, metric, b, r, "changed", t))
            else:
                if direction == "|lower|":  # a signed error: closer to zero is better
                    d = abs(rn) - abs(bn)
                    if abs(d) <= t:
                        continue
                worse = d > 0 if direction in ("lower", "|lower|") else d < 0
                changes.append(Change(scen, ctrl, metric, b, r, "REGRESSION" if worse else "better", t))
    return changes


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def print_changes(changes: list[Change], n_runs: int, file=sys.stdout) -> None:
    if not changes:
        print(f"no change beyond tolerance in {n_runs} runs", file=file)
        return
    print(f"{'scenario':<26} {'controller':<12} {'metric':<34} {'baseline':>12} {'result':>12} {'tol':>9}  verdict",
          file=file)
    for c in sorted(changes, key=lambda c: (c.verdict != "REGRESSION", c.verdict != "missing", c.scenario, c.controller)):
        print(f"{c.scenario:<26} {c.controller:<12} {c.metric:<34} {_fmt(c.baseline):>12} {_fmt(c.result):>12} "
              f"{_fmt(c.tolerance) if c.tolerance is not None else '-':>9}  {c.verdict}", file=file)


def update(baseline_dir: str | Path, results_dir: str | Path) -> int:
    """Replace the baseline's metrics with the results' (timing keys dropped). Returns the runs written."""
    results = load(results_dir)
    base = Path(baseline_dir)
    if base.exists():
        for f in base.glob("*/*/metrics.json"):
            f.unlink()
        for d in sorted(base.glob("*/*"), reverse=True):
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()
    for (scen, ctrl), m in results.items():
        out = base / scen / ctrl
        out.mkdir(parents=True, exist_ok=True)
        kept = {k: v for k, v in m.items() if not is_timing(k)}
        (out / "metrics.json").write_text(json.dumps(kept, indent=2, sort_keys=True) + "\n")
    for d in base.glob("*"):
        if d.is_dir() and not any(d.iterdir()):
            shutil.rmtree(d)
    return len(results)


def cmd_compare(args) -> int:
    try:
        if args.update:
            n = update(args.baseline, args.results)
            print(f"baseline {args.baseline} updated from {args.results} ({n} runs)")
            return 0
        tol = Tolerances.read(args.tolerance)
        base, res = load(args.baseline), load(args.results)
    except ValueError as exc:
        print(f"rnsqp compare: {exc}", file=sys.stderr)
        return 2
    changes = compare(base, res, tol)
    print_changes(changes, len(base))
    for key in sorted(set(res) - set(base)):
        print(f"new run (not in the baseline): {key[0]}/{key[1]}")
    bad = [c for c in changes if c.verdict in ("REGRESSION", "missing")]
    if bad:
        print(f"{len(bad)} regression(s) beyond tolerance")
        return 1
    print("no regression")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("compare", help="regression gate: metrics of RESULTS_DIR against BASELINE_DIR")
    p.add_argument("baseline", metavar="BASELINE_DIR", help="a `rnsqp run all` folder (or the repository's baseline/)")
    p.add_argument("results", metavar="RESULTS_DIR", help="a `rnsqp run all` folder")
    p.add_argument("--tolerance", metavar="FILE", help="TOML tolerances (see jobs/compare.py); default 5 %% relative")
    p.add_argument("--update", action="store_true", help="write RESULTS_DIR's metrics as the new baseline")
    p.set_defaults(func=cmd_compare)
