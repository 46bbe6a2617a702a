#!/usr/bin/env bash
# The test suite (what CI runs): pytest in the project-local .venv. First the Debian packages the tests
# need (EGL/Mesa for MuJoCo's offscreen snapshots, chromium for the report test), installed only if missing.
set -euo pipefail
root="$(cd "$(dirname "$0")" && pwd)"
bash "$root/scripts/system-deps.sh" all || echo "[test.sh] warning: system packages missing (see above); the report tests will fail" >&2
bash "$root/scripts/venv.sh"
cd "$root"
exec "$root/.venv/bin/python" -m pytest "$@"
