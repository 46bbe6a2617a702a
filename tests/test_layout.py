"""The code's layering, read from the source (every import, including local and TYPE_CHECKING ones):

* no import circle between modules (a circle hidden behind a local import is still a circle);
* imports flow one way, ``cli -> jobs, benchmarks -> sims -> tasks -> engine`` (the installed names
  ``rnsqp.jobs``, ``rnsqp.sims``, ...): the engine imports none of the layers above it, and so on up.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parents[1]
# installed name -> source folder (pyproject.toml's package-dir): the folders install into the rnsqp namespace
PACKAGES = {"rnsqp": ROOT / "rnsqp", "rnsqp.tasks": ROOT / "tasks", "rnsqp.sims": ROOT / "sims",
            "rnsqp.jobs": ROOT / "jobs", "rnsqp.benchmarks": ROOT / "benchmarks"}
ORDER = {"engine": 0, "rnsqp.tasks": 1, "rnsqp.sims": 2, "rnsqp.jobs": 3, "rnsqp.benchmarks": 3, "rnsqp.cli": 4}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg, folder in PACKAGES.items():
        for f in folder.rglob("*.py"):
            if ".tsid-venv" in f.parts or (pkg == "rnsqp" and f.relative_to(folder).parts[0] in ("tasks", "sims")):
                continue
            parts = list(f.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([pkg] + parts)] = f
    return out


def _layer(module: str) -> str:
    for name in ("rnsqp.cli", "rnsqp.tasks", "rnsqp.sims", "rnsqp.jobs", "rnsqp.benchmarks"):
        if module == name or module.startswith(name + "."):
            return name
    return "engine"


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = here[: len(here) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        for t in targets:
            while t and t not in known:  # `from .x import f`: the module is .x, f is a name in it
                t = t.rpartition(".")[0]
            if t and t != name and not name.startswith(t + "."):  # a package's own __init__ is not an edge
                found.add(t)
    return found


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(m, p, set(mods)) for m, p in mods.items()}


def test_no_import_circle():
    graph = _graph()
    state: dict[str, int] = {}
    stack: list[str] = []
    circles = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                circles.append(stack[stack.index(n):] + [n])
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not circles, "import circles: " + "; ".join(" -> ".join(c) for c in circles)


def test_imports_flow_one_way():
    # cli -> jobs, benchmarks -> sims -> tasks -> engine: a module imports only its own layer or lower ones
    # (jobs and benchmarks, side by side, do not import each other)
    bad = []
    for m, deps in _graph().items():
        for d in deps:
            lm, ld = _layer(m), _layer(d)
            if d == "rnsqp":
                continue  # the package's own __init__ (the engine's public names)
            if ORDER[ld] > ORDER[lm] or (ORDER[ld] == ORDER[lm] and ld != lm):
                bad.append(f"{m} -> {d}")
    assert not bad, "imports reaching up a layer: " + ", ".join(sorted(bad))


def _sims_lines() -> dict[str, int]:
    return {f.name: len(f.read_text().splitlines()) for f in sorted((ROOT / "sims").glob("*.py"))}


def test_no_scenario_module_is_over_400_lines():
    # issue 9: a scenario is a thin configuration; no file of sims/ over 400 lines (measured: balance.py 368)
    big = {n: k for n, k in _sims_lines().items() if k > 400}
    assert not big, f"sims/ files over 400 lines: {big}"


def test_sims_is_under_2500_lines():
    # issue 9: a scenario is a thin configuration, the generic parts live in the library (rnsqp/sim, rnsqp/laws)
    # and its targets once in jobs/claims.py; measured 2,498 lines (after cleaning's certificate wiring)
    lines = _sims_lines()
    assert sum(lines.values()) < 2500, f"sims/ is {sum(lines.values())} lines: {lines}"
