"""The reactionless vector field (Eq. 13) as a joint-acceleration reference, and its non-RNS counterpart.

``ddtheta_a = k_v (b(t) n_bm(q) - dtheta)``: a joint-velocity loop (gain ``k_v`` [1/s]) onto the unit kernel
vector ``n_bm`` of the coupling inertia M_bm (the direction of reactionless motion, Sect. 3.1) scaled by a
speed profile ``b(t)`` [rad/s] (:mod:`rnsqp.laws.references`). Give it to a ``JointAcceleration`` task under
``Reactionless`` (the QP) or to :class:`rnsqp.laws.reactionless.ReactionlessLaw` (the closed form).
Accelerations over the partition's active joints, in their order [rad/s²].
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..rns import reactionless_vector_field


class ReactionlessVectorField:
    """``ddtheta_a = kv (b(t) n_bm - dtheta)``, ``n_bm`` from M_bm of ``partition`` at each tick.

    The sign of ``n_bm`` stays continuous with the previous tick (for a kernel of dimension > 1: the kernel
    projection of the previous direction); ``initial`` is the hint for t = 0 (active-joint order). The
    direction is kept per simulated time, so the QP task and the closed-form law of one tick see the same
    value; :meth:`reset` (called by ``Controller.reset`` through the task) forgets the history.
    M_bm is read from the tick's coupling memo (``ctx.coupling(partition)``), shared with the RNS rows.
    """

    def __init__(self, partition, kv: float, profile: Callable[[float], float], initial: np.ndarray | None = None):
        if not kv > 0.0:
            raise ValueError(f"ReactionlessVectorField: kv must be > 0 1/s, got {kv!r}")
        self.partition, self.kv, self.profile, self.initial = partition, kv, profile, initial
        self.active = list(partition.active)
        if initial is not None and np.shape(initial) != (len(self.active),):
            raise ValueError(f"ReactionlessVectorField: initial has shape {np.shape(initial)}, expected "
                             f"({len(self.active)},) (the active joints of partition {partition.name!r})")
        self.reset()

    def reset(self) -> None:
        self.prev: np.ndarray | None = None if self.initial is None else np.asarray(self.initial, float)
        self._t: float | None = None
        self._n: np.ndarray | None = None

    def direction(self, ctx) -> np.ndarray:
        """The unit kernel vector n_bm of this tick (active-joint order)."""
        if self._t != ctx.t or self._n is None:
            n = reactionless_vector_field(ctx.coupling(self.partition).M_bm, previous=self.prev)
            self.prev, self._t, self._n = n, ctx.t, n
        return self._n

    def __call__(self, ctx) -> np.ndarray:
        th = ctx.state.v[self.active]
        return self.kv * (self.profile(ctx.t) * self.direction(ctx) - th)


class FixedDirectionField:
    """``ddtheta_a = kv (b(t) d - dtheta)`` along a fixed unit joint direction ``d`` (a non-reactionless motion).

    ``active``: the joints' velocity indices (the order of ``d``); ``kv`` [1/s]; ``profile``: b(t) [rad/s].
    """

    def __init__(self, active, d: np.ndarray, kv: float, profile: Callable[[float], float]):
        self.active, self.d, self.kv, self.profile = list(active), np.asarray(d, float), kv, profile
        if self.d.shape != (len(self.active),):
            raise ValueError(f"FixedDirectionField: d has shape {self.d.shape}, expected ({len(self.active)},)")

    def __call__(self, ctx) -> np.ndarray:
        return self.kv * (self.profile(ctx.t) * self.d - ctx.state.v[self.active])
