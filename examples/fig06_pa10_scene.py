"""Fig. 6: the PA10 tracking the straight trajectory along its workpiece (3-D matplotlib)."""

import argparse
from pathlib import Path

from amsip_pin.figures import make_figure

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="results", help="output folder")
    args = parser.parse_args()

    print(f"wrote {make_figure(6, Path(args.out))}")
