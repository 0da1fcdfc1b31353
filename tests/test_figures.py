"""Figures, examples and the claims' measurements."""

import re
from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.apps.paper.claims import future_error, noise_spread, run_specs
from amsip_pin.apps.paper.figures import FIGURES, RunCache, example_main, make_figure

REPO = Path(__file__).resolve().parent.parent


def test_one_example_script_per_figure():
    scripts = sorted((REPO / "examples").glob("fig*.py"))
    numbers = [int(re.search(r"example_main\((\d+)\)", p.read_text()).group(1)) for p in scripts]
    assert sorted(numbers) == sorted(FIGURES) == [4, 6, 7, *range(8, 23)]
    for p, n in zip(scripts, numbers, strict=True):
        assert p.name.startswith(f"fig{n:02d}_")


def test_example_main_writes_its_figure_with_flags(tmp_path, capsys):
    path = example_main(10, ["--out", str(tmp_path), "--preview-s", "0.3", "--seed", "1"])
    assert path == tmp_path / "fig10.png" and path.stat().st_size > 10_000
    assert "wrote" in capsys.readouterr().out


def test_unknown_figure():
    with pytest.raises(ap.SettingError, match="figure"):
        make_figure(5)


def test_run_cache_simulates_each_setting_once():
    cache = RunCache()
    a = cache.get("planar", controller="none", duration_s=0.5)
    b = cache.get("planar", duration_s=0.5, controller="none")
    assert a is b and len(cache) == 1


def test_the_warm_up_run_is_simulated_once_then_prefill_does_the_rest(monkeypatch):
    """`reproduce` warms before its bar, then prefills: the first GA run alone once (not
    again in `prefill`), then every other run once, each counted by `on_done` once."""
    simulated = []
    monkeypatch.setattr(
        "amsip_pin.apps.paper.figures._simulate_spec", lambda name, s: simulated.append(s) or s
    )
    specs = [("straight", {"controller": "none"}), ("straight", {"controller": "predictive"}),
             ("straight", {"controller": "multi-preview"})]  # fmt: skip
    cache, done = RunCache(), []
    assert cache.warm(specs) == 1 and simulated == [specs[1][1]]  # the first GA run
    assert cache.warm(specs) == 0
    cache.prefill(specs, on_done=lambda: done.append(1))
    assert len(simulated) == 3 and len(done) == 2 and len(cache) == 3


def test_reproduce_specs_are_unique_and_valid():
    specs = run_specs()
    keys = [(s, tuple(sorted(d.items()))) for s, d in specs]
    assert len(keys) == len(set(keys))
    assert {s for s, _ in specs} == {"straight", "planar", "curve"}


def test_future_error_and_noise_spread_measure_what_they_say():
    sc = ap.scenario("straight")
    run = ap.simulate(sc, controller="predictive", order=1, duration_s=2.0)
    L = 10  # t~ / h
    pred, hold = future_error(run)
    want = np.sqrt(np.mean((run.q_pred[:-L, 0] - run.q[L:]) ** 2))
    assert pred == pytest.approx(want, rel=1e-12)
    assert hold == pytest.approx(np.sqrt(np.mean((run.q[:-L] - run.q[L:]) ** 2)), rel=1e-12)
    assert noise_spread(run) == pytest.approx(0.0, abs=1e-12)  # noise-free: no spread
    noisy = ap.simulate(sc, controller="predictive", order=1, duration_s=2.0, noise_std=0.03)
    gain = noise_spread(noisy) / 0.03
    assert gain == pytest.approx(float(ap.noise_gain(1, 10.0)), rel=0.15)  # 2 s run: coarse


@pytest.mark.slow
def test_prefill_in_worker_processes_equals_in_process():
    specs = [
        ("planar", {"controller": "multi-preview", "duration_s": 0.6}),
        ("planar", {"controller": "none", "duration_s": 0.6}),
        ("planar", {"controller": "predictive", "order": 1, "duration_s": 0.6}),
    ]
    pooled, local = RunCache(), RunCache()
    pooled.prefill(specs, jobs=2)
    local.prefill(specs, jobs=1)
    for name, s in specs:
        np.testing.assert_array_equal(pooled.get(name, **s).q, local.get(name, **s).q)
