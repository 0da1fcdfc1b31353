"""The numba options of every kernel function (one place): cached on disk, no fastmath (the
floating-point operations are those of the numpy reference, up to their order), numpy's
error model, the GIL released.

    jit           a compiled helper or composer;
    inline        a helper inlined into its callers (numba IR inlining: numba does not
                  inline one compiled function into another by itself);
    parallel_jit  a composer over chunks of rows on numba's threads (prange);
    lanes         a helper of the block kernel (`lanes_compose`): its array arguments are
                  declared not to overlap (LLVM `noalias` on their data, numba's internal
                  `noalias` flag), so that LLVM vectorises its lane loops without runtime
                  overlap checks. Every caller passes distinct arrays (never one array, or
                  views of one array, as two arguments).

The on-disk cache is keyed by every file of the kernel package: numba keys a function's
cache by the stamp (modification time and size) of its own file only, so a composer
(`compose`, `hand`) would keep a helper of another module compiled in its former version
after that module is edited. Each function's cache index here carries the stamps of all the
package's modules instead (`KERNEL_STAMP`): editing any of them recompiles the kernel, as
editing the one-file kernel did. (This sets numba's private `_source_stamp` of the cache
file; if a numba version lacks it, functions fall back to numba's own per-file stamp.)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from numba import njit


def kernel_stamp() -> tuple[tuple[str, float, int], ...]:
    """(file name, modification time, size) of every module of the kernel package."""
    files = sorted(Path(__file__).resolve().parent.glob("*.py"))
    return tuple((p.name, p.stat().st_mtime, p.stat().st_size) for p in files)


#: The stamp of the kernel's sources that keys every kernel function's on-disk cache.
KERNEL_STAMP = kernel_stamp()


def _noalias_flags(flags: Any) -> Any:
    """numba's compiler flags with `noalias` set (array arguments do not overlap)."""
    flags.noalias = True
    return flags


def _compiler(noalias: bool = False, **options: Any) -> Any:
    """A numba decorator with `options` and cache=True, keyed by `KERNEL_STAMP`; with
    `noalias` the array arguments are declared not to overlap (numba's `noalias` flag, set
    through its function compiler's flag hook, as numba's own parfors lowering does)."""
    compile_ = njit(cache=True, fastmath=False, error_model="numpy", **options)

    def decorate(fn: Any) -> Any:
        dispatcher = compile_(fn)
        if noalias:
            dispatcher._compiler._customize_flags = _noalias_flags
        cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
        if cache_file is not None and hasattr(cache_file, "_source_stamp"):
            cache_file._source_stamp = KERNEL_STAMP
        return dispatcher

    return decorate


jit = _compiler(nogil=True)
inline = _compiler(nogil=True, inline="always")
parallel_jit = _compiler(parallel=True)
lanes = _compiler(noalias=True, nogil=True)
