"""URDF robots of example-robot-data (Talos, Panda) as Systems: both engines describe the same robot."""

import warnings

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import rnsqp
from rnsqp import urdf
from rnsqp.modelcheck import TOLERANCE, check_model

SOLES = ("left_sole_link", "right_sole_link")


@pytest.fixture(scope="module")
def talos():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the joint-friction warning has its own test
        return rnsqp.load("talos")


@pytest.fixture(scope="module")
def panda():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the mimic-joint warning is checked below
        return rnsqp.load("panda")


def _mj_id(system, kind, name):
    i = mujoco.mj_name2id(system.mj_model, kind, name)
    assert i >= 0, f"MuJoCo has no {kind.name} {name!r}"
    return i


def test_talos_is_a_floating_humanoid_with_32_motors(talos):
    # talos_reduced.urdf: 32 revolute joints on a free-flyer base -> nv = 6 + 32, one motor each
    assert (talos.nq, talos.nv, talos.nu) == (39, 38, 32)
    assert talos.dof_slices["root_joint"] == slice(0, 6)
    assert talos.model.joints[1].shortname() == "JointModelFreeFlyer"
    assert not set(range(6)) & set(talos.actuated.tolist())  # the base is unactuated
    # torque limits are the URDF efforts (leg_left_4_joint: effort 300 N·m)
    a = talos.actuator_names.index("leg_left_4_joint")
    assert (talos.torque_lower[a], talos.torque_upper[a]) == (-300.0, 300.0)
    # velocity limits from the URDF, inf on the free-flyer
    assert talos.velocity_limit[talos.dof_slices["leg_left_4_joint"]][0] == pytest.approx(7.0)
    assert np.all(np.isinf(talos.velocity_limit[:6]))


def test_sole_frames_exist_in_both_engines(talos):
    # fixed links are kept (no fusestatic): the soles are Pinocchio body frames and MuJoCo bodies,
    # at the same place at a random state
    rng = np.random.default_rng(3)
    st = talos.random_state(rng)
    d = mujoco.MjData(talos.mj_model)
    talos.state_to_mujoco(st, d)
    mujoco.mj_kinematics(talos.mj_model, d)
    data = talos.model.createData()
    pin.framesForwardKinematics(talos.model, data, st.q)
    for name in SOLES + ("gripper_left_base_link", "wrist_right_ft_tool_link"):
        T = data.oMf[talos.frame_id(name)]
        b = _mj_id(talos, mujoco.mjtObj.mjOBJ_BODY, name)
        np.testing.assert_allclose(T.translation, d.xpos[b], atol=1e-12)
        np.testing.assert_allclose(T.rotation, d.xmat[b].reshape(3, 3), atol=1e-12)


@pytest.mark.parametrize("name", ["talos", "panda"])
def test_pinocchio_and_mujoco_agree(name, talos, panda):
    # mass matrix, bias (gravity, Coriolis, URDF damping) and every body Jacobian, 20 random states:
    # both engines run the same rigid-body algebra, so only round-off may differ (1e-9 relative)
    res = check_model({"talos": talos, "panda": panda}[name], states=20, seed=2)
    print(res)
    assert res.worst < TOLERANCE


def test_home_is_half_sitting_with_soles_on_the_floor(talos):
    home, hs = talos.keyframe("home"), talos.keyframe("half_sitting")
    np.testing.assert_array_equal(home.q, hs.q)
    states = urdf.read_srdf_states(urdf.robots_dir() / urdf.ROBOTS["talos"].srdf)
    for jname, (value,) in ((j, v) for j, v in states["half_sitting"].items() if j != "root_joint"):
        i = talos.dof_slices[jname].start
        assert talos.joint_positions(home.q)[i] == value
    # MuJoCo (an engine independent of the Pinocchio kinematics used to place the base) puts both
    # soles at z = 0 to round-off; the SRDF's own base height (printed to 6 digits) agrees to 5e-6 m
    d = talos.make_mujoco_data(home)
    for sole in SOLES:
        assert abs(d.xpos[_mj_id(talos, mujoco.mjtObj.mjOBJ_BODY, sole)][2]) < 1e-9
    assert home.q[2] == pytest.approx(states["half_sitting"]["root_joint"][2], abs=5e-6)


def test_talos_stands_on_its_foot_collision_meshes(talos):
    # at home the only contacts are the two feet on the floor (no self-contact), they touch within
    # 1 mm, and the CoM's ground projection is inside the contact points' hull: it can stand
    m = talos.mj_model
    d = talos.make_mujoco_data(talos.keyframe("home"))
    floor = _mj_id(talos, mujoco.mjtObj.mjOBJ_GEOM, urdf.FLOOR)
    feet = {_mj_id(talos, mujoco.mjtObj.mjOBJ_BODY, f"leg_{s}_6_link") for s in ("left", "right")}
    cons = d.contact[: d.ncon]
    assert d.ncon >= 6
    touched = set()
    for c in cons:
        assert floor in (c.geom1, c.geom2)
        other = c.geom2 if c.geom1 == floor else c.geom1
        touched.add(int(m.geom_bodyid[other]))
        assert -1e-3 < c.dist <= 0
    assert touched == feet
    pts = np.array([c.pos[:2] for c in cons])
    com = d.subtree_com[0][:2]
    from scipy.spatial import Delaunay

    assert Delaunay(pts).find_simplex(com) >= 0


def test_panda_loads_fixed_base_with_independent_fingers(panda):
    # 7 arm joints + 2 prismatic fingers; the URDF's mimic makes finger 2 follow finger 1, which
    # Pinocchio's model cannot express, so both fingers are independent joints with motors: nv = 9
    assert (panda.nq, panda.nv, panda.nu) == (9, 9, 9)
    assert not panda.bridge.free
    assert panda.mj_model.neq == 0
    assert panda.model.existFrame("panda_hand_tcp") and panda.model.existFrame("panda_link8")
    home = panda.keyframe("home")
    assert panda.joint_positions(home.q)[panda.dof_slices["panda_joint4"].start] == pytest.approx(-2.35619)


def test_panda_mimic_joint_warning_names_the_joint():
    with pytest.warns(UserWarning, match="panda_finger_joint2"):
        rnsqp.load("panda")


def test_panda_held_by_pinocchio_gravity_torque_stays_still(panda):
    # Pinocchio's gravity torque at home, held constant in MuJoCo (no contacts, fixed base): the
    # arm stays put. The only forces left are round-off and Euler integration of a state that
    # starts at rest, so 0.5 s must keep every joint within 1e-3 rad (or m for the fingers).
    home = panda.keyframe("home")
    g = pin.computeGeneralizedGravity(panda.model, panda.model.createData(), home.q)
    d = panda.make_mujoco_data(home)
    d.ctrl[:] = panda.torque_to_ctrl(g[panda.actuated])
    q0 = d.qpos.copy()
    for _ in range(int(0.5 / panda.mj_model.opt.timestep)):
        mujoco.mj_step(panda.mj_model, d)
    assert np.max(np.abs(d.qpos - q0)) < 1e-3
    # without it the arm falls far more than that (the test can fail)
    d = panda.make_mujoco_data(home)
    for _ in range(int(0.5 / panda.mj_model.opt.timestep)):
        mujoco.mj_step(panda.mj_model, d)
    assert np.max(np.abs(d.qpos - q0)) > 0.05


def test_robots_are_listed():
    assert {"talos", "panda"} <= set(rnsqp.list_robots())


# ---- bad input: tiny URDFs written here -----------------------------------------------------
_LINK = '<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>{g}</link>'


def _urdf(tmp_path, joint: str, geom: str = "", name: str = "tiny.urdf"):
    text = f'<robot name="tiny">{_LINK.format(n="a", g="")}{_LINK.format(n="b", g=geom)}{joint}</robot>'
    path = tmp_path / name
    path.write_text(text)
    return path


def test_urdf_without_actuated_joint_is_refused(tmp_path):
    path = _urdf(tmp_path, '<joint name="weld" type="fixed"><parent link="a"/><child link="b"/></joint>')
    with pytest.raises(rnsqp.ModelError, match=r"tiny\.urdf.*no actuator, so nothing to control"):
        rnsqp.System.from_file(path)


def test_joint_friction_is_dropped_with_a_warning_naming_the_joint(tmp_path):
    path = _urdf(tmp_path, '<joint name="hinge" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
                           '<limit effort="5" velocity="2" lower="-1" upper="1"/><dynamics damping="0.1" friction="0.7"/></joint>')
    with pytest.warns(UserWarning, match="friction.*hinge"):
        system = rnsqp.System.from_file(path)
    assert system.mj_model.dof_frictionloss[0] == 0
    assert system.damping[0] == pytest.approx(0.1)
    assert (system.torque_lower[0], system.torque_upper[0]) == (-5.0, 5.0)
    assert system.velocity_limit[0] == 2.0


def test_bad_package_path_names_the_mesh_and_the_package(tmp_path):
    joint = ('<joint name="hinge" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
             '<limit effort="5" velocity="2" lower="-1" upper="1"/></joint>')
    geom = '<collision><geometry><mesh filename="package://no_such_pkg/meshes/paw.stl"/></geometry></collision>'
    with pytest.raises(rnsqp.ModelError, match=r"mesh 'paw'.*package 'no_such_pkg'"):
        rnsqp.System.from_file(_urdf(tmp_path, joint, geom))
    # a package that exists but lacks the file: the error names both too
    geom = '<collision><geometry><mesh filename="package://talos_data/meshes/paw.stl"/></geometry></collision>'
    with pytest.raises(rnsqp.ModelError, match=r"mesh 'paw'.*package 'talos_data'.*no file 'meshes/paw.stl'"):
        rnsqp.System.from_file(_urdf(tmp_path, joint, geom, "tiny2.urdf"))


def test_floating_is_for_urdf_only():
    with pytest.raises(rnsqp.ModelError, match="floating"):
        rnsqp.System(rnsqp.system.robot_path("space-arm7"), floating=True)
