"""The distribution as a user installs it (a wheel, not the source tree): one top-level name, robots inside.

Built with pip from the project's own pyproject.toml, unpacked into a temporary folder and imported from there
with the source tree out of the way (cwd elsewhere, the unpacked folder first on sys.path): ``rnsqp.tasks``
and ``rnsqp.sims`` import, the robot files are found as package data, and no ``tasks``/``sims`` top level is
installed (names that would collide with other distributions).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    had_build = (ROOT / "build").exists()
    try:
        subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(out), str(ROOT)],
                       check=True, capture_output=True, text=True, timeout=600)
    finally:
        if not had_build:  # setuptools builds in the source tree: leave no copy of the code behind
            shutil.rmtree(ROOT / "build", ignore_errors=True)
    wheel = next(out.glob("rnsqp-*.whl"))
    site = out / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
        names = z.namelist()
    return site, names


def test_the_wheel_installs_one_top_level_name_with_the_robots_inside(unpacked):
    _, names = unpacked
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"rnsqp"}, f"top-level names installed: {sorted(tops)}"
    robots = {Path(n).name for n in names if n.startswith("rnsqp/robots/")}
    assert {p.name for p in (ROOT / "robots").glob("*.xml")} <= robots


def test_an_installed_copy_loads_a_robot_and_lists_the_scenarios_without_the_source_tree(unpacked, tmp_path):
    site, _ = unpacked
    code = (
        "import sys; sys.path.insert(0, sys.argv[1])\n"
        "import rnsqp, rnsqp.tasks, rnsqp.laws.balance, rnsqp.jobs.runall, rnsqp.benchmarks.bench_run\n"
        "import rnsqp.sims.registry as reg\n"
        "from rnsqp.system import ROBOTS_DIR\n"
        "assert str(ROBOTS_DIR).startswith(sys.argv[1]), ROBOTS_DIR\n"
        "s = rnsqp.load('space-arm7'); print(s.nv, len(reg.SCENARIOS), rnsqp.tasks.__file__)\n"
    )
    r = subprocess.run([sys.executable, "-c", code, str(site)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    nv, n_scen, tasks_file = r.stdout.split()
    from rnsqp.sims.registry import SCENARIOS  # the source tree's registry, for comparison

    assert int(nv) == 13 and int(n_scen) == len(SCENARIOS) and tasks_file.startswith(str(site))
