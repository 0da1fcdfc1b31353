"""The numbers the kernel shares with its callers (imports no numba): the random streams'
spacing and layout, and the codes of the primitive kinds.
"""

from __future__ import annotations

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

_SPHERE, _CAPSULE, _BOX = 0.0, 1.0, 2.0
_PRISMATIC, _ROT_X, _ROT_Y, _ROT_Z = 5, 1, 2, 3
