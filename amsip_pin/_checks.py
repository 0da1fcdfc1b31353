"""Input checks shared by the public API: every bad value becomes an `AmsipError` subclass
that names the setting and what is allowed. Imports nothing of the package but its
exceptions (every other module may use it)."""

from __future__ import annotations

import math
import warnings

import numpy as np

from .exceptions import DTypeError, NonFiniteError, ResourceError, SettingError, ShapeError

#: Most preview points p (each is a GA population and a prediction): bounds what a
#: run or a predictor allocates per preview point.
MAX_PREVIEW_POINTS = 1000

#: Largest magnitude of an array of physical values (`check_array`): their squares (norms,
#: Gram matrices) must stay finite.
ARRAY_MAX = 1e150

#: numpy dtype kinds accepted as real numbers (signed, unsigned integers, floats).
REAL_KINDS = "iuf"
_FLOAT64 = np.dtype(np.float64)

#: The backends of the public API: "numba" (the compiled kernel), "numpy" (the readable
#: numpy path, the test oracle) and "auto" (numba if it imports, else numpy).
BACKENDS = ("auto", "numba", "numpy")

#: Former spellings of a backend, accepted with a `DeprecationWarning` (issue 28).
_OLD_BACKENDS = {"compiled": "numba"}


def check_backend(backend, *, stacklevel: int = 3) -> str:
    """`backend` validated: one of `BACKENDS`, a former spelling ("compiled") mapped to its
    new name with a `DeprecationWarning`; `SettingError` naming the allowed values otherwise.
    `stacklevel` points the warning at the public caller."""
    if isinstance(backend, str) and backend in _OLD_BACKENDS:
        new = _OLD_BACKENDS[backend]
        deprecated(f"backend={backend!r}", f"backend={new!r}", stacklevel=stacklevel + 1)
        backend = new
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise SettingError("backend", backend, " | ".join(BACKENDS))
    return backend


def resolve_backend(backend, have_numba: bool, *, stacklevel: int = 3) -> str:
    """`check_backend`, then "auto" resolved: "numba" if `have_numba`, else "numpy";
    `SettingError` for "numba" without numba."""
    backend = check_backend(backend, stacklevel=stacklevel + 1)
    if backend == "auto":
        return "numba" if have_numba else "numpy"
    if backend == "numba" and not have_numba:
        raise SettingError("backend", backend, "auto | numpy (numba is not installed)")
    return backend


def deprecated(old: str, new: str, *, stacklevel: int = 3) -> None:
    """A `DeprecationWarning`: `old` still works for now; `new` is the spelling to use."""
    warnings.warn(f"{old} is deprecated; use {new}", DeprecationWarning, stacklevel=stacklevel)


def _is_real_scalar(x) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(
        x, bool | np.bool_
    )


def real_array(name: str, value, allow_bool: bool = False, setting: bool = False) -> np.ndarray:
    """`value` as a float array, refusing what is not real numbers.

    Accepted: integers and floats (Python or numpy, nested lists, arrays; an object array
    only when every element is such a number). Refused with a `DTypeError` (a
    `SettingError` for a `setting`) naming the dtype: complex numbers (the imaginary part
    would be dropped), strings (even "0.3"), bools (unless `allow_bool`, for 0/1 masks),
    datetimes/timedeltas, None and other objects, and ragged nested lists.
    """
    allowed = "real numbers (int or float)" + (" or bools" if allow_bool else "")
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):  # ragged nested sequences
        a = None
    kind = "ragged" if a is None else a.dtype.kind
    if kind == "O" and a is not None and all(_is_real_scalar(x) for x in a.flat):
        kind = "f"
    if kind in REAL_KINDS or (allow_bool and kind == "b"):
        return np.asarray(a, dtype=float)
    got = "a ragged sequence" if a is None else f"dtype {a.dtype}"
    if a is not None and a.ndim == 0 and kind == "O":
        got = f"a {type(value).__name__}"
    if setting:
        raise SettingError(name, value, f"{allowed}, got {got}")
    raise DTypeError(name, allowed, got)


def check_number(
    name: str,
    value,
    lo: float | None = None,
    hi: float | None = None,
    integer: bool = False,
    lo_open: bool = False,
) -> float | int:
    """A finite real (or integer) number within [lo, hi] (lo excluded with `lo_open`)."""
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    try:
        v = float(value) if ok else float("nan")
    except OverflowError:  # a Python int beyond the float range
        v, ok = float("nan"), False
    ok = ok and math.isfinite(v)
    if ok and integer:
        ok = v == int(value)
    if ok:
        ok = (lo is None or (v > lo if lo_open else v >= lo)) and (hi is None or v <= hi)
    if not ok:
        kind = "an integer" if integer else "a finite number"
        lo_s = "" if lo is None else (f" > {lo}" if lo_open else f" >= {lo}")
        hi_s = "" if hi is None else f" <= {hi}"
        raise SettingError(name, value, f"{kind}{lo_s}{hi_s}".strip())
    return int(value) if integer else float(value)


def check_int(name: str, value, lo: float | None = None, hi: float | None = None) -> int:
    """An integer within [lo, hi] (`check_number` with integer=True, typed as `int`)."""
    return int(check_number(name, value, lo, hi, integer=True))


def check_array(
    name: str,
    value,
    shape: tuple | None = None,
    expected: str | None = None,
    finite: bool = True,
    setting: bool = False,
    allow_bool: bool = False,
) -> np.ndarray:
    """A float array of real numbers (of `shape`, where given; -1 matches any length).

    Raises `DTypeError` (not real numbers, see `real_array`) / `ShapeError` /
    `NonFiniteError`, or `SettingError` for a `setting`.
    """
    expected = expected or (str(shape) if shape else "a numeric array")
    if type(value) is np.ndarray and value.dtype is _FLOAT64:
        a = value  # a float array already: `real_array` returns it as it is
    else:
        try:
            a = real_array(name, value, allow_bool=allow_bool)
        except DTypeError as exc:
            if setting:
                raise SettingError(name, value, f"{expected} of {exc.expected}") from None
            raise DTypeError(name, f"{expected} of {exc.expected}", exc.given[0]) from None
    if shape is not None and a.shape != shape and not _shape_matches(a.shape, shape):
        if setting:
            raise SettingError(name, value, expected)
        raise ShapeError(name, expected, a.shape)
    # one reduction, NaN and inf fail it too (the check runs at every control period)
    if finite and a.size and not np.maximum.reduce(np.abs(a), axis=None) <= ARRAY_MAX:
        if setting:
            raise SettingError(name, value, expected + f", finite, within +-{ARRAY_MAX:g}")
        raise NonFiniteError(
            f"{name} contains NaN, inf or values beyond +-{ARRAY_MAX:g}: {a.tolist()}"
        )
    return a


def _shape_matches(got: tuple, shape: tuple) -> bool:
    """Whether an array shape `got` is `shape` (-1 matching any length)."""
    return len(got) == len(shape) and all(s in (-1, d) for s, d in zip(shape, got, strict=True))


#: Share of the machine's physical memory the arrays of one run (or one GA) may take.
RUN_MEMORY_SHARE = 0.5


def memory_budget() -> float:
    """Bytes a run's arrays may take: RUN_MEMORY_SHARE of the physical memory (16 GiB assumed
    when the system does not say)."""
    import os

    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        total = 16 * 2**30
    return RUN_MEMORY_SHARE * float(total)


def format_bytes(b: float) -> str:
    """A size in MiB or GiB."""
    return f"{b / 2**30:.3g} GiB" if b >= 2**30 else f"{b / 2**20:.3g} MiB"


def check_memory(nbytes: float, what: str, fix: str) -> None:
    """Refuse, before allocating, `what` whose arrays would take `nbytes` (estimated) beyond
    `memory_budget()`: a `ResourceError` naming the size, the budget and the `fix`."""
    budget = memory_budget()
    if nbytes > budget:
        raise ResourceError(
            f"{what} would need about {format_bytes(nbytes)} of arrays, more than the "
            f"{format_bytes(budget)} allowed ({RUN_MEMORY_SHARE:.0%} of this machine's memory); "
            f"{fix}"
        )
