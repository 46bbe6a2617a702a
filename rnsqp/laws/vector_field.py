"""The reactionless vector field (Eq. 13) as a joint-acceleration reference, and its non-RNS counterpart.

``ddtheta_a = k_v (b(t) n_bm(q) - dtheta)``: a joint-velocity loop (gain ``k_v`` [1/s]) onto the unit kernel
vector ``n_bm`` of the coupling inertia M_bm (the direction of reactionless motion, Sect. 3.1) scaled by a
speed profile ``b(t)`` [rad/s] (:mod:`rnsqp.laws.references`). Give it to a ``JointAcceleration`` task under
``Reactionless`` (the QP) or to :class:`rnsqp.laws.reactionless.ReactionlessLaw` (the closed form).
Accelerations over the partition's active joints, in their order [rad/s²]. :class:`ReactionlessPath`: the
field's integral curve with the base held still and its image in the workspace (the paper's reactionless path).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.interpolate import CubicSpline

from ..rns import coupling, reactionless_vector_field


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


class ReactionlessPath:
    """The reactionless path (Sect. 3.1): the integral curve of ``dtheta/dt = b(t) n_bm(theta)`` (Eq. 13) from
    ``state``'s joints with the base held at its pose in ``state``, and its image under direct kinematics.

    What a perfect reactionless motion at speed profile ``b(t)`` [rad/s] does, computed from kinematics and
    M_bm alone (no simulation): ``theta(t)`` [rad, active-joint order] and the world position of ``frame``'s
    origin; ``sample(t) -> (p, dp, ddp)`` [m, m/s, m/s²] is that position as a trajectory (e.g. for
    ``EndLinkMotion``). Meaningful for a partition whose base rows are the whole base (``M_bm dtheta = 0``
    then keeps the base still). RK4 with step ``h`` [s], integrated on demand (``t >= 0``), cubic-spline
    interpolated; ``initial`` is the sign hint of n_bm at t = 0, as in :class:`ReactionlessVectorField`.
    """

    def __init__(self, system, partition, profile: Callable[[float], float], frame: str, state,
                 initial: np.ndarray | None = None, h: float = 0.005):
        if not h > 0.0:
            raise ValueError(f"ReactionlessPath: step h must be > 0 s, got {h!r}")
        self.system, self.partition, self.profile, self.frame, self.h = system, partition, profile, frame, h
        self._q0, self._v0 = state.q.copy(), np.zeros_like(state.v)
        # q index of each active dof: one extra coordinate (quaternion) per free joint before it
        self._qi = np.array([i + sum(1 for f in system.bridge.free if f.vadr < i) for i in partition.active])
        self.system.dynamics(self._q0, self._v0).frame_placement(frame)  # names the frame now if it is unknown
        self._prev = None if initial is None else np.asarray(initial, float)
        self._t, self._th = [0.0], [self._q0[self._qi].copy()]
        self._p = [self._position(self._th[0])]
        self._spline: tuple[CubicSpline, CubicSpline] | None = None

    def _dyn(self, theta: np.ndarray):
        q = self._q0.copy()
        q[self._qi] = theta
        return self.system.dynamics(q, self._v0)

    def _position(self, theta: np.ndarray) -> np.ndarray:
        return self._dyn(theta).frame_placement(self.frame).translation.copy()

    def _rate(self, t: float, theta: np.ndarray) -> np.ndarray:
        n = reactionless_vector_field(coupling(self._dyn(theta), self.partition, with_derivative=False).M_bm,
                                      previous=self._prev)
        self._prev = n
        return self.profile(t) * n

    def _extend(self, t_end: float) -> None:
        h = self.h
        while self._t[-1] < t_end:
            t, th = self._t[-1], self._th[-1]
            k1 = self._rate(t, th)
            k2 = self._rate(t + h / 2, th + h / 2 * k1)
            k3 = self._rate(t + h / 2, th + h / 2 * k2)
            k4 = self._rate(t + h, th + h * k3)
            self._th.append(th + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
            self._t.append(t + h)
            self._p.append(self._position(self._th[-1]))
        self._spline = (CubicSpline(self._t, self._th), CubicSpline(self._t, self._p))

    def _splines(self, t: float) -> tuple[CubicSpline, CubicSpline]:
        if t < 0.0 or not math.isfinite(t):
            raise ValueError(f"ReactionlessPath: t must be finite and >= 0 s, got {t!r}")
        if self._spline is None or t > self._t[-1] - 20 * self.h:  # keep clear of the spline's free end
            self._extend(t + max(1.0, 40 * self.h))
        return self._spline

    def theta(self, t: float) -> np.ndarray:
        """Joint positions on the path at time ``t`` [rad] (active-joint order)."""
        return self._splines(t)[0](t)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The frame's world position on the path, its velocity and acceleration at ``t``."""
        sp = self._splines(t)[1]
        return sp(t), sp(t, 1), sp(t, 2)
