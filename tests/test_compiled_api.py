"""The public functions' compiled path (backend="numba"; "auto", the default, is numba where
it imports) against the numpy reference (backend="numpy"), single and batched, on the PA10,
planar4, the Panda, the repository's PA10 URDF loaded by path and example-robot-data's xArm7
loaded by path; at random configurations and at and near singularities.

The avoidance matrices and the ellipsoids' radii are held to a bound from an error analysis
(`derived_bound`: condition number x eps x a constant for the operation count, configuration
by configuration). The other quantities' bound below is empirical:

Bound: |compiled - numpy| <= 1e-10 * scale, the scale of a quantity being its largest
magnitude over the batch (a matrix's largest entry). Relative to each value it cannot hold
where the value is a difference of much larger terms: the avoidance matrices and AMSI near
a hand singularity go through (J J^T + lambda^2 I)^-1, whose condition number reaches
|J|^2 / lambda^2 ~ 1e6, so the two paths' different (equally valid) operation orders differ
by ~1e-16 * 1e6 of the scale, not of the value; manipulability at a singularity is
sqrt(det) of a matrix whose determinant is rounding noise (both paths give ~1e-9 of the
scale, or 0). Those are compared to the scale, the rest value by value (1e-10 relative).
Where a shape index is exactly 0 (a degenerate avoidance ellipsoid, e.g. the PA10 stretched
straight up), both paths give sqrt(e_p) of rounding noise, ~sqrt(2.2e-16) = 1.5e-8 of the
scale: values below 1e-6 of the scale, and AMSI/AMSIP where one of their shape indices is
such a value, are held to 1e-7 of the scale. A configuration in the damping band (hand
Jacobian's s_min < 2 PINV_EPS; a random one of the 6-D task now and then) is compared to the
scale too: there w depends on lambda^2, whose relative error is that of 1 - s_min^2 / eps^2
(the PA10's pose at s_min = 0.98 eps: 9.5e-9 relative, 3.6e-11 of the scale).
"""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.exceptions import AmsipError
from amsip_pin.kinematics import _compiled
from amsip_pin.kinematics.linalg import PINV_EPS, damping
from amsip_pin.kinematics.robot import URDF_DIR, example_robot_data_dir

RTOL = 1e-10
#: Bound (relative to the scale) where the value itself is below 1e-6 of the scale.
DEGENERATE_TOL = 1e-7


def _scene():
    return ap.Scene(
        [
            ap.Box(center=(0.6, 0.0, 0.2), size=(0.3, 0.4, 0.4)),
            ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
            ap.Capsule(a=(0.3, -0.4, 0.0), b=(0.3, -0.4, 0.8), radius=0.05),
            ap.Cylinder(
                center=(-0.2, 0.4, 0.5),
                radius=0.06,
                height=0.3,
                rotation=((1.0, 0.0, 0.0), (0.0, 0.8, -0.6), (0.0, 0.6, 0.8)),
            ),
        ],
        rho=0.10,
    )


@pytest.fixture(scope="module")
def arms(robots):
    xarm = example_robot_data_dir() / "xarm_description" / "urdf" / "xarm7.urdf"
    return {
        **robots,
        "pa10-by-path": ap.load_robot(
            URDF_DIR / "pa10.urdf", link_frames=("elbow", "wrist"), hand_frame="hand"
        ),
        "xarm7-by-path": ap.load_robot(
            xarm, link_frames=("link3", "link5"), hand_frame="link_eef", link_radii=0.05
        ),
        # tasks with angular axes (the pose; the planar arm's position and heading)
        "panda-pose": ap.load_robot("panda", task_axes="pose"),
        "pa10-pose": ap.load_robot("pa10", task_axes="pose"),
        "planar4-heading": ap.load_robot("planar4", task_axes=(0, 1, 5)),
        "xarm7-pose": ap.load_robot(
            xarm,
            link_frames=("link3", "link5"),
            hand_frame="link_eef",
            link_radii=0.05,
            task_axes="pose",
        ),
    }


def _configurations(robot, rng):
    """Random configurations, the stretched arm (q = 0, singular for these arms) and
    configurations within 1e-3 rad of it (through the damping band)."""
    n = robot.nq
    Q = [robot.random_q(rng, 24), np.zeros((1, n))]
    for t in (1e-7, 1e-5, 1e-4, 3e-4, 6e-4, 1e-3):
        q = np.zeros(n)
        q[1] = t
        Q.append(q[None])
    near = rng.normal(size=(4, n)) * 1e-4
    Q.append(np.clip(near, robot.lower, robot.upper))
    q5 = np.zeros(n)
    q5[0] = 0.5  # planar4 (0.5, 0, 0, 0): stretched, rotated
    Q.append(q5[None])
    return np.clip(np.concatenate(Q), robot.lower, robot.upper)


def _close(a, b, scale_only=False, loose=None, band=None):
    """`loose`: entries that hold a degenerate shape index in a sum (AMSI, AMSIP); `band`:
    rows in the damping band (compared to the scale only)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    finite = np.isfinite(b)
    assert np.array_equal(finite, np.isfinite(a)) and np.array_equal(a[~finite], b[~finite])
    loose = np.zeros(b.shape, bool) if loose is None else loose
    by_value = np.ones(b.shape, bool)
    if band is not None:  # rows of the damping band: to the scale only
        by_value = ~np.broadcast_to(band.reshape(band.shape + (1,) * (b.ndim - 1)), b.shape)
    a, b, loose, by_value = a[finite], b[finite], loose[finite], by_value[finite]
    scale = max(float(np.abs(b).max(initial=0.0)), 1e-300)
    err = np.abs(a - b)
    # sqrt of rounding noise (module docstring)
    degenerate = (np.abs(b) < 1e-6 * scale) | loose
    assert err[~degenerate].max(initial=0.0) <= RTOL * scale, (err[~degenerate].max(), scale)
    assert err[degenerate].max(initial=0.0) <= DEGENERATE_TOL * scale, (err.max(), scale)
    if not scale_only:
        # value by value where the value is not a cancellation (>= 1e-3 of the scale)
        big = (np.abs(b) >= 1e-3 * scale) & ~loose & by_value
        np.testing.assert_allclose(a[big], b[big], rtol=RTOL, atol=0)


#: Unit roundoff of float64 [-]: fl(x op y) = (x op y)(1 + d), |d| <= U.
U = np.finfo(float).eps / 2


def derived_bound(robot, Q, radii: bool = False) -> np.ndarray:
    """Bound on |M_compiled - M_numpy|_2 of every link point's avoidance matrix (P, k).

    M_i = J_i (I - P), P = J^T (J J^T + lambda^2 I)^-1 J (eq 4, J the m x n hand Jacobian).
    A perturbation dG of the regularised Gram matrix G moves P by
    dP = -J^T G^-1 dG G^-1 J, and |J^T G^-1|_2 <= 1 / sqrt(s_min^2 + lambda^2), so
    |dP|_2 <= |dG|_2 / (s_min^2 + lambda^2) = kappa |dG|_2 / |G|_2, with
    kappa = (s_max^2 + lambda^2) / (s_min^2 + lambda^2) the condition number of G. To first
    order in U, each path's rounding is, relative to |G|_2 (to 1 for the products):

    - forming J J^T, dot products of length n: n U;
    - the m x m solve (Cholesky/LU, backward stable): (m + 1) U;
    - lambda^2 from the rounded s_min^2 (backward error m U |G|_2; |d lambda^2 / d s^2| <=
      3/4 in the damping band, `damping`): m U;
    - the products J^T X and J_i (I - P), lengths m and n: (n + m) U <= (n + m) U kappa.

    So |dM_i|_2 <= c U kappa |J_i|_2 with c = 2 (2n + 3m + 1), the 2 for the two paths'
    independent errors (n = 7, m = 6: c = 66). The radii (singular values of M_i, by the same
    numpy SVD on both paths) move by at most |dM_i|_2 (Weyl) plus the SVD's backward error,
    m_links U |M_i|_2 <= m_links U kappa |J_i|_2 per path: c + 2 m_links. The bound holds
    for any operation order, so on any CPU or BLAS kernel; it is a worst case (rounding errors
    add like a random walk: the measured largest ratio |dM|_2 / (U kappa |J_i|_2) is 1.5, on
    planar4 and the xArm7, against c = 30 and 48 there).
    """
    kin = robot.kinematics(Q)
    n, m = robot.nq, robot.m
    s = np.linalg.svd(kin.J_hand, compute_uv=False)  # (P, m) descending
    lam2 = damping(s[:, -1] ** 2)
    kappa = (s[:, 0] ** 2 + lam2) / (s[:, -1] ** 2 + lam2)
    c = 2 * (2 * n + 3 * m + 1) + (2 * robot.m_links if radii else 0)
    return c * U * kappa[:, None] * np.linalg.norm(kin.J_links, 2, axis=(-2, -1))


def _within_derived_bound(robot, Q, fn: str, a: np.ndarray, b: np.ndarray) -> None:
    """`derived_bound` per configuration and link point: the matrices' spectral-norm error,
    the radii's largest error."""
    radii = fn == "ellipsoid_radii"
    err = np.abs(a - b).max(axis=-1) if radii else np.linalg.norm(a - b, 2, axis=(-2, -1))
    bound = derived_bound(robot, Q, radii)
    worst = np.unravel_index(np.argmax(err / bound), err.shape)
    assert np.all(err <= bound), (worst, err[worst], bound[worst])


FUNCTIONS = {
    "amsi": lambda r, q, b: ap.amsi(r, q, backend=b),
    "amsip": lambda r, q, b: ap.amsip(r, q, _scene(), backend=b),
    "amsip-no-scene": lambda r, q, b: ap.amsip(r, q, backend=b),
    "manipulability": lambda r, q, b: ap.manipulability(r, q, backend=b),
    "shape_indices": lambda r, q, b: ap.shape_indices(r, q, backend=b),
    "avoidance_matrices": lambda r, q, b: ap.avoidance_matrices(r, q, backend=b),
    "link_distances": lambda r, q, b: ap.link_distances(r, q, _scene(), backend=b),
    "ellipsoid_radii": lambda r, q, b: ap.avoidance_ellipsoids(r, q, backend=b)[1],
}


POSE_ARMS = ["panda-pose", "pa10-pose", "planar4-heading", "xarm7-pose"]


@pytest.mark.parametrize(
    "name", ["pa10", "planar4", "panda", "pa10-by-path", "xarm7-by-path", *POSE_ARMS]
)
@pytest.mark.parametrize("fn", sorted(FUNCTIONS))
def test_compiled_equals_numpy_single_and_batch(arms, name, fn):
    robot = arms[name]
    f = FUNCTIONS[fn]
    Q = _configurations(robot, np.random.default_rng(len(name)))
    band = np.linalg.svd(robot.kinematics(Q).J_hand, compute_uv=False)[:, -1] < 2 * PINV_EPS
    batch, ref = f(robot, Q, "numba"), f(robot, Q, "numpy")
    if fn in ("avoidance_matrices", "ellipsoid_radii"):
        _within_derived_bound(robot, Q, fn, batch, ref)
    else:  # manipulability near singularities: to the scale
        loose = None
        if fn.startswith("amsi"):  # rows with a degenerate shape index in the sum
            w = ap.shape_indices(robot, Q, backend="numpy")
            loose = np.any(w < 1e-6 * w.max(), axis=-1)
        _close(batch, ref, scale_only=fn == "manipulability", loose=loose, band=band)
    for p in (0, 24, 25, len(Q) - 1):  # random, stretched, near it, (0.5, 0, ...)
        single = f(robot, Q[p], "numba")
        assert np.shape(single) == np.shape(ref[p])
        assert isinstance(single, float) == (np.ndim(ref[p]) == 0)
        # the single call is the batch call with P = 1: identical
        np.testing.assert_array_equal(single, batch[p])
    if fn in ("amsi", "amsip", "shape_indices", "link_distances"):
        _close(batch[:24], ref[:24], band=band[:24])  # random: value by value


def test_ellipsoid_axes_span_the_same_ellipsoid(arms):
    robot = arms["panda"]
    Q = _configurations(robot, np.random.default_rng(3))
    (U, s), (U0, s0) = (
        ap.avoidance_ellipsoids(robot, Q),
        ap.avoidance_ellipsoids(robot, Q, backend="numpy"),
    )
    G = U @ (s[..., None] ** 2 * np.swapaxes(U, -1, -2))
    G0 = U0 @ (s0[..., None] ** 2 * np.swapaxes(U0, -1, -2))
    _close(G, G0, scale_only=True)


def test_backend_is_checked_and_inputs_use_the_same_checks(arms):
    robot = arms["pa10"]
    with pytest.raises(AmsipError, match="backend"):
        ap.amsi(robot, np.zeros(7), backend="fast")
    for backend in ("auto", "numba", "numpy"):
        for bad in (np.zeros(6), np.full(7, np.nan), "abc"):
            with pytest.raises(AmsipError):
                ap.amsi(robot, bad, backend=backend)
        with pytest.raises(AmsipError):
            ap.amsi("pa10", np.zeros(7), backend=backend)
        with pytest.raises(AmsipError):
            ap.link_distances(robot, np.zeros(7), None, backend=backend)


def test_former_backend_spellings_warn_and_give_the_same_values(arms):
    """Issue 28: one vocabulary, backend="auto" | "numba" | "numpy"; the former spellings
    still work for a while, with a DeprecationWarning naming the new one."""
    from amsip_pin.avoidance.witness import WitnessKernel
    from amsip_pin.kinematics.ik import HandKinematics

    robot = arms["pa10"]
    Q = _configurations(robot, np.random.default_rng(5))[:4]
    with pytest.warns(DeprecationWarning, match="backend='numba'"):
        old = ap.amsi(robot, Q, backend="compiled")
    np.testing.assert_array_equal(old, ap.amsi(robot, Q, backend="numba"))
    with pytest.warns(DeprecationWarning, match="backend='numba'"):
        old = ap.link_distances(robot, Q, _scene(), backend="compiled")
    np.testing.assert_array_equal(old, ap.link_distances(robot, Q, _scene(), backend="numba"))
    for compiled, new in ((True, "numba"), (False, "numpy")):
        with pytest.warns(DeprecationWarning, match=f"backend='{new}'"):
            hand = HandKinematics(robot, compiled=compiled)
        assert hand.backend == new
        J, x = hand(Q[0])
        J0, x0 = HandKinematics(robot, backend=new)(Q[0])
        np.testing.assert_array_equal(J, J0)
        np.testing.assert_array_equal(x, x0)
    with pytest.warns(DeprecationWarning, match="backend='auto'"):
        assert WitnessKernel(_scene(), None).backend == "numba"
    with pytest.warns(DeprecationWarning, match="backend='numba'"):
        assert ap.PopulationEvaluator(robot, backend="compiled").backend == "numba"
    with pytest.warns(DeprecationWarning, match="backend='numba'"):
        assert ap.GAOptions(backend="compiled").backend == "numba"
    for make in (
        lambda: ap.amsi(robot, Q, backend="fast"),
        lambda: HandKinematics(robot, backend="fast"),
        lambda: WitnessKernel(_scene(), "fast"),
        lambda: ap.PopulationEvaluator(robot, backend="fast"),
        lambda: ap.GAOptions(backend="fast"),
    ):
        with pytest.raises(ap.SettingError, match=r"allowed: auto \| numba \| numpy"):
            make()


def test_non_contiguous_and_read_only_inputs(arms):
    robot = arms["pa10"]
    Q = robot.random_q(np.random.default_rng(0), 10)
    ref = ap.amsi(robot, Q, backend="numpy")
    F = np.asfortranarray(Q)
    R = Q.copy()
    R.setflags(write=False)
    for X in (F, R, Q[::2], np.broadcast_to(Q[0], (3, 7))):
        np.testing.assert_allclose(
            ap.amsi(robot, X), ap.amsi(robot, np.array(X), backend="numpy"), rtol=RTOL
        )
    np.testing.assert_allclose(
        ap.amsi(robot, Q.astype(np.float32)),
        ap.amsi(robot, Q.astype(np.float32), backend="numpy"),
        rtol=RTOL,
    )
    np.testing.assert_allclose(ap.amsi(robot, Q), ref, rtol=RTOL)


def test_the_cache_is_per_robot_object_and_is_dropped_with_it():
    a, b = ap.load_robot("planar4"), ap.load_robot("planar4", link_lengths=(0.3, 0.2, 0.2, 0.2))
    q = np.array([0.1, 0.4, -0.3, 0.2])
    assert ap.amsi(a, q) != ap.amsi(b, q)  # same name, different geometry: no stale entry
    np.testing.assert_allclose(ap.amsi(b, q), ap.amsi(b, q, backend="numpy"), rtol=RTOL)
    assert b in _compiled._CACHE
    ref = weakref.ref(b)
    del b
    gc.collect()
    assert ref() is None  # the cache does not keep the robot alive (its entry went with it)
    # scenes are keyed by value: an equal scene built anew reuses the packed scene, a
    # different one does not
    s1 = ap.Scene([ap.Sphere((0.5, 0.0, 0.0), 0.1)])
    s2 = ap.Scene([ap.Sphere((0.5, 0.0, 0.0), 0.1)])
    s3 = ap.Scene([ap.Sphere((0.6, 0.0, 0.0), 0.1)])
    d1, d2, d3 = (ap.link_distances(a, q, s) for s in (s1, s2, s3))
    np.testing.assert_array_equal(d1, d2)
    assert not np.array_equal(d1, d3)
    np.testing.assert_allclose(d3, ap.link_distances(a, q, s3, backend="numpy"), rtol=RTOL)


def test_large_batches_serial_and_multi_threaded_are_identical(arms, monkeypatch):
    robot = arms["pa10"]
    Q = robot.random_q(np.random.default_rng(5), 300)
    threads = _compiled._PUBLIC_THREADS
    results = []
    for parallel in (False, True):
        monkeypatch.setattr(threads, "parallel", parallel)
        results.append(ap.amsip(robot, Q, _scene()))
    np.testing.assert_array_equal(results[0], results[1])
    _close(results[0], ap.amsip(robot, Q, _scene(), backend="numpy"))


@pytest.mark.parametrize("name", ["pa10", "planar4", "panda", "xarm7-by-path", *POSE_ARMS])
def test_control_hand_kinematics_and_law_equal_pinocchio_and_numpy(arms, name):
    """The control loop's compiled hand kinematics against Pinocchio, and its one-call joint
    velocity against `control.joint_velocity` (numpy, the damped pseudo-inverse), also at
    and near the stretched (singular) arm; with angular task axes the target's rotation a
    small turn of the hand's and K_R != K_p."""
    from amsip_pin.control import joint_velocity
    from amsip_pin.kinematics.ik import HandKinematics
    from amsip_pin.kinematics.pose import exp3, task_vector

    robot = arms[name]
    hand = HandKinematics(robot)
    rng = np.random.default_rng(7)
    m, n, ml = robot.m, robot.nq, robot.m_links
    for q in _configurations(robot, rng):
        J, r = hand(q)
        np.testing.assert_allclose(J, robot.jacobian(q), rtol=0, atol=1e-13)
        np.testing.assert_allclose(r, robot.hand_task(q), rtol=0, atol=1e-13)
        np.testing.assert_allclose(r[:ml], robot.hand_position(q), rtol=0, atol=1e-13)
        rd, rdot = r.copy(), rng.normal(size=m) * 0.1
        rd[:ml] += rng.normal(size=ml) * 1e-3
        if robot.rotation_axes:
            M = robot.hand_pose(q)
            R_d = exp3(rng.normal(size=3) * 1e-2) @ M.rotation
            rd = np.concatenate([rd[:ml], R_d.ravel()])
        l, mask = rng.normal(size=n), (rng.random(n) > 0.2).astype(float)
        v = hand.joint_velocity(q, rd, rdot, l, 10.0, mask, K_R=4.0)
        x = task_vector(
            robot.task_axes, robot.hand_pose(q).translation, robot.hand_pose(q).rotation
        )
        v0 = joint_velocity(
            robot.jacobian(q), x, rd, rdot, l, 10.0, mask, K_R=4.0, task_axes=robot.task_axes
        )
        # the damped inverse near a singularity: ~1e-16 * |J^+|^2 |J|; at most 1/(eps^2)
        s = np.linalg.svd(robot.jacobian(q), compute_uv=False)
        if robot.rotation_axes and s[-1] < 2 * PINV_EPS:
            # the 6-D task in the damping band (the stretched arm loses one or two
            # directions): the damped solve's terms reach |rdot| / lambda^2 ~ 1e5 before
            # they cancel to |v| ~ 10 (seen: 8.7e-10 of the scale on the xArm, 3e-10 PA10)
            assert np.abs(v - v0).max() <= 1e-8 * np.abs(v0).max()
        else:
            _close(v, v0, scale_only=True)


def test_thread_choice_backs_off_from_the_slower_kernel(monkeypatch):
    """ "auto": the faster kernel by timing; the slower one is retried after 32, 64, 128, ...
    calls while it stays slower, and after 32 again once it wins."""
    tc = _compiled.ThreadChoice("auto", min_rows=10)
    monkeypatch.setattr(tc, "n_threads", 2)
    assert tc.choose("k", 5) is False  # below min_rows: serial
    times = {True: 4e-3, False: 3e-4}  # the parallel kernel stalls (sleeping threads)
    tried = []
    for call in range(1000):
        par = tc.choose("k", 100)
        if par:
            tried.append(call)
        tc.record("k", 100, par, times[par])
    assert tried[0] == 0  # the first call measures the parallel kernel
    gaps = np.diff(tried[1:]).tolist()
    assert gaps[:3] == [64, 128, 256]
    times[True] = 1e-4  # parallel now faster: it is chosen from its next retry on
    for _ in range(1100):  # the next retry is 1024 calls after the last one
        par = tc.choose("k", 100)
        tc.record("k", 100, par, times[par])
    assert tc.choose("k", 100) is True
    for forced in (True, False):
        tf = _compiled.ThreadChoice(forced, min_rows=10)
        monkeypatch.setattr(tf, "n_threads", 2)
        assert tf.choose("k", 100) is forced


def test_auto_compiles_the_threaded_kernel_only_after_its_compile_time_of_serial_work(
    monkeypatch,
):
    """Ski rental: with the multi-threaded kernel neither compiled nor cached, "auto" runs
    the serial one until it has spent `PARALLEL_COMPILE_S` on the key (its first call, which
    may compile, not counted), then tries the other; an available one is tried at once."""
    tc = _compiled.ThreadChoice("auto", min_rows=10)
    monkeypatch.setattr(tc, "n_threads", 2)
    asked = []

    def unavailable() -> bool:
        asked.append(1)
        return False

    dt = _compiled.PARALLEL_COMPILE_S / 10
    tc.record("k", 100, False, 40.0)  # a first call that compiled the serial kernel
    for i in range(10):  # row counts that change every call count for the key
        assert tc.choose("k", 100 + i, unavailable) is False
        tc.record("k", 100 + i, False, dt)
    assert len(asked) == 1  # the disk is read once, not every call
    assert tc.choose("k", 500, unavailable) is True  # rented for as long as buying costs
    fresh = _compiled.ThreadChoice("auto", min_rows=10)
    monkeypatch.setattr(fresh, "n_threads", 2)
    assert fresh.choose("k", 100, lambda: True) is True


def test_kernel_available_reads_memory_and_numba_s_disk_cache(tmp_path):
    """`kernel_available`: True for a compiled overload, False for an uncompiled dispatcher
    (its cache has no entry for the types), True again in a new dispatcher of the same
    cached function once the first one compiled it (numba's on-disk index)."""
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json, numpy as np\n"
        "from amsip_pin.kinematics._compiled import kernel_available\n"
        "import sys\n"
        "sys.path.insert(0, '.')\n"
        "from f import f\n"
        "args = (np.ones(3),)\n"
        "before = kernel_available(f, args)\n"
        "f(*args)\n"
        "print(json.dumps([before, kernel_available(f, args)]))\n"
    )
    (tmp_path / "f.py").write_text(
        "from numba import njit\n\n\n@njit(cache=True)\ndef f(x):\n    return x.sum()\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    run = [sys.executable, "-c", code]
    first = subprocess.run(run, cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=300, check=True)  # fmt: skip
    second = subprocess.run(run, cwd=tmp_path, env=env, capture_output=True, text=True,
                            timeout=300, check=True)  # fmt: skip
    assert json.loads(first.stdout.splitlines()[-1]) == [False, True]
    assert json.loads(second.stdout.splitlines()[-1]) == [True, True]  # from the disk cache


def test_serial_process_forces_the_serial_kernels(monkeypatch):
    """`serial_process` (the initializer of reproduce's workers) overrides a forced choice."""
    tc = _compiled.ThreadChoice(True, min_rows=10)
    monkeypatch.setattr(tc, "n_threads", 2)
    assert tc.choose("k", 100) is True
    monkeypatch.setattr(_compiled, "_SERIAL_PROCESS", False)
    _compiled.serial_process()
    assert tc.choose("k", 100) is False


_NO_POOL_CHILD = """
import json, numpy as np, amsip_pin as ap
from numba.np.ufunc import parallel
from amsip_pin.planning.evaluator import PopulationEvaluator
robot = ap.load_robot("planar4")
ev = PopulationEvaluator(robot)
ev.evaluate(robot.random_q(np.random.default_rng(0), 4))  # below parallel_min_rows: serial
ap.amsi(robot, np.array([0.1, 0.2, 0.3, 0.4]))
print(json.dumps({"started": bool(parallel._is_initialized), "n_threads": ev.n_threads}))
"""


@pytest.mark.slow
def test_serial_kernels_do_not_start_numba_thread_pool():
    """Importing the package and running serial kernels leaves numba's thread pool unstarted
    (so a process may still fork: `paper.figures` forks its workers only then), while the
    thread count is still known."""
    import json
    import subprocess
    import sys

    res = subprocess.run(
        [sys.executable, "-c", _NO_POOL_CHILD], capture_output=True, text=True, check=True
    )
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["started"] is False
    assert out["n_threads"] >= 1


_CACHE_CHILD = """
import json, numpy as np, amsip_pin as ap
from amsip_pin import _kernel
robot = ap.load_robot("planar4")
ap.amsi(robot, np.array([0.1, 0.2, 0.3, 0.4]))  # matrices_rows
ap.amsip(robot, np.array([0.1, 0.2, 0.3, 0.4]))  # evaluate_rows
s = [_kernel.evaluate_rows.stats, _kernel.matrices_rows.stats]
print(json.dumps({"hits": sum(len(x.cache_hits) for x in s),
                  "misses": sum(len(x.cache_misses) for x in s)}))
"""


@pytest.mark.slow
def test_numba_on_disk_cache_is_used_by_a_second_process(tmp_path):
    """cache=True: a fresh process compiles the kernels into NUMBA_CACHE_DIR, the next one
    loads them from there (no compilation)."""
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    stats = []
    for _ in range(2):
        res = subprocess.run(
            [sys.executable, "-c", _CACHE_CHILD],
            capture_output=True,
            text=True,
            env=env,
            timeout=600,
            check=True,
        )
        stats.append(json.loads(res.stdout.strip().splitlines()[-1]))
    assert stats[0]["misses"] > 0  # compiled (and written to the cache)
    assert stats[1] == {"hits": 2, "misses": 0}  # loaded from it
    assert any(tmp_path.rglob("*.nbi"))


_EDIT_CHILD = """
import json, numpy as np, amsip_pin as ap
from amsip_pin import _kernel
from amsip_pin.kinematics.ik import HandKinematics
_, r = HandKinematics(ap.load_robot("planar4"))(np.array([0.1, 0.2, 0.3, 0.4]))
s = _kernel.hand_kinematics.stats
print(json.dumps({"r": r.tolist(), "file": ap.__file__,
                  "hits": len(s.cache_hits), "misses": len(s.cache_misses)}))
"""


@pytest.mark.slow
def test_editing_a_kernel_helper_recompiles_its_callers(tmp_path):
    """numba keys a function's cache by its own file only; the kernel's functions are keyed
    by every kernel module (`_kernel.jit`), so a composer (`hand.hand_kinematics`) is
    recompiled when a helper of another module (`kinematics._frame_points`) is edited,
    instead of loading its stale compiled form."""
    import json
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    repo = Path(ap.__file__).resolve().parent.parent
    shutil.copytree(
        repo / "amsip_pin", tmp_path / "amsip_pin", ignore=shutil.ignore_patterns("__pycache__")
    )
    env = {
        **os.environ,
        "PYTHONPATH": str(tmp_path),
        "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
        "AMSIP_PIN_URDF_DIR": str(repo / "urdf"),
    }

    def run() -> dict:
        res = subprocess.run(
            [sys.executable, "-c", _EDIT_CHILD],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            env=env,
            timeout=600,
            check=True,
        )
        return json.loads(res.stdout.strip().splitlines()[-1])

    first, cached = run(), run()
    assert first["file"] == str(tmp_path / "amsip_pin" / "__init__.py")
    assert first["misses"] > 0 and cached == {**first, "hits": 1, "misses": 0}
    helper = tmp_path / "amsip_pin" / "_kernel" / "kinematics.py"
    text = helper.read_text()
    assert text.count("pf[f, a] = o[jf, a] + (") == 1
    helper.write_text(text.replace("pf[f, a] = o[jf, a] + (", "pf[f, a] = 1.0 + o[jf, a] + ("))
    edited = run()
    assert edited["misses"] > 0 and edited["hits"] == 0  # recompiled, not the stale entry
    np.testing.assert_allclose(edited["r"], np.add(first["r"], 1.0), rtol=0, atol=1e-12)


def test_evaluator_parallel_settings_stay_settable(arms):
    ev = ap.PopulationEvaluator(arms["pa10"], _scene())
    Q = arms["pa10"].random_q(np.random.default_rng(2), 200)
    ref = ev.evaluate(Q).amsip
    for parallel in (True, False, "auto"):
        ev.parallel = parallel
        assert ev.parallel == parallel
        np.testing.assert_array_equal(ev.evaluate(Q).amsip, ref)
    ev.parallel_min_rows = 300
    assert ev.parallel_min_rows == 300 and ev.threads.choose(0, 200) is False
    with pytest.raises(AmsipError, match="parallel"):
        ev.parallel = "sometimes"
