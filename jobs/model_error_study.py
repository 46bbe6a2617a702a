"""The model-error study of the main job: every scenario's headline under 0, 2, 5 and 10 % model error.

The controller plans with masses, centres of mass and rotational inertias off by up to P % (:mod:`rnsqp.model_error`,
one seeded draw); MuJoCo simulates the robot file as written. Each scenario's headline target (the first of its
claim, ``jobs/claims.py``) is read from a run of that target's controller at the scenario's quick duration, the
sweep's points (:func:`.sweep.run_grid`: retried once, resumed, failures reported). ``rnsqp run all`` runs it
after the full-length scenarios and ``report.html`` shows its table (``TABLE``); docs/model-error.md
discusses one such table, with the balance pushes survived at their limit (bisections) under model error.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from .claims import CLAIMS
from .sweep import check_spec, point_id, points, run_grid

ERRORS_PCT = (0.0, 2.0, 5.0, 10.0)
SEED = 0
FOLDER = "model-error"  # under the run-all output folder
TABLE = "headlines.json"  # the table, in FOLDER: {"errors_pct", "seed", "rows": [{"scenario", "metric", "controller", "values", ...}]}


def _headline(name: str) -> tuple[str, str]:
    """(metric, controller) of a scenario's headline target."""
    t = CLAIMS[name].targets[0]
    return t.metric, t.controller


def spec(names: list[str], errors: tuple[float, ...] = ERRORS_PCT) -> list[dict]:
    """One checked sweep spec per headline controller (the grid is a product: a spec groups the scenarios
    whose headline is read from the same controller)."""
    groups: dict[str, list[str]] = {}
    for n in names:
        if n in CLAIMS:
            groups.setdefault(_headline(n)[1], []).append(n)
    return [check_spec({"grid": {"scenario": ns, "controller": [c], "model_error": list(errors), "seed": [SEED]},
                        "output": {}}, "the model-error study") for c, ns in groups.items()]


def run_study(out: str | Path, names: list[str], workers: int = 2, progress: bool = True,
              errors: tuple[float, ...] = ERRORS_PCT) -> int:
    """Run the study into ``out/model-error`` and write its table there (``TABLE``, what report.html shows);
    0 if every point ran (a point failing twice is reported and its cells read None)."""
    code = 0
    for s in spec(names, errors):
        c, _ = run_grid(s, Path(out) / FOLDER, workers=workers, progress=progress)
        code = max(code, c)
    doc = {"errors_pct": list(errors), "seed": SEED,
           "rows": [{**asdict(r), "values": [r.values[e] for e in errors], "bad_ticks": [r.bad_ticks[e] for e in errors]}
                    for r in table(out, names, errors)]}
    (Path(out) / FOLDER / TABLE).write_text(json.dumps(doc, indent=2) + "\n")
    return code


@dataclass
class Row:
    """One scenario of the study: its headline metric and controller, the value at each error [%] (None:
    not measured or failed), and the nan / infeasible tick counts of each run."""

    scenario: str
    metric: str
    controller: str
    values: dict[float, object]
    bad_ticks: dict[float, tuple[int | None, int | None]]
    runs: int = 0  # points with a result (a failed point has none: its cells read None)


def table(out: str | Path, names: list[str], errors: tuple[float, ...] = ERRORS_PCT) -> list[Row]:
    """The study's rows from the points in ``out/model-error``, for the scenarios of ``names`` it ran (empty if
    the study did not run)."""
    folder = Path(out) / FOLDER / "points"
    if not folder.is_dir():
        return []
    rows = []
    for s in spec(names, errors):
        by_scenario: dict[str, Row] = {}
        for p in points(s):
            metric, controller = _headline(p["scenario"])
            row = by_scenario.setdefault(p["scenario"], Row(p["scenario"], metric, controller, {}, {}))
            f = folder / point_id(p) / "metrics.json"
            m = json.loads(f.read_text()) if f.is_file() else {}
            row.values[p["model_error"]] = m.get(metric)
            row.bad_ticks[p["model_error"]] = (m.get("nan_ticks"), m.get("infeasible_ticks"))
            row.runs += bool(m)
        rows.extend(r for r in by_scenario.values() if r.runs)  # a scenario the study did not include: no row
    order = {n: i for i, n in enumerate(names)}
    return sorted(rows, key=lambda r: order.get(r.scenario, len(order)))
