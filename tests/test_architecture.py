"""The house: data flows one way through named layers, one package per job.

The import graph is read from the source with :mod:`ast`, every import
counted (inside functions too): a lazy import is still a dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "susopt"

LAYERS = ["susopt.errors", "susopt.version", "susopt.output", "susopt.models", "susopt.excitation",
          "susopt.metrics", "susopt.sim", "susopt.kernels", "susopt.analysis", "susopt.config",
          "susopt.controllers", "susopt.jobs", "susopt.cli", "susopt"]
"""Layers from the bottom up (docs/architecture.md): a module imports only its own layer and
the layers below it; a job (``susopt.jobs.<name>``) only its own package and the layers below."""

JOBS = ("simulate", "validate", "frequency", "tune", "sweep", "control", "identify", "export")


def modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(ROOT).with_suffix("")
        out[".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)] = path
    return out


MODULES = modules()


def resolve(name: str) -> str | None:
    """The module ``name`` (a module, or an attribute of one) refers to."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def imports(module: str) -> list[tuple[str, str, int]]:
    """(imported module, imported name or "", line) for every import of ``module``."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if not base.startswith("susopt"):
                continue
            for alias in node.names:
                target = resolve(f"{base}.{alias.name}")
                if target == f"{base}.{alias.name}":  # a submodule
                    found.append((target, "", node.lineno))
                else:
                    found.append((resolve(base), alias.name, node.lineno))
        elif isinstance(node, ast.Import):
            found += [(resolve(a.name), "", node.lineno) for a in node.names if a.name.startswith("susopt")]
    return [f for f in found if f[0] and f[0] != module]


def layer(module: str) -> int:
    """Index of the module's layer in :data:`LAYERS` (the package root only for ``susopt`` itself)."""
    return max(i for i, name in enumerate(LAYERS)
               if module == name or (name != "susopt" and module.startswith(name + ".")))


def job(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[1] == "jobs" else None


def test_every_module_is_in_a_layer_and_every_job_has_its_package():
    for module in MODULES:
        assert module == "susopt" or layer(module) < LAYERS.index("susopt"), module
    assert sorted(p.name for p in (PACKAGE / "jobs").iterdir() if p.is_dir() and p.name != "__pycache__") \
        == sorted(JOBS)
    for name in JOBS:
        files = {p.stem for p in (PACKAGE / "jobs" / name).glob("*.py")}
        assert {"__init__", "run", "result"} <= files, name


def test_no_import_circle_at_any_level():
    """No circle through any imports, function-level ones included."""
    graph = {m: {t for t, _, _ in imports(m)} for m in MODULES}
    # a package's __init__ re-exporting its own modules is not a dependency of theirs
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if nxt.startswith(node + ".") and MODULES[node].name == "__init__.py":
                continue
            if state.get(nxt) == 1:
                raise AssertionError("import circle: " + " -> ".join(stack + [node, nxt]))
            if nxt not in state:
                visit(nxt, stack + [node])
        state[node] = 2
    for node in sorted(graph):
        if node not in state:
            visit(node, [])


def test_imports_go_down_the_layers_only():
    problems = []
    for module in MODULES:
        for target, _, line in imports(module):
            if layer(target) > layer(module) and not (module == "susopt" or target.startswith(module + ".")):
                problems.append(f"{module}:{line} imports {target} (a layer above)")
            if job(target) and job(module) and job(module) != job(target):
                problems.append(f"{module}:{line} imports another job's {target}")
    assert not problems, "\n".join(problems)


def test_no_module_imports_another_modules_private_name():
    problems = [f"{module}:{line} imports {name} from {target}" for module in MODULES
                for target, name, line in imports(module) if name.startswith("_") and name != "__version__"]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_the_library_never_prints(module):
    """Only the CLI prints; the library returns values, raises errors and warns."""
    if module == "susopt.cli":
        return
    tree = ast.parse(MODULES[module].read_text())
    prints = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "print"]
    assert not prints, f"{module} prints at lines {prints}"


def test_functions_are_short():
    long = [f"{m}.{n.name} ({n.end_lineno - n.lineno + 1} lines)" for m, path in MODULES.items()
            for n in ast.walk(ast.parse(path.read_text()))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno >= 80]
    assert not long, long


def test_public_class_names_are_unique():
    seen: dict[str, str] = {}
    clashes = []
    for module, path in MODULES.items():
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                if node.name in seen:
                    clashes.append(f"{node.name}: {seen[node.name]} and {module}")
                seen[node.name] = module
    assert not clashes, clashes
