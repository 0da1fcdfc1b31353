"""The sine and cosine of the kernel: one branch-free polynomial, so that LLVM vectorises the
lane loops that call it (libm's `sin`/`cos` are calls, one lane at a time).

    sincos(x)   (sin x, cos x) for |x| <= `SINCOS_LIMIT`, from a reduction by pi/2 and the
                minimax polynomials of fdlibm's `__kernel_sin` and `__kernel_cos` (Sun's
                coefficients, |error| < 2^-58 of the result on [-pi/4, pi/4]).

The reduction. n = round(x 2/pi) (a float), r = (((x - n P1) - n P2) - n P3) - n P4, with
P1 + P2 + P3 + P4 = pi/2 to about 150 bits (fdlibm's `pio2_1`, `pio2_2`, `pio2_3` of 33
bits each and `pio2_3t`). On the domain (|n| <= 652 < 2^10) the products n P1, n P2 and
n P3 are exact (33 + 10 bits) and x - n P1 is exact (Sterbenz: both lie within a factor 2
of each other for n != 0), so r carries the rounding of the last three subtractions (each
<= u |r_i|, u = 2^-53, with |r_i| <= |r| + |n| (P3 + P4) < |r| + 2^-57) and of n P4, and
the truncation |n| 2^-150. The smallest |r| on the domain is that of the doubles nearest a
multiple of pi/2, about 1e-17 (u |r| = 2^-109); there u |n| (P3 + P4) < 2^-112 and the
truncation < 2^-140, so the reduction's error stays within an ulp of r (the tests evaluate
those doubles and their neighbours). The quadrant k = n mod 4 (exact in floats) selects
and signs the two polynomials.

The error bound. The polynomial's error (2^-58) plus its evaluation's roundings (Horner's
scheme on z = r^2 <= 0.62 with the leading 1 and r outside the products: at most 1 ulp),
plus the reduction's (at most 1 ulp through the derivative, |cos| <= 1): at most 2 ulp of
the result. The tests compare it with the long-double sine and cosine (64-bit mantissa,
11 bits finer than a double) on random and extreme arguments of the domain against that
2-ulp bound, and the kernel's users (`lanes_kinematics`, `kinematics`) need no more: a
joint's sine enters the forward kinematics once per period and step.

Outside the domain (|x| > `SINCOS_LIMIT`, infinities) the callers take libm's sine and
cosine instead (a scalar fix-up loop over the rare lanes, `needs_libm`); NaN propagates
through the polynomial.
"""

from __future__ import annotations

import numpy as np

from .jit import inline

#: Largest |x| of the polynomial's domain (|n| = |round(x 2/pi)| <= 652): any joint angle.
SINCOS_LIMIT = 1024.0

_TWO_OVER_PI = 6.36619772367581382433e-01
_P1 = 1.57079632673412561417e00  # pi/2, first 33 bits
_P2 = 6.07710050630396597660e-11  # pi/2 - P1, next 33 bits
_P3 = 2.02226624871116645580e-21  # pi/2 - P1 - P2, next 33 bits
_P4 = 8.47842766036889956997e-32  # pi/2 - P1 - P2 - P3, rounded to 53 bits

_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10

_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@inline
def sincos(x):
    """(sin x, cos x) for |x| <= `SINCOS_LIMIT` (NaN for NaN), within 2 ulp; branch-free
    (the quadrant's choices are selects)."""
    n = np.floor(x * _TWO_OVER_PI + 0.5)
    r = (((x - n * _P1) - n * _P2) - n * _P3) - n * _P4
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    c = (1.0 - 0.5 * z) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    s = s if r != 0.0 else r  # sin(-0) = -0 (r (z p) would round the sign away)
    k = n - 4.0 * np.floor(n * 0.25)  # the quadrant, 0..3
    odd = k == 1.0 or k == 3.0
    sin_x = c if odd else s
    cos_x = s if odd else c
    sin_x = -sin_x if k >= 2.0 else sin_x
    cos_x = -cos_x if k == 1.0 or k == 2.0 else cos_x
    return sin_x, cos_x


@inline
def needs_libm(x):
    """Whether x lies outside `sincos`'s domain (|x| > `SINCOS_LIMIT`, infinite)."""
    return abs(x) > SINCOS_LIMIT
