"""The 1-step GA of Multi-Preview control (the paper's section III: the imaginary
manipulators q~_d(t_i*) of eq 7).

One population per preview point t_i* = t + i t~ (i = 1..p); an individual is a full joint
vector q within the joint limits. Each call of `OneStepGA.step` runs exactly one generation:

1. breed (from the second call on): the `n_elite` best individuals of each population are
   kept; every other child is made from two parents chosen by tournament selection (size
   `tournament`), by blend crossover BLX-alpha with probability `crossover_rate`
   (q = q_a + u (q_b - q_a), u ~ U(-alpha, 1 + alpha) per joint; otherwise q = q_a), then
   Gaussian mutation (each joint with probability `mutation_rate`, N(0, mutation_std^2)
   [rad]), and clipping to the limits; the last `immigrants` children are fresh random
   individuals (uniform within the limits), which keeps a population exploring other peaks;
2. repair (Lamarckian: the repaired individual replaces the original): up to `repair_steps`
   damped-least-squares steps q <- clip(q + J_n^+ (r_d(t_i*) - r(q))) toward the population's
   hand target, stopping once the hand error is below `repair_tol`; with angular task axes
   (`kinematics.pose`) a step of the whole task, q <- clip(q + J_n^+ e), e = (p_d - p,
   log3(R_d R^T)) the task error (a 6-D step for the pose), with the same damping schedule;
3. fitness of the repaired individual: F = AMSIP(q) exp(-(|e| / error_eps)^2), with
   e = r_d(t_i*) - r(q) the remaining hand error [m] (default error_eps = 2 mm: an individual
   1 mm off keeps 78 % of its AMSIP, one 5 mm off under 0.2 %); for the pose |e|^2 =
   |p_d - p|^2 + |log3(R_d R^T)|^2: 1 mrad of angle counts as 1 mm. The hand error is
   reported in position (`hand_error` [m]) and angle (`angle_error` [rad]).

The populations persist across calls, so each keeps tracking its moving target; the best
individual of population i is the imaginary manipulator's shape q~_d(t_i*). The whole set of
p x P individuals is repaired and evaluated as one batch by `PopulationEvaluator` (one
compiled kernel call per generation with the numba backend, breeding included). All random
numbers come from one `numpy.random.Generator` seeded by `seed`: the same seed and the same
sequence of calls give identical results.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, NamedTuple

import numpy as np

from .._checks import check_array, check_backend, check_int, check_memory, check_number
from .._kernel import SEED_STRIDE, KernelMode
from ..avoidance.scene import Scene
from ..exceptions import SettingError
from ..kinematics.pose import error_norms, task_error
from ..kinematics.robot import Robot, check_robot
from .evaluator import PopulationEvaluator, check_target_rotations


class GAResult(NamedTuple):
    """One generation's outcome (leading axis p = preview point; absent for `solve`, whose
    best_fitness, hand_error and best_amsip are floats)."""

    best_q: np.ndarray  # (p, n) [rad] best individual of each population
    best_fitness: np.ndarray | float  # (p,) its fitness AMSIP exp(-(|e|/eps)^2)
    hand_error: np.ndarray | float  # (p,) [m] its remaining hand error |r_d - r(q)|
    population: np.ndarray  # (p, P, n) [rad] the repaired, evaluated populations
    best_amsip: np.ndarray | float  # (p,) AMSIP of the best individual
    fitness: np.ndarray  # (p, P) fitness of every individual
    angle_error: np.ndarray | float = 0.0  # (p,) [rad] its remaining hand angle error
    # |log3(R_d R^T)| over the angular task axes (zeros for a position task)


@dataclass(frozen=True)
class GAOptions:
    """The operator settings of `OneStepGA` (validated at construction; the ranges that
    depend on the population size are checked by the GA).

    Args:
        crossover_rate: Probability of blend crossover per child, in [0, 1].
        blend_alpha: BLX-alpha extension, >= 0.
        mutation_rate: Probability of mutating each joint of a child, in [0, 1].
        mutation_std: Standard deviation [rad] of the Gaussian mutation, >= 0.
        tournament: Tournament size, 1..P.
        n_elite: Individuals kept unchanged (then re-repaired) per population, 0..P-1.
        repair_steps: Maximum damped-least-squares repair steps per generation, >= 0.
        repair_tol: Hand error [m] at which the repair of an individual stops, >= 0 (with
            angular task axes of the task error |e|, 1 mrad counting as 1 mm).
        error_eps: eps [m] of the fitness penalty exp(-(|e|/eps)^2), > 0 (the same).
        init_std: Spread [rad] of the initial populations around q0, >= 0.
        immigrants: Children per population and generation replaced by fresh individuals
            drawn uniformly within the limits (keeps exploring other peaks), 0..P-1-n_elite.
        backend: Evaluator backend, "auto" | "numba" | "numpy".

    """

    crossover_rate: float = 0.8
    blend_alpha: float = 0.3
    mutation_rate: float = 0.2
    mutation_std: float = 0.05
    tournament: int = 2
    n_elite: int = 2
    repair_steps: int = 3
    repair_tol: float = 1e-6
    error_eps: float = 2e-3
    init_std: float = 0.3
    immigrants: int = 2
    backend: str = "auto"

    def __post_init__(self) -> None:
        checks: dict[str, dict[str, Any]] = {
            "crossover_rate": dict(lo=0.0, hi=1.0),
            "blend_alpha": dict(lo=0.0),
            "mutation_rate": dict(lo=0.0, hi=1.0),
            "mutation_std": dict(lo=0.0),
            "tournament": dict(lo=1, integer=True),
            "n_elite": dict(lo=0, integer=True),
            "repair_steps": dict(lo=0, integer=True),
            "repair_tol": dict(lo=0.0),
            "error_eps": dict(lo=0.0, lo_open=True),
            "init_std": dict(lo=0.0),
            "immigrants": dict(lo=0, integer=True),
        }
        for name, kw in checks.items():
            object.__setattr__(self, name, check_number(name, getattr(self, name), **kw))
        object.__setattr__(self, "backend", check_backend(self.backend, stacklevel=4))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def merged(cls, base: GAOptions | dict | None, overrides: dict | None = None) -> GAOptions:
        """`base` (options, a dict of fields, or None: the defaults) with `overrides`."""
        if base is not None and not isinstance(base, GAOptions | dict):
            raise SettingError("ga_options", base, "a GAOptions or a dict of its fields")
        if overrides is not None and not isinstance(overrides, dict):
            raise SettingError("ga_options", overrides, "a dict of GAOptions fields")
        values = dict(base) if isinstance(base, dict) else {}
        values.update(overrides or {})
        unknown = set(values) - set(cls.names())
        if unknown:
            raise SettingError("ga_options", sorted(unknown)[0], ", ".join(sorted(cls.names())))
        start = base if isinstance(base, GAOptions) else cls()
        return replace(start, **values) if values else start

    def to_dict(self) -> dict:
        """Every option, JSON-safe."""
        return asdict(self)


def ga_bytes(p: int, population: int, n: int, m: int) -> float:
    """Estimated bytes of the GA's arrays: p populations of P individuals (population,
    children, repaired rows, targets, fitness, AMSIP, errors), 8 bytes per float."""
    return 8.0 * p * population * (8 * n + 4 * m + 8)


class OneStepGA:
    """Multi-Preview 1-step GA: one population per preview point, one generation per `step`.

    Args:
        robot: The robot.
        scene: Scene for AMSIP (None: AMSIP = AMSI).
        n_preview: Number p of preview points (populations), >= 1.
        population: Individuals P per population, >= 4.
        seed: Seed of the `numpy.random.Generator` (or a Generator).
        q0: Initial configuration [rad] (n,): the initial populations are q0 (first
            individual, exactly) and q0 + N(0, init_std^2) per joint, clipped to the limits.
            None: uniform within the limits (which must then be finite).
        options: The GA's operator settings (`GAOptions`; default: its defaults).
        **overrides: Fields of `GAOptions` that replace those of `options`.

    Raises:
        SettingError: a setting outside its range.
        ShapeError: q0 of the wrong shape.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene | None = None,
        n_preview: int = 3,
        population: int = 64,
        seed=0,
        q0=None,
        options: GAOptions | None = None,
        **overrides,
    ):
        opts = GAOptions.merged(options, overrides)
        self.options = opts
        self.robot = check_robot(robot)
        self.n_preview = check_int("n_preview", n_preview, lo=1)
        self.population = check_int("population", population, lo=4)
        check_memory(
            ga_bytes(self.n_preview, self.population, self.robot.nq, self.robot.m),
            f"a GA of {self.n_preview} x {self.population} individuals",
            "lower population or n_preview",
        )
        self.crossover_rate = opts.crossover_rate
        self.blend_alpha = opts.blend_alpha
        self.mutation_rate = opts.mutation_rate
        self.mutation_std = opts.mutation_std
        self.repair_steps = opts.repair_steps
        self.repair_tol = opts.repair_tol
        self.error_eps = opts.error_eps
        self.init_std = opts.init_std
        # the ranges that depend on the population size
        P = self.population
        self.tournament = check_int("tournament", opts.tournament, 1, P)
        self.n_elite = check_int("n_elite", opts.n_elite, 0, P - 1)
        self.immigrants = check_int("immigrants", opts.immigrants, 0, P - 1 - self.n_elite)
        immigrants, backend = opts.immigrants, opts.backend
        self.rng = self._generator(seed)
        self.evaluator = PopulationEvaluator(robot, scene, backend=backend)
        self.lower, self.upper = robot.lower, robot.upper
        finite = np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper))
        if self.immigrants and not finite:
            raise SettingError("immigrants", immigrants, "0: the joint limits are not finite")
        if q0 is None:
            if not finite:
                raise SettingError(
                    "q0",
                    None,
                    "a configuration (n,): the joint limits are "
                    "not finite, so no uniform initial population",
                )
            self.q0: np.ndarray | None = None
        else:
            q0 = check_array("q0", q0, (robot.nq,), f"({robot.nq},) joint angles [rad]")
            self.q0 = np.clip(q0, self.lower, self.upper)
        self._ga_f = np.array(
            [self.crossover_rate, self.blend_alpha, self.mutation_rate, self.mutation_std]
        )
        self._ga_i = np.array([self.n_elite, self.tournament, self.immigrants], np.int64)
        self._rng_start = copy.deepcopy(self.rng.bit_generator.state)
        self.reset()

    def reset(self, q0=None) -> None:
        """The initial population again: the GA's generator is rewound to where it stood
        at construction and the population drawn around `q0` (default: the GA's q0), so a
        reset GA repeats its generations exactly.

        Args:
            q0: A new configuration (n,) to draw the population around [rad].
        """
        if q0 is not None:
            n = self.robot.nq
            q0 = check_array("q0", q0, (n,), f"({n},) joint angles [rad]")
            self.q0 = np.clip(q0, self.lower, self.upper)
        self.rng.bit_generator.state = copy.deepcopy(self._rng_start)
        self._pop = self._initial(self.n_preview)  # (p, P, n)
        self._fit: np.ndarray | None = None  # (p, P) once evaluated
        self.generation = 0

    @staticmethod
    def _generator(seed) -> np.random.Generator:
        if isinstance(seed, np.random.Generator):
            return seed
        try:
            return np.random.default_rng(seed)
        except (TypeError, ValueError) as exc:
            raise SettingError("seed", seed, "an int, None or a numpy Generator") from exc

    # ----- helpers ----------------------------------------------------------------------------
    def _initial(self, p: int) -> np.ndarray:
        P, n = self.population, self.robot.nq
        if self.q0 is None:
            return self.rng.uniform(self.lower, self.upper, size=(p, P, n))
        pop = self.q0 + self.init_std * self.rng.standard_normal((p, P, n))
        pop[:, 0] = self.q0
        return np.clip(pop, self.lower, self.upper)

    def _check_targets(self, targets, p: int) -> np.ndarray:
        m = self.robot.task_size
        what = "task dimension" if not self.robot.rotation_axes else "task vector size"
        t = check_array("targets", targets, (p, m), f"({p}, {m}) (n_preview, {what})")
        check_target_rotations(self.robot, t)  # (shape and finiteness: checked)
        return np.ascontiguousarray(t)

    def _pose_errors(self, T: np.ndarray, r_hand: np.ndarray):
        """(|e|^2, position error [m], angle error [rad]) of the task errors of targets T at
        the hands r_hand (rows, task_size) (a task with angular axes)."""
        e = task_error(self.robot.task_axes, T, r_hand)
        err, ang = error_norms(self.robot.task_axes, e)
        return err * err + ang * ang, err, ang

    def _generation(self, pop: np.ndarray, fit: np.ndarray | None, targets: np.ndarray):
        """One generation: (breed if fit is given), repair, evaluate. Returns
        (population (p, P, n), fitness (p, P), amsip (p, P), hand error (p, P) [m],
        angle error (p, P) [rad])."""
        p, P, n = pop.shape
        ev = self.evaluator
        rows = pop.reshape(p * P, n)
        pose = bool(self.robot.rotation_axes)
        if fit is None:  # first generation: the initial individuals, repaired
            T = np.repeat(targets, P, axis=0)
            Qr, e = ev.repair_evaluate(rows, T, self.repair_steps, tol=self.repair_tol)
            if pose:
                e2, err, ang = self._pose_errors(T, e.r_hand)
                fitness = e.amsip * np.exp(-e2 / (self.error_eps * self.error_eps))
            else:
                err = np.linalg.norm(T - e.r_hand, axis=-1)
                ang = np.zeros_like(err)
                fitness = e.amsip * np.exp(-((err / self.error_eps) ** 2))
            return (
                Qr.reshape(p, P, n),
                fitness.reshape(p, P),
                e.amsip.reshape(p, P),
                err.reshape(p, P),
                ang.reshape(p, P),
            )
        t = self.tournament
        base = np.array([self.rng.bit_generator.random_raw()], np.uint64)
        ga_f = self._ga_f
        if ev.backend == "numba":
            ga = (P, np.ascontiguousarray(fit.reshape(-1)), base, self._ga_i, ga_f)
            out = ev.kernel(
                KernelMode.GA_GENERATION,
                np.ascontiguousarray(rows),
                targets,
                self.repair_steps,
                ga,
                eps_fit=self.error_eps,
                tol=self.repair_tol,
            )
            Qr, amsip, fitness, err, ang = out.Q, out.amsip, out.fit, out.err, out.err_R
        else:
            U, Z, V = draws_numpy(child_seeds(base, p * P), 2 * t + 1 + 2 * n, n, n)
            elite = np.argsort(-fit, axis=1, kind="stable")[:, : self.n_elite]
            children = breed_numpy(pop, fit, elite, U, Z, t, ga_f, self.lower, self.upper)
            if self.immigrants:
                V = V.reshape(p, P, n)[:, P - self.immigrants :]
                children[:, P - self.immigrants :] = self.lower + V * (self.upper - self.lower)
            T = np.repeat(targets, P, axis=0)
            Qr, e = ev.repair_evaluate(
                children.reshape(p * P, n), T, self.repair_steps, tol=self.repair_tol
            )
            amsip = e.amsip
            if pose:
                e2, err, ang = self._pose_errors(T, e.r_hand)
            else:
                e2 = np.sum((T - e.r_hand) ** 2, axis=-1)
                err = np.sqrt(e2)
                ang = np.zeros_like(err)
            fitness = amsip * np.exp(-e2 / (self.error_eps * self.error_eps))
        return (
            Qr.reshape(p, P, n),
            fitness.reshape(p, P),
            amsip.reshape(p, P),
            err.reshape(p, P),
            ang.reshape(p, P),
        )

    @staticmethod
    def _best(pop, fit, amsip, err, ang) -> tuple[np.ndarray, ...]:
        """The best individual of each population: (q, fitness, hand error, AMSIP, angle
        error)."""
        p, P, n = pop.shape
        flat = fit.argmax(axis=1) + P * np.arange(p)  # row of each best in the (p P) rows
        return (
            pop.reshape(p * P, n)[flat],
            fit.reshape(-1)[flat],
            err.reshape(-1)[flat],
            amsip.reshape(-1)[flat],
            ang.reshape(-1)[flat],
        )

    @classmethod
    def _result(cls, pop, fit, amsip, err, ang) -> GAResult:
        q, f, e, a, g = cls._best(pop, fit, amsip, err, ang)
        return GAResult(q, f, e, pop, a, fit, g)

    # ----- public API ---------------------------------------------------------------------------
    def step(self, targets) -> GAResult:
        """One generation of every preview population toward its hand target.

        Args:
            targets: Hand targets r_d(t_i*) [m], shape (n_preview, m); with angular task
                axes task vectors (n_preview, task_size) (`kinematics.pose`).

        Returns:
            `GAResult` with the best shape q~_d(t_i*) of each population.
        """
        T = self._check_targets(targets, self.n_preview)
        pop, fit, amsip, err, ang = self._generation(self._pop, self._fit, T)
        self._pop, self._fit = pop, fit
        self.generation += 1
        return self._result(pop.copy(), fit, amsip, err, ang)

    def solve(self, target, generations: int = 200) -> GAResult:
        """Offline optimisation for one fixed hand target, from a fresh population.

        The fresh population is drawn like the initial ones (around q0, or uniform); the
        GA's own populations are not touched, but its random generator advances.

        Args:
            target: Hand target [m], shape (m,) (a task vector (task_size,) with angular
                task axes).
            generations: Number of generations, >= 1.

        Returns:
            `GAResult` without the p axis; best_* is the best individual seen over all
            generations, population the last one (P, n).
        """
        generations = check_int("generations", generations, lo=1)
        m = self.robot.task_size
        what = "hand position [m]" if not self.robot.rotation_axes else "task vector"
        t = check_array("target", target, (m,), f"({m},) {what}")
        T = self._check_targets(t[None], 1)
        pop = self._initial(1)
        fit: np.ndarray | None = None
        # the best (q, fitness, hand error, AMSIP, angle error) seen, p axis of length 1
        best: tuple[np.ndarray, ...] | None = None
        for _ in range(generations):
            pop, fit, amsip, err, ang = self._generation(pop, fit, T)
            r = self._best(pop, fit, amsip, err, ang)
            if best is None or r[1][0] > best[1][0]:
                best = r
        if best is None or fit is None:  # unreachable: generations >= 1
            raise RuntimeError("no generation was run")
        best_q, best_fitness, hand_error, best_amsip, angle_error = best
        return GAResult(
            best_q=best_q[0],
            best_fitness=float(best_fitness[0]),
            hand_error=float(hand_error[0]),
            population=pop[0].copy(),
            best_amsip=float(best_amsip[0]),
            fitness=fit[0].copy(),
            angle_error=float(angle_error[0]),
        )


def breed_numpy(pop, fit, elite, U, Z, tournament, ga_f, lower, upper) -> np.ndarray:
    """The GA's breeding in numpy (the numba kernel does the same in its mode
    `KernelMode.GA_GENERATION`).

    pop (p, P, n), fit (p, P), elite (p, n_elite) indices, U (p P, 2 t + 1 + 2 n) uniforms,
    Z (p P, n) normals, ga_f = [crossover_rate, blend_alpha, mutation_rate, mutation_std].
    """
    p, P, n = pop.shape
    t = tournament
    U = U.reshape(p, P, -1)
    Z = Z.reshape(p, P, n)
    pc, alpha, pm, sigma = ga_f
    ix = np.arange(p)[:, None]
    cand = np.minimum((U[..., : 2 * t] * P).astype(np.int64), P - 1).reshape(p, P, 2, t)
    cf = fit[ix[..., None, None], cand]  # (p, P, 2, t)
    # first maximum wins (as the kernel's strict '>' scan)
    winner = np.take_along_axis(cand, np.argmax(cf, axis=-1)[..., None], axis=-1)[..., 0]
    qa = pop[ix, winner[..., 0]]  # (p, P, n)
    qb = pop[ix, winner[..., 1]]
    off = 2 * t + 1
    cross = (U[..., 2 * t] < pc)[..., None]
    u = -alpha + (1.0 + 2.0 * alpha) * U[..., off : off + n]
    child = np.where(cross, qa + u * (qb - qa), qa)
    mutate = U[..., off + n : off + 2 * n] < pm
    child = np.where(mutate, child + sigma * Z, child)
    child = np.clip(child, lower, upper)
    n_elite = elite.shape[1]
    if n_elite:
        child[:, :n_elite] = pop[ix, elite]
    return child


# ----- random numbers: one counter-based stream per child ------------------------------------
#
# Each generation draws one 64-bit base seed from the GA's numpy Generator (its bit generator's
# raw output); child p's stream seed is base + p * SEED_STRIDE, and its k-th uniform is
# (splitmix64(seed + (k + 1) * golden) >> 11) * 2^-53 (_kernel._u01), so the compiled kernel
# draws only the numbers it uses, in any order and on any thread. The columns of one child's
# stream are `_kernel.STREAM_LAYOUT` (the one place they are defined); `draws_numpy` below
# is their numpy mirror for the numpy backend.

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_STRIDE = np.uint64(SEED_STRIDE)


def child_seeds(base: np.ndarray, rows: int) -> np.ndarray:
    """The uint64 stream seed of each child, base + p * SEED_STRIDE (as the kernel)."""
    with np.errstate(over="ignore"):
        return base[0] + np.arange(rows, dtype=np.uint64) * _STRIDE


_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_TWO_M53 = 1.0 / 9007199254740992.0


def draws_numpy(seeds: np.ndarray, n_uniform: int, n_normal: int, n_extra: int = 0):
    """Uniforms U (rows, n_uniform) in [0, 1), normals Z (rows, n_normal) and further uniforms
    V (rows, n_extra) per child: the same numbers as the kernel's `_u01` streams."""
    k = np.arange(1, n_uniform + 2 * n_normal + n_extra + 1, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = seeds[:, None] + k[None, :] * _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
        z = z ^ (z >> np.uint64(31))
    u = (z >> np.uint64(11)).astype(np.float64) * _TWO_M53
    end = n_uniform + 2 * n_normal
    a, b = u[:, n_uniform:end:2], u[:, n_uniform + 1 : end : 2]
    Z = np.sqrt(-2.0 * np.log(1.0 - a)) * np.cos(2.0 * np.pi * b)
    return (
        np.ascontiguousarray(u[:, :n_uniform]),
        np.ascontiguousarray(Z),
        np.ascontiguousarray(u[:, end:]),
    )
