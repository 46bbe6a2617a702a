"""Small helpers shared by the task modules."""

from __future__ import annotations

import numpy as np

from rnsqp.partition import Partition
from rnsqp.system import System
from rnsqp.task import TaskError


def resolve_partition(task_name: str, system: System, partition) -> Partition:
    """A Partition object as is, or one of the robot's partitions by name (None: the default)."""
    try:
        return system.partition(partition)
    except Exception as exc:
        raise TaskError(f"task {task_name!r}: {exc}") from exc


def joint_indices(task_name: str, system: System, joints) -> np.ndarray:
    """Velocity indices of named single-dof joints (None: every actuated joint)."""
    if joints is None:
        return system.actuated.copy()
    idx = []
    for j in joints:
        sl = system.dof_slices.get(j)
        if sl is None:
            raise TaskError(f"task {task_name!r}: robot {system.name!r} has no joint {j!r}")
        idx.extend(range(sl.start, sl.stop))
    return np.asarray(idx, dtype=int)


def gain_matrix(task_name: str, gain, n: int) -> np.ndarray:
    """A scalar, a vector (diagonal) or an n x n matrix as an n x n gain matrix."""
    G = np.asarray(gain, dtype=float)
    if G.ndim == 0:
        return float(G) * np.eye(n)
    if G.shape == (n,):
        return np.diag(G)
    if G.shape == (n, n):
        return G
    raise TaskError(f"task {task_name!r}: gain has shape {G.shape}, expected a scalar, ({n},) or ({n}, {n})")


def check_frame(owner: str, system: System, frame: str) -> None:
    """Raise TaskError naming the task/contact ``owner`` if the robot has no such frame."""
    try:
        system.frame_id(frame)
    except KeyError as exc:
        raise TaskError(f"{owner}: {exc.args[0]}") from None


def check_gains(task_name: str, **gains) -> None:
    """Refuse a non-finite or negative gain or weight, naming the task, the gain and the value.

    Each keyword is one gain (``kp``, ``kd``, ``weight``, ``gain``...): a scalar or a vector must be
    finite and >= 0 elementwise; a square matrix must be finite with a positive semi-definite symmetric
    part (a negative gain would be positive feedback; a negative weight would reward the residual).
    ``None`` is skipped (the task's default applies). Called by every task constructor.
    """
    for label, value in gains.items():
        if value is None or callable(value):
            continue
        try:
            g = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise TaskError(f"task {task_name!r}: {label} must be a number or an array of numbers, got {value!r}") from None
        if not np.all(np.isfinite(g)):
            raise TaskError(f"task {task_name!r}: {label} is not finite: {value!r}")
        if g.ndim == 2 and g.shape[0] == g.shape[1]:
            lam = np.linalg.eigvalsh(0.5 * (g + g.T)).min() if g.size else 0.0
            if lam < -1e-12 * max(1.0, float(np.abs(g).max())):
                raise TaskError(f"task {task_name!r}: {label} matrix is not positive semi-definite "
                                f"(smallest eigenvalue of its symmetric part {lam:.3g})")
        elif np.any(g < 0):
            raise TaskError(f"task {task_name!r}: {label} must be >= 0, got {value!r}")
