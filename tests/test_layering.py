"""The package's layering as a test (DESIGN.md): imports point down only, no cycles.

Every ``import`` in every module of ``kiel_drake`` (at module level or inside a function)
is read with :mod:`ast`. The layers, top to bottom::

    cli → demo → benchmarks → evaluation → behaviors → systems → robot
        → vision / learning / planning → store → io

A module may import its own layer or a lower one, never a higher one; the import graph
between modules has no cycle; ``vision``, ``learning`` and ``planning`` import no pydrake;
no module uses another module's ``_private`` name.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "kiel_drake"

LAYERS = {
    "kiel_drake.cli": 10,
    "kiel_drake.demo": 9,
    "kiel_drake.benchmarks": 8,
    "kiel_drake.evaluation": 7,
    "kiel_drake.behaviors": 6,
    "kiel_drake.systems": 5,
    "kiel_drake.robot": 4,
    "kiel_drake.vision": 3,
    "kiel_drake.learning": 3,
    "kiel_drake.planning": 3,
    "kiel_drake.store": 2,
    "kiel_drake.io": 1,
    "kiel_drake": 0,  # the top package's __init__
}
NO_PYDRAKE = ("kiel_drake.vision", "kiel_drake.learning", "kiel_drake.planning",
              "kiel_drake.store", "kiel_drake.io")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _layer(module: str) -> int:
    best = None
    for prefix, rank in LAYERS.items():
        if module == prefix or module.startswith(prefix + "."):
            if best is None or len(prefix) > len(best[0]):
                best = (prefix, rank)
    assert best is not None, module
    return best[1]


def _resolve(importer: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = importer.split(".")
    if not MODULES[importer].name == "__init__.py":
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


@cache
def _imports(module: str) -> list[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) for every import in ``module``
    (parsed when a test first asks: not while pytest collects, in every worker)."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.append((alias.name, [], node.lineno))
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            names = [a.name for a in node.names]
            subs = [n for n in names if f"{target}.{n}" in MODULES]
            for n in subs:  # "from pkg import submodule"
                found.append((f"{target}.{n}", [], node.lineno))
            rest = [n for n in names if n not in subs]
            if rest:
                found.append((target, rest, node.lineno))
    return found


def _internal(name: str) -> str | None:
    """The kiel_drake module an import refers to (the longest existing prefix)."""
    if not (name == "kiel_drake" or name.startswith("kiel_drake.")):
        return None
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in MODULES:
            return candidate
        parts.pop()
    return None


@cache
def _graph() -> dict[str, list[str]]:
    """The kiel_drake modules each module imports."""
    return {m: sorted({t for name, _, _ in _imports(m) if (t := _internal(name)) and t != m})
            for m in MODULES}


def test_modules_found():
    assert "kiel_drake.cli" in MODULES and "kiel_drake.vision.turning" in MODULES
    assert all(m in _graph() for m in MODULES)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module):
    upward = [f"{module} (layer {_layer(module)}) imports {t} (layer {_layer(t)})"
              for t in _graph()[module] if _layer(t) > _layer(module)]
    assert not upward, "\n".join(upward)


def test_no_import_cycles():
    # Tarjan's strongly connected components over the module graph.
    index, low, on_stack, stack, cycles = {}, {}, set(), [], []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in _graph()[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for module in sorted(_graph()):
        if module not in index:
            visit(module)
    assert not cycles, f"import cycles: {cycles}"


@pytest.mark.parametrize("module", [m for m in sorted(MODULES) if m.startswith(NO_PYDRAKE)])
def test_pure_layers_import_no_pydrake(module):
    drake = [f"line {line}: {name}" for name, _, line in _imports(module)
             if name == "pydrake" or name.startswith("pydrake.")]
    assert not drake, f"{module} imports pydrake: {drake}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_names_from_other_modules(module):
    private = []
    for name, names, line in _imports(module):
        target = _internal(name)
        if target is None or target == module:
            continue
        private += [f"line {line}: {n} from {target}" for n in names
                    if n.startswith("_") and not n.startswith("__")]
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    aliases = {}
    for node in ast.walk(tree):  # "from pkg import mod as m" then "m._private"
        if isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            for a in node.names:
                if f"{target}.{a.name}" in MODULES:
                    aliases[a.asname or a.name] = f"{target}.{a.name}"
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.asname and _internal(a.name):
                    aliases[a.asname] = a.name
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in aliases and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            private.append(f"line {node.lineno}: {node.value.id}.{node.attr}")
    assert not private, f"{module} uses private names of other modules: {private}"
