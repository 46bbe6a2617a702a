"""Model error: the controller's Pinocchio model with its inertial parameters perturbed, MuJoCo's untouched.

MuJoCo simulates the robot file as written; the controller plans with a model whose every body has

    mass        m (1 + e_m),
    CoM         c ⊙ (1 + e_c)       (each coordinate of the CoM in its joint's frame: a zero coordinate stays zero),
    inertia     I_c (1 + e_I)       (rotational inertia about the CoM: one scale keeps it a valid inertia),

with e_m, e_c (3) and e_I drawn uniformly in [-P/100, P/100] from a seeded generator, one draw per body in
Pinocchio's joint order (bodies welded by fixed joints count as their parent's). Kinematics, joint springs,
dampers, armature and limits are not perturbed.

    with rnsqp.model_error(5.0, seed=1):      # every System made inside gets a 5 % control-model error
        run = SCENARIOS["space-arm7"].run("qp")

``rnsqp run NAME --model-error P [--seed S]`` does the same from the command line.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import Iterator

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class ModelErrorSpec:
    """A model error: at most ``percent`` % on each inertial parameter, drawn with ``seed``."""

    percent: float
    seed: int = 0

    def __post_init__(self):
        if not (math.isfinite(self.percent) and 0.0 <= self.percent < 100.0):
            raise ValueError(f"model error must be a percentage in [0, 100), got {self.percent!r}")


_ACTIVE: list[ModelErrorSpec] = []


@contextlib.contextmanager
def model_error(percent: float, seed: int = 0) -> Iterator[ModelErrorSpec]:
    """Within the block, every :class:`rnsqp.System` made plans with a perturbed model (see the module doc)."""
    spec = ModelErrorSpec(float(percent), int(seed))
    _ACTIVE.append(spec)
    try:
        yield spec
    finally:
        _ACTIVE.pop()


def active() -> ModelErrorSpec | None:
    """The model error of the innermost :func:`model_error` block, if any."""
    return _ACTIVE[-1] if _ACTIVE else None


def perturb_inertias(model: pin.Model, spec: ModelErrorSpec) -> float:
    """Perturb ``model``'s body inertias in place; returns the largest relative change of a body mass."""
    rng = np.random.default_rng(spec.seed)
    f = spec.percent / 100.0
    worst = 0.0
    for j in range(1, model.njoints):
        I = model.inertias[j]
        e_m, e_c, e_I = rng.uniform(-f, f), rng.uniform(-f, f, 3), rng.uniform(-f, f)
        if I.mass <= 0.0:
            continue
        model.inertias[j] = pin.Inertia(I.mass * (1.0 + e_m), np.asarray(I.lever) * (1.0 + e_c),
                                        np.asarray(I.inertia) * (1.0 + e_I))
        worst = max(worst, abs(e_m))
    return worst
