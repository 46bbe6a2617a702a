"""``rnsqp report``'s scenario part: every scenario with every controller, and out/report.md."""

from __future__ import annotations

import sys
import traceback
from pathlib import Path

from rnsqp.sims.registry import SCENARIOS

from .claims import format_value, shown

_CORE = ("duration_s", "ticks", "tick_us_median", "qp_vs_closed_form_max", "nan_ticks", "infeasible_ticks")


def _fmt(x) -> str:
    return format_value(x, 3)


def run_all(out: Path, quick: bool) -> int:
    """Run every scenario with every controller into out/<name>-<controller>/; write out/report.md.

    Returns 1 if any run produced NaN ticks or failed, else 0.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    code = 0
    lines = ["# rnsqp scenario report", "", f"Runs: {'quick' if quick else 'full-length'}. "
             "Each run: MuJoCo closed loop at 1 kHz; metrics.json, log.npz and plots in `<scenario>-<controller>/`.", ""]
    for name, scen in SCENARIOS.items():
        duration = scen.quick_duration_s if quick else scen.duration_s
        lines += [f"## {name}", "", scen.description, ""]
        notes = shown(name, scen.targets)
        keys = list(notes)
        header = ["controller", *_CORE, *keys]
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for c in scen.controllers:
            sys.stderr.write(f"{name} / {c} ({duration:g} s)\n")
            try:
                run = scen.run(controller=c, duration=duration, out=out / f"{name}-{c}", progress=True)
                m = run.metrics
            except Exception as exc:  # one failing run must not hide the others
                traceback.print_exc()
                code = 1
                lines.append(f"| {c} | FAILED: {type(exc).__name__}: {exc} |")
                continue
            if m.get("nan_ticks"):
                code = 1
            lines.append("| " + " | ".join([c] + [_fmt(m.get(k)) for k in (*_CORE, *keys)]) + " |")
        lines += ["", "Targets and reported metrics: " + "; ".join(f"`{k}` {v}" for k, v in notes.items()), ""]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    print(f"scenario report written to {out / 'report.md'}")
    return code
