"""The kernel's sine and cosine (`_kernel.trig.sincos`) against the long-double sine and
cosine (x86-64's 64-bit mantissa: 11 bits finer than a double, an independent reference
well below the 2-ulp bound of the module's error analysis), and the kernel's callers
against numpy's libm where the argument leaves the polynomial's domain."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from amsip_pin._kernel import trig
from amsip_pin._kernel.kinematics import _sincos

#: The error bound of `trig`'s analysis [ulp of the result].
BOUND_ULP = 2.0

pytestmark = pytest.mark.skipif(
    np.finfo(np.longdouble).nmant < 63, reason="needs an 80-bit long double (x86-64)"
)


@njit
def _poly(x, s, c):
    for i in range(x.size):
        s[i], c[i] = trig.sincos(x[i])


@njit
def _kernel_sincos(x, s, c):
    _sincos(x, s, c)


def _ulps(value: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """|value - reference| in ulps of the reference rounded to a double."""
    spacing = np.spacing(np.abs(reference.astype(np.float64)))
    spacing = np.where(spacing > 0, spacing, np.finfo(np.float64).smallest_subnormal)
    err = np.abs(value.astype(np.longdouble) - reference)
    return (err / spacing.astype(np.longdouble)).astype(np.float64)


def _arguments() -> np.ndarray:
    """Random joint angles, random arguments over the whole domain, and the hard cases: the
    doubles nearest the multiples of pi/2 on the domain (the smallest reduced r) and their
    neighbours, and the quadrant boundaries (odd multiples of pi/4)."""
    rng = np.random.default_rng(7)
    k = np.arange(-652, 653)
    near = k * (np.pi / 2)
    near = near[np.abs(near) <= trig.SINCOS_LIMIT]
    quarter = (2 * k + 1) * (np.pi / 4)
    quarter = quarter[np.abs(quarter) <= trig.SINCOS_LIMIT]
    parts = [
        rng.uniform(-2 * np.pi, 2 * np.pi, 200_000),
        rng.uniform(-trig.SINCOS_LIMIT, trig.SINCOS_LIMIT, 200_000),
        near,
        np.nextafter(near, np.inf),
        np.nextafter(near, -np.inf),
        quarter,
        np.nextafter(quarter, np.inf),
        [0.0, -0.0, 5e-324, -5e-324, 1e-300, 1e-8, trig.SINCOS_LIMIT, -trig.SINCOS_LIMIT],
    ]
    return np.concatenate(parts)


def test_sincos_within_its_bound_of_the_long_double_reference():
    x = _arguments()
    s, c = np.empty_like(x), np.empty_like(x)
    _poly(x, s, c)
    xl = x.astype(np.longdouble)
    err_s, err_c = _ulps(s, np.sin(xl)), _ulps(c, np.cos(xl))
    assert err_s.max() <= BOUND_ULP, (err_s.max(), x[np.argmax(err_s)])
    assert err_c.max() <= BOUND_ULP, (err_c.max(), x[np.argmax(err_c)])


def test_sincos_keeps_the_signs_of_zero_and_propagates_nan():
    x = np.array([0.0, -0.0, np.nan])
    s, c = np.empty_like(x), np.empty_like(x)
    _poly(x, s, c)
    assert np.signbit(s[0]) is np.False_ and np.signbit(s[1]) is np.True_
    assert c[0] == 1.0 and c[1] == 1.0
    assert np.isnan(s[2]) and np.isnan(c[2])


def test_the_kernel_takes_libm_outside_the_domain():
    """Beyond `SINCOS_LIMIT` and at the infinities the kernel's sine is libm's, bit for bit
    (numpy's sine is the same libm call), and NaN for the infinities."""
    x = np.array([trig.SINCOS_LIMIT * 1.5, -3e5, 1e300, np.inf, -np.inf, 1.0])
    s, c = np.empty_like(x), np.empty_like(x)
    _kernel_sincos(x, s, c)
    outside = np.abs(x) > trig.SINCOS_LIMIT
    with np.errstate(invalid="ignore"):
        assert np.array_equal(s[outside], np.sin(x[outside]), equal_nan=True)
        assert np.array_equal(c[outside], np.cos(x[outside]), equal_nan=True)
    assert np.isnan(s[3]) and np.isnan(c[4])
    assert _ulps(s[5:], np.sin(x[5:].astype(np.longdouble))).max() <= BOUND_ULP
