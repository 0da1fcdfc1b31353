"""The safety layer's QP (`amsip_pin.control.safety`): its constraints, the solvers (DAQP on
the active rows, `ActiveRowsQP`; proxsuite's dense QP, `DamperQP`) and what a period does
where the QP has no solution (`solve_or_degrade`: relaxed rows, then a stop)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Literal, NamedTuple

import numpy as np

from ..exceptions import SafetyError

#: The safety filter's QP (DAQP): iteration limit, primal tolerance [m/s or rad/s], and the
#: bound that stands for "no upper bound".
QP_ITER_LIMIT = 1000
QP_PRIMAL_TOL = 1e-9
DAQP_INF = 1e30
#: The QP solver's absolute tolerance.
QP_EPS_ABS = 1e-9


#: How a period's QP degraded where it had no solution (`solve_or_degrade`): solved with
#: the damper rows relaxed to "no approach", or the arm stopped; None: solved as posed.
Degraded = Literal["relaxed", "stopped"] | None


class Constraints(NamedTuple):
    """The QP's constraints of one configuration: C q' >= l (rows; -inf when inactive) and
    lb <= q' <= ub, with the pairs' clearances."""

    C: np.ndarray  # (R, n), R = segments x primitives
    l: np.ndarray  # (R,) [m/s]
    lb: np.ndarray  # (n,) [rad/s]
    ub: np.ndarray  # (n,) [rad/s]
    clearance: np.ndarray  # (R,) signed clearance of each pair [m]
    exact: np.ndarray | None = None  # (R,) bool: computed (else a lower bound); None: all

    def active(self) -> np.ndarray:
        """The rows of the pairs within the influence distance."""
        return np.isfinite(self.l)

    def satisfied_by(self, v: np.ndarray, tol: float = 0.0) -> bool:
        """Whether q' = v meets every constraint (to `tol`)."""
        act = self.active()
        rows_ok = bool(np.all(self.C[act] @ v >= self.l[act] - tol))
        return rows_ok and bool(np.all(v >= self.lb - tol) and np.all(v <= self.ub + tol))


#: proxsuite's iteration limits for `DamperQP` (outer, inner): a solve that needs more is
#: "not solved" (`solve_or_degrade` then relaxes the rows, then stops the arm).
PROXQP_MAX_ITER = 1000
PROXQP_MAX_ITER_IN = 150


class DamperQP:
    """A dense proxsuite QP of fixed dimensions, warm-started from period to period:
    min 1/2 x^T H x + g^T x s.t. C x >= l, lb <= x <= ub.

    Args:
        n: Number of variables (joints).
        n_rows: Number of damper rows.
    """

    def __init__(self, n: int, n_rows: int):
        from proxsuite import proxqp

        self._proxqp = proxqp
        self.n, self.n_rows = n, n_rows
        self._upper = np.full(n_rows, np.inf)
        #: Wall time of every solve [s].
        self.solve_times: list[float] = []
        self.reset()

    def reset(self) -> None:
        """A fresh solver: no warm start, as at construction (the timings are kept)."""
        self.qp = self._proxqp.dense.QP(self.n, 0, self.n_rows, True)
        self.qp.settings.eps_abs = QP_EPS_ABS
        self.qp.settings.eps_rel = 0.0
        self.qp.settings.verbose = False
        # bounded work: an infeasible QP (rows asking more than the joints give) otherwise
        # runs proxsuite's 10^4 outer x 1.5 10^3 inner iterations before it gives up
        self.qp.settings.max_iter = PROXQP_MAX_ITER
        self.qp.settings.max_iter_in = PROXQP_MAX_ITER_IN
        self._initialised = False

    def solve(self, H: np.ndarray, g: np.ndarray, cons: Constraints) -> np.ndarray:
        """The minimiser (SafetyError when the solver finds none)."""
        t0 = time.perf_counter()
        C = cons.C if self.n_rows else None
        l = cons.l if self.n_rows else None
        u = self._upper if self.n_rows else None
        guess = self._proxqp.InitialGuess
        if not self._initialised:
            # a warm start before any result segfaults proxsuite 0.8: the first solve is cold
            self.qp.settings.initial_guess = guess.NO_INITIAL_GUESS
            self.qp.init(H, g, None, None, C, l, u, cons.lb, cons.ub)
            self.qp.solve()
            self.qp.settings.initial_guess = guess.WARM_START_WITH_PREVIOUS_RESULT
            self._initialised = True
        else:
            self.qp.update(H, g, None, None, C, l, u, cons.lb, cons.ub)
            self.qp.solve()
        self.solve_times.append(time.perf_counter() - t0)
        status = self.qp.results.info.status
        x = np.array(self.qp.results.x)
        if status != self._proxqp.QPSolverOutput.PROXQP_SOLVED or not np.all(np.isfinite(x)):
            self._initialised = False  # start the next period cold
            act = cons.active()
            raise SafetyError(
                f"the safety QP found no joint velocity ({status.name}): "
                f"{int(act.sum())} active link dampers, smallest clearance "
                f"{float(np.min(cons.clearance, initial=np.inf)) * 1000:.1f} mm; the dampers "
                "and the joint limits conflict here (lower damper_gain or d_influence, or "
                "start the arm farther from the obstacles)"
            )
        return x


def relaxed(cons: Constraints) -> Constraints:
    """The constraints with every damper row relaxed to "no approach": C q' >= min(l, 0)
    (a pair below d_safe need not retreat, none may come closer)."""
    return cons._replace(l=np.minimum(cons.l, 0.0))


def stop(cons: Constraints) -> np.ndarray:
    """q' = 0 clipped into the joint box [lb, ub] (the joint dampers may ask for motion off
    a limit): it keeps every clearance to first order."""
    return np.clip(np.zeros_like(cons.lb), cons.lb, cons.ub)


def solve_or_degrade(
    solve: Callable[[Constraints], np.ndarray], cons: Constraints
) -> tuple[np.ndarray, Degraded]:
    """(q', how) of a period's QP `solve` (SafetyError when it finds no solution) under
    `cons`: the minimiser (how None); where there is none (rows of pairs below d_safe that
    ask for more retreat than the joints give, or rows in conflict, or the solver's
    iteration limit) the minimiser under the `relaxed` rows ("relaxed"); failing that the
    arm stops (`stop`, "stopped"). Each keeps every clearance."""
    try:
        return solve(cons), None
    except SafetyError:
        pass
    try:
        return solve(relaxed(cons)), "relaxed"
    except SafetyError:
        return stop(cons), "stopped"


class DegradedPeriods:
    """How the last period's QP ended (`last`, a `Degraded`) and the periods since `reset`
    whose QP was solved only relaxed (`relaxed`) or stopped the arm (`stopped`)."""

    def __init__(self) -> None:
        self.last: Degraded = None
        self.relaxed = self.stopped = 0

    def reset(self) -> None:
        """No period yet."""
        self.last, self.relaxed, self.stopped = None, 0, 0

    def record(self, how: Degraded) -> None:
        """Count one period that ended as `how`."""
        self.last = how
        self.relaxed += how == "relaxed"
        self.stopped += how == "stopped"

    def stats(self) -> dict[str, int]:
        """{"relaxed_periods": int, "stopped_periods": int} since `reset`."""
        return {"relaxed_periods": self.relaxed, "stopped_periods": self.stopped}


class ActiveRowsQP:
    """The safety filter's QP on its active rows, solved by DAQP (a dual active-set solver
    for small dense QPs):

        min 1/2 x^T H x + g^T x   s.t.   C_a x >= l_a,   lb <= x <= ub

    with C_a, l_a the rows within d_influence. The whole body has ~10^2 pairs of which ~20
    are active near an obstacle: on the Panda's random scenes DAQP solves these QPs far
    faster than proxsuite's dense solver (its setup, and a warm start from the previous
    period's multipliers that can take hundreds of iterations once the active set changes;
    the times: docs/design/measurements.md); the solutions agree to 5e-12.

    Args:
        n: Number of variables (joints).
    """

    def __init__(self, n: int):
        import daqp

        self._solve, self.n = daqp.solve, n
        self._sense = {0: np.zeros(n, dtype=np.intc)}
        #: Wall time of every solve [s].
        self.solve_times: list[float] = []

    def reset(self) -> None:
        """Nothing to forget: DAQP solves every period from scratch (no warm start)."""
        return None

    def solve(self, H: np.ndarray, g: np.ndarray, cons: Constraints) -> np.ndarray:
        """The minimiser (SafetyError when the solver finds none)."""
        t0 = time.perf_counter()
        act = cons.active()
        rows = int(act.sum())
        if rows not in self._sense:
            self._sense[rows] = np.zeros(self.n + rows, dtype=np.intc)
        upper = np.concatenate([cons.ub, np.full(rows, DAQP_INF)])
        lower = np.concatenate([cons.lb, cons.l[act]])
        C = np.ascontiguousarray(cons.C[act]) if rows else np.zeros((0, self.n))
        x, _, flag, _ = self._solve(
            np.ascontiguousarray(H, float),
            np.array(g, float),
            C,
            upper,
            lower,
            self._sense[rows],
            primal_tol=QP_PRIMAL_TOL,
            iter_limit=QP_ITER_LIMIT,
        )
        self.solve_times.append(time.perf_counter() - t0)
        x = np.asarray(x, float)
        if flag != 1 or not np.all(np.isfinite(x)):
            raise SafetyError(
                f"the safety QP found no joint velocity (DAQP exit flag {flag}): {rows} active "
                "damper rows, smallest clearance "
                f"{float(np.min(cons.clearance, initial=np.inf)) * 1000:.1f} mm"
            )
        return x


__all__ = [
    "DAQP_INF",
    "QP_EPS_ABS",
    "QP_ITER_LIMIT",
    "QP_PRIMAL_TOL",
    "ActiveRowsQP",
    "Constraints",
    "DamperQP",
    "Degraded",
    "DegradedPeriods",
    "relaxed",
    "solve_or_degrade",
    "stop",
]
