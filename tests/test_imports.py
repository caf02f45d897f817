"""The package's import graph has no circle, and no submodule imports the package face.

Lazy (function-level) imports count too: a circle hidden inside a function is
still a circle. The graph is read from the source with :mod:`ast`, so this test
needs nothing imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# installed name -> folder (pyproject's package-dir)
PACKAGES = {"pointstyle": ROOT / "pointstyle", "pointstyle.networks": ROOT / "networks",
            "pointstyle.losses": ROOT / "losses"}


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for pkg, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            rel = path.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            if any(part in ("networks", "losses") for part in parts) and pkg == "pointstyle":
                continue  # symlinked folders of a worktree, if any
            mods[".".join([pkg, *parts])] = path
    return mods


def _resolve(module: str, is_pkg: bool, level: int, target: str | None) -> str:
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    if level:
        base = base[: len(base) - (level - 1)]
        return ".".join(base + ([target] if target else []))
    return target or ""


def import_graph() -> dict[str, set[str]]:
    """``{module: modules of this package it imports}`` (a name imported from a package
    counts as an import of its submodule where one exists, else of the package)."""
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                src = _resolve(mod, is_pkg, node.level, node.module)
                for a in node.names:
                    sub = f"{src}.{a.name}"
                    targets.append(sub if sub in mods else src)
            for t in targets:
                while t and t not in mods:
                    t = t.rpartition(".")[0]
                if t and t != mod:
                    graph[mod].add(t)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def _without_package_faces(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """A package's ``__init__`` importing its own submodules is how a face works; what must not
    happen is a submodule importing a face back. Faces are checked by ``test_no_submodule_imports_the_face``;
    here they keep only their edges to other packages' modules."""
    return {m: {t for t in ts if not t.startswith(m + ".")} for m, ts in graph.items()}


def test_graph_sees_the_packages():
    g = import_graph()
    assert "pointstyle.stylize" in g and "pointstyle.networks.local" in g and "pointstyle.losses.sliced" in g
    assert "pointstyle.methods" in g["pointstyle.stylize"]
    assert "pointstyle.optim" in g["pointstyle.transfer.stage"]


def test_no_import_circle():
    cycle = _cycle(_without_package_faces(import_graph()))
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_no_submodule_imports_the_face():
    g = import_graph()
    offenders = sorted(m for m, ts in g.items() if "pointstyle" in ts and m != "pointstyle")
    assert offenders == [], f"these modules import the package face `pointstyle` (use _version.py etc.): {offenders}"


def test_a_planted_circle_is_found():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None
