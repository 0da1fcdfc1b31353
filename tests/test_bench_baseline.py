"""`amsip-pin bench --baseline REV`: revision resolution, the pairing of the two trees'
measurements and their ratios, the bad-revision error, the clean-up of the export and of
every child process. The fake baseline is HEAD of this checkout, measured with the
children's "probe" request (no kernel), so these tests compile nothing."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.apps import cli
from benchmarks import baseline, suite
from benchmarks.baseline import metric, pair_ratios, resolve_revision

REPO = Path(__file__).resolve().parent.parent


def _is_checkout() -> bool:
    if shutil.which("git") is None:
        return False
    res = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True)
    return res.returncode == 0


needs_git = pytest.mark.skipif(not _is_checkout(), reason="not a git checkout")


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    """The baseline caches in a temporary folder (not the user's)."""
    monkeypatch.setenv("AMSIP_PIN_BASELINE_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


# ----- the ratios ---------------------------------------------------------------------------------


def test_pair_ratios_are_oriented_so_that_above_one_means_b_is_faster():
    rates = pair_ratios([100.0, 200.0, 50.0], [300.0, 200.0, 25.0], higher_is_better=True)
    assert rates.ratios == (3.0, 1.0, 0.5)
    assert (rates.median, rates.low, rates.high) == (1.0, 0.5, 3.0)
    times = pair_ratios([2.0, 4.0], [1.0, 1.0], higher_is_better=False)  # B takes less time
    assert times.ratios == (2.0, 4.0)
    assert times.median == 3.0  # an even count: the mean of the middle two


def test_pair_ratios_pair_by_position_not_by_sorted_value():
    # the medians of A and B are equal, but every pair says B is 2x faster
    a, b = [1.0, 2.0, 4.0], [2.0, 4.0, 8.0]
    assert pair_ratios(a, b).ratios == (2.0, 2.0, 2.0)
    assert pair_ratios(a, b[::-1]).ratios == (8.0, 2.0, 0.5)


@pytest.mark.parametrize(
    "a, b",
    [([1.0], [1.0, 2.0]), ([], []), ([1.0, 0.0], [1.0, 1.0]), ([1.0], [np.nan]), ([-1.0], [1.0])],
)
def test_pair_ratios_reject_bad_samples(a, b):
    with pytest.raises(ap.SettingError, match="paired samples"):
        pair_ratios(a, b)


def test_metric_meets_its_target_by_the_median_ratio():
    row = metric("ga", "ms", [3.0, 3.0, 3.0], [1.0, 1.0, 2.0], False, target_ratio=2.5)
    assert row["ratios"] == [3.0, 3.0, 1.5]
    assert row["median_ratio"] == 3.0 and row["meets"] is True
    assert (row["A_median"], row["B_median"]) == (3.0, 1.0)
    assert "meets" not in metric("x", "rows/s", [1.0], [1.0], True)


# ----- the revision ---------------------------------------------------------------------------


@needs_git
def test_resolve_revision_gives_the_full_commit_sha():
    head = subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert resolve_revision("HEAD") == head
    assert resolve_revision(head[:10]) == head


@needs_git
@pytest.mark.parametrize("rev", ["no-such-revision-xyz", "-h", "", "HEAD^{tree}"])
def test_a_bad_revision_is_a_setting_error_naming_it(rev):
    with pytest.raises(ap.SettingError, match="baseline") as info:
        resolve_revision(rev)
    assert repr(rev) in str(info.value)


@needs_git
def test_bench_with_a_bad_revision_fails_before_any_work(cache, capfd):
    rc = cli.main(["bench", "--baseline", "no-such-revision-xyz", "--only", "baseline_amsip"])
    assert rc == 2  # the child `python -m benchmarks`'s exit code
    err = capfd.readouterr().err
    assert "amsip-pin bench: error: invalid baseline='no-such-revision-xyz'" in err
    assert not cache.exists() or not any(cache.iterdir())


def test_paired_benchmarks_need_a_baseline():
    with pytest.raises(SystemExit):
        suite.main(["--only", "baseline_ga"])


def test_a_checkout_is_needed(tmp_path):
    with pytest.raises(ap.SettingError, match="git checkout"):
        baseline.git_root(tmp_path)


# ----- a session: export, served children, pairing, clean-up ------------------------------------


@needs_git
def test_bench_baseline_head_pairs_a_b_and_cleans_up(cache, tmp_path, monkeypatch):
    seen: dict = {}

    def probe_bench(s: baseline.Session) -> dict:
        (pairs,) = s.paired([{"kind": "probe"}])
        seen["log"], seen["roots"] = list(s.log), (s.a.root, s.b.root)
        seen["pids"] = [pid for a, b in pairs for pid in (a["pid"], b["pid"])]
        seen["files"] = [(a["amsip_pin"], b["amsip_pin"]) for a, b in pairs]
        return {**baseline.session_meta(s), "pairs_seen": len(pairs)}

    monkeypatch.setitem(baseline.BASELINE_BENCHMARKS, "baseline_test_probe", probe_bench)
    out = tmp_path / "bench.json"
    args = ["--baseline", "HEAD", "--quick", "--pairs", "3", "--only", "baseline_test_probe"]
    assert suite.main([*args, "--json", str(out)]) == 0
    # 3 pairs, each of a warm-up request and the measured one, A (the baseline) then B
    assert seen["log"] == [("A", "probe"), ("B", "probe")] * 6
    export, this = seen["roots"]
    assert this == baseline.THIS_ROOT
    for file_a, file_b in seen["files"]:
        assert Path(file_a).is_relative_to(export) and Path(file_b).is_relative_to(this)
    result = json.loads(out.read_text())
    head = resolve_revision("HEAD")
    assert result["_meta"]["baseline_sha"] == head
    assert result["baseline_test_probe"]["pairs_seen"] == 3
    assert result["baseline_test_probe"]["baseline_sha"] == head
    assert not export.exists()  # the export is removed
    assert len(set(seen["pids"])) == 6  # each pair's own children
    assert not any(_alive(pid) for pid in seen["pids"])  # all stopped
    assert (cache / head / "numba").parent.is_dir()  # the baseline's cache stays


@needs_git
def test_a_failing_request_is_a_child_error_and_the_child_is_stopped(cache):
    with baseline.baseline_session("HEAD", quick=True, pairs=1) as s:
        with pytest.raises(baseline.ChildError, match="KeyError"):
            s.ask(s.b, {"kind": "no-such-kind"})
        assert s.ask(s.b, {"kind": "probe"})["amsip_pin"].startswith(str(s.b.root))
        pid = s.workers[("B", 1)].proc.pid
    assert not _alive(pid)


@needs_git
def test_two_sessions_of_one_revision_do_not_share_the_export(cache):
    with (
        baseline.baseline_session("HEAD", quick=True) as s1,
        baseline.baseline_session("HEAD", quick=True) as s2,
    ):
        assert s1.a.root != s2.a.root and s1.a.numba_cache != s2.a.numba_cache
        assert s2.notes and not s1.notes
        assert (s1.a.root / "amsip_pin" / "__init__.py").is_file()
        assert (s2.a.root / "amsip_pin" / "__init__.py").is_file()
    assert not s1.a.root.exists() and not s2.a.root.exists()


@pytest.mark.slow
@needs_git
def test_an_evaluator_pair_against_head_measures_both_trees(cache):
    """The real measurement path: HEAD's kernels compile in a cold cache (slow)."""
    spec = {"kind": "evaluator", "P": 64, "parallel": False, "repeats": 3, "min_time": 0.01}
    with baseline.baseline_session("HEAD", quick=True, pairs=1) as s:
        (pairs,) = s.paired([spec])
    ((a, b),) = pairs
    assert a["rows_per_s"] > 0 and b["rows_per_s"] > 0


def test_the_suite_runs_its_families_in_order_and_reports_each_once():
    """`amsip-pin bench` runs the benchmarks family by family (evaluation, control, safety,
    sweeps, viewer) in the order they are defined; each printer of `report` is a benchmark's."""
    from benchmarks import control, evaluation, report, safety, sweeps, viewer

    families = (evaluation, control, safety, sweeps, viewer)
    by_family = [
        name
        for fam in families
        for name, fn in suite.BENCHMARKS.items()
        if fn.__module__ == fam.__name__
    ]
    assert by_family == list(suite.BENCHMARKS)
    assert by_family[:3] == ["amsip_throughput", "public_api", "compile_time"]
    assert set(report.REPORTERS) <= set(suite.BENCHMARKS) | set(baseline.BASELINE_BENCHMARKS)
