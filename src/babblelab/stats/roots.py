"""Brent's root finder (Brent 1973, *Algorithms for Minimization without Derivatives*, ch. 4,
procedure ``zero``), written here from the published algorithm.

Importing ``scipy.optimize`` for ``brentq`` loads the whole package (sparse matrices, spatial,
linear algebra, FFT: about 0.15 s of CPU, a quarter of what ``babblelab simulate`` spends outside
the simulation) for one interval of Hedges' g, and its compiled routine lives in a private module.
The algorithm is some forty lines, so it lives here instead, with ``brentq``'s contract: the root
returned lies within ``xtol + rtol * |root|`` of a sign change of ``function``, a function that is
NaN somewhere on the way is refused, and ``maxiter`` steps without convergence raise. It is not
``brentq``'s code, so the roots agree with ``brentq``'s within that tolerance, not bit for bit
(tests/test_roots.py).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable

# Brent's own rule ties the relative tolerance to the machine's precision: no step can be finer
# than a few units in the last place of the current estimate. brentq refuses the same.
SMALLEST_RTOL = 4 * sys.float_info.epsilon


def brent_root(function: Callable[[float], float], low: float, high: float, xtol: float, rtol: float,
               maxiter: int) -> float:
    """A root of ``function`` between ``low`` and ``high``, whose values differ in sign, to within
    ``xtol + rtol * |root|``; the contract of ``scipy.optimize.brentq`` with the same arguments."""
    _check_tolerances(xtol, rtol, maxiter)
    f = _refusing_nan(function)
    f_low, f_high = f(low), f(high)
    if f_low == 0:
        return low
    if f_high == 0:
        return high
    if (f_low > 0) == (f_high > 0):
        raise ValueError(f"the function has the same sign at {low} ({f_low}) and {high} ({f_high}), "
                         "so the interval brackets no root")
    return _zero(f, low, f_low, high, f_high, xtol, rtol, maxiter)


def _check_tolerances(xtol: float, rtol: float, maxiter: int) -> None:
    if not xtol > 0:
        raise ValueError(f"xtol must be above 0, not {xtol}")
    if not rtol >= SMALLEST_RTOL:
        raise ValueError(f"rtol must be at least {SMALLEST_RTOL} (4 machine epsilons), not {rtol}")
    if maxiter < 0:
        raise ValueError(f"maxiter must be 0 or more, not {maxiter}")


def _refusing_nan(function: Callable[[float], float]) -> Callable[[float], float]:
    """``function``, raising where it is NaN: Brent's steps compare signs and sizes, which NaN has not."""
    def checked(x: float) -> float:
        value = function(x)
        if math.isnan(value):
            raise ValueError(f"the function is NaN at {x}, so no root can be found")
        return value

    return checked


def _zero(f: Callable[[float], float], a: float, fa: float, b: float, fb: float, xtol: float, rtol: float,
          maxiter: int) -> float:
    """Brent's ``zero``: ``b`` is the best estimate, ``c`` the other end of the bracket [b, c]
    (f(b) and f(c) differ in sign), ``a`` the previous ``b``; ``e`` is the step before last,
    which an interpolated step must beat by half or be replaced by bisection."""
    c, fc = a, fa
    d = e = b - a
    for _ in range(maxiter):
        if (fb > 0) == (fc > 0):  # the last step left the root between a and b: a becomes c
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):  # keep the smaller value at b
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        # brentq's tolerance: the bracket [b, c] is narrower than xtol + rtol * |b| when it ends
        tol = 0.5 * (xtol + rtol * abs(b))
        m = 0.5 * (c - b)
        if abs(m) <= tol or fb == 0:
            return b
        d, e = _step(a, fa, b, fb, c, fc, m, tol, d, e)
        a, fa = b, fb
        b += d if abs(d) > tol else math.copysign(tol, m)
        fb = f(b)
    raise RuntimeError(f"Brent's method did not converge in {maxiter} iterations (last estimate {b})")


def _step(a: float, fa: float, b: float, fb: float, c: float, fc: float, m: float, tol: float, d: float,
          e: float) -> tuple[float, float]:
    """(the next step from b, the step it replaces as ``e``): an interpolation (secant through a and
    b, or inverse quadratic through a, b and c) when it stays well inside the bracket and shrinks
    fast enough, bisection otherwise."""
    if abs(e) < tol or abs(fa) <= abs(fb):
        return m, m
    s = fb / fa
    if a == c:  # two points: the secant
        p, q = 2 * m * s, 1 - s
    else:  # three points: inverse quadratic interpolation
        q, r = fa / fc, fb / fc
        p = s * (2 * m * q * (q - r) - (b - a) * (r - 1))
        q = (q - 1) * (r - 1) * (s - 1)
    if p > 0:
        q = -q
    else:
        p = -p
    if 2 * p < 3 * m * q - abs(tol * q) and p < abs(0.5 * e * q):
        return p / q, d
    return m, m
