"""Command line: ``rnsqp list``, ``rnsqp models --check [--json FILE]``, ``rnsqp report``, ``rnsqp bench``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .modelcheck import TOLERANCE, check_model
from .system import list_robots, load


def _progress(i: int, n: int, label: str) -> None:
    if not sys.stderr.isatty():
        return
    width = 24
    done = int(width * i / max(n, 1))
    sys.stderr.write(f"\r[{'#' * done}{'.' * (width - done)}] {i}/{n} {label:<28}")
    sys.stderr.flush()
    if i == n:
        sys.stderr.write("\n")


def cmd_list(_args: argparse.Namespace) -> int:
    print("robots:")
    for name in list_robots():
        sys_ = load(name)
        parts = ", ".join(sys_.partitions) or "-"
        print(f"  {name:<26} nv={sys_.nv:<3} nu={sys_.nu:<3} partitions: {parts}")
    scenarios = _scenarios()
    if scenarios:
        print("scenarios:")
        for name, controllers in scenarios.items():
            print(f"  {name:<26} controllers: {', '.join(controllers)}")
    return 0


def _scenarios() -> dict[str, list[str]]:
    try:
        from rnsqp.sims import registry  # the CLI is the one engine module allowed to reach above it
    except ImportError:
        return {}
    return {name: list(s.controllers) for name, s in registry.SCENARIOS.items()}


def run_model_check(states: int, json_path: str | None) -> tuple[int, dict]:
    names = list_robots()
    rows = []
    print(f"{'robot':<26} {'mass_matrix_err':>16} {'bias_err':>12} {'jacobian_err':>13}")
    for i, name in enumerate(names):
        _progress(i, len(names), name)
        res = check_model(load(name), states=states)
        rows.append({"name": name, "mass_matrix_err": res.mass_matrix_err, "bias_err": res.bias_err,
                     "jacobian_err": res.jacobian_err})
        if sys.stderr.isatty():
            sys.stderr.write("\r" + " " * 64 + "\r")
        print(f"{name:<26} {res.mass_matrix_err:16.2e} {res.bias_err:12.2e} {res.jacobian_err:13.2e}")
    worst = max((max(r["mass_matrix_err"], r["bias_err"], r["jacobian_err"]) for r in rows), default=0.0)
    report = {"robots": rows, "worst": worst, "tolerance": TOLERANCE, "states": states}
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(report, indent=2))
    ok = worst <= TOLERANCE
    print(f"worst relative disagreement {worst:.2e} ({'ok' if ok else 'FAIL'}: tolerance {TOLERANCE:.0e})")
    return (0 if ok else 1), report


def cmd_models(args: argparse.Namespace) -> int:
    if not args.check:
        print("nothing to do: use `rnsqp models --check`", file=sys.stderr)
        return 2
    code, _ = run_model_check(args.states, args.json)
    return code


def cmd_report(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    code, _ = run_model_check(args.states, str(out / "models.json"))
    try:
        from rnsqp.jobs import report
    except ImportError:
        print(f"model check written to {out / 'models.json'}")
        return code
    return max(code, report.run_all(out, quick=args.quick))


def _csv(text: str | None) -> list[str] | None:
    return None if text is None else [x.strip() for x in text.split(",") if x.strip()]


def cmd_bench(args: argparse.Namespace) -> int:
    try:
        from rnsqp.benchmarks import bench, bench_run  # the CLI is the one engine module allowed to reach above it
    except ImportError as exc:
        print(f"rnsqp bench needs rnsqp.benchmarks (benchmarks/) ({exc})", file=sys.stderr)
        return 2
    try:
        doc = bench_run.run_bench(_csv(args.cases), _csv(args.variants), quick=args.quick, json_path=args.json,
                              plot_path=args.plot, ticks=args.ticks)
    except ValueError as exc:
        print(f"rnsqp bench: {exc}", file=sys.stderr)
        return 2
    bench.print_table(doc["cases"], doc["ratios"], doc["scaling"])
    for name, why in doc["skipped"].items():
        print(f"skipped {name}: {why}")
    if doc.get("scaling_plot"):
        print(f"scaling plot: {doc['scaling_plot']}")
    if args.json:
        print(f"results: {args.json}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rnsqp", description="Reaction Null Space control as a prioritised QP")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="robots and scenarios").set_defaults(func=cmd_list)
    p = sub.add_parser("models", help="model checks")
    p.add_argument("--check", action="store_true", help="compare Pinocchio and MuJoCo for every robot")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    p.add_argument("--states", type=int, default=50, help="random states per robot (default 50)")
    p.set_defaults(func=cmd_models)
    p = sub.add_parser("report", help="the main job: model check and the paper's scenarios, with a report")
    p.add_argument("--out", default="report", help="output folder (default ./report)")
    p.add_argument("--states", type=int, default=50)
    p.add_argument("--quick", action="store_true", help="short scenario runs")
    p.set_defaults(func=cmd_report)
    p = sub.add_parser("bench", help="per-tick cost: variants interleaved in one process, ratios, scaling")
    p.add_argument("--quick", action="store_true", help="fewer ticks (whole run under ~2 minutes)")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON (a talos/tsid row already there is kept)")
    p.add_argument("--cases", metavar="A,B", help="comma-separated: space-arm7, cleaning, talos, chain-7, chain-14, "
                   "chain-28, chain-56 (default: all)")
    p.add_argument("--variants", metavar="X,Y", help="comma-separated: qp, qp-strict, closed-form, proxsuite, daqp, "
                   "osqp, placo, tsid (default: each case's own set)")
    p.add_argument("--ticks", type=int, metavar="N", help="timed ticks per variant (default 2000, --quick 300)")
    p.add_argument("--plot", metavar="FILE", help="scaling plot (default: bench_scaling.png next to the JSON)")
    p.set_defaults(func=cmd_bench)
    _register_sim_commands(sub)
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


def _register_sim_commands(sub) -> bool:
    try:
        from rnsqp.jobs import commands
    except ImportError:
        return False
    commands.register(sub)
    return True


if __name__ == "__main__":
    raise SystemExit(main())
