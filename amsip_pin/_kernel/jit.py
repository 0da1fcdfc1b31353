"""The numba options of every kernel function (one place): cached on disk, no fastmath (the
floating-point operations are those of the numpy reference, up to their order), numpy's
error model, the GIL released.

    jit           a compiled helper or composer;
    inline        a helper inlined into its callers (numba IR inlining: numba does not
                  inline one compiled function into another by itself);
    parallel_jit  a composer over chunks of rows on numba's threads (prange).
"""

from __future__ import annotations

from numba import njit

jit = njit(cache=True, fastmath=False, error_model="numpy", nogil=True)
inline = njit(cache=True, fastmath=False, error_model="numpy", nogil=True, inline="always")
parallel_jit = njit(cache=True, fastmath=False, error_model="numpy", parallel=True)
