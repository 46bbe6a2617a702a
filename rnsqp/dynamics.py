"""Model quantities at one state, computed once per tick from Pinocchio.

Equation of motion in Pinocchio coordinates (free-flyer velocity in the base frame):

    M(q) dv + h(q, v) = S^T tau + sum_k J_k^T lambda_k,      h = C(q, v) v + g(q) - passive(q, v)

where ``passive`` are the joint springs and dampers that the System keeps (Pinocchio drops them).
``Mdot = C + C^T`` is the exact time derivative of M along v (Pinocchio's Coriolis matrix satisfies
the skew-symmetry property), so coupling-inertia derivatives need no finite differences.
"""

from __future__ import annotations

from functools import cached_property
from typing import Protocol

import numpy as np
import pinocchio as pin


class RobotModel(Protocol):
    """What :class:`Dynamics` needs of a robot (:class:`rnsqp.System` is one; no import of it: no circle)."""

    model: pin.Model

    def passive_force(self, q: np.ndarray, v: np.ndarray) -> np.ndarray: ...

    def frame_id(self, frame: str) -> int: ...

_REFERENCE_FRAMES = {
    "world": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,  # origin at the frame, axes of the world
    "local": pin.ReferenceFrame.LOCAL,  # origin and axes of the frame
}


class Workspace:
    """Pinocchio Data kept across ticks: ``createData`` costs ~300 µs on a humanoid, so a controller makes
    one Workspace and every tick's Dynamics writes into it. ``data`` holds the tick's kinematics;
    ``aux`` serves the quantities computed on demand (gravity, Coriolis, CoM) without disturbing them."""

    def __init__(self, model: pin.Model):
        self.data = model.createData()
        self.aux = model.createData()
        self.zero_v = np.zeros(model.nv)
        # M's strict lower triangle and its mirror in the upper one, as flat indices (one 1-D gather a tick)
        lo, hi = np.tril_indices(model.nv, -1)
        self.lower_flat, self.upper_flat = lo * model.nv + hi, hi * model.nv + lo


class Dynamics:
    """Snapshot of M, h, Mdot and frame kinematics at (q, v). Arrays are read-only by convention.

    A Dynamics made with a shared :class:`Workspace` is valid until the next one made with it (the
    controller makes one per tick); without one it owns its Data and stays valid.

    Attributes:
        q, v: the state (Pinocchio coordinates).
        M: joint-space inertia (nv x nv), armature included.
        h: bias forces (Coriolis, centrifugal, gravity, minus springs and dampers) [N·m].
    """

    def __init__(self, system: RobotModel, q: np.ndarray, v: np.ndarray, workspace: Workspace | None = None):
        self.system = system
        self.q, self.v = q, v
        model = system.model
        ws = workspace if workspace is not None else Workspace(model)
        data = ws.data
        self._model, self._data, self._ws = model, data, ws
        M = pin.crba(model, data, q).copy()  # upper triangle only: mirror it
        Mf = M.reshape(-1)  # a view (M is contiguous)
        Mf[ws.lower_flat] = Mf[ws.upper_flat]
        self.M = M
        self.h = pin.nonLinearEffects(model, data, q, v) - system.passive_force(q, v)
        # kinematics with zero acceleration: frame accelerations are then the drift terms dJ/dt v; the
        # Jacobians from these kinematics (no second forward pass: the same placements)
        pin.forwardKinematics(model, data, q, v, ws.zero_v)
        pin.computeJointJacobians(model, data)
        pin.updateFramePlacements(model, data)

    @cached_property
    def g(self) -> np.ndarray:
        """Gravity part of h alone [N·m] (aux data: the tick's kinematics stay untouched)."""
        return pin.computeGeneralizedGravity(self._model, self._ws.aux, self.q).copy()

    @cached_property
    def Mdot(self) -> np.ndarray:
        """dM/dt along v, ``C + C^T`` from Pinocchio's Coriolis matrix (nv x nv)."""
        C = pin.computeCoriolisMatrix(self._model, self._ws.aux, self.q, self.v)
        return C + C.T

    def frame_placement(self, frame: str) -> pin.SE3:
        """World placement of a frame (site or body)."""
        return self._data.oMf[self.system.frame_id(frame)]

    def frame_jacobian(self, frame: str, reference: str = "world") -> np.ndarray:
        """6 x nv Jacobian of a frame, rows [linear; angular], origin at the frame.

        ``reference="world"``: axes of the world frame; ``"local"``: axes of the frame itself.
        """
        return pin.getFrameJacobian(self._model, self._data, self.system.frame_id(frame), _ref(reference))

    def frame_drift(self, frame: str, reference: str = "world") -> np.ndarray:
        """``dJ/dt v``: the frame's classical acceleration [m/s², rad/s²] at zero joint acceleration."""
        acc = pin.getFrameClassicalAcceleration(self._model, self._data, self.system.frame_id(frame), _ref(reference))
        return acc.vector.copy()

    def frame_velocity(self, frame: str, reference: str = "world") -> np.ndarray:
        """Spatial velocity [linear; angular] of a frame [m/s, rad/s]."""
        return pin.getFrameVelocity(self._model, self._data, self.system.frame_id(frame), _ref(reference)).vector.copy()

    @cached_property
    def com(self) -> np.ndarray:
        """Whole-body centre of mass in the world frame [m]."""
        self._com_terms()
        return self._com

    @cached_property
    def com_jacobian(self) -> np.ndarray:
        """3 x nv Jacobian of the whole-body centre of mass (world axes)."""
        return pin.jacobianCenterOfMass(self._model, self._ws.aux, self.q).copy()

    @cached_property
    def com_drift(self) -> np.ndarray:
        """Acceleration of the centre of mass at zero joint acceleration [m/s²]."""
        self._com_terms()
        return self._acom

    def _com_terms(self) -> None:
        # one pass gives the CoM and its drift (aux data; the tick's kinematics stay untouched)
        if not hasattr(self, "_com"):
            aux = self._ws.aux
            pin.centerOfMass(self._model, aux, self.q, self.v, self._ws.zero_v)
            self._com, self._acom = aux.com[0].copy(), aux.acom[0].copy()


def _ref(reference: str) -> pin.ReferenceFrame:
    try:
        return _REFERENCE_FRAMES[reference]
    except KeyError:
        raise ValueError(f"reference frame must be one of {sorted(_REFERENCE_FRAMES)}, got {reference!r}") from None
