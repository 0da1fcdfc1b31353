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


# ----- issue 14: every class of bad input is refused with an AmsipError naming it ----------

BAD_ANGLES = {
    "complex": np.full(7, 0.3 + 2j),
    "strings": np.array(["0.3"] * 7),
    "string list": ["0.3"] * 7,
    "bools": np.ones(7, bool),
    "datetimes": np.arange(7).astype("datetime64[s]"),
    "timedeltas": np.arange(7).astype("timedelta64[s]"),
    "objects": [object()] * 7,
    "None": None,
    "dict": {"q": 1},
    "ragged": [[0.0] * 7, [0.0] * 6],
}


@pytest.mark.parametrize("label", sorted(BAD_ANGLES))
@pytest.mark.parametrize(
    "fn",
    [
        ap.amsi,
        ap.shape_indices,
        ap.manipulability,
        ap.avoidance_matrices,
        ap.avoidance_ellipsoids,
        lambda r, q: ap.amsip(r, q, ap.Scene([ap.Sphere((1, 0, 0), 0.1)])),
        lambda r, q: r.kinematics(q),
        lambda r, q: r.jacobian(q),
        lambda r, q: ap.PopulationEvaluator(r, backend="numpy").evaluate(q),
        lambda r, q: ap.PopulationEvaluator(r, backend="numba").evaluate(q),
    ],
)
def test_angles_must_be_real_numbers(robot, fn, label):
    """Complex numbers (the imaginary part was dropped), strings, bools, datetimes and
    objects are refused as angles, naming the dtype."""
    with pytest.raises(ap.ShapeError, match="q must"):
        fn(robot, BAD_ANGLES[label])


def test_real_number_kinds_are_accepted(robot):
    q = np.full(7, 0.3)
    ref = ap.amsi(robot, q)
    for same in ([0.3] * 7, np.array([0.3] * 7, object), [np.float64(0.3)] * 7):
        assert ap.amsi(robot, same) == ref
    assert ap.amsi(robot, np.zeros(7, np.int64)) == ap.amsi(robot, np.zeros(7))


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_empty_population_is_refused_on_both_backends(robot, backend):
    ev = ap.PopulationEvaluator(robot, backend=backend)
    with pytest.raises(ap.ShapeError, match="P >= 1"):
        ev.evaluate(np.zeros((0, 7)))
    with pytest.raises(ap.ShapeError, match="P >= 1"):
        ev.repair(np.zeros((0, 7)), np.zeros((0, 3)))
    with pytest.raises(ap.ShapeError, match="P >= 1"):
        ap.amsi(robot, np.zeros((0, 7)))


BAD_PRIMITIVES = {
    "Sphere center strings": lambda: ap.Sphere(center=["1", "2", "3"], radius=0.1),
    "Sphere radius bool": lambda: ap.Sphere(center=(0, 0, 0), radius=True),
    "Sphere center bools": lambda: ap.Sphere(center=(True, False, True), radius=0.1),
    "Box size bools": lambda: ap.Box(center=(0, 0, 0), size=(True, True, True)),
    "Box rotation str": lambda: ap.Box(center=(0, 0, 0), size=(1, 1, 1), rotation="abc"),
    "Capsule radius str": lambda: ap.Capsule(a=(0, 0, 0), b=(0, 0, 1), radius="0.1"),
    "Capsule complex": lambda: ap.Capsule(a=(0, 0, 1j), b=(0, 0, 1), radius=0.1),
    "Scene rho bool": lambda: ap.Scene([], rho=True),
    "Sphere overflow": lambda: ap.Sphere(center=(1e308, 1e308, 1e308), radius=1e308),
    "Box overflow": lambda: ap.Box(center=(1e308, -1e308, 0), size=(1, 1, 1)),
    "Capsule overflow": lambda: ap.Capsule(a=(1e308, 0, 0), b=(-1e308, 0, 0), radius=1),
    "Box size overflow": lambda: ap.Box(center=(0, 0, 0), size=(1e200, 1, 1)),
}


@pytest.mark.parametrize("label", sorted(BAD_PRIMITIVES))
def test_primitives_of_real_bounded_numbers(label):
    with pytest.raises(ap.SceneError, match="must be"):
        BAD_PRIMITIVES[label]()


def test_scene_distances_stay_finite_at_the_coordinate_bound(robot):
    from amsip_pin.avoidance.scene import SCENE_MAX_M

    far = ap.Scene([ap.Box((SCENE_MAX_M,) * 3, (SCENE_MAX_M,) * 3), ap.Sphere((0, 0, -1), 0.1)])
    d = ap.link_distances(robot, np.zeros(7), far)
    assert np.all(np.isfinite(d))


BAD_SETTINGS = {
    "task_axes ()": lambda sc: ap.load_robot("pa10", task_axes=()),
    "link_frames []": lambda sc: ap.load_robot("pa10", link_frames=[]),
    "link_frames [] planar4": lambda sc: ap.load_robot("planar4", link_frames=[]),
    "link_radii bool": lambda sc: ap.load_robot("pa10", link_radii=True),
    "link_radii str": lambda sc: ap.load_robot("pa10", link_radii="0.1"),
    "link_lengths bools": lambda sc: ap.load_robot("planar4", link_lengths=[True] * 3),
    "link_lengths overflow": lambda sc: ap.load_robot("planar4", link_lengths=[1e300] * 2),
    "weights 0 0 0": lambda sc: ap.simulate(sc, controller="multi-preview", weights=[0, 0, 0]),
    "weights bools": lambda sc: ap.simulate(sc, controller="multi-preview", weights=[True] * 3),
    "noise bool": lambda sc: ap.simulate(sc, noise_std=True),
    "K_v bool": lambda sc: ap.simulate(sc, K_v=True),
    "allow_unstable 1": lambda sc: ap.simulate(sc, allow_unstable=1),
    "back_and_forth 1": lambda sc: ap.scenario("straight", back_and_forth=1),
    "K_v overflow": lambda sc: ap.SimSettings(controller="multi-preview", K_v=1e308),
    "preview overflow": lambda sc: ap.SimSettings(h_s=0.03, preview_s=1e306),
    "duration / h overflow": lambda sc: ap.SimSettings(h_s=1e-320, duration_s=1e300),
    "servo rate 1e12": lambda sc: ap.SimSettings(plant="dynamic", servo_rate_hz=1e12),
    "n_preview 1e11": lambda sc: ap.SimSettings(n_preview=10**11),
    "Predictor h str": lambda sc: ap.Predictor(1, "a", 0.3),
    "Predictor h bool": lambda sc: ap.Predictor(1, True, 0.3),
    "Predictor order bool": lambda sc: ap.Predictor(True, 0.03, 0.3),
    "Predictor a overflow": lambda sc: ap.Predictor(2, 1e-300, 0.3),
    "noise_gain a str": lambda sc: ap.noise_gain(1, "a"),
    "noise_gain a complex": lambda sc: ap.noise_gain(1, 1j),
    "noise_gain a nan": lambda sc: ap.noise_gain(2, np.nan),
    "LinePath str": lambda sc: ap.LinePath("a", "b", 1.0),
    "LinePath overflow": lambda sc: ap.LinePath((0, 0, 0), (1e308, 0, 0), 1.0),
    "LinePath mode": lambda sc: ap.LinePath((0, 0, 0), (1, 0, 0), 1.0, mode="twice"),
    "ArcPath radius str": lambda sc: ap.ArcPath((0, 0, 0), "r", (1, 0, 0), (0, 1, 0), 0, 1, 1),
    "LinkSegment radius str": lambda sc: ap.LinkSegment("a", "b", "r"),
    "random_q size str": lambda sc: sc.robot.random_q(np.random.default_rng(0), "a"),
    "sweep spec int": lambda sc: ap.sweep(3, "/tmp/never-written"),
}


@pytest.mark.parametrize("label", sorted(BAD_SETTINGS))
def test_bad_settings_raise_an_amsip_error(label, straight):
    with pytest.raises(ap.AmsipError) as info:
        BAD_SETTINGS[label](straight)
    assert len(str(info.value)) > 10


def test_weights_all_zero_checked_before_use(straight):
    with pytest.raises(ap.SettingError, match="not all 0"):
        ap.SimSettings(controller="multi-preview", weights=[0, 0, 0])


@pytest.mark.parametrize(
    "kw",
    [
        dict(duration_s=1e7),
        dict(h_s=1e-9, preview_s=3e-9, duration_s=100.0),
        dict(controller="multi-preview", population=10**9, duration_s=0.3),
    ],
)
def test_runs_too_large_for_memory_are_refused_before_allocating(straight, kw):
    with pytest.raises(ap.ResourceError, match=r"GiB .*allowed"):
        ap.simulate(straight, **{"controller": "none", **kw})


def test_a_ga_too_large_for_memory_is_refused_before_allocating():
    """OneStepGA(population=10**9) raised numpy's MemoryError (or took the machine)."""
    with pytest.raises(ap.ResourceError, match=r"GA of 3 x 1000000000 .*lower population"):
        ap.OneStepGA(ap.load_robot("pa10"), None, n_preview=3, population=10**9)


@pytest.mark.parametrize("overrides", ["abc", [("n_elite", 1)], 3])
def test_ga_option_overrides_must_be_a_dict(overrides):
    with pytest.raises(ap.SettingError, match="a dict of GAOptions fields"):
        ap.GAOptions.merged(None, overrides)


def test_memory_estimate_matches_the_recorded_arrays(straight):
    from amsip_pin.sim.settings import run_bytes

    run = ap.simulate(ap.scenario("planar"), controller="none", duration_s=0.3)
    n, p, m, k = 4, 3, 2, 3
    recorded = sum(a.nbytes for a in (run.t, run.q, run.q_meas, run.q_pred, run.q_tilde, run.v))
    assert recorded <= run_bytes(len(run.t) - 1, n, p, m, k) <= 10 * recorded


# ----- no silent divergence -------------------------------------------------------------------


def test_divergent_run_stops_naming_step_and_setting(straight):
    """multi-preview at K_v = 1e6 /s, unlimited, returned angles of 4e43 rad; now it stops
    (with the joint limits, the default, it stays within them: test_limits)."""
    with pytest.raises(ap.DivergenceError, match=r"step \d+ .*K_v=1e\+06") as info:
        ap.simulate(straight, controller="multi-preview", K_v=1e6, duration_s=1.0, limits="none")
    assert info.value.step >= 1 and info.value.t == pytest.approx(info.value.step * 0.03)


def test_guard_limits_and_non_finite():
    from amsip_pin.sim.divergence import DivergenceGuard

    g = DivergenceGuard(
        lo=np.array([-3.0]),
        hi=np.array([3.0]),
        joints=("j1",),
        h_s=0.01,
        gains=(("K_v", 500.0), ("K_p", 10.0)),
        check_limits=True,
    )
    g.check(1, np.array([2.9]))
    with pytest.raises(ap.DivergenceError, match="step 7 .*'j1' reached 3.5.*lower K_v"):
        g.check(7, np.array([3.5]))
    noisy = DivergenceGuard(g.lo, g.hi, g.joints, 1e-4, g.gains, True, noise_std=1.0)
    with pytest.raises(ap.DivergenceError, match="lower noise_std"):
        noisy.check(7, np.array([3.5]))
    with pytest.raises(ap.DivergenceError, match="non-finite"):
        g.check(2, np.array([np.nan]))
    lax = DivergenceGuard(g.lo, g.hi, g.joints, g.h_s, g.gains, check_limits=False)
    lax.check(3, np.array([1e5]))  # allow_unstable: only beyond Q_MAX or non-finite
    with pytest.raises(ap.DivergenceError, match="beyond"):
        lax.check(3, np.array([1e9]))
    with pytest.raises(ap.DivergenceError, match="non-finite"):
        lax.check(3, np.array([np.inf]))


def test_sweep_row_of_a_divergent_run_is_diverged():
    from amsip_pin.apps.sweeps.runner import run_row

    s = ap.SimSettings(controller="multi-preview", K_v=1e6, duration_s=0.3, limits="none")
    row = run_row(s.to_dict())
    assert row["status"] == "diverged" and "DivergenceError" in row["error"]


# ----- issue 18: inputs a new user tried ----------------------------------------------------

ONE_JOINT_URDF = """<?xml version="1.0"?>
<robot name="one">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="3" effort="10"/>
  </joint>
  <link name="link1"/>
  <joint name="hand_joint" type="fixed">
    <parent link="link1"/><child link="hand"/><origin xyz="0.2 0 0"/>
  </joint>
  <link name="hand"/>
</robot>
"""


def test_a_one_joint_urdf_loads_or_says_which_task_axes(tmp_path):
    """One revolute joint (pinocchio returns its 6 x 1 Jacobians as vectors of 6): the hand
    moves on a circle in x-y, a 1-D subspace of two axes, so the default detection asks for
    task_axes; with one axis the robot loads and its quantities are the closed forms."""
    path = tmp_path / "one.urdf"
    path.write_text(ONE_JOINT_URDF)
    with pytest.raises(ap.RobotLoadError, match=r"1-D subspace.*pass task_axes="):
        ap.load_robot(path, link_frames=["link1"], hand_frame="hand")
    robot = ap.load_robot(path, link_frames=["hand"], hand_frame="hand", task_axes=(1,))
    q = np.array([[0.3], [-1.2]])
    np.testing.assert_allclose(robot.hand_position(q), 0.2 * np.sin(q), atol=1e-15)
    np.testing.assert_allclose(robot.jacobian(q), 0.2 * np.cos(q)[:, :, None], atol=1e-15)
    np.testing.assert_allclose(ap.manipulability(robot, q), 0.2 * np.abs(np.cos(q[:, 0])))
    assert robot.generic_ranks == (0,)  # no redundancy: no avoidance manipulability
    np.testing.assert_array_equal(ap.amsi(robot, q), [0.0, 0.0])


def test_a_joint_with_limits_minus_zero_to_minus_zero_samples(tmp_path):
    """lower = upper = -0.0 once made numpy's uniform refuse the range (high - low < 0)."""
    path = tmp_path / "zero.urdf"
    path.write_text(ONE_JOINT_URDF.replace('lower="-3" upper="3"', 'lower="-0.0" upper="-0.0"'))
    robot = ap.load_robot(path, link_frames=["hand"], hand_frame="hand", task_axes=(1,))
    np.testing.assert_array_equal(robot.random_q(np.random.default_rng(0), 3), np.zeros((3, 1)))
