"""The `amsip-pin` command line."""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="amsip-pin",
        description="Avoidance manipulability (AMSI/AMSIP), Multi-Preview and predictive "
                    "configuration control of redundant manipulators, on Pinocchio.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    demo = sub.add_parser("demo", help="print AMSI/AMSIP of the PA10 along a few configurations")
    demo.add_argument("--robot", default="pa10")
    return parser


def _demo(args) -> int:
    import numpy as np

    from . import Box, Scene, amsi, amsip, load_robot, manipulability

    robot = load_robot(args.robot)
    scene = Scene([Box(center=(0.6, 0.0, 0.2), size=(0.3, 0.4, 0.4))])
    rng = np.random.default_rng(0)
    q = robot.random_q(rng, 5)
    print(f"{robot.name}: n = {robot.nq}, link points {robot.link_frames}, "
          f"generic ranks {robot.generic_ranks}")
    for qi, a, ap_, w in zip(q, amsi(robot, q), amsip(robot, q, scene), manipulability(robot, q),
                             strict=True):
        print(f"q = {np.round(qi, 2)}  AMSI = {a:.5f}  AMSIP = {ap_:.5f}  Yoshikawa = {w:.5f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from .exceptions import AmsipError

    try:
        return {"demo": _demo}[args.command](args)
    except AmsipError as exc:
        print(f"amsip-pin {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
