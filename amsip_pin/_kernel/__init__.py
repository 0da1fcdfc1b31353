"""The compiled kernel (numba): small helpers, one per step of the mathematics, composed into
the evaluation of a configuration, its repair and the GA's generation.

Inputs are bundles, not long lists of arrays (`bundles`):

    KChain   the robot's kinematic tree and frames (`_compiled.chain_from_robot`);
    KScene   the scene primitives packed as rows of 16 numbers, and rho;
    KRepair  hand targets, repair steps and tolerance;
    KGA      the GA's population size, old fitness, generation seed and operator settings;
    KOut     the output arrays (an output with 0 rows is not computed);
    Work     the per-thread work arrays (`_work`).

The helpers, in the order of one individual, by module:

    breeding    _breed             the GA child (elite, tournament + blend crossover +
                                   mutation, immigrant), from the random streams of `stream`
    kinematics  _joint_fk          forward kinematics of every joint (R, o, z) from the sines
                                   and cosines
                _frame_points      the world positions of frame rows
                _frame_jacobian    the task-axes Jacobian of a frame row (linear rows 0-2,
                                   angular rows 3-5)
    linalg      _pinv_factor       Cholesky factor of J J^T + lambda^2 I (the damping of
                                   `_linalg.damping`; m > 3: Cholesky test, Jacobi)
    kinematics  _hand_task         the hand's task vector (position rows, rotation)
                _task_error        the task error e = (r_d - r, log3(R_d R^T)) and |e|^2
                _dls_step          one damped-least-squares step q <- clip(q + J^+ e)
    avoidance   _avoidance_matrix  M_i = J_i (I - J^+ J)                               eq (4)
                _shape_index       w_i = sqrt(e_p(M_i M_i^T))                          eq (6)
                _clearance         d_i, capsule of link i to the nearest primitive (with the
                                   closed-form distances of `distances`)
                _potential         phi(d) = 1 - exp(-(d / rho)^2)

The per-row helpers are inlined into their callers (numba `inline="always"`: numba does
not inline one compiled function into another by itself, and the calls cost a measurable
part of the evaluator's speed: docs/design/measurements.md); `_gram` and `_elem_sym` stay
plain calls (measured faster). The numba
options of every function are in `jit`.

Speed rule for helpers with array arguments: numba inlines at the level of its own IR,
where every array argument of an inlined helper is a new reference, counted by an atomic
NRT incref/decref pair that LLVM cannot remove when the helper contains loops. Such a
helper must therefore not be called once per item of an inner loop (per primitive, per
GA child): it loops over the items itself (`_clearance` dispatches over the primitives
with scalar-only distance helpers; the GA children are bred in one loop before their
repair). These pairs cost the split kernel a measurable part of the evaluator (measured
with them disabled, docs/design/measurements.md: the split kernel then matched the former
one-function kernel).

`compose.evaluate_rows` (the evaluator's modes, and the public AMSIP and clearances),
`compose.matrices_rows` (manipulability, avoidance matrices, shape indices, AMSI) and
`hand.hand_velocity` and `hand.pose_velocity` (the control law of a position task and of a
pose task) compose them. All random numbers come from `_u01`
(the layout of one child's stream is in `STREAM_LAYOUT`; `ga.draws_numpy` is its numpy
mirror). Compiled with cache=True, fastmath=False: the floating-point operations are those of
the numpy reference, up to their order.

The block kernel (`lanes_compose.evaluate_lanes`, the same modes and outputs, bit for bit)
runs the rows of a call in blocks of `LANES` (64) as SIMD lanes: structure-of-arrays work
arrays with the lane innermost and contiguous, so that LLVM vectorises every helper's lane
loop (`lanes_kinematics`, `lanes_linalg`, `lanes_distances`, `lanes_breeding`: the same
arithmetic as the one-row helpers, operation for operation; `lanes_compose` says how the
vectorisation is checked). Evaluations of at least `_compiled.LANES_MIN_ROWS` rows use it;
the one-row kernel stays the fast entry of a single configuration.

`trig.sincos` is the kernel's sine and cosine: a branch-free polynomial (2 ulp) that the
lane loops vectorise, libm outside its domain (|q| > 1024 rad).

`constants` holds the numbers shared with the callers: the modes of `evaluate_rows`
(`KernelMode`), the joint kinds of `KChain.ji` (`JointKind`), the primitive kinds of
`KScene.par` (`PrimitiveKind`) and the random streams' layout. It imports no numba:
without numba only it is importable from here (`HAVE_NUMBA` False) and the callers use
their numpy paths.
"""

from __future__ import annotations

from .constants import SEED_STRIDE, STREAM_LAYOUT, JointKind, KernelMode, PrimitiveKind

try:
    import numba  # noqa: F401
except ImportError:  # pragma: no cover - numba is a dependency; exercised only without it
    HAVE_NUMBA = False
else:
    HAVE_NUMBA = True
    from .bundles import KGA, KChain, KOut, KRepair, KScene, Work
    from .compose import (
        evaluate_rows,
        evaluate_rows_parallel,
        matrices_rows,
        matrices_rows_parallel,
    )
    from .hand import hand_kinematics, hand_velocity, pose_velocity
    from .lanes_compose import LANES, evaluate_lanes, evaluate_lanes_parallel

__all__ = [
    "HAVE_NUMBA",
    "KGA",
    "JointKind",
    "KernelMode",
    "PrimitiveKind",
    "SEED_STRIDE",
    "STREAM_LAYOUT",
    "KChain",
    "KOut",
    "KRepair",
    "KScene",
    "LANES",
    "Work",
    "evaluate_rows",
    "evaluate_lanes",
    "evaluate_lanes_parallel",
    "evaluate_rows_parallel",
    "hand_kinematics",
    "hand_velocity",
    "pose_velocity",
    "matrices_rows",
    "matrices_rows_parallel",
]
