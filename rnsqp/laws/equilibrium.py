"""The quasi-static equilibrium of elastic joints: where the springs balance gravity for given other joints.

Used with a flexible base (S4: the base sags as the arms' centres of mass move; Eq. 30 acts on the dynamic
part about this equilibrium). Computed on MuJoCo's model (its springs, its gravity), angles in rad.
"""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np


class QuasiStatic:
    """Angles [rad] of the elastic hinge ``joints`` at which the springs balance gravity, the others given.

    Newton on those joints' rows of ``qfrc_passive - qfrc_bias`` at zero velocity (springs minus gravity),
    with the Jacobian taken once at the home keyframe by central differences (step ``eps`` rad); converges
    to 1e-12 rad in 2–3 steps for milliradian sags. ``__call__(qpos)`` takes and returns MuJoCo coordinates.
    """

    def __init__(self, system, joints: Sequence[str], eps: float = 1e-6):
        self.m = system.mj_model
        self.d = mujoco.MjData(self.m)
        ids = [mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
        missing = [j for j, i in zip(joints, ids) if i < 0]
        if missing:
            raise KeyError(f"robot {system.name!r} has no joint(s) {missing} (QuasiStatic)")
        self.qadr = [int(self.m.jnt_qposadr[i]) for i in ids]
        self.vadr = [int(self.m.jnt_dofadr[i]) for i in ids]
        home = system.bridge.qpos_from_q(system.keyframe().q)
        self.Jinv = np.linalg.inv(self._jacobian(home, eps))

    def _residual(self, qpos: np.ndarray) -> np.ndarray:
        d = self.d
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.m, d)
        return (d.qfrc_passive - d.qfrc_bias)[self.vadr]

    def _jacobian(self, qpos: np.ndarray, eps: float) -> np.ndarray:
        n = len(self.qadr)
        J = np.zeros((n, n))
        for k, a in enumerate(self.qadr):
            qp, qm = qpos.copy(), qpos.copy()
            qp[a] += eps
            qm[a] -= eps
            J[:, k] = (self._residual(qp) - self._residual(qm)) / (2 * eps)
        return J

    def __call__(self, qpos: np.ndarray, iters: int = 6, tol: float = 1e-12) -> np.ndarray:
        q = np.array(qpos, dtype=float)
        for _ in range(iters):
            step = -self.Jinv @ self._residual(q)
            q[self.qadr] += step
            if np.max(np.abs(step)) < tol:
                break
        return q[self.qadr].copy()
