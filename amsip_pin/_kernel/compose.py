"""The compositions of the helpers: `evaluate_rows` (the evaluator's modes, the public AMSIP
and clearances) and `matrices_rows` (manipulability, avoidance matrices, shape indices,
AMSI), each also over chunks of rows on numba's threads.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .avoidance import _avoidance_matrix, _clearance, _potential, _shape_index
from .breeding import _breed
from .bundles import _work
from .constants import KernelMode
from .jit import jit, parallel_jit
from .kinematics import (
    _dls_step,
    _frame_jacobian,
    _frame_points,
    _hand_error,
    _hand_task,
    _joint_fk,
    _sincos,
    _task_error,
)
from .linalg import _det_psd, _elem_sym, _pinv_factor


@jit
def evaluate_rows(lo, hi, mode, Q, ch, sc, rep, ga, out):
    """Rows lo..hi-1, by `mode` (a `KernelMode`): EVALUATE Q; REPAIR Q; REPAIR_EVALUATE
    (repair then evaluate); GA_GENERATION (breed child p from population p // P_pop of Q,
    repair toward that population's target, evaluate, fitness).

    The FK of the last repair iteration is reused by the evaluation when the hand error is
    already <= tol (then the step would not change q anyway). Hand errors, targets and
    out.r are of the task vector (`kinematics.pose`): with angular task axes the repair is
    a step of the whole task (6-D for the pose) and the fitness counts 1 mrad as 1 mm.
    """
    ji, jd, fr, ft, axes, laxes, hR, ranks, radii, lower, upper, eps, lmax = ch
    par, rho = sc
    targets, steps, tol = rep
    P_pop, fit_old, seed, ga_i, ga_f, eps_fit = ga
    out_Q, out_amsip, out_amsi, out_r, out_dist, out_w, out_fit, out_err = out[:8]
    out_err_R = out.err_R
    n, m, k, nf = Q.shape[1], axes.shape[0], ranks.shape[0], fr.shape[0]
    nl = laxes.shape[0]
    pose = m > nl  # angular task axes: the task vector and error of `kinematics.pose`
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, ts, q, sn, cn, y, Rh, xh = _work(ch, n)
    do_eval = mode != KernelMode.REPAIR
    n_steps = 0 if mode == KernelMode.EVALUATE else steps
    if mode == KernelMode.GA_GENERATION:  # the children first (elite or bred), into out_Q
        for p in range(lo, hi):
            _breed(p, Q, lower, upper, P_pop, fit_old, seed, ga_i, ga_f, out_Q)
    src = out_Q if mode == KernelMode.GA_GENERATION else Q
    for p in range(lo, hi):
        # ---- the individual: a row of Q, or (GA) the child --------------------------------
        for c in range(n):
            q[c] = src[p, c]
        tgt = p // P_pop if mode == KernelMode.GA_GENERATION else p
        _sincos(q, sn, cn)
        # ---- repair steps, then the evaluation: one FK pass each ------------------------------
        for it in range(n_steps + 1):
            if it == n_steps and not do_eval:
                break
            _joint_fk(ji, jd, q, sn, cn, R, o, z)
            _frame_points(fr, ft, R, o, pf, 0, 1)
            _frame_jacobian(ji, axes, fr[0], o, z, pf, 0, J)
            _pinv_factor(J, eps, lmax, G, L)
            if pose:
                _hand_task(axes, nl, fr[0], hR, R, pf, Rh, xh)
            if it < n_steps:
                if pose:
                    e2 = _task_error(targets, tgt, axes, nl, xh, x)
                else:
                    e2 = _hand_error(targets, tgt, axes, pf, x)
                if e2 > tol * tol:
                    _dls_step(J, L, x, lower, upper, q, sn, cn)
                    continue
                if not do_eval:
                    break
            # ---- evaluation at q: the other frames, shape indices, clearances, AMSIP ----------
            _frame_points(fr, ft, R, o, pf, 1, nf)
            if pose:
                for r in range(xh.shape[0]):
                    out_r[p, r] = xh[r]
            else:
                for r in range(m):
                    out_r[p, r] = pf[0, axes[r]]
            amsi = 0.0
            for i in range(k):  # shape indices
                wi = 0.0
                if ranks[i] > 0:
                    _frame_jacobian(ji, laxes, fr[1 + i], o, z, pf, 1 + i, Jl)
                    _avoidance_matrix(J, Jl, L, C, x, Mi)
                    wi = _shape_index(Mi, Gi, ranks[i])
                out_w[p, i] = wi
                amsi += wi
            amsip = 0.0
            for i in range(k):  # clearances and AMSIP
                d = _clearance(par, pf, k, i, radii[i], ts)
                out_dist[p, i] = d
                amsip += out_w[p, i] * _potential(d, rho)
            out_amsip[p] = amsip
            out_amsi[p] = amsi
            break
        if mode != KernelMode.EVALUATE:
            for c in range(n):
                out_Q[p, c] = q[c]
        if mode == KernelMode.GA_GENERATION:  # fitness AMSIP exp(-|e|^2 / eps^2), error |e|
            e2 = 0.0
            e2_R = 0.0
            if pose:  # xh: the evaluated hand; 1 mrad counts as 1 mm
                _task_error(targets, tgt, axes, nl, xh, x)
                for r in range(nl):
                    e2 += x[r] * x[r]
                for r in range(nl, m):
                    e2_R += x[r] * x[r]
            else:
                for r in range(m):
                    e = targets[tgt, r] - out_r[p, r]
                    e2 += e * e
            out_err[p] = np.sqrt(e2)
            out_err_R[p] = np.sqrt(e2_R)
            out_fit[p] = out_amsip[p] * np.exp(-(e2 + e2_R) / (eps_fit * eps_fit))


@parallel_jit
def evaluate_rows_parallel(n_chunks, mode, Q, ch, sc, rep, ga, out):
    """`evaluate_rows` over n_chunks chunks of rows on numba's threads."""
    n_rows = out.Q.shape[0] if mode != KernelMode.EVALUATE else Q.shape[0]
    for c in prange(n_chunks):
        evaluate_rows(
            c * n_rows // n_chunks, (c + 1) * n_rows // n_chunks, mode, Q, ch, sc, rep, ga, out
        )


@jit
def matrices_rows(lo, hi, Q, ch, out):
    """Rows lo..hi-1 of Q, without a scene: the hand's Yoshikawa manipulability
    sqrt(det(J J^T)) (out.manip), the avoidance matrices (out.M), the shape indices (out.w)
    and AMSI (out.amsi); an output with 0 rows is skipped. (Clearances and AMSIP are
    `evaluate_rows`' mode EVALUATE, whose shape indices and AMSI are the same numbers.)"""
    ji, jd, fr, ft, axes, laxes, hR, ranks, radii, lower, upper, eps, lmax = ch
    out_manip, out_M, out_w, out_amsi = out.manip, out.M, out.w, out.amsi
    n, m, k = Q.shape[1], axes.shape[0], ranks.shape[0]
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, ts, q, sn, cn, y, Rh, xh = _work(ch, n)
    want_M = out_M.shape[0] > 0
    want_w = out_w.shape[0] > 0 or out_amsi.shape[0] > 0
    for p in range(lo, hi):
        for c in range(n):
            q[c] = Q[p, c]
        _sincos(q, sn, cn)
        _joint_fk(ji, jd, q, sn, cn, R, o, z)
        _frame_points(fr, ft, R, o, pf, 0, 1 + k)
        _frame_jacobian(ji, axes, fr[0], o, z, pf, 0, J)
        _pinv_factor(J, eps, lmax, G, L)
        if out_manip.shape[0] > 0 and m <= 3:
            out_manip[p] = np.sqrt(_elem_sym(G, m))
        amsi = 0.0
        for i in range(k):
            if not (want_M or (want_w and ranks[i] > 0)):
                if out_w.shape[0] > 0:
                    out_w[p, i] = 0.0
                continue
            _frame_jacobian(ji, laxes, fr[1 + i], o, z, pf, 1 + i, Jl)
            _avoidance_matrix(J, Jl, L, C, x, Mi)
            if want_M:  # element by element (a slice assignment compiles its error path)
                for a in range(Mi.shape[0]):
                    for c in range(Mi.shape[1]):
                        out_M[p, i, a, c] = Mi[a, c]
            if want_w:
                wi = _shape_index(Mi, Gi, ranks[i]) if ranks[i] > 0 else 0.0
                if out_w.shape[0] > 0:
                    out_w[p, i] = wi
                amsi += wi
        if out_amsi.shape[0] > 0:
            out_amsi[p] = amsi
        if out_manip.shape[0] > 0 and m > 3:  # L is free now: the work of det
            out_manip[p] = np.sqrt(_det_psd(G, L))


@parallel_jit
def matrices_rows_parallel(n_chunks, Q, ch, out):
    """`matrices_rows` over n_chunks chunks of rows on numba's threads."""
    n_rows = Q.shape[0]
    for c in prange(n_chunks):
        matrices_rows(c * n_rows // n_chunks, (c + 1) * n_rows // n_chunks, Q, ch, out)
