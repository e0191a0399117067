"""A step length along a descent direction that satisfies the strong Wolfe conditions.

Along x + α·p, with φ(α) = f(x + αp), a step α > 0 is accepted when
    φ(α) ≤ φ(0) + c1·α·φ′(0)     (sufficient decrease) and
    |φ′(α)| ≤ c2·|φ′(0)|          (curvature).
:func:`strong_wolfe_step` first runs Moré & Thuente's search ("Line search algorithms with
guaranteed sufficient decrease", ACM TOMS 20, 1994; MINPACK-2's dcsrch and dcstep). It keeps an
interval that holds an acceptable step and chooses each trial by safeguarded cubic, quadratic or
secant interpolation. If that search gives up, Nocedal & Wright's bracketing search and zoom run
from the same start (Numerical Optimization, 2nd ed., Alg. 3.5 and 3.6, cubic then quadratic
interpolation). If both give up, :class:`LineSearchError` is raised. SciPy's BFGS pairs these two
searches in this order, with these settings. Both are written here from the published
descriptions, so :func:`babblelab.stats.optimise.bfgs` can walk SciPy's BFGS path without using
SciPy's private names.

Where the papers leave a choice open, the choices are SciPy's, because the BFGS has to walk
SciPy's path:
- The first trial is min(1, 2.02·(φ(0) − f_previous)/φ′(0)), or 1 if that is negative (see
  :func:`first_trial`).
- Moré–Thuente: at most 100 iterations, the first of which only sets up, so at most 99 trials;
  xtol 1e-14. A non-finite trial (an infinite or NaN value reached the interpolation) counts as
  giving up.
- Bracketing: the step doubles up to 10 times. If φ is still falling steeply after the tenth
  doubling, the last trial is returned without a check and without its gradient (SciPy does the
  same; ``Step.wolfe`` is then False). Zoom: at most 11 trials. A cubic trial must stay 20% of the
  interval's width inside its ends and a quadratic one 10%, else the zoom bisects.
Deliberate differences from SciPy. Two are on paths that give up, and each saves an evaluation
SciPy makes but never uses: when Moré–Thuente runs out of iterations, SciPy evaluates one more
trial than it judges; and when the first trial is 0 (f did not change at all in the last
iteration), SciPy evaluates f there before giving up. The third: the zoom measures its
interval's width as a length, even when the low-value end lies to the right. SciPy uses a signed
width there, which turns its safeguard inside out (scipy/scipy#13695). So when the zoom's low end
is the right-hand one, its trials may differ from SciPy's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

MORE_THUENTE_ITERATIONS = 100  # the first iteration only sets up, so at most 99 trials are judged
DOUBLINGS = 10
ZOOM_TRIALS = 11
XTOL = 1e-14  # smallest relative width of the Moré–Thuente interval

# Moré & Thuente's constants: the interval must shrink by a third per two trials, else the next
# trial is its midpoint; before bracketing, a trial lies within [1.1, 4]× its distance from the best.
_SHRINK, _EXTRAPOLATE_LOW, _EXTRAPOLATE_HIGH = 0.66, 1.1, 4.0
_CUBIC_MARGIN, _QUADRATIC_MARGIN = 0.2, 0.1  # the zoom's safeguards, as fractions of the width


class LineSearchError(RuntimeError):
    """No step along the direction satisfies the strong Wolfe conditions."""


@dataclass(frozen=True)
class Step:
    """The accepted step: its length, f there, and ∇f there (None if the search did not make it)."""

    size: float
    value: float
    gradient: np.ndarray | None
    evaluations: int  # of f, by this search
    gradient_evaluations: int
    wolfe: bool = True  # False only for the unchecked step after the last doubling (see the module)


class Point(NamedTuple):
    """A step along the line, φ there, and φ′ there."""

    step: float
    value: float
    slope: float


class Line:
    """f and its slope along x + α·p. Counts the evaluations and keeps what it made at the last
    point: a search that asks again for f or ∇f at that same point does not evaluate it again
    (SciPy's BFGS remembers its last point in the same way, so the two make the same evaluations),
    and the caller gets the gradient at the accepted step for free."""

    def __init__(self, value_of: Callable, gradient_of: Callable, x: np.ndarray, direction: np.ndarray,
                 value: float, gradient: np.ndarray):
        self._value_of, self._gradient_of, self._x, self._direction = value_of, gradient_of, x, direction
        self.start = Point(0.0, value, np.dot(gradient, direction))
        self.evaluations = self.gradient_evaluations = 0
        self._at: np.ndarray | None = None
        self._value: float | None = None
        self.gradient: np.ndarray | None = None  # at the last point, if made there

    def value(self, step: float) -> float:
        at = self._move_to(step)
        if self._value is None:
            self.evaluations += 1
            self._value = self._value_of(at.copy())
        return self._value

    def slope(self, step: float) -> float:
        at = self._move_to(step)
        if self.gradient is None:
            self.gradient_evaluations += 1
            self.gradient = self._gradient_of(at.copy())
        return np.dot(self.gradient, self._direction)

    def _move_to(self, step: float) -> np.ndarray:
        """The point at ``step``, remembered (f and ∇f get copies of it, so a function that
        changes its argument cannot corrupt what is remembered)."""
        at = self._x + step * self._direction
        if self._at is None or not np.array_equal(at, self._at):
            self._at, self._value, self.gradient = at, None, None
        return self._at

    def point(self, step: float) -> Point:
        return Point(step, self.value(step), self.slope(step))


def strong_wolfe_step(value_of: Callable, gradient_of: Callable, x: np.ndarray, direction: np.ndarray,
                      gradient: np.ndarray, value: float, previous_value: float | None = None, *,
                      c1: float = 1e-4, c2: float = 0.9, amin: float = 1e-100, amax: float = 1e100) -> Step:
    """A step along ``direction`` from ``x`` (where f is ``value`` and ∇f is ``gradient``) that
    satisfies the strong Wolfe conditions. ``previous_value`` (f at the previous iterate) sets the
    first trial. The defaults for ``amin`` and ``amax`` are the ones SciPy's BFGS passes.
    Raises :class:`LineSearchError` if no step is found."""
    if not 0 < c1 < c2 < 1:
        raise ValueError(f"the Wolfe constants must satisfy 0 < c1 < c2 < 1; got c1={c1}, c2={c2}")
    first = first_trial(value, previous_value, np.dot(gradient, direction))
    line = Line(value_of, gradient_of, x, direction, value, gradient)
    found = more_thuente(line, first, c1, c2, amin, amax)
    wolfe = True
    if found is None:
        found, wolfe = bracket_and_zoom(line, first, c1, c2, amax)
    if found is None:
        raise LineSearchError("no step along the search direction satisfies the strong Wolfe conditions "
                              f"(Moré–Thuente and bracket-and-zoom both gave up after {line.evaluations} "
                              "evaluations)")
    gradient_there = line.gradient if wolfe else None  # the last gradient made is the accepted step's
    return Step(found.step, found.value, gradient_there, line.evaluations, line.gradient_evaluations, wolfe)


def first_trial(value: float, previous_value: float | None, slope: float) -> float:
    """Guess the first trial from the last decrease: if f falls again by as much as it just did
    (the 1.01 adds a little room), the step is at most 1."""
    if previous_value is None or slope == 0:
        return 1.0
    guess = min(1.0, 1.01 * 2 * (value - previous_value) / slope)
    return 1.0 if guess < 0 else guess


# Moré & Thuente -------------------------------------------------------------------------------


def more_thuente(line: Line, first: float, c1: float, c2: float, amin: float, amax: float,
                 xtol: float = XTOL) -> Point | None:
    """Moré & Thuente's search from the trial ``first``. Returns the accepted point, or None if the
    search gives up: a bad start (not a descent direction, or ``first`` outside [amin, amax]), an
    interval too narrow to hold another trial, a step stuck at amin or amax, a non-finite trial,
    or no convergence within the iteration limit."""
    start = line.start
    # (a NaN slope is not refused here: the first trial's verdict then gives up, as SciPy's does)
    if first < amin or first > amax or start.slope >= 0 or amin < 0 or amax < amin:
        return None
    search = _MoreThuente(start, first, c1, c2, xtol, amin, amax)
    step = first
    for _ in range(MORE_THUENTE_ITERATIONS - 1):
        trial = line.point(step)
        verdict = search.verdict(trial)
        if verdict is not None:
            return trial if verdict else None
        step = search.next_step(trial)
        if not np.isfinite(step):
            return None
    return None


class _MoreThuente:
    """The search's state between trials. ``best`` is the end of the interval with the least
    value (the least value of the shifted function ψ(α) = φ(α) − φ(0) − c1·α·φ′(0) while in the
    first stage); ``other`` is its far end. The interval is ``bracketed`` once it is known to hold
    an acceptable step. ``low``/``high`` are the bounds for the next trial."""

    def __init__(self, start: Point, first: float, c1: float, c2: float, xtol: float, amin: float, amax: float):
        self.start, self.c2, self.xtol, self.amin, self.amax = start, c2, xtol, amin, amax
        self.decrease = c1 * start.slope  # the slope the sufficient-decrease line falls by
        self.best = self.other = start
        self.bracketed, self.first_stage = False, True
        self.width = amax - amin
        self.previous_width = 2 * self.width
        self.low, self.high = 0.0, first + _EXTRAPOLATE_HIGH * first

    def verdict(self, trial: Point) -> bool | None:
        """True if ``trial`` is accepted, False if the search must give up, None to go on."""
        ceiling = self.start.value + trial.step * self.decrease
        if self.first_stage and trial.value <= ceiling and trial.slope >= 0:
            self.first_stage = False  # the shifted function has turned: search φ itself from now on
        if trial.value <= ceiling and abs(trial.slope) <= self.c2 * -self.start.slope:
            return True
        stuck = self.bracketed and (trial.step <= self.low or trial.step >= self.high
                                    or self.high - self.low <= self.xtol * self.high)
        at_amax = trial.step == self.amax and trial.value <= ceiling and trial.slope <= self.decrease
        at_amin = trial.step == self.amin and (trial.value > ceiling or trial.slope >= self.decrease)
        return False if (stuck or at_amax or at_amin) else None

    def next_step(self, trial: Point) -> float:
        """Update the interval with ``trial`` and return the next trial."""
        ceiling = self.start.value + trial.step * self.decrease
        # An infinite value makes the interpolation NaN: the caller then gives up, without a warning.
        with np.errstate(invalid="ignore", over="ignore"):
            if self.first_stage and ceiling < trial.value <= self.best.value:
                # Above the sufficient-decrease line but below the best: interpolate ψ, not φ, so
                # the interval closes on a step that satisfies sufficient decrease.
                best, other, step, self.bracketed = _safeguarded_step(
                    self._shift(self.best, -1), self._shift(self.other, -1), self._shift(trial, -1),
                    self.bracketed, self.low, self.high)
                self.best, self.other = self._shift(best, 1), self._shift(other, 1)
            else:
                self.best, self.other, step, self.bracketed = _safeguarded_step(
                    self.best, self.other, trial, self.bracketed, self.low, self.high)
        return self._bounded(step)

    def _shift(self, point: Point, sign: int) -> Point:
        return Point(point.step, point.value + sign * point.step * self.decrease, point.slope + sign * self.decrease)

    def _bounded(self, step: float) -> float:
        """Force progress, then keep the trial inside the interval and inside [amin, amax]."""
        best, other = self.best.step, self.other.step
        if self.bracketed:
            if abs(other - best) >= _SHRINK * self.previous_width:
                step = best + 0.5 * (other - best)  # too little shrinkage over two trials: bisect
            self.previous_width, self.width = self.width, abs(other - best)
            self.low, self.high = min(best, other), max(best, other)
        else:
            self.low = step + _EXTRAPOLATE_LOW * (step - best)
            self.high = step + _EXTRAPOLATE_HIGH * (step - best)
        step = min(max(step, self.amin), self.amax)
        if self.bracketed and (step <= self.low or step >= self.high or self.high - self.low <= self.xtol * self.high):
            step = best  # no room left for a new trial: the next verdict gives up
        return step


def _safeguarded_step(best: Point, other: Point, trial: Point, bracketed: bool, low: float,
                      high: float) -> tuple[Point, Point, float, bool]:
    """Moré & Thuente's step update (dcstep): the next trial from the interval's ends and the
    latest ``trial``, and the updated ends. The four cases follow the paper's order."""
    opposite = np.sign(trial.slope) * np.sign(best.slope) < 0
    if trial.value > best.value:  # case 1: higher value, so an acceptable step lies between
        step, bracketed = _higher_value_step(best, trial), True
    elif opposite:  # case 2: the slope changed sign, so a minimiser lies between
        step, bracketed = _sign_change_step(best, trial), True
    elif abs(trial.slope) < abs(best.slope):  # case 3: same sign, flatter
        step = _flatter_step(best, other, trial, bracketed, low, high)
    elif bracketed:  # case 4: same sign, no flatter: interpolate towards the far end
        step = _cubic_minimiser(trial, other, _theta(other, trial))
    else:
        step = high if trial.step > best.step else low
    if trial.value > best.value:
        other = trial
    else:
        if opposite:
            other = best
        best = trial
    return best, other, step, bracketed


def _theta(first: Point, second: Point) -> float:
    """The cubic's θ = 3(φ₁ − φ₂)/(α₂ − α₁) + φ₁′ + φ₂′; the order of the sums is the paper's."""
    return 3 * (first.value - second.value) / (second.step - first.step) + first.slope + second.slope


def _cubic_minimiser(origin: Point, far: Point, theta: float) -> float:
    """The minimiser of the cubic through two points with their slopes, written as a step from
    ``origin`` (the form the paper uses to avoid cancellation)."""
    scale = max(abs(theta), abs(origin.slope), abs(far.slope))  # keeps the squares in range
    gamma = scale * np.sqrt((theta / scale) ** 2 - (origin.slope / scale) * (far.slope / scale))
    if far.step < origin.step:
        gamma = -gamma
    p = (gamma - origin.slope) + theta
    q = ((gamma - origin.slope) + gamma) + far.slope
    return origin.step + (p / q) * (far.step - origin.step)


def _secant_step(trial: Point, best: Point) -> float:
    """Where the slope, linear between the two points, is zero."""
    return trial.step + (trial.slope / (trial.slope - best.slope)) * (best.step - trial.step)


def _higher_value_step(best: Point, trial: Point) -> float:
    """Case 1: the cubic step if it is nearer ``best`` than the quadratic one (a quadratic through
    both values and the best slope); else halfway from the cubic step to the quadratic one."""
    cubic = _cubic_minimiser(best, trial, _theta(best, trial))
    rise = (best.value - trial.value) / (trial.step - best.step) + best.slope
    quadratic = best.step + ((best.slope / rise) / 2) * (trial.step - best.step)
    if abs(cubic - best.step) <= abs(quadratic - best.step):
        return cubic
    return cubic + (quadratic - cubic) / 2


def _sign_change_step(best: Point, trial: Point) -> float:
    """Case 2: the cubic step or the secant step, whichever is farther from ``trial``."""
    cubic, secant = _cubic_minimiser(trial, best, _theta(best, trial)), _secant_step(trial, best)
    return cubic if abs(cubic - trial.step) > abs(secant - trial.step) else secant


def _flatter_step(best: Point, other: Point, trial: Point, bracketed: bool, low: float, high: float) -> float:
    """Case 3: the slope keeps its sign but flattens, so the cubic may have no minimiser that
    way (then the step goes to the bound beyond the trial). Bracketed, take the nearer of the
    cubic and secant steps, at most 0.66 of the way to the far end; else the farther, within
    [low, high]."""
    theta = _theta(best, trial)
    scale = max(abs(theta), abs(best.slope), abs(trial.slope))
    # the cubic's minimiser may lie outside the interval, where this is negative: treat as 0
    gamma = scale * np.sqrt(max(0, (theta / scale) ** 2 - (best.slope / scale) * (trial.slope / scale)))
    if trial.step > best.step:
        gamma = -gamma
    ratio = ((gamma - trial.slope) + theta) / ((gamma + (best.slope - trial.slope)) + gamma)
    if ratio < 0 and gamma != 0:
        cubic = trial.step + ratio * (best.step - trial.step)
    else:
        cubic = high if trial.step > best.step else low
    secant = _secant_step(trial, best)
    if bracketed:
        step = cubic if abs(cubic - trial.step) < abs(secant - trial.step) else secant
        limit = trial.step + _SHRINK * (other.step - trial.step)
        return min(limit, step) if trial.step > best.step else max(limit, step)
    step = cubic if abs(cubic - trial.step) > abs(secant - trial.step) else secant
    return min(max(step, low), high)


# Nocedal & Wright -----------------------------------------------------------------------------


def bracket_and_zoom(line: Line, first: float, c1: float, c2: float, amax: float,
                     scipy_margins: bool = False) -> tuple[Point | None, bool]:
    """Nocedal & Wright's Alg. 3.5 from the trial ``first``: double the step until an interval
    holds an acceptable step, then zoom into it (Alg. 3.6). Returns the point (None if the search
    gives up) and whether it was checked against the Wolfe conditions (see the module docstring).
    ``scipy_margins`` measures the zoom's safeguard with SciPy's signed width (scipy/scipy#13695),
    which gives SciPy's steps exactly. It exists so that the tests can show this rule is the only
    difference."""
    start = line.start
    step = min(first, amax)
    if step == 0:  # f did not change in the last iteration: rounding has stalled the descent
        return None, True
    previous = start
    value = line.value(step)
    for doubling in range(DOUBLINGS):
        if value > start.value + c1 * step * start.slope or (doubling > 0 and value >= previous.value):
            return _zoom(line, previous, Point(step, value, np.nan), c1, c2, scipy_margins), True
        slope = line.slope(step)
        if abs(slope) <= -c2 * start.slope:
            return Point(step, value, slope), True
        if slope >= 0:
            return _zoom(line, Point(step, value, slope), previous, c1, c2, scipy_margins), True
        previous = Point(step, value, slope)
        step = min(2 * step, amax)
        value = line.value(step)
    return Point(step, value, np.nan), False


def _zoom(line: Line, low: Point, high: Point, c1: float, c2: float, scipy_margins: bool) -> Point | None:
    """Alg. 3.6: ``low`` has the least value found so far that satisfies sufficient decrease (and
    its slope), and an acceptable step lies between ``low`` and ``high``. The points are
    interpolated, the interval is shrunk, and the search stops at the first acceptable trial."""
    start = line.start
    dropped = start  # the end most recently dropped: the cubic's third point
    for trial_number in range(ZOOM_TRIALS):
        step = _zoom_trial(low, high, dropped, trial_number > 0, scipy_margins)
        value = line.value(step)
        if value > start.value + c1 * step * start.slope or value >= low.value:
            dropped, high = high, Point(step, value, np.nan)
            continue
        slope = line.slope(step)
        if abs(slope) <= -c2 * start.slope:
            return Point(step, value, slope)
        if slope * (high.step - low.step) >= 0:  # φ rises from the trial towards high: low becomes high
            dropped, high = high, low
        else:
            dropped = low
        low = Point(step, value, slope)
    return None


def _zoom_trial(low: Point, high: Point, dropped: Point, cubic: bool, scipy_margins: bool) -> float:
    """The zoom's next trial: the cubic minimiser through ``low`` (value and slope), ``high`` and
    ``dropped``, unless it lies outside the interval or within 20% of the interval's width of an
    end; else the quadratic minimiser through ``low`` (value and slope) and ``high``, with a 10%
    margin; else the midpoint."""
    width = high.step - low.step
    left, right = min(low.step, high.step), max(low.step, high.step)
    length = width if scipy_margins else abs(width)
    if cubic:
        margin = _CUBIC_MARGIN * length
        step = _cubic_through(low, high, dropped)
        if step is not None and left + margin <= step <= right - margin:
            return step
    margin = _QUADRATIC_MARGIN * length
    step = _quadratic_through(low, high)
    if step is not None and left + margin <= step <= right - margin:
        return step
    return low.step + 0.5 * width


def _cubic_through(anchor: Point, second: Point, third: Point) -> float | None:
    """The minimiser of c(t) = φa + φa′·t + B·t² + A·t³ (t = α − αa) through the other two values,
    or None if it does not exist or is not finite."""
    with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
        try:
            d2, d3 = np.float64(second.step - anchor.step), np.float64(third.step - anchor.step)
            r2 = second.value - anchor.value - anchor.slope * d2  # what the line through anchor misses by
            r3 = third.value - anchor.value - anchor.slope * d3
            determinant = (d2 * d3) ** 2 * (d2 - d3)
            a = (d3**2 * r2 - d2**2 * r3) / determinant
            b = (d2**3 * r3 - d3**3 * r2) / determinant
            step = anchor.step + (-b + np.sqrt(b * b - 3 * a * anchor.slope)) / (3 * a)
        except ArithmeticError:
            return None
    return float(step) if np.isfinite(step) else None


def _quadratic_through(anchor: Point, second: Point) -> float | None:
    """The minimiser of the quadratic with ``anchor``'s value and slope through ``second``'s
    value, or None if it is not finite."""
    with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
        try:
            d = np.float64(second.step - anchor.step)
            curvature = (second.value - anchor.value - anchor.slope * d) / (d * d)
            step = anchor.step - anchor.slope / (2 * curvature)
        except ArithmeticError:
            return None
    return float(step) if np.isfinite(step) else None
