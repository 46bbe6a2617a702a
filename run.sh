#!/usr/bin/env bash
# The main job: check the robot models, run every scenario with each of its controllers, write
# results/report.html (see README). Arguments go to `rnsqp run all` (e.g. ./run.sh --quick, --out DIR).
set -euo pipefail
root="$(cd "$(dirname "$0")" && pwd)"
bash "$root/scripts/system-deps.sh" render || echo "[run.sh] warning: no EGL/Mesa libraries: the report will have no snapshots" >&2
bash "$root/scripts/venv.sh"
cd "$root"
out="results"
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do [ "${args[$i]}" = "--out" ] && out="${args[$((i + 1))]}"; done
mkdir -p "$out"
"$root/.venv/bin/rnsqp" models --check --json "$out/models.json"
exec "$root/.venv/bin/rnsqp" run all "$@"
