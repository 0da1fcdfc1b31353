"""The kernel's argument bundles (NamedTuples of arrays and numbers) and the per-thread work
arrays (`_work`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .jit import inline


class KChain(NamedTuple):
    """The kinematic tree for the kernel (see `_compiled.Chain` for the meaning)."""

    ji: np.ndarray  # (nj, 3 + nj) int64: parent, kind, column of q, support row
    jd: np.ndarray  # (nj, 33): A0, A1, A2 (row-major), t_pl, b
    fr: np.ndarray  # (F,) int64 parent joint of each frame row
    ft: np.ndarray  # (F, 3) frame origin in its joint's frame
    axes: np.ndarray  # (m,) int64 task axes (0-2 linear, 3-5 angular)
    laxes: np.ndarray  # (m_l,) int64 the linear task axes (the link points' rows)
    hR: np.ndarray  # (3, 3) the hand frame's rotation in its joint's frame
    ranks: np.ndarray  # (k,) int64 generic ranks
    radii: np.ndarray  # (k,) link capsule radii [m]
    lower: np.ndarray  # (n,) joint limits
    upper: np.ndarray  # (n,)
    eps: float  # PINV_EPS [m/rad]
    lmax: float  # PINV_LAMBDA_MAX [m/rad]


class KScene(NamedTuple):
    """Scene primitives for the kernel: rows [kind-specific 15 numbers, kind] and rho."""

    par: np.ndarray  # (S, 16)
    rho: float


class KRepair(NamedTuple):
    targets: np.ndarray  # (rows or populations, task size) hand targets: task vectors
    # (`kinematics.pose`: the position rows [m], then R_d row-major with angular axes)
    steps: int
    tol: float  # [m] (of the task error |e|, 1 mrad counting as 1 mm)


class KGA(NamedTuple):
    P_pop: int  # individuals per population
    fit_old: np.ndarray  # (rows,) fitness of the previous generation
    seed: np.uint64  # the generation's base seed
    ga_i: np.ndarray  # int64 [n_elite, tournament, n_immigrants]
    ga_f: np.ndarray  # [crossover_rate, blend_alpha, mutation_rate, mutation_std]
    eps_fit: float  # [m] fitness penalty scale


class KOut(NamedTuple):
    """Outputs; one with 0 rows is skipped."""

    Q: np.ndarray  # (rows, n) the (bred, repaired) configurations
    amsip: np.ndarray  # (rows,)
    amsi: np.ndarray  # (rows,)
    r: np.ndarray  # (rows, task size) the hand's task vector (its position [m] in the
    # linear task axes, then its rotation matrix with angular axes)
    dist: np.ndarray  # (rows, k) clearances [m]
    w: np.ndarray  # (rows, k) shape indices
    fit: np.ndarray  # (rows,) GA fitness
    err: np.ndarray  # (rows,) hand error [m] (the position rows)
    M: np.ndarray  # (rows, k, m_l, n) avoidance matrices
    manip: np.ndarray  # (rows,) Yoshikawa manipulability of the hand (task rows)
    err_R: np.ndarray  # (rows,) hand angle error [rad] (the angular rows; GA mode)


class Work(NamedTuple):
    R: np.ndarray  # (nj, 3, 3) joint rotations (world)
    o: np.ndarray  # (nj, 3) joint origins
    z: np.ndarray  # (nj, 3) joint axes
    pf: np.ndarray  # (F, 3) frame positions
    J: np.ndarray  # (m, n) hand Jacobian
    Jl: np.ndarray  # (m_l, n) link Jacobian
    G: np.ndarray  # (m, m) J J^T
    L: np.ndarray  # (m, m) Cholesky factor of J J^T + lambda^2 I
    Gi: np.ndarray  # (m_l, m_l)
    C: np.ndarray  # (m_l, m)
    Mi: np.ndarray  # (m_l, n)
    x: np.ndarray  # (m,)
    ts: np.ndarray  # (14,) segment-box work
    q: np.ndarray  # (n,)
    sn: np.ndarray  # (n,) sin q
    cn: np.ndarray  # (n,) cos q
    y: np.ndarray  # (m,)
    Rh: np.ndarray  # (3, 3) hand rotation (world)
    xh: np.ndarray  # (task size,) the hand's task vector


@inline
def _work(ch, n):
    nj = ch.ji.shape[0]
    m = ch.axes.shape[0]
    ml = ch.laxes.shape[0]
    size = ml + (9 if m > ml else 0)
    R = np.empty((nj, 3, 3))
    o = np.empty((nj, 3))
    z = np.empty((nj, 3))
    for a in range(3):
        for c in range(3):
            R[0, a, c] = 1.0 if a == c else 0.0
        o[0, a] = 0.0
        z[0, a] = 0.0
    return Work(
        R,
        o,
        z,
        np.empty((ch.fr.shape[0], 3)),
        np.zeros((m, n)),
        np.zeros((ml, n)),
        np.empty((m, m)),
        np.zeros((m, m)),
        np.empty((ml, ml)),
        np.empty((ml, m)),
        np.empty((ml, n)),
        np.empty(m),
        np.empty(14),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(m),
        np.empty((3, 3)),
        np.empty(size),
    )
