"""Pinocchio (control model) and MuJoCo (physics) agree on every robot file."""

import json

import mujoco
import numpy as np
import pytest

import rnsqp
from rnsqp.cli import main
from rnsqp.modelcheck import TOLERANCE, check_model

ROBOTS = rnsqp.list_robots()


def test_every_system_of_the_paper_has_a_robot_file():
    # S1 (two variants) .. S7 of DESIGN.md, S6 with its three planar models
    expected = {"space-arm7", "space-ets7", "flexible-base", "macro-mini", "upper-body", "endlink-planar",
                "balance-sagittal", "balance-frontal-ankle", "balance-frontal-liftleg", "cleaning"}
    assert expected <= set(ROBOTS)


@pytest.mark.parametrize("name", ROBOTS)
def test_pinocchio_matches_mujoco(name):
    # Same file, two engines: M, bias (incl. springs/dampers) and site Jacobians equal to round-off.
    res = check_model(rnsqp.load(name), states=20, seed=1)
    print(res)
    assert res.worst < TOLERANCE


@pytest.mark.parametrize("name", ROBOTS)
def test_state_round_trip_and_acceleration_map(name, rng):
    system = rnsqp.load(name)
    m = system.mj_model
    d = mujoco.MjData(m)
    st = system.random_state(rng)
    system.state_to_mujoco(st, d)
    back = system.state_from_mujoco(d)
    np.testing.assert_allclose(system.bridge.qpos_from_q(back.q), d.qpos, atol=1e-12)
    np.testing.assert_allclose(back.v, st.v, atol=1e-12)
    # forward dynamics with zero control: MuJoCo's qacc equals Pinocchio's, mapped by the bridge
    d.ctrl[:] = 0
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT  # random states may put a sole into the floor
    mujoco.mj_forward(m, d)
    dyn = system.dynamics(st.q, st.v)
    a_pin = np.linalg.solve(dyn.M, -dyn.h)
    np.testing.assert_allclose(system.bridge.a_from_qacc(st.q, st.v, d.qacc), a_pin,
                               rtol=1e-7, atol=1e-7 * max(1.0, np.abs(a_pin).max()))


def test_models_check_cli_writes_json(tmp_path):
    out = tmp_path / "models.json"
    assert main(["models", "--check", "--states", "3", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert {r["name"] for r in report["robots"]} == set(ROBOTS)
    assert set(report["robots"][0]) == {"name", "mass_matrix_err", "bias_err", "jacobian_err"}
    assert report["worst"] < TOLERANCE


def test_bad_files_give_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no robot 'nope'"):
        rnsqp.load("nope")
    ball = tmp_path / "ball.xml"
    ball.write_text('<mujoco><worldbody><body><joint name="b" type="ball"/>'
                    '<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body></worldbody></mujoco>')
    with pytest.raises(rnsqp.ModelError, match="'b' is a ball joint"):
        rnsqp.System.from_file(ball)


def test_partition_from_python_by_joint_names():
    system = rnsqp.load("space-arm7")
    part = system.make_partition("att", base=["root[3:6]"], eliminate=["root[0:3]"], active="*")
    assert part.base == (3, 4, 5) and part.eliminate == (0, 1, 2)
    assert part.active == tuple(range(6, 13))
    with pytest.raises(rnsqp.PartitionError, match="unknown joint 'elbowz'"):
        system.make_partition("bad", base=["root"], active=["elbowz"])
    with pytest.raises(rnsqp.PartitionError, match="no partition 'xyz'"):
        system.partition("xyz")
