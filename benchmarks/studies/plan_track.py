"""Plan, then react, on MotionBenchMaker's problems 1-3 of each scene: `ap.plan` (RRTConnect,
5 s, seed 0), then none, multi-preview and predictive with the safety layer tracking the plan
(`problems.planned_scenario`), with and without the plan's q(t) as posture reference.

    python benchmarks/studies/plan_track.py [--problems DIR] [--out docs/data/plan_track.md]

Writes the Markdown table the design notes include (docs/design/motion_planning.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import amsip_pin as ap
from amsip_pin.problems import load_problems, planned_scenario

LAWS = ("none", "multi-preview", "predictive")
GAINS = (0.0, 3.0)


def _judge(p, run) -> tuple[bool, float]:
    """robometrics' rule at the run's end: (success, final position error [m])."""
    goal = p.robot.hand_pose(p.q_goal).translation
    err = float(np.linalg.norm(p.robot.hand_pose(run.q[-1]).translation - goal))
    contact = min(float(run.clearance.min()), float(run.self_clearance.min())) < 0
    lim = bool(((run.q < p.robot.lower) | (run.q > p.robot.upper)).any())
    return err < 0.01 and not contact and not lim, err


def _row(p) -> list[str]:
    try:
        planned = ap.plan(p.robot, p.scene, p.q_start, p.q_goal, time_s=5.0, seed=0)
    except ap.PlanningError as exc:
        return [p.name, f"no plan: {str(exc)[:60]}", "—", "—", "—", "—"] + ["—"] * 6
    sc = planned_scenario(p.robot, p.scene, planned)
    cells = [p.name, "planned", f"{planned.planning_s:.1f}", f"{planned.check_us:.0f}",
             f"{1000 * planned.min_clearance_m:.1f}", f"{planned.duration_s:.1f}"]  # fmt: skip
    for law in LAWS:
        for k in GAINS:
            run = ap.simulate(sc, controller=law, safety=True, posture_gain=k, path_check=False)
            ok, err = _judge(p, run)
            cells.append(f"{'✓' if ok else '✗'} {1000 * err:.1f}")
    return cells


def main() -> None:
    ap_ = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap_.add_argument("--problems", default=None, help="a folder of problems (default: cache)")
    ap_.add_argument("--out", default="docs/data/plan_track.md")
    args = ap_.parse_args()
    rows = [_row(p) for p in load_problems("panda", n=3, problems_dir=args.problems)]
    head = ["problem", "plan", "planning [s]", "check [µs]", "plan's clearance [mm]", "T [s]"]
    head += [f"{law}{', k_q = 3' if k else ''}" for law in LAWS for k in GAINS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    Path(args.out).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
