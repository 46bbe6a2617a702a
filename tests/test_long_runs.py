"""Long runs: the tick log is streamed to disk so a run's memory does not grow with its length.

The soak test (marker ``soak``, not in the default run: ``./test.sh -m soak``) runs every scenario for
10^5 controller ticks and prints the resident memory at its start and end.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import rnsqp
from rnsqp.sim.loop import simulate
from tasks import EndLinkMotion, Posture, Reactionless

_PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_bytes() -> int:
    """Current resident set size of this process [bytes] (Linux /proc; includes mapped file pages touched)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * _PAGE


class _Zero:
    """A duck-typed controller sending zero torque: the test is about the runner's memory, not control."""

    def __init__(self, system):
        self.system = system

    def step(self, state):
        return type("Cmd", (), {"tau": np.zeros(self.system.nu), "ddq": None})()


def _compare_logs(a: dict, b: dict, skip=()) -> None:
    assert set(a) == set(b)
    for k in a:
        if k in skip:
            continue
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert x.shape == y.shape and x.dtype == y.dtype, k
        assert np.array_equal(x, y, equal_nan=True), k


def test_streamed_log_equals_the_in_memory_log():
    """Same run, log on disk or in memory: every signal identical bit for bit (MuJoCo and the QP are
    deterministic), across chunk boundaries (600 ticks, chunks of 256), with an on_tick extra that
    appears late (back-filled with NaN) and one that stops (NaN after). Wall times differ run to run."""
    robot = rnsqp.load("space-arm7")

    def extras(t, state, command, data):
        out = {"early": np.array([t, 1.0])} if t < 0.1 else {}
        if t >= 0.35:
            out["late"] = data.qvel[:3].copy()
            out["late_flag"] = True
        return out

    runs = {}
    for store in ("disk", "memory"):
        ctrl = rnsqp.Controller(robot, Reactionless("base") / EndLinkMotion("tool", kp=100.0, kd=20.0)
                                / Posture(kp=5.0, kd=4.0))
        runs[store] = simulate(robot, ctrl, duration=0.6, progress=False, on_tick=extras, log_store=store)
    disk, mem = runs["disk"], runs["memory"]
    assert disk.metrics["ticks"] == mem.metrics["ticks"] == 600
    assert isinstance(disk.log["q"], np.memmap) and not isinstance(mem.log["q"], np.memmap)
    _compare_logs(disk.log, mem.log, skip=("tick_time_s", "solve_time_s"))
    assert np.all(np.isnan(disk.log["late"][:350])) and np.all(np.isfinite(disk.log["late"][350:]))
    assert not disk.log["late_flag"][:350].any() and disk.log["late_flag"][350:].all()
    # existing callers write into the log and save it
    disk.log["extra"] = np.zeros(600)
    assert disk.log["q"].shape == (600, robot.nq)


def test_log_every_and_short_runs_on_disk(tmp_path):
    """Fewer rows than a chunk, log_every > 1 and a zero-tick run give the in-memory store's arrays."""
    robot = rnsqp.load("space-arm7")
    for duration, every in ((0.0, 1), (0.05, 1), (0.3, 7)):
        a = simulate(robot, _Zero(robot), duration, progress=False, log_every=every, log_store="disk")
        b = simulate(robot, _Zero(robot), duration, progress=False, log_every=every, log_store="memory")
        _compare_logs(a.log, b.log, skip=("tick_time_s", "solve_time_s"))
        a.save(tmp_path)
        with np.load(tmp_path / "log.npz") as z:
            assert set(z.files) == set(a.log)


def test_resident_memory_of_a_20k_tick_run_stays_flat():
    """RSS sampled at tick 2000 and at tick 20000 of one run (space-arm7, zero torque).

    Bound: between the two samples the disk store holds at most one chunk of 256 rows in memory plus the
    per-tick wall times (8 bytes x 18000 = 144 kB); a row of this run is ~0.8 kB of floats (~3 kB with
    NumPy's per-array overhead), so a chunk is < 1 MB. 4 MB leaves room for allocator slack. The
    in-memory store would grow by 18000 rows, > 18 MB: the same probe on it must see that growth, which
    shows the probe can fail."""
    robot = rnsqp.load("space-arm7")
    growth = {}
    for store in ("disk", "memory"):
        samples = {}

        def probe(t, state, command, data, samples=samples):
            k = int(round(t * 1000))
            if k in (2000, 19999):
                samples[k] = rss_bytes()
            return None

        run = simulate(robot, _Zero(robot), duration=20.0, progress=False, on_tick=probe, log_store=store)
        assert run.metrics["ticks"] == 20000 and run.metrics["nan_ticks"] == 0
        row_bytes = sum(np.asarray(v[0]).nbytes for v in run.log.values())
        growth[store] = samples[19999] - samples[2000]
        del run
    print(f"RSS growth over ticks 2000..20000: disk {growth['disk'] / 1e6:.2f} MB, memory {growth['memory'] / 1e6:.2f} MB "
          f"(row {row_bytes} B)")
    assert growth["disk"] < 4e6
    assert growth["memory"] > 18000 * row_bytes  # the probe sees a growing log


def _scenario_names() -> list[str]:
    from sims.registry import SCENARIOS

    return list(SCENARIOS)


@pytest.mark.slow
@pytest.mark.soak
@pytest.mark.parametrize("name", _scenario_names())
def test_soak_every_scenario_for_1e5_ticks(name, tmp_path):
    """10^5 controller ticks of the scenario's QP controller (100 s at 1 kHz): no nan tick, the run not
    stopped, and resident memory flat. Bound on RSS growth: the streamed log holds one 256-row chunk
    (< 2 MB for the largest robot, Talos-size rows excepted) and the tick times 8 B x 10^5 = 0.8 MB;
    the scenario's own plots and metrics add a few tens of MB of matplotlib state once. 100 MB is far
    below the 600 MB an in-memory log of 10^5 rows reached (space-arm7, measured before streaming)."""
    from sims.registry import SCENARIOS

    scen = SCENARIOS[name]
    controller = "qp" if "qp" in scen.controllers else scen.controllers[0]
    before = rss_bytes()
    run = scen.run(controller=controller, duration=100.0, out=tmp_path, progress=False)
    after = rss_bytes()
    m = run.metrics
    print(f"\nsoak {name}/{controller}: ticks {m['ticks']}, nan {m['nan_ticks']}, infeasible {m['infeasible_ticks']}, "
          f"RSS start {before / 1e6:.0f} MB, end {after / 1e6:.0f} MB")
    assert m["ticks"] >= 100_000 * min(1.0, m.get("rate_hz", 1000.0) / 1000.0) - 1
    assert m["nan_ticks"] == 0 and not m["stopped_on_nan"]
    assert after - before < 100e6
