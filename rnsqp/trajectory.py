"""Reference trajectories: ``sample(t) -> (value, rate, acceleration)`` (TSID-style reference objects),
and the time laws they share: :func:`min_jerk` and :func:`smoothstep` over normalised time s in [0, 1]."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def min_jerk(s: float) -> tuple[float, float, float]:
    """Minimum-jerk time scaling ``10 s³ − 15 s⁴ + 6 s⁵`` with its first and second derivatives in s.

    ``s`` is normalised time (t − t0) / T, clipped to [0, 1]; the rate and acceleration in real time are
    the returned derivatives over T and T² (zero them outside [t0, t0 + T]: at the clip they are not)."""
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3


def smoothstep(s: float, height: float = 1.0) -> float:
    """C¹ ramp ``height · (3 s² − 2 s³)`` from 0 at s <= 0 to ``height`` at s >= 1 (s clipped to [0, 1]).

    Evaluated as ``height * s * s * (3 - 2 s)``, left to right: a ramp from a to b written
    ``a + smoothstep(s, b - a)`` is, to the bit, ``a + (b - a) * s * s * (3 - 2 s)``."""
    s = min(max(s, 0.0), 1.0)
    return height * s * s * (3.0 - 2.0 * s)


class MinJerkLine:
    """Straight line from p0 to p1 over [t0, t0 + duration] with minimum-jerk timing; holds after."""

    def __init__(self, p0, p1, duration: float, t0: float = 0.0):
        if duration <= 0:
            raise ValueError(f"duration must be positive, got {duration}")
        self.p0, self.p1 = np.asarray(p0, float), np.asarray(p1, float)
        self.duration, self.t0 = duration, t0

    def sample(self, t: float):
        s, ds, dds = min_jerk((t - self.t0) / self.duration)
        if t < self.t0 or t > self.t0 + self.duration:
            ds = dds = 0.0
        d = self.p1 - self.p0
        return self.p0 + s * d, ds / self.duration * d, dds / self.duration**2 * d


class Arc:
    """Circular arc in the plane of unit vectors (u, w) about ``center``: angle phi0 -> phi1 (min-jerk)."""

    def __init__(self, center, radius: float, u, w, phi0: float, phi1: float, duration: float, t0: float = 0.0):
        self.c, self.r = np.asarray(center, float), float(radius)
        self.u, self.w = np.asarray(u, float), np.asarray(w, float)
        self.phi0, self.phi1, self.duration, self.t0 = phi0, phi1, duration, t0

    def sample(self, t: float):
        s, ds, dds = min_jerk((t - self.t0) / self.duration)
        if t < self.t0 or t > self.t0 + self.duration:
            ds = dds = 0.0
        dphi = self.phi1 - self.phi0
        phi, w, a = self.phi0 + s * dphi, ds / self.duration * dphi, dds / self.duration**2 * dphi
        e = np.cos(phi) * self.u + np.sin(phi) * self.w
        de = -np.sin(phi) * self.u + np.cos(phi) * self.w
        return self.c + self.r * e, self.r * w * de, self.r * (a * de - w**2 * e)


class Offset:
    """Another trajectory plus a constant offset (e.g. a path relative to the initial pose)."""

    def __init__(self, base, offset):
        self.base, self.offset = base, np.asarray(offset, float)

    def sample(self, t: float):
        p, v, a = self.base.sample(t)
        return p + self.offset, v, a


# ---- time laws of the balance scenarios (S6): a scalar moved by a smoothstep, a raised-cosine pulse ----------
class SmoothstepMove:
    """A scalar (e.g. a sole's height [m]) moved from its current value to a goal by a smoothstep in ``duration`` s.

    ``go(t, goal)`` starts a move at time t from the value at t; ``value(t)`` holds the goal once reached.
    """

    def __init__(self, duration: float, start: float = 0.0):
        if not duration > 0:
            raise ValueError(f"SmoothstepMove: duration must be positive, got {duration}")
        self.duration, self.initial = float(duration), float(start)
        self.reset()

    def reset(self) -> None:
        self.t0, self.start, self.goal = 0.0, self.initial, self.initial

    def go(self, t: float, goal: float) -> None:
        self.start, self.goal, self.t0 = self.value(t), goal, t

    def value(self, t: float) -> float:
        return self.start + smoothstep((t - self.t0) / self.duration, self.goal - self.start)


@dataclass(frozen=True)
class ForcePulse:
    """A push: ``magnitude`` [N] along the fixed world ``direction`` from ``t0`` for ``duration`` s [s], with a
    raised-cosine rise over the first ``ramp`` s and a raised-cosine fall over the last (a hand pushing)."""

    magnitude: float
    direction: tuple[float, float, float]
    t0: float
    duration: float
    ramp: float

    @property
    def t1(self) -> float:
        """End of the pulse [s]."""
        return self.t0 + self.duration

    def level(self, t: float) -> float:
        """The pulse's shape in [0, 1] at time t [s]."""
        s = t - self.t0
        if s <= 0.0 or s >= self.duration:
            return 0.0
        r = min(self.ramp, 0.5 * self.duration)
        if s < r:
            return 0.5 - 0.5 * math.cos(math.pi * s / r)
        if s > self.duration - r:
            return 0.5 - 0.5 * math.cos(math.pi * (self.duration - s) / r)
        return 1.0

    def force(self, t: float) -> np.ndarray:
        """The force [N, world axes] at time t [s]."""
        return self.magnitude * self.level(t) * np.asarray(self.direction, float)
