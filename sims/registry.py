"""The scenario registry: every module of sims/ (rnsqp.sims) that defines ``SCENARIOS`` (a list of
:class:`~rnsqp.sim.scenario.Scenario`) is collected here, so a new scenario module registers itself.
"""

from __future__ import annotations

import importlib
import pkgutil

from rnsqp.sim.scenario import Scenario

_SKIP = {"registry"}


def _collect() -> dict[str, Scenario]:
    out: dict[str, Scenario] = {}
    package = importlib.import_module(__package__)
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        if info.name in _SKIP or info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__package__}.{info.name}")
        for sc in getattr(module, "SCENARIOS", []):
            if sc.name in out:
                raise ValueError(f"scenario {sc.name!r} is defined twice ({info.name})")
            out[sc.name] = sc
    return out


SCENARIOS: dict[str, Scenario] = _collect()
