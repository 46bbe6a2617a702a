"""Bad input is refused with an error that names the culprit (file, body, joint, frame, size, gain, name).

Each test feeds one wrong thing and checks both the exception type and that its message names what
was wrong (the file, the body or joint, the value, the valid choices), so a user can fix it unaided.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import rnsqp
from rnsqp.cli import main
from rnsqp.partition import PartitionError
from rnsqp.system import ModelError, State, System
from rnsqp.task import TaskError
from rnsqp.tasks import (BaseAttitude, CenterOfMass, EndLinkMotion, InertialDamping, JointAcceleration, JointLimits,
                   Posture, Reactionless)

_LINK = '<inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'


def _write(tmp_path, body: str, extra: str = "", name: str = "robot.xml"):
    text = (f'<mujoco><compiler angle="radian" inertiafromgeom="false"/><option timestep="0.001" gravity="0 0 0"/>'
            f'<worldbody>{body}</worldbody>{extra}</mujoco>')
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def arm():
    return rnsqp.load("space-arm7")


# ---- robot files ------------------------------------------------------------------------------
def test_missing_robot_file_and_unknown_robot_name(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.xml"):
        System(tmp_path / "nothere.xml")
    with pytest.raises(FileNotFoundError, match=r"no robot 'space-arm8'.*space-arm7"):
        rnsqp.load("space-arm8")


def test_malformed_robot_file_names_the_file_and_the_parser_line(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco>\n  <worldbody>\n    <body name=\"a\">\n      <geom size=\"0.1\"\n  </worldbody>\n</mujoco>\n")
    with pytest.raises(ModelError) as exc:
        System(path)
    msg = str(exc.value)
    assert str(path) in msg and "Line number=4" in msg, msg  # the unclosed <geom> is on line 4


def test_body_pinocchio_rejects_is_named(tmp_path):
    """A body with a geom but no inertial (inertiafromgeom off) has no mass of its own: MuJoCo accepts it
    (its welded child carries mass), Pinocchio refuses with a bare C++ error; we name the file and body."""
    body = (f'<body name="l1"><joint name="j1" axis="0 0 1"/>{_LINK}'
            '<body name="ghost" pos="0.2 0 0"><geom type="box" size="0.1 0.1 0.1"/><joint name="j2" axis="0 1 0"/>'
            f'<body name="payload" pos="0.1 0 0">{_LINK}</body></body></body>')
    path = _write(tmp_path, body, '<actuator><motor joint="j1"/><motor joint="j2"/></actuator>')
    with pytest.raises(ModelError) as exc:
        System(path)
    msg = str(exc.value)
    assert str(path) in msg and "'ghost'" in msg and "From file" not in msg, msg


def test_home_keyframe_outside_joint_limits_is_refused(tmp_path):
    body = f'<body name="l1"><joint name="elbow" axis="0 0 1" range="-1 1" limited="true"/>{_LINK}</body>'
    path = _write(tmp_path, body, '<actuator><motor joint="elbow"/></actuator>'
                                  '<keyframe><key name="home" qpos="1.5"/></keyframe>')
    with pytest.raises(ModelError, match=r"keyframe 'home' puts joint 'elbow' at 1\.5, outside its range \[-1, 1\]"):
        System(path)


# ---- partitions -------------------------------------------------------------------------------
def test_partition_with_an_unknown_joint(arm):
    with pytest.raises(PartitionError, match=r"unknown joint 'shoulder9'.*joints: root"):
        arm.make_partition("p", base=["root"], active=["shoulder9"])
    with pytest.raises(PartitionError, match=r"no partition 'nosuch'.*has: base, attitude"):
        arm.partition("nosuch")
    with pytest.raises(TaskError, match=r"task 'reactionless'.*'root'.*it is a joint"):
        rnsqp.Controller(arm, Reactionless("root"))


def test_partition_named_like_a_joint_warns_which_was_used(tmp_path):
    """A free joint called 'base' and a partition called 'base': the partition is used, and said so."""
    body = (f'<body name="sat"><freejoint name="base"/>{_LINK}'
            f'<body name="l1"><joint name="j1" axis="0 0 1"/>{_LINK}'
            f'<body name="l2" pos="0.3 0 0"><joint name="j2" axis="0 1 0"/>{_LINK}</body></body></body>')
    extra = ('<custom><text name="rnsqp:partition:base" data="base=base[3:6]; eliminate=base[0:3]; active=*"/></custom>'
             '<actuator><motor joint="j1"/><motor joint="j2"/></actuator>')
    robot = System(_write(tmp_path, body, extra))
    with pytest.warns(UserWarning, match=r"'base' names both a partition and a joint; the partition \(base=base\[3:6\]"):
        part = robot.partition("base")
    assert part.base == (3, 4, 5)  # the partition's rows, not the joint's six


# ---- tasks ------------------------------------------------------------------------------------
def test_task_on_an_unknown_frame(arm):
    with pytest.raises(TaskError, match=r"task 'endlink:toolx'.*no frame 'toolx'.*tool"):
        rnsqp.Controller(arm, EndLinkMotion("toolx"))


def test_reference_of_the_wrong_size(arm):
    ctrl = rnsqp.Controller(arm, Reactionless("base") / Posture(target=np.zeros(3)))
    with pytest.raises(TaskError, match=r"task 'posture': reference value has shape \(3,\), expected \(7,\)"):
        ctrl.step(arm.keyframe())
    ctrl = rnsqp.Controller(arm, EndLinkMotion("tool", target=[0.1, 0.2]))
    with pytest.raises(TaskError, match=r"expected \(3,\)"):
        ctrl.step(arm.keyframe())


def test_nan_or_inf_in_a_state_a_reference_or_a_gain(arm):
    ctrl = rnsqp.Controller(arm, Reactionless("base") / Posture())
    home = arm.keyframe()
    v = home.v.copy()
    v[8] = np.inf
    with pytest.raises(ValueError, match=r"velocity v is not finite at indices \[8\]"):
        ctrl.step(State(q=home.q, v=v))
    q = home.q.copy()
    q[2] = np.nan
    with pytest.raises(ValueError, match=r"configuration q is not finite at indices \[2\]"):
        ctrl.step(State(q=q, v=home.v))
    ctrl = rnsqp.Controller(arm, EndLinkMotion("tool", target=[np.nan, 0.0, 1.0]))
    with pytest.raises(TaskError, match=r"task 'endlink:tool': reference value is not finite"):
        ctrl.step(home)
    with pytest.raises(TaskError, match=r"task 'posture': kp is not finite"):
        Posture(kp=np.nan)
    with pytest.raises(TaskError, match=r"task 'com': kd is not finite"):
        CenterOfMass(kd=np.inf)


@pytest.mark.parametrize("make, culprit", [
    (lambda: Posture(kp=-1.0), "kp"),
    (lambda: Posture(kd=[1.0, -2.0]), "kd"),
    (lambda: EndLinkMotion("tool", kd=-20.0), "kd"),
    (lambda: BaseAttitude(kp=-1.0), "kp"),
    (lambda: Reactionless("base", weight=-1.0), "weight"),
    (lambda: JointAcceleration(np.zeros(7), weight=-0.1), "weight"),
    (lambda: JointLimits(weight=-1.0), "weight"),
    (lambda: InertialDamping("base", gain=-1.0), "gain"),
    (lambda: InertialDamping("base", gain=np.diag([1.0, 1.0, -1.0])), "gain"),
    (lambda: -2.0 * Posture(), "weight"),
])
def test_negative_gain_or_weight_is_refused(make, culprit):
    with pytest.raises(TaskError, match=rf"task '\w+'?.*{culprit}"):
        make()


def test_zero_gains_and_weights_stay_allowed():
    """A zero gain (no feedback) or weight (task switched off) is legitimate and must not be refused."""
    Posture(kp=0.0, kd=0.0, weight=0.0)
    InertialDamping("base", gain=np.zeros((6, 6)))


# ---- solvers and the command line ---------------------------------------------------------------
def test_unknown_and_uninstalled_solver_names(arm):
    with pytest.raises(ValueError, match=r"unknown QP solver 'quadprogg'.*usable here: hqp, proxsuite"):
        rnsqp.Controller(arm, Reactionless("base"), solver="quadprogg")
    with pytest.raises(ValueError, match=r"'mosek' is known to qpsolvers but not installed"):
        rnsqp.Controller(arm, Reactionless("base"), solver="mosek")


def test_cli_unknown_scenario_lists_the_valid_ones(capsys):
    assert main(["run", "space-arm9", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "no scenario 'space-arm9'" in err and "space-arm7" in err and "cleaning" in err


def test_cli_contradictory_or_impossible_flags(capsys):
    # (bench's --quick with --ticks is not a contradiction: --ticks overrides the quick tick count, see test_bench)
    assert main(["bench", "--ticks", "0", "--cases", "chain-7"]) == 2
    assert "--ticks must be >= 1" in capsys.readouterr().err
    assert main(["run", "space-arm7", "--duration", "-1", "--no-progress"]) == 2
    assert "--duration must be a positive" in capsys.readouterr().err
    assert main(["run", "space-arm7", "--controller", "pid", "--no-progress"]) == 2
    assert "no controller 'pid'" in capsys.readouterr().err
