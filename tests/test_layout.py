"""The code's layering, read from the source (every import, including local and TYPE_CHECKING ones):

* no import circle between modules (a circle hidden behind a local import is still a circle);
* imports flow one way, ``cli -> sims -> tasks -> engine``: the engine (``rnsqp`` minus its command-line face)
  imports neither ``tasks`` nor ``sims``, and ``tasks`` does not import ``sims``.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"rnsqp": ROOT / "rnsqp", "tasks": ROOT / "tasks", "sims": ROOT / "sims"}
CLI = {"rnsqp.cli"}  # the command-line face stands on top and may reach sims


def _modules() -> dict[str, Path]:
    out = {}
    for pkg, folder in PACKAGES.items():
        for f in folder.rglob("*.py"):
            parts = list(f.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([pkg] + parts)] = f
    return out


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
    bad = []
    for m, deps in _graph().items():
        layer = m.split(".")[0]
        for d in deps:
            top = d.split(".")[0]
            if layer == "rnsqp" and m not in CLI and top in ("tasks", "sims"):
                bad.append(f"{m} -> {d}")
            if layer == "tasks" and top == "sims":
                bad.append(f"{m} -> {d}")
    assert not bad, "engine or task modules reaching up: " + ", ".join(sorted(bad))
