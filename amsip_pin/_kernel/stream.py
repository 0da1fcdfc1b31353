"""The random streams, the only source of the kernel's random numbers: splitmix64 uniforms
and Box-Muller normals (the columns of a GA child's stream: `STREAM_LAYOUT`).
"""

from __future__ import annotations

import numpy as np

from .jit import inline


@inline
def _u01(seed, k):
    """k-th uniform in [0, 1) of the stream `seed`: splitmix64(seed + (k + 1) golden)."""
    z = seed + np.uint64(k + 1) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return np.float64(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@inline
def _normal(sp, k, std):
    """N(0, std^2) from the Box-Muller pair (k, k + 1) of stream sp."""
    ua = _u01(sp, k)
    ub = _u01(sp, k + 1)
    return std * np.sqrt(-2.0 * np.log(1.0 - ua)) * np.cos(2.0 * np.pi * ub)
