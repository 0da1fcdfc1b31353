"""The numba options of every kernel function (one place): cached on disk, no fastmath (the
floating-point operations are those of the numpy reference, up to their order), numpy's
error model, the GIL released.

No FMA contraction either (fastmath={"contract"}, which LLVM fuses per instruction): measured
on an AVX-512 Xeon against the same kernel without it, it added 1.36x -> 1.40x on the
16384-row evaluator and nothing on the GA generation (1.10x both, `bench --baseline`), and it
makes the lanes and the one-row kernel round differently (tests/test_lanes.py's bit
equality fails by 2e-18 on AMSIP); kept off.

    jit             a compiled helper or composer;
    inline          a helper inlined into its callers (numba IR inlining: numba does not
                    inline one compiled function into another by itself);
    parallel_jit    a composer over chunks of rows on numba's threads (prange);
    lanes           a helper of the block kernel (`lanes_compose`): its array arguments are
                    declared not to overlap (LLVM `noalias` on their data, numba's internal
                    `noalias` flag), so that LLVM vectorises its lane loops without runtime
                    overlap checks. Every caller passes distinct arrays (never one array, or
                    views of one array, as two arguments);
    standalone_jit  a compiled function of another package (`avoidance.body`,
                    `avoidance.witness`), cached by its own file's stamp.

The on-disk cache is keyed by every file of the kernel package: numba keys a function's
cache by the stamp (modification time and size) of its own file only, so a composer
(`compose`, `hand`) would keep a helper of another module compiled in its former version
after that module is edited. Each function's cache index here carries the stamps of all the
package's modules instead (`KERNEL_STAMP`): editing any of them recompiles the kernel, as
editing the one-file kernel did. (This sets numba's private `_source_stamp` of the cache
file; if a numba version lacks it, functions fall back to numba's own per-file stamp.)

Where the cache goes is numba's choice (its cache locators, in order): NUMBA_CACHE_DIR if
set; else `__pycache__` beside the kernel's files if that folder is writable; else the
user-wide cache folder ($XDG_CACHE_HOME/numba, ~/.cache/numba), so a read-only install
still compiles once (tests/test_first_call.py checks it). Where no folder is writable at
all, numba refuses cache=True at decoration; the kernels are then compiled without a cache,
in every process that calls them (`CACHED` False).

The first time in a process that a kernel actually compiles (numba's on-disk cache holds
no compiled version for its signature; not when it loads one) one line goes to stderr,
`COMPILE_NOTICE`. It is numba's documented event API that tells: a "numba:compile" event
starts only after the cache lookup has failed (`numba.core.event`).
"""

from __future__ import annotations

import sys
import weakref
from pathlib import Path
from typing import Any

from numba import njit
from numba.core import event


def kernel_stamp() -> tuple[tuple[str, float, int], ...]:
    """(file name, modification time, size) of every module of the kernel package."""
    files = sorted(Path(__file__).resolve().parent.glob("*.py"))
    return tuple((p.name, p.stat().st_mtime, p.stat().st_size) for p in files)


#: The stamp of the kernel's sources that keys every kernel function's on-disk cache.
KERNEL_STAMP = kernel_stamp()


#: About how long the kernels take to compile on first use [s], the estimate the compile
#: notice prints: a cold ``ap.simulate("straight", duration_s=0.3)`` (the block kernel and
#: the control law) took 35 s in `bench --baseline`'s first_simulate (one thread, a 2-core
#: Xeon) and 41-43 s on the same machine while shared (docs/design/layout.rst). Update it
#: when the kernels' compile time changes (`amsip-pin bench --only baseline_first_call`).
COMPILE_ESTIMATE_S = 40

#: False when numba found no writable cache folder (the kernels compile in every process).
CACHED = True

#: Every dispatcher made by the decorators below (what `_CompileNotice` listens for).
KERNELS: weakref.WeakSet = weakref.WeakSet()


def compile_notice() -> str:
    """The line printed to stderr when the kernels compile in this process."""
    if CACHED:
        return f"amsip_pin: compiling kernels, once per install (about {COMPILE_ESTIMATE_S} s)..."
    return (
        f"amsip_pin: compiling kernels (about {COMPILE_ESTIMATE_S} s; no writable cache "
        "folder: set NUMBA_CACHE_DIR to compile them once)..."
    )


class _CompileNotice(event.Listener):
    """Prints `compile_notice()` the first time a kernel starts compiling in this process."""

    def __init__(self) -> None:
        self.printed = False

    def on_start(self, ev: event.Event) -> None:
        if not self.printed and ev.data.get("dispatcher") in KERNELS:
            self.printed = True
            print(compile_notice(), file=sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        pass


#: The process's compile notice (registered once, at import).
NOTICE = _CompileNotice()
event.register("numba:compile", NOTICE)


def notice_shown() -> None:
    """Count the compile notice as printed in this process: a child process of the same run
    (`reproduce`'s compiling child) printed it already, so the run prints it once."""
    NOTICE.printed = True


def _noalias_flags(flags: Any) -> Any:
    """numba's compiler flags with `noalias` set (array arguments do not overlap)."""
    flags.noalias = True
    return flags


def _compiler(noalias: bool = False, stamp: bool = True, **options: Any) -> Any:
    """A numba decorator with `options` and cache=True, keyed by `KERNEL_STAMP` (`stamp`;
    else by the function's own file, numba's default); without a cache where numba finds no
    writable cache folder. With `noalias` the array arguments are declared not to overlap
    (numba's `noalias` flag, set through its function compiler's flag hook, as numba's own
    parfors lowering does)."""
    options = dict(fastmath=False, error_model="numpy", **options)

    def decorate(fn: Any) -> Any:
        global CACHED
        try:
            dispatcher = njit(cache=CACHED, **options)(fn)
        except RuntimeError as exc:  # numba: "cannot cache function ...: no locator ..."
            if "cannot cache" not in str(exc):
                raise
            CACHED = False
            dispatcher = njit(cache=False, **options)(fn)
        if noalias:
            dispatcher._compiler._customize_flags = _noalias_flags
        cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
        if stamp and cache_file is not None and hasattr(cache_file, "_source_stamp"):
            cache_file._source_stamp = KERNEL_STAMP
        KERNELS.add(dispatcher)
        return dispatcher

    return decorate


jit = _compiler(nogil=True)
inline = _compiler(nogil=True, inline="always")
parallel_jit = _compiler(parallel=True)
lanes = _compiler(noalias=True, nogil=True)
#: A compiled function outside the kernel package (the whole-body distances, the witness
#: points): the same options and compile notice, its cache keyed by its own file.
standalone_jit = _compiler(stamp=False, nogil=True)
