#!/usr/bin/env bash
# The main job: check the robot models, run the paper's scenarios, write the report (see README).
set -euo pipefail
root="$(cd "$(dirname "$0")" && pwd)"
bash "$root/scripts/venv.sh"
cd "$root"
exec "$root/.venv/bin/rnsqp" report "$@"
