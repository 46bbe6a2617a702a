"""Strict-priority solvers by name (one function, many backends): what ``Controller(solver=...)`` takes."""

from __future__ import annotations

from .backends import make_backend
from .hqp import SequentialDAQP
from .qp import CascadeQP

DEFAULT_SOLVER = "hqp"


def make_solver(name: str = DEFAULT_SOLVER, **options):
    """A strict-priority solver by name: ``"hqp"`` (the default, :mod:`rnsqp.hqp`) or the level-by-level
    cascade (:class:`rnsqp.qp.CascadeQP`) with a backend: ``"proxsuite"`` or any qpsolvers name
    (``"daqp"``, ``"osqp"``, ...). Raises ValueError naming the solver and the available ones if unknown."""
    if not isinstance(name, str):
        raise TypeError(f"solver must be a name (str), got {type(name).__name__}")
    if name == "hqp":
        return SequentialDAQP(**options)
    make_backend(name)  # fails now, naming the solver and the available ones, if it is not installed
    return CascadeQP(name, **options)
