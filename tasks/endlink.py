"""End-link motion: PD on a frame's position, orientation, or selected rows (Eq. 35's S).

Rows ``S J dv = S (a_ref + Kd (v_ref - J v) - Kp e - dJ/dt v)`` with J the frame Jacobian in world
axes (``reference="world"``) or the frame's own axes (``"local"``). ``rows`` selects among
[x, y, z, rx, ry, rz]: ``"position"`` (0, 1, 2), ``"orientation"`` (3, 4, 5), ``"pose"`` (all) or a list.
Targets: for position rows, a 3-vector or a trajectory of one; for orientation rows, a rotation
matrix (constant); for the pose, a pin.SE3.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rnsqp.partition import index_or_slice
from rnsqp.task import MotionTask, TaskError, TickContext, as_trajectory, sample_reference

from ._common import check_frame, check_gains

_ROWS = {"position": (0, 1, 2), "orientation": (3, 4, 5), "pose": (0, 1, 2, 3, 4, 5)}


class EndLinkMotion(MotionTask):
    def __init__(self, frame: str, target=None, kp: float = 100.0, kd: float = 20.0, rows="position",
                 reference: str = "world", name: str | None = None, weight: float = 1.0):
        self.frame, self.target, self.kp, self.kd = frame, target, kp, kd
        self.sel = np.array(_ROWS[rows] if isinstance(rows, str) else tuple(rows), dtype=int)
        if self.sel.size == 0 or self.sel.min() < 0 or self.sel.max() > 5:
            raise TaskError(f"task {name or frame!r}: rows must be in 0..5, got {rows!r}")
        self.reference = reference
        self._position_only = bool(self.sel.max() < 3)
        # the rows picked each tick: a slice where they are a contiguous run (no gather), else the index array
        self._pick = index_or_slice(tuple(int(i) for i in self.sel))
        self.name, self.weight = name or f"endlink:{frame}", weight
        check_gains(self.name, kp=kp, kd=kd, weight=weight)

    def bind(self, system) -> None:
        check_frame(f"task {self.name!r}", system, self.frame)
        st = system.keyframe()
        pose0 = system.dynamics(st.q, st.v).frame_placement(self.frame)
        tgt = self.target
        if tgt is None:
            tgt = pose0
        if isinstance(tgt, pin.SE3):
            self._pos = as_trajectory(tgt.translation)
            self._rot = tgt.rotation.copy()
        elif np.asarray(tgt if not hasattr(tgt, "sample") else np.zeros(3)).shape == (3, 3):
            self._pos, self._rot = as_trajectory(pose0.translation), np.asarray(tgt, float)
        else:
            self._pos, self._rot = as_trajectory(tgt), pose0.rotation.copy()

    def compute_error(self, ctx: TickContext):
        M = ctx.dyn.frame_placement(self.frame)
        p, v, a = sample_reference(self.name, self._pos, ctx.t, 3)
        if self._position_only:  # no orientation row: its error (a log3) is not needed
            e = M.translation - p
            if self.reference == "local":
                R = M.rotation
                e, v, a = R.T @ e, R.T @ v, R.T @ a
            k = self._pick
            return e[k], v[k], a[k]
        e_rot = M.rotation @ pin.log3(self._rot.T @ M.rotation)  # world axes
        e = np.concatenate([M.translation - p, e_rot])
        v_ref = np.concatenate([v, np.zeros(3)])
        a_ref = np.concatenate([a, np.zeros(3)])
        if self.reference == "local":
            R = M.rotation
            e, v_ref, a_ref = (np.concatenate([R.T @ x[:3], R.T @ x[3:]]) for x in (e, v_ref, a_ref))
        k = self._pick
        return e[k], v_ref[k], a_ref[k]

    def compute_jacobian(self, ctx: TickContext):
        J = ctx.dyn.frame_jacobian(self.frame, self.reference)
        drift = ctx.dyn.frame_drift(self.frame, self.reference)
        k = self._pick
        return J[k], drift[k]
