"""The strong-Wolfe line search of our BFGS (babblelab.stats.line_search) against SciPy's public
BFGS and ``scipy.optimize.line_search``. SciPy's BFGS runs the same two searches, so its steps
must be ours, and so must its evaluation counts; the public ``line_search`` is the bracketing
search with zoom that runs when Moré–Thuente gives up."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import line_search, minimize, rosen, rosen_der

from babblelab.stats.line_search import (
    Line,
    LineSearchError,
    bracket_and_zoom,
    first_trial,
    more_thuente,
    strong_wolfe_step,
)
from babblelab.stats.optimise import bfgs

C1, C2 = 1e-4, 0.9  # SciPy's BFGS defaults, which bfgs() passes too


def barrier(x):
    """x·x − Σ log(1 − x) − 3Σx: +∞ at and beyond x = 1, so a long first trial finds no value."""
    if np.any(x >= 1):
        return np.inf
    return float(x @ x - np.sum(np.log(1 - x)) - 3 * x.sum())


def barrier_gradient(x):
    return 2 * x + 1 / (1 - x) - 3


_A = np.random.default_rng(4).normal(size=(6, 6))
_HESSIAN, _TARGET = _A @ _A.T + 0.5 * np.eye(6), np.arange(6.0)


def quadratic(x):
    return float(0.5 * x @ _HESSIAN @ x - _TARGET @ x)


def quadratic_gradient(x):
    return _HESSIAN @ x - _TARGET


PROBLEMS = {
    "rosenbrock, the classic start": (rosen, rosen_der, np.array([-1.2, 1.0])),
    "rosenbrock 5-d, start 1": (rosen, rosen_der, np.random.default_rng(1).uniform(-1.5, 1.5, 5)),
    "rosenbrock 5-d, start 2": (rosen, rosen_der, np.random.default_rng(2).uniform(-1.5, 1.5, 5)),
    "rosenbrock 8-d": (rosen, rosen_der, np.random.default_rng(3).uniform(-1.5, 1.5, 8)),
    "quadratic 6-d": (quadratic, quadratic_gradient, np.full(6, 3.0)),
    "barrier 4-d": (barrier, barrier_gradient, np.random.default_rng(0).uniform(-2, 0.5, 4)),
}


def satisfies_strong_wolfe(f, g, x, direction, size) -> bool:
    slope = g(x) @ direction
    there = x + size * direction
    return f(there) <= f(x) + C1 * size * slope and abs(g(there) @ direction) <= C2 * abs(slope)


@pytest.mark.parametrize("problem", PROBLEMS)
def test_every_line_search_on_scipys_bfgs_path_takes_scipys_step(problem) -> None:
    """SciPy's BFGS stopped after k iterations gives its iterate, inverse Hessian and value there.
    From that state our search must reach SciPy's next iterate, with the evaluations SciPy made,
    and its step must satisfy the strong Wolfe conditions."""
    f, g, x0 = PROBLEMS[problem]
    total = minimize(f, x0, jac=g, method="BFGS").nit
    assert total >= 8  # a path long enough to test
    before = minimize(f, x0, jac=g, method="BFGS", options={"maxiter": 0})
    previous = before.fun + np.linalg.norm(g(x0)) / 2  # SciPy's and our first-step rule
    for k in range(total):
        after = minimize(f, x0, jac=g, method="BFGS", options={"maxiter": k + 1})
        gradient = g(before.x)
        direction = -(before.hess_inv @ gradient)
        step = strong_wolfe_step(f, g, before.x, direction, gradient, before.fun, previous)
        reached = before.x + step.size * direction
        assert np.max(np.abs(reached - after.x)) <= 1e-12 * max(1.0, np.max(np.abs(after.x))), k
        assert step.wolfe and satisfies_strong_wolfe(f, g, before.x, direction, step.size), k
        assert (step.evaluations, step.gradient_evaluations) == (after.nfev - before.nfev, after.njev - before.njev), k
        previous, before = before.fun, after


def counted(function):
    def call(x):
        call.calls += 1
        return function(x)

    call.calls = 0
    return call


# Over a whole run, the rank-two update's rounding (not the line search: the test above holds on
# every path here) can move the 8-d path off SciPy's near its end (88 iterations against 89).
WHOLE_RUNS = [name for name in PROBLEMS if name != "rosenbrock 8-d"]


@pytest.mark.parametrize("problem", WHOLE_RUNS)
def test_our_bfgs_makes_scipys_iterations_and_evaluations(problem) -> None:
    f, g, x0 = PROBLEMS[problem]
    their_f, their_g, our_f, our_g = counted(f), counted(g), counted(f), counted(g)
    theirs = minimize(their_f, x0, jac=their_g, method="BFGS")
    ours = minimize(our_f, x0, jac=our_g, method=bfgs)
    assert theirs.success and ours.success
    assert (ours.nit, our_f.calls, our_g.calls) == (theirs.nit, their_f.calls, their_g.calls)
    assert (ours.nfev, ours.njev) == (our_f.calls, our_g.calls) == (theirs.nfev, theirs.njev)
    assert np.max(np.abs(ours.x - theirs.x)) < 1e-8


def wavy(x):
    """A bowl with ripples: lines through it have several minima, so the searches must bracket."""
    return float(x @ x / 2 + np.sum(np.sin(3 * x)))


def wavy_gradient(x):
    return x + 3 * np.cos(3 * x)


def double_well(x):
    return float(np.sum(x**4) - np.sum(x**2) + x.sum())


def double_well_gradient(x):
    return 4 * x**3 - 2 * x + 1


SWEPT = {"rosenbrock": (rosen, rosen_der), "wavy": (wavy, wavy_gradient), "double well": (double_well, double_well_gradient)}


# (c1, c2): loose to tight curvature; a large c1 makes trials that fall, but not by enough, common,
# which is Moré–Thuente's first stage (it interpolates ψ there, not φ).
WOLFE_CONSTANTS = [(1e-4, 0.9), (1e-4, 0.5), (1e-4, 0.1), (1e-4, 0.01), (0.3, 0.32), (0.3, 0.5), (0.45, 0.9)]


def random_lines(seed: int, count: int = 100, dimension: int = 4):
    """Start points, positive-definite inverse Hessians (condition numbers up to e⁸, scales 1e-2 to
    1e2: first trials far too short and far too long) and Wolfe constants."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        rotation, _ = np.linalg.qr(rng.normal(size=(dimension, dimension)))
        inverse_hessian = (rotation * np.exp(rng.uniform(-2, 2, dimension))) @ rotation.T * 10 ** rng.uniform(-2, 2)
        c1, c2 = WOLFE_CONSTANTS[rng.integers(len(WOLFE_CONSTANTS))]
        yield rng.uniform(-2, 2, dimension), (inverse_hessian + inverse_hessian.T) / 2, c1, c2


@pytest.mark.parametrize("name", SWEPT)
def test_more_thuente_takes_scipys_first_bfgs_step_on_many_lines(name) -> None:
    """SciPy's BFGS started from an inverse Hessian H₀ (``hess_inv0``) and stopped after one
    iteration searches the line along −H₀g from its first-step guess. Over many lines, ours must
    reach SciPy's point with SciPy's evaluations, at a step that meets the strong Wolfe conditions."""
    f, g = SWEPT[name]
    for x, inverse_hessian, c1, c2 in random_lines(1):
        theirs = minimize(f, x, jac=g, method="BFGS",
                          options={"maxiter": 1, "hess_inv0": inverse_hessian, "c1": c1, "c2": c2})
        gradient = g(x)
        direction = -(inverse_hessian @ gradient)
        step = strong_wolfe_step(f, g, x, direction, gradient, f(x), f(x) + np.linalg.norm(gradient) / 2, c1=c1, c2=c2)
        reached = x + step.size * direction
        assert np.max(np.abs(reached - theirs.x)) <= 1e-12 * max(1.0, np.max(np.abs(theirs.x)))
        assert (step.evaluations, step.gradient_evaluations) == (theirs.nfev - 1, theirs.njev - 1)  # less the start
        slope = gradient @ direction
        assert f(reached) <= f(x) + c1 * step.size * slope and abs(g(reached) @ direction) <= c2 * abs(slope)


# Rippled lines φ(α) = aα²/2 − α + b·sin(cα + d), searched from the step s, on which Moré–Thuente's
# flatter-slope step is held to 0.66 of the way across its interval (found by a search over 3,000
# such lines; the bound binds rarely).
RIPPLES = [(1.1586, 0.078630, 13.400, -0.45230, 6.4656, 1e-4, 0.9), (1.5649, 0.016375, 19.356, -0.97306, 1.2877, 0.3, 0.32),
           (0.44372, 0.081102, 9.9260, -0.72811, 0.11709, 1e-4, 0.01), (0.19070, 0.031172, 9.3472, 0.75551, 0.019301, 1e-4, 0.01),
           (0.33113, 0.24934, 4.3866, -0.89655, 7.6597, 1e-4, 0.01), (0.38978, 0.036416, 17.331, -0.20894, 8.6255, 1e-4, 0.01),
           (0.11623, 0.21831, 6.6836, 0.90022, 1.2638, 0.45, 0.9)]


@pytest.mark.parametrize(("a", "b", "c", "d", "s", "c1", "c2"), RIPPLES)
def test_more_thuente_takes_scipys_step_where_its_interval_shrinks_slowly(a, b, c, d, s, c1, c2) -> None:
    def f(x):
        return float(a * x[0] ** 2 / 2 - x[0] + b * np.sin(c * x[0] + d))

    def g(x):
        return np.array([a * x[0] - 1 + b * c * np.cos(c * x[0] + d)])

    x = np.zeros(1)
    theirs = minimize(f, x, jac=g, method="BFGS", options={"maxiter": 1, "hess_inv0": np.array([[s]]), "c1": c1, "c2": c2})
    step = strong_wolfe_step(f, g, x, -s * g(x), g(x), f(x), f(x) + np.linalg.norm(g(x)) / 2, c1=c1, c2=c2)
    assert (-s * g(x) * step.size)[0] == pytest.approx(theirs.x[0], rel=1e-12)
    assert (step.evaluations, step.gradient_evaluations) == (theirs.nfev - 1, theirs.njev - 1)


@pytest.mark.filterwarnings("ignore:The line search algorithm did not converge")
def test_the_zoom_is_scipys_line_search_but_for_its_safeguard() -> None:
    """With SciPy's signed safeguard (scipy/scipy#13695) our bracketing search and zoom is the
    public ``scipy.optimize.line_search`` on every line: the same step, evaluations and failures.
    With ours, every step it returns meets the strong Wolfe conditions."""
    safeguards_differed = 0
    for f, g in SWEPT.values():
        rng = np.random.default_rng(2)
        for x, inverse_hessian, c1, c2 in random_lines(2):
            gradient, value = g(x), f(x)
            direction, previous = -(inverse_hessian @ gradient), value + rng.uniform(-1, 3) * np.linalg.norm(gradient)
            first = first_trial(value, previous, gradient @ direction)
            size, evaluations, gradient_evaluations, *_ = line_search(f, g, x, direction, gradient, value, previous,
                                                                      c1=c1, c2=c2, amax=1e100)
            line = Line(f, g, x, direction, value, gradient)
            scipys, _ = bracket_and_zoom(line, first, c1, c2, 1e100, scipy_margins=True)
            assert (scipys is None) == (size is None)
            assert scipys is None or scipys.step == pytest.approx(size, rel=1e-12)
            assert (line.evaluations, line.gradient_evaluations) == (evaluations, gradient_evaluations)
            ours, _ = bracket_and_zoom(Line(f, g, x, direction, value, gradient), first, c1, c2, 1e100)
            if ours is not None:
                slope = gradient @ direction
                assert ours.value <= value + c1 * ours.step * slope and abs(ours.slope) <= c2 * abs(slope)
            safeguards_differed += (ours is None) != (scipys is None) or (ours is not None and ours.step != scipys.step)
    assert safeguards_differed > 0  # the sweep reaches lines where the two safeguards part


@pytest.mark.parametrize("start", [0.0, 0.3, -0.4, -1.0])
def test_when_more_thuente_gives_up_the_zoom_gives_scipys_step(start) -> None:
    """From these points the first trial (a step of 1) lands where the barrier is +∞. Moré–Thuente
    cannot interpolate through an infinite value and gives up, and the bracketing search with zoom
    (the public ``scipy.optimize.line_search``) finds the step."""
    x = np.array([start])
    gradient, value = barrier_gradient(x), barrier(x)
    direction = -gradient
    line = Line(barrier, barrier_gradient, x, direction, value, gradient)
    assert more_thuente(line, first_trial(value, None, gradient @ direction), C1, C2, 1e-100, 1e100) is None
    step = strong_wolfe_step(barrier, barrier_gradient, x, direction, gradient, value)
    size, _, _, there, _, gradient_there = line_search(barrier, barrier_gradient, x, direction, gradient, value,
                                                       amax=1e100)
    assert size is not None and step.size == pytest.approx(size, rel=1e-12) and step.value == pytest.approx(there)
    assert np.allclose(step.gradient, gradient_there) and np.allclose(step.gradient, barrier_gradient(x + size * direction))
    assert satisfies_strong_wolfe(barrier, barrier_gradient, x, direction, step.size)


def test_the_zoom_keeps_its_safeguard_when_the_low_end_is_on_the_right() -> None:
    """scipy/scipy#13695: SciPy's zoom measures its interval's width with a sign, so when the
    low-value end is the right-hand one its 20% margin points outwards. On the issue's function
    that zoom finds no step. Ours, with the width as a length, finds a step that meets the strong
    Wolfe conditions."""

    def phi(a):
        return (1.001 + np.cos(np.pi * (a + 0.01))) ** 3

    def slope(a):
        return -3 * np.pi * np.sin(np.pi * (a + 0.01)) * (1.001 + np.cos(np.pi * (a + 0.01))) ** 2

    x, direction, c1, c2 = np.zeros(1), np.ones(1), 1e-8, 1e-7

    def search(scipy_margins: bool):
        line = Line(lambda x: phi(x[0]), lambda x: np.array([slope(x[0])]), x, direction, phi(0.0),
                    np.array([slope(0.0)]))
        return bracket_and_zoom(line, first_trial(phi(0.0), None, slope(0.0)), c1, c2, 1e100, scipy_margins)

    assert search(scipy_margins=True) == (None, True)  # SciPy's rule gives up here, as SciPy does
    found, checked = search(scipy_margins=False)
    assert checked and found is not None
    assert phi(found.step) <= phi(0.0) + c1 * found.step * slope(0.0) and abs(slope(found.step)) <= c2 * -slope(0.0)


def test_a_direction_that_does_not_descend_is_a_line_search_error() -> None:
    x = np.full(6, 3.0)
    gradient = quadratic_gradient(x)
    with pytest.raises(LineSearchError, match="strong Wolfe"):
        strong_wolfe_step(quadratic, quadratic_gradient, x, gradient, gradient, quadratic(x))  # uphill


@pytest.mark.filterwarnings("ignore:The line search algorithm did not converge")
def test_a_line_still_falling_after_ten_doublings_gives_scipys_unchecked_step() -> None:
    """On a line that falls forever, Moré–Thuente runs out of iterations, and SciPy's bracketing
    search returns its tenth doubling unchecked, without a gradient. We do the same, so BFGS paths
    stay SciPy's, and make one evaluation of f and ∇f fewer: SciPy's last Moré–Thuente trial,
    which it never judges."""
    x, direction = np.zeros(2), np.ones(2)

    def falling(z):
        return -float(z.sum())

    def falling_gradient(z):
        return -np.ones_like(z)

    step = strong_wolfe_step(falling, falling_gradient, x, direction, falling_gradient(x), 0.0)
    size, _, _, value, _, gradient = line_search(falling, falling_gradient, x, direction, amax=1e100)
    assert (step.size, step.value, step.gradient, step.wolfe) == (size, value, None, False) and gradient is None
    theirs = minimize(falling, x, jac=falling_gradient, method="BFGS", options={"maxiter": 1})
    ours = minimize(falling, x, jac=falling_gradient, method=bfgs, options={"maxiter": 1})
    assert np.array_equal(ours.x, theirs.x)
    assert (ours.nfev, ours.njev) == (theirs.nfev - 1, theirs.njev - 1)


@pytest.mark.parametrize(("c1", "c2"), [(0.9, 0.1), (0.0, 0.5), (1e-4, 1.0)])
def test_wolfe_constants_out_of_order_are_refused_by_name(c1, c2) -> None:
    x = np.full(6, 3.0)
    with pytest.raises(ValueError, match="0 < c1 < c2 < 1"):
        strong_wolfe_step(quadratic, quadratic_gradient, x, -quadratic_gradient(x), quadratic_gradient(x),
                          quadratic(x), c1=c1, c2=c2)


def test_a_function_that_changes_its_argument_gets_the_same_search() -> None:
    """The search remembers its last point, so f there is made once: on the barrier from 0 the zoom
    asks again for f at the trial where Moré–Thuente gave up. A function that overwrites its
    argument must not spoil what is remembered, nor the step, nor the count."""

    def wiping(function):
        def call(x):
            result = function(x)
            x[:] = np.nan
            return result

        return call

    x = np.zeros(1)
    gradient, value = barrier_gradient(x), barrier(x)
    clean = strong_wolfe_step(barrier, barrier_gradient, x, -gradient, gradient, value)
    wiped = strong_wolfe_step(wiping(barrier), wiping(barrier_gradient), x, -gradient, gradient, value)
    assert (wiped.size, wiped.value, wiped.evaluations) == (clean.size, clean.value, clean.evaluations)
    size, evaluations, *_ = line_search(barrier, barrier_gradient, x, -gradient, gradient, value, amax=1e100)
    # Moré–Thuente makes 1 evaluation, the zoom asks for 3 of which 1 is remembered: SciPy's zoom alone asks for 3
    assert clean.size == size and clean.evaluations == evaluations


@pytest.mark.parametrize("problem", WHOLE_RUNS)
def test_the_callback_sees_scipys_iterates_in_both_of_its_conventions(problem) -> None:
    f, g, x0 = PROBLEMS[problem]
    theirs: list[tuple[np.ndarray, float]] = []
    ours: list[tuple[np.ndarray, float]] = []
    by_x: list[np.ndarray] = []
    minimize(f, x0, jac=g, method="BFGS",
             callback=lambda intermediate_result: theirs.append((intermediate_result.x, intermediate_result.fun)))
    minimize(f, x0, jac=g, method=bfgs,
             callback=lambda intermediate_result: ours.append((intermediate_result.x, intermediate_result.fun)))
    minimize(f, x0, jac=g, method=bfgs, callback=by_x.append)
    assert len(ours) == len(theirs) == len(by_x) > 1
    for (our_x, our_value), (their_x, their_value), x in zip(ours, theirs, by_x):
        assert np.max(np.abs(our_x - their_x)) < 1e-8 and abs(our_value - their_value) < 1e-8  # rounding, as above
        assert np.array_equal(x, our_x)


def test_a_callback_that_raises_stop_iteration_stops_the_search_as_scipys_does() -> None:
    f, g, x0 = PROBLEMS[WHOLE_RUNS[0]]

    def third(intermediate_result) -> None:
        seen.append(intermediate_result.x)
        if len(seen) == 3:
            raise StopIteration

    results = []
    for method in ("BFGS", bfgs):
        seen: list[np.ndarray] = []
        results.append(minimize(f, x0, jac=g, method=method, callback=third))
        assert len(seen) == 3
    theirs, ours = results
    assert (ours.status, ours.success, ours.nit) == (theirs.status, theirs.success, theirs.nit) == (99, False, 3)
    assert ours.message == theirs.message
    assert np.max(np.abs(ours.x - theirs.x)) < 1e-8
