"""Fig. 16: AMSIP with first and second order prediction (t~ = 0.3 s)."""

import argparse
from pathlib import Path

from amsip_pin.figures import RunCache, make_figure

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="results", help="output folder")
    args = parser.parse_args()

    # both orders on the straight scenario, h = 0.03 s (see amsip_pin.figures.paper_run)
    cache = RunCache(progress=print)
    print(f"wrote {make_figure(16, Path(args.out), cache)}")
    for order in (1, 2):
        run = cache.get("straight", controller="predictive", order=order, preview_s=0.3,
                        h_s=0.03, noise_std=0.0, seed=0)
        print(f"order {order}: mean AMSIP {run.amsip.mean():.5f}")
