"""`amsip-pin problems list | show | check | fetch` on the vendored problems (tests/data/mbm),
never downloading."""

from __future__ import annotations

from pathlib import Path

import pytest

from amsip_pin.apps.cli import main

DATA = Path(__file__).resolve().parent / "data" / "mbm"


@pytest.fixture(autouse=True)
def no_fetch(monkeypatch, tmp_path):
    """An empty cache, and a fetch is an error."""
    from amsip_pin.problems import fetch

    monkeypatch.setenv(fetch.CACHE_ENV, str(tmp_path / "empty-cache"))

    def refuse(*args, **kwargs):
        raise AssertionError("a test tried to fetch")

    monkeypatch.setattr(fetch, "find_file", refuse)


def test_cli_list_show_check(capsys):
    assert main(["problems", "list", "--problems", str(DATA)]) == 0
    out = capsys.readouterr().out
    assert "panda: 7 families x 100 problems" in out and "cage               2 on disk (1-2)" in out
    assert main(["problems", "show", "cage", "2", "--problems", str(DATA)]) == 0
    out = capsys.readouterr().out
    assert "panda cage/2: 8 primitives, model mbm-panda, status ok" in out and "Cube1" in out
    args = ["problems", "check", "--problems", str(DATA), "--model", "panda", "--hold",
            "panda_finger_joint1=0.04", "panda_finger_joint2=0.04", "--verbose"]  # fmt: skip
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "9 problems" in out and "cage/1: goal_in_collision (start 33.1 mm, goal -11.7 mm" in out
    last = [line for line in out.splitlines() if line.startswith("all")][0].split()
    assert last == ["all", "6", "0", "0", "1", "2"]


def test_cli_errors(capsys, tmp_path):
    assert main(["problems", "show", "cage", "7", "--problems", str(DATA)]) == 2
    assert "a problem number of cage on disk" in capsys.readouterr().err
    assert main(["problems", "list"]) == 0  # nothing cached: says so, fetches nothing
    assert "not fetched" in capsys.readouterr().out
    assert main(["problems", "check", "--offline"]) == 2
    assert "fetching is off" in capsys.readouterr().err
    assert main(["problems", "fetch", "--sdist", str(tmp_path / "nowhere.tar.gz")]) == 2
    assert "sdist file not found" in capsys.readouterr().err
    bad = ["problems", "check", "--problems", str(DATA), "--hold", "panda_finger_joint1"]
    assert main(bad) == 2
    assert "JOINT=VALUE" in capsys.readouterr().err
