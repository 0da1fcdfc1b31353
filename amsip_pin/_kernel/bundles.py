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
    axes: np.ndarray  # (m,) int64 task axes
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
    targets: np.ndarray  # (rows or populations, m) hand targets [m]
    steps: int
    tol: float  # [m]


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
    r: np.ndarray  # (rows, m) hand position, task axes [m]
    dist: np.ndarray  # (rows, k) clearances [m]
    w: np.ndarray  # (rows, k) shape indices
    fit: np.ndarray  # (rows,) GA fitness
    err: np.ndarray  # (rows,) hand error [m]
    M: np.ndarray  # (rows, k, m, n) avoidance matrices
    manip: np.ndarray  # (rows,) Yoshikawa manipulability of the hand


class Work(NamedTuple):
    R: np.ndarray  # (nj, 3, 3) joint rotations (world)
    o: np.ndarray  # (nj, 3) joint origins
    z: np.ndarray  # (nj, 3) joint axes
    pf: np.ndarray  # (F, 3) frame positions
    J: np.ndarray  # (m, n) hand Jacobian
    Jl: np.ndarray  # (m, n) link Jacobian
    G: np.ndarray  # (m, m) J J^T
    L: np.ndarray  # (m, m) Cholesky factor of J J^T + lambda^2 I
    Gi: np.ndarray  # (m, m)
    C: np.ndarray  # (m, m)
    Mi: np.ndarray  # (m, n)
    x: np.ndarray  # (m,)
    ts: np.ndarray  # (14,) segment-box work
    q: np.ndarray  # (n,)
    sn: np.ndarray  # (n,) sin q
    cn: np.ndarray  # (n,) cos q


@inline
def _work(ch, n):
    nj = ch.ji.shape[0]
    m = ch.axes.shape[0]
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
        np.zeros((m, n)),
        np.empty((m, m)),
        np.zeros((m, m)),
        np.empty((m, m)),
        np.empty((m, m)),
        np.empty((m, n)),
        np.empty(m),
        np.empty(14),
        np.empty(n),
        np.empty(n),
        np.empty(n),
    )
