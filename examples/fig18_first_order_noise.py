"""Fig. 18: actual vs predicted link-1 angle, first order prediction with noise (h = 0.03 s)."""

import argparse
from pathlib import Path

import amsip_pin as ap
from amsip_pin.figures import plot_link1

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="results", help="output folder")
    parser.add_argument("--preview-s", type=float, default=0.3, help="preview time t~ [s]")
    parser.add_argument("--h-s", type=float, default=0.03, help="RK4 step h [s]")
    parser.add_argument("--noise-std", type=float, default=0.03, help="noise sigma [rad]")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    run = ap.simulate(ap.scenario("straight"), controller="predictive", order=1,
                      preview_s=args.preview_s, h_s=args.h_s, noise_std=args.noise_std,
                      seed=args.seed)
    fig = plot_link1(run, f"Fig. 18: link 1, order 1, t~ = {args.preview_s} s, "
                          f"h = {args.h_s} s, sigma = {args.noise_std} rad")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "fig18.png", dpi=110)
    print(f"wrote {out / 'fig18.png'}")
