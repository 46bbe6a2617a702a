"""``rnsqp bench``'s entry: the cases by name and the run (measurement machinery in :mod:`rnsqp.benchmarks.bench`)."""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

import rnsqp

from .bench import (CASES, CHAINS, DEFAULT_CASES, FULL, QUICK, VARIANTS, Case, Settings, _progress, chain_system,
                    cleaning_case, compute_ratios, default_solver, measure_case, peak_rss_mb, plot_scaling,
                    quiet_stdout, s1_case, scaling)
from .bench_talos import talos_case

def build_case(name: str, settings: Settings, folder: Path) -> Case:
    if name == "space-arm7":
        return s1_case(name, rnsqp.load("space-arm7"), settings)
    if name in CHAINS:
        return s1_case(name, chain_system(CHAINS[name], folder), settings)
    if name == "cleaning":
        return cleaning_case(settings)
    if name == "talos":
        return talos_case(settings)
    raise ValueError(f"unknown bench case {name!r}; cases: {', '.join(CASES)}")


def run_bench(cases: Sequence[str] | None = None, variants: Sequence[str] | None = None, quick: bool = False,
              json_path: str | Path | None = None, plot_path: str | Path | None = None,
              settings: Settings | None = None, ticks: int | None = None, progress: Callable[[str], None] | None = _progress) -> dict:
    """Run the benchmark; returns (and writes to ``json_path``) ``{"cases": [...], "ratios": {...}, ...}``.

    ``ticks``: timed ticks per variant instead of the settings' (the block and warm-up shrink to it).
    ``cases``/``variants``: None = every case / each case's default variants. A requested variant that a case
    does not have is left out of that case with a message on stderr. An existing ``talos``/``tsid`` row in
    ``json_path`` (benchmarks/tsid_talos.py) is kept.
    """
    cases = list(cases or DEFAULT_CASES)
    bad = [c for c in cases if c not in CASES]
    if bad:
        raise ValueError(f"unknown bench case(s) {', '.join(bad)}; cases: {', '.join(CASES)}")
    if variants is not None:
        badv = [v for v in variants if v not in VARIANTS]
        if badv:
            raise ValueError(f"unknown variant(s) {', '.join(badv)}; variants: {', '.join(VARIANTS)}")
    settings = settings or (QUICK if quick else FULL)
    if ticks is not None:
        if ticks < 1:
            raise ValueError(f"--ticks must be >= 1, got {ticks}")
        settings = Settings(ticks=ticks, block=min(settings.block, ticks), warmup=min(settings.warmup, ticks),
                            states=settings.states)
    kept = _kept_rows(json_path)
    rows: list[dict] = []
    skipped: dict[str, str] = {}
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="rnsqp-bench-") as tmp:
        for name in cases:
            if progress:
                progress(f"bench: preparing {name} ...")
            try:
                with quiet_stdout():
                    case = build_case(name, settings, Path(tmp))
            except Exception as exc:  # noqa: BLE001 - e.g. the talos model not available
                skipped[name] = f"{type(exc).__name__}: {exc}"
                if progress:
                    progress(f"bench: {name}: skipped ({skipped[name]})")
                continue
            want = list(case.defaults) if variants is None else [v for v in variants if v in case.variants]
            missing = [] if variants is None else [v for v in variants if v not in case.variants]
            if missing and progress:
                progress(f"bench: {name}: no variant {', '.join(missing)} for this case; left out")
            if want:
                rows.extend(measure_case(case, want, settings, progress))
    tsid = [r for r in kept if r.get("name") == "talos" and r.get("variant") == "tsid"]
    if tsid:
        rows.append(tsid[0])
        _tsid_compare(rows, tsid[0])
    elif "talos" in cases and (variants is None or "tsid" in variants):
        msg = ("talos/tsid: not in the JSON; run `.venv/bin/python benchmarks/tsid_talos.py --json FILE` "
               "(its own TSID environment), then `rnsqp bench --json FILE` again to keep it and add its ratios")
        skipped["talos/tsid"] = msg
        if progress:
            progress("bench: " + msg)
    ratios = compute_ratios(rows)
    fit = scaling(rows)
    doc = {"cases": rows, "ratios": ratios, "scaling": fit, "skipped": skipped,
           "settings": {"ticks": settings.ticks, "block": settings.block, "warmup": settings.warmup,
                        "states": settings.states, "quick": quick},
           "default_solver": str(default_solver()), "peak_rss_mb": peak_rss_mb(),
           "threads_env": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
           "wall_time_s": time.perf_counter() - t_start}
    if fit:
        target = Path(plot_path) if plot_path else (Path(json_path).parent if json_path else Path(".")) / "bench_scaling.png"
        doc["scaling_plot"] = str(plot_scaling(fit, target))
    if json_path:
        p = Path(json_path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(doc, indent=1, default=_json_default) + "\n")
    return doc


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def _kept_rows(json_path) -> list[dict]:
    if not json_path or not Path(json_path).exists():
        return []
    try:
        doc = json.loads(Path(json_path).read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{json_path}: not valid JSON ({exc}); refusing to overwrite it") from exc
    return [r for r in doc.get("cases", []) if isinstance(r, dict)]


def _tsid_compare(rows: list[dict], tsid: dict) -> None:
    """Relative acceleration difference of TSID's stored tick against rnsqp's talos qp row (a report)."""
    qp = next((r for r in rows if r.get("name") == "talos" and r.get("variant") == "qp" and "ddq" in r), None)
    if qp is None or "ddq" not in tsid:
        return
    a, b = np.asarray(tsid["ddq"], float), np.asarray(qp["ddq"], float)
    if a.shape == b.shape:
        tsid["ddq_rel_diff_vs_qp"] = float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12))
