"""The task protocol: a task yields rows over the QP variables each tick (in the spirit of Pink/mink).

QP variables ``x = [dv; lambda_1; ...; lambda_k]``: the generalized acceleration (Pinocchio
coordinates, nv) followed by each contact's force (its own rows and frame, see the contact).
A task returns equality rows ``A x = b`` (met in least squares at its level) or inequality rows
``A x <= b``. Motion tasks are written as ``compute_error`` / ``compute_jacobian`` and servo with
``Kp``/``Kd`` gains; their reference is a constant or a trajectory object sampled at the tick time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Protocol, TypeVar

import numpy as np

from .dynamics import Dynamics
from .stack import Level, Stack, as_stack
from .system import State, System

if TYPE_CHECKING:
    from .endlink import EndLinkTerms
    from .rns import Coupling

T = TypeVar("T")


class TaskError(ValueError):
    """A task was given something it cannot use (unknown frame/joint, wrong size, NaN); names the task."""


@dataclass
class Layout:
    """Where each block of the QP variable x lives (fixed once made: the Controller makes one per phase)."""

    nv: int
    contacts: dict[str, slice] = field(default_factory=dict)

    nx: int = field(init=False)  # nv plus every contact's force dimension (read on every row of every tick)

    def __post_init__(self) -> None:
        self.nx = self.nv + sum(s.stop - s.start for s in self.contacts.values())

    def force(self, contact: str) -> slice:
        try:
            return self.contacts[contact]
        except KeyError:
            raise TaskError(f"no contact named {contact!r} (contacts: {', '.join(self.contacts) or 'none'})") from None


@dataclass
class TickContext:
    """What a task may read on one control tick."""

    system: System
    state: State
    dyn: Dynamics
    layout: Layout
    dt: float  # control period [s]
    limits: Any = None  # the controller's formulation.LimitTables (None: read from the System)
    _endlinks: dict[str, Any] = field(default_factory=dict, repr=False)
    _memo: dict[tuple[int, str], tuple[object, Any]] = field(default_factory=dict, repr=False)

    @property
    def t(self) -> float:
        return self.state.t

    def coupling(self, partition) -> "Coupling":
        """The partition's coupling inertia and its derivative at this tick, computed once per tick."""
        from .rns import coupling  # rns builds on dynamics only; imported here to keep task.py light

        return self.memo(partition, lambda: coupling(self.dyn, partition), "coupling")

    def endlink(self, model) -> "EndLinkTerms":
        """End-link A's Sect. 5 terms (:meth:`rnsqp.endlink.EndLinkModel.terms`) at this tick, computed once
        per tick per link, whichever task or law asks first (one CRBA per model per tick)."""
        if model.system is not self.system:
            raise TaskError(f"end-link model of robot {model.system.name!r} asked on a tick of {self.system.name!r}")
        e = self._endlinks.get(model.link)
        if e is None:
            e = self._endlinks[model.link] = model.terms(self.state.q, self.state.v, self.dyn)
        return e

    def memo(self, owner: object, compute: Callable[[], T], part: str = "") -> T:
        """``compute()`` once per tick for ``owner`` (a task, a contact, a contact set's list): what the owner's
        methods share on one tick (a contact's Jacobian used by its constraint, force map and torques). The key
        is the owner itself (plus ``part`` when one owner keeps several things, e.g. a subclass's own on top of
        its base class's), not a hand-typed tuple, so two owners never collide and a lookup cannot miss."""
        key = (id(owner), part)
        got = self._memo.get(key)
        if got is None or got[0] is not owner:
            got = self._memo[key] = (owner, compute())
        return got[1]

    def acc_rows(self, J: np.ndarray) -> np.ndarray:
        """Rows over x for a Jacobian J (r x nv) acting on dv (zeros over contact forces)."""
        if J.shape[1] == self.layout.nx:
            return J
        A = np.zeros((J.shape[0], self.layout.nx))
        A[:, : self.layout.nv] = J
        return A


@dataclass
class TaskRows:
    """One task's rows at one tick: ``A x = b`` (kind "eq") or ``A x <= b`` (kind "ineq")."""

    A: np.ndarray
    b: np.ndarray
    kind: str = "eq"
    labels: list[str] | None = None  # per-row names (inequalities: reported when binding)
    unit_rows: bool = False  # every row of A is a unit vector (a joint selection): lets "hqp" skip residual variables


_SELECTIONS: dict[tuple[bytes, int], np.ndarray] = {}
_SELECTION_IDS: set[int] = set()  # ids of the kept selection rows (alive for good in _SELECTIONS, so ids stay theirs)


def is_kept_selection(A: np.ndarray) -> bool:
    """A is one of :func:`selection_rows`' kept matrices (read-only unit rows, finite by construction)."""
    return id(A) in _SELECTION_IDS


def selection_rows(dofs: np.ndarray, nx: int) -> np.ndarray:
    """The rows over x that pick the dofs ``dofs`` of dv (one unit entry a row): the same every tick, so kept
    (keyed by the dofs and nx) and read-only, so that no consumer can change them for the next tick."""
    dofs = np.asarray(dofs, dtype=np.intp)
    key = (dofs.tobytes(), nx)
    A = _SELECTIONS.get(key)
    if A is None:
        A = np.zeros((dofs.size, nx))
        A[np.arange(dofs.size), dofs] = 1.0
        A.flags.writeable = False
        A = _SELECTIONS.setdefault(key, A)
        _SELECTION_IDS.add(id(A))
    return A


class Trajectory(Protocol):
    """A reference sampled by time: value, its rate and its second derivative (same shapes)."""

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


class Constant:
    """A constant reference (zero rates)."""

    def __init__(self, value):
        self.value = np.atleast_1d(np.asarray(value, dtype=float))
        self._zero = np.zeros_like(self.value)
        self._checked: int | None = None  # the size it was validated against

    def sample(self, t: float):
        return self.value, self._zero, self._zero


def as_trajectory(ref) -> Trajectory:
    """A trajectory object as is; anything array-like as a :class:`Constant`."""
    return ref if hasattr(ref, "sample") else Constant(ref)


def sample_reference(task_name: str, ref: Trajectory, t: float, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample a reference and check its size and finiteness, naming the task otherwise."""
    if isinstance(ref, Constant) and ref._checked == size:  # checked on an earlier tick; it cannot change
        return ref.value, ref._zero, ref._zero
    out = tuple(np.atleast_1d(np.asarray(x, dtype=float)) for x in ref.sample(t))
    for label, x in zip(("value", "rate", "acceleration"), out):
        if x.shape != (size,):
            raise TaskError(f"task {task_name!r}: reference {label} has shape {x.shape}, expected ({size},)")
        if not np.all(np.isfinite(x)):
            raise TaskError(f"task {task_name!r}: reference {label} is not finite at t={t:.4f} s: {x}")
    if isinstance(ref, Constant):
        ref._checked = size
    return out  # type: ignore[return-value]


def reset_once(obj: object, seen: set[int]) -> None:
    """``obj.reset()`` if it has one and is not in ``seen`` (by identity), then add it there."""
    if obj is None or isinstance(obj, type) or id(obj) in seen:
        return
    seen.add(id(obj))
    r = getattr(obj, "reset", None)
    if callable(r):
        r()


class Task:
    """Base class. Subclasses implement :meth:`rows` (or the motion-task pair below).

    Attributes:
        name: unique name in a stack (residuals and errors are reported by it).
        weight: scalar weight inside its level (weighted sum with the other tasks of the level).
    """

    name: str = "task"
    weight: float = 1.0

    def bind(self, system: System) -> None:
        """Resolve names (frames, joints, partitions) once; raise TaskError naming what is unknown."""

    def rows(self, ctx: TickContext) -> TaskRows:
        raise NotImplementedError

    def reset(self) -> None:
        """Before a new run (``Controller.reset``): reset the task's stateful references, i.e. every attribute
        that has a ``reset()`` (a trajectory, a vector field, an observer). Override for other state."""
        done: set[int] = set()  # one object held under two names is reset once
        for v in vars(self).values():
            reset_once(v, done)

    # ---- composing stacks: `/` strict priority, `+` weighted sum, `w * task` weight -----------
    def __truediv__(self, other) -> "Stack":
        return as_stack(self) / other

    def __add__(self, other) -> "Level":
        return Level([self]) + other

    def __rmul__(self, w: float) -> "Task":
        import copy

        w = float(w)
        if not (math.isfinite(w) and w >= 0):  # a negative weight would reward the task's residual
            raise TaskError(f"task {self.name!r}: weight must be finite and >= 0, got {w!r}")
        t = copy.copy(self)
        t.weight = self.weight * w
        return t

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class MotionTask(Task):
    """A servoed task: ``J dv = a_ref + Kd (v_ref - J v) - Kp e - dJ/dt v`` (Pink/mink style pair).

    Subclasses give ``compute_error(ctx) -> (e, v_ref, a_ref)`` with e the current minus the wanted
    value, and ``compute_jacobian(ctx) -> (J, drift)`` with drift = dJ/dt v.
    """

    kp: float = 0.0
    kd: float = 0.0

    def compute_error(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def compute_jacobian(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def rows(self, ctx: TickContext) -> TaskRows:
        e, v_ref, a_ref = self.compute_error(ctx)
        J, drift = self.compute_jacobian(ctx)
        a_des = a_ref + self.kd * (v_ref - J.dot(ctx.state.v)) - self.kp * e
        return TaskRows(ctx.acc_rows(J), a_des - drift)


class Contact:
    """A contact: adds force variables to x, acceleration constraints and force inequalities.

    Subclasses (tasks/contact.py) give ``force_dim``; ``jacobian_transpose(ctx)``, the nv x force_dim
    map of the contact force into generalized forces; ``constraint(ctx)``, equality rows over x (the
    contact does not accelerate); ``force_limits(ctx)``, inequality rows over x (unilateral normal
    force, friction pyramid, CoP in the sole) or None. Its force block is ``ctx.layout.force(name)``.
    """

    name: str = "contact"
    force_dim: int = 0

    def bind(self, system: System) -> None: ...

    def jacobian_transpose(self, ctx: TickContext) -> np.ndarray:
        raise NotImplementedError

    def constraint(self, ctx: TickContext) -> TaskRows:
        raise NotImplementedError

    def force_limits(self, ctx: TickContext) -> TaskRows | None:
        return None
