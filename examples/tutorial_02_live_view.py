"""Tutorial 2: watch a simulation live in MeshCat (a local server; open the printed URL)."""

import argparse

import amsip_pin as ap
from amsip_pin.apps import viz

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="straight", help="straight | planar | curve")
    parser.add_argument("--controller", default="multi-preview", help="none | multi-preview | "
                        "predictive | gradient")  # fmt: skip
    parser.add_argument("--duration-s", type=float, default=None, help="simulated time [s]")
    parser.add_argument("--realtime", action="store_true", help="pace to the wall clock")
    parser.add_argument(
        "--seconds", type=float, default=None, help="keep the viewer this long (default: Ctrl-C)"
    )
    args = parser.parse_args()

    # One settings object holds every setting of the run (validated here, before any work).
    settings = ap.SimSettings(scenario=args.scenario, controller=args.controller,
                              duration_s=args.duration_s)  # fmt: skip
    sc = ap.scenario(settings.scenario)
    # The live view draws the arm, the scene, the path, and, for the GA controllers, the
    # imaginary manipulators of the preview points; `on_step` receives every control step.
    with viz.LiveView(sc, realtime=args.realtime, controller=settings.controller,
                      n_preview=settings.n_preview) as live:  # fmt: skip
        print(f"MeshCat live view: {live.url}", flush=True)
        run = ap.simulate(settings, callback=live.on_step)
        print(f"{len(run.t)} steps; mean AMSIP {run.amsip.mean():.4f}; min clearance "
              f"{run.dist.min() * 1e3:.1f} mm", flush=True)  # fmt: skip
        viz.wait(args.seconds)  # Ctrl-C (or --seconds) ends the viewer
