"""The command line: help, errors as clear messages with exit code 2, set-up consistency."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from amsip_pin.apps.cli import main

REPO = Path(__file__).resolve().parent.parent


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for command in ("reproduce", "figure", "simulate", "view", "bench", "problems"):
        assert command in out


def test_console_script_is_installed():
    exe = Path(sys.executable).with_name("amsip-pin")
    res = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and "reproduce" in res.stdout


def test_unknown_figure_is_a_clear_error(capsys, tmp_path):
    assert main(["figure", "5", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "figure" in err and "22" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "flag, value, name",
    [
        ("--h-s", "0", "h_s"),
        ("--preview-s", "-1", "preview_s"),
        ("--order", "3", "order"),
        ("--controller", "pid", "controller"),
        ("--scenario", "zigzag", "scenario"),
        ("--noise-std", "-0.1", "noise_std"),
        ("--duration-s", "0", "duration_s"),
    ],
)
def test_simulate_bad_settings(capsys, flag, value, name):
    assert main(["simulate", flag, value]) == 2
    err = capsys.readouterr().err
    assert name in err and "allowed" in err


def test_simulate_to_missing_folder_fails_before_running(capsys, tmp_path):
    target = tmp_path / "no" / "run.npz"
    assert main(["simulate", "--controller", "none", "--out", str(target)]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not target.parent.exists()


def test_simulate_writes_a_run(capsys, tmp_path):
    target = tmp_path / "run.npz"
    assert (
        main(["simulate", "--controller", "none", "--duration-s", "1.0", "--out", str(target)]) == 0
    )
    assert target.is_file() and "RMS hand error" in capsys.readouterr().out


def test_demo_prints_indices(capsys):
    assert main(["demo"]) == 0
    assert "AMSIP" in capsys.readouterr().out


def test_ci_runs_the_readme_test_command():
    readme = (REPO / "README.md").read_text()
    quick = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```(?:bash|sh)?\n(.*?)```", quick, flags=re.S)
    commands = [
        c.strip()
        for block in commands
        for c in block.strip().splitlines()
        if c.strip() and not c.strip().startswith("#")
    ]
    assert len(commands) == 2, commands
    assert "reproduce" in commands[0] and "pytest" in commands[1]
    assert commands[1] in (REPO / ".ci" / "run").read_text()


def test_reproduce_into_a_file_is_a_clear_error(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["reproduce", "--out", str(blocker / "results"), "--no-progress"]) == 2
    assert "cannot create the output folder" in capsys.readouterr().err
    assert main(["figure", "6", "--out", str(blocker / "r")]) == 2


def test_simulate_defaults_run_every_controller(capsys):
    for controller in ("none", "multi-preview", "predictive", "gradient"):
        assert main(["simulate", "--controller", controller, "--duration-s", "0.3"]) == 0
    assert (
        main(["simulate", "--controller", "predictive", "--K-v", "5", "--duration-s", "0.3"]) == 2
    )
    assert "K_v" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["simulate", "--controller", "none", "--html", "/nonexistent/x.html"], "does not exist"),
        (["simulate", "--controller", "none", "--view", "--seconds", "-1"], "seconds"),
        (["bench", "--json", "/nonexistent/b.json"], "does not exist"),
        (["reproduce", "--jobs", "0"], "jobs"),
        (["simulate", "--seed", "-1"], "seed"),
    ],
)
def test_bad_outputs_and_numbers_fail_before_any_work(capsys, argv, needle):
    assert main(argv) == 2
    assert needle in capsys.readouterr().err


def test_bench_from_a_wheel_install_says_to_run_from_a_clone(tmp_path):
    """A copy of the package without the clone around it (what a wheel installs): `bench` is
    a `NotACloneError`, exit code 2, before any work."""
    import shutil

    site = tmp_path / "site"
    shutil.copytree(REPO / "amsip_pin", site / "amsip_pin",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    res = subprocess.run(
        [sys.executable, "-m", "amsip_pin.apps.cli", "bench", "--quick"],
        cwd=site, env={**env, "PYTHONPATH": str(site)}, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("amsip-pin bench: error: amsip-pin bench runs the benchmark")
    assert "clone the repository" in res.stderr and "python -m benchmarks" in res.stderr
    assert str(site / "benchmarks") in res.stderr


def test_bench_runs_the_clones_harness_with_its_flags(capfd):
    """From a clone, `bench` is `python -m benchmarks` in a child: its flags pass through
    (an unknown benchmark is the harness's own usage error, exit code 2)."""
    assert main(["bench", "--quick", "--only", "no_such_benchmark"]) == 2
    err = capfd.readouterr().err
    assert "usage: amsip-pin bench" in err and "invalid choice: 'no_such_benchmark'" in err
