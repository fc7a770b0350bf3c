"""The layering of docs/architecture.md, drawn from the imports themselves:
every import in the package (module level or inside a function) points to
the same layer or one above it in the drawing, and no modules import each
other in a circle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "lindelta"

#: the layers of docs/architecture.md, top (0) to bottom; a module may import
#: from its own layer and the layers above it
LAYERS = [
    {"errors", "_util", "_jit", "_ffi", "status", "io", "plugins", "_lazy"},
    {"params"},
    {"_kernels", "kinematics", "dynamics", "geometry", "regressor"},
    {"schema"},
    {"controllers", "trajectories", "sensor", "motion"},
    {"plants"},
    {"simulation"},
    {"config", "experiments", "sweep", "sizing"},
]
#: anything not named above (analyses, viz, calibration, ...) sits here,
#: above only the CLI
ANALYSES = len(LAYERS)
TOP = {"cli", "__main__"}


def layer(mod: str) -> int:
    head = mod.split(".")[1] if mod.startswith("lindelta.") else mod
    if head in TOP:
        return ANALYSES + 1
    for i, names in enumerate(LAYERS):
        if head in names:
            return i
    return ANALYSES


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set:
    """Modules of lindelta imported anywhere in the file (resolved)."""
    mod = module_name(path)
    pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("lindelta")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.startswith("lindelta"):
                target = node.module
            else:
                continue
            for a in node.names:  # "from . import status" imports a module
                cand = f"{target}.{a.name}"
                if (SRC.parent / cand.replace(".", "/")).with_suffix(".py").exists() or \
                        (SRC.parent / cand.replace(".", "/")).is_dir():
                    out.add(cand)
                elif not (target == "lindelta" and a.name == "__version__"):
                    out.add(target)  # (the version string is no dependency on the stack)
    return out


def graph() -> dict:
    g = {}
    for path in sorted(SRC.rglob("*.py")):
        g[module_name(path)] = imports_of(path)
    return g


def test_nothing_imports_down_the_stack():
    bad = []
    for mod, deps in graph().items():
        if mod == "lindelta":  # the package's re-exports
            continue
        for dep in deps:
            if dep == "lindelta" and layer(mod) <= ANALYSES:
                bad.append(f"{mod} imports the top-level package")
            elif dep != "lindelta" and layer(dep) > layer(mod):
                bad.append(f"{mod} (layer {layer(mod)}) imports {dep} (layer {layer(dep)})")
    assert not bad, "\n".join(sorted(bad))


def test_no_import_circles():
    g = graph()
    # only edges between different top-level concepts count for circles
    # inside a package (plants.base <- plants.rigid_rod) the package's
    # __init__ re-exporting its modules is not a circle of concepts
    def node(m):
        parts = m.split(".")
        return ".".join(parts[:2]) if len(parts) > 1 else m

    edges = {}
    for mod, deps in g.items():
        if mod == "lindelta":
            continue
        for d in deps:
            a, b = node(mod), node(d)
            if a != b and b != "lindelta":
                edges.setdefault(a, set()).add(b)
    assert not _cycles(edges), _cycles(edges)


def _cycles(edges: dict) -> list:
    """The circles of a directed graph {node: successors} met by a depth-first
    walk (each as its path, first node repeated at the end)."""
    seen, stack, cycles = set(), [], []

    def visit(n):
        if n in stack:
            cycles.append(stack[stack.index(n):] + [n])
            return
        if n in seen:
            return
        seen.add(n)
        stack.append(n)
        for m in sorted(edges.get(n, ())):
            if m in edges:
                visit(m)
        stack.pop()

    for n in sorted(edges):
        visit(n)
    return cycles


@pytest.mark.parametrize("mod,expected", [("lindelta.plants.mujoco", 5),
                                          ("lindelta.simulation", 6),
                                          ("lindelta.controllers.ctc", 4),
                                          ("lindelta.cli", ANALYSES + 1)])
def test_the_layer_map_is_the_drawing(mod, expected):
    assert layer(mod) == expected


def test_no_import_circles_between_modules_even_inside_a_package():
    """The same, module by module (a package is its ``__init__``): e.g.
    plants.base and plants.mujoco import each other in neither direction."""
    g = graph()
    assert not _cycles(g), _cycles(g)
