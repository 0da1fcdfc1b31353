"""Avoidance manipulability: AMSI and Yoshikawa manipulability against independent oracles
(PA10 from its DH table in plain numpy, Panda from yourdfpy by finite differences, planar4
in closed form), plus properties (batch = single, closed form = SVD, null space, invariance).
"""

from __future__ import annotations

import copy
import itertools

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import amsip_pin as ap
from amsip_pin.avoidance.manipulability import (
    damped_pinv,
    elementary_symmetric,
    null_space_projector,
    shape_indices_svd,
)
from amsip_pin.kinematics.robot import Robot, example_robot_data_dir

# ----- independent oracles -------------------------------------------------------------------


def oracle_ranks(J_hand, J_links, tol=1e-9):
    """Generic ranks from the oracle's own matrices: max numerical rank over the samples."""
    M = oracle_avoidance(J_hand, J_links)
    s = np.linalg.svd(M, compute_uv=False)
    return tuple(int(r) for r in (s > tol * s[..., :1]).sum(axis=-1).max(axis=0))


def oracle_avoidance(J_hand, J_links):
    """M_i = J_i (I - pinv(J_n) J_n) with numpy's SVD pseudo-inverse. (P, k, m, n)."""
    n = J_hand.shape[-1]
    N = np.eye(n) - np.linalg.pinv(J_hand) @ J_hand
    return J_links @ N[:, None]


def oracle_amsi(J_hand, J_links, ranks):
    """(w (P, k), AMSI (P,), Yoshikawa (P,)) from Jacobians, SVD only."""
    s = np.linalg.svd(oracle_avoidance(J_hand, J_links), compute_uv=False)
    w = np.stack([np.prod(s[:, i, :p], axis=-1) for i, p in enumerate(ranks)], axis=-1)
    yosh = np.prod(np.linalg.svd(J_hand, compute_uv=False), axis=-1)
    return w, w.sum(axis=-1), yosh


def dh(a, alpha, d, theta):
    """Standard Denavit-Hartenberg transform Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


#: PA10-7C standard DH table (a, alpha, d) per joint; theta_i = q_i. Lengths from SPEC section 1.
PA10_DH = [
    (0, -np.pi / 2, 0.317),
    (0, np.pi / 2, 0.0),
    (0, -np.pi / 2, 0.45),
    (0, np.pi / 2, 0.0),
    (0, -np.pi / 2, 0.48),
    (0, np.pi / 2, 0.0),
    (0, 0, 0.07),
]


def pa10_dh_jacobians(q):
    """Positions and geometric position Jacobians (cross products) of the PA10's elbow
    (origin of joint 4, E1), wrist (origin of joint 6, W1) and hand, from the DH table."""
    T = np.eye(4)
    z, o = [T[:3, 2].copy()], [T[:3, 3].copy()]
    for (a, alpha, d), th in zip(PA10_DH, q, strict=True):
        T = T @ dh(a, alpha, d, th)
        z.append(T[:3, 2].copy())
        o.append(T[:3, 3].copy())

    def jac(p, upto):  # joints 1..upto move point p: column i = z_{i-1} x (p - o_{i-1})
        J = np.zeros((3, 7))
        for i in range(upto):
            J[:, i] = np.cross(z[i], p - o[i])
        return J

    elbow, wrist, hand = o[3], o[5], o[7]
    return (jac(hand, 7), np.stack([jac(elbow, 3), jac(wrist, 5)]), np.stack([elbow, wrist, hand]))


def planar_jacobians(q, L):
    """Closed-form planar arm: hand Jacobian (2, n) and tip Jacobians of links 1..n-1."""
    n = len(q)
    phi = np.cumsum(q)

    def jac(j):  # tip of link j (1-based)
        J = np.zeros((2, n))
        for i in range(j):
            J[0, i] = -np.sum(L[i:j] * np.sin(phi[i:j]))
            J[1, i] = np.sum(L[i:j] * np.cos(phi[i:j]))
        return J

    return jac(n), np.stack([jac(j) for j in range(1, n)])


def rel_err(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))


# ----- PA10 ----------------------------------------------------------------------------------


def test_pa10_dh_oracle_geometry(pa10, rng):
    """The DH model is the SPEC's PA10 (positions of elbow, wrist, hand)."""
    Q = pa10.random_q(rng, 50)
    kin = pa10.kinematics(Q)
    for p, q in enumerate(Q):
        _, _, pos = pa10_dh_jacobians(q)
        np.testing.assert_allclose(pos[:2], kin.r_links[p], atol=1e-12)
        np.testing.assert_allclose(pos[2], kin.r_hand[p], atol=1e-12)


def test_pa10_amsi_and_manipulability_vs_dh_oracle(pa10, rng, regular_q):
    # ranks recomputed by the oracle, from its own Jacobians, on its own samples
    Qr = pa10.random_q(np.random.default_rng(99), 300)
    Jh, Jl = map(np.array, zip(*[pa10_dh_jacobians(q)[:2] for q in Qr], strict=True))
    ranks = oracle_ranks(Jh, Jl)
    assert ranks == pa10.generic_ranks == (2, 2)

    Q = regular_q(pa10, rng, 200, min_sv=1e-2, margin=0.0)
    Jh, Jl = map(np.array, zip(*[pa10_dh_jacobians(q)[:2] for q in Q], strict=True))
    w_ref, amsi_ref, yosh_ref = oracle_amsi(Jh, Jl, ranks)
    assert amsi_ref.min() > 1e-5 and amsi_ref.max() > 1e-2  # a meaningful comparison

    kin = pa10.kinematics(Q)
    np.testing.assert_allclose(kin.J_hand, Jh, atol=1e-12)
    np.testing.assert_allclose(kin.J_links, Jl, atol=1e-12)
    np.testing.assert_allclose(ap.amsi(pa10, Q), amsi_ref, rtol=1e-6, atol=0)
    np.testing.assert_allclose(ap.shape_indices(pa10, Q), w_ref, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(ap.manipulability(pa10, Q), yosh_ref, rtol=1e-6, atol=0)
    np.testing.assert_allclose(ap.avoidance_matrices(pa10, Q), oracle_avoidance(Jh, Jl), atol=1e-9)
    for p in range(0, len(Q), 25):  # single configurations
        assert abs(ap.amsi(pa10, Q[p]) - amsi_ref[p]) <= 1e-6 * amsi_ref[p]
        assert abs(ap.manipulability(pa10, Q[p]) - yosh_ref[p]) <= 1e-6 * yosh_ref[p]
        assert isinstance(ap.amsi(pa10, Q[p]), float)


# ----- Panda: yourdfpy forward kinematics, finite-difference Jacobians ----------------------


def test_panda_vs_yourdfpy_finite_differences(panda, rng, regular_q):
    urdf = yourdfpy.URDF.load(
        str(example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf"),
        build_scene_graph=True,
        load_meshes=False,
    )
    arm = [f"panda_joint{i}" for i in range(1, 8)]
    assert list(panda.model.names[1:]) == arm
    frames = [*panda.link_frames, panda.hand_frame]
    base = urdf.base_link

    def fk(q):  # (len(frames), 3)
        cfg = {j: 0.0 for j in urdf.actuated_joint_names}
        cfg.update(zip(arm, q, strict=True))
        urdf.update_cfg(cfg)
        return np.array([urdf.get_transform(f, base)[:3, 3] for f in frames])

    def jacobians(q, h=1e-6):
        cols = [(fk(q + h * e) - fk(q - h * e)) / (2 * h) for e in np.eye(7)]
        J = np.stack(cols, axis=-1)  # (len(frames), 3, 7)
        return J[-1], J[:-1]

    Q = regular_q(panda, rng, 12, min_sv=3e-2)
    Jh, Jl = map(np.array, zip(*[jacobians(q) for q in Q], strict=True))
    np.testing.assert_allclose(panda.kinematics(Q).J_hand, Jh, atol=1e-7)
    ranks = oracle_ranks(Jh, Jl, tol=1e-6)
    assert ranks == panda.generic_ranks
    w_ref, amsi_ref, yosh_ref = oracle_amsi(Jh, Jl, ranks)
    np.testing.assert_allclose(ap.amsi(panda, Q), amsi_ref, rtol=1e-6, atol=0)
    np.testing.assert_allclose(ap.manipulability(panda, Q), yosh_ref, rtol=1e-6, atol=0)
    np.testing.assert_allclose(ap.shape_indices(panda, Q), w_ref, rtol=1e-6, atol=1e-12)


# ----- planar4: closed form ------------------------------------------------------------------


def test_planar4_vs_closed_form(planar4, rng, regular_q):
    L = np.full(4, 0.25)
    Qr = planar4.random_q(np.random.default_rng(5), 300)
    Jh, Jl = map(np.array, zip(*[planar_jacobians(q, L) for q in Qr], strict=True))
    ranks = oracle_ranks(Jh, Jl)
    assert ranks == planar4.generic_ranks == (1, 2, 1)  # partial, complete, partial
    Q = regular_q(planar4, rng, 200, min_sv=1e-2)
    Jh, Jl = map(np.array, zip(*[planar_jacobians(q, L) for q in Q], strict=True))
    w_ref, amsi_ref, yosh_ref = oracle_amsi(Jh, Jl, ranks)
    np.testing.assert_allclose(ap.amsi(planar4, Q), amsi_ref, rtol=1e-6, atol=0)
    np.testing.assert_allclose(ap.shape_indices(planar4, Q), w_ref, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(ap.manipulability(planar4, Q), yosh_ref, rtol=1e-6, atol=0)


def test_non_redundant_arm_has_zero_amsi():
    """n = m: no self-motion, every generic rank is 0 and AMSI is 0 (not the empty product)."""
    robot = ap.load_robot("planar4", link_lengths=(0.3, 0.3))
    assert robot.generic_ranks == (0,)
    q = np.array([0.4, 1.1])
    assert ap.amsi(robot, q) == 0.0
    assert shape_indices_svd(robot, q)[0] == 0.0
    assert ap.manipulability(robot, q) == pytest.approx(0.09 * abs(np.sin(1.1)), rel=1e-12)


# ----- properties ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["pa10", "planar4", "panda"])
def test_batched_equals_single(name, robots, rng):
    robot = robots[name]
    Q = robot.random_q(rng, 5)
    scene = ap.Scene(
        [
            ap.Box(center=(0.6, 0, 0.2), size=(0.3, 0.4, 0.4)),
            ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
        ]
    )
    fns = [
        ap.avoidance_matrices,
        ap.shape_indices,
        shape_indices_svd,
        ap.amsi,
        ap.manipulability,
        lambda r, q: ap.avoidance_ellipsoids(r, q)[1],
        lambda r, q: ap.amsip(r, q, scene),
        lambda r, q: ap.link_distances(r, q, scene),
        lambda r, q: np.abs(ap.avoidance_ellipsoids(r, q)[0]),
    ]  # axes up to sign
    for fn in fns:
        batch = np.asarray(fn(robot, Q))
        assert batch.shape[0] == 5
        for p in range(5):
            single = fn(robot, Q[p])
            assert np.shape(single) == batch.shape[1:]
            np.testing.assert_allclose(single, batch[p], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", ["pa10", "planar4", "panda"])
def test_closed_form_equals_svd(name, robots, rng):
    robot = robots[name]
    Q = robot.random_q(rng, 300)
    a, b = ap.shape_indices(robot, Q), shape_indices_svd(robot, Q)
    np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-12)
    assert a.max() > 1e-2


@pytest.mark.parametrize("m", [2, 3, 4])
def test_elementary_symmetric_vs_eigenvalues(m, rng):
    A = rng.normal(size=(50, m, m + 2))
    G = A @ np.swapaxes(A, -1, -2)
    D = np.diag([1.0] * (m - 1) + [0.0])
    G[:5] = D @ G[:5] @ D  # singular Gram matrices
    lam = np.linalg.eigvalsh(G)
    for p in range(m + 1):
        ref = np.array([sum(np.prod(c) for c in itertools.combinations(row, p)) for row in lam])
        np.testing.assert_allclose(elementary_symmetric(G, p), ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(elementary_symmetric(G, m), np.prod(lam, -1), rtol=1e-9, atol=1e-10)


def test_null_space_motion_keeps_the_hand(pa10, rng, regular_q):
    for q in regular_q(pa10, rng, 10, min_sv=5e-2):
        kin = pa10.kinematics(q)
        N = null_space_projector(kin.J_hand)[0]
        v = rng.normal(size=7)
        Nv = N @ v
        assert np.linalg.norm(Nv) > 1e-2
        assert np.linalg.norm(kin.J_hand[0] @ Nv) < 1e-12
        np.testing.assert_allclose(N @ N, N, atol=1e-12)  # a projector
        r0 = pa10.hand_position(q)

        def moved(eps, step, q=q, r0=r0):
            return np.linalg.norm(pa10.hand_position(pin.integrate(pa10.model, q, eps * step)) - r0)

        # second order: 10x smaller step -> 100x smaller hand motion
        d1, d2 = moved(1e-3, Nv), moved(1e-4, Nv)
        assert d1 < 1e-4 and 50 < d1 / d2 < 200, (d1, d2)
        # control: a generic motion moves the hand to first order (10x -> 10x)
        g1, g2 = moved(1e-3, v), moved(1e-4, v)
        assert 8 < g1 / g2 < 12


def _rotated_base_copy(robot: Robot, yaw: float) -> Robot:
    model = copy.deepcopy(robot.model)
    M = model.jointPlacements[1]
    model.jointPlacements[1] = pin.SE3(pin.utils.rotate("z", yaw), np.zeros(3)) * M
    return Robot(
        name=robot.name + "_rotated",
        model=model,
        link_frames=robot.link_frames,
        hand_frame=robot.hand_frame,
        segments=robot.segments,
        task_axes=robot.task_axes,
    )


@pytest.mark.parametrize("name", ["pa10", "panda", "planar4"])
def test_shape_indices_invariant_to_base_yaw(name, robots, rng):
    robot = robots[name]
    rotated = _rotated_base_copy(robot, 0.7)
    Q = robot.random_q(rng, 50)
    r0, r1 = robot.kinematics(Q).r_hand, rotated.kinematics(Q).r_hand
    assert np.abs(r0 - r1).max() > 1e-2  # it did rotate
    np.testing.assert_allclose(r1, r0 @ pin.utils.rotate("z", 0.7).T, atol=1e-12)
    assert rotated.generic_ranks == robot.generic_ranks
    np.testing.assert_allclose(
        ap.shape_indices(rotated, Q), ap.shape_indices(robot, Q), rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(
        ap.manipulability(rotated, Q), ap.manipulability(robot, Q), rtol=1e-9, atol=1e-12
    )


# ----- damped pseudo-inverse -----------------------------------------------------------------


def test_damped_pinv_is_finite_at_singularities(pa10):
    kin = pa10.kinematics(np.zeros(7))  # arm straight up: the hand is singular
    s = np.linalg.svd(kin.J_hand[0], compute_uv=False)
    assert s[-1] < 1e-12
    Jp = damped_pinv(kin.J_hand)
    assert np.all(np.isfinite(Jp))
    for J in (
        np.zeros((3, 7)),
        np.outer([1.0, 2, 3], np.arange(7.0)),
        np.array([[1.0, 0, 0], [1.0, 0, 0]]),
        np.full((2, 4), 1e-200),
    ):
        Jp = damped_pinv(J)
        assert Jp.shape == J.T.shape and np.all(np.isfinite(Jp))
    for fn in (ap.amsi, ap.manipulability, ap.shape_indices, ap.avoidance_matrices):
        assert np.all(np.isfinite(fn(pa10, np.zeros(7))))
    assert np.all(np.isfinite(ap.amsip(pa10, np.zeros(7), ap.Scene([ap.Sphere((1, 0, 0), 0.1)]))))


def test_damped_pinv_equals_pinv_away_from_singularity(rng):
    J = rng.normal(size=(100, 3, 7))
    np.testing.assert_allclose(damped_pinv(J), np.linalg.pinv(J), rtol=1e-9, atol=1e-12)
    J = rng.normal(size=(20, 2, 4))
    np.testing.assert_allclose(damped_pinv(J), np.linalg.pinv(J), rtol=1e-9, atol=1e-12)


def test_damped_pinv_near_singularity_is_bounded(rng):
    """Close to a singularity the damped inverse stays bounded by ~1/lambda, still finite."""
    U, _, Vt = np.linalg.svd(rng.normal(size=(3, 7)))
    for smin in (1e-3, 1e-5, 1e-8, 0.0):
        J = U @ np.diag([1.0, 0.5, smin]) @ Vt[:3]
        Jp = damped_pinv(J)
        assert np.all(np.isfinite(Jp))
        # undamped above PINV_EPS = 1e-4 (norm 1/smin), damped below: norm <= 1e4 either way
        assert np.linalg.norm(Jp, 2) <= 1e4 * (1 + 1e-9)
        np.testing.assert_allclose(J @ Jp @ J, J, atol=1e-3)


def test_avoidance_ellipsoids(pa10, rng):
    Q = pa10.random_q(rng, 20)
    U, radii = ap.avoidance_ellipsoids(pa10, Q)
    assert U.shape == (20, 2, 3, 3) and radii.shape == (20, 2, 3)
    np.testing.assert_allclose(
        np.swapaxes(U, -1, -2) @ U, np.broadcast_to(np.eye(3), U.shape), atol=1e-12
    )
    w = ap.shape_indices(pa10, Q)
    for i, p in enumerate(pa10.generic_ranks):
        np.testing.assert_allclose(np.prod(radii[:, i, :p], -1), w[:, i], rtol=1e-8)
        assert np.all(radii[:, i, p:] < 1e-8)  # partial: degenerate axis
    # ellipsoid {M l : |l| <= 1}: M M^T = U diag(radii^2) U^T
    M = ap.avoidance_matrices(pa10, Q)
    np.testing.assert_allclose(
        M @ np.swapaxes(M, -1, -2), U @ (radii[..., None] ** 2 * np.swapaxes(U, -1, -2)), atol=1e-12
    )


@pytest.mark.parametrize("name", ["pa10", "planar4", "panda"])
def test_generic_ranks_do_not_depend_on_the_samples(name, robots):
    """Generic ranks are a property of the model: other seeds and sample counts agree, and
    even singular configurations (arm stretched) do not raise them."""
    from amsip_pin.avoidance.manipulability import compute_generic_ranks

    robot = robots[name]
    for seed, samples in ((1, 50), (2, 400)):
        assert compute_generic_ranks(robot, samples=samples, seed=seed) == robot.generic_ranks
    q_stretched = np.zeros((1, robot.nq))
    s = np.linalg.svd(ap.avoidance_matrices(robot, q_stretched), compute_uv=False)[0]
    assert np.all((s > 1e-8).sum(axis=-1) <= np.array(robot.generic_ranks))


@pytest.mark.parametrize("m, n", [(3, 7), (2, 4)])
@pytest.mark.parametrize("scale", [1.0, 1e-5, 0.0])
def test_single_jacobian_pinv_path_equals_the_batched_path(m, n, scale):
    """damped_pinv of one (m, n) J takes a closed-form path; it must equal the batch path,
    also near (rank-deficient rows) and exactly at singularities."""
    rng = np.random.default_rng(int(scale * 10) + m)
    for trial in range(50):
        J = rng.normal(size=(m, n)) * scale
        if trial % 2:
            J[0] = J[1] * (1 + 1e-9)
        single, batch = damped_pinv(J), damped_pinv(J[None])[0]
        assert np.all(np.isfinite(single))
        np.testing.assert_allclose(
            single, batch, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(batch).max())
        )
