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
