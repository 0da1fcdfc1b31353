"""SimSettings: one validated, JSON-safe settings object behind simulate, the CLI, run files
and cache keys."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.apps.cli import build_parser
from amsip_pin.apps.paper.figures import RunCache
from amsip_pin.control import CONTROLLERS, law_class, law_names
from amsip_pin.scenarios import scenario_names
from amsip_pin.sim.settings import SimSettings

DATA = Path(__file__).parent / "data"
SHORT = dict(duration_s=0.3)


def _varied(rng: np.random.Generator) -> SimSettings:
    """Random valid settings touching every field type."""
    p = int(rng.integers(1, 4))
    h = float(rng.choice([0.015, 0.03, 0.06]))
    return SimSettings(
        scenario=str(rng.choice(["straight", "planar", "curve"])),
        scenario_overrides={"speed_m_s": float(rng.uniform(0.02, 0.08))},
        controller=str(rng.choice(["none", "multi-preview", "gradient"])),
        order=int(rng.integers(1, 3)),
        prediction_form=str(rng.choice(["paper", "exact"])),
        preview_s=h * int(rng.integers(1, 20)),
        n_preview=p,
        h_s=h,
        noise_std=float(rng.uniform(0, 0.05)),
        seed=int(rng.integers(0, 2**31)),
        duration_s=float(rng.uniform(0.5, 5.0)),
        K_v=float(rng.uniform(0, 3)) if rng.random() < 0.5 else None,
        K_p=float(rng.uniform(0, 20)),
        weights=list(rng.uniform(0.1, 1.0, p)) if rng.random() < 0.5 else None,
        mask="auto" if rng.random() < 0.3 else None,
        allow_unstable=bool(rng.random() < 0.5),
        population=int(rng.integers(4, 200)),
        gradient_gain=float(rng.uniform(0, 100)),
        ga_options={"mutation_std": float(rng.uniform(0, 0.2)), "n_elite": int(rng.integers(0, 3))},
    )


def test_to_dict_from_dict_round_trips_exactly_through_json():
    rng = np.random.default_rng(8)
    for _ in range(200):
        s = _varied(rng)
        d = s.to_dict()
        back = SimSettings.from_dict(json.loads(json.dumps(d)))
        assert back == s
        assert back.to_dict() == d
        assert back.key() == s.key()
        assert set(d) == set(SimSettings.field_names())


@pytest.mark.slow
def test_key_is_stable_across_processes_and_changes_with_every_field():
    s = SimSettings(weights=[1, 2, 1], mask=[1, 1, 1, 1, 1, 1, 0], ga_options={"tournament": 3})
    code = (
        "from amsip_pin import SimSettings;"
        "print(SimSettings(weights=[1, 2, 1], mask=[1, 1, 1, 1, 1, 1, 0],"
        " ga_options={'tournament': 3}).key())"
    )
    for hash_seed in ("0", "12345"):
        out = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            env={"PYTHONHASHSEED": hash_seed, "PATH": ""},
            timeout=120,
        )
        assert out.stdout.strip() == s.key()
    changes = dict(
        scenario="curve", scenario_overrides={"speed_m_s": 0.04}, controller="none", order=1,
        prediction_form="exact", predictor="kalman", predictor_options={"window": 10},
        preview_s=0.6, n_preview=2, h_s=0.015, noise_std=0.01, seed=1,
        duration_s=2.0, K_v=0.01, K_p=5.0, K_R=3.0, weights=[1, 1, 2], mask="auto",
        allow_unstable=True, path_check=False,
        population=32, gradient_gain=10.0, ga_options={"mutation_std": 0.1}, plant="dynamic",
        servo_bandwidth_hz=2.0, servo_rate_hz=500.0, manipulability_gain=2.0, safety=True,
        d_safe=0.03, d_influence=0.2, damper_gain=0.5, limits="none", a_max=5.0,
        posture_gain=0.5,
    )  # fmt: skip
    assert set(changes) == set(SimSettings.field_names())
    base = SimSettings()
    keys = {base.key()}
    for name, value in changes.items():
        extra = {"predictor": "lsq"} if name == "predictor_options" else {}
        keys.add(base.replace(**{name: value}, **extra).key())
    assert len(keys) == 1 + len(changes)


def test_run_settings_are_the_settings_dict_and_rerun_identically():
    s = SimSettings(scenario="planar", controller="multi-preview", weights=[1, 2, 1], **SHORT)
    run = ap.simulate(s)
    assert run.settings == s.to_dict()
    again = ap.simulate(SimSettings.from_dict(run.settings))
    for name, arr in run.arrays().items():
        np.testing.assert_array_equal(arr, again.arrays()[name])
    # the keyword form and a Scenario object build the same settings
    kw = ap.simulate("planar", controller="multi-preview", weights=[1, 2, 1], **SHORT)
    obj = ap.simulate(ap.scenario("planar"), controller="multi-preview", weights=[1, 2, 1], **SHORT)
    for other in (kw, obj):
        assert other.settings == run.settings
        np.testing.assert_array_equal(other.q, run.q)
    assert run.resolved["K_v"] == 2.0
    assert run.resolved["weights"] == [0.25, 0.5, 0.25]
    assert run.resolved["n_steps"] == 10


def test_saved_run_keeps_its_settings(tmp_path):
    s = SimSettings(scenario="planar", controller="none", mask=[1, 1, 0, 1], **SHORT)
    run = ap.simulate(s)
    back = ap.load_run(run.save(tmp_path / "r.npz"))
    assert back.settings == s.to_dict()
    assert SimSettings.from_dict(back.settings) == s
    assert back.resolved == run.resolved


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(controller="pid"), "controller"),
        (dict(order=3), "order"),
        (dict(order=True), "order"),
        (dict(prediction_form="spline"), "prediction_form"),
        (dict(preview_s=0.31), "preview_s"),
        (dict(h_s=-0.1), "h_s"),
        (dict(n_preview=0), "n_preview"),
        (dict(noise_std=-1.0), "noise_std"),
        (dict(seed=1.5), "seed"),
        (dict(duration_s=0.001), "duration_s"),
        (dict(population=2), "population"),
        (dict(weights=[1, 1]), "weights"),
        (dict(weights=[-1, 1, 1]), "weights"),
        (dict(mask="abcd"), "mask"),
        (dict(mask=[1, 0.5]), "mask"),
        (dict(allow_unstable="yes"), "allow_unstable"),
        (dict(ga_options={"foo": 1}), "ga_options"),
        (dict(ga_options=[1]), "ga_options"),
        (dict(ga_options={"mutation_rate": 2.0}), "mutation_rate"),
        (dict(K_p=None), "K_p"),
        (dict(K_v=-1.0), "K_v"),
        (dict(controller="predictive", order=2, K_v=2.0), "K_v"),
        (dict(scenario="moon"), "scenario"),
        (dict(scenario_overrides=[1]), "scenario_overrides"),
    ],
)
def test_bad_settings_are_rejected_at_construction(kw, name):
    with pytest.raises(ap.SettingError) as info:
        SimSettings(**kw)
    assert info.value.name == name


def test_unknown_fields_name_the_valid_ones():
    with pytest.raises(ap.SettingError, match="controller, order"):
        SimSettings.from_dict({"controler": "none"})
    with pytest.raises(ap.SettingError, match="scenario_overrides"):
        ap.simulate("planar", controler="none")


def test_ga_options_are_nested_settings_over_the_online_defaults():
    s = SimSettings(ga_options={"mutation_std": 0.1})
    assert isinstance(s.ga_options, ap.GAOptions)
    assert s.ga_options.immigrants == 0 and s.ga_options.mutation_std == 0.1
    assert s.ga_options.tournament == ap.GAOptions().tournament
    assert SimSettings().ga_options == ap.GAOptions(immigrants=0)
    # the GA takes the same object, and its keyword overrides
    ga = ap.OneStepGA(ap.load_robot("planar4"), population=8, q0=np.zeros(4),
                      options=s.ga_options, tournament=3)  # fmt: skip
    assert ga.tournament == 3 and ga.mutation_std == 0.1 and ga.immigrants == 0


def test_registries_name_every_law_and_scenario():
    names = ("none", "multi-preview", "predictive", "gradient", "park", "neo", "pink",
             "pink-capsules", "mink")  # fmt: skip
    assert law_names() == CONTROLLERS == names
    assert [law_class(n).uses_plan for n in CONTROLLERS] == [False, True, True] + [False] * 6
    assert [law_class(n).uses_prediction for n in CONTROLLERS] == [False, False, True] + [False] * 6
    assert [law_class(n).uses_dampers for n in CONTROLLERS] == [False] * 5 + [True] * 4
    assert scenario_names()[:3] == ("straight", "planar", "curve")


def test_run_cache_keys_on_settings_with_list_values():
    cache = RunCache()
    a = cache.get("planar", controller="none", weights=[1, 1, 1], **SHORT)
    b = cache.get("planar", controller="none", weights=[1.0, 1.0, 1.0], **SHORT)
    assert a is b and len(cache) == 1


def test_cli_has_a_flag_for_every_setting_and_builds_the_same_settings():
    from amsip_pin.apps.cli import _settings_from_args

    parser = build_parser()
    sub = parser._subparsers._group_actions[0].choices["simulate"]  # type: ignore[union-attr]
    dests = {a.dest for a in sub._actions}
    assert set(SimSettings.field_names()) <= dests
    args = parser.parse_args(
        ["simulate", "--scenario", "planar", "--controller", "multi-preview", "--K-v", "1.5",
         "--weights", "1", "2", "1", "--mask", "auto", "--ga-options", '{"mutation_std": 0.1}',
         "--allow-unstable", "--n-preview", "3", "--duration-s", "0.6"]
    )  # fmt: skip
    assert _settings_from_args(args) == SimSettings(
        scenario="planar", controller="multi-preview", K_v=1.5, weights=[1, 2, 1], mask="auto",
        ga_options={"mutation_std": 0.1}, allow_unstable=True, duration_s=0.6,
    )  # fmt: skip
    assert _settings_from_args(parser.parse_args(["simulate"])) == SimSettings()


def test_version_1_run_files_still_load():
    run = ap.load_run(DATA / "run_v1_planar.npz")
    assert run.settings["controller"] == "multi-preview"
    assert run.resolved["K_v"] == 2.0 and run.resolved["robot"] == "planar4"
    assert run.v is None and run.tau is None
    assert run.q.shape == (11, 4)
    # the same run made today has the same arrays, up to the last bits (since issue 13 the
    # control law's kinematics run compiled, in another floating-point order)
    today = ap.simulate("planar", controller="multi-preview", duration_s=0.3, n_preview=2)
    for name, arr in run.arrays().items():
        np.testing.assert_allclose(arr, today.arrays()[name], rtol=1e-12, atol=1e-12)


def test_optional_arrays_round_trip_and_unknown_formats_are_refused(tmp_path):
    import dataclasses
    import zipfile

    run = ap.simulate("planar", controller="none", **SHORT)
    T, n = run.q.shape
    v = np.linspace(0, 1, T * n).reshape(T, n)
    with_v = dataclasses.replace(run, v=v)
    back = ap.load_run(with_v.save(tmp_path / "v.npz"))
    np.testing.assert_array_equal(back.v, v)
    assert back.tau is None
    # a file of a newer format is refused with the formats this version reads
    path = tmp_path / "future.npz"
    with zipfile.ZipFile(tmp_path / "v.npz") as src, zipfile.ZipFile(path, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "metadata.json":
                meta = json.loads(data)
                meta["format"] = "amsip_pin.run/99"
                data = json.dumps(meta).encode()
            dst.writestr(item, data)
    with pytest.raises(
        ap.RunFileError, match="run/99.*run/1 \\| amsip_pin.run/2 \\| amsip_pin.run/3"
    ):
        ap.load_run(path)


def _rewrite(src_path, dst_path, fmt, drop=()):
    """A copy of a run file with another format string and without some arrays."""
    import zipfile

    with zipfile.ZipFile(src_path) as src, zipfile.ZipFile(dst_path, "w") as dst:
        for item in src.infolist():
            if item.filename.removesuffix(".npy") in drop:
                continue
            data = src.read(item)
            if item.filename == "metadata.json":
                meta = json.loads(data)
                meta["format"] = fmt
                data = json.dumps(meta).encode()
            dst.writestr(item, data)
    return dst_path


def test_format_3_records_the_whole_body_distances_and_format_2_still_loads(tmp_path):
    run = ap.simulate("straight", controller="none", duration_s=0.3)
    assert run.clearance.shape == run.self_clearance.shape == run.t.shape
    assert np.all(run.clearance > 0) and np.all(run.self_clearance > 0)
    path = run.save(tmp_path / "run.npz")
    back = ap.load_run(path)
    np.testing.assert_array_equal(back.clearance, run.clearance)
    np.testing.assert_array_equal(back.self_clearance, run.self_clearance)
    with np.load(path) as npz, zipfile.ZipFile(path) as zf:
        assert {"clearance.npy", "self_clearance.npy"} <= set(zf.namelist())
        assert json.loads(zf.read("metadata.json"))["format"] == "amsip_pin.run/3"
        assert npz["clearance"].dtype == np.float64
    assert back.resolved["collision"]["source"] == "urdf"
    old = _rewrite(path, tmp_path / "v2.npz", "amsip_pin.run/2", ("clearance", "self_clearance"))
    v2 = ap.load_run(old)
    assert v2.clearance is None and v2.self_clearance is None
    np.testing.assert_array_equal(v2.q, run.q)
    from amsip_pin.sim.metrics import min_clearance, run_metrics

    assert min_clearance(v2) == float(run.dist.min())  # before format 3: the link capsules
    assert min_clearance(back) == float(run.clearance.min())
    # the sweeps' metric is the whole body's
    assert run_metrics(run)["min_clearance_m"] == float(run.clearance.min())


def test_a_registered_scenario_is_named_by_settings():
    from amsip_pin.scenarios.library import SCENARIO_REGISTRY

    def build(speed_m_s: float = 0.05) -> ap.Scenario:
        sc = ap.scenario("planar", speed_m_s=speed_m_s)
        return ap.Scenario("planar-mine", sc.robot, sc.scene, sc.path, sc.q0, sc.duration_s,
                           {"speed_m_s": speed_m_s})  # fmt: skip

    ap.register_scenario("planar-mine", build, overrides=("speed_m_s",))
    try:
        s = SimSettings(scenario="planar-mine", scenario_overrides={"speed_m_s": 0.04},
                        controller="none", **SHORT)  # fmt: skip
        run = ap.simulate(s)
        ref = ap.simulate(ap.scenario("planar", speed_m_s=0.04), controller="none", **SHORT)
        np.testing.assert_array_equal(run.q, ref.q)
        with pytest.raises(ap.SettingError, match="scenario name"):
            ap.register_scenario("straight", build)
    finally:
        SCENARIO_REGISTRY.remove("planar-mine")


def test_registries_refuse_a_taken_name_and_list_the_names_of_an_unknown_one():
    from amsip_pin.control.base import LAWS
    from amsip_pin.estimation.base import PREDICTORS

    with pytest.raises(ap.SettingError, match="controller name"):
        LAWS.add("none", law_class("none"))
    with pytest.raises(ap.SettingError, match="none | multi-preview | predictive | gradient"):
        law_class("pid")
    with pytest.raises(ap.SettingError, match="paper | lagrange | kalman | lsq | model"):
        PREDICTORS["spline"]


def test_the_prediction_form_alias_resolves_to_one_key_and_overrides_are_checked():
    exact = SimSettings(prediction_form="exact")
    assert exact.predictor == "lagrange" and exact.prediction_form is None
    assert exact.key() == SimSettings(predictor="lagrange").key()
    assert SimSettings(prediction_form="paper").key() == SimSettings().key()
    assert exact.replace(predictor="paper").predictor == "paper"
    with pytest.raises(ap.SettingError, match="scenario override"):
        SimSettings(scenario_overrides={"nonsense": 1})


def test_simulate_takes_settings_by_keyword_only():
    """The legacy positional form is gone: a second positional argument is a TypeError."""
    with pytest.raises(TypeError):
        ap.simulate("planar", "multi-preview", **SHORT)


def test_controller_settings_are_the_slice_of_the_sim_settings():
    s = SimSettings(controller="multi-preview", prediction_form="exact", weights=[1, 2, 3],
                    plant="dynamic", ga_options={"immigrants": 2})  # fmt: skip
    cs = s.controller_settings()
    assert isinstance(cs, ap.ControllerSettings)
    assert cs.to_dict() == {k: v for k, v in s.to_dict().items() if k in cs.field_names()}
    assert set(cs.field_names()) < set(SimSettings.field_names())
    assert ap.ControllerSettings.from_dict(cs.to_dict()) == cs
    assert cs.predictor == s.predictor == "lagrange" and cs.prediction_form is None
    assert s.plant_settings().servo_rate_hz == 1000.0
    with pytest.raises(ap.SettingError, match="plant"):
        ap.ControllerSettings.from_dict({"plant": "dynamic"})
    with pytest.raises(ap.SettingError, match="K_p"):
        ap.ControllerSettings(K_p=-1.0)
