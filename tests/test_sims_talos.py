"""talos-balance / talos-standing: Talos on MuJoCo's floor (sims/talos.py). Every fact is measured in MuJoCo."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from rnsqp.laws.balance import GRAVITY, total_mass
from rnsqp.sim.loop import simulate
from rnsqp.sims.balance_monitors import MeshFootMonitor

warnings.filterwarnings("ignore", message=".*dropped the URDF joint friction.*")
talos = pytest.importorskip("rnsqp.sims.talos")


def test_sole_rectangle_inside_the_mesh_bottom():
    # the CoP rows must not ask for a CoP where the foot mesh has no flat bottom (0.22 x 0.135 m overall)
    length, width = talos.sole_rectangle(talos.load_talos())
    assert 0.15 < length < 0.22 and 0.08 < width < 0.135


def test_standing_qp_no_relaxed_tick_feet_flat():
    """1.5 s unpushed from the settled stance: no relaxed or infeasible tick, soles flat and loaded, CoM still."""
    run, oc = talos.TRIALS.run("qp", 0.0, 1.5)
    m = run.metrics
    assert oc.relaxed_ticks == 0 and m["infeasible_ticks"] == 0 and m["nan_ticks"] == 0
    # MuJoCo's sole bodies: the fall rule's 0.5 deg (the meshes' bottoms rock by ~0.2 deg on their vertices)
    assert oc.sole_tilt_max_deg < talos.TILT_LIMIT_DEG
    # each sole carries well over the contact threshold: a quarter of the weight at least (~220 N)
    f = np.asarray(run.log["sole_force_N"])
    assert f.min() > 0.25 * total_mass(run.system) * GRAVITY
    # the CoM (MuJoCo's subtree_com) stays within 5 mm of where it started: 3 % of the soles' half-length
    assert oc.com_drift_max_m < 0.005


def test_computed_torque_alone_collapses():
    """The finding of the module doc: S6's stiff posture (400/40, rigid-sole contacts, no joint impedance) does not
    hold Talos up on its mesh feet."""
    from rnsqp.controller import Controller
    from rnsqp.tasks import Posture

    system = talos.load_talos()
    ctrl = Controller(system, Posture(kp=400.0, kd=40.0, name="posture"), contacts=talos.contacts(system, kd=0.0))
    length, width = talos.sole_rectangle(system)
    mon = MeshFootMonitor(system, talos.Parts(ctrl), talos.FEET, talos.SOLES, length, width,
                          contact_min_n=talos.CONTACT_MIN_N, cop_filter_s=talos.COP_FILTER_S,
                          give_up_deg=talos.GIVE_UP_DEG, tilt_limit_deg=talos.TILT_LIMIT_DEG)
    run = simulate(system, ctrl, 0.3, on_tick=mon, progress=False, controller_name="none")
    # the pelvis drops (half_sitting: 1.02 m) far more than the soft contact's ~1 mm sinking, and a sole tilts
    assert run.log["q"][-1][2] < 0.95 and mon.tilt_max > talos.TILT_LIMIT_DEG


def test_push_qp_survives_where_none_falls():
    """At the nominal push (40 N on the torso, 2 s) the stiff posture tips a sole beyond 0.5 deg; the RNS stack
    leans into the push and keeps both soles flat (runs until 0.5 s after the push; none stops at its fall)."""
    P = talos.NOMINAL_PUSH_N
    _, none = talos.TRIALS.run("none", P, abort=True, log_every=100)
    assert not none.survived and none.sole_tilt_max_deg > talos.TILT_LIMIT_DEG
    run, qp = talos.TRIALS.run("qp", P, talos.PUSH_T0 + talos.PUSH_DURATION + 0.5, log_every=10)
    assert qp.survived and qp.sole_tilt_max_deg < talos.TILT_LIMIT_DEG
    assert qp.relaxed_ticks == 0 and run.metrics["infeasible_ticks"] == 0
    assert qp.cop_margin_min_m > 0.0  # MuJoCo's CoP stayed inside the support polygon


@pytest.mark.slow
def test_max_push_ratio_qp_over_none():
    """Bisection (5 runs each, 10 N resolution): qp stands a larger push than none."""
    lo_qp, _, _ = talos.TRIALS.max_survived("qp")
    lo_none, hi_none, _ = talos.TRIALS.max_survived("none")
    assert lo_qp >= hi_none  # beyond the bisection's resolution


def test_the_push_is_a_sweep_parameter_in_magnitude_and_heading():
    """talos-balance takes ``push_N`` [N] and ``push_heading_deg`` [deg] (a sweep's [grid.params]): heading 90
    pushes the torso towards +y with the magnitude asked at the plateau of the pulse, and a full-length run's
    bisection pushes along the same heading (its trials' key says so, so saved trials of another heading are
    never reused)."""
    from rnsqp.sims.registry import SCENARIOS

    assert SCENARIOS["talos-balance"].parameters == ("push_N", "push_heading_deg")
    setup = talos.pushed("qp", 30.0, 90.0)
    (push,) = setup.disturbances
    force, torque = push.wrench(talos.PUSH_T0 + talos.PUSH_DURATION / 2)
    assert np.allclose(force, [0.0, 30.0, 0.0], atol=1e-12) and not np.any(torque)
    assert np.allclose(setup.metrics["push_direction"], [0.0, 1.0, 0.0], atol=1e-15)
    assert talos.trials(90.0).key["push_direction"] == setup.metrics["push_direction"]
    assert talos.trials(90.0).key != talos.TRIALS.key
