"""Tutorial 1: AMSI and AMSIP of the PA10 and of an arm loaded by path (xArm7 URDF)."""

import argparse

import numpy as np

import amsip_pin as ap
from amsip_pin.kinematics.robot import example_robot_data_dir

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=1000, help="random configurations")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)

    # A known robot by name: the PA10-7C of the paper. Its link points are the elbow and the
    # wrist; the hand is the tool point. Angles are in [rad], lengths in [m].
    pa10 = ap.load_robot("pa10")
    print(f"{pa10.name}: n = {pa10.nq} joints, link points {pa10.link_frames}, hand "
          f"{pa10.hand_frame!r}, generic ranks {pa10.generic_ranks}")  # fmt: skip

    # Any URDF by path: name the link-point frames and the hand frame.
    urdf = example_robot_data_dir() / "xarm_description" / "urdf" / "xarm7.urdf"
    xarm = ap.load_robot(urdf, link_frames=["link3", "link5"], hand_frame="link_eef")
    print(f"{xarm.name}: n = {xarm.nq} joints, link points {xarm.link_frames}, "
          f"generic ranks {xarm.generic_ranks}")  # fmt: skip

    # A scene: the objects the links should keep their freedom to move away from.
    scene = ap.Scene([ap.Box(center=(0.55, 0.0, 0.2), size=(0.3, 0.4, 0.4)),
                      ap.Sphere(center=(0.2, 0.2, 0.8), radius=0.06)], rho=0.10)  # fmt: skip

    for robot in (pa10, xarm):
        q = robot.random_q(rng, args.samples)  # (P, n) [rad], uniform within the limits
        w = ap.shape_indices(robot, q)  # (P, k): one shape index per link point (eq 5)
        amsi = ap.amsi(robot, q)  # (P,): their sum (eq 6)
        amsip = ap.amsip(robot, q, scene)  # (P,): each index weighted by its clearance
        yoshikawa = ap.manipulability(robot, q)  # (P,): the hand's manipulability, for contrast
        d = ap.link_distances(robot, q, scene)  # (P, k) [m] link-segment clearances
        print(f"\n{robot.name} over {args.samples} configurations (median):")
        print(f"  shape indices {np.round(np.median(w, axis=0), 4)}  AMSI {np.median(amsi):.4f}  "
              f"AMSIP {np.median(amsip):.4f}  Yoshikawa {np.median(yoshikawa):.4f}")  # fmt: skip
        print(f"  clearance to the scene [m]: median {np.median(d):.3f}, min {d.min():.3f}")
        # One configuration is the batch of one: same functions, scalar results.
        q0 = q[0]
        print(f"  q0 = {np.round(q0, 2)} -> AMSI {ap.amsi(robot, q0):.4f}")
