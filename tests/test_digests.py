"""Results stay put: SHA-256 digests of every recorded array of a set of runs.

The digests in `tests/data/run_digests.json` were recorded with the code of main before the
simulation was restructured into blocks (issue 8); every refactor keeps them equal. A change
that must alter results regenerates them, in a commit of its own that says why:

    python tests/test_digests.py --write
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap

DIGESTS = Path(__file__).parent / "data" / "run_digests.json"
ARRAYS = ("t", "q", "q_meas", "q_pred", "q_tilde", "r", "r_d", "amsi", "amsip", "dist", "v", "tau")

PA10_15 = dict(scenario_overrides=dict(robot="pa10", seed=0, index=15))
PANDA_7 = dict(scenario_overrides=dict(robot="panda", seed=0, index=7))

#: (scenario, keywords): every controller; straight, planar, curve; with and without noise;
#: the settings that reach the loop (form, gains, weights, mask, GA options).
CASES: dict[str, tuple[str, dict]] = {
    "straight-none": ("straight", dict(controller="none")),
    "straight-none-noise": ("straight", dict(controller="none", noise_std=0.03, seed=3)),
    "straight-gradient": ("straight", dict(controller="gradient")),
    "straight-multi-preview": ("straight", dict(controller="multi-preview")),
    "straight-multi-preview-noise": (
        "straight",
        dict(controller="multi-preview", noise_std=0.03, seed=1),
    ),
    "straight-predictive-1": ("straight", dict(controller="predictive", order=1)),
    "straight-predictive-2": ("straight", dict(controller="predictive", order=2)),
    "straight-predictive-1-noise": (
        "straight",
        dict(controller="predictive", order=1, noise_std=0.03, seed=2),
    ),
    "straight-predictive-2-exact": (
        "straight",
        dict(controller="predictive", order=2, prediction_form="exact"),
    ),
    "straight-predictive-1-options": (
        "straight",
        dict(
            controller="predictive",
            order=1,
            K_v=0.5,
            K_p=0.0,
            weights=[1.0, 2.0, 1.0],
            mask="auto",
            population=32,
            ga_options={"mutation_std": 0.05},
        ),
    ),
    "planar-none": ("planar", dict(controller="none")),
    "planar-multi-preview": ("planar", dict(controller="multi-preview", n_preview=2)),
    "planar-predictive-1": (
        "planar",
        dict(controller="predictive", order=1, h_s=0.06, preview_s=0.3),
    ),
    "planar-gradient-noise": (
        "planar",
        dict(controller="gradient", noise_std=0.01, seed=5, gradient_gain=20.0),
    ),
    "curve-none": ("curve", dict(controller="none")),
    "curve-multi-preview": ("curve", dict(controller="multi-preview")),
    "curve-predictive-2-noise": (
        "curve",
        dict(controller="predictive", order=2, noise_std=0.03, seed=4),
    ),
    # the second stage's blocks: the safety layer, the dynamic plant, the baselines
    # random scenes where the whole-body safety layer's QP binds within DURATION_S (7 and 4
    # solves; since the whole body, scene 6 of the PA10 no longer binds there: scene 15)
    "pa10-random15-none-safety": ("random", dict(controller="none", safety=True, **PA10_15)),
    "panda-random7-multi-preview-safety": (
        "random",
        dict(controller="multi-preview", safety=True, noise_std=0.01, seed=6, **PANDA_7),
    ),
    "straight-predictive-1-dynamic": (
        "straight",
        dict(controller="predictive", order=1, plant="dynamic"),
    ),
    "straight-none-dynamic-noise": (
        "straight",
        dict(controller="none", plant="dynamic", noise_std=0.01, seed=7),
    ),
    "straight-park": ("straight", dict(controller="park")),
    "straight-neo": ("straight", dict(controller="neo")),
    "panda-random7-neo-safety": ("random", dict(controller="neo", safety=True, **PANDA_7)),
    "straight-pink": ("straight", dict(controller="pink")),
}
#: cases that need an optional extra, and the module that provides it
NEEDS = {"straight-pink": "pink"}
DURATION_S = 0.6


def _digest(a: np.ndarray | None) -> str:
    """SHA-256 of an array's bytes; "absent" for an optional array the run does not record."""
    if a is None:
        return "absent"
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def run_digests(name: str) -> dict[str, str]:
    scenario, kw = CASES[name]
    run = ap.simulate(scenario, duration_s=DURATION_S, **kw)
    return {a: _digest(getattr(run, a)) for a in ARRAYS}


@pytest.mark.parametrize("name", sorted(CASES))
def test_run_arrays_match_recorded_digests(name):
    if name in NEEDS:
        pytest.importorskip(NEEDS[name])
    recorded = json.loads(DIGESTS.read_text())[name]
    assert run_digests(name) == recorded


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_digests.py --write")
    DIGESTS.write_text(json.dumps({n: run_digests(n) for n in sorted(CASES)}, indent=1) + "\n")
    print(f"wrote {DIGESTS}")
