"""`python -m benchmarks`: the timing suite, with the command line's error handling (an
`AmsipError` is one line on stderr and exit code 2, as `amsip-pin bench` prints it)."""

from __future__ import annotations

import sys

from amsip_pin.exceptions import AmsipError

from .suite import main


def run(argv: list[str] | None = None) -> int:
    try:
        return main(argv)
    except AmsipError as exc:
        print(f"amsip-pin bench: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("amsip-pin bench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(run())
