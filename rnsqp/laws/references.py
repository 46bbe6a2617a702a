"""Time references the scenarios' laws follow: joint-speed profiles b(t) and a smooth joint swing.

A speed profile is a callable ``t [s] -> b(t) [rad/s]`` (the signed joint-speed norm along a path, e.g. of
the reactionless vector field, :class:`rnsqp.laws.vector_field.ReactionlessVectorField`); a swing is a
trajectory (``sample(t) -> (q, dq, ddq)``) for a :class:`rnsqp.tasks.Posture`-like target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..trajectory import smoothstep


@dataclass(frozen=True)
class SmoothRamp:
    """``b(t)``: a C1 smoothstep from 0 to ``speed`` [rad/s] over ``ramp`` [s], then constant."""

    speed: float
    ramp: float

    def __post_init__(self):
        if not self.ramp > 0.0:
            raise ValueError(f"SmoothRamp: ramp must be > 0 s, got {self.ramp!r}")

    def __call__(self, t: float) -> float:
        return smoothstep(t / self.ramp, self.speed)


@dataclass(frozen=True)
class SineSpeed:
    """``b(t) = speed sin(2 pi t / period)`` [rad/s]: a back-and-forth motion along a path."""

    speed: float
    period: float

    def __post_init__(self):
        if not self.period > 0.0:
            raise ValueError(f"SineSpeed: period must be > 0 s, got {self.period!r}")

    def __call__(self, t: float) -> float:
        return self.speed * math.sin(2 * math.pi * t / self.period)


@dataclass(frozen=True)
class SineSquaredSwing:
    """``q_ref(t) = q0 + A sin^2(pi t / T) d``: a smooth back-and-forth joint motion that starts at rest.

    ``q0`` [rad] start posture, ``direction`` d (unit joint direction), ``amplitude`` A [rad] peak to peak,
    ``period`` T [s]. ``sample(t)`` returns the reference, its rate and its acceleration.
    """

    q0: np.ndarray
    direction: np.ndarray
    amplitude: float
    period: float

    def sample(self, t: float):
        w = 2 * math.pi / self.period
        s = 0.5 * self.amplitude
        return (self.q0 + s * (1 - math.cos(w * t)) * self.direction, s * w * math.sin(w * t) * self.direction,
                s * w * w * math.cos(w * t) * self.direction)
