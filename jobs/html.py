"""report.html from a ``rnsqp run all`` folder: summary table, then one section per scenario.

Each section: the paper's claim (equations, figures), the controllers' metrics side by side with every
target marked met / missed and the numbers that decide it, comparison plots (the controllers on the same
axes, from the compact logs) and a snapshot strip per controller. Images are files next to the report
(relative links), so the folder opens offline as it is.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from .claims import CLAIMS, Claim, Plot, Verdict, evaluate, format_value, is_timing, shown
from rnsqp.sim.plots import Series, by_controller
from rnsqp.sims.registry import SCENARIOS

_CORE = ("duration_s", "ticks", "tick_us_median", "nan_ticks", "infeasible_ticks", "qp_vs_closed_form_max")

_CSS = """
body{font-family:sans-serif;max-width:1200px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0;font-size:90%}td,th{border:1px solid #ccc;padding:2px 6px;text-align:left}
th{background:#f3f3f3}.met{background:#d9f2d9}.missed{background:#f8d0d0}.nd{background:#eee;color:#666}
img{max-width:100%;border:1px solid #ddd;margin:2px 0}.strip{display:block}.claim{background:#f7f7fb;padding:.5em;border-left:4px solid #88a}
section{margin-bottom:2.5em}h2{border-bottom:2px solid #ddd}.thumbs img{width:32%}
"""


# marks <body> with how many images decoded and which did not (read by the headless-browser test)
_LOAD_CHECK = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; });
  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); });
  document.body.setAttribute('data-images-loaded', String(ok.length));
  document.body.setAttribute('data-images-broken', bad.map(function (i) { return i.getAttribute('src'); }).join(' '));
});
</script>"""


def load_metrics(out: Path) -> dict[str, dict[str, dict]]:
    """scenario -> controller -> metrics.json of a run-all folder (scenarios in folder order)."""
    res: dict[str, dict[str, dict]] = {}
    for f in sorted(Path(out).glob("*/*/metrics.json")):
        res.setdefault(f.parent.parent.name, {})[f.parent.name] = json.loads(f.read_text())
    return res


def verdicts(name: str, metrics: dict[str, dict], quick: bool) -> list[Verdict]:
    claim = CLAIMS.get(name)
    return [evaluate(t, metrics, quick) for t in claim.targets] if claim else []


def _cls(status: str) -> str:
    return {"met": "met", "missed": "missed"}.get(status, "nd")


def _series(log, p: Plot, key: str | None = None) -> np.ndarray | None:
    key = key or p.key
    if key not in log:
        return None
    y = np.asarray(log[key], dtype=float)
    if p.reduce == "norm":
        y = np.linalg.norm(y.reshape(len(y), -1), axis=1)
    elif p.reduce == "abs":
        y = np.abs(y)
        if y.ndim > 1:  # several components (e.g. two soles): the largest
            y = np.max(y.reshape(len(y), -1), axis=1)
    elif isinstance(p.reduce, int):
        y = y.reshape(len(y), -1)[:, p.reduce]
    return y * p.scale


def comparison_plots(out: Path, name: str, controllers: list[str]) -> list[Path]:
    """One PNG per claim plot: every controller's signal on one axis (from the compact logs)."""
    from matplotlib.figure import Figure

    claim = CLAIMS.get(name)
    if claim is None:
        return []
    logs = {}
    for c in controllers:
        f = out / name / c / "log.npz"
        if f.is_file():
            with np.load(f) as z:
                logs[c] = {k: z[k] for k in z.files}
    paths = []
    for i, p in enumerate(claim.plots):
        fig = Figure(figsize=(6.4, 3.2), layout="constrained")
        ax = fig.add_subplot()

        def y(lg, p=p):
            v = _series(lg, p)
            if v is None or v.ndim != 1:
                return None
            return np.where(v > 0, v, np.nan) if p.logy else v  # zero (exact round-off) has no place on a log axis

        drawn = by_controller(ax, logs, Series(y, style={"lw": 1.2}))
        if p.reference:
            for lg in logs.values():
                r = _series(lg, Plot(p.reference, "", scale=p.scale))
                if r is not None:
                    ax.plot(lg["t"], r, "k:", lw=1.0, label="reference")
                    break
        if not drawn:
            continue
        if p.logy and np.any([np.any(np.isfinite(line.get_ydata())) for line in ax.get_lines()]):
            ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(p.ylabel)
        ax.set_title(p.title or p.key, fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        path = out / name / f"compare_{i}_{p.key.replace('/', '_')}.png"
        fig.savefig(path, dpi=90)
        paths.append(path)
    return paths


def _headline(vs: list[Verdict]) -> tuple[str, str]:
    """(status, number) of the scenario's headline target (the first)."""
    if not vs:
        return "no claim", "–"
    return vs[0].status, format_value(vs[0].value)


def write_report(out: str | Path, quick: bool, failures: dict[str, str] | None = None, wall_s: float | None = None) -> Path:
    """Write ``out/report.html`` from the runs in ``out``; returns its path."""
    out = Path(out)
    failures = failures or {}
    allm = load_metrics(out)
    order = [n for n in SCENARIOS if n in allm] + [n for n in allm if n not in SCENARIOS]
    esc = html.escape
    head = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>rnsqp report</title><style>{_CSS}</style></head><body>",
            "<h1>rnsqp: the paper's scenarios in MuJoCo</h1>",
            f"<p>{'Quick' if quick else 'Full-length'} runs; MuJoCo closed loop at 1 kHz"
            + (f"; the whole run took {wall_s:.0f} s" if wall_s else "") + ". Paper: D. N. Nenchev, "
            "<i>Reaction null space of a multibody system with applications in robotics</i>, Mech. Sci. 4, 97–112, 2013.</p>"]
    summary = ["<h2 id='summary'>Summary</h2><table id='summary-table'><tr><th>scenario</th><th>headline target</th>"
               "<th>headline number</th><th>verdict</th><th>all targets</th></tr>"]
    body = []
    for name in order:
        ms = allm[name]
        scen = SCENARIOS.get(name)
        controllers = [c for c in (scen.controllers if scen else ()) if c in ms] + [c for c in ms if not scen or c not in scen.controllers]
        vs = verdicts(name, ms, quick)
        status, number = _headline(vs)
        counts = {k: sum(v.status == k for v in vs) for k in ("met", "missed", "not decided", "no data")}
        tally = ", ".join(f"{n} {k}" for k, n in counts.items() if n) or "–"
        worst = "missed" if counts["missed"] else "met" if counts["met"] else "nd"
        summary.append(f"<tr><td><a href='#{esc(name)}'>{esc(name)}</a></td><td>{esc(vs[0].target.text() if vs else '–')}</td>"
                       f"<td>{esc(number)}</td><td class='{_cls(status)}'>{esc(status)}</td><td class='{worst}'>{esc(tally)}</td></tr>")
        body.append(_section(out, name, controllers, ms, vs, quick, failures))
    for key, why in failures.items():
        summary.append(f"<tr><td>{esc(key)}</td><td colspan='4' class='missed'>run failed: {esc(why)}</td></tr>")
    summary.append("</table>")
    text = "\n".join(head + summary + [_model_error_section(out)] + body + [_LOAD_CHECK, "</body></html>"])
    path = out / "report.html"
    path.write_text(text, encoding="utf-8")
    return path


def _model_error_section(out: Path) -> str:
    """The model-error study's table (``out/model-error/headlines.json``, :mod:`.model_error_study`), or why
    there is none."""
    esc = html.escape
    s = ["<h2 id='model-error'>Model error</h2>"]
    f = out / "model-error" / "headlines.json"
    if not f.is_file():
        s.append("<p class='nd'>Not run: the study runs with the full-length job (<code>./run.sh</code> without "
                 "<code>--quick</code>; <code>rnsqp run all --no-model-error-study</code> skips it). "
                 "docs/model-error.md has a measured table.</p>")
        return "\n".join(s)
    doc = json.loads(f.read_text())
    errors = doc["errors_pct"]
    s.append("<p>The controller plans with masses, centres of mass and rotational inertias off by up to P % (one "
             f"seeded draw per body, seed {doc['seed']}); MuJoCo simulates the file as written. Each scenario's "
             "headline metric (its first target) from a run at the scenario's quick duration; – where that run "
             "cannot decide it or the point failed.</p>")
    s.append("<table id='model-error-table'><tr><th>scenario</th><th>headline (controller)</th>"
             + "".join(f"<th>{p:g} %</th>" for p in errors) + "<th>nan / infeasible ticks</th></tr>")
    for r in doc["rows"]:
        bad = ", ".join(f"{'?' if n is None else n}/{'?' if i is None else i}" for n, i in r["bad_ticks"])
        s.append(f"<tr><td><a href='#{esc(r['scenario'])}'>{esc(r['scenario'])}</a></td>"
                 f"<td>{esc(r['metric'])} ({esc(r['controller'])})</td>"
                 + "".join(f"<td>{esc(format_value(v))}</td>" for v in r["values"]) + f"<td>{esc(bad)}</td></tr>")
    s.append("</table>")
    return "\n".join(s)


def _section(out: Path, name: str, controllers: list[str], ms: dict[str, dict], vs: list[Verdict], quick: bool,
             failures: dict[str, str]) -> str:
    esc = html.escape
    claim: Claim | None = CLAIMS.get(name)
    scen = SCENARIOS.get(name)
    s = [f"<section id='{esc(name)}' class='scenario'><h2>{esc(name)}</h2>"]
    if scen is not None:
        s.append(f"<p>{esc(scen.description)} (robot <code>{esc(scen.robot)}</code>)</p>")
    if claim is not None:
        s.append(f"<p class='claim'><b>The paper's claim</b> ({esc(claim.paper)}): {esc(claim.claim)}</p>")
        s.append("<table class='targets'><tr><th>target</th><th>verdict</th><th>the numbers that decide it</th><th>note</th></tr>")
        for v in vs:
            s.append(f"<tr><td>{esc(v.target.text())}</td><td class='{_cls(v.status)}'>{esc(v.status)}</td>"
                     f"<td>{esc(v.detail)}</td><td>{esc(v.target.note)}</td></tr>")
        s.append("</table>")
    else:
        s.append("<p class='claim'>No entry in jobs/claims.py: metrics only, no verdict.</p>")
    # metrics side by side
    keys = list(_CORE) + list(shown(name, scen.targets if scen else None))
    if claim is not None:
        keys += [k for k in claim.better]
    keys = [k for k in dict.fromkeys(keys) if any(k in ms[c] for c in controllers)]
    s.append("<table class='metrics'><tr><th>metric</th>" + "".join(f"<th>{esc(c)}</th>" for c in controllers) + "</tr>")
    for k in keys:
        note = " <small>(timing)</small>" if is_timing(k) else ""
        s.append(f"<tr><td>{esc(k)}{note}</td>" + "".join(f"<td>{esc(format_value(ms[c].get(k)))}</td>" for c in controllers) + "</tr>")
    s.append("</table>")
    for key, why in failures.items():
        if key.startswith(name + "/"):
            s.append(f"<p class='missed'>{esc(key)} failed: {esc(why)}</p>")
    plots = comparison_plots(out, name, controllers)
    if plots:
        s.append("<h3>Comparison</h3><div class='thumbs'>" + "".join(
            f"<img src='{esc(p.relative_to(out).as_posix())}' alt='{esc(p.stem)}'>" for p in plots) + "</div>")
    strips = [(c, out / name / c / "snapshots.png") for c in controllers]
    strips = [(c, p) for c, p in strips if p.is_file()]
    if strips:
        s.append("<h3>Snapshots</h3>")
        for c, p in strips:
            t = ""
            f = out / name / c / "log.npz"
            if f.is_file():
                with np.load(f) as z:
                    if "snapshot_t" in z.files:
                        t = " at t = " + ", ".join(f"{x:.2f}" for x in z["snapshot_t"]) + " s"
            s.append(f"<p>{esc(c)}{esc(t)}</p><img class='strip' src='{esc(p.relative_to(out).as_posix())}' alt='{esc(name)} {esc(c)} snapshots'>")
    for c in controllers:
        err = ms[c].get("snapshot_error")
        if err:
            s.append(f"<p class='nd'>{esc(c)}: no snapshots ({esc(err)})</p>")
    s.append("</section>")
    return "\n".join(s)
