"""Benchmarks of amsip_pin: speed and memory of the evaluator, the control period, the
safety layer, sweeps and the viewer, each against its target.

Run from a clone with `python -m benchmarks [--quick] [--json FILE] [--only NAME ...]` (or
`amsip-pin bench`). Every benchmark is a function registered in `BENCHMARKS` that takes
`quick: bool` and returns a JSON-able dict; add one with the `@benchmark("name")` decorator
in the module of its family (`evaluation`, `control`, `safety`, `sweeps`, `viewer`) and its
printer in `report`. The machine may be shared and noisy: compare figures measured in the
same run (the ratios).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys
import time
from typing import Any

# isort: off
# the families register their benchmarks when imported: this order is the run's order
from . import evaluation, control, safety, sweeps, viewer  # noqa: F401
from . import paired as _paired  # noqa: F401 - the baseline_* benchmarks

# isort: on
from .registry import BENCHMARKS
from .report import print_report

__all__ = ["BENCHMARKS", "main", "print_report"]


def main(argv: list[str] | None = None) -> int:
    from .baseline import BASELINE_BENCHMARKS

    parser = argparse.ArgumentParser(prog="amsip-pin bench", description=__doc__.split("\n")[0])
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON (atomically)")
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument(
        "--only", nargs="+", choices=sorted(BENCHMARKS) + sorted(BASELINE_BENCHMARKS),
        help="run only these",
    )  # fmt: skip
    parser.add_argument(
        "--baseline",
        metavar="REV",
        help="a git revision (branch, tag, sha) to time this tree against, alternately in "
        "the same run: runs the baseline_* benchmarks (all of them unless --only)",
    )
    parser.add_argument(
        "--pairs", type=int, default=None, help="A B pairs per paired measurement (3; 2 quick)"
    )
    args = parser.parse_args(argv)
    if args.json:
        folder = os.path.dirname(os.path.abspath(args.json))
        if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
            parser.error(f"cannot write {args.json}: folder {folder} is missing or read-only")
    names = args.only or list(BASELINE_BENCHMARKS if args.baseline else BENCHMARKS)
    paired = [n for n in names if n in BASELINE_BENCHMARKS]
    if paired and not args.baseline:
        parser.error(f"{', '.join(paired)}: these compare with a revision, give --baseline REV")
    results: dict = {
        "_meta": {
            "python": platform.python_version(),
            "machine": platform.machine(),
            "cpus": os.cpu_count(),
            "quick": args.quick,
            "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
        }
    }
    with contextlib.ExitStack() as stack:
        session = None
        if paired:
            from .baseline import baseline_session

            session = stack.enter_context(baseline_session(args.baseline, args.quick, args.pairs))
            results["_meta"].update(baseline=args.baseline, baseline_sha=session.a.sha)
        for name in names:
            t0 = time.perf_counter()
            print(f"running {name} ...", flush=True)
            if name in BASELINE_BENCHMARKS:
                results[name] = _run_paired(name, session)
            else:
                results[name] = BENCHMARKS[name](args.quick)
            results[name]["seconds"] = time.perf_counter() - t0
    print_report(results)
    if args.json:
        write_json_atomic(args.json, results)
        print(f"\nwrote {args.json}")
    return 0


def _run_paired(name: str, session: Any) -> dict:
    """Run the paired benchmark `name` on `session`; a failed child is its result's error."""
    from .baseline import BASELINE_BENCHMARKS, ChildError, session_meta

    try:
        return BASELINE_BENCHMARKS[name](session)
    except ChildError as exc:
        return {**session_meta(session), "error": str(exc)}


def write_json_atomic(path: str, data: dict) -> None:
    from amsip_pin.results import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=2))


if __name__ == "__main__":
    sys.exit(main())
