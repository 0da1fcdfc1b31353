"""Bad input anywhere in the public API raises an AmsipError subclass (never a bare
TypeError/ValueError/AttributeError) whose message names the problem."""

import numpy as np
import pytest

import amsip_pin as ap


@pytest.fixture(scope="module")
def robot():
    return ap.load_robot("pa10")


@pytest.fixture(scope="module")
def straight():
    return ap.scenario("straight")


BAD_CALLS = {
    "load_robot task_axes str": lambda r, sc: ap.load_robot("pa10", task_axes="xy"),
    "load_robot link_lengths str": lambda r, sc: ap.load_robot("planar4", link_lengths=["a"]),
    "load_robot link_lengths nan": lambda r, sc: ap.load_robot(
        "planar4", link_lengths=[np.nan, 0.2]
    ),
    "amsi robot None": lambda r, sc: ap.amsi(None, np.zeros(7)),
    "amsi q str": lambda r, sc: ap.amsi(r, "abc"),
    "amsip scene list": lambda r, sc: ap.amsip(r, np.zeros(7), [1]),
    "Box size str": lambda r, sc: ap.Box(center=(0, 0, 0), size="abc"),
    "Sphere radius str": lambda r, sc: ap.Sphere(center=(0, 0, 0), radius="a"),
    "Sphere radius vector": lambda r, sc: ap.Sphere(center=(0, 0, 0), radius=[0.1, 0.2]),
    "Capsule a str": lambda r, sc: ap.Capsule(a="xyz", b=(0, 0, 1), radius=0.1),
    "Scene rho str": lambda r, sc: ap.Scene([], rho="a"),
    "Scene None": lambda r, sc: ap.Scene(None),
    "Scene of one primitive": lambda r, sc: ap.Scene(ap.Sphere(center=(0, 0, 0), radius=0.1)),
    "scenario speed str": lambda r, sc: ap.scenario("straight", speed_m_s="a"),
    "scenario duration inf": lambda r, sc: ap.scenario("straight", duration_s=np.inf),
    "simulate sc int": lambda r, sc: ap.simulate(5),
    "simulate seed -1": lambda r, sc: ap.simulate(sc, seed=-1),
    "simulate seed str": lambda r, sc: ap.simulate(sc, seed="a"),
    "simulate noise str": lambda r, sc: ap.simulate(sc, noise_std="0.1"),
    "simulate noise None": lambda r, sc: ap.simulate(sc, noise_std=None),
    "simulate n_preview str": lambda r, sc: ap.simulate(sc, n_preview="a"),
    "simulate weights str": lambda r, sc: ap.simulate(sc, weights=["a", "b", "c"]),
    "simulate mask str": lambda r, sc: ap.simulate(sc, mask="abcd"),
    "simulate ga_options key": lambda r, sc: ap.simulate(sc, ga_options={"foo": 1}),
    "simulate ga_options list": lambda r, sc: ap.simulate(sc, ga_options=[1]),
    "simulate K_v str": lambda r, sc: ap.simulate(sc, K_v="a"),
    "simulate K_p None": lambda r, sc: ap.simulate(sc, K_p=None),
    "simulate callback int": lambda r, sc: ap.simulate(sc, callback=3),
    "simulate duration < h": lambda r, sc: ap.simulate(sc, h_s=0.6, preview_s=0.6, duration_s=0.2),
    "GA q0 str": lambda r, sc: ap.OneStepGA(r, None, q0="abc"),
    "GA robot None": lambda r, sc: ap.OneStepGA(None, None),
    "GA step str": lambda r, sc: ap.OneStepGA(r, None, q0=np.zeros(7)).step("abc"),
    "GA solve str": lambda r, sc: ap.OneStepGA(r, None, q0=np.zeros(7)).solve("abc"),
    "evaluator robot None": lambda r, sc: ap.PopulationEvaluator(None),
    "repair tol str": lambda r, sc: ap.PopulationEvaluator(r).repair(
        np.zeros(7), np.zeros(3), tol="a"
    ),
    "repair tol negative": lambda r, sc: ap.PopulationEvaluator(r).repair(
        np.zeros(7), np.zeros(3), tol=-1
    ),
    "repair targets str": lambda r, sc: ap.PopulationEvaluator(r).repair(np.zeros(7), "abc"),
    "load_run None": lambda r, sc: ap.load_run(None),
}


@pytest.mark.parametrize("label", sorted(BAD_CALLS))
def test_bad_input_raises_an_amsip_error(label, robot, straight):
    with pytest.raises(ap.AmsipError) as info:
        BAD_CALLS[label](robot, straight)
    assert len(str(info.value)) > 10


@pytest.mark.filterwarnings("ignore:Duplicate name")
def test_run_file_with_foreign_metadata(tmp_path):
    import zipfile

    run = ap.simulate(ap.scenario("planar"), controller="none", duration_s=0.3)
    path = run.save(tmp_path / "run.npz")
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr("metadata.json", "[1, 2]")  # a later duplicate entry wins on read
    with pytest.raises(ap.RunFileError, match="metadata"):
        ap.load_run(path)
