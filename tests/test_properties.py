"""Property-based tests (hypothesis) of issue 14.

1. Random dtypes, shapes and values into the public functions: a correct result or an
   `AmsipError`, never any other exception (nor a warning turned into one).
2. Random serial chains (random joint types, axes and offsets, URDFs written to a tmp dir):
   the compiled `PopulationEvaluator` equals the numpy reference (`ap.amsi`,
   `ap.shape_indices`, `Robot.kinematics`) and the numpy backend.

Budget: every test is derandomized (the same examples on every run, no example database),
deadline=None, and bounded by `max_examples` (see each `settings`); set the environment
variable AMSIP_HYPOTHESIS_SCALE (default 1) to multiply every budget, e.g. for a nightly run.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import amsip_pin as ap
from amsip_pin.kinematics.robot import Q_MAX

SCALE = int(os.environ.get("AMSIP_HYPOTHESIS_SCALE", "1"))


def budget(examples: int) -> settings:
    return settings(
        max_examples=examples * SCALE,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )


@pytest.fixture(scope="module")
def pa10() -> ap.Robot:
    return ap.load_robot("pa10")


# ----- 1. any input: a result or an AmsipError ---------------------------------------------

DTYPES = st.sampled_from(
    ["float64", "float32", "int64", "uint8", "bool", "complex128", "U3", "datetime64[s]", "O"]
)


@st.composite
def arrays(draw, n: int = 7):
    """Arrays of any dtype, of shape (n,), (P, n) or anything else, with any values."""
    dtype = np.dtype(draw(DTYPES))
    shape = draw(
        st.one_of(
            st.just((n,)),
            st.tuples(st.integers(0, 4), st.just(n)),
            hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=8),
        )
    )
    if dtype.kind == "O":
        return np.array(draw(st.lists(st.one_of(st.none(), st.text(max_size=2), st.floats()))))
    if dtype.kind == "f":
        elements = st.floats(width=dtype.itemsize * 8, allow_nan=True, allow_infinity=True)
    else:
        elements = None
    return draw(hnp.arrays(dtype, shape, elements=elements))


def _result_or_amsip_error(fn, *args):
    """Call fn; return its result, or None when it raised an AmsipError. Any other exception
    (or a numpy warning, made an error here) fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise", under="ignore"):
            try:
                return fn(*args)
            except ap.AmsipError as exc:
                assert str(exc)
                return None


Q_FUNCTIONS = {
    "amsi": ap.amsi,
    "shape_indices": ap.shape_indices,
    "manipulability": ap.manipulability,
    "avoidance_matrices": ap.avoidance_matrices,
    "avoidance_ellipsoids": ap.avoidance_ellipsoids,
    "amsip": lambda r, q: ap.amsip(r, q, ap.Scene([ap.Sphere((0.5, 0, 0.5), 0.1)])),
    "link_distances": lambda r, q: ap.link_distances(
        r, q, ap.Scene([ap.Box((0, 0.5, 0), (1, 1, 1))])
    ),
    "kinematics": lambda r, q: r.kinematics(q),
    "jacobian": lambda r, q: r.jacobian(q),
    "frame_position": lambda r, q: r.frame_position(q, "elbow"),
    "hand_position": lambda r, q: r.hand_position(q),
    "evaluate numpy": lambda r, q: ap.PopulationEvaluator(r, backend="numpy").evaluate(q),
    "evaluate numba": lambda r, q: ap.PopulationEvaluator(r, backend="numba").evaluate(q),
}


VALID_ANGLES = hnp.arrays(
    np.float64,
    st.one_of(st.just((7,)), st.tuples(st.integers(1, 4), st.just(7))),
    elements=st.floats(-10.0, 10.0),
)


@pytest.mark.parametrize("name", sorted(Q_FUNCTIONS))
@budget(40)
@given(q=st.one_of(arrays(), VALID_ANGLES))
def test_any_angles_give_a_result_or_an_amsip_error(pa10, name, q):
    out = _result_or_amsip_error(Q_FUNCTIONS[name], pa10, q)
    valid = q.dtype.kind in "iuf" and q.shape[-1:] == (7,) and q.ndim in (1, 2) and q.size
    if valid:
        qf = q.astype(float)
        valid = np.all(np.isfinite(qf)) and np.all(np.abs(qf) <= Q_MAX)
    if out is None:  # refused: only what is not real angles |q| <= Q_MAX of shape (n,)/(P, n)
        assert not valid
        return
    assert valid
    if name == "amsi":  # correct: equals the compiled evaluator (at a singular q, w is the
        # square root of a product of rounding-level eigenvalues: ~1e-10 apart, hence atol)
        ev = ap.PopulationEvaluator(pa10, backend="numba").evaluate(q)
        np.testing.assert_allclose(ev.amsi, out, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@budget(40)
@given(targets=arrays(3))
def test_any_repair_targets_give_a_result_or_an_amsip_error(pa10, backend, targets):
    ev = ap.PopulationEvaluator(pa10, backend=backend)
    q0 = np.full(7, 0.3)
    out = _result_or_amsip_error(ev.repair, q0, targets)
    if out is not None:
        assert np.all(np.isfinite(out)) and out.shape in ((7,), (1, 7))
        assert np.all(out >= pa10.lower) and np.all(out <= pa10.upper)


@budget(60)
@given(a=arrays(3), b=arrays(3), radius=st.one_of(st.floats(), st.booleans(), st.text(max_size=2)))
def test_any_primitive_values_give_a_primitive_or_an_amsip_error(pa10, a, b, radius):
    for make in (
        lambda: ap.Sphere(a, radius),
        lambda: ap.Box(a, b),
        lambda: ap.Capsule(a, b, radius),
        lambda: ap.Scene([], rho=radius),
    ):
        prim = _result_or_amsip_error(make)
        if isinstance(prim, ap.Sphere | ap.Box | ap.Capsule):
            d = _result_or_amsip_error(ap.link_distances, pa10, np.zeros(7), ap.Scene([prim]))
            assert d is not None and np.all(np.isfinite(d)) and np.all(d >= 0)


SETTING_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**12), 10**12),
    st.floats(),
    st.complex_numbers(),
    st.text(max_size=3),
    st.lists(st.floats(), max_size=4),
)
FIELDS = [
    "preview_s",
    "n_preview",
    "h_s",
    "noise_std",
    "seed",
    "duration_s",
    "K_v",
    "K_p",
    "weights",
    "mask",
    "allow_unstable",
    "population",
    "gradient_gain",
    "order",
    "controller",
    "predictor",
    "plant",
    "servo_bandwidth_hz",
]


@budget(150)
@given(name=st.sampled_from(FIELDS), value=SETTING_VALUES)
def test_any_setting_value_gives_settings_or_an_amsip_error(name, value):
    s = _result_or_amsip_error(lambda: ap.SimSettings(**{name: value}))
    if s is not None:  # accepted: its derived quantities are finite
        assert np.isfinite(s.h_s) and np.all(np.isfinite(s.preview_offsets()))
        assert np.all(np.isfinite(s.raw_weights()))


@budget(60)
@given(
    order=st.one_of(st.integers(-1, 3), st.booleans(), st.floats()),
    a=st.one_of(st.floats(), arrays(3), st.text(max_size=2)),
)
def test_noise_gain_any_input(order, a):
    out = _result_or_amsip_error(ap.noise_gain, order, a)
    if out is not None:
        assert np.all(np.isfinite(out)) and np.all(out >= 1.0 - 1e-12)


# ----- 2. random serial chains: compiled evaluator == numpy reference ------------------------

KINDS = st.sampled_from(["revolute", "continuous", "prismatic"])


@st.composite
def chains(draw):
    """URDF text of a random serial chain: 3..7 joints with random types, axes (unit
    vectors, world-aligned or not), origins (offsets, rotations); fixed link-point frames."""
    n = draw(st.integers(3, 7))
    coord = st.floats(-0.4, 0.4, allow_nan=False)
    angle = st.floats(-np.pi, np.pi, allow_nan=False)
    parts = ['<?xml version="1.0"?>\n<robot name="random">\n  <link name="l0"/>\n']
    for i in range(1, n + 1):
        kind = draw(KINDS)
        axis = np.array(
            draw(
                st.one_of(
                    st.sampled_from([(1, 0, 0), (0, 1, 0), (0, 0, 1)]),
                    st.tuples(coord, coord, coord),
                )
            ),
            float,
        )
        assume(np.linalg.norm(axis) > 0.1)
        xyz = draw(st.tuples(coord, coord, st.floats(0.05, 0.4)))
        rpy = draw(st.tuples(angle, angle, angle))
        lo = draw(st.floats(-3.0, 0.0))
        hi = draw(st.floats(0.1, 3.0))
        limit = (
            ""
            if kind == "continuous"
            else f'<limit lower="{lo!r}" upper="{hi!r}" effort="1" velocity="1"/>'
        )
        parts.append(
            f'  <joint name="j{i}" type="{kind}"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<origin xyz="{" ".join(map(repr, xyz))}" rpy="{" ".join(map(repr, rpy))}"/>'
            f'<axis xyz="{" ".join(map(repr, axis.tolist()))}"/>{limit}</joint>\n'
            f'  <link name="l{i}"/>\n'
        )
    tip = draw(st.tuples(coord, coord, coord))
    parts.append(
        f'  <joint name="tip" type="fixed"><parent link="l{n}"/><child link="hand"/>'
        f'<origin xyz="{" ".join(map(repr, tip))}"/></joint>\n  <link name="hand"/>\n</robot>\n'
    )
    links = sorted(draw(st.sets(st.integers(1, n - 1), min_size=1, max_size=3)))
    return "".join(parts), [f"l{i}" for i in links]


@budget(25)
@given(chain=chains(), seed=st.integers(0, 2**16))
def test_random_chains_compiled_evaluator_equals_reference(tmp_path_factory, chain, seed):
    text, links = chain
    path = Path(tmp_path_factory.mktemp("chain")) / "chain.urdf"
    path.write_text(text)
    try:
        robot = ap.load_robot(path, link_frames=links, hand_frame="hand")
    except ap.RobotLoadError as exc:  # a chain whose hand moves in a tilted subspace
        assert "task_axes" in str(exc)
        assume(False)
        return
    Q = robot.random_q(np.random.default_rng(seed), 16)
    ev = ap.PopulationEvaluator(robot, backend="numba").evaluate(Q)
    ref = ap.PopulationEvaluator(robot, backend="numpy").evaluate(Q)
    kin = robot.kinematics(Q)
    np.testing.assert_allclose(ev.r_hand, kin.r_hand[:, list(robot.task_axes)], atol=1e-12)
    # shape indices: products of singular values, ill-conditioned near singularities
    np.testing.assert_allclose(ev.amsi, ap.amsi(robot, Q), rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(ev.amsi, ref.amsi, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(ev.amsip, ref.amsip, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(ev.w, ap.shape_indices(robot, Q), rtol=1e-7, atol=1e-8)


CONSTRUCTORS = {
    "GAOptions": lambda k, v: ap.GAOptions(**{k: v}),
    "scenario": lambda k, v: ap.scenario("planar", **{k: v}),
    "load_robot planar4": lambda k, v: ap.load_robot("planar4", **{k: v}),
    "LinePath": lambda k, v: ap.LinePath(
        **{"start": (0, 0), "end": (1, 0), "duration_s": 1.0, k: v}
    ),
    "Predictor": lambda k, v: ap.Predictor(**{"order": 1, "h_s": 0.03, "preview_s": 0.3, k: v}),
}
KEYS = {
    "GAOptions": ["crossover_rate", "blend_alpha", "mutation_std", "tournament", "repair_tol"],
    "scenario": ["speed_m_s", "back_and_forth", "duration_s"],
    "load_robot planar4": ["link_lengths", "link_radii", "task_axes", "link_frames"],
    "LinePath": ["start", "end", "duration_s", "mode"],
    "Predictor": ["order", "h_s", "preview_s", "n_preview", "form"],
}


@pytest.mark.parametrize("what", sorted(CONSTRUCTORS))
@budget(40)
@given(data=st.data(), value=SETTING_VALUES)
def test_any_constructor_value_gives_an_object_or_an_amsip_error(what, data, value):
    key = data.draw(st.sampled_from(KEYS[what]))
    _result_or_amsip_error(CONSTRUCTORS[what], key, value)


# ----- 3. every chain shape, 1 to 12 joints: a robot and values, or an AmsipError -----------


@st.composite
def any_chains(draw):
    """URDF text of any serial chain of 1..12 movable joints (revolute, continuous,
    prismatic; any axis, origin and limits, zero-width limits included), fixed joints
    between them, a hand; link frames any non-empty subset of the links and the hand;
    task axes detected or any drawn subset."""
    n = draw(st.integers(1, 12))
    coord = st.floats(-0.4, 0.4, allow_nan=False)
    angle = st.floats(-np.pi, np.pi, allow_nan=False)
    axis_s = st.one_of(
        st.sampled_from([(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1)]),
        st.tuples(coord, coord, coord).filter(lambda a: np.linalg.norm(a) > 0.1),
    )
    parts = ['<?xml version="1.0"?>\n<robot name="any">\n  <link name="l0"/>\n']
    parent, links = "l0", []
    for i in range(1, n + 1):
        if draw(st.booleans()) and draw(st.booleans()):  # a fixed joint before this one
            offset = " ".join(map(repr, draw(st.tuples(coord, coord, coord))))
            parts.append(
                f'  <joint name="f{i}" type="fixed"><parent link="{parent}"/>'
                f'<child link="m{i}"/><origin xyz="{offset}"/></joint>\n  <link name="m{i}"/>\n'
            )
            parent = f"m{i}"
        kind = draw(KINDS)
        xyz = draw(st.tuples(coord, coord, coord))
        rpy = draw(st.tuples(angle, angle, angle))
        lo = draw(st.floats(-3.0, 0.0))
        hi = draw(st.one_of(st.just(lo), st.floats(0.0, 3.0)))
        limit = (
            ""
            if kind == "continuous"
            else f'<limit lower="{lo!r}" upper="{hi!r}" effort="1" velocity="1"/>'
        )
        parts.append(
            f'  <joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="l{i}"/>'
            f'<origin xyz="{" ".join(map(repr, xyz))}" rpy="{" ".join(map(repr, rpy))}"/>'
            f'<axis xyz="{" ".join(map(repr, draw(axis_s)))}"/>{limit}</joint>\n'
            f'  <link name="l{i}"/>\n'
        )
        parent = f"l{i}"
        links.append(parent)
    tip = draw(st.tuples(coord, coord, coord))
    parts.append(
        f'  <joint name="tip" type="fixed"><parent link="{parent}"/><child link="hand"/>'
        f'<origin xyz="{" ".join(map(repr, tip))}"/></joint>\n  <link name="hand"/>\n</robot>\n'
    )
    frames = draw(st.lists(st.sampled_from([*links, "hand"]), min_size=1, max_size=4, unique=True))
    axes = draw(
        st.one_of(st.none(), st.lists(st.integers(0, 2), min_size=1, max_size=3, unique=True))
    )
    return "".join(parts), frames, None if axes is None else tuple(sorted(axes))


CHAIN_FUNCTIONS = {
    "amsi": ap.amsi,
    "manipulability": ap.manipulability,
    "shape_indices": ap.shape_indices,
    "amsip": lambda r, Q: ap.amsip(r, Q, ap.Scene([ap.Sphere((0.3, 0.1, 0.2), 0.05)])),
    "evaluate numba": lambda r, Q: ap.PopulationEvaluator(r, backend="numba").evaluate(Q).amsi,
    "evaluate numpy": lambda r, Q: ap.PopulationEvaluator(r, backend="numpy").evaluate(Q).amsi,
}


@budget(120)
@given(chain=any_chains(), seed=st.integers(0, 2**16))
def test_every_chain_shape_gives_a_robot_and_values_or_an_amsip_error(
    tmp_path_factory, chain, seed
):
    text, frames, axes = chain
    path = Path(tmp_path_factory.mktemp("chain")) / "chain.urdf"
    path.write_text(text)
    robot = _result_or_amsip_error(
        lambda: ap.load_robot(path, link_frames=frames, hand_frame="hand", task_axes=axes)
    )
    event(f"loaded: {robot is not None}")
    if robot is None:
        return
    event(f"loaded n = {robot.nq}, m = {robot.m}")
    assert robot.nq == text.count('type="revolute"') + text.count('type="continuous"') + (
        text.count('type="prismatic"')
    )
    Q = robot.random_q(np.random.default_rng(seed), 4)
    for name, fn in CHAIN_FUNCTIONS.items():
        for q in (Q[0], Q):
            out = _result_or_amsip_error(fn, robot, q)
            assert out is not None, name  # a loaded robot computes every quantity
            assert np.all(np.isfinite(out)) and np.shape(out)[: q.ndim - 1] == q.shape[:-1]


# ----- 4. every path at any time: its point and velocity, or an AmsipError -------------------

PATHS = {
    "line once": ap.LinePath((0.4, -0.3, 0.5), (0.1, 0.2, 0.8), 4.0),
    "line back-and-forth": ap.LinePath((0.65, -0.2), (0.65, 0.2), 2.0, mode="back-and-forth"),
    "arc": ap.ArcPath((0.55, 0.0, 0.48), 0.25, (1, 0, 0), (0, 0.6, 0.8), 0.3, -1.1, 3.0),
    **{f"scenario {name}": ap.scenario(name).path for name in ("straight", "planar", "curve")},
    "random scene": ap.random_scenes(1, robot="panda", seed=3)[0].path,
}
ANY_TIME = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.sampled_from([None, "1.0", True, np.nan, np.float32(np.inf), 1 + 2j, [0.5], ()]),
    arrays(1),
)


@pytest.mark.parametrize("name", sorted(PATHS))
@budget(60)
@given(t=ANY_TIME)
def test_any_path_at_any_time_gives_its_point_or_an_amsip_error(name, t):
    out = _result_or_amsip_error(PATHS[name], t)
    finite_real = False
    if isinstance(t, (int, float, np.floating, np.integer)) and not isinstance(t, bool):
        finite_real = bool(np.isfinite(float(t)))
    if out is None:
        assert not finite_real  # only a time that is not one finite real number is refused
        return
    assert finite_real
    r, v = out
    assert np.all(np.isfinite(r)) and np.all(np.isfinite(v)) and r.shape == v.shape


@pytest.mark.parametrize("name", sorted(PATHS))
def test_a_path_at_a_non_finite_time_names_the_time(name):
    """Held at their ends, the paths once answered t = nan or +-inf with an end point."""
    for t in (np.nan, np.inf, -np.inf):
        with pytest.raises(ap.SettingError, match="invalid t=.*; allowed: a finite time"):
            PATHS[name](t)
