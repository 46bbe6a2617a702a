"""Set-up on every supported Python this machine has (3.11-3.13): scripts/venv.sh builds a fresh env with
that interpreter (PYTHON=..., VENV=...) from the pinned dependencies, and a short closed-loop run works
in it (space-attitude, 50 ticks: the attitude error must shrink from its initial 1 deg under qp's Eq. 18
feedback — a physics fact, not just "it imports").

Slow: one env build per version (about a minute each with pip's cache, several without).
"""

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SUPPORTED = ("3.11", "3.12", "3.13")


def _interpreters() -> dict[str, str]:
    """version -> interpreter path, from PATH and pyenv's folders (pyenv shims answer only when active)."""
    found = {}
    cands = []
    for v in SUPPORTED:
        if shutil.which(f"python{v}"):
            cands.append((v, shutil.which(f"python{v}")))
        root = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
        cands += [(v, str(p / "bin" / f"python{v}")) for p in sorted(root.glob(f"{v}.*"), reverse=True)]
    for v, exe in cands:
        if v in found:
            continue
        try:
            out = subprocess.run([exe, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                                 capture_output=True, text=True, timeout=30).stdout.strip()
        except (OSError, subprocess.TimeoutExpired):
            continue
        if out == v:
            found[v] = exe
    return found


INTERPRETERS = _interpreters()


def test_requires_python_matches_the_supported_list():
    text = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'requires-python = ">=3.11,<3.14"', text)
    assert "supported=(3.13 3.12 3.11)" in (ROOT / "scripts" / "venv.sh").read_text()


@pytest.mark.slow
@pytest.mark.parametrize("version", SUPPORTED)
def test_fresh_env_and_smoke_run(version, tmp_path):
    exe = INTERPRETERS.get(version)
    if exe is None:
        pytest.skip(f"no Python {version} on this machine")
    venv = tmp_path / f"venv-{version}"
    env = dict(os.environ, PYTHON=exe, VENV=str(venv), OMP_NUM_THREADS="1")
    build = subprocess.run(["bash", str(ROOT / "scripts" / "venv.sh")], env=env, capture_output=True, text=True,
                           timeout=1800)
    assert build.returncode == 0, build.stderr[-3000:]
    py = venv / "bin" / "python"
    got = subprocess.run([str(py), "-c", "import sys; print('%d.%d' % sys.version_info[:2])"], capture_output=True,
                         text=True).stdout.strip()
    assert got == version
    out = tmp_path / "run"
    run = subprocess.run([str(venv / "bin" / "rnsqp"), "run", "space-attitude", "--duration", "0.05", "--out", str(out),
                          "--no-progress"], capture_output=True, text=True, timeout=600, cwd=tmp_path, env=env)
    assert run.returncode == 0, run.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["nan_ticks"] == 0 and m["ticks"] == 50
    # initial error 1 deg; after 50 ms of PD at kp = 16/s^2 it has started to fall (~2 % by then)
    assert m["base_attitude_final_deg"] < m["attitude_error_initial_deg"] - 1e-3
