"""Static balance of an elastic base under gravity: hold the posture's gravity moment on the base springs.

Gravity is uniform, so the gravity torque on hinges through the origin depends on the whole-body centre of
mass only through its horizontal components: ``tau_g = M (r_com x g) . axis``, with ``g`` along -z only the
world x and y of the CoM enter. Evaluated with the elastic base *frozen* at reference angles, this is the
load that the current joint posture puts on the springs (the base's own deflection is not the task's
business: it is the springs' and the damping's). The task holds that load at its reference value:

    J_xy(q_bar) ddq_j = -Kp (c_xy(q_bar) - c_ref) - Kd J_xy(q_bar) v_bar - (dJ_xy/dt v_bar)

with ``q_bar`` = the state with the base joints set to their reference angles, ``v_bar`` = the velocity with
the base rows zeroed, and the base columns of J zeroed. Used with Eq. 30 as the compensating subsystem's
RNS input ddq_ca: reactionless motion imposes no inertial force on the base, so it can shift the static
load without disturbing it; the base then keeps the equilibrium it started in.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rnsqp.task import Task, TaskError, TaskRows, TickContext

from ._common import check_gains


class StaticBalance(Task):
    def __init__(self, base_joints, reference_q=None, kp: float = 100.0, kd: float = 20.0,
                 name: str = "static_balance", weight: float = 1.0):
        self.base_joints, self.reference_q = tuple(base_joints), reference_q
        self.kp, self.kd, self.name, self.weight = kp, kd, name, weight
        check_gains(self.name, kp=kp, kd=kd, weight=weight)

    def bind(self, system) -> None:
        model = system.model
        self._model, self._data = model, model.createData()
        self.qidx, self.vidx = [], []
        for j in self.base_joints:
            if not model.existJointName(j) or system.dof_slices.get(j) is None:
                raise TaskError(f"task {self.name!r}: robot {system.name!r} has no joint {j!r}")
            jm = model.joints[model.getJointId(j)]
            if jm.nq != 1 or jm.nv != 1:
                raise TaskError(f"task {self.name!r}: base joint {j!r} is not a one-dof joint")
            self.qidx.append(jm.idx_q)
            self.vidx.append(jm.idx_v)
        q_ref = system.keyframe().q if self.reference_q is None else np.asarray(self.reference_q, dtype=float)
        if q_ref.shape != (system.nq,):
            raise TaskError(f"task {self.name!r}: reference_q has shape {q_ref.shape}, expected ({system.nq},)")
        self.base_ref = q_ref[self.qidx].copy()
        self.target = pin.centerOfMass(model, self._data, q_ref).copy()[:2]

    def frozen(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        """(q_bar, v_bar): the tick's state with the base at its reference angles and at rest."""
        q, v = ctx.state.q.copy(), ctx.state.v.copy()
        q[self.qidx] = self.base_ref
        v[self.vidx] = 0.0
        return q, v

    def rows(self, ctx: TickContext) -> TaskRows:
        q, v = self.frozen(ctx)
        m, d = self._model, self._data
        pin.centerOfMass(m, d, q, v, np.zeros(m.nv))  # com, its velocity and the drift (zero joint acceleration)
        c, vc, drift = d.com[0][:2].copy(), d.vcom[0][:2].copy(), d.acom[0][:2].copy()
        J = pin.jacobianCenterOfMass(m, d, q)[:2].copy()
        J[:, self.vidx] = 0.0
        return TaskRows(ctx.acc_rows(J), -self.kp * (c - self.target) - self.kd * vc - drift)
