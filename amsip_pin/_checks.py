"""Input checks shared by the public API: every bad value becomes an `AmsipError` subclass
that names the setting and what is allowed. Imports nothing of the package but its
exceptions (every other module may use it)."""

from __future__ import annotations

import numpy as np

from .exceptions import NonFiniteError, SettingError, ShapeError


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
    if ok and integer:
        ok = float(value) == int(value)
    if ok:
        v = float(value)
        ok = (
            bool(np.isfinite(v))
            and (lo is None or (v > lo if lo_open else v >= lo))
            and (hi is None or v <= hi)
        )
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
) -> np.ndarray:
    """A float array (of `shape`, where given; -1 matches any length).

    Raises `ShapeError` / `NonFiniteError`, or `SettingError` for a `setting`.
    """
    expected = expected or (str(shape) if shape else "a numeric array")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        if setting:
            raise SettingError(name, value, expected) from None
        raise ShapeError(
            name, expected, np.shape(value) if not isinstance(value, str) else ("str",)
        ) from None
    if shape is not None and (
        a.ndim != len(shape)
        or any(s != -1 and s != d for s, d in zip(shape, a.shape, strict=False))
    ):
        if setting:
            raise SettingError(name, value, expected)
        raise ShapeError(name, expected, a.shape)
    if finite and not np.all(np.isfinite(a)):
        if setting:
            raise SettingError(name, value, expected + ", finite")
        raise NonFiniteError(f"{name} contains NaN or inf: {a.tolist()}")
    return a
