"""The numbers the kernel shares with its callers (imports no numba): the evaluator's modes,
the codes of the joint and primitive kinds, the random streams' spacing and layout.
"""

from __future__ import annotations

from enum import IntEnum


class KernelMode(IntEnum):
    """What `compose.evaluate_rows` does with each row (its `mode` argument)."""

    EVALUATE = 0  # evaluate the rows of Q
    REPAIR = 1  # repair the rows of Q toward their hand targets
    REPAIR_EVALUATE = 2  # repair, then evaluate
    GA_GENERATION = 3  # breed child p from population p // P_pop, repair, evaluate, fitness


class JointKind(IntEnum):
    """A joint's kind in the kernel's chain (column 1 of `KChain.ji`, written by
    `_compiled.chain_from_robot`): how `kinematics._joint_fk` composes its motion."""

    UNIVERSE = 0  # row 0: the world frame
    ROT_X = 1  # revolute about x, placement without rotation: a rotation of two columns
    ROT_Y = 2  # ... about y
    ROT_Z = 3  # ... about z
    REVOLUTE = 4  # any other revolute joint: R_pl Rot(a, q) = A0 + sin q A1 + (1 - cos q) A2
    PRISMATIC = 5  # a translation along the axis b = R_pl a


class PrimitiveKind(IntEnum):
    """A scene primitive's kind (column 15 of `KScene.par`, written by `scene.pack_scene`)."""

    SPHERE = 0
    CAPSULE = 1
    BOX = 2


# the primitive kinds as the floats of column 15 (the kernel compares them with par[s, 15])
_SPHERE, _CAPSULE, _BOX = (float(k) for k in PrimitiveKind)

#: Spacing of the GA children's random counters: child p's stream starts at
#: base + p * golden * 2^32 (mod 2^64), so streams never overlap below 2^32 draws each.
SEED_STRIDE = (0x9E3779B97F4A7C15 << 32) % 2**64

#: Columns of one child's random stream (t = tournament size, n = joints): the k-th draw
#: of stream s is `_u01(s, k)`.
STREAM_LAYOUT = (
    "0..2t-1 tournaments (t per parent), 2t crossover, 2t+1+c blend of joint c, "
    "2t+1+n+c mutation of joint c, 2t+1+2n+2c and +1 the Box-Muller pair of joint c, "
    "2t+1+4n+c immigrant joint c"
)
