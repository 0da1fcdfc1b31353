"""Fig. 4: a 4-link planar arm under Multi-Preview Control: shapes, AMSIP, self-motion landscape."""

import argparse
from pathlib import Path

import numpy as np

import amsip_pin as ap
from amsip_pin.figures import RunCache, make_figure

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="results", help="output folder")
    args = parser.parse_args()

    cache = RunCache()
    print(f"wrote {make_figure(4, Path(args.out), cache)}")
    for controller in ("none", "multi-preview"):
        run = cache.get("planar", controller=controller)
        print(f"{controller:>14}: mean AMSIP {run.amsip.mean():.4f}, min clearance "
              f"{run.dist.min() * 1e3:.1f} mm, RMS hand error "
              f"{np.sqrt(np.mean(np.sum((run.r - run.r_d) ** 2, axis=1))) * 1e3:.3f} mm")
    print("scenario:", ap.scenario("planar").scene)
