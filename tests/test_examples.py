"""The tutorial scripts of examples/ run (quickly) from the repository root and print what
they teach; every example has a one-line docstring and its code under a main guard."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((REPO / "examples").glob("*.py"))

#: tutorial -> (fast flags, text its output must contain)
TUTORIALS = {
    "tutorial_01_amsi_two_arms.py": (["--samples", "50"], "UF_ROBOT over 50 configurations"),
    "tutorial_02_live_view.py": (["--duration-s", "0.3", "--seconds", "0"], "11 steps"),
    "tutorial_03_custom_scenario.py": (["--duration-s", "0.6"], "registered: 'wall'"),
    "tutorial_04_settings_and_run_files.py": (["--duration-s", "0.3"], "rerun identical: True"),
    "tutorial_05_your_own_loop.py": (
        ["--duration-s", "0.6", "--out", "{tmp}/t5.png"],
        "predictive + GA + safety",
    ),
    "tutorial_06_mujoco.py": (["--duration-s", "6.0", "--view"], "0 with the safety layer"),
    "tutorial_07_pose.py": (
        ["--duration-s", "0.6", "--out", "{tmp}/t6.png"],
        "pose + multi-preview: orientation error",
    ),
}


def test_every_tutorial_is_listed():
    assert {p.name for p in EXAMPLES if p.name.startswith("tutorial")} == set(TUTORIALS)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_examples_have_a_docstring_and_a_main_guard(path):
    tree = ast.parse(path.read_text())
    doc = ast.get_docstring(tree)
    assert doc and "\n" not in doc.strip()
    guards = [n for n in tree.body if isinstance(n, ast.If) and "__main__" in ast.unparse(n.test)]
    assert len(guards) == 1
    assert all(isinstance(n, ast.Import | ast.ImportFrom | ast.Expr | ast.If) for n in tree.body)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(TUTORIALS))
def test_tutorial_runs(name, tmp_path):
    flags, needle = TUTORIALS[name]
    flags = [f.format(tmp=tmp_path) for f in flags]
    out = subprocess.run(
        [sys.executable, str(REPO / "examples" / name), *flags],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert out.returncode == 0, out.stderr
    assert needle in out.stdout
