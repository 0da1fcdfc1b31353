"""Generic ranks and task axes from the model: the rank rule of the avoidance matrices
(`gap_ranks`, `quorum_rank`, `generic_ranks_from`; docs/design/ranks_and_damping.md) and
the world axes along which the hand can move (`detect_task_axes`, `check_task_axes`),
read at `RANK_SAMPLES` random configurations with a fixed seed."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import RobotLoadError, SettingError
from .linalg import jacobian6, null_space_projector

#: Generic rank rule (`compute_generic_ranks`): a singular value s_{k+1} <= RANK_GAP * s_k
#: ends the rank at k (a gap of three decades) ...
RANK_GAP = 1e-3
#: ... and s_1 <= RANK_FLOOR * (the arm's largest Jacobian entry) gives rank 0 ...
RANK_FLOOR = 1e-8
#: ... per sample; the generic rank is the rank reached by at least this share of samples.
RANK_QUORUM = 0.5
#: Samples (uniform within the limits, fixed seed) of the generic ranks and task axes.
RANK_SAMPLES = 200
RANK_SEED = 12345


def gap_ranks(s: np.ndarray, scale: float) -> np.ndarray:
    """Numerical ranks of matrices from their singular values `s` (..., m), descending.

    Relative and gap-based: the rank is the first k with s_{k+1} <= RANK_GAP * s_k (m if
    none), and 0 when s_1 <= RANK_FLOOR * `scale` (the arm's scale: its largest Jacobian entry). A
    singular value three decades below the previous one is a geometric accident (a
    sub-millimetre joint offset gives ~offset^2), not a direction the link can use.
    """
    m = s.shape[-1]
    drop = np.concatenate(
        [s[..., :1] <= RANK_FLOOR * scale, s[..., 1:] <= RANK_GAP * s[..., :-1]], axis=-1
    )
    return np.where(drop.any(axis=-1), drop.argmax(axis=-1), m)


def quorum_rank(ranks: np.ndarray) -> np.ndarray:
    """The rank reached by at least RANK_QUORUM of the samples (axis 0): robust to rare
    outliers either way (near-singular samples, rounding that lifts a tiny value)."""
    r = np.sort(ranks, axis=0)[::-1]
    return r[int(np.ceil(RANK_QUORUM * r.shape[0])) - 1]


def generic_ranks_from(J_hand: np.ndarray, J_links: np.ndarray) -> tuple[int, ...]:
    """Generic rank p_i of every avoidance matrix M_i = J_i N (eq 4) from sampled Jacobians:
    hand (S, m, n), link points (S, k, m_i, n). Per sample the relative, gap-based rank of
    `gap_ranks`; p_i = the rank reached by at least half the samples (`quorum_rank`)."""
    M = J_links @ null_space_projector(J_hand)[:, None, :, :]  # eq (4)
    s = np.linalg.svd(M, compute_uv=False)  # (S, k, m)
    scale = max(float(np.abs(J_hand).max()), float(np.abs(J_links).max()))
    return tuple(int(r) for r in quorum_rank(gap_ranks(s, scale)))


def _hand_jacobians(model: pin.Model, hand_id: int, samples: int, seed: int) -> np.ndarray:
    """World-axes Jacobians (S, 6, n) [J_v; J_w] of the hand at random configurations."""
    rng = np.random.default_rng(seed)
    Q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (samples, model.nq))
    data = model.createData()
    ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    return np.stack(
        [jacobian6(pin.computeFrameJacobian(model, data, q, hand_id, ref), model.nv) for q in Q]
    )


def detect_task_axes(model: pin.Model, hand_id: int, hand: str = "hand") -> tuple[int, ...]:
    """The world axes along which the hand can move (rows of its Jacobian not ~0 at random
    configurations, relative RANK_FLOOR), e.g. (0, 1) for an arm in the x-y plane.

    Raises `RobotLoadError` when the hand does not move, or moves in a subspace not
    spanned by world axes (then pass `task_axes=` explicitly)."""
    J = _hand_jacobians(model, hand_id, RANK_SAMPLES, RANK_SEED)[:, :3]
    scale = float(np.abs(J).max())
    if not scale > 0:
        raise RobotLoadError(f"the hand frame {hand!r} does not move with any joint")
    axes = tuple(a for a in range(3) if np.abs(J[:, a]).max() > RANK_FLOOR * scale)
    rank = _jacobian_rank(J[:, list(axes)], scale)
    if rank < len(axes):
        raise RobotLoadError(
            f"the hand {hand!r} moves along the world axes {axes} but only in a {rank}-D "
            f"subspace of them; pass task_axes= with {rank} of the axes {axes}"
        )
    return axes


def _jacobian_rank(J: np.ndarray, scale: float) -> int:
    s = np.linalg.svd(J, compute_uv=False)
    return int(quorum_rank(gap_ranks(s, scale)))


def check_task_axes(model: pin.Model, hand_id: int, axes: tuple[int, ...], hand: str) -> None:
    """Refuse task axes along which the hand never moves, or more axes than its Jacobian's
    generic rank (the damping would always be on, and AMSI off): `SettingError`.

    A row is still when it stays below RANK_FLOOR times the largest entry of its kind
    (linear rows [m/rad], angular rows [rad/rad]); the rank's floor is the larger scale of
    the kinds used."""
    J = _hand_jacobians(model, hand_id, RANK_SAMPLES, RANK_SEED)
    kinds = (float(np.abs(J[:, :3]).max()), float(np.abs(J[:, 3:]).max()))
    universe = range(3) if max(axes) < 3 else range(6)

    def moves(a: int) -> bool:
        return bool(np.abs(J[:, a]).max() > RANK_FLOOR * kinds[a // 3])

    def rank(sel) -> int:
        scale = max(kinds[a // 3] for a in sel)
        return _jacobian_rank(J[:, list(sel)], scale) if scale > 0 else 0

    still = [a for a in axes if not moves(a)]
    if still or rank(axes) < len(axes):
        moving = tuple(a for a in universe if moves(a))
        raise SettingError(
            "task_axes",
            axes,
            f"world axes along which the hand {hand!r} can move independently: a subset of "
            f"{moving} with at most {rank(moving) if moving else 0}"
            " axes (load_robot detects them when task_axes is not given)",
        )


__all__ = [
    "RANK_FLOOR",
    "RANK_GAP",
    "RANK_QUORUM",
    "RANK_SAMPLES",
    "RANK_SEED",
    "check_task_axes",
    "detect_task_axes",
    "gap_ranks",
    "generic_ranks_from",
    "quorum_rank",
]
