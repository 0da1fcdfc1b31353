"""The package layout: no import cycles (module or function level), every module imports alone,
and `from amsip_pin import *` gives exactly `__all__`."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "amsip_pin"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(name: str, path: Path) -> set[str]:
    """Package modules `name` imports anywhere in its code (functions included)."""
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                root = ".".join(base[: len(base) - node.level + 1])
                mod = f"{root}.{node.module}" if node.module else root
            else:
                mod = node.module or ""
            targets = [
                f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod for a in node.names
            ]
        else:
            continue
        out |= {t for t in targets if t in MODULES and t != name}
    return out


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(u: str) -> list[str] | None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                return stack[stack.index(v) :] + [v]
            if v not in state and (found := visit(v)):
                return found
        state[u] = 2
        stack.pop()
        return None

    for u in sorted(graph):
        if u not in state and (found := visit(u)):
            return found
    return None


def test_no_import_cycles_at_module_or_function_level():
    graph = {name: _imports(name, path) for name, path in MODULES.items()}
    # a package's __init__ re-exporting its modules is not a cycle with them
    for name, deps in graph.items():
        deps -= {d for d in deps if name.startswith(d + ".") and MODULES[d].name == "__init__.py"}
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def test_the_scanner_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(n for n in MODULES if n != "amsip_pin"))
def test_every_module_imports_alone(name):
    if name == "amsip_pin.__main__":
        pytest.skip("runs the CLI")
    subprocess.run([sys.executable, "-c", f"import {name}"], check=True, timeout=120)


def test_star_import_is_all():
    ns: dict = {}
    exec("from amsip_pin import *", ns)
    import amsip_pin

    assert set(ns) - {"__builtins__"} == set(amsip_pin.__all__)


#: The library's layers, top-down: a module may import its own layer and the ones below it.
LAYERS = (
    ("amsip_pin.sim",),
    ("amsip_pin.control",),
    ("amsip_pin.problems",),
    ("amsip_pin.scenarios",),
    ("amsip_pin.planning", "amsip_pin.estimation"),
    ("amsip_pin.avoidance",),
    ("amsip_pin.kinematics",),
    ("amsip_pin._kernel",),
    (
        "amsip_pin.results",
        "amsip_pin._checks",
        "amsip_pin._registry",
        "amsip_pin.exceptions",
        "amsip_pin._version",
    ),
)


def _layer(name: str) -> int | None:
    for i, group in enumerate(LAYERS):
        if any(name == g or name.startswith(g + ".") for g in group):
            return i
    return None


def test_the_library_never_imports_the_applications():
    """No library module imports `amsip_pin.apps`, not even inside a function. The package's
    facade (`amsip_pin/__init__.py`) is the one exception: `ap.sweep` imports the sweep
    engine when called."""
    offenders = {
        name: sorted(d for d in _imports(name, path) if d.startswith("amsip_pin.apps"))
        for name, path in MODULES.items()
        if not name.startswith("amsip_pin.apps") and name != "amsip_pin"
    }
    assert {k: v for k, v in offenders.items() if v} == {}


def test_every_library_module_sits_in_a_layer_and_imports_downwards():
    library = [n for n in MODULES if n != "amsip_pin" and not n.startswith("amsip_pin.apps")]
    assert [n for n in library if _layer(n) is None] == []
    upward = [
        f"{name} -> {dep}"
        for name in library
        for dep in _imports(name, MODULES[name])
        if dep in library and _layer(dep) < _layer(name)
    ]
    assert upward == []


def test_the_layer_check_catches_an_upward_import():
    assert _layer("amsip_pin.kinematics.robot") > _layer("amsip_pin.sim.loop")


#: The benchmark harness: the clone's top-level folder, not in the wheel.
HARNESS = "benchmarks"


def _harness_imports(path: Path) -> list[str]:
    """Imports of the harness in `path`, functions included: `import benchmarks...`,
    `from benchmarks... import`, and `importlib.import_module` / `__import__` /
    `runpy.run_module` of a name in it."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names = [node.module or ""]
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "attr", getattr(node.func, "id", None))
            in ("import_module", "__import__", "run_module")
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            names = [node.args[0].value]
        else:
            continue
        found += [n for n in names if n.split(".")[0] == HARNESS]
    return found


def test_the_package_never_imports_the_benchmark_harness():
    """Nothing in amsip_pin imports `benchmarks/` (a wheel has none), not even inside a
    function: `amsip-pin bench` runs it as `python -m benchmarks` in a child process."""
    offenders = {name: _harness_imports(path) for name, path in MODULES.items()}
    assert {k: v for k, v in offenders.items() if v} == {}


def test_the_harness_scanner_finds_every_kind_of_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text(
        "import benchmarks.suite\nimport numpy\n\ndef g():\n    from benchmarks import suite\n"
        "    import importlib\n    importlib.import_module('benchmarks.registry')\n"
        "    __import__('benchmarks')\n    from benchmarks_other import x\n"
    )
    assert sorted(_harness_imports(f)) == [
        "benchmarks", "benchmarks", "benchmarks.registry", "benchmarks.suite"
    ]  # fmt: skip


def test_the_harness_is_outside_the_package_and_imports_only_the_package():
    """`benchmarks/` sits beside `amsip_pin/` (so setuptools' `include = ["amsip_pin*"]`
    leaves it out of the wheel) and imports no other first-party code (tests, docs)."""
    harness = PACKAGE.parent / HARNESS
    assert (harness / "__main__.py").is_file() and not (PACKAGE / "apps" / "benchmarks").exists()
    for path in sorted(harness.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and not node.level and node.module:
                assert node.module.split(".")[0] not in ("tests", "docs", "conftest"), path
