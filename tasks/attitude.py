"""Base attitude feedback: servo a free-floating base's orientation (the pseudoinverse component of Eq. 18).

Rows: the base angular acceleration (free-joint angular rows, base frame) equals
``-Kp log(R_ref^T R) - Kd omega``; the physics (base rows of the EoM) turns it into joint motion.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rnsqp.task import Task, TaskError, TaskRows, TickContext

from ._common import check_gains


class BaseAttitude(Task):
    def __init__(self, target=None, kp: float = 1.0, kd: float = 2.0, joint: str | None = None,
                 name: str = "base_attitude", weight: float = 1.0):
        self.target, self.kp, self.kd, self.joint = target, kp, kd, joint
        self.name, self.weight = name, weight
        check_gains(self.name, kp=kp, kd=kd, weight=weight)

    def bind(self, system) -> None:
        free = system.bridge.free
        if not free:
            raise TaskError(f"task {self.name!r}: robot {system.name!r} has no free-floating base")
        self._free = free[0]
        self.R_ref = np.eye(3) if self.target is None else np.asarray(self.target, float)
        if self.R_ref.shape == (4,):  # quaternion w, x, y, z
            self.R_ref = pin.Quaternion(*self.R_ref).normalized().matrix()
        if self.R_ref.shape != (3, 3):
            raise TaskError(f"task {self.name!r}: target must be a rotation matrix or a w-x-y-z quaternion")

    def error(self, ctx: TickContext) -> np.ndarray:
        """Attitude error log(R_ref^T R) in the base frame [rad]."""
        f = self._free
        R = (f.placement * pin.XYZQUATToSE3(ctx.state.q[f.qadr : f.qadr + 7])).rotation
        return pin.log3(self.R_ref.T @ R)

    def rows(self, ctx: TickContext) -> TaskRows:
        f = self._free
        A = np.zeros((3, ctx.layout.nx))
        A[:, f.vadr + 3 : f.vadr + 6] = np.eye(3)
        w = ctx.state.v[f.vadr + 3 : f.vadr + 6]
        return TaskRows(A, -self.kp * self.error(ctx) - self.kd * w)
