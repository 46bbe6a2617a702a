#!/usr/bin/env bash
# Debian packages the project needs beyond Python wheels, installed only when missing (idempotent):
#   - EGL + Mesa (llvmpipe): MuJoCo's offscreen rendering on the CPU (report snapshots), MUJOCO_GL=egl;
#   - chromium: the test that renders report.html headless (tests/test_report_html.py).
# Usage: scripts/system-deps.sh [render|browser|all]  (default all). Needs root (or sudo) for apt-get;
# without either it says what is missing and exits 1.
set -euo pipefail
what="${1:-all}"
need=()
have_lib() { ldconfig -p 2>/dev/null | grep -q "$1"; }
if [ "$what" = render ] || [ "$what" = all ]; then
  have_lib 'libEGL.so.1' || need+=(libegl1)
  have_lib 'libEGL_mesa.so.0' || need+=(libegl-mesa0)
  have_lib 'libGL.so.1' || need+=(libgl1)
  [ -e /usr/share/glvnd/egl_vendor.d/50_mesa.json ] || need+=(libegl-mesa0)
  ls /usr/lib/*/dri/swrast_dri.so >/dev/null 2>&1 || need+=(libgl1-mesa-dri)
fi
if [ "$what" = browser ] || [ "$what" = all ]; then
  command -v chromium >/dev/null 2>&1 || need+=(chromium)
fi
[ ${#need[@]} -eq 0 ] && exit 0
mapfile -t need < <(printf '%s\n' "${need[@]}" | sort -u)
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then sudo=sudo; else
    echo "[system-deps] missing Debian packages: ${need[*]} (run as root: apt-get install ${need[*]})" >&2; exit 1; fi
fi
echo "[system-deps] installing ${need[*]}" >&2
$sudo apt-get update -qq >/dev/null
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
