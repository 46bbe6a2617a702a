"""Posture (joint-space PD) and a plain joint-acceleration task (the paper's arbitrary ddtheta_a)."""

from __future__ import annotations

import numpy as np

from rnsqp.partition import index_or_slice
from rnsqp.task import Task, TaskError, TaskRows, TickContext, as_trajectory, sample_reference, selection_rows

from ._common import joint_indices, check_gains


class Posture(Task):
    """``ddq_j = Kp (q_ref - q) + Kd (dq_ref - dq) + ddq_ref`` on the chosen joints [rad, m].

    ``joints``: joint names (default: every actuated joint, in actuator order: ``System.actuator_names``).
    ``target``: None (the home keyframe), an array or a trajectory in the order of ``joints``, or a dict
    ``{joint name: position}``, which names the joints itself (``joints`` must then be None or the same set).
    """

    def __init__(self, target=None, kp: float = 10.0, kd: float = 2.0 * np.sqrt(10.0), joints=None,
                 name: str = "posture", weight: float = 1.0):
        if isinstance(target, dict):
            if joints is not None and set(joints) != set(target):
                raise TaskError(f"task {name!r}: target names joints {sorted(target)}, joints= names {sorted(joints)}")
            joints = list(target) if joints is None else list(joints)
            target = np.array([float(target[j]) for j in joints])
        self.target, self.kp, self.kd, self.joints = target, kp, kd, joints
        self.name, self.weight = name, weight
        check_gains(self.name, kp=kp, kd=kd, weight=weight)

    def bind(self, system) -> None:
        self.idx = joint_indices(self.name, system, self.joints)
        if self.target is None:
            self.target = system.joint_positions(system.keyframe().q)[self.idx]
        self._ref = as_trajectory(self.target)
        self._qk = system.joint_position_index(self.idx)  # where these joints' positions are in q (None: not all scalar)
        self._vk = index_or_slice(tuple(int(i) for i in self.idx)) if self.idx.size else self.idx
        self._system = system
        self._sel_rows: dict[int, np.ndarray] = {}

    def rows(self, ctx: TickContext) -> TaskRows:
        if self._qk is not None and ctx.system is self._system:
            q = ctx.state.q[self._qk]
        else:
            q = ctx.system.joint_positions(ctx.state.q)[self.idx]
        qr, vr, ar = sample_reference(self.name, self._ref, ctx.t, self.idx.size)
        nx = ctx.layout.nx
        A = self._sel_rows.get(nx)
        if A is None:  # selection_rows' kept matrix, looked up once per size of x
            A = self._sel_rows[nx] = selection_rows(self.idx, nx)
        return TaskRows(A, ar + self.kp * (qr - q) + self.kd * (vr - ctx.state.v[self._vk]), unit_rows=True)


class JointAcceleration(Task):
    """``ddq_j = a(t)``: an explicit joint acceleration (e.g. the null-space input of Eqs. 11–41)."""

    def __init__(self, acceleration, joints=None, name: str = "joint_acceleration", weight: float = 1.0):
        self.acc, self.joints, self.name, self.weight = acceleration, joints, name, weight
        check_gains(self.name, weight=weight)

    def bind(self, system) -> None:
        self.idx = joint_indices(self.name, system, self.joints)
        if not callable(self.acc):
            self._ref = as_trajectory(self.acc)
        else:
            self._ref = None

    def rows(self, ctx: TickContext) -> TaskRows:
        a = self.acc(ctx) if self._ref is None else sample_reference(self.name, self._ref, ctx.t, self.idx.size)[0]
        a = np.asarray(a, float)
        if a.shape != (self.idx.size,):
            raise TaskError(f"task {self.name!r}: acceleration has shape {a.shape}, expected ({self.idx.size},)")
        return TaskRows(selection_rows(self.idx, ctx.layout.nx), a, unit_rows=True)
