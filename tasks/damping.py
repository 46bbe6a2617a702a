"""Inertial damping injection: impose ``F_bm = G_b V_b`` (Eq. 22), macro form ``G_M dq_M`` (Eq. 27).

The base closes as ``M_b dV_b + (D_b + G_b) V_b + K_b dX_b = 0`` (Eq. 24). ``V_b`` is the velocity of
the partition's base coordinates (elastic base DOFs or macro joints).
"""

from __future__ import annotations

import numpy as np

from rnsqp.task import TickContext

from ._common import gain_matrix, check_gains
from .rns import ImposedForce


class InertialDamping(ImposedForce):
    """Damping injection through the pseudoinverse component of the RNS decomposition."""

    def __init__(self, partition=None, gain=1.0, name: str = "inertial_damping", weight: float = 1.0,
                 damping: float = 0.0):
        super().__init__(partition, None, name, weight, damping)
        self.gain = gain
        check_gains(self.name, gain=gain)

    def bind(self, system) -> None:
        super().bind(system)
        self.G = gain_matrix(self.name, self.gain, self.partition.n_base)

    def imposed_force_reference(self, ctx: TickContext) -> np.ndarray:
        return self.G @ ctx.state.v[list(self.partition.base)]
