"""The main job end to end: ``rnsqp run all --quick`` once (module fixture), then

* the regression gate against the repository's own baseline (``baseline/``, quick runs, metrics only):
  no metric worse beyond its tolerance in its declared direction, no baseline run missing;
* every metric as recorded in that baseline within 1e-6 relative (a refactor changes no result);
* report.html rendered by headless Chromium: a section for every scenario, every image loaded (the page's
  own load check, read back from Chromium's DOM), a screenshot saved (``tests/artifacts/report.png``);
* the whole output stays under 20 MB (the issue's budget for a quick run).

Slow: the quick run is every scenario with each controller (2-5 minutes on 2 cores).
"""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from rnsqp.jobs import compare
from rnsqp.sims.registry import SCENARIOS
from rnsqp.jobs.runall import run_all

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "tests" / "artifacts"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    code = run_all(out, quick=True, progress=False)
    return code, out


def test_quick_run_has_every_run(quick):
    code, out = quick
    assert code == 0, (out / "run_all.json").read_text()
    for name, scen in SCENARIOS.items():
        for c in scen.controllers:
            assert (out / name / c / "metrics.json").is_file(), f"{name}/{c}"


def test_gate_against_the_repository_baseline(quick):
    _, out = quick
    base, res = compare.load(ROOT / "baseline"), compare.load(out)
    changes = compare.compare(base, res)
    bad = [c for c in changes if c.verdict in ("REGRESSION", "missing")]
    assert not bad, "\n".join(f"{c.scenario}/{c.controller} {c.metric}: {c.baseline} -> {c.result} ({c.verdict})"
                              for c in bad) + "\n(a deliberate change: rnsqp compare --update baseline RESULTS_DIR)"


def test_every_metric_as_recorded(quick):
    # Issue 9's guard for moving the laws into the library: the same scenario with the same controller gives the
    # same metrics, within 1e-6 relative (a rerun on one machine reproduces them exactly; round-off across
    # machines moves the smooth scenarios' metrics by far less). The absolute floor is each metric's round-off
    # floor from the claims table (e.g. 1e-5 deg for a base attitude of ~1e-8 deg). Better counts as changed.
    _, out = quick
    changes = compare.compare(compare.load(ROOT / "baseline"), compare.load(out), compare.Tolerances(rel=1e-6))
    assert not changes, "\n".join(f"{c.scenario}/{c.controller} {c.metric}: {c.baseline} -> {c.result} ({c.verdict})"
                                  for c in changes) + "\n(a deliberate change: rnsqp compare --update baseline RESULTS_DIR)"


def test_output_stays_small(quick):
    _, out = quick
    total = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    assert total < 20e6, f"quick run output {total / 1e6:.1f} MB (budget 20 MB)"


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return name
    return None


def test_report_renders_in_headless_chromium(quick):
    _, out = quick
    browser = _chromium()
    if browser is None:
        pytest.fail("no chromium: scripts/system-deps.sh installs Debian's chromium (test.sh runs it)")
    page = (out / "report.html").as_uri()
    flags = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--allow-file-access-from-files",
             "--virtual-time-budget=10000", "--hide-scrollbars"]
    env = dict(os.environ, HOME=str(out))  # chromium writes a profile under HOME
    dom = subprocess.run(flags + ["--dump-dom", page], capture_output=True, text=True, timeout=180, env=env).stdout
    m = re.search(r'data-images-loaded="(\d+)" data-images-broken="([^"]*)"', dom)
    assert m, "the page's load check did not run (no data-images-loaded on <body>)"
    n_img = len(re.findall(r"<img ", dom))
    assert m.group(2) == "", f"images that did not load: {m.group(2)}"
    assert int(m.group(1)) == n_img > 0
    sections = re.findall(r"<section id=\"([^\"]+)\" class=\"scenario\"", dom)
    assert set(sections) == set(SCENARIOS), set(SCENARIOS) ^ set(sections)
    for name in SCENARIOS:  # the summary table names every scenario
        assert f'href="#{name}"' in dom, name
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "report.png"
    subprocess.run(flags + ["--window-size=1280,2400", f"--screenshot={shot}", page], capture_output=True,
                   timeout=180, env=env, check=True)
    from PIL import Image

    with Image.open(shot) as im:
        assert im.size == (1280, 2400)
