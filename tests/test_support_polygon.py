"""rnsqp.sim.probes' support-polygon geometry and rnsqp.sim.disturbance.SitePush: facts of plane geometry and
of a wrench moved to a body's centre of mass, on inputs whose answers are known in closed form."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rnsqp.sim.disturbance import Disturber, SitePush
from rnsqp.sim.probes import CopWindow, box_corners, hull, polygon_margin, rectangle_margin
from rnsqp.trajectory import ForcePulse

# a point's distance to an edge of a unit-scale polygon is a few float operations: 1e-12 m is round-off
EXACT = 1e-12


def test_hull_of_a_square_drops_interior_and_edge_points_and_runs_counter_clockwise():
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0.0], [0.2, 0.7]], float)
    h = hull(pts)
    assert sorted(map(tuple, h)) == [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)]
    area2 = sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(h, np.roll(h, -1, axis=0)))
    assert area2 == pytest.approx(2.0, abs=EXACT)  # shoelace: +2 x area for counter-clockwise


@pytest.mark.parametrize("p, margin", [((0.25, 0.5), 0.25), ((0.5, 0.5), 0.5), ((1.5, 0.5), -0.5),
                                       ((0.5, -0.1), -0.1), ((1.0, 0.3), 0.0)])
def test_polygon_margin_is_the_distance_to_the_nearest_edge(p, margin):
    # unit square: inside, the margin is the distance to the nearest side; outside, minus the distance beyond it
    square = hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float))
    assert abs(polygon_margin(square, np.array(p)) - margin) < EXACT


def test_polygon_margin_of_a_triangle_is_the_inradius_at_the_incentre():
    # right triangle with legs 3 and 4: inradius (3 + 4 - 5) / 2 = 1, incentre (1, 1)
    tri = hull(np.array([[0, 0], [4, 0], [0, 3]], float))
    assert abs(polygon_margin(tri, np.array([1.0, 1.0])) - 1.0) < EXACT


def test_rectangle_margin_uses_the_bounding_rectangle_of_the_corners():
    corners = np.array([[-0.1, -0.05, 0.0], [0.1, -0.05, 0.0], [0.1, 0.05, 0.0], [-0.1, 0.05, 0.0], [0.0, 0.2, 0.0]])
    assert abs(rectangle_margin(corners, np.array([0.05, 0.0, 0.0])) - 0.05) < EXACT  # nearest: x = 0.1
    assert abs(rectangle_margin(corners, np.array([0.0, 0.0, 0.0])) - 0.05) < EXACT  # y = -0.05
    assert abs(rectangle_margin(corners, np.array([0.13, 0.0, 0.0])) + 0.03) < EXACT  # 3 cm beyond x = 0.1


def test_cop_window_is_the_cop_of_the_forces_summed_over_the_window():
    # 3 ticks of 1 ms in a 3 ms window: 10 N at x = 0.1, then 30 N at x = -0.1 -> CoP (1 - 3) / 40 = -0.05 m;
    # a fourth tick pushes the first out of the window; no force at all: NaN (no CoP)
    w = CopWindow(0.003, 0.001)
    assert np.all(np.isnan(w.add(np.zeros(3), 0.0)))
    w = CopWindow(0.003, 0.001)
    w.add(10.0 * np.array([0.1, 0.0, 0.0]), 10.0)
    cop = w.add(30.0 * np.array([-0.1, 0.0, 0.0]), 30.0)
    assert abs(cop[0] + 0.05) < EXACT
    w.add(30.0 * np.array([-0.1, 0.0, 0.0]), 30.0)
    cop = w.add(30.0 * np.array([-0.1, 0.0, 0.0]), 30.0)
    assert abs(cop[0] + 0.1) < EXACT


_XML = """<mujoco><worldbody>
  <body name="b" pos="1 2 0.5" euler="0 0 90"><freejoint/>
    <geom name="box" type="box" size="0.2 0.1 0.05" pos="0.3 0 0" mass="1"/>
    <site name="tip" pos="0.3 0 0.4"/>
  </body></worldbody></mujoco>"""


def _model():
    m = mujoco.MjModel.from_xml_string(_XML)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    return m, d


def test_box_corners_of_a_box_turned_a_quarter_about_z():
    # body at (1, 2, 0.5) turned 90 deg about z, box 0.2 x 0.1 half-sizes at body x = 0.3 -> world centre (1, 2.3),
    # half-extents 0.1 along world x and 0.2 along world y
    m, d = _model()
    c = np.array(box_corners(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "box")))
    assert np.allclose(c.min(axis=0), [0.9, 2.1, 0.5], atol=EXACT)
    assert np.allclose(c.max(axis=0), [1.1, 2.5, 0.5], atol=EXACT)


class _System:  # what SitePush and Disturber read of a System
    name = "test-body"

    def __init__(self, m):
        self.mj_model = m


def test_site_push_moment_is_that_of_the_force_at_the_site():
    # the body's CoM is the box centre (world (1, 2.3, 0.5)); the site 0.4 m above it: a 10 N push along +x there
    # is, at the CoM, 10 N and the moment r x f = (0, 0, 0.4) x (10, 0, 0) = (0, 4, 0) N m
    m, d = _model()
    push = SitePush(_System(m), "b", "tip", ForcePulse(10.0, (1.0, 0.0, 0.0), 0.0, 1.0, 0.0))
    f, tau = push.wrench(0.5)
    assert np.allclose(f, [10.0, 0.0, 0.0]) and not np.any(tau)  # unbound: at the CoM
    push.bind(d)
    w = Disturber(_System(m), [push]).apply(m, d, 0.5)[1]
    assert np.allclose(w, [10.0, 0.0, 0.0, 0.0, 4.0, 0.0], atol=EXACT)
    assert not np.any(Disturber(_System(m), [push]).apply(m, d, 1.5)[1])  # after the pulse
    with pytest.raises(KeyError, match="no site 'nope'"):
        SitePush(_System(m), "b", "nope", ForcePulse(1.0, (1.0, 0.0, 0.0), 0.0, 1.0, 0.0))
