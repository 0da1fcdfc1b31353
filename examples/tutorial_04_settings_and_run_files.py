"""Tutorial 4: one settings object for a run: validate, save as JSON, rerun from a run file."""

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

import amsip_pin as ap

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration-s", type=float, default=1.5, help="simulated time [s]")
    args = parser.parse_args()

    # Every setting of a run, validated at construction; None means "the run resolves it".
    s = ap.SimSettings(scenario="straight", controller="predictive", order=1,
                       noise_std=0.01, seed=3, duration_s=args.duration_s,
                       ga_options={"mutation_std": 0.04})  # fmt: skip
    print(json.dumps(s.to_dict(), indent=1))
    print("key:", s.key())  # stable hash of the canonical JSON: for caches and sweeps

    # Bad values are refused at once, naming the setting and the allowed values.
    for bad in (dict(order=3), dict(preview_s=0.31), dict(controller="predictive", K_v=5.0)):
        try:
            ap.SimSettings(**bad)
        except ap.SettingError as exc:
            print("refused:", exc)

    run = ap.simulate(s)
    print("resolved by the run:", {k: run.resolved[k] for k in ("K_v", "duration_s", "n_steps")})
    with tempfile.TemporaryDirectory() as tmp:
        path = run.save(Path(tmp) / "run.npz")  # NPZ (no pickle) + JSON metadata
        back = ap.load_run(path)
        again = ap.simulate(ap.SimSettings.from_dict(back.settings))  # the same run again
        print("rerun identical:", all(np.array_equal(a, again.arrays()[k])
                                      for k, a in back.arrays().items()))  # fmt: skip
