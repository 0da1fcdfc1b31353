"""Paired benchmarks against a baseline revision: `amsip-pin bench --baseline REV`.

The package is pure Python, so the baseline needs no environment of its own: REV's
`amsip_pin/` and `urdf/` are exported with `git archive` and every measurement runs in a
child process of the same interpreter, with PYTHONPATH set to the tree measured. Tree A is
the baseline, tree B this one (the folder holding this amsip_pin). Each paired measurement
runs A then B, `pairs` times (A B A B ...), so that both see the same state of a shared,
noisy machine; the ratio of each pair (B faster: ratio > 1) and their median are reported.
All children run `paired_child.py` (copied into a work folder, the same file for both
trees) with NUMBA_NUM_THREADS=1 unless a measurement says otherwise: served children (one
per tree, started afresh for each pair, `Session.paired`) answer short blocks of timing,
and whole processes are timed for the first call and `reproduce`.

numba caches compiled kernels per source folder (its cache path hashes the folder's
absolute path), so the baseline is exported to a fixed path per commit,
`<tmp>/amsip_pin-baseline-<uid>-<sha12>`, removed at the end, and its NUMBA_CACHE_DIR is
`~/.cache/amsip_pin/baseline/<sha>/numba` (`cache_root`): only the first use of a revision
compiles its kernels. A lock in that folder keeps two runs from sharing the export; the
second one exports to a fresh folder and compiles in a cache of its own. Tree B uses the
environment's numba cache. The four most recently used baseline caches are kept.

A benchmark is a function of the `Session`, registered with `@paired_benchmark("name")`
in `BASELINE_BENCHMARKS` (names start with "baseline"); `suite.main` runs them when
`--baseline` is given.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import selectors
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, NamedTuple, cast

import numpy as np

from amsip_pin.exceptions import SettingError

#: The clone that holds this tree's amsip_pin and `benchmarks/` (the repository).
THIS_ROOT = Path(__file__).resolve().parents[1]

#: The children's script (run as a copy, the same for both trees).
CHILD_SCRIPT = Path(__file__).with_name("paired_child.py")

#: The baseline caches kept (the most recently used).
KEEP_CACHES = 4

#: name -> function(session) -> JSON-able dict
BASELINE_BENCHMARKS: dict[str, Callable[[Session], dict]] = {}


def paired_benchmark(name: str) -> Callable:
    """Register a paired benchmark under `name` (which starts with "baseline")."""
    if not name.startswith("baseline"):
        raise SettingError("paired benchmark name", name, "a name starting with 'baseline'")

    def register(fn: Callable[[Session], dict]) -> Callable[[Session], dict]:
        BASELINE_BENCHMARKS[name] = fn
        return fn

    return register


class ChildError(RuntimeError):
    """A child process of a paired benchmark failed (its command and the end of stderr)."""


# ----- pairs of measurements -------------------------------------------------------------------


class PairedRatios(NamedTuple):
    """Per-pair ratios of tree B against tree A (> 1: B is faster) and their spread."""

    ratios: tuple[float, ...]
    median: float
    low: float
    high: float


def pair_ratios(
    a: Sequence[float], b: Sequence[float], higher_is_better: bool = True
) -> PairedRatios:
    """The ratio of each pair (a[i], b[i]) of measurements of trees A and B, oriented so that
    > 1 means B is faster: b / a for rates (`higher_is_better`), a / b for times; their
    median, lowest and highest. `SettingError` for unequal lengths, no pairs, or a value that
    is not a positive finite number."""
    if len(a) != len(b) or len(a) == 0:
        raise SettingError("paired samples", (len(a), len(b)), "two equal, non-zero lengths")
    va, vb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if not (np.all(np.isfinite(va)) and np.all(np.isfinite(vb)) and va.min() > 0 < vb.min()):
        raise SettingError("paired samples", (list(a), list(b)), "positive finite numbers")
    r = vb / va if higher_is_better else va / vb
    return PairedRatios(
        tuple(float(x) for x in r), float(np.median(r)), float(r.min()), float(r.max())
    )


def metric(
    name: str,
    unit: str,
    a: Sequence[float],
    b: Sequence[float],
    higher_is_better: bool,
    target_ratio: float | None = None,
) -> dict[str, Any]:
    """One row of a paired benchmark: both trees' samples, medians, the per-pair ratios
    (`pair_ratios`) and, with a target, whether the median ratio meets it."""
    pr = pair_ratios(a, b, higher_is_better)
    row: dict[str, Any] = {
        "name": name,
        "unit": unit,
        "higher_is_better": higher_is_better,
        "A": [float(x) for x in a],
        "B": [float(x) for x in b],
        "A_median": float(np.median(a)),
        "B_median": float(np.median(b)),
        "ratios": list(pr.ratios),
        "median_ratio": pr.median,
        "min_ratio": pr.low,
        "max_ratio": pr.high,
    }
    if target_ratio is not None:
        row["target_ratio"] = target_ratio
        row["meets"] = pr.median >= target_ratio
    return row


# ----- the trees and their child processes ----------------------------------------------------


@dataclass(frozen=True)
class Tree:
    """A source tree measured by the children: `root` goes first on PYTHONPATH."""

    label: str  # "A" (the baseline) or "B" (this tree)
    root: Path
    rev: str  # the revision as given, or "this tree"
    sha: str | None  # the baseline's commit
    numba_cache: Path | None  # NUMBA_CACHE_DIR of its children (None: the environment's)


@dataclass
class Session:
    """The two trees of a paired run, its work folder, how many pairs to measure, and the
    served children (`Worker`) it started."""

    a: Tree
    b: Tree
    work: Path
    pairs: int  # pairs of blocks of the served children
    runs: int  # pairs of whole processes (first call, reproduce)
    quick: bool
    notes: list[str] = field(default_factory=list)
    warmed: dict[str, float] = field(default_factory=dict)
    #: (label, kind) of every request, in order (what the tests check the pairing with)
    log: list[tuple[str, str]] = field(default_factory=list)
    workers: dict[tuple[str, int], Worker] = field(default_factory=dict)

    def env(self, tree: Tree, threads: int, numba_cache: Path | None = None) -> dict[str, str]:
        """The environment of a child of `tree`: PYTHONPATH = its root only, the numba
        cache (`numba_cache`, else the tree's), NUMBA_NUM_THREADS = `threads`."""
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        env["PYTHONPATH"] = str(tree.root)
        env["NUMBA_NUM_THREADS"] = str(threads)
        cache = numba_cache if numba_cache is not None else tree.numba_cache
        if cache is not None:
            env["NUMBA_CACHE_DIR"] = str(cache)
        return env

    def script(self) -> Path:
        """The children's script, copied into the work folder (the same for both trees)."""
        script = self.work / CHILD_SCRIPT.name
        if not script.exists():
            shutil.copyfile(CHILD_SCRIPT, script)
        return script

    def child(
        self,
        tree: Tree,
        spec: dict,
        threads: int = 1,
        numba_cache: Path | None = None,
        timeout_s: float = 900.0,
    ) -> dict:
        """Run `paired_child.py` once for `spec` in a fresh process of `tree`; its JSON
        result, with "stderr" (the child's standard error) and "wall_s"."""
        cmd = [sys.executable, str(self.script()), json.dumps(spec)]
        self.log.append((tree.label, str(spec["kind"])))
        env = self.env(tree, threads, numba_cache)
        rc, out, err, wall, _ = run_process(cmd, env, self.work, timeout_s)
        if rc != 0 or not out.strip():
            what = f"{spec['kind']} on tree {tree.label} ({tree.rev})"
            raise ChildError(f"{what} failed (exit {rc}): {err.strip()[-800:]}")
        result = check_answer(tree, out.strip().splitlines()[-1])
        result["stderr"], result["wall_s"] = err, wall
        return result

    def worker(self, tree: Tree, threads: int = 1) -> Worker:
        """The served child of `tree` at NUMBA_NUM_THREADS = `threads` (started once)."""
        key = (tree.label, threads)
        if key not in self.workers:
            self.workers[key] = Worker(tree, self.script(), self.env(tree, threads), self.work)
        return self.workers[key]

    def ask(self, tree: Tree, spec: dict, threads: int = 1) -> dict:
        """One request to `tree`'s served child."""
        self.log.append((tree.label, str(spec["kind"])))
        return self.worker(tree, threads).ask(spec)

    def warm(self, tree: Tree) -> None:
        """Fill `tree`'s numba cache with every kernel the measurements call (serial and
        2-thread), once per session, in a process of its own."""
        if tree.label in self.warmed:
            return
        print(f"  warming the numba cache of tree {tree.label} ({tree.rev}) ...", flush=True)
        t0 = time.perf_counter()
        self.child(tree, {"kind": "warm", "parallel": True}, threads=2)
        self.warmed[tree.label] = time.perf_counter() - t0

    def paired(
        self, specs: Sequence[dict], threads: int = 1, pairs: int | None = None
    ) -> list[list[tuple[dict, dict]]]:
        """For each spec, `pairs` (default the session's) pairs of answers (A, B) of the
        served children: pair after pair, spec after spec, A then B.

        Each pair has children of its own, started for it (a process's memory layout, the
        alignment of its arrays, moves a kernel's speed by several per cent for the whole
        life of the process: one child per tree would carry that one draw into every
        pair), and the first request of each spec in each child is a warm-up whose answer
        is dropped."""
        specs = list(specs)
        out: list[list[tuple[dict, dict]]] = [[] for _ in specs]
        for _ in range(pairs or self.pairs):
            self.restart(threads)
            for spec in specs:
                self.ask(self.a, spec, threads)
                self.ask(self.b, spec, threads)
            for j, spec in enumerate(specs):
                out[j].append((self.ask(self.a, spec, threads), self.ask(self.b, spec, threads)))
        return out

    def restart(self, threads: int) -> None:
        """Stop both trees' served children at `threads` (new ones start on the next
        request)."""
        for label in (self.a.label, self.b.label):
            worker = self.workers.pop((label, threads), None)
            if worker is not None:
                worker.close()

    def close(self) -> None:
        """Stop every served child."""
        for w in self.workers.values():
            w.close()
        self.workers.clear()


def check_answer(tree: Tree, line: str) -> dict:
    """A child's JSON answer; `ChildError` if it reports an error or if it ran another
    amsip_pin than `tree`'s."""
    result = json.loads(line)
    if "error" in result:
        raise ChildError(f"tree {tree.label} ({tree.rev}): {result['error'][-1500:]}")
    if not Path(result["amsip_pin"]).resolve().is_relative_to(tree.root.resolve()):
        raise ChildError(
            f"tree {tree.label} imported {result['amsip_pin']}, not the amsip_pin of {tree.root}"
        )
    return result


class Worker:
    """A served `paired_child.py` (`--serve`) of one tree, in its own process group: one
    JSON request per line on its stdin, one answer per line on its stdout."""

    def __init__(self, tree: Tree, script: Path, env: dict[str, str], cwd: Path):
        self.tree = tree
        self.stderr = tempfile.TemporaryFile(mode="w+", dir=cwd)
        self.proc = subprocess.Popen(
            [sys.executable, str(script), "--serve"],
            env=env,
            cwd=cwd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.stderr,
            text=True,
            start_new_session=True,
        )
        self.selector = selectors.DefaultSelector()
        self.selector.register(cast(IO[str], self.proc.stdout), selectors.EVENT_READ)

    def ask(self, spec: dict, timeout_s: float = 900.0) -> dict:
        """Send `spec`, wait for the answer (`ChildError` if the child dies or times out)."""
        stdin, stdout = cast(IO[str], self.proc.stdin), cast(IO[str], self.proc.stdout)
        try:
            stdin.write(json.dumps(spec) + "\n")
            stdin.flush()
        except BrokenPipeError:
            raise ChildError(self._died(spec)) from None
        if not self.selector.select(timeout_s):
            raise ChildError(f"tree {self.tree.label}: {spec['kind']} timed out ({timeout_s} s)")
        line = stdout.readline()
        if not line:
            raise ChildError(self._died(spec))
        return check_answer(self.tree, line)

    def _died(self, spec: dict) -> str:
        self.proc.wait(timeout=10)
        self.stderr.seek(0)
        err = self.stderr.read().strip()[-800:]
        return f"tree {self.tree.label}: the child died during {spec['kind']}: {err}"

    def close(self) -> None:
        """Close its stdin (it exits), then kill its process group and reap it."""
        with contextlib.suppress(OSError):
            cast(IO[str], self.proc.stdin).close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(timeout=10)
        _kill_group(self.proc)
        self.selector.close()
        cast(IO[str], self.proc.stdout).close()
        self.stderr.close()


def run_process(
    cmd: list[str],
    env: dict[str, str],
    cwd: Path,
    timeout_s: float,
    sample: Callable[[int], float] | None = None,
) -> tuple[int, str, str, float, float]:
    """Run `cmd` in a new process group; (exit code, stdout, stderr, wall time [s], the
    largest `sample(pid)` taken every 0.1 s). The group is killed on return, on a
    timeout and on an exception (an interrupt), so no grandchild outlives it."""
    out_f = tempfile.TemporaryFile(mode="w+", dir=cwd)
    err_f = tempfile.TemporaryFile(mode="w+", dir=cwd)
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd, env=env, cwd=cwd, stdout=out_f, stderr=err_f, text=True, start_new_session=True
    )
    peak = 0.0
    try:
        while proc.poll() is None:
            if sample is not None:
                peak = max(peak, sample(proc.pid))
            if time.perf_counter() - t0 > timeout_s:
                raise ChildError(f"{' '.join(cmd[:4])} ... timed out after {timeout_s:.0f} s")
            time.sleep(0.1 if sample is not None else 0.02)
        wall = time.perf_counter() - t0
    finally:
        _kill_group(proc)
    out_f.seek(0)
    err_f.seek(0)
    out, err = out_f.read(), err_f.read()
    out_f.close()
    err_f.close()
    return int(proc.returncode), out, err, wall, peak


def tree_pss_mb(pid: int) -> float:
    """Memory [MB] of a process and all its descendants (Linux /proc): the sum of their
    proportional set sizes (Pss), so pages shared between processes (forked workers, the
    browser's processes) count once, not once per process as with RSS."""
    total, stack = 0.0, [pid]
    while stack:
        p = stack.pop()
        try:
            with open(f"/proc/{p}/smaps_rollup") as f:
                for line in f:
                    if line.startswith("Pss:"):
                        total += float(line.split()[1]) / 1024.0
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    stack += [int(c) for c in f.read().split()]
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
    return total


def _kill_group(proc: subprocess.Popen) -> None:
    """Kill the process group of `proc` (its session) and reap `proc`."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)


# ----- the baseline revision ------------------------------------------------------------------


def cache_root() -> Path:
    """The folder of the baseline caches: $AMSIP_PIN_BASELINE_CACHE, else
    $XDG_CACHE_HOME/amsip_pin/baseline (~/.cache/amsip_pin/baseline)."""
    if os.environ.get("AMSIP_PIN_BASELINE_CACHE"):
        return Path(os.environ["AMSIP_PIN_BASELINE_CACHE"])
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "amsip_pin" / "baseline"


def _git(repo: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["git", "-C", str(repo), *args], capture_output=True, text=True, check=False, timeout=120
    )


def git_root(path: Path = THIS_ROOT) -> Path:
    """The git work tree holding `path`; `SettingError` if it is not in one (an installed
    package has no revisions to compare with)."""
    res = _git(path, "rev-parse", "--show-toplevel") if shutil.which("git") else None
    if res is None or res.returncode != 0:
        allowed = "a git checkout of amsip_pin (--baseline compares with its revisions)"
        raise SettingError("baseline", str(path), allowed)
    return Path(res.stdout.strip())


def resolve_revision(rev: str, repo: Path | None = None) -> str:
    """The full commit sha of git revision `rev` (a branch, tag, sha, HEAD~2, ...) in `repo`
    (default: the checkout holding this package); `SettingError` naming `rev` otherwise."""
    repo = git_root() if repo is None else repo
    bad = not isinstance(rev, str) or not rev or rev.startswith("-")
    res = None if bad else _git(repo, "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}")
    if res is None or res.returncode != 0:
        raise SettingError("baseline", rev, f"a git revision (branch, tag or commit) of {repo}")
    return res.stdout.strip()


def export_tree(repo: Path, sha: str, dest: Path) -> None:
    """Write commit `sha`'s amsip_pin/ (and urdf/, where it has one) to `dest` (git
    archive: every file's modification time is the commit's)."""
    names = _git(repo, "ls-tree", "--name-only", sha).stdout.split()
    if "amsip_pin" not in names:
        raise SettingError("baseline", sha, "a revision that has the amsip_pin package")
    paths = [p for p in ("amsip_pin", "urdf") if p in names]
    dest.mkdir(parents=True, exist_ok=True)
    proc = subprocess.Popen(
        ["git", "-C", str(repo), "archive", "--format=tar", sha, *paths], stdout=subprocess.PIPE
    )
    stream = cast(IO[bytes], proc.stdout)
    try:
        with tarfile.open(fileobj=stream, mode="r|") as tar:
            if hasattr(tarfile, "data_filter"):
                tar.extractall(dest, filter="data")
            else:  # pragma: no cover - Python < 3.10.12 / 3.11.4
                tar.extractall(dest)  # noqa: S202 - our own repository's archive
        stream.read()  # the archive's padding
        rc = proc.wait(timeout=120)
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    finally:
        stream.close()
    if rc != 0:
        raise SettingError("baseline", sha, "a revision git archive can export")


def _prune_caches(root: Path, keep: int = KEEP_CACHES) -> None:
    """Remove all but the `keep` most recently used baseline caches under `root`."""
    dirs = sorted((d for d in root.iterdir() if d.is_dir()), key=lambda d: d.stat().st_mtime)
    for d in dirs[:-keep] if len(dirs) > keep else []:
        lock = d / "lock"
        with open(lock, "a") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # in use by another run
            shutil.rmtree(d, ignore_errors=True)


@contextlib.contextmanager
def baseline_session(rev: str, quick: bool, pairs: int | None = None) -> Iterator[Session]:
    """Export revision `rev` (tree A) beside this tree (B) for the paired benchmarks; the
    export, the work folder and every child are removed on exit. `pairs`: pairs of blocks
    per measurement of the served children (default 9, 5 with `quick`) and pairs of whole
    processes (default 3, 1 with `quick`)."""
    n_pairs = (5 if quick else 9) if pairs is None else int(pairs)
    if n_pairs < 1:
        raise SettingError("pairs", pairs, "an integer >= 1")
    n_runs = (1 if quick else 3) if pairs is None else n_pairs
    repo = git_root()
    sha = resolve_revision(rev, repo)
    root = cache_root() / sha
    root.mkdir(parents=True, exist_ok=True)
    os.utime(root)  # most recently used (`_prune_caches`)
    work = Path(tempfile.mkdtemp(prefix="amsip_pin-bench-"))
    lock = open(root / "lock", "a")  # noqa: SIM115 - held for the whole session
    notes: list[str] = []
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            export = Path(tempfile.gettempdir()) / f"amsip_pin-baseline-{os.getuid()}-{sha[:12]}"
            shutil.rmtree(export, ignore_errors=True)  # a crashed run's
            numba_cache = root / "numba"
        except OSError:
            export, numba_cache = work / "baseline", work / "baseline-numba"
            notes.append("another run holds the baseline's cache: tree A compiles afresh")
        try:
            export_tree(repo, sha, export)
            a = Tree("A", export, rev, sha, numba_cache)
            b = Tree("B", THIS_ROOT, "this tree", None, None)
            session = Session(a, b, work, n_pairs, n_runs, quick, notes)
            try:
                yield session
            finally:
                session.close()
        finally:
            shutil.rmtree(export, ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
        lock.close()
        with contextlib.suppress(OSError):
            _prune_caches(cache_root())


def session_meta(s: Session) -> dict[str, Any]:
    """What every paired result records about its trees."""
    return {
        "baseline": s.a.rev,
        "baseline_sha": s.a.sha,
        "pairs": s.pairs,
        "process_pairs": s.runs,
        "order": "A B A B ... (A = baseline, B = this tree); ratio > 1: B faster",
        "warm_up_s": dict(s.warmed),
        "notes": list(s.notes),
    }
