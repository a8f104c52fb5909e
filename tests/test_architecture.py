"""The package's import graph, read from the source with ``ast``: one layering, no cycles.

Layers, lowest first (a package may import itself and any package of a lower layer):

    errors < io, machine < configs < dynamics < trajectories < vision < sim < control < envs < eval
    < learning < export, reconstruction < experiments < bench < cli

Imports inside functions of tubeaug's own modules are allowed only in ``cli.py``, whose
subcommands load their layer on demand so that ``tubeaug --help`` and the light commands do not
import torch, ONNX Runtime or the renderer. Third-party imports inside functions (Ray, pybullet,
RotorPy, pycolmap, ...) are not tubeaug modules and are not restricted here.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "tubeaug"
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors",),
    ("io", "machine"),
    ("configs",),
    ("dynamics",),
    ("trajectories",),
    ("vision",),
    ("sim",),
    ("control",),
    ("envs",),
    ("eval",),
    ("learning",),
    ("export", "reconstruction"),
    ("experiments",),
    ("bench",),
    ("cli",),
)
LAZY_IMPORTS_ALLOWED = ("tubeaug.cli",)


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> list[tuple[str, bool]]:
    """(imported tubeaug module, inside a function?) for every import statement of ``path``."""
    tree = ast.parse(path.read_text(), str(path))
    me = module_name(path)
    is_pkg = path.name == "__init__.py"
    out: list[tuple[str, bool]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.Import):
                out.extend((a.name, inner) for a in child.names if a.name.startswith("tubeaug"))
            elif isinstance(child, ast.ImportFrom):
                if child.level:  # relative import
                    base = me.split(".") if is_pkg else me.split(".")[:-1]
                    base = base[: len(base) - child.level + 1]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                if target.startswith("tubeaug"):
                    subs = [f"{target}.{a.name}" for a in child.names
                            if (PACKAGE.parent / f"{target}.{a.name}".replace(".", "/")
                                ).with_suffix(".py").is_file()]
                    out.extend((t, inner) for t in (subs or [target]))
            visit(child, inner)

    visit(tree, False)
    return out


def package_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "tubeaug"


def file_graph() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for m, p in modules.items():
        for target, _ in imports_of(p):  # "from tubeaug.x import y" resolved to x.y if a module
            graph[m].add(target)
    return {m: {t for t in ts if t in modules and t != m} for m, ts in graph.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return found


def layer_of(package: str) -> int:
    for i, names in enumerate(LAYERS):
        if package in names:
            return i
    raise AssertionError(f"package {package!r} is in no layer of this test; add it to LAYERS")


def test_every_package_imports_only_lower_layers() -> None:
    wrong = []
    for path in PACKAGE.rglob("*.py"):
        me = module_name(path)
        mine = package_of(me)
        if mine == "tubeaug":
            continue  # tubeaug/__init__.py
        for target, _ in imports_of(path):
            theirs = package_of(target)
            if theirs in (mine, "tubeaug"):
                continue
            if layer_of(theirs) >= layer_of(mine):
                wrong.append(f"{me} imports {target}")
    assert not wrong, "imports against the layering:\n" + "\n".join(sorted(wrong))


def test_no_file_level_import_cycle() -> None:
    assert cycles(file_graph()) == []


def test_no_package_level_import_cycle() -> None:
    graph: dict[str, set[str]] = {}
    for m, targets in file_graph().items():
        graph.setdefault(package_of(m), set()).update(package_of(t) for t in targets)
    graph = {p: {t for t in ts if t != p} for p, ts in graph.items()}
    assert cycles(graph) == []


def test_in_function_imports_of_tubeaug_modules_only_where_allowed() -> None:
    lazy = sorted(f"{module_name(p)} -> {t}" for p in PACKAGE.rglob("*.py")
                  for t, inner in imports_of(p)
                  if inner and module_name(p) not in LAZY_IMPORTS_ALLOWED)
    assert lazy == []


def test_the_checker_sees_a_planted_cycle() -> None:
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
