#!/usr/bin/env bash
# The test suite (what CI runs): pytest in the project-local .venv.
set -euo pipefail
root="$(cd "$(dirname "$0")" && pwd)"
bash "$root/scripts/venv.sh"
cd "$root"
exec "$root/.venv/bin/python" -m pytest "$@"
