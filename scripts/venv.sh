#!/usr/bin/env bash
# Create (once) and refresh (when pyproject.toml or constraints.txt change) the project-local .venv.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
py="${PYTHON:-python3.11}"
command -v "$py" >/dev/null 2>&1 || py=python3
stamp="$venv/.rnsqp-stamp"
want="$(cat "$root/pyproject.toml" "$root/constraints.txt" | sha256sum | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ]; then
  echo "[venv] creating $venv with $("$py" --version)" >&2
  "$py" -m venv "$venv"
fi
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "[venv] installing rnsqp and its pinned dependencies" >&2
  "$venv/bin/python" -m pip install --quiet -c "$root/constraints.txt" -e "$root" > "$venv/install.log" 2>&1 || { cat "$venv/install.log" >&2; exit 1; }
  echo "$want" > "$stamp"
fi
