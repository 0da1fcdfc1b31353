"""Vectorised population evaluator: AMSIP, AMSI, hand position and clearances of a whole
population of configurations, and the batched repair onto a hand target (the GA's inner
loop, `amsip_pin.planning.ga`).

The GA evaluates every individual of every preview population at every control period, so
this module does it for a population `Q` of shape (P, n) in one batched computation, with no
Python loop over individuals:

    backend="numba"  the compiled kernel (`amsip_pin._kernel.evaluate_rows`: small numba
                     helpers composed, cache=True, fastmath=False; from 8 rows on its block
                     form `evaluate_lanes`, the individuals as SIMD lanes, with the same
                     results bit for bit), with the robot's chain
                     from the per-robot cache of `amsip_pin.kinematics._compiled`; from
                     `parallel_min_rows` (128) rows on it may run multi-threaded (prange over
                     chunks of individuals), chosen by timing (`parallel="auto"`): on a shared
                     machine a preempted thread stalls the parallel barrier; a
                     multi-threaded kernel not yet compiled (nor in numba's cache) is tried
                     only after `_compiled.PARALLEL_COMPILE_S` of serial work, about its
                     compile time (`_compiled.ThreadChoice`). Results are identical either
                     way;
    backend="numpy"  batched numpy: forward kinematics over (P, ...) arrays, then the core's own
                     batched `damped_pinv`, `elementary_symmetric` and `Scene.distances`.
    backend="auto"   numba if it imports, else numpy.

Both compute exactly the quantities of `amsip_pin.avoidance.manipulability` and
`amsip_pin.avoidance.scene` (agreement with the core and with Pinocchio to 1e-10 is tested):

    J_n^+ = J^T (J J^T + lambda^2 I)^-1,  lambda^2 = 0 if s_min >= PINV_EPS, else
            2 PINV_LAMBDA_MAX^2 (1 - u)^2 / (2 - u), u = s_min^2 / PINV_EPS^2  (`_linalg.damping`)
    M_i = J_i (I - J_n^+ J_n)                                              eq (4)
    w_i = sqrt(e_{p_i}(M_i M_i^T)),  AMSI = sum_i w_i,  AMSIP = sum_i w_i phi(d_i)

Pinocchio is the reference: the kinematic chain (parents, joint placements, joint axes, frame
placements) is read once from `robot.model` (`_compiled.chain_from_robot`). Supported joints:
1-DOF revolute (RX, RY, RZ, RevoluteUnaligned) and prismatic (PX, PY, PZ,
PrismaticUnaligned) joints of a kinematic tree (serial chains in practice); a URDF's
continuous joints reach it as revolute joints limited to +-2 pi (`robot.load_robot`), and mimic
joints are refused at loading unless locked. Anything else (spherical, free-flyer, planar,
composite, helical, universal joints) is rejected with a `RobotLoadError`. The task space is
any subset of the task axes (`kinematics.pose`: 0-2 linear, 3-5 angular; m <= 6), the
link points' rows the linear ones.

`repair` moves each individual with up to `steps` damped-least-squares steps and stops as soon
as its hand error is below `tol`; `repair_evaluate` does both in one pass (the FK of the last
iteration is reused by the evaluation when the repair has converged). The kernel's mode
`KernelMode.GA_GENERATION` is the GA's whole generation (breeding, repair, evaluation,
fitness), see `amsip_pin.planning.ga`. The public `ap.amsip` and `ap.link_distances` run its
mode `KernelMode.EVALUATE`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import _kernel
from .._checks import check_array, check_int, check_number, resolve_backend
from .._kernel import KernelMode
from ..avoidance.manipulability import damped_pinv, elementary_symmetric
from ..avoidance.scene import Scene, pack_scene
from ..exceptions import SettingError, ShapeError
from ..kinematics._compiled import (
    HAVE_NUMBA,
    PARALLEL_MIN_P,
    Chain,
    JointType,
    ThreadChoice,
    compiled,
    contiguous,
    evaluation_kernels,
    kernel_scene,
)
from ..kinematics.pose import task_error, task_vector
from ..kinematics.robot import Robot, check_robot

#: Hand error [m] below which the repair stops early (the step would not change q).
REPAIR_TOL = 1e-9
#: Individuals per chunk of the numpy backend (bounds its peak memory).
NUMPY_CHUNK = 4096


class Evaluation(NamedTuple):
    """Batched evaluation of a population (leading axis P; dropped for a single q)."""

    amsip: np.ndarray  # (P,)   AMSIP = sum_i w_i phi(d_i)
    amsi: np.ndarray  # (P,)   AMSI = sum_i w_i
    r_hand: np.ndarray  # (P, task_size) the hand's task vector (`kinematics.pose`): its
    # position in the task axes [m] for a position task; with angular task axes the
    # position rows, then the hand rotation matrix (9, row-major)
    dist: np.ndarray  # (P, k) [m] clearance of each link capsule (inf without a scene)
    w: np.ndarray  # (P, k) shape index of each link point


def _evaluation(out: _kernel.KOut) -> Evaluation:
    """The `Evaluation` among the compiled kernel's outputs."""
    return Evaluation(out.amsip, out.amsi, out.r, out.dist, out.w)


# ----- numpy backend -------------------------------------------------------------------------


def _fk_numpy(ch: Chain, Q: np.ndarray, n_jac: int):
    """Batched forward kinematics: frame positions (P, F, 3), the 6 x n world-aligned
    Jacobians [J_v; J_w] of the first n_jac frames (P, n_jac, 6, n) and the hand rotation
    (P, 3, 3)."""
    P, n = Q.shape
    nj = ch.parent.shape[0]
    R = np.empty((nj, P, 3, 3))
    o = np.empty((nj, P, 3))
    z = np.zeros((nj, P, 3))
    R[0], o[0] = np.eye(3), 0.0
    for j in range(1, nj):
        p = ch.parent[j]
        qj = Q[:, ch.idx_v[j]]
        if ch.jtype[j] == JointType.REVOLUTE:
            loc = (
                ch.A[j, 0]
                + np.sin(qj)[:, None, None] * ch.A[j, 1]
                + (1.0 - np.cos(qj))[:, None, None] * ch.A[j, 2]
            )
            R[j] = R[p] @ loc
            o[j] = o[p] + R[p] @ ch.t_pl[j]
        else:
            R[j] = R[p] @ ch.A[j, 0]
            o[j] = o[p] + np.einsum(
                "pab,pb->pa", R[p], ch.t_pl[j][None, :] + ch.b[j][None, :] * qj[:, None]
            )
        z[j] = R[p] @ ch.b[j]
    pf = o[ch.frame_joint] + np.einsum("fpab,fb->fpa", R[ch.frame_joint], ch.frame_t)
    pf = np.swapaxes(pf, 0, 1)  # (P, F, 3)
    J = np.zeros((P, n_jac, 6, n))
    for f in range(n_jac):
        jf = ch.frame_joint[f]
        for j in range(1, nj):
            if ch.support[jf, j]:
                c = ch.idx_v[j]
                if ch.jtype[j] == JointType.REVOLUTE:
                    J[:, f, :3, c] = np.cross(z[j], pf[:, f] - o[j])
                    J[:, f, 3:, c] = z[j]
                else:
                    J[:, f, :3, c] = z[j]
    return pf, J, R[ch.frame_joint[0]] @ ch.hand_R


def _hand_task(ch: Chain, pf: np.ndarray, R_hand: np.ndarray) -> np.ndarray:
    """The hand's task vector (P, task_size) (`kinematics.pose`)."""
    return task_vector(tuple(ch.axes.tolist()), pf[:, 0], R_hand)


def _evaluate_numpy(ch: Chain, scene: Scene | None, Q: np.ndarray) -> tuple:
    k = ch.ranks.shape[0]
    pf, J, R_hand = _fk_numpy(ch, Q, 1 + k)
    J_hand, J_links = J[:, 0][:, ch.axes], J[:, 1:][:, :, ch.link_axes]
    N = np.eye(Q.shape[1]) - damped_pinv(J_hand) @ J_hand
    M = J_links @ N[:, None]
    G = M @ np.swapaxes(M, -1, -2)
    w = np.zeros((Q.shape[0], k))
    for i, p in enumerate(ch.ranks):
        if p > 0:
            w[:, i] = np.sqrt(elementary_symmetric(G[:, i], int(p)))
    amsi = w.sum(axis=-1)
    if scene is None or not scene.primitives:
        dist = np.full((Q.shape[0], k), np.inf)
        amsip = amsi.copy()
    else:
        dist = scene.distances(pf[:, 1 + k : 1 + 2 * k], pf[:, 1 + 2 * k :], ch.radii)
        amsip = (w * scene.potential(dist)).sum(axis=-1)
    return amsip, amsi, _hand_task(ch, pf, R_hand), dist, w


def _repair_numpy(
    ch: Chain, Q: np.ndarray, targets: np.ndarray, steps: int, tol: float
) -> np.ndarray:
    Q = Q.copy()
    active = np.arange(Q.shape[0])
    axes = tuple(ch.axes.tolist())
    for _ in range(steps):
        pf, J, R_hand = _fk_numpy(ch, Q[active], 1)
        J_hand = J[:, 0][:, ch.axes]
        e = task_error(axes, targets[active], _hand_task(ch, pf, R_hand))
        move = np.einsum("ij,ij->i", e, e) > tol * tol
        active, J_hand, e = active[move], J_hand[move], e[move]
        if active.size == 0:
            break
        Q[active] = np.clip(
            Q[active] + np.einsum("pnm,pm->pn", damped_pinv(J_hand), e), ch.lower, ch.upper
        )
    return Q


# ----- public class ----------------------------------------------------------------------------


#: Largest |R R^T - I| of a target's rotation matrix.
ROTATION_TOL = 1e-6


def check_targets(robot: Robot, targets, P: int) -> np.ndarray:
    """Hand targets (task vectors, `kinematics.pose`) of shape (task_size,) or (P,
    task_size), as a C-contiguous (P, task_size) array; a target's rotation (angular task
    axes) must be a rotation matrix (`ROTATION_TOL`)."""
    m = robot.task_size
    what = "hand positions [m]" if not robot.rotation_axes else "task vectors (position, R)"
    t = check_array("targets", targets, None, f"({m},) or ({P}, {m}) {what}", finite=False)
    if t.shape == (m,):
        t = np.broadcast_to(t, (P, m))
    elif t.shape != (P, m):
        raise ShapeError("targets", f"({m},) or ({P}, {m})", t.shape)
    if not np.isfinite(t).all():
        raise SettingError("targets", "non-finite values", f"finite {what}")
    check_target_rotations(robot, t)
    return np.ascontiguousarray(t)


def check_target_rotations(robot: Robot, targets: np.ndarray) -> None:
    """With angular task axes, that the rotations of finite (P, task_size) targets are
    rotation matrices (`ROTATION_TOL`; SettingError otherwise)."""
    if robot.rotation_axes:
        R = targets[:, robot.m_links :].reshape(-1, 3, 3)
        off = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(axis=(1, 2))
        if (off > ROTATION_TOL).any() or (np.linalg.det(R) < 0).any():
            raise SettingError(
                "targets", "a rotation that is not orthonormal", "rotation matrices (det +1)"
            )


class PopulationEvaluator:
    """Batched AMSIP / AMSI / hand position / clearances of a population, and its repair.

    Args:
        robot: The robot (its Pinocchio model gives the kinematic chain).
        scene: The scene for AMSIP's distances; None (or an empty scene) gives AMSIP = AMSI.
        backend: "numba" (compiled kernel), "numpy" (batched numpy) or "auto" (numba if
            available).
        parallel: numba backend: "auto" (multi-threaded for >= `parallel_min_rows` rows when
            timing says it is faster), True or False.

    Raises:
        SettingError: unknown backend, or "numba" requested without numba installed.
        RobotLoadError: the model has a joint other than 1-DOF revolute/prismatic.
    """

    def __init__(
        self, robot: Robot, scene: Scene | None = None, backend: str = "auto", parallel="auto"
    ):
        if parallel not in ("auto", True, False):
            raise SettingError("parallel", parallel, '"auto", True or False')
        backend = resolve_backend(backend, HAVE_NUMBA)
        if scene is not None and not isinstance(scene, Scene):
            raise SettingError("scene", scene, "an amsip_pin.Scene or None")
        self.robot = check_robot(robot)
        self.scene = scene if scene is not None and scene.primitives else None
        self.backend = backend
        self._compiled = compiled(self.robot)
        self.chain: Chain = self._compiled.chain
        if HAVE_NUMBA:
            self._kscene = kernel_scene(self.scene, pack_scene)
            self._no_targets = np.empty((0, self.robot.task_size))
            self._no_ga = _kernel.KGA(
                1, np.empty(0), np.uint64(0), np.zeros(3, np.int64), np.zeros(4), 1.0
            )
        #: Serial or multi-threaded kernel (`_compiled.ThreadChoice`): "auto" by timing.
        self.threads = ThreadChoice(parallel, PARALLEL_MIN_P)

    @property
    def m(self) -> int:
        return self.robot.m

    # ----- input checking ---------------------------------------------------------------------
    def _check_targets(self, targets, P: int) -> np.ndarray:
        return check_targets(self.robot, targets, P)

    # ----- the kernels --------------------------------------------------------------------------
    def kernel(
        self, mode: int, Q, targets=None, steps: int = 0, ga=None, eps_fit=1.0, tol: float = 0.0
    ) -> _kernel.KOut:
        """Run the compiled kernel in `mode` (a `KernelMode` of `_kernel.evaluate_rows`);
        returns its outputs, a `_kernel.KOut` (Q: the repaired or bred rows, amsip, amsi, r
        (the hand's task vectors), dist, w, and for GA_GENERATION fit, err (the position
        error [m]) and err_R (the angle error [rad]); the outputs a mode does not compute
        have 0 rows).

        `ga` = (P_pop, fit_old (rows,), base seed (1,) uint64,
        ga_i int64 [n_elite, tournament, n_immigrants], ga_f [crossover_rate, blend_alpha,
        mutation_rate, mutation_std]) for GA_GENERATION.
        """
        c = self._compiled
        rows, n = Q.shape
        k = c.k
        ev_rows = rows if mode != KernelMode.REPAIR else 0
        fit_rows = rows if mode == KernelMode.GA_GENERATION else 0
        out = _kernel.KOut(
            np.empty((rows, n)) if mode != KernelMode.EVALUATE else np.empty((0, n)),
            np.empty(ev_rows),
            np.empty(ev_rows),
            np.empty((ev_rows, c.size)),
            np.empty((ev_rows, k)),
            np.empty((ev_rows, k)),
            np.empty(fit_rows),
            np.empty(fit_rows),
            c.empty[2],
            c.empty[0],
            np.zeros(fit_rows),
        )
        T = self._no_targets if targets is None else contiguous(targets)
        rep = _kernel.KRepair(T, int(steps), float(tol))
        if ga is None:
            kga = self._no_ga
        else:
            P_pop, fit_old, seed, ga_i, ga_f = ga
            kga = _kernel.KGA(
                int(P_pop),
                contiguous(fit_old),
                np.uint64(seed[0]),
                np.ascontiguousarray(ga_i, dtype=np.int64),
                contiguous(ga_f),
                float(eps_fit),
            )
        args = (int(mode), contiguous(Q), c.kchain, self._kscene, rep, kga, out)
        self.threads.run(mode, rows, *evaluation_kernels(rows), args)
        return out

    @property
    def parallel(self) -> bool | str:
        """Use the multi-threaded kernel: "auto" (by timing), True or False."""
        return self.threads.parallel

    @parallel.setter
    def parallel(self, value: bool | str) -> None:
        if value not in ("auto", True, False):
            raise SettingError("parallel", value, '"auto", True or False')
        self.threads.parallel = value

    @property
    def parallel_min_rows(self) -> int:
        """Populations (rows) at least this large may use the multi-threaded kernel."""
        return self.threads.min_rows

    @parallel_min_rows.setter
    def parallel_min_rows(self, value: int) -> None:
        self.threads.min_rows = check_int("parallel_min_rows", value, lo=1)

    @property
    def n_threads(self) -> int:
        """numba's threads (the multi-threaded kernel runs 2 chunks per thread)."""
        return self.threads.n_threads

    # ----- public API ---------------------------------------------------------------------------
    def set_scene(self, scene: Scene | None) -> None:
        """Evaluate against `scene` from now on: a moving scene's `Scene.at(t)`, its
        primitives where they are at the period's time (packed anew each call, not cached:
        a moving scene is a new scene every period)."""
        if scene is not None and not isinstance(scene, Scene):
            raise SettingError("scene", scene, "an amsip_pin.Scene or None")
        self.scene = scene if scene is not None and scene.primitives else None
        if HAVE_NUMBA:
            if self.scene is None:
                self._kscene = kernel_scene(None, pack_scene)
            else:
                par, rho = pack_scene(self.scene)
                self._kscene = _kernel.KScene(np.ascontiguousarray(par, dtype=float), float(rho))

    def evaluate(self, Q) -> Evaluation:
        """AMSIP, AMSI, hand position (task axes), clearances and shape indices of `Q`.

        Args:
            Q: Joint angles [rad], shape (P, n) (or (n,): the fields lose their P axis).

        Returns:
            `Evaluation(amsip (P,), amsi (P,), r_hand (P, task_size), dist (P, k) [m],
            w (P, k))`; r_hand is the hand position [m] of a position task (the task vector
            with angular task axes, `kinematics.pose`).
        """
        Q, single = self.robot.check_q(Q)
        Q = np.ascontiguousarray(Q)
        if self.backend == "numba":
            ev = _evaluation(self.kernel(KernelMode.EVALUATE, Q))
        else:
            parts = [
                _evaluate_numpy(self.chain, self.scene, Q[s : s + NUMPY_CHUNK])
                for s in range(0, Q.shape[0], NUMPY_CHUNK)
            ]
            ev = Evaluation(*(np.concatenate(f) for f in zip(*parts, strict=True)))
        return Evaluation(*(f[0] for f in ev)) if single else ev

    def repair(self, Q, targets, steps: int = 3, tol: float = REPAIR_TOL) -> np.ndarray:
        """Move every individual toward its hand target: up to `steps` damped-least-squares
        steps

            q <- clip(q + J_n^+(q) e(q), lower, upper),  e = r_d - r(q)

        with the core's damped pseudo-inverse (exactly Moore-Penrose away from singularities);
        with angular task axes J_n is the task Jacobian and e the task error (p_d - p,
        log3(R_d R^T)) of `kinematics.pose`, a 6-D step for the pose. An individual stops
        as soon as its hand error |e| <= `tol`.

        Args:
            Q: Joint angles [rad], shape (P, n) (or (n,)).
            targets: Hand targets r_d [m] in the task axes, shape (m,) or (P, m); with
                angular task axes task vectors (task_size,) or (P, task_size): the
                position rows and the target rotation (`kinematics.pose`).
            steps: Maximum number of steps (>= 0).
            tol: Hand error at which an individual stops (default 1e-9): |e| of the task
                error e = (p_d - p [m], log3(R_d R^T) [rad]) (1 mrad counts as 1 mm).

        Returns:
            The repaired configurations, same shape as `Q` (a new array).
        """
        Q, single = self.robot.check_q(Q)
        steps = self._check_steps(steps)
        tol = check_number("tol", tol, lo=0.0)
        T = self._check_targets(targets, Q.shape[0])
        Q = np.ascontiguousarray(Q)
        if steps == 0:
            out = Q.copy()
        elif self.backend == "numba":
            out = self.kernel(KernelMode.REPAIR, Q, T, steps, tol=tol).Q
        else:
            out = _repair_numpy(self.chain, Q, T, steps, tol)
        return out[0] if single else out

    def repair_evaluate(
        self, Q, targets, steps: int = 3, tol: float = REPAIR_TOL
    ) -> tuple[np.ndarray, Evaluation]:
        """`repair` then `evaluate` of the repaired population in one pass (used by the GA).

        Returns:
            (Q_repaired (P, n), Evaluation of Q_repaired).
        """
        Q, single = self.robot.check_q(Q)
        steps = self._check_steps(steps)
        tol = check_number("tol", tol, lo=0.0)
        T = self._check_targets(targets, Q.shape[0])
        Q = np.ascontiguousarray(Q)
        if self.backend == "numba":
            kout = self.kernel(KernelMode.REPAIR_EVALUATE, Q, T, steps, tol=tol)
            Qr, ev = kout.Q, _evaluation(kout)
        else:
            Qr = _repair_numpy(self.chain, Q, T, steps, tol)
            ev = self.evaluate(Qr)
        if single:
            return Qr[0], Evaluation(*(f[0] for f in ev))
        return Qr, ev

    @staticmethod
    def _check_steps(steps) -> int:
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 0:
            raise SettingError("steps", steps, "an integer >= 0")
        return int(steps)
