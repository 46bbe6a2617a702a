#!/usr/bin/env bash
# Create (once) and refresh (when pyproject.toml or constraints.txt change) a project-local virtual env.
#   PYTHON=python3.13 ./test.sh   use that interpreter (the env is rebuilt if it was made with another version)
#   VENV=DIR                      another env folder (default .venv; the multi-version smoke test uses its own)
# Without PYTHON: the newest supported interpreter found (3.13, 3.12, 3.11: on PATH, then pyenv's versions).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${VENV:-$root/.venv}"
supported=(3.13 3.12 3.11)  # keep in step with requires-python in pyproject.toml

version_of() { "$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null; }
is_supported() { local v; for v in "${supported[@]}"; do [ "$1" = "$v" ] && return 0; done; return 1; }

find_python() {
  local v cand pyroot
  for v in "${supported[@]}"; do
    cand="$(command -v "python$v" 2>/dev/null || true)"
    if [ -n "$cand" ] && [ "$(version_of "$cand")" = "$v" ]; then echo "$cand"; return 0; fi
    if command -v pyenv >/dev/null 2>&1; then  # pyenv shims answer only for the active version: ask pyenv's folders
      pyroot="$(pyenv root)"
      for cand in $(ls -d "$pyroot"/versions/"$v".* 2>/dev/null | sort -V -r); do
        if [ -x "$cand/bin/python$v" ] && [ "$(version_of "$cand/bin/python$v")" = "$v" ]; then
          echo "$cand/bin/python$v"; return 0; fi
      done
    fi
  done
  cand="$(command -v python3 2>/dev/null || true)"
  if [ -n "$cand" ] && is_supported "$(version_of "$cand")"; then echo "$cand"; return 0; fi
  return 1
}

if [ -n "${PYTHON:-}" ]; then
  py="$PYTHON"
  want_v="$(version_of "$py" || true)"
  if [ -z "$want_v" ]; then echo "[venv] PYTHON=$py does not run" >&2; exit 1; fi
  if ! is_supported "$want_v"; then
    echo "[venv] PYTHON=$py is Python $want_v; rnsqp supports ${supported[*]}" >&2; exit 1; fi
elif [ -x "$venv/bin/python" ]; then
  py=""  # an existing env is kept as it is
else
  py="$(find_python)" || { echo "[venv] no Python ${supported[*]} found (set PYTHON=...)" >&2; exit 1; }
fi

stamp="$venv/.rnsqp-stamp"
want="$(cat "$root/pyproject.toml" "$root/constraints.txt" | sha256sum | cut -d' ' -f1)"
if [ -x "$venv/bin/python" ] && [ -n "$py" ] && [ "$(version_of "$venv/bin/python")" != "$(version_of "$py")" ]; then
  echo "[venv] $venv has Python $(version_of "$venv/bin/python"); rebuilding it with $py" >&2
  rm -rf "$venv"
fi
if [ ! -x "$venv/bin/python" ]; then
  echo "[venv] creating $venv with $("$py" --version)" >&2
  "$py" -m venv "$venv"
fi
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "[venv] installing rnsqp and its pinned dependencies" >&2
  "$venv/bin/python" -m pip install --quiet -c "$root/constraints.txt" -e "$root" > "$venv/install.log" 2>&1 || { cat "$venv/install.log" >&2; exit 1; }
  echo "$want" > "$stamp"
fi
