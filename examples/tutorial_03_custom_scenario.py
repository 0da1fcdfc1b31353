"""Tutorial 3: your own scenario (robot, scene, hand path) and a controller comparison on it."""

import argparse

import numpy as np

import amsip_pin as ap

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration-s", type=float, default=4.0, help="simulated time [s]")
    parser.add_argument("--noise-std", type=float, default=0.0, help="joint noise sigma [rad]")
    args = parser.parse_args()

    # The 4-link planar arm of the paper's Fig. 4 (task axes x, y; angles [rad]).
    robot = ap.load_robot("planar4")
    # A wall the hand works along and a post the elbow must keep away from [m].
    scene = ap.Scene([ap.Box(center=(0.85, 0.0, 0.0), size=(0.10, 0.9, 0.1)),
                      ap.Sphere(center=(0.25, 0.40, 0.0), radius=0.05)], rho=0.10)  # fmt: skip
    # A hand path: any callable t -> (r_d (m,), r'_d (m,)) [m, m/s]; here a ping-pong line.
    path = ap.LinePath(start=(0.65, -0.2), end=(0.65, 0.2), duration_s=2.0,
                       mode="back-and-forth")  # fmt: skip
    # The scenario from its parts; q0 by IK (the hand on the path's start) from a seed
    # configuration (without q_seed: the joint-range midpoint, then seeded random ones).
    mine = ap.make_scenario(robot, scene, path, args.duration_s, name="wall",
                            q_seed=np.array([0.9, -0.9, -0.6, 0.4]))  # fmt: skip
    err = np.linalg.norm(robot.hand_position(mine.q0) - path(0.0)[0])
    print(f"initial hand error {err * 1e3:.2e} mm")

    print(
        f"{'controller':<15} {'mean AMSIP':>10} {'min clearance [mm]':>19} {'RMS error [mm]':>15}"
    )
    # order 1: the paper's order-2 predictor admits only K_v < 0.07 /s (see the README)
    for controller in ("none", "gradient", "multi-preview", "predictive"):
        run = ap.simulate(mine, controller=controller, order=1, noise_std=args.noise_std, seed=1)
        e = np.linalg.norm(run.r - run.r_d, axis=1)
        print(f"{controller:<15} {run.amsip.mean():>10.4f} {run.dist.min() * 1e3:>19.1f} "
              f"{np.sqrt(np.mean(e**2)) * 1e3:>15.3f}")  # fmt: skip

    # To name it in settings (and sweeps), register a builder for it:
    ap.register_scenario("wall", lambda: mine)
    settings = ap.SimSettings(scenario="wall", controller="multi-preview", duration_s=1.0)
    print(f"registered: {settings.scenario!r}, settings key {settings.key()}")
    print(f"mean AMSIP {ap.simulate(settings).amsip.mean():.4f}")
