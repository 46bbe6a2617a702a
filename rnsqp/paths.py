"""Reactionless paths: integral curves of the reactionless vector field (Eq. 13).

Along the path the active joints move with ``dtheta = b n_bm(q)``; the unactuated coordinates
(base, eliminated, passive) move as zero coupling-momentum demands: with zero initial momentum,
``M_uu v_u + M_ua dtheta = 0`` (Eq. 4), so a reactionless motion leaves the base rows at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .partition import Partition, index_array
from .rns import coupling, reactionless_vector_field
from .system import State, System


@dataclass
class ReactionlessPath:
    """Samples of a reactionless path: times [s], configurations, velocities (Pinocchio coordinates)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    frame_positions: np.ndarray | None = None  # world positions of the traced frame [m]


def reactionless_velocity(system: System, partition: Partition, q: np.ndarray, speed: float,
                          previous: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Full velocity v (nv) of the reactionless motion at q with joint speed ``speed`` [rad/s].

    Returns (v, n_bm). Coordinates that are neither active nor unactuated stay still.
    """
    dyn = system.dynamics(q, np.zeros(system.nv))
    n = reactionless_vector_field(coupling(dyn, partition, with_derivative=False).M_bm, previous=previous)
    a = index_array(partition.active)
    u = np.setdiff1d(system.unactuated, a)
    v = np.zeros(system.nv)
    v[a] = speed * n
    if u.size:
        v[u] = -np.linalg.solve(dyn.M[np.ix_(u, u)], dyn.M[np.ix_(u, a)] @ v[a])
    return v, n


def integrate_reactionless_path(system: System, partition: Partition, start: State, speed: float,
                                duration: float, dt: float = 1e-3, frame: str | None = None) -> ReactionlessPath:
    """Integrate Eq. 13 with RK4 from ``start`` for ``duration`` [s] at joint speed ``speed`` [rad/s]."""
    if dt <= 0 or duration <= 0:
        raise ValueError(f"duration and dt must be positive (got {duration}, {dt})")
    steps = int(round(duration / dt))
    q = start.q.copy()
    prev = None
    ts, qs, vs, ps = [], [], [], []
    for k in range(steps + 1):
        v, prev = reactionless_velocity(system, partition, q, speed, prev)
        ts.append(k * dt)
        qs.append(q.copy())
        vs.append(v)
        if frame is not None:
            ps.append(system.dynamics(q, v).frame_placement(frame).translation.copy())
        if k == steps:
            break
        k1 = v
        k2, _ = reactionless_velocity(system, partition, pin.integrate(system.model, q, 0.5 * dt * k1), speed, prev)
        k3, _ = reactionless_velocity(system, partition, pin.integrate(system.model, q, 0.5 * dt * k2), speed, prev)
        k4, _ = reactionless_velocity(system, partition, pin.integrate(system.model, q, dt * k3), speed, prev)
        q = pin.integrate(system.model, q, dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))
    return ReactionlessPath(np.array(ts), np.array(qs), np.array(vs), np.array(ps) if ps else None)
