"""The finished trials of a push bisection, one JSON line each, so that an interrupted search resumes.

Each line is ``{"key": {...}, "outcome": {...}}``: ``key`` is everything that determines the trial (the
search's own key — e.g. scenario, controller, duration, push direction and profile, model error and its seed,
code — plus the trial's ``push_N`` [N]), ``outcome`` the trial's outcome as a dict (its verdict ``survived`` and the
measurements that decided it). A line is written as the trial finishes (one ``write`` of one line, flushed),
so a search stopped at any point keeps every trial finished before. A later search with the same key reads
a trial back instead of running it; a line whose key differs in anything (another model error, controller,
duration...) is never used. A line that cannot be read (a write cut short) is skipped with a warning naming
the file and line: that trial runs again.

The store compares keys and nothing else: whoever makes the key puts in it all that can change a trial (S6's
:class:`~rnsqp.sim.bisection.PushTrials` adds :func:`code_fingerprint` and :func:`model_error_key`).
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Generic, Mapping, TypeVar

__all__ = ["TrialStore", "TRIALS_FILE", "code_fingerprint", "model_error_key"]

T = TypeVar("T")
TRIALS_FILE = "trials.jsonl"  # the file's name in a run's output folder


def _canonical(key: Mapping[str, Any]) -> str:
    return json.dumps(key, sort_keys=True, allow_nan=True)


class TrialStore(Generic[T]):
    """The trials of one search (``key``) in the JSON-lines file ``path``.

    ``encode(outcome) -> dict`` and ``decode(dict) -> outcome`` convert an outcome to and from JSON (the
    decoded outcome must equal the one encoded: floats are written with all their digits). Lines of other
    searches in the same file are kept and left alone.
    """

    def __init__(self, path: str | Path, key: Mapping[str, Any], encode: Callable[[T], dict],
                 decode: Callable[[dict], T]):
        if "push_N" in key:
            raise ValueError(f"{path}: a search's key must not hold push_N (each trial adds its own)")
        self.path, self.key, self.encode, self.decode = Path(path), dict(key), encode, decode
        self._done: dict[str, dict] = {}
        self._read()

    def _trial_key(self, push_N: float) -> dict:
        return {**self.key, "push_N": float(push_N)}

    def _read(self) -> None:
        if not self.path.is_file():
            return
        for n, line in enumerate(self.path.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                key, outcome = rec["key"], rec["outcome"]
                if not isinstance(key, dict) or not isinstance(outcome, dict):
                    raise TypeError("key and outcome must be objects")
            except (json.JSONDecodeError, KeyError, TypeError) as exc:
                warnings.warn(f"{self.path}:{n}: unreadable trial line skipped (that trial runs again): {exc}",
                              stacklevel=3)
                continue
            self._done[_canonical(key)] = outcome

    def get(self, push_N: float) -> T | None:
        """The outcome of the trial at ``push_N`` [N] finished earlier with this key, or None."""
        rec = self._done.get(_canonical(self._trial_key(push_N)))
        return None if rec is None else self.decode(rec)

    def put(self, push_N: float, outcome: T) -> None:
        """Append the finished trial at ``push_N`` [N] (one flushed line)."""
        if not math.isfinite(push_N):
            raise ValueError(f"{self.path}: a trial's push must be finite, got {push_N}")
        key = self._trial_key(push_N)
        enc = self.encode(outcome)
        line = json.dumps({"key": key, "outcome": enc}, sort_keys=True, allow_nan=True) + "\n"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as f:
            f.write(line)
            f.flush()
        self._done[_canonical(key)] = enc


def model_error_key() -> tuple[float, int] | None:
    """The active controller-model error as (percent, seed) (:func:`rnsqp.model_error`), None without one: part
    of the key of anything cached or saved that the controller's model changes (a settled stance, a trial)."""
    from ..model_error import active

    spec = active()
    return None if spec is None else (spec.percent, spec.seed)


@lru_cache(maxsize=None)
def code_fingerprint(robot: str) -> str:
    """What a trial's outcome may change with beyond its key, as 12 hex digits of a SHA-1: every ``.py`` of
    rnsqp's engine, tasks and sims, the robot's model file, and the MuJoCo and Pinocchio versions (a saved
    trial is not reused after any of them changed)."""
    import importlib.util

    import mujoco
    import pinocchio

    from ..system import robot_path

    h = hashlib.sha1(f"mujoco {mujoco.__version__} pinocchio {pinocchio.__version__}\n".encode())
    for pkg in ("rnsqp", "rnsqp.tasks", "rnsqp.sims"):  # by name: the engine does not import the scenarios
        for root in importlib.util.find_spec(pkg).submodule_search_locations:
            for f in sorted(Path(root).rglob("*.py")):
                h.update(f"{pkg}/{f.relative_to(root).as_posix()}\n".encode())
                h.update(f.read_bytes())
    h.update(robot_path(robot).read_bytes())
    return h.hexdigest()[:12]
