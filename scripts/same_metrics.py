"""Exit 1 unless every metric of RESULTS_DIR equals BASELINE_DIR's within 1e-6 relative (a refactor's check).

    .venv/bin/python scripts/same_metrics.py baseline RESULTS_DIR [--rel 1e-6]

Any change counts, better or worse; timing metrics are not compared. The absolute floor of a metric is its
round-off floor from the claims table (e.g. 1e-5 deg for a base attitude of ~1e-8 deg), as in ``rnsqp compare``.
"""

import argparse
import sys

from rnsqp.jobs import compare


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("baseline")
    ap.add_argument("results")
    ap.add_argument("--rel", type=float, default=1e-6)
    args = ap.parse_args()
    base, res = compare.load(args.baseline), compare.load(args.results)
    base = {k: v for k, v in base.items() if k in res}  # only the runs made (e.g. rnsqp run all --only A,B)
    if not base:
        print("no run in common", file=sys.stderr)
        return 1
    changes = compare.compare(base, res, compare.Tolerances(rel=args.rel))
    compare.print_changes(changes, len(base))
    return 1 if changes else 0


if __name__ == "__main__":
    sys.exit(main())
