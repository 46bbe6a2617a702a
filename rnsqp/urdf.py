"""URDF robots (example-robot-data) as one MuJoCo model and one Pinocchio model that agree.

MuJoCo's URDF import alone does not give a usable System, so :func:`build` edits the parsed model
with ``mujoco.MjSpec`` before compiling it:

* ``package://PKG/rest`` mesh paths are resolved the way ``ROS_PACKAGE_PATH`` would, against the
  ``share`` folders of the installed example-robot-data (:func:`package_roots`); a mesh MuJoCo
  cannot read (only STL, OBJ and MSH) is dropped with a warning that names it (inertias are kept:
  they come from ``<inertial>``, never from geometry);
* URDF ``<dynamics friction>`` (MuJoCo frictionloss, a constraint Pinocchio cannot model) is
  dropped with a warning naming the joints;
* a URDF ``<mimic>`` joint (a MuJoCo equality constraint, which Pinocchio's model does not have)
  is dropped with a warning: the mimicking joint becomes an independent, actuated joint;
* fixed links are kept as bodies (no ``fusestatic``), so soles and tool frames exist in both engines;
* ``floating=True`` puts a free joint ``root_joint`` on the root link (Pinocchio: a
  ``JointModelFreeFlyer`` root of the same name) and a floor plane ``floor`` at z = 0;
* one motor per actuated (non-fixed) joint, gear 1, its control and force ranges the URDF effort
  limit (±inf when the URDF gives none);
* the SRDF ``<group_state>`` poses become keyframes (``home`` is the robot's chosen state); for a
  floating robot the base height puts the ``feet`` frames on the floor.

Visual geometry is discarded (MuJoCo's URDF default): the URDF collision geometry is what MuJoCo
simulates and renders. MuJoCo collides meshes as their convex hulls, which overlap between
neighbouring links (Talos at half_sitting: hip and knee hulls 9 cm deep into the next link but one),
so robot geoms collide with the world (floor, objects) and not with each other. Talos stands on its
URDF foot collision meshes (``leg_*_6_link``: a 0.22 m x 0.135 m flat bottom 0.45 mm below the
sole frame). Units: SI.
"""

from __future__ import annotations

import importlib.metadata
import itertools
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

_DISTRIBUTION = "example-robot-data"
_SHARE_IN_DISTRIBUTION = "cmeel.prefix/share"
_READABLE_MESHES = {".stl", ".obj", ".msh"}
ROOT_JOINT = "root_joint"
FLOOR = "floor"


class URDFError(ValueError):
    """A URDF/SRDF cannot be turned into a faithful MuJoCo + Pinocchio pair (names the culprit)."""


@dataclass(frozen=True)
class URDFRobot:
    """A robot of example-robot-data: files relative to its ``robots`` folder, and how to load it.

    Attributes:
        urdf, srdf: paths relative to :func:`robots_dir` (srdf may be None).
        floating: whether the root link gets a free joint.
        home: name of the SRDF ``group_state`` used as the ``home`` keyframe (None: all joints 0).
        feet: frames put on the floor (z = 0) in every keyframe of a floating robot.
    """

    urdf: str
    srdf: str | None
    floating: bool
    home: str | None
    feet: tuple[str, ...] = ()


# Loadable by name with rnsqp.load(name).
ROBOTS: dict[str, URDFRobot] = {
    "talos": URDFRobot("talos_data/robots/talos_reduced.urdf", "talos_data/srdf/talos.srdf", True, "half_sitting",
                       ("left_sole_link", "right_sole_link")),
    "panda": URDFRobot("panda_description/urdf/panda.urdf", "panda_description/srdf/panda.srdf", False, "default"),
}


# ---- where the files are ----------------------------------------------------------------------
def share_dir() -> Path:
    """The installed example-robot-data ``share`` folder (``<prefix>/share``), found from the package."""
    try:
        dist = importlib.metadata.distribution(_DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError as exc:
        raise URDFError(f"the Python package {_DISTRIBUTION!r} is not installed (it ships the URDF robots)") from exc
    share = Path(str(dist.locate_file(_SHARE_IN_DISTRIBUTION)))
    if not (share / _DISTRIBUTION / "robots").is_dir():
        raise URDFError(f"{_DISTRIBUTION} is installed but {share / _DISTRIBUTION / 'robots'} does not exist")
    return share


def robots_dir() -> Path:
    """``<share>/example-robot-data/robots``: one folder per robot package (talos_data, ...)."""
    return share_dir() / _DISTRIBUTION / "robots"


def package_roots() -> list[Path]:
    """Folders searched for ``package://PKG`` like ``ROS_PACKAGE_PATH``: PKG is ``<root>/PKG``.

    Both spellings in use resolve: ``package://example-robot-data/robots/talos_data/...`` and
    ``package://talos_data/...``.
    """
    try:
        return [share_dir(), robots_dir()]
    except URDFError:
        return []


def resolve_package_uri(uri: str, roots: list[Path], base: Path, what: str) -> Path:
    """A file path for ``uri`` (``package://PKG/rest``, ``file://``, relative to ``base`` or absolute).

    Raises:
        URDFError naming ``what`` (e.g. the mesh), the package and the folders searched.
    """
    if uri.startswith("package://"):
        pkg, _, rest = uri[len("package://") :].partition("/")
        dirs = [r / pkg for r in roots if (r / pkg).is_dir()]
        if not dirs:
            raise URDFError(f"{what}: package {pkg!r} of {uri!r} not found in {', '.join(map(str, roots)) or 'no folder'}")
        path = dirs[0] / rest
        if not path.is_file():
            raise URDFError(f"{what}: {uri!r}: package {pkg!r} is {dirs[0]} but it has no file {rest!r}")
        return path
    path = Path(uri[len("file://") :] if uri.startswith("file://") else uri)
    path = path if path.is_absolute() else base / path
    if not path.is_file():
        raise URDFError(f"{what}: file {uri!r} not found (looked for {path})")
    return path


# ---- SRDF and URDF facts MuJoCo does not keep -------------------------------------------------
def read_srdf_states(path: str | Path) -> dict[str, dict[str, list[float]]]:
    """SRDF ``<group_state name=...><joint name value/>`` -> state name -> joint name -> values.

    A joint's value is a list (one number for a hinge; 7 for a free joint: x y z qx qy qz qw).
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise URDFError(f"{path}: cannot read the SRDF: {exc}") from exc
    states: dict[str, dict[str, list[float]]] = {}
    for gs in root.iter("group_state"):
        name = gs.get("name")
        joints: dict[str, list[float]] = {}
        for j in gs.iter("joint"):
            try:
                joints[j.get("name", "")] = [float(x) for x in (j.get("value") or "").split()]
            except ValueError as exc:
                raise URDFError(f"{path}: group_state {name!r} joint {j.get('name')!r}: bad value {j.get('value')!r}") from exc
        states[name or f"state{len(states)}"] = joints
    return states


@dataclass(frozen=True)
class URDFJoint:
    """A non-fixed URDF joint: effort [N·m or N] and velocity [rad/s or m/s] limits (inf if none)."""

    name: str
    type: str
    effort: float
    velocity: float
    mimic: str | None


def read_urdf_joints(path: str | Path) -> list[URDFJoint]:
    """The URDF's non-fixed joints in file order, with their effort and velocity limits."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise URDFError(f"{path}: cannot read the URDF: {exc}") from exc
    out = []
    for j in root.findall("joint"):
        jtype = j.get("type", "")
        if jtype == "fixed":
            continue
        lim = j.find("limit")
        effort = float(lim.get("effort", "inf")) if lim is not None else np.inf
        velocity = float(lim.get("velocity", "inf")) if lim is not None else np.inf
        mimic = j.find("mimic")
        out.append(URDFJoint(j.get("name", ""), jtype, effort if effort > 0 else np.inf,
                             velocity if velocity > 0 else np.inf, mimic.get("joint") if mimic is not None else None))
    return out


# ---- the two models ---------------------------------------------------------------------------
@dataclass
class URDFModels:
    """What :func:`build` returns: both compiled models and the URDF facts MuJoCo drops."""

    mj_model: mujoco.MjModel
    pin_model: pin.Model
    velocity_limit: dict[str, float] = field(default_factory=dict)  # joint name -> |v| limit (inf if none)
    dropped: list[str] = field(default_factory=list)  # what was dropped, for the record (also warned)


def _warn(msg: str, record: list[str]) -> None:
    record.append(msg)
    warnings.warn(msg, stacklevel=3)


def build(
    path: str | Path,
    floating: bool = False,
    srdf: str | Path | None = None,
    home: str | None = None,
    feet: tuple[str, ...] = (),
    roots: list[Path] | None = None,
) -> URDFModels:
    """Build the MuJoCo and Pinocchio models of a URDF (see the module docstring for what is edited).

    Args:
        path: the URDF file.
        floating: add a free joint (MuJoCo) / free-flyer root (Pinocchio) to the root link.
        srdf: SRDF whose ``group_state`` poses become keyframes of the same names.
        home: the state copied to the keyframe ``home`` (None: no ``home`` key; the System's home is then q = 0).
        feet: frames that a floating robot's keyframes put on the floor z = 0 (base height set so).
        roots: ``package://`` search folders (default :func:`package_roots`).

    Raises:
        URDFError naming the file and the mesh, package, joint or state at fault.
    """
    path = Path(path)
    roots = package_roots() if roots is None else roots
    dropped: list[str] = []
    joints = read_urdf_joints(path)
    try:
        spec = mujoco.MjSpec.from_string(_in_pinocchio_order(path))
    except Exception as exc:
        raise URDFError(f"{path}: MuJoCo cannot parse it: {exc}") from exc
    spec.compiler.fusestatic = False  # keep soles, tool and sensor links as bodies
    # inertia only from <inertial>, as Pinocchio does: a link without one is massless in both engines
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    _resolve_meshes(spec, path, roots, dropped)
    for g in spec.geoms:  # collide with the world, not with each other (see the module docstring)
        g.contype, g.conaffinity = 1, 0

    by_name = {j.name: j for j in spec.joints}
    friction = [j.name for j in spec.joints if j.frictionloss != 0]
    if friction:
        for name in friction:
            by_name[name].frictionloss = 0.0
        _warn(f"{path}: dropped the URDF joint friction (MuJoCo frictionloss, not in Pinocchio's model) of "
              f"joints {', '.join(friction)}", dropped)
    mimics = [j.name for j in joints if j.mimic]
    if mimics:
        for eq in list(spec.equalities):
            spec.delete(eq)
        _warn(f"{path}: URDF mimic joints {', '.join(mimics)} are independent actuated joints here "
              "(Pinocchio's model has no mimic constraint)", dropped)
    for j in joints:
        if j.name not in by_name:
            raise URDFError(f"{path}: joint {j.name!r} of type {j.type!r} has no MuJoCo counterpart")

    if floating:
        root = spec.worldbody.first_body()
        if root is None:
            raise URDFError(f"{path}: no link to put a free joint on")
        root.add_freejoint(name=ROOT_JOINT)
        spec.worldbody.add_geom(name=FLOOR, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], contype=0, conaffinity=1)

    for j in joints:  # one motor per actuated joint, in URDF order; gear 1: ctrl is the joint torque
        act = spec.add_actuator(name=j.name, target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        if np.isfinite(j.effort):
            act.ctrllimited = act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = act.forcerange = [-j.effort, j.effort]
        else:
            act.ctrllimited = act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE

    try:
        mj_model = spec.compile()
    except Exception as exc:
        raise URDFError(f"{path}: MuJoCo cannot compile it: {exc}") from exc
    try:
        pin_model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()) if floating else pin.buildModelFromUrdf(str(path))
    except Exception as exc:
        raise URDFError(f"{path}: Pinocchio cannot build it: {exc}") from exc
    pin_joints = list(pin_model.names)[1:]
    mj_joints = [mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(mj_model.njnt)]
    if pin_joints != mj_joints:  # the bridge maps coordinates by position: the orders must be equal
        bad = next((a, b) for a, b in itertools.zip_longest(pin_joints, mj_joints) if a != b)
        raise URDFError(f"{path}: joint order differs between Pinocchio ({bad[0]!r}) and MuJoCo ({bad[1]!r})")

    if srdf is not None:
        states = read_srdf_states(srdf)
        if home is not None and home not in states:
            raise URDFError(f"{srdf}: no group_state {home!r} (has: {', '.join(states) or 'none'})")
        names = list(states) + (["home"] if home is not None and "home" not in states else [])
        for kname in names:
            qpos = _state_qpos(mj_model, pin_model, states[home if kname == "home" else kname], feet, srdf, kname)
            spec.add_key(name=kname, qpos=qpos)
        mj_model = spec.compile()
    return URDFModels(mj_model, pin_model, {j.name: j.velocity for j in joints}, dropped)


def _in_pinocchio_order(path: Path) -> str:
    """The URDF text with its ``<joint>`` elements sorted by name.

    Pinocchio (through urdfdom's name-sorted joint map) visits a link's children in the order of
    their joints' names; MuJoCo in file order. Sorting the joint elements makes MuJoCo's joint and
    dof order Pinocchio's, so one coordinate layout serves both (MjSpec cannot reorder bodies).
    """
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise URDFError(f"{path}: cannot read the URDF: {exc}") from exc
    joints = root.findall("joint")
    for j in joints:
        root.remove(j)
    root.extend(sorted(joints, key=lambda e: e.get("name", "")))
    return ET.tostring(root, encoding="unicode")


def _resolve_meshes(spec: mujoco.MjSpec, path: Path, roots: list[Path], dropped: list[str]) -> None:
    """Point every mesh at its file; drop meshes MuJoCo cannot read, and their geoms, with a warning."""
    spec.meshdir = ""
    unreadable = []
    for mesh in list(spec.meshes):
        file = resolve_package_uri(mesh.file, roots, path.parent, f"{path}: mesh {mesh.name!r}")
        if file.suffix.lower() not in _READABLE_MESHES:
            unreadable.append(mesh)
            continue
        mesh.file = str(file)
    if unreadable:
        gone = {m.name for m in unreadable}
        geoms = [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname in gone]
        _warn(f"{path}: MuJoCo reads STL/OBJ/MSH only; dropped meshes {', '.join(sorted(gone))} and their geoms on "
              f"links {', '.join(sorted({g.parent.name for g in geoms}))} (inertias kept)", dropped)
        for g in geoms:
            spec.delete(g)
        for m in unreadable:
            spec.delete(m)


def _state_qpos(mj_model: mujoco.MjModel, pin_model: pin.Model, state: dict[str, list[float]],
                feet: tuple[str, ...], srdf: str | Path, kname: str) -> np.ndarray:
    """MuJoCo qpos of an SRDF state; a floating base is placed so that the feet touch z = 0."""
    qpos = mj_model.qpos0.copy()
    for jname, values in state.items():
        jid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, jname)
        if jid < 0:
            raise URDFError(f"{srdf}: group_state {kname!r} sets joint {jname!r}, which the model does not have")
        width = 7 if mj_model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_FREE else 1
        if len(values) != width:
            raise URDFError(f"{srdf}: group_state {kname!r} joint {jname!r} has {len(values)} values, expected {width}")
        adr = mj_model.jnt_qposadr[jid]
        if width == 7:  # SRDF x y z qx qy qz qw -> MuJoCo x y z qw qx qy qz
            values = values[:3] + [values[6]] + values[3:6]
        qpos[adr : adr + width] = values
    free = [j for j in range(mj_model.njnt) if mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if free and feet:
        adr = mj_model.jnt_qposadr[free[0]]
        # URDF: no joint ref, root placement identity, so Pinocchio q = qpos with the quaternion reordered
        q = qpos.copy()
        q[adr + 3 : adr + 7] = np.roll(qpos[adr + 3 : adr + 7], -1)
        q[adr + 3 : adr + 7] /= np.linalg.norm(q[adr + 3 : adr + 7])
        data = pin_model.createData()
        pin.framesForwardKinematics(pin_model, data, q)
        heights = []
        for f in feet:
            if not pin_model.existFrame(f):
                raise URDFError(f"foot frame {f!r} does not exist in the model")
            heights.append(data.oMf[pin_model.getFrameId(f)].translation[2])
        qpos[adr + 2] -= float(np.mean(heights))
    return qpos
