"""The package's import graph, read from the source with ``ast``, against the graph declared here.

:data:`ALLOWED` states, for each package (a sub-package of ``tubeaug`` or one of its top-level
modules), every package it imports. The tests check that the code imports nothing undeclared,
that every declared edge is used (a claim nobody needs is dropped, not kept "just in case"),
that neither the packages nor the files have an import cycle, that the levels drawn in
``docs/architecture.md`` are the levels of this graph (a package's level is the length of the
longest chain of imports below it) and that the README's layout names every package.

``from tubeaug import x`` is read as an import of ``tubeaug.x``; ``from tubeaug.a import b`` as
one of ``tubeaug.a.b`` when that is a module, else of ``tubeaug.a``.

Imports inside functions of tubeaug's own modules are allowed only in ``cli.py``, whose
subcommands load their layer on demand so that ``tubeaug --help`` and the light commands do not
import torch, ONNX Runtime or the renderer. Third-party imports inside functions (Ray, pybullet,
RotorPy, pycolmap, ...) are not tubeaug modules and are not restricted here.
"""

from __future__ import annotations

import ast
import functools
import re
from collections.abc import Iterator, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "tubeaug"
LAZY_IMPORTS_ALLOWED = ("tubeaug.cli",)

#: package -> the packages it may import (and does). "tubeaug" is the root ``__init__``.
ALLOWED: dict[str, set[str]] = {
    "tubeaug": set(),
    "errors": set(),
    "machine": set(),
    # the one Markdown table and CSV writer of the reports
    "tables": set(),
    "io": {"errors"},
    "configs": {"errors", "io"},
    # the one video encoder (PyAV)
    "media": {"errors", "io"},
    "dynamics": {"errors"},
    # the agent contract (Observation, Agent): below both the loop and the expert
    "agent": {"dynamics"},
    "trajectories": {"dynamics", "errors"},
    # camera, worlds, renderer: no trajectory (contact sheets along a reference are workflow)
    "vision": {"dynamics", "errors", "io"},
    # the loop flies Agents; from vision it takes only the image source type (states -> images)
    "sim": {"agent", "dynamics", "errors", "vision"},
    # the expert is an Agent; its plant facts come from the flight's configuration
    "control": {"agent", "dynamics", "errors", "sim"},
    "envs": {"agent", "control", "errors", "sim", "trajectories", "vision"},
    "eval": {"agent", "control", "dynamics", "envs", "errors", "io", "media", "sim", "tables",
             "trajectories", "vision"},
    # beside eval, not above it: the rounds that evaluate policies are in experiments
    "learning": {"agent", "control", "dynamics", "envs", "errors", "io", "machine", "sim",
                 "vision"},
    # the action box U of the default vehicle comes from sim's input constraints
    "export": {"dynamics", "errors", "io", "learning", "media", "sim"},
    # images + poses + intrinsics in, a mesh and its report out
    "reconstruction": {"errors", "io", "tables", "vision"},
    # flight logs: ROS 2 bags in and out, the expert replayed on a log, the vehicle file
    "flight": {"agent", "dynamics", "envs", "errors", "eval", "io", "learning", "sim",
               "tables", "vision"},
    # the job grid and its backends: below the experiments, which define jobs on it
    "runner": {"errors", "io", "machine"},
    # configs: a study condition's dotted overrides go through the loader presets use
    "experiments": {"agent", "configs", "envs", "errors", "eval", "flight", "io", "learning",
                    "machine",
                    "reconstruction", "runner", "sim", "tables", "trajectories", "vision"},
    "bench": {"agent", "control", "dynamics", "envs", "errors", "experiments", "learning",
              "machine", "reconstruction", "sim", "trajectories", "vision"},
    "cli": {"bench", "configs", "envs", "errors", "eval", "experiments", "export", "flight",
            "io",
            "learning", "reconstruction", "vision"},
}


def module_name(path: Path) -> str:
    """``src/tubeaug/a/b.py`` -> ``tubeaug.a.b``; a package's ``__init__.py`` -> the package."""
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_files() -> dict[str, Path]:
    """Every module of the package by its dotted name."""
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_in(source: str, module: str, is_package: bool, modules: set[str]
               ) -> list[tuple[str, bool]]:
    """(imported tubeaug module, inside a function?) for every import statement of ``source``.

    Args:
        source: the module's text.
        module: its dotted name (``tubeaug.a.b``), to resolve relative imports.
        is_package: whether it is a package's ``__init__.py``.
        modules: the dotted names of every module, to tell ``from a import module`` from
            ``from a import name``.
    """
    tree = ast.parse(source, module)
    out: list[tuple[str, bool]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef
                                              | ast.Lambda)
            if isinstance(child, ast.Import):
                out.extend((a.name, inner) for a in child.names
                           if a.name == "tubeaug" or a.name.startswith("tubeaug."))
            elif isinstance(child, ast.ImportFrom):
                if child.level:  # relative import
                    base = module.split(".") if is_package else module.split(".")[:-1]
                    base = base[: len(base) - child.level + 1]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                if target == "tubeaug" or target.startswith("tubeaug."):
                    for a in child.names:
                        sub = f"{target}.{a.name}"
                        out.append((sub if sub in modules else target, inner))
            visit(child, inner)

    visit(tree, False)
    return out


@functools.cache
def all_imports() -> dict[str, tuple[tuple[str, bool], ...]]:
    """module -> its (imported tubeaug module, inside a function?) pairs, for the whole package."""
    files = source_files()
    names = set(files)
    return {m: tuple(imports_in(p.read_text(), m, p.name == "__init__.py", names))
            for m, p in files.items()}


def package_of(module: str) -> str:
    """``tubeaug.a.b`` -> ``a``; ``tubeaug.io`` -> ``io``; the root -> ``tubeaug``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "tubeaug"


def file_graph() -> dict[str, set[str]]:
    """module -> the tubeaug modules it imports (itself excluded)."""
    imports = all_imports()
    return {m: {t for t, _ in ts if t in imports and t != m} for m, ts in imports.items()}


def package_edges() -> dict[tuple[str, str], list[str]]:
    """(importing package, imported package) -> the ``module -> module`` imports behind it."""
    edges: dict[tuple[str, str], list[str]] = {}
    for m, targets in file_graph().items():
        for t in sorted(targets):
            if package_of(m) != package_of(t):
                edges.setdefault((package_of(m), package_of(t)), []).append(f"{m} -> {t}")
    return edges


def cycles(graph: Mapping[str, set[str]]) -> list[list[str]]:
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
        for w in sorted(graph.get(v, ())):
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


def levels(graph: Mapping[str, set[str]]) -> dict[str, int]:
    """Each node's level: 0 with no dependencies, else 1 + the highest level it imports (the
    longest chain of imports below it). The graph must be acyclic."""
    assert cycles(graph) == [], "levels need an acyclic graph"

    @functools.cache
    def level(v: str) -> int:
        return 1 + max((level(w) for w in graph.get(v, ())), default=-1)

    return {v: level(v) for v in graph}


def code_block_after(text: str, heading: str) -> Iterator[str]:
    """The lines of the first fenced code block after the line ``heading``."""
    lines = iter(text.splitlines()[text.splitlines().index(heading):])
    for line in lines:
        if line.startswith("```"):
            break
    for line in lines:
        if line.startswith("```"):
            return
        yield line


def test_every_package_is_declared() -> None:
    found = {package_of(m) for m in source_files()}
    assert found - ALLOWED.keys() == set(), "packages missing from ALLOWED"
    assert ALLOWED.keys() - found == set(), "ALLOWED declares packages that do not exist"


def test_every_import_is_a_declared_edge() -> None:
    wrong = [f"{a} -> {b}: {', '.join(why)}" for (a, b), why in sorted(package_edges().items())
             if b not in ALLOWED.get(a, set())]
    assert not wrong, "imports not declared in ALLOWED:\n" + "\n".join(wrong)


def test_every_declared_edge_is_used() -> None:
    used = package_edges().keys()
    unused = sorted(f"{a} -> {b}" for a, deps in ALLOWED.items() for b in deps
                    if (a, b) not in used)
    assert not unused, "edges declared in ALLOWED that no import uses:\n" + "\n".join(unused)


def test_the_declared_graph_has_no_cycle() -> None:
    assert cycles(ALLOWED) == []


def test_no_package_level_import_cycle() -> None:
    graph: dict[str, set[str]] = {}
    for a, b in package_edges():
        graph.setdefault(a, set()).add(b)
    assert cycles(graph) == []


def test_no_file_level_import_cycle() -> None:
    assert cycles(file_graph()) == []


def test_in_function_imports_of_tubeaug_modules_only_where_allowed() -> None:
    lazy = sorted(f"{m} -> {t}" for m, ts in all_imports().items() for t, inner in ts
                  if inner and m not in LAZY_IMPORTS_ALLOWED)
    assert lazy == []


def test_the_architecture_doc_draws_the_derived_levels() -> None:
    """Each line ``<level>  <package>  <what it holds>`` of the doc's layer block."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    drawn: dict[str, int] = {}
    for line in code_block_after(text, "## Layers"):
        m = re.match(r"(\d+)\s+(\w+)\s", line)
        if m:
            drawn[m.group(2)] = int(m.group(1))
    derived = {p: n for p, n in levels(ALLOWED).items() if p != "tubeaug"}
    assert drawn == derived


def test_the_readme_layout_names_every_package() -> None:
    text = (ROOT / "README.md").read_text()
    layout = "\n".join(code_block_after(text, "## Layout"))
    named = set(re.findall(r"\b(\w+)(?:/|\.py)", layout))
    missing = sorted(p for p in ALLOWED if p != "tubeaug" and p not in named)
    assert missing == [], "packages missing from the README's layout"


def test_the_checker_sees_a_planted_cycle() -> None:
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_levels_are_the_longest_chain() -> None:
    assert levels({"a": set(), "b": {"a"}, "c": {"a", "b"}, "d": {"a"}}) == {
        "a": 0, "b": 1, "c": 2, "d": 1}


def test_the_reader_resolves_every_import_form() -> None:
    modules = {"tubeaug", "tubeaug.io", "tubeaug.sim", "tubeaug.sim.loop", "tubeaug.sim.flight",
               "tubeaug.vision", "tubeaug.vision.camera"}
    source = (
        "from tubeaug import io, vision, __version__\n"
        "import tubeaug.sim.loop\n"
        "from tubeaug.sim import flight\n"
        "from tubeaug.sim.loop import rollout\n"
        "from . import flight as f\n"
        "from ..vision.camera import Camera\n"
        "import numpy\n"
        "def later():\n"
        "    from tubeaug.vision import camera\n"
    )
    assert imports_in(source, "tubeaug.sim.loop", False, modules) == [
        ("tubeaug.io", False), ("tubeaug.vision", False), ("tubeaug", False),
        ("tubeaug.sim.loop", False), ("tubeaug.sim.flight", False), ("tubeaug.sim.loop", False),
        ("tubeaug.sim.flight", False), ("tubeaug.vision.camera", False),
        ("tubeaug.vision.camera", True)]
    assert package_of("tubeaug.vision.camera") == "vision"
    assert package_of("tubeaug.io") == "io"
    assert package_of("tubeaug") == "tubeaug"
