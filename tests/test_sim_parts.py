"""The parts of rnsqp.sim the scenarios share: MuJoCo contact readers (probes), runs read back from disk
(record), model variants, the time laws of rnsqp.trajectory they use, a free body's motion and a path's length
(metrics), a turned base (the bridge) and the comparison figure (plots)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

import rnsqp
from rnsqp.sim.loop import simulate
from rnsqp.sim.metrics import free_body_motion, path_length
from rnsqp.sim.probes import centre_of_pressure, contact_force_world, contacts_world, normal_loads
from rnsqp.sim.record import Run, read_run, sibling_runs
from rnsqp.sim.variant import model_variant
from rnsqp.trajectory import min_jerk, smoothstep

MASS, HALF, G = 2.0, 0.05, 9.81  # kg, m (box half side), m/s^2
BOX_XY = (0.3, -0.2)  # m: where the box rests on the floor

BOX = f"""
<mujoco model="box">
  <option timestep="0.001" gravity="0 0 -{G}"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="box" pos="{BOX_XY[0]} {BOX_XY[1]} {HALF}">
      <freejoint/>
      <geom name="box" type="box" size="{HALF} {HALF} {HALF}" mass="{MASS}"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def resting_box():
    model = mujoco.MjModel.from_xml_string(BOX)
    data = mujoco.MjData(model)
    for _ in range(1000):  # 1 s: the soft contact settles (its time constant is 0.02 s)
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    ids = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("floor", "box")}
    return model, data, ids


def test_a_resting_box_carries_its_weight_on_the_floor(resting_box):
    # at rest the contacts hold the weight: the net force on the box is (0, 0, m g). After 1 s of settling
    # its speed is below 1e-9 m/s (measured 2e-12); what is left of its acceleration, 1e-6 g, bounds the rest
    # (measured 1e-8 N of 19.6 N)
    model, data, ids = resting_box
    assert np.linalg.norm(data.qvel) < 1e-9
    f = contact_force_world(model, data, ids["box"])
    np.testing.assert_allclose(f, [0.0, 0.0, MASS * G], rtol=0, atol=1e-6 * MASS * G)
    np.testing.assert_array_equal(contact_force_world(model, data, ids["box"], other=ids["floor"]), f)


def test_the_floor_feels_the_opposite_force_point_by_point(resting_box):
    # Newton's third law, exactly: the same mj_contactForce numbers with the sign flipped
    model, data, ids = resting_box
    p_box, f_box = contacts_world(model, data, ids["box"], ids["floor"])
    p_floor, f_floor = contacts_world(model, data, {ids["floor"]})
    assert len(f_box) == data.ncon >= 3
    np.testing.assert_array_equal(p_box, p_floor)
    np.testing.assert_array_equal(f_box, -f_floor)


def test_normal_loads_give_the_weight_and_the_centre_of_pressure_under_the_box(resting_box):
    # the CoP of a box resting flat is below its centre (symmetric corner contacts; round-off of the
    # solver's corner forces and the settling tilt: 1e-6 m)
    model, data, ids = resting_box
    fn, moment = normal_loads(model, data, ids["floor"], {ids["box"]: 0}, 1)
    assert fn[0] == pytest.approx(MASS * G, rel=1e-6)  # the normal is z: the weight, as above
    cop = centre_of_pressure(moment, fn.sum())
    np.testing.assert_allclose(cop[:2], BOX_XY, rtol=0, atol=1e-6)
    assert abs(cop[2]) < 1e-3  # on the floor, within MuJoCo's contact penetration
    none, _ = normal_loads(model, data, ids["floor"], {}, 2)
    np.testing.assert_array_equal(none, [0.0, 0.0])  # no grouped geom: nothing measured
    assert np.all(np.isnan(centre_of_pressure(np.zeros(3), 0.0)))  # no load: no CoP, not a division by 0


# ---- runs read back from disk ----------------------------------------------------------------------------
PENDULUM = """
<mujoco model="pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="link" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 -0.5" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom name="ball" type="sphere" size="0.02" pos="0 0 -0.5" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator><motor name="m" joint="hinge" gear="1"/></actuator>
</mujoco>
"""


class _Zero:
    def step(self, state):
        return SimpleNamespace(tau=np.zeros(1))


def test_a_saved_run_reads_back_as_it_was_written(tmp_path):
    path = tmp_path / "pendulum.xml"
    path.write_text(PENDULUM)
    system = rnsqp.System(path)
    state = system.keyframe()
    state.q[0] = 0.3
    run = simulate(system, _Zero(), 0.05, state=state, progress=False, controller_name="zero")
    run.metrics["scenario"] = "swing"
    run.metrics["a_nan"] = math.nan
    run.save(tmp_path / "swing-zero")
    saved = read_run(tmp_path / "swing-zero")
    assert saved is not None and saved.controller_name == "zero"
    assert set(saved.log) == set(run.log)
    for k, v in run.log.items():
        np.testing.assert_array_equal(saved.log[k], v)  # npz is lossless
    np.testing.assert_array_equal(saved.t, run.t)
    assert saved.metrics["a_nan"] is None and saved.metrics["ticks"] == run.metrics["ticks"] == 50
    again = Run.load(tmp_path / "swing-zero", system)
    np.testing.assert_array_equal(again.log["q"], run.log["q"])

    # the siblings: those of the scenario saved beside a folder, in the order asked, the missing left out
    found = sibling_runs(tmp_path / "swing-other", "swing", ["none", "zero"])
    assert list(found) == ["zero"]
    assert read_run(tmp_path / "swing-zero", ["t", "no_such_signal"]) is None
    assert read_run(tmp_path / "nowhere") is None
    with pytest.raises(FileNotFoundError, match="nowhere"):
        Run.load(tmp_path / "nowhere", system)


# ---- model variants ----------------------------------------------------------------------------------------
def test_a_model_variant_replaces_one_named_element_and_nothing_else(tmp_path):
    path = tmp_path / "pendulum.xml"
    path.write_text(PENDULUM)
    big = '<geom name="ball" type="sphere" size="0.05" pos="0 0 -0.5" contype="0" conaffinity="0"/>'
    out = model_variant(path, {"ball": big})
    ball = '<geom name="ball" type="sphere" size="0.02" pos="0 0 -0.5" contype="0" conaffinity="0"/>'
    assert out.read_text() == PENDULUM.replace(ball, big)  # the rest byte for byte
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.geom_size[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ball")][0] == 0.05
    assert model_variant(path, {"ball": big}) == out  # one file per content
    with pytest.raises(rnsqp.ModelError, match=r"pendulum\.xml.*wall.*found 0"):
        model_variant(path, {"wall": big})


# ---- time laws -----------------------------------------------------------------------------------------------
def test_smoothstep_and_min_jerk_rise_from_rest_to_rest():
    assert smoothstep(-1.0) == 0.0 and smoothstep(2.0, 3.0) == 3.0 and smoothstep(0.5, 4.0) == 2.0
    a, b, s = 0.1, 0.7, 0.3
    assert a + smoothstep(s, b - a) == a + (b - a) * s * s * (3.0 - 2.0 * s)  # the documented evaluation
    assert min_jerk(0.0) == (0.0, 0.0, 0.0) and min_jerk(1.0) == (1.0, 0.0, 0.0)
    h = 1e-5  # central differences: error ~h^2 |f'''| <= 1e-10 * 60
    for x in (0.2, 0.5, 0.9):
        p, v, acc = min_jerk(x)
        assert v == pytest.approx((min_jerk(x + h)[0] - min_jerk(x - h)[0]) / (2 * h), abs=1e-8)
        assert acc == pytest.approx((min_jerk(x + h)[1] - min_jerk(x - h)[1]) / (2 * h), abs=1e-8)
        assert (smoothstep(x + h) - smoothstep(x - h)) / (2 * h) == pytest.approx(6 * x * (1 - x), abs=1e-8)


def test_signal_plots_keep_each_bins_extremes_and_cost_the_same_for_a_long_run(tmp_path):
    # The envelope keeps the first and last sample and every bin's min and max (and the remainder's): the
    # plotted peak is the signal's peak, exactly, and a plot of 10^5 samples draws at most 2 x 2000 + 4 of them.
    import tracemalloc

    from rnsqp.sim.record import PLOT_BINS, Run, envelope_indices

    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(size=100_003))
    y[500:900] = np.nan
    k = envelope_indices(y, PLOT_BINS)
    assert np.all(np.diff(k) > 0) and len(k) <= 2 * PLOT_BINS + 4
    assert np.nanmax(y[k]) == np.nanmax(y) and np.nanmin(y[k]) == np.nanmin(y) and k[0] == 0 and k[-1] == len(y) - 1
    assert np.array_equal(envelope_indices(y[:3000], PLOT_BINS), np.arange(3000))  # short: every sample

    # memory of plotting a 10x longer log: the same figure, so the same traced peak within 10 MB (the envelope's
    # own index arrays are ~1 MB); drawn at full resolution the 10^5-tick plot peaked 54 MB higher (measured)
    system = rnsqp.load("space-arm7")

    def peak(n: int) -> float:
        t = np.arange(n) * 1e-3
        log = {"t": t, "q": np.cumsum(rng.normal(size=(n, system.nv)), axis=0), "tau": rng.normal(size=(n, system.nu))}
        run = Run(system=system, controller_name="qp", t=t, log=log, metrics={})
        tracemalloc.start()
        run.plot(tmp_path / str(n))
        top = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return top

    peak(10_000)  # matplotlib's first figure allocates its caches once
    short, long = peak(10_000), peak(100_000)
    assert long - short < 10e6, f"plot peak {short / 1e6:.0f} MB for 10^4 ticks, {long / 1e6:.0f} MB for 10^5"


def test_a_free_bodys_tilt_yaw_and_slip_are_read_from_mujocos_quaternion():
    # a base turned by yaw 30 deg about the vertical, then tilted 10 deg about its x axis, moved 3 cm x 4 cm:
    # tilt is the angle of its z axis to the vertical, yaw its heading, slip the horizontal distance (5 cm)
    system = rnsqp.load("space-arm7")
    a = system.bridge.free[0].qadr
    qpos0 = system.bridge.qpos_from_q(system.keyframe().q)
    tilt, yaw = math.radians(10.0), math.radians(30.0)
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]) @ np.array(
        [[1, 0, 0], [0, math.cos(tilt), -math.sin(tilt)], [0, math.sin(tilt), math.cos(tilt)]])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.ravel())
    moved = qpos0.copy()
    moved[a : a + 2] += (0.03, 0.04)
    moved[a + 3 : a + 7] = quat
    start = qpos0.copy()
    start[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
    t, y, s = free_body_motion(system, np.array([start, moved]))
    assert t[0] == 0.0 and y[0] == 0.0 and s[0] == 0.0
    assert t[1] == pytest.approx(10.0, abs=1e-9) and y[1] == pytest.approx(30.0, abs=1e-9)
    assert s[1] == pytest.approx(0.05, abs=1e-12)


def test_a_turned_base_is_the_turn_applied_to_its_world_orientation_in_mujoco_too():
    # rotate_base turns the base in world axes: Pinocchio's orientation and MuJoCo's quaternion both become dR R0
    system = rnsqp.load("space-arm7")
    q0 = system.keyframe().q
    dR = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about world z
    q1 = system.bridge.rotate_base(q0, dR)
    R0, R1 = system.bridge.base_rotation(q0), system.bridge.base_rotation(q1)
    assert np.allclose(R1, dR @ R0, atol=1e-12)
    a = system.bridge.free[0].qadr
    R_mj = np.zeros(9)
    mujoco.mju_quat2Mat(R_mj, system.bridge.qpos_from_q(q1)[a + 3 : a + 7])
    assert np.allclose(R_mj.reshape(3, 3), dR @ R0, atol=1e-12)
    assert np.array_equal(q1[:a], q0[:a]) and np.array_equal(q1[a + 7 :], q0[a + 7 :])  # the joints untouched


def test_a_path_length_skips_the_rows_that_are_not_finite():
    # the unit square's four sides; a NaN row (a tick that went NaN) is left out, not summed as NaN
    square = np.array([[0, 0, 0], [1, 0, 0], [np.nan, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]], float)
    assert path_length(square) == pytest.approx(4.0, abs=1e-15)
    assert path_length(square[:1]) == 0.0


def test_a_comparison_draws_each_controller_in_its_colour_and_only_where_its_series_applies():
    from rnsqp.sim.plots import CONTROLLER_COLORS, Series, by_controller, figure

    t = np.linspace(0.0, 1.0, 5)
    logs = {"qp": {"t": t, "e": t}, "closed-form": {"t": t, "e": 2 * t}, "none": {"t": t}}
    fig, ax = figure((3, 2))
    n = by_controller(ax, logs, [Series(lambda lg: lg.get("e")),
                                 Series(lambda lg: -lg["e"], "{c}: mirrored", {"ls": ":"}, controllers=("qp",))])
    lines = ax.get_lines()
    assert n == 3 and [ln.get_label() for ln in lines] == ["qp", "qp: mirrored", "closed-form"]
    assert lines[0].get_color() == CONTROLLER_COLORS["qp"] and lines[2].get_linestyle() == "--"
    assert lines[1].get_linestyle() == ":" and np.array_equal(lines[2].get_ydata(), 2 * t)
