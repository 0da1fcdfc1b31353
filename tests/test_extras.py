"""Optional parts are extras: the core install (no `[sweep]`) reproduces the paper, and the
sweep commands without the extra are a `MissingExtraError` naming it.

The missing extra is simulated in a child process by an import hook that refuses Dask,
distributed, pyarrow and pandas (as if they were not installed)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import textwrap
from importlib import metadata
from pathlib import Path

import pytest

import amsip_pin as ap
from amsip_pin.apps.extras import EXTRAS, require_extra

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

REPO = Path(__file__).resolve().parent.parent
PACKAGE = REPO / "amsip_pin"
SWEEP_MODULES = EXTRAS["sweep"]
#: The only places that may import the sweep extra's packages (inside functions for
#: the benchmarks, bench-scenes and bench-mbm, whose modules the core's command line imports).
SWEEP_USERS = (
    "amsip_pin/apps/sweeps/",
    "amsip_pin/apps/studies/scenes.py",
    "amsip_pin/apps/studies/scenes_report.py",
    "amsip_pin/apps/studies/_bench.py",
)

BLOCKER = textwrap.dedent(f"""
    import sys

    class _NotInstalled:
        blocked = {SWEEP_MODULES!r}

        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in self.blocked:
                raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
            return None

    sys.meta_path.insert(0, _NotInstalled())
""")


def _child(code: str, tmp_path: Path, timeout_s: float = 300) -> subprocess.CompletedProcess:
    """Run `code` after the blocker in a fresh interpreter (cwd tmp_path, this checkout)."""
    env_code = f"import sys\nsys.path.insert(0, {str(REPO)!r})\n" + BLOCKER + textwrap.dedent(code)
    return subprocess.run(
        [sys.executable, "-c", env_code],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def _imported_modules(path: Path) -> list[tuple[str, bool]]:
    """(top-level module, at module level?) of every import in `path`, functions included."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name.split(".")[0], id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.append((node.module.split(".")[0], id(node) in top))
    return out


def test_only_the_sweep_engine_and_bench_scenes_import_the_sweep_extra():
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(REPO).as_posix()
        for module, at_top in _imported_modules(path):
            if module not in SWEEP_MODULES:
                continue
            allowed = rel.startswith(SWEEP_USERS[0]) or (
                rel.startswith(SWEEP_USERS[1:]) and not at_top
            )
            if not allowed:
                offenders.append(f"{rel}: {module}")
    assert offenders == []


def test_the_scanner_sees_imports_inside_functions(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import numpy\n\ndef g():\n    from pandas import DataFrame\n")
    assert _imported_modules(f) == [("numpy", True), ("pandas", False)]


def test_the_core_dependencies_leave_out_the_sweep_extra_and_test_installs_it():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]

    def names(reqs):
        return {r.split(";")[0].split(">")[0].split("[")[0].strip() for r in reqs}

    core = names(project["dependencies"])
    extras = {k: names(v) for k, v in project["optional-dependencies"].items()}
    assert {"pin", "example-robot-data", "yourdfpy", "numpy", "meshcat", "matplotlib"} <= core
    assert {"numba", "scipy", "proxsuite"} <= core
    assert not core & {"dask", "pyarrow", "pandas"}
    assert extras["sweep"] == {"dask", "pyarrow", "pandas"}
    assert extras["sweep"] | extras["pink"] | extras["mink"] <= extras["test"]


def test_the_lint_tools_are_pinned_once_and_ci_and_test_install_them():
    """ruff and mypy are exact pins in the lint extra only; [test] and .ci/run install it."""
    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    pins = dict(r.split("==") for r in extras["lint"])
    assert set(pins) == {"ruff", "mypy"}
    assert "amsip_pin[lint]" in extras["test"]
    others = [r for k, v in extras.items() if k != "lint" for r in v]
    assert not [r for r in others if r.split("[")[0].split(">")[0].split("=")[0] in pins]
    ci_extras = (REPO / ".ci" / "run").read_text().split("pip install -q -e '.[")[1].split("]")[0]
    assert "lint" in ci_extras.split(",")
    assert {n: metadata.version(n) for n in pins} == pins  # this venv checks what CI checks


def test_the_blocker_blocks(tmp_path):
    res = _child("import pandas\n", tmp_path)
    assert res.returncode == 1 and "No module named 'pandas'" in res.stderr


def test_reproduce_and_simulate_need_no_sweep_extra(tmp_path):
    """The Quick start (`pip install -e .`, then `amsip-pin reproduce`): the CLI, the
    reproduction, the figures and the viewer import, and a run simulates, without Dask,
    pyarrow or pandas."""
    res = _child(
        """
        import json
        import amsip_pin as ap
        from amsip_pin.apps.cli import build_parser
        from amsip_pin.apps.paper import claims, figures  # noqa: F401
        from amsip_pin.apps import viz  # noqa: F401

        args = build_parser().parse_args(["reproduce", "--out", "results", "--jobs", "1"])
        run = ap.simulate(ap.scenario("planar"), controller="multi-preview", duration_s=0.3)
        run.save("run.npz")
        back = ap.load_run("run.npz")
        blocked = [m for m in sys.modules if m.split(".")[0] in _NotInstalled.blocked]
        print(json.dumps({"command": args.command, "steps": len(back.t), "blocked": blocked}))
        """,
        tmp_path,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out == {"command": "reproduce", "steps": 11, "blocked": []}


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_whole_reproduce_command_runs_without_the_sweep_extra(tmp_path):
    res = _child(
        """
        from amsip_pin.apps.cli import main
        sys.exit(main(["reproduce", "--out", "results", "--no-progress"]))
        """,
        tmp_path,
        timeout_s=560,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert (tmp_path / "results" / "summary.md").exists()
    assert "claim 1:" in res.stdout


def test_the_sweep_commands_without_the_extra_name_it(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('[fixed]\nscenario = "planar"\nduration_s = 0.3\n[grid]\nseed = [0, 1]\n')
    res = _child(
        f"""
        import json
        import amsip_pin as ap
        from amsip_pin.apps.cli import main

        out = {{}}
        try:
            ap.sweep({str(spec)!r}, "out", progress=False)
        except ap.MissingExtraError as exc:
            out["ap.sweep"] = [isinstance(exc, ap.SettingError), exc.extra, str(exc)]
        try:
            import amsip_pin.apps.sweeps  # noqa: F401
        except ap.AmsipError as exc:
            out["import"] = type(exc).__name__
        for argv in (["sweep", {str(spec)!r}, "--out", "out", "--no-progress"],
                     ["sweep-report", "out"],
                     ["bench-scenes", "--n", "1", "--out", "bench", "--no-progress"],
                     ["bench-mbm", "--n", "1", "--problems", {str(REPO / "tests/data/mbm")!r},
                      "--out", "bench", "--no-progress"]):
            out[argv[0]] = main(argv)
        print(json.dumps(out))
        """,
        tmp_path,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    is_setting, extra, message = out["ap.sweep"]
    assert is_setting and extra == "sweep"
    assert "pip install amsip_pin[sweep]" in message and "'dask'" in message
    assert out["import"] == "MissingExtraError"
    assert out["sweep"] == out["sweep-report"] == out["bench-scenes"] == out["bench-mbm"] == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 4 and all("pip install amsip_pin[sweep]" in line for line in lines)
    assert lines[0].startswith("amsip-pin sweep: error: the parameter sweeps")
    assert lines[2].startswith("amsip-pin bench-scenes: error: bench-scenes")
    assert lines[3].startswith("amsip-pin bench-mbm: error: bench-mbm")
    assert not (tmp_path / "out").exists() and not (tmp_path / "bench").exists()


def test_require_extra_passes_when_installed_and_names_what_is_missing(monkeypatch):
    require_extra("sweep", "x")  # the test extra installs it
    monkeypatch.setitem(EXTRAS, "sweep", ("pandas", "no_such_module_amsip"))
    with pytest.raises(ap.MissingExtraError, match=r"^y needs .*\[sweep\].*'no_such_module_amsip'"):
        require_extra("sweep", "y")
