"""A robot loaded into both Pinocchio (control model) and MuJoCo (physics) from one model file.

The System owns what Pinocchio does not keep from MJCF — joint springs and dampers, the actuator
map and its torque limits, keyframes, partitions — and hands them to the controller. All vectors
a System returns are in Pinocchio coordinates (see :mod:`rnsqp.bridge` for the conversion).
Units: SI (m, rad, kg, N, N·m, s).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from . import model_error, urdf
from .bridge import StateBridge
from .dynamics import Dynamics, Workspace
from .partition import Partition, PartitionError, parse_partition

_PARTITION_PREFIX = "rnsqp:partition:"
_VELOCITY_PREFIX = "rnsqp:velocity_limit:"  # MJCF <custom><numeric name="rnsqp:velocity_limit:JOINT" data="V"/>
_ACC_PREFIX = "rnsqp:acc_limit:"  # MJCF <custom><numeric name="rnsqp:acc_limit:JOINT" data="A"/>


def _robots_dir() -> Path:
    """The robot files: ``rnsqp/robots`` in an installed distribution (package data), else the source tree's
    top-level ``robots/`` (an editable install or a checkout)."""
    here = Path(__file__).resolve().parent
    for cand in (here / "robots", here.parent / "robots"):
        if cand.is_dir():
            return cand
    raise FileNotFoundError(f"no robots folder next to {here} (installed: {here / 'robots'}; source tree: "
                            f"{here.parent / 'robots'})")


ROBOTS_DIR = _robots_dir()


class ModelError(ValueError):
    """A model file uses something rnsqp cannot represent faithfully in both engines."""


@dataclass
class State:
    """Robot state in Pinocchio coordinates: configuration q (nq) and velocity v (nv), time t [s]."""

    q: np.ndarray
    v: np.ndarray
    t: float = 0.0


class System:
    """One robot: Pinocchio model + MuJoCo model + what only the System keeps.

    Attributes:
        name: robot name (file stem).
        path: the model file.
        model: Pinocchio model; ``mj_model``: MuJoCo model; ``bridge``: the state conversion.
        nq, nv, nu: configuration, velocity and actuator dimensions.
        dof_slices: joint name -> slice of the velocity vector.
        actuated: velocity index of each actuator's joint (actuator order).
        gear: actuator gear (joint torque = gear * actuator force).
        torque_lower, torque_upper: joint-torque limits per actuator [N·m or N]; ±inf if none.
        stiffness, damping: joint spring stiffness [N·m/rad] and damping [N·m·s/rad] per dof.
        spring_q: spring rest positions in Pinocchio coordinates per dof (NaN where no spring).
        q_lower, q_upper: joint position limits per dof in Pinocchio coordinates (±inf if none,
            NaN rows for free joints).
        partitions: name -> Partition, in file order; the first is the default.
        velocity_limit: joint speed limit |v| per dof [rad/s or m/s] from a URDF's ``<limit velocity>`` or an
            MJCF's ``<custom><numeric name="rnsqp:velocity_limit:JOINT" data="V"/>`` (inf where none).
        acc_limit: joint acceleration limit |dv| per dof [rad/s² or m/s²] from an MJCF's
            ``<numeric name="rnsqp:acc_limit:JOINT" data="A"/>`` (inf where none: the controller then
            brakes at a default, see :class:`rnsqp.formulation.LimitTables`). Both are read by a
            Controller when it is made; :meth:`set_joint_limits` changes them by joint name.
    """

    def __init__(self, path: str | Path, partition: str | Partition | None = None, name: str | None = None,
                 floating: bool = False, srdf: str | Path | None = None, home: str | None = None,
                 feet: tuple[str, ...] = ()):
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"robot model file not found: {path}")
        self.path = path
        self.name = name or path.stem
        is_urdf = path.suffix.lower() == ".urdf"
        if not is_urdf and (floating or srdf is not None or home is not None or feet):
            raise ModelError(f"{path}: floating/srdf/home/feet apply to URDF files; an MJCF declares its free joint and keys")
        built = None
        if is_urdf:  # rnsqp.urdf owns the conversion (package:// meshes, free joint, motors, SRDF keys)
            try:
                built = urdf.build(path, floating=floating, srdf=srdf, home=home, feet=feet)
            except urdf.URDFError as exc:
                raise ModelError(str(exc)) from exc
            self.mj_model = built.mj_model
        else:
            try:
                self.mj_model = mujoco.MjModel.from_xml_path(str(path))
            except Exception as exc:  # MuJoCo's error names the element; keep it
                raise ModelError(f"{path}: MuJoCo cannot load it: {str(exc).strip()}".replace("\n", "; ")) from exc
        self.nq, self.nv, self.nu = self.mj_model.nq, self.mj_model.nv, self.mj_model.nu
        self._read_joints()  # before Pinocchio: it crashes on some joints we reject with a clear error
        self.model = built.pin_model if built is not None else self._build_pinocchio()
        self.model_error = model_error.active()  # the controller's model only; MuJoCo's stays as the file says
        if self.model_error is not None and self.model_error.percent > 0.0:
            model_error.perturb_inertias(self.model, self.model_error)
        self.velocity_limit = np.full(self.nv, np.inf)
        self.acc_limit = np.full(self.nv, np.inf)
        if built is not None:
            for jname, vmax in built.velocity_limit.items():
                self.velocity_limit[self.dof_slices[jname]] = vmax
        self._read_joint_numerics()
        # Pinocchio's MJCF parser keeps its own default gravity; the file's <option gravity> rules
        self.model.gravity = pin.Motion(np.concatenate([self.mj_model.opt.gravity, np.zeros(3)]))
        self.bridge = StateBridge(self.model, self.mj_model)
        # velocity index of each single-dof joint and its index in q (free joints shift q by one)
        self._scalar_dofs = np.array([sl.start for sl in self.dof_slices.values() if sl.stop - sl.start == 1], dtype=int)
        self._scalar_q = self._scalar_dofs + np.array([self._q_offset(i) for i in self._scalar_dofs], dtype=int)
        self._check_keyframes()
        self._read_actuators()
        self.partitions: dict[str, Partition] = {}
        self._read_partitions()
        self._default_partition = self.partition(partition) if partition is not None else None

    @classmethod
    def from_file(cls, path: str | Path, partition: str | Partition | None = None, floating: bool = False,
                  srdf: str | Path | None = None, home: str | None = None, feet: tuple[str, ...] = ()) -> "System":
        """Load an MJCF or URDF file; ``partition`` selects the default partition by name.

        URDF only (see :mod:`rnsqp.urdf`): ``floating=True`` gives the root link a free joint
        ``root_joint`` (MuJoCo free joint, Pinocchio ``JointModelFreeFlyer``) and adds a floor at
        z = 0; ``srdf`` turns its ``group_state`` poses into keyframes, ``home`` names the one
        copied to ``"home"``; ``feet`` are frames a floating robot's keyframes put on the floor.
        """
        return cls(path, partition=partition, floating=floating, srdf=srdf, home=home, feet=feet)

    # ---- reading the model -------------------------------------------------------------------
    def _read_joints(self) -> None:
        m = self.mj_model
        self.dof_slices: dict[str, slice] = {}
        self.joint_names: list[str] = []
        self.stiffness = np.zeros(self.nv)
        self.damping = np.array(m.dof_damping, dtype=float)
        self.spring_q = np.full(self.nv, np.nan)
        self.q_lower = np.full(self.nv, -np.inf)
        self.q_upper = np.full(self.nv, np.inf)
        for b in range(m.nbody):
            if m.body_jntnum[b] > 1:
                bname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
                raise ModelError(
                    f"{self.path}: body {bname!r} has {m.body_jntnum[b]} joints; Pinocchio makes them a composite "
                    "joint whose Coriolis matrix is wrong (pinocchio#2053). Put each joint in its own body "
                    "(scripts/split_joints.py does it; see robots/CONVENTIONS.md)"
                )
        for j in range(m.njnt):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
            jtype = m.jnt_type[j]
            vadr, qadr = m.jnt_dofadr[j], m.jnt_qposadr[j]
            if jtype == mujoco.mjtJoint.mjJNT_BALL:
                raise ModelError(f"{self.path}: joint {name!r} is a ball joint; use hinges (see robots/CONVENTIONS.md)")
            width = 6 if jtype == mujoco.mjtJoint.mjJNT_FREE else 1
            sl = slice(vadr, vadr + width)
            self.dof_slices[name] = sl
            self.joint_names.append(name)
            if np.any(m.dof_frictionloss[sl] != 0):
                raise ModelError(f"{self.path}: joint {name!r} has frictionloss, which Pinocchio cannot model")
            if jtype == mujoco.mjtJoint.mjJNT_FREE:
                if m.jnt_stiffness[j] != 0 or np.any(m.dof_damping[sl] != 0) or np.any(m.dof_armature[sl] != 0):
                    raise ModelError(f"{self.path}: free joint {name!r} has stiffness/damping/armature; not supported")
                self.q_lower[sl] = np.nan
                self.q_upper[sl] = np.nan
                continue
            self.stiffness[vadr] = m.jnt_stiffness[j]
            if m.jnt_stiffness[j] != 0:
                self.spring_q[vadr] = m.qpos_spring[qadr] - m.qpos0[qadr]
            if m.jnt_limited[j]:
                self.q_lower[vadr] = m.jnt_range[j, 0] - m.qpos0[qadr]
                self.q_upper[vadr] = m.jnt_range[j, 1] - m.qpos0[qadr]
        self._spring_rest = np.nan_to_num(self.spring_q)

    def _read_joint_numerics(self) -> None:
        """MJCF custom numerics ``rnsqp:velocity_limit:JOINT`` and ``rnsqp:acc_limit:JOINT`` (one positive value)."""
        m = self.mj_model
        for i in range(m.nnumeric):
            nname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_NUMERIC, i) or ""
            for prefix, kind in ((_VELOCITY_PREFIX, "velocity"), (_ACC_PREFIX, "acceleration")):
                if not nname.startswith(prefix):
                    continue
                jname = nname[len(prefix):]
                adr, size = m.numeric_adr[i], m.numeric_size[i]
                if size != 1:
                    raise ModelError(f"{self.path}: numeric {nname!r} must hold one value, has {size}")
                try:
                    self.set_joint_limits(jname, **{kind: float(m.numeric_data[adr])})
                except (KeyError, ValueError) as exc:
                    raise ModelError(f"{self.path}: numeric {nname!r}: {exc}") from exc

    def set_joint_limits(self, joint: str, velocity: float | None = None, acceleration: float | None = None) -> None:
        """Set a single-dof joint's speed limit [rad/s or m/s] and/or acceleration limit [rad/s² or m/s²].

        A Controller reads them when it is made (later changes need a new Controller). inf removes a limit."""
        sl = self.dof_slices.get(joint)
        if sl is None:
            raise KeyError(f"robot {self.name!r} has no joint {joint!r} (joints: {', '.join(self.joint_names)})")
        if sl.stop - sl.start != 1:
            raise ValueError(f"joint {joint!r} of robot {self.name!r} has {sl.stop - sl.start} dofs; "
                             "velocity and acceleration limits apply to single-dof joints")
        for label, val, arr in (("velocity", velocity, self.velocity_limit), ("acceleration", acceleration, self.acc_limit)):
            if val is None:
                continue
            if not (val > 0):  # also refuses NaN
                raise ValueError(f"joint {joint!r}: {label} limit must be positive, got {val}")
            arr[sl] = val

    def _build_pinocchio(self) -> pin.Model:
        """Pinocchio's model of the MJCF; its C++ errors name neither the file nor the body, so add both."""
        try:
            return pin.buildModelFromMJCF(str(self.path))
        except Exception as exc:  # Pinocchio raises a bare ValueError/RuntimeError with its source path
            lines = [ln for ln in str(exc).splitlines() if ln.startswith("message:")]
            why = lines[-1][len("message:"):].strip() if lines else str(exc).strip()
            m = self.mj_model
            massless = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
                        for b in range(1, m.nbody) if m.body_mass[b] <= 0.0]
            hint = (f"; bodies with no mass of their own: {', '.join(repr(b) for b in massless)} (give each an "
                    "<inertial> or a geom with mass: Pinocchio reads every body's inertia on its own)") if massless else ""
            raise ModelError(f"{self.path}: Pinocchio cannot build the model: {why}{hint}") from exc

    def _check_keyframes(self) -> None:
        """Refuse a keyframe that puts a limited joint outside its range (MuJoCo would push it back at t = 0)."""
        m = self.mj_model
        for k in range(m.nkey):
            kname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_KEY, k) or f"key{k}"
            for j in range(m.njnt):
                if not m.jnt_limited[j] or int(m.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                    continue
                lo, hi = m.jnt_range[j]
                val = m.key_qpos[k, m.jnt_qposadr[j]]
                tol = 1e-9 * max(1.0, abs(lo), abs(hi))  # round-off of a value written at the limit itself
                if not (lo - tol <= val <= hi + tol):
                    jname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
                    raise ModelError(f"{self.path}: keyframe {kname!r} puts joint {jname!r} at {val:.6g}, outside its "
                                     f"range [{lo:.6g}, {hi:.6g}] (MuJoCo qpos units: rad or m)")

    def _read_actuators(self) -> None:
        m = self.mj_model
        self.actuated = np.zeros(self.nu, dtype=int)
        self.gear = np.ones(self.nu)
        self.actuator_names: list[str] = []
        self.torque_lower = np.full(self.nu, -np.inf)
        self.torque_upper = np.full(self.nu, np.inf)
        for a in range(m.nu):
            aname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator{a}"
            if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
                raise ModelError(f"{self.path}: actuator {aname!r} does not drive a joint; only joint motors are supported")
            if m.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_FIXED or m.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_NONE:
                raise ModelError(f"{self.path}: actuator {aname!r} is not a plain motor (gain fixed, no bias)")
            jid = m.actuator_trnid[a, 0]
            if m.jnt_type[jid] in (mujoco.mjtJoint.mjJNT_FREE, mujoco.mjtJoint.mjJNT_BALL):
                raise ModelError(f"{self.path}: actuator {aname!r} drives a multi-dof joint; not supported")
            gear = m.actuator_gear[a, 0] * m.actuator_gainprm[a, 0]
            self.actuated[a] = m.jnt_dofadr[jid]
            self.gear[a] = gear
            self.actuator_names.append(aname)
            lo, hi = -np.inf, np.inf
            if m.actuator_forcelimited[a]:
                lo, hi = m.actuator_forcerange[a] * m.actuator_gear[a, 0]
            if m.actuator_ctrllimited[a]:
                clo, chi = m.actuator_ctrlrange[a] * gear
                lo, hi = max(lo, min(clo, chi)), min(hi, max(clo, chi))
            self.torque_lower[a], self.torque_upper[a] = min(lo, hi), max(lo, hi)
        if self.nu == 0 and self.path.suffix.lower() == ".urdf":
            # a URDF gets one motor per non-fixed joint, so none means nothing to control. An MJCF
            # without <actuator> stays allowed: passive models serve as references (tests/test_endlink)
            raise ModelError(f"{self.path}: no actuator, so nothing to control (the URDF has no non-fixed joint)")
        if len(set(self.actuated.tolist())) != self.nu:
            raise ModelError(f"{self.path}: two actuators drive the same joint")
        # selection matrix S: tau_generalized = S^T tau_actuators (joint units)
        self.S = np.zeros((self.nu, self.nv))
        self.S[np.arange(self.nu), self.actuated] = 1.0
        self.unactuated = np.array([i for i in range(self.nv) if i not in set(self.actuated.tolist())], dtype=int)

    def _read_partitions(self) -> None:
        m = self.mj_model
        actuated_joints = {
            name for name, sl in self.dof_slices.items() if sl.stop - sl.start == 1 and sl.start in set(self.actuated.tolist())
        }
        for i in range(m.ntext):
            tname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TEXT, i) or ""
            if not tname.startswith(_PARTITION_PREFIX):
                continue
            adr, size = m.text_adr[i], m.text_size[i]
            spec = bytes(m.text_data[adr : adr + size]).split(b"\0")[0].decode()
            pname = tname[len(_PARTITION_PREFIX) :]
            try:
                self.partitions[pname] = parse_partition(pname, spec, self.dof_slices, actuated_joints)
            except PartitionError as exc:
                raise PartitionError(f"{self.path}: {exc}") from exc
        self._actuated_joints = actuated_joints

    # ---- partitions --------------------------------------------------------------------------
    def partition(self, which: str | Partition | None = None) -> Partition:
        """A partition by name (None: the default one, i.e. the first in the file)."""
        if isinstance(which, Partition):
            return which
        if which is None:
            if getattr(self, "_default_partition", None) is not None:
                return self._default_partition
            if not self.partitions:
                raise PartitionError(f"robot {self.name!r} declares no partition; build one with System.make_partition")
            return next(iter(self.partitions.values()))
        if which not in self.partitions:
            what = " (it is a joint: a partition argument names a partition; System.make_partition builds one from " \
                   "joint names)" if which in self.dof_slices else ""
            raise PartitionError(f"robot {self.name!r} has no partition {which!r}{what} "
                                 f"(has: {', '.join(self.partitions) or 'none'})")
        if which in self.dof_slices:  # the rule: a name given as a partition is always the partition
            warned = self.__dict__.setdefault("_ambiguous_warned", set())
            if which not in warned:
                warned.add(which)
                warnings.warn(f"robot {self.name!r}: {which!r} names both a partition and a joint; the partition "
                              f"({self.partitions[which].spec}) is used, as it always is for a partition argument",
                              stacklevel=3)
        return self.partitions[which]

    def make_partition(
        self,
        name: str,
        base: list[str] | str = (),
        active: list[str] | str = "*",
        passive: list[str] | str = (),
        eliminate: list[str] | str = (),
        link: str | None = None,
    ) -> Partition:
        """Build a partition from joint names (each may carry a dof slice, e.g. ``"root[3:6]"``)."""

        def words(x: list[str] | str) -> str:
            return x if isinstance(x, str) else " ".join(x)

        spec = f"base={words(base)}; active={words(active)}; passive={words(passive)}; eliminate={words(eliminate)}"
        if link:
            spec += f"; link={link}"
        return parse_partition(name, spec, self.dof_slices, self._actuated_joints)

    # ---- states ------------------------------------------------------------------------------
    def keyframe(self, name: str = "home") -> State:
        """A keyframe of the model file as a Pinocchio state (velocity from the key's qvel).

        A URDF loaded with an SRDF has one keyframe per SRDF ``group_state`` (by its name) and ``home``.
        """
        m = self.mj_model
        for k in range(m.nkey):
            if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_KEY, k) == name:
                q = self.bridge.q_from_qpos(m.key_qpos[k])
                return State(q=q, v=self.bridge.v_from_qvel(q, m.key_qvel[k]))
        if name == "home":
            return State(q=self.bridge.q_from_qpos(m.qpos0), v=np.zeros(self.nv))
        raise KeyError(f"robot {self.name!r} has no keyframe {name!r}")

    def state_from_mujoco(self, data: mujoco.MjData) -> State:
        """Read MuJoCo's state into Pinocchio coordinates."""
        q = self.bridge.q_from_qpos(data.qpos)
        return State(q=q, v=self.bridge.v_from_qvel(q, data.qvel), t=float(data.time))

    def state_to_mujoco(self, state: State, data: mujoco.MjData) -> None:
        """Write a Pinocchio state into MuJoCo (qpos, qvel, time)."""
        data.qpos[:] = self.bridge.qpos_from_q(state.q)
        data.qvel[:] = self.bridge.qvel_from_v(state.q, state.v)
        data.time = state.t

    def make_mujoco_data(self, state: State | None = None) -> mujoco.MjData:
        """A fresh MjData at ``state`` (default: the home keyframe), forward-computed."""
        data = mujoco.MjData(self.mj_model)
        self.state_to_mujoco(state or self.keyframe(), data)
        mujoco.mj_forward(self.mj_model, data)
        return data

    def torque_to_ctrl(self, tau: np.ndarray) -> np.ndarray:
        """MuJoCo ctrl from actuator joint torques (actuator order) [N·m]; never clamps."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.nu,):
            raise ValueError(f"robot {self.name!r}: torque vector has shape {tau.shape}, expected ({self.nu},)")
        return tau / self.gear

    def random_state(self, rng: np.random.Generator, speed: float = 1.0) -> State:
        """A random state: joints within their limits (or ±pi), a random base pose, random speeds."""
        q = pin.neutral(self.model)
        for name, sl in self.dof_slices.items():
            if sl.stop - sl.start == 6:
                qa = sl.start + self._q_offset(sl.start)
                q[qa : qa + 3] = rng.uniform(-1, 1, 3)
                quat = rng.normal(size=4)
                q[qa + 3 : qa + 7] = quat / np.linalg.norm(quat)
            else:
                i = sl.start
                lo, hi = self.q_lower[i], self.q_upper[i]
                lo = lo if math.isfinite(lo) else -math.pi
                hi = hi if math.isfinite(hi) else math.pi
                q[i + self._q_offset(i)] = rng.uniform(lo, hi)
        return State(q=q, v=speed * rng.normal(size=self.nv))

    def _q_offset(self, vadr: int) -> int:
        # each free joint before a dof adds one extra q coordinate (quaternion)
        return sum(1 for f in self.bridge.free if f.vadr < vadr)

    # ---- model quantities --------------------------------------------------------------------
    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Per-dof joint positions from a configuration (Pinocchio coordinates; NaN on free-joint dofs)."""
        out = np.full(self.nv, np.nan)
        out[self._scalar_dofs] = q[self._scalar_q]
        return out

    def joint_position_index(self, dofs) -> slice | np.ndarray | None:
        """Where the positions of the dofs ``dofs`` sit in q: ``q[k] == joint_positions(q)[dofs]`` for the returned
        index ``k`` (a slice where contiguous), read once instead of a full joint_positions a tick; None if some
        dof is not a single-dof joint's (a free joint's: joint_positions gives NaN there)."""
        where = np.full(self.nv, -1, dtype=int)
        where[self._scalar_dofs] = self._scalar_q
        k = where[np.asarray(dofs, dtype=int)]
        if k.size == 0 or np.any(k < 0):
            return None
        if np.all(np.diff(k) == 1):
            return slice(int(k[0]), int(k[-1]) + 1)
        k.flags.writeable = False
        return k

    def passive_force(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Joint spring and damper forces in Pinocchio coordinates [N·m]: ``-K(q - q_s) - D v``."""
        out = -self.damping * v
        if self._scalar_dofs.size:  # springs sit on single-dof joints only (free joints have none)
            k = self.stiffness[self._scalar_dofs]
            out[self._scalar_dofs] -= k * (q[self._scalar_q] - self._spring_rest[self._scalar_dofs])
        return out

    def frame_id(self, name: str) -> int:
        """Pinocchio frame id of a site or body; error naming the robot and the frame otherwise."""
        cache = self.__dict__.get("_frame_ids")
        if cache is None:
            cache = self.__dict__["_frame_ids"] = {}
        fid = cache.get(name)
        if fid is None:
            fid = cache[name] = self._find_frame(name)
        return fid

    def _find_frame(self, name: str) -> int:
        if not self.model.existFrame(name):
            frames = [f.name for f in self.model.frames if f.type in (pin.FrameType.OP_FRAME, pin.FrameType.BODY)]
            raise KeyError(f"robot {self.name!r} has no frame {name!r} (sites and bodies: {', '.join(frames)})")
        for ftype in (pin.FrameType.OP_FRAME, pin.FrameType.BODY):  # a site wins over a body of the same name
            if self.model.existFrame(name, ftype):
                return self.model.getFrameId(name, ftype)
        return self.model.getFrameId(name)

    def dynamics(self, q: np.ndarray, v: np.ndarray, workspace: Workspace | None = None) -> Dynamics:
        """Everything the algebra and the QP need at one state (see :class:`rnsqp.dynamics.Dynamics`).

        ``workspace``: Pinocchio Data to reuse (a controller keeps one); None makes a fresh one."""
        for label, x, n in (("configuration q", q, self.nq), ("velocity v", v, self.nv)):
            x = np.asarray(x)
            if x.shape != (n,):
                raise ValueError(f"robot {self.name!r}: {label} has shape {x.shape}, expected ({n},)")
            if not math.isfinite(float(np.add.reduce(x, None))) and not np.isfinite(x).all():  # x.sum(), unwrapped
                bad = np.flatnonzero(~np.isfinite(x)).tolist()
                raise ValueError(f"robot {self.name!r}: {label} is not finite at indices {bad}")
        return Dynamics(self, np.asarray(q, dtype=float), np.asarray(v, dtype=float), workspace)

    def __repr__(self) -> str:
        return f"System({self.name!r}, nq={self.nq}, nv={self.nv}, nu={self.nu}, partitions={list(self.partitions)})"


def robot_path(name: str) -> Path:
    """Path of ``robots/<name>.xml`` or of a URDF robot's file; error listing the robots otherwise."""
    if name in urdf.ROBOTS:
        return urdf.robots_dir() / urdf.ROBOTS[name].urdf
    path = ROBOTS_DIR / f"{name}.xml"
    if not path.is_file():
        raise FileNotFoundError(f"no robot {name!r} in {ROBOTS_DIR} (robots: {', '.join(list_robots())})")
    return path


def list_robots() -> list[str]:
    """Names of the robots: the MJCF files in robots/ and the URDF robots of :data:`rnsqp.urdf.ROBOTS`."""
    return sorted([p.stem for p in ROBOTS_DIR.glob("*.xml")] + list(urdf.ROBOTS))


def load(name: str, partition: str | None = None) -> System:
    """Load robot ``name`` (robots/ MJCF, or a URDF robot of example-robot-data) into Pinocchio and MuJoCo."""
    if name in urdf.ROBOTS:
        r = urdf.ROBOTS[name]
        srdf = urdf.robots_dir() / r.srdf if r.srdf else None
        return System(robot_path(name), partition=partition, name=name, floating=r.floating, srdf=srdf,
                      home=r.home, feet=r.feet)
    return System(robot_path(name), partition=partition, name=name)
