"""Fig. 7: screenshot of the simulation: the MeshCat view, rendered in headless Chromium."""

import argparse
from pathlib import Path

import amsip_pin as ap
from amsip_pin import viz

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="results", help="output folder")
    parser.add_argument("--html", default=None, help="also write the HTML replay here")
    args = parser.parse_args()

    run = ap.simulate(ap.scenario("straight"), controller="predictive", order=2)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"wrote {viz.screenshot_png(run, out / 'fig07.png')}")
    if args.html:
        print(f"wrote {viz.export_html(run, args.html)}")
