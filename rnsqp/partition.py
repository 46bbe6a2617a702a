"""Partitions of the generalized velocity: which coordinates are the (unfixed) base, which are active.

A partition is the paper's split of the coordinates into the base whose reaction is controlled
(rows of the coupling inertia), the active joints that move (its columns), passive joints, and
unforced free coordinates that are solved out of the base equation (Schur complement). Indices
are into Pinocchio's velocity vector (free-flyer rows: linear 0:3 then angular 3:6, base frame).
"""

from __future__ import annotations

import re
from functools import lru_cache
from dataclasses import dataclass, field

import numpy as np

_FIELDS = ("base", "active", "passive", "eliminate", "link")
_TOKEN = re.compile(r"^(?P<name>[^\[\]\s]+)(\[(?P<lo>\d*):(?P<hi>\d*)\])?$")


class PartitionError(ValueError):
    """A partition names an unknown joint, a bad slice, or overlapping index sets."""


@dataclass(frozen=True)
class Partition:
    """Index sets over the velocity vector (Pinocchio order), plus their human-readable spec.

    Attributes:
        name: the partition's name (from the robot file or the caller).
        base: velocity indices of the base rows whose reaction is controlled (the rows of M_bm).
        active: velocity indices of the active (moving, usually actuated) joints (columns of M_bm).
        passive: velocity indices of unactuated joints outside the base (elastic, U-joint).
        eliminate: velocity indices of unforced free base coordinates solved out of the base rows.
        link: for the RNS w.r.t. a chosen link (Sect. 5), the name of end-link A; else None.
        spec: the text the partition was parsed from.
    """

    name: str
    base: tuple[int, ...]
    active: tuple[int, ...]
    passive: tuple[int, ...] = ()
    eliminate: tuple[int, ...] = ()
    link: str | None = None
    spec: str = field(default="", compare=False)

    @property
    def n_base(self) -> int:
        return len(self.base)

    @property
    def n_active(self) -> int:
        return len(self.active)

    @property
    def rns_dimension(self) -> int:
        """Generic dimension of the Reaction Null Space: n_active minus the base rows (>= 0)."""
        return max(self.n_active - self.n_base, 0)

    def __str__(self) -> str:
        return f"Partition({self.name!r}: {self.spec})"


def parse_partition(
    name: str,
    spec: str,
    dof_slices: dict[str, slice],
    actuated: set[str],
) -> Partition:
    """Parse ``"base=root[3:6]; eliminate=root[0:3]; active=*; passive=w1 w2"``.

    Args:
        name: the partition name, used in error messages.
        spec: the text: fields ``base``, ``active``, ``passive``, ``eliminate``, ``link``.
        dof_slices: joint name -> its slice in the velocity vector (Pinocchio order).
        actuated: names of joints that have an actuator; ``active=*`` means all of these that are
            not named in another field.
    Raises:
        PartitionError: naming the partition and the offending field/joint.
    """
    fields: dict[str, str] = {}
    for part in spec.split(";"):
        part = part.strip()
        if not part:
            continue
        if "=" not in part:
            raise PartitionError(f"partition {name!r}: '{part}' is not of the form key=value")
        key, value = (s.strip() for s in part.split("=", 1))
        if key not in _FIELDS:
            raise PartitionError(f"partition {name!r}: unknown field {key!r} (known: {', '.join(_FIELDS)})")
        fields[key] = value

    def indices(key: str) -> list[int]:
        out: list[int] = []
        for tok in fields.get(key, "").split():
            if tok == "*":
                continue
            m = _TOKEN.match(tok)
            if not m or m.group("name") not in dof_slices:
                known = ", ".join(dof_slices)
                raise PartitionError(f"partition {name!r}, field {key}: unknown joint {tok!r} (joints: {known})")
            sl = dof_slices[m.group("name")]
            width = sl.stop - sl.start
            lo = int(m.group("lo")) if m.group("lo") else 0
            hi = int(m.group("hi")) if m.group("hi") else width
            if m.group("lo") is None and m.group("hi") is None:
                lo, hi = 0, width
            if not 0 <= lo < hi <= width:
                raise PartitionError(f"partition {name!r}, field {key}: slice [{lo}:{hi}] outside joint of {width} dofs in {tok!r}")
            out.extend(range(sl.start + lo, sl.start + hi))
        return out

    base = indices("base")
    passive = indices("passive")
    eliminate = indices("eliminate")
    active = indices("active")
    if "*" in fields.get("active", "").split():
        taken = set(base) | set(passive) | set(eliminate) | set(active)
        for joint, sl in dof_slices.items():
            if joint in actuated:
                active.extend(i for i in range(sl.start, sl.stop) if i not in taken)
    groups = {"base": base, "active": active, "passive": passive, "eliminate": eliminate}
    for key, idx in groups.items():
        if len(set(idx)) != len(idx):
            raise PartitionError(f"partition {name!r}: field {key} names a dof twice")
    seen: dict[int, str] = {}
    for key, idx in groups.items():
        for i in idx:
            if i in seen:
                raise PartitionError(f"partition {name!r}: dof {i} is in both {seen[i]} and {key}")
            seen[i] = key
    link = fields.get("link") or None
    if not active:
        raise PartitionError(f"partition {name!r}: no active joints")
    if not base and link is None:
        raise PartitionError(f"partition {name!r}: needs base rows or a link")
    return Partition(
        name=name,
        base=tuple(base),
        active=tuple(active),
        passive=tuple(passive),
        eliminate=tuple(eliminate),
        link=link,
        spec=spec.strip(),
    )


@lru_cache(maxsize=256)
def index_array(idx: tuple[int, ...]) -> np.ndarray:
    """Indices as a read-only integer array usable for numpy fancy indexing (also when empty); memoised."""
    a = np.asarray(idx, dtype=int)
    a.flags.writeable = False
    return a


@lru_cache(maxsize=256)
def index_or_slice(idx: tuple[int, ...]) -> slice | np.ndarray:
    """A contiguous ascending run of indices as a slice (basic indexing: no gather), others as
    :func:`index_array`; memoised. Indexing with either picks the same entries in the same order."""
    if len(idx) and all(b == a + 1 for a, b in zip(idx, idx[1:])):
        return slice(idx[0], idx[-1] + 1)
    return index_array(idx)
