"""The import contract of rpmap (CONTRIBUTING.md, "Public API and layers"), checked over the AST.

Every import of every module counts, at module level and in function bodies (and under
``TYPE_CHECKING``): the graph of rpmap's modules has no cycle, every import goes to the same or a
lower layer, third-party heavy packages stay in their one place, and imports inside functions are
kept for the declared lazy heavy modules only.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "rpmap"

#: Layers, lowest first; a module belongs to the first prefix it matches (longest prefixes are
#: tried first). A module may import its own layer and the layers below it.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("rpmap.errors", "rpmap._typing", "rpmap._version", "rpmap.signs", "rpmap.grid",
     "rpmap.inputfile", "rpmap.outputfile", "rpmap.limits", "rpmap._numba",
     "rpmap._malloc"),  # base modules
    ("rpmap.robot",),
    ("rpmap.kinematics",),
    ("rpmap.feasibility",),
    ("rpmap.areas", "rpmap.areas_kernels", "rpmap.capacity", "rpmap.forces", "rpmap.stiffness"),
    ("rpmap.io",),  # stores the mathematics' results (labels the areas while writing)
    ("rpmap.control",),  # reads maps through rpmap.io (the scheduler)
    ("rpmap.jobs", "rpmap.kernels", "rpmap.design"),  # kernels: the warm-up list of every numba kernel
    ("rpmap.plotting",),
    ("rpmap.cli", "rpmap.__main__"),
    ("rpmap",),  # the front door re-exports from every layer
)  # fmt: skip

#: Third-party packages only one part of rpmap may import.
ONLY_IN = {"click": "rpmap.cli", "h5py": "rpmap.io", "matplotlib": "rpmap.plotting"}

#: Modules that may be imported inside a function body (their import is slow or optional): the
#: numba kernels, matplotlib, the solvers and scipy's heavy parts, the executors. The CLI
#: may import any rpmap module in the command that uses it (``rpmap --help`` loads no kernels).
LAZY = (
    "rpmap.areas_kernels", "rpmap.kinematics._kernels", "rpmap.kinematics.compiled",
    "rpmap.feasibility._kernels", "rpmap.control._kernels",
    "matplotlib", "scipy", "qpsolvers", "piqp", "osqp", "clarabel", "highspy", "daqp",
    "joblib", "threadpoolctl", "tqdm", "dask", "xarray", "numba", "optuna",
    "ctypes",  # glibc's malloc_trim, Linux only (rpmap.io.areas)
    "multiprocessing", "concurrent.futures",  # rpmap.kernels: compiling in parallel processes
)  # fmt: skip


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def _imports(name: str) -> list[tuple[str, bool]]:
    """(imported module, inside a function) for every import statement of module ``name``."""
    path = MODULES[name]
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    in_function: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            in_function.update(id(sub) for sub in ast.walk(node) if sub is not node)
    found = []
    for node in ast.walk(tree):
        inside = id(node) in in_function
        if isinstance(node, ast.Import):
            found += [(alias.name, inside) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            for alias in node.names:  # `from pkg import submodule` imports the submodule
                sub = f"{base}.{alias.name}"
                found.append((sub if sub in MODULES else base, inside))
    return found


GRAPH: dict[str, set[str]] = defaultdict(set)
for _name in MODULES:
    for _target, _ in _imports(_name):
        if _target in MODULES and _target != _name:
            GRAPH[_name].add(_target)


def _layer(name: str) -> int:
    prefixes = sorted(
        ((len(p), i, p) for i, layer in enumerate(LAYERS) for p in layer), reverse=True
    )
    for _, i, prefix in prefixes:
        if _under(name, prefix):
            return i
    raise AssertionError(f"{name} belongs to no layer: add it to LAYERS")


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` (as a path that ends where it starts), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_parser_sees_imports_at_every_level():
    imports = dict(_imports("rpmap.jobs.runner"))
    assert imports.get("joblib") is True  # inside run_chunks
    assert imports.get("rpmap.errors") is False  # at the top
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle_among_modules():
    assert _cycle(GRAPH) is None, " -> ".join(_cycle(GRAPH) or [])


def test_no_import_cycle_among_packages():
    def package(name: str) -> str:
        return ".".join(name.split(".")[:2])

    packages: dict[str, set[str]] = defaultdict(set)
    for a, targets in GRAPH.items():
        packages[package(a)].update(package(b) for b in targets if package(b) != package(a))
    packages.pop("rpmap", None)  # the front door imports every package by design
    for targets in packages.values():
        targets.discard("rpmap")
    assert _cycle(packages) is None, " -> ".join(_cycle(packages) or [])


def test_every_import_goes_to_the_same_or_a_lower_layer():
    upward = [
        f"{a} (layer {_layer(a)}) imports {b} (layer {_layer(b)})"
        for a, targets in sorted(GRAPH.items())
        for b in sorted(targets)
        if _layer(b) > _layer(a)
    ]
    assert upward == []


@pytest.mark.parametrize("package", sorted(ONLY_IN))
def test_heavy_third_party_package_stays_in_its_place(package):
    owner = ONLY_IN[package]
    outside = sorted(
        name
        for name in MODULES
        if not _under(name, owner) and any(_under(target, package) for target, _ in _imports(name))
    )
    assert outside == [], f"only {owner} may import {package}"


def test_imports_in_function_bodies_are_declared_lazy_modules():
    hidden = sorted(
        f"{name} imports {target} in a function"
        for name in MODULES
        for target, inside in _imports(name)
        if inside
        and not any(_under(target, lazy) for lazy in LAZY)
        and not (_under(name, "rpmap.cli") and _under(target, "rpmap"))
        # the entry point installs the SIGINT handling before it imports the CLI
        and not (name == "rpmap.__main__" and _under(target, "rpmap.cli"))
        and not (_under(name, "rpmap.cli") and _under(target, "click"))
        # rpmap.kernels compiles kernels on demand: importing it must not load them
        and not (_under(name, "rpmap.kernels") and _under(target, "rpmap"))
    )
    assert hidden == []


def test_no_cli_module_is_over_300_lines():
    long = {
        name: n
        for name, path in MODULES.items()
        if _under(name, "rpmap.cli") and (n := len(path.read_text().splitlines())) > 300
    }
    assert not long, f"the CLI stays thin (library logic belongs below it): {long}"


def test_no_leg_kind_branch_outside_the_leg_modules_and_kernels():
    """A new leg kind is one file: nobody else compares against a kind's name or kernel code."""
    from rpmap.robot.legs import LEG_KINDS

    names = set(LEG_KINDS)
    allowed = ("rpmap.robot.legs", "rpmap.kinematics._kernels")
    found = []
    for name, path in MODULES.items():
        if any(_under(name, a) for a in allowed):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.Compare):
                continue
            operands = [node.left, *node.comparators]
            texts = {o.value for o in operands if isinstance(o, ast.Constant)}
            kind_side = any(
                (isinstance(o, ast.Name) and o.id in ("leg_kind", "kind_code", "kernel_code"))
                or (isinstance(o, ast.Attribute) and o.attr in ("kind", "kernel_code"))
                for o in operands
            )
            if texts & names or (kind_side and any(isinstance(t, int) for t in texts)):
                found.append(f"{name}:{node.lineno}")
    assert not found, f"leg-kind branches outside rpmap/robot/legs: {found}"
