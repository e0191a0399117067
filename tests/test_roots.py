"""Our Brent's method (stats/roots.py) against scipy.optimize.brentq: the same contract (a root within
xtol + rtol·|root|, NaN refused, maxiter bounded), roots within that tolerance of brentq's, about as
few evaluations, and the Hedges' g intervals the analysis prints unchanged to their printed digits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import optimize

from babblelab.analysis.report.formats import fmt
from babblelab.stats import scalar
from babblelab.stats.roots import SMALLEST_RTOL, brent_root

# name -> (function, low, high): smooth, steep, a root of multiplicity 9 (where interpolation
# fails and bisection must take over), a jump, a root near 0 and one far from it, a flat tail
FUNCTIONS = {
    "cubic": (lambda x: x**3 - 2 * x - 5, 2.0, 3.0),
    "cos": (lambda x: math.cos(x) - x, 0.0, 1.0),
    "exp": (lambda x: math.exp(x) - 1e6, 0.0, 30.0),
    "ninth_power": (lambda x: (x - 1) ** 9, 0.0, 3.0),
    "jump": (lambda x: -1.0 if x < 0.3 else 1.0, 0.0, 1.0),
    "near_zero": (lambda x: x - 1e-12, -1.0, 1.0),
    "far": (lambda x: x - 1e9, 0.0, 1e12),
    "atan": (lambda x: math.atan(x - 0.7), -1e3, 10.0),
}
TOLERANCES = [(1e-13, SMALLEST_RTOL), (1e-6, SMALLEST_RTOL), (1e-3, 1e-6)]


def counted(function):
    """``function`` and a list whose length is how often it was called."""
    calls: list[float] = []

    def call(x):
        calls.append(x)
        return function(x)

    return call, calls


@pytest.mark.parametrize("xtol,rtol", TOLERANCES)
@pytest.mark.parametrize("name", FUNCTIONS)
def test_root_brackets_a_sign_change_within_the_tolerance_and_agrees_with_brentq(name, xtol, rtol):
    function, low, high = FUNCTIONS[name]
    ours, our_calls = counted(function)
    theirs, their_calls = counted(function)
    root = brent_root(ours, low, high, xtol, rtol, 500)
    reference = optimize.brentq(theirs, low, high, xtol=xtol, rtol=rtol, maxiter=500)
    width = xtol + rtol * abs(root)
    assert low <= root <= high
    # the contract: the function changes sign (or is 0) within the tolerance of the root
    assert function(root - width) * function(root + width) <= 0
    assert abs(root - reference) <= width + xtol + rtol * abs(reference)
    # the same algorithm's cost: as many evaluations as brentq, give or take one (bisection alone
    # would take many more; a looser tolerance than asked, fewer where steps bisect)
    assert abs(len(our_calls) - len(their_calls)) <= 1


def test_an_end_of_the_interval_that_is_a_root_is_returned():
    assert brent_root(lambda x: x - 2.0, 2.0, 5.0, 1e-12, SMALLEST_RTOL, 100) == 2.0
    assert brent_root(lambda x: x - 5.0, 2.0, 5.0, 1e-12, SMALLEST_RTOL, 100) == 5.0


def test_an_interval_without_a_sign_change_is_refused():
    with pytest.raises(ValueError, match="same sign"):
        brent_root(lambda x: x * x + 1, -1.0, 1.0, 1e-12, SMALLEST_RTOL, 100)


def test_a_nan_on_the_way_is_refused_and_named():
    # NaN around the root: the first step from the ends (the secant) lands at 0.5
    function = lambda x: math.nan if 0.4 < x < 0.6 else x - 0.5  # noqa: E731
    with pytest.raises(ValueError, match=r"NaN at 0\.5\b"):
        brent_root(function, 0.0, 1.0, 1e-12, SMALLEST_RTOL, 100)


def test_too_few_iterations_raise_rather_than_return_a_rough_root():
    with pytest.raises(RuntimeError, match="did not converge in 3 iterations"):
        brent_root(lambda x: (x - 1) ** 9, 0.0, 3.0, 1e-13, SMALLEST_RTOL, 3)
    with pytest.raises(RuntimeError):  # brentq cannot either
        optimize.brentq(lambda x: (x - 1) ** 9, 0.0, 3.0, xtol=1e-13, maxiter=3)


@pytest.mark.parametrize("xtol,rtol,maxiter,problem", [(0.0, SMALLEST_RTOL, 10, "xtol"),
                                                        (1e-12, SMALLEST_RTOL / 2, 10, "rtol"),
                                                        (1e-12, SMALLEST_RTOL, -1, "maxiter")])
def test_tolerances_brentq_refuses_are_refused(xtol, rtol, maxiter, problem):
    with pytest.raises(ValueError, match=problem):
        brent_root(lambda x: x, -1.0, 1.0, xtol, rtol, maxiter)
    with pytest.raises(ValueError):
        optimize.brentq(lambda x: x, -1.0, 1.0, xtol=xtol, rtol=rtol, maxiter=maxiter)


def brentq_interval(result) -> tuple[float, float]:
    """The Hedges' g interval with its noncentrality bounds found by brentq from the same brackets."""
    n1, n2 = result.n
    df = n1 + n2 - 2
    t_obs, correction = result.details["pooled_t"], result.details["correction_j"]
    scale = math.sqrt(n1 * n2 / (n1 + n2))
    bounds = []
    for target in (0.975, 0.025):
        low, high = scalar.noncentrality_bracket(t_obs, df, target)
        bounds.append(optimize.brentq(scalar._cdf_excess(t_obs, df, target), low, high,
                                      xtol=scalar.NCP_XTOL, rtol=scalar.NCP_RTOL, maxiter=scalar.NCP_MAXITER))
    return correction * bounds[0] / scale, correction * bounds[1] / scale


def group_pairs():
    """Groups of 3 to 5,000 values with effects from none to huge, as studies and simulations give."""
    rng = np.random.default_rng(18)
    for n1, n2, shift in [(3, 4, 0.5), (5, 5, 3.0), (12, 9, 0.0), (30, 30, 0.8), (200, 180, 0.1),
                          (2000, 2000, 0.3), (5000, 5000, 2.5), (8, 40, -1.5)]:
        yield rng.normal(shift, 1.0, n1), rng.normal(0.0, 1.0, n2)


@pytest.mark.parametrize("x,y", list(group_pairs()))
def test_hedges_intervals_print_the_same_digits_as_with_brentq(x, y):
    result = scalar.hedges_g_result(x, y)
    reference = brentq_interval(result)
    for ours, theirs in zip(result.ci95, reference):
        assert math.isclose(ours, theirs, rel_tol=1e-12, abs_tol=1e-12)
        assert fmt(ours, 3) == fmt(theirs, 3)  # the report's and the CLI's three decimals
