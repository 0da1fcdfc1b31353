"""The compiled path of the public computations: the robot's kinematic tree read once into
flat arrays (`Chain`), cached per robot, and the calls of the kernel (`_kernel`).

The cache cannot go stale: it is keyed by the `Robot` object itself (a weak reference, so
a robot that is no longer used is dropped with its entry; a `Robot` is immutable) and, per
robot, by the scene's value (a `Scene` is a frozen, hashable value). Nothing is stored on
the robot or its Pinocchio model.

Without numba (`HAVE_NUMBA` False) the public functions use their numpy path.
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np

from .. import _kernel
from .._checks import resolve_backend
from .._kernel import JointKind, KernelMode
from ..exceptions import RobotLoadError
from .linalg import PINV_EPS, PINV_LAMBDA_MAX
from .robot import Robot

#: numba imports (a declared dependency); without it the public functions use their numpy path.
HAVE_NUMBA = _kernel.HAVE_NUMBA
if HAVE_NUMBA:
    import numba


_REVOLUTE = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
    "JointModelRevoluteUnaligned": None,
}
_PRISMATIC = {
    "JointModelPX": (1.0, 0.0, 0.0),
    "JointModelPY": (0.0, 1.0, 0.0),
    "JointModelPZ": (0.0, 0.0, 1.0),
    "JointModelPrismaticUnaligned": None,
}


@dataclass(frozen=True, eq=False)
class Chain:
    """Flat arrays describing the robot's kinematic tree and the frames the kernel needs.

    Joint j's placement in its parent is (R_pl, t_pl); its motion about/along the unit axis a
    (joint frame) is Rot(a, q) or a q. With K = [a]_x, R_pl Rot(a, q) = A0 + sin q A1 +
    (1 - cos q) A2 with A0 = R_pl, A1 = R_pl K, A2 = R_pl K^2 (Rodrigues). `b = R_pl a` is the
    axis in the parent frame. Frame rows: 0 the hand, 1..k the link points, k+1..2k the
    segment starts, 2k+1..3k the segment ends; frames 0..k also get Jacobians: the hand's
    rows are the task axes (0-2 linear, 3-5 angular, `kinematics.pose`), the link points'
    the linear task axes (`link_axes`).
    """

    parent: np.ndarray  # (nj,) int64, parent joint (0 = universe)
    jtype: np.ndarray  # (nj,) int64 `JointType`: universe, revolute, prismatic
    idx_v: np.ndarray  # (nj,) int64, column of the joint in q and in the Jacobians
    A: np.ndarray  # (nj, 3, 3, 3) A0, A1, A2
    t_pl: np.ndarray  # (nj, 3)
    b: np.ndarray  # (nj, 3)
    frame_joint: np.ndarray  # (F,) int64
    frame_t: np.ndarray  # (F, 3) frame origin in its joint's frame
    support: np.ndarray  # (nj, nj) int64: support[j, i] = 1 if joint i moves joint j
    axes: np.ndarray  # (m,) int64 task axes (0-2 linear, 3-5 angular)
    link_axes: np.ndarray  # (m_links,) int64 the linear task axes (rows of the link points)
    hand_R: np.ndarray  # (3, 3) the hand frame's rotation in its joint's frame
    ranks: np.ndarray  # (k,) int64 generic ranks
    radii: np.ndarray  # (k,) link capsule radii [m]
    lower: np.ndarray  # (n,)
    upper: np.ndarray  # (n,)
    ji: np.ndarray  # (nj, 3 + nj) int64: parent, `JointKind`, idx_v, support row (kernel)
    jd: np.ndarray  # (nj, 33): A0, A1, A2 (row-major), t_pl, b (kernel)

    def kernel(self) -> Any:
        """The `_kernel.KChain` bundle."""
        return _kernel.KChain(
            self.ji,
            self.jd,
            self.frame_joint,
            self.frame_t,
            self.axes,
            self.link_axes,
            self.hand_R,
            self.ranks,
            self.radii,
            self.lower,
            self.upper,
            float(PINV_EPS),
            float(PINV_LAMBDA_MAX),
        )


class JointType(IntEnum):
    """`Chain.jtype`: a joint's motion (the numpy path's forward kinematics reads it)."""

    UNIVERSE = 0  # row 0: the world frame
    REVOLUTE = 1
    PRISMATIC = 2


def _joint_axis(model, j: int) -> tuple[JointType, np.ndarray]:
    """The type and unit axis (in the joint frame) of joint j of `model`; `RobotLoadError`
    for a joint the compiled evaluator does not support."""
    jm = model.joints[j]
    kind = jm.shortname()
    if kind in _REVOLUTE:
        jtype, axis = JointType.REVOLUTE, _REVOLUTE[kind]
    elif kind in _PRISMATIC:
        jtype, axis = JointType.PRISMATIC, _PRISMATIC[kind]
    else:
        raise RobotLoadError(
            f"joint {model.names[j]!r} is a {kind}; the compiled evaluator supports "
            "1-DOF revolute (RX, RY, RZ, RevoluteUnaligned) and prismatic (PX, PY, PZ, "
            "PrismaticUnaligned) joints only"
        )
    if jm.nq != 1 or jm.nv != 1 or jm.idx_q != jm.idx_v:
        raise RobotLoadError(
            f"joint {model.names[j]!r}: nq = nv = 1 with idx_q = idx_v "
            "is required by the compiled evaluator"
        )
    a = np.asarray(jm.extract().axis if axis is None else axis, float)
    return jtype, a / np.linalg.norm(a)


def _kernel_kind(jtype: JointType, a: np.ndarray, R_pl: np.ndarray) -> JointKind:
    """The kernel's `JointKind` of a joint of type `jtype`, unit axis `a` and placement
    rotation `R_pl`: a rotation about x, y or z of the parent frame where it is one."""
    if jtype == JointType.PRISMATIC:
        return JointKind.PRISMATIC
    aligned = [c for c in range(3) if np.array_equal(a, np.eye(3)[c])]
    if aligned and np.array_equal(R_pl, np.eye(3)):
        return (JointKind.ROT_X, JointKind.ROT_Y, JointKind.ROT_Z)[aligned[0]]
    return JointKind.REVOLUTE


def chain_from_robot(robot: Robot) -> Chain:
    """Read the kinematic tree of `robot.model` into a `Chain`; reject unsupported joints."""
    model = robot.model
    nj = model.njoints
    parent = np.zeros(nj, np.int64)
    jtype = np.full(nj, JointType.UNIVERSE, np.int64)
    idx_v = np.zeros(nj, np.int64)
    A = np.zeros((nj, 3, 3, 3))
    A[0, 0] = np.eye(3)
    t_pl = np.zeros((nj, 3))
    b = np.zeros((nj, 3))
    support = np.zeros((nj, nj), np.int64)
    kernel_kind = np.full(nj, JointKind.UNIVERSE, np.int64)
    for j in range(1, nj):
        jtype[j], a = _joint_axis(model, j)
        K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        M = model.jointPlacements[j]
        R_pl = np.array(M.rotation)
        parent[j], idx_v[j] = model.parents[j], model.joints[j].idx_v
        A[j, 0], A[j, 1], A[j, 2] = R_pl, R_pl @ K, R_pl @ K @ K
        t_pl[j], b[j] = np.array(M.translation), R_pl @ a
        kernel_kind[j] = _kernel_kind(JointType(jtype[j]), a, R_pl)
        for i in model.supports[j]:
            if i > 0:
                support[j, i] = 1
    names = [
        robot.hand_frame,
        *robot.link_frames,
        *(s.start for s in robot.segments),
        *(s.end for s in robot.segments),
    ]
    fids = [robot.frame_id(f) for f in names]
    frame_joint = np.array([model.frames[f].parentJoint for f in fids], np.int64)
    frame_t = np.array([np.array(model.frames[f].placement.translation) for f in fids])
    ji = np.ascontiguousarray(
        np.concatenate([parent[:, None], kernel_kind[:, None], idx_v[:, None], support], axis=1)
    )
    jd = np.ascontiguousarray(np.concatenate([A.reshape(nj, 27), t_pl, b], axis=1))
    return Chain(
        ji=ji,
        jd=jd,
        parent=parent,
        jtype=jtype,
        idx_v=idx_v,
        A=np.ascontiguousarray(A),
        t_pl=t_pl,
        b=b,
        frame_joint=frame_joint,
        frame_t=np.ascontiguousarray(frame_t),
        support=support,
        axes=np.array(robot.task_axes, np.int64),
        link_axes=np.array(robot.position_axes, np.int64),
        hand_R=np.ascontiguousarray(model.frames[fids[0]].placement.rotation, dtype=float),
        ranks=np.array(robot.generic_ranks, np.int64),
        radii=np.array([s.radius for s in robot.segments], float),
        lower=np.ascontiguousarray(robot.lower, dtype=float),
        upper=np.ascontiguousarray(robot.upper, dtype=float),
    )


# ----- the cache: one compiled robot per Robot object, one packed scene per scene value ----------


@dataclass(eq=False)
class CompiledRobot:
    """A robot's `Chain` and its kernel bundle (no reference to the `Robot`, so the
    weak-keyed cache can drop it). m: the task's rows; ml: the link points' rows (the linear
    task axes); size: the task vector's size (`kinematics.pose`)."""

    chain: Chain
    n: int
    k: int
    m: int
    ml: int = field(init=False)
    size: int = field(init=False)
    kchain: Any = field(init=False)
    empty: tuple = field(init=False)
    empty_q: np.ndarray = field(init=False)
    empty_r: np.ndarray = field(init=False)
    no_repair: Any = field(init=False)
    no_ga: Any = field(init=False)

    def __post_init__(self) -> None:
        k, m, n = self.k, self.m, self.n
        self.ml = ml = int(self.chain.link_axes.shape[0])
        self.size = ml + (9 if m > ml else 0)
        if not HAVE_NUMBA:  # pragma: no cover - the numpy paths need only the chain
            self.kchain = self.no_repair = self.no_ga = None
            return
        self.kchain = self.chain.kernel()
        # the zero-row outputs that the kernel skips, and the bundles of a plain evaluation
        self.empty = (np.empty(0), np.empty((0, k)), np.empty((0, k, ml, n)))
        self.empty_q, self.empty_r = np.empty((0, n)), np.empty((0, self.size))
        self.no_repair = _kernel.KRepair(np.empty((0, self.size)), 0, 0.0)
        self.no_ga = _kernel.KGA(
            1, np.empty(0), np.uint64(0), np.zeros(3, np.int64), np.zeros(4), 1.0
        )


_SCENES: dict = {}


def kernel_scene(scene: object, pack: Callable[[Any], tuple[np.ndarray, float]]) -> Any:
    """The kernel's `KScene` of `scene` (None: no primitives), cached by the scene's value;
    `pack(scene)` gives (params (S, 16), rho)."""
    if scene is None:
        return _EMPTY_SCENE
    ks = _SCENES.get(scene)
    if ks is None:
        if len(_SCENES) >= 64:  # a sweep over many scenes: keep the cache small
            _SCENES.clear()
        par, rho = pack(scene)
        ks = _SCENES[scene] = _kernel.KScene(np.ascontiguousarray(par, dtype=float), float(rho))
    return ks


def use_compiled(backend: object, *, stacklevel: int = 3) -> bool:
    """Validate a public function's `backend` ("auto", "numba" or "numpy"; the former
    "compiled" is "numba", with a `DeprecationWarning`); whether the compiled path runs
    ("auto" falls back to numpy without numba)."""
    return resolve_backend(backend, HAVE_NUMBA, stacklevel=stacklevel + 1) == "numba"


_CACHE: weakref.WeakKeyDictionary[Robot, CompiledRobot] = weakref.WeakKeyDictionary()


def compiled(robot: Robot) -> CompiledRobot:
    """The cached `CompiledRobot` of `robot` (built on first use)."""
    c = _CACHE.get(robot)
    if c is None:
        c = _CACHE[robot] = CompiledRobot(chain_from_robot(robot), robot.nq, robot.n_links, robot.m)
    return c


def empty_scene() -> Any:
    """The kernel's scene without primitives (clearances inf, AMSIP = AMSI)."""
    return _EMPTY_SCENE


if HAVE_NUMBA:
    _EMPTY_SCENE = _kernel.KScene(np.zeros((0, 16)), 1.0)


# ----- serial or multi-threaded -------------------------------------------------------------------

#: Evaluations of at least this many rows run the block kernel (`_kernel.lanes_compose`: the
#: rows are SIMD lanes), fewer the one-row kernel (`_kernel.compose`); the results are the
#: same, bit for bit.
LANES_MIN_ROWS = 8


def evaluation_kernels(rows: int) -> tuple[Any, Any]:
    """(serial, multi-threaded) kernels of `evaluate_rows`' modes for a call of `rows`."""
    if rows >= LANES_MIN_ROWS:
        return _kernel.evaluate_lanes, _kernel.evaluate_lanes_parallel
    return _kernel.evaluate_rows, _kernel.evaluate_rows_parallel


#: Kernel calls with at least this many rows may run multi-threaded.
PARALLEL_MIN_P = 128


def numba_threads() -> int:
    """numba's thread count, without starting its thread pool when it is not running yet
    (`numba.get_num_threads` starts it): a process that runs only serial kernels never
    loads the threading layer, and a process that has not started it may still fork
    (`paper.figures` forks its workers only then: OpenMP does not survive fork())."""
    if not HAVE_NUMBA:
        return 1
    from numba.core import config
    from numba.np.ufunc import parallel

    if getattr(parallel, "_is_initialized", False):
        return int(numba.get_num_threads())
    return int(vars(config)["NUMBA_NUM_THREADS"])  # set at numba's import from the environment


#: Serial kernel time [s] an "auto" `ThreadChoice` spends on one key before it compiles a
#: multi-threaded kernel that is neither compiled in this process nor in numba's disk cache
#: (ski rental: compiling it costs about this much, measured 28-37 s for
#: `evaluate_lanes_parallel` and `matrices_rows_parallel` on a 2-core Xeon; waiting this
#: long costs at most twice what compiling at once would, and nothing when the process ends
#: sooner). A compiled or cached one is tried at once.
PARALLEL_COMPILE_S = 30.0


def kernel_available(dispatcher: Any, args: tuple) -> bool:
    """Whether `dispatcher` runs `args` without compiling: an overload in this process, or
    one in numba's on-disk cache for their types (numba's cache index, read without loading
    the code; False where it cannot be read)."""
    if dispatcher.overloads:
        return True
    cache: Any = getattr(dispatcher, "_cache", None)
    try:
        sig = tuple(numba.typeof(a) for a in args)
        key = cache._index_key(sig, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba's private cache API: unknown means "compile"
        return False


class ThreadChoice:
    """Serial or multi-threaded kernel for a call of `rows` rows (results are identical).

    Below `min_rows` rows: serial. `parallel=True/False` forces the choice. "auto": the
    faster of the two by their recent timings for this (key, rows), trying the slower one
    again after 32 calls, and after twice as many calls each time it is still slower (up to
    4096): on a shared machine, or between kernel calls interleaved with other work (the
    control loop), the worker threads sleep and a woken or preempted thread stalls the
    parallel kernel's barrier for milliseconds. "auto" first tries the multi-threaded kernel
    only where it needs no compiling (`available`), or once the serial one has run
    `PARALLEL_COMPILE_S` on this key (a fresh install does not pay a second compile for
    work shorter than it).
    """

    def __init__(self, parallel: bool | str = "auto", min_rows: int = PARALLEL_MIN_P):
        self.parallel = parallel
        self.min_rows = min_rows
        self.n_threads = numba_threads()
        self.timings: dict = {}
        #: (key, rows) -> [calls until the slower choice is tried again, interval]
        self.retry: dict = {}
        #: key -> serial kernel time [s] so far (the ski rental of `PARALLEL_COMPILE_S`),
        #: from the key's second call on (its first may compile the serial kernel)
        self.serial_s: dict = {}
        #: keys whose multi-threaded kernel was found neither compiled nor cached (not
        #: asked again: the question reads numba's cache index from disk)
        self.unavailable: set = set()

    def choose(self, key: object, rows: int, available: Callable[[], bool] | None = None) -> bool:
        """Whether the call runs the multi-threaded kernel; `available()`: whether that
        kernel runs without compiling (`kernel_available`; None: assumed)."""
        if _SERIAL_PROCESS or self.n_threads < 2 or rows < self.min_rows or self.parallel is False:
            return False
        if self.parallel is True:
            return True
        t_par = self.timings.get((key, rows, True))
        t_ser = self.timings.get((key, rows, False))
        if t_par is None:
            if available is None or self.serial_s.get(key, 0.0) >= PARALLEL_COMPILE_S:
                return True
            if key in self.unavailable:
                return False
            if available():
                return True
            self.unavailable.add(key)
            return False
        if t_ser is None:
            return False
        best = t_par <= t_ser
        r = self.retry.setdefault((key, rows), [32, 32])
        r[0] -= 1
        return best if r[0] > 0 else not best

    def run(self, key: object, rows: int, serial: Any, multi: Any, args: tuple) -> None:
        """Call `serial(0, rows, *args)` or `multi(2 n_threads, *args)` (the kernels'
        calling conventions), as `choose` says for (key, rows), and `record` its time."""
        n_chunks = 2 * self.n_threads
        parallel = self.choose(key, rows, lambda: kernel_available(multi, (n_chunks, *args)))
        t0 = time.perf_counter()
        if parallel:
            call_kernel(multi, n_chunks, *args)
        else:
            call_kernel(serial, 0, rows, *args)
        self.record(key, rows, parallel, time.perf_counter() - t0)

    def record(self, key: object, rows: int, parallel: bool, dt: float) -> None:
        """Remember the time [s] of a call (only where "auto" chooses by timing)."""
        if self.parallel != "auto" or rows < self.min_rows:
            return
        k = (key, rows, parallel)
        if not parallel:
            if key in self.serial_s:  # not the key's first call: that one may compile
                self.serial_s[key] += dt
            else:
                self.serial_s[key] = 0.0
        old = self.timings.get(k)
        # quick to believe an improvement, slow to believe one slow call (OS preemption)
        self.timings[k] = dt if old is None or dt < old else 0.7 * old + 0.3 * dt
        r = self.retry.get((key, rows))
        if r is not None and r[0] <= 0:  # this was the retry of the slower choice
            other = self.timings.get((key, rows, not parallel))
            still_slower = other is not None and self.timings[k] > other
            r[1] = min(2 * r[1], 4096) if still_slower else 32
            r[0] = r[1]


_PUBLIC_THREADS = ThreadChoice()

#: True in a process that must run only the serial kernels (`serial_process`).
_SERIAL_PROCESS = False


def serial_process() -> None:
    """Run only the serial kernels in this process, whatever a `ThreadChoice` says.

    The initializer of worker processes that already run one per core (`reproduce`'s
    forked workers): there the multi-threaded kernels only oversubscribe the cores, and
    loading them (and numba's thread pool) costs each worker private memory (how much:
    docs/design/measurements.md).
    """
    global _SERIAL_PROCESS
    _SERIAL_PROCESS = True


# ----- calls with little Python overhead ----------------------------------------------------------

_ENTRY: dict = {}


def call_kernel(dispatcher: Any, *args: Any) -> None:
    """Call a compiled kernel, skipping numba's type dispatch from the second call on.

    Every argument is built by this module with one fixed type (C-contiguous, writeable
    float64/int64 arrays of fixed dimensions, floats), so each kernel has one signature;
    the first call goes through the dispatcher, which compiles or loads it, and its compiled
    entry point is kept when the argument types match that signature.
    """
    entry = _ENTRY.get(dispatcher)
    if entry is None:
        dispatcher(*args)
        res = dispatcher.overloads.get(tuple(numba.typeof(a) for a in args))
        if res is not None and len(dispatcher.overloads) == 1:
            _ENTRY[dispatcher] = res.entry_point
        return
    entry(*args)


_FLOAT64 = np.dtype(np.float64)


def contiguous(Q: Any) -> np.ndarray:
    """Q as a writeable, aligned, C-contiguous float64 array (the kernels' argument type):
    Q itself when it is one (checked cheaply: it runs several times per control period)."""
    if type(Q) is np.ndarray and Q.dtype is _FLOAT64:
        flags = Q.flags
        if flags.c_contiguous and flags.writeable and flags.aligned:
            return Q
    return np.array(Q, dtype=np.float64, order="C")


def public_outputs(c: CompiledRobot, Q: np.ndarray, kscene: Any, what: str) -> np.ndarray:
    """The compiled output `what` of a public function for Q (P, n).

    `what`: "manip", "M", "w" and "amsi" (no scene) run `matrices_rows`; "dist" and
    "amsip" `evaluate_rows` (`KernelMode.EVALUATE`, the evaluator's own kernel).
    """
    P = Q.shape[0]
    e1, ek, eM = c.empty
    Q = contiguous(Q)
    if what in ("dist", "amsip"):
        w, dist, amsi, amsip = np.empty((P, c.k)), np.empty((P, c.k)), np.empty(P), np.empty(P)
        r = np.empty((P, c.size))
        out = _kernel.KOut(c.empty_q, amsip, amsi, r, dist, w, e1, e1, eM, e1, e1)
        mode = int(KernelMode.EVALUATE)  # an int: the kernels' one signature (`call_kernel`)
        args: tuple = (mode, Q, c.kchain, kscene, c.no_repair, c.no_ga, out)
        kernels: tuple[Any, Any] = evaluation_kernels(P)
        results = {"dist": dist, "amsip": amsip}
    else:
        manip = np.empty(P) if what == "manip" else e1
        M = np.empty((P, c.k, c.ml, c.n)) if what == "M" else eM
        w = np.empty((P, c.k)) if what == "w" else ek
        amsi = np.empty(P) if what == "amsi" else e1
        out = _kernel.KOut(c.empty_q, e1, amsi, c.empty_r, ek, w, e1, e1, M, manip, e1)
        args = (Q, c.kchain, out)
        kernels = (_kernel.matrices_rows, _kernel.matrices_rows_parallel)
        results = {"manip": manip, "M": M, "w": w, "amsi": amsi}
    _PUBLIC_THREADS.run(what, P, *kernels, args)
    return results[what]
