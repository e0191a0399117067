"""Two-group comparisons for small samples, as small pure functions.

Every function takes the two groups' values (``x`` first, ``y`` second; in BabbleLab ``x`` is
DOT and ``y`` is non-DOT, so positive effects favour DOT) and returns a frozen
:class:`GroupComparison`. Nothing is ever dropped silently:

- a statistic that exists is always returned, with plain-language warnings when a group is small;
- NaN (with a warning that says why) appears only where the quantity is mathematically undefined,
  e.g. a variance from one value, or a t statistic when both groups have zero variance.

``ci95`` is always the 95 % interval of ``effect_size`` (see ``ci95_of``). The methods:

- Welch's t: Welch–Satterthwaite df; the ``details`` also hold the mean difference and its t interval.
- Hedges' g: pooled-SD standardised mean difference times the exact small-sample factor
  J(df) = Γ(df/2) / (√(df/2) Γ((df−1)/2)); its CI inverts the noncentral t distribution of the
  observed pooled t (Steiger & Fouladi 1997) and is multiplied by the same J.
- Mann–Whitney U: ties get average ranks; exact null distribution when there are no ties and
  n1·n2 ≤ 2500, otherwise the normal approximation with tie and continuity correction.
  Rank-biserial r = P(x > y) − P(x < y); its CI is a seeded bootstrap (BCa).
- Bootstrap difference in means: seeded BCa interval (Efron & Tibshirani 1993, §14.3), falling
  back to the percentile interval, with a warning, where BCa is undefined.

One more, for a single group's questionnaire scale rather than two groups: Cronbach's alpha
(:func:`cronbach_alpha`) with Feldt's F interval.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType

import numpy as np

# scipy.stats and scipy.optimize are imported by the functions that use them: importing them costs
# every process about half a second, and `babblelab simulate`, which needs only Hedges' g (its
# noncentral t comes from scipy.special, the root of it from babblelab.stats.roots), touches neither.
from scipy import special

from babblelab.stats.roots import brent_root

SMALL_GROUP = 10
"""Groups smaller than this get a warning: tests and intervals are unreliable with so few values."""

DEFAULT_RESAMPLES = 9999
MIN_RESAMPLES = 100
"""Fewest bootstrap resamples a command accepts: below it the 2.5 % and 97.5 % quantiles of the
resampled differences are the two or three most extreme draws, so an interval (and whether it
excludes zero) says nothing reproducible."""
EXACT_MWU_LIMIT = 2500  # n1*n2 up to which the exact (tie-free) U distribution is used
_Z975 = float(special.ndtri(0.975))


@dataclass(frozen=True)
class GroupComparison:
    """One test's result. ``ci95`` is the 95 % interval of ``effect_size``."""

    test: str
    statistic: float
    p_value: float | None  # None only where the procedure has no p value (bootstrap interval)
    effect_size: float
    effect_size_name: str
    ci95: tuple[float, float]
    ci95_method: str
    n: tuple[int, int]
    method: str
    warnings: tuple[str, ...] = ()
    details: Mapping[str, float | int | bool] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        object.__setattr__(self, "details", MappingProxyType(dict(self.details)))


# --------------------------------------------------------------------------- input and warnings
def as_sample(values: Sequence[float] | np.ndarray, name: str = "values") -> np.ndarray:
    """A 1-D float array with no NaN; raises ValueError naming the group otherwise."""
    array = np.asarray(values, dtype=float).ravel()
    if np.isnan(array).any():
        raise ValueError(f"group {name!r} contains missing values (NaN); drop them first")
    return array


def small_group_warnings(sizes: Sequence[int], labels: Sequence[str], what: str) -> list[str]:
    """Plain warnings for empty or small groups, naming the group and the test."""
    notes = []
    for size, label in zip(sizes, labels):
        if size == 0:
            notes.append(f"group {label!r} has no values: {what} cannot be computed")
        elif size < SMALL_GROUP:
            notes.append(
                f"group {label!r} has only {size} value{'s' if size != 1 else ''}: "
                f"{what} is unreliable with fewer than {SMALL_GROUP} per group"
            )
    return notes


# --------------------------------------------------------------------------- Welch + Hedges' g
def hedges_correction(df: float) -> float:
    """Exact small-sample bias factor J(df) of Hedges (1981); NaN where undefined (df < 2)."""
    if not df >= 2:
        return math.nan
    return math.exp(special.gammaln(df / 2) - 0.5 * math.log(df / 2) - special.gammaln((df - 1) / 2))


def _noncentral_cdf(t_obs: float, df: float, ncp: float) -> float:
    """P(T ≤ t_obs); SciPy's nct.cdf can return NaN far in a tail, where the value is 1 or 0.

    ``special.nctdtr`` is the function scipy.stats.nct.cdf evaluates for these (valid) arguments."""
    value = float(special.nctdtr(df, ncp, t_obs))
    if not math.isfinite(value):
        from scipy import stats as sps

        value = 1.0 - float(sps.nct.sf(t_obs, df, ncp))
    if not math.isfinite(value):
        value = 1.0 if ncp < t_obs else 0.0
    return value


def _noncentrality_bound(t_obs: float, df: float, target: float) -> float:
    """The ncp with P(T ≤ t_obs | df, ncp) = target; the cdf falls as ncp grows.

    The search starts from the normal approximation's spread, so the solver stays away from the
    far tails where the noncentral t is hard to evaluate."""
    low, high = noncentrality_bracket(t_obs, df, target)
    return brent_root(_cdf_excess(t_obs, df, target), low, high, NCP_XTOL, NCP_RTOL, NCP_MAXITER)


NCP_XTOL, NCP_RTOL, NCP_MAXITER = 1e-13, 4 * float(np.finfo(float).eps), 500  # the root finder's tolerances


def _cdf_excess(t_obs: float, df: float, target: float) -> Callable[[float], float]:
    return lambda ncp: _noncentral_cdf(t_obs, df, ncp) - target


def noncentrality_bracket(t_obs: float, df: float, target: float) -> tuple[float, float]:
    """Two noncentralities either side of the one ``_noncentrality_bound`` finds."""
    excess = _cdf_excess(t_obs, df, target)
    spread = 4 * math.sqrt(1 + t_obs**2 / (2 * df)) + 1
    low, high = t_obs - spread, t_obs + spread
    while excess(low) < 0:
        low -= spread
    while excess(high) > 0:
        high += spread
    return low, high


HEDGES_CI_METHOD = "noncentral t inversion of the pooled t, scaled by the exact Hedges J"


def hedges_g(x, y, labels: Sequence[str] = ("x", "y")) -> tuple[float, tuple[float, float], list[str]]:
    """(g, 95 % CI, warnings): the light form used by the simulator's summary (keep its shape)."""
    result = hedges_g_result(x, y, labels)
    return result.effect_size, result.ci95, list(result.warnings)


def hedges_g_result(x, y, labels: Sequence[str] = ("x", "y")) -> GroupComparison:
    """Hedges' g of x − y with its noncentral-t 95 % CI (times J). ``statistic`` is g too;
    an effect size has no p value (None). ``details`` hold Cohen's d, J and the pooled t."""
    x, y = as_sample(x, labels[0]), as_sample(y, labels[1])
    n1, n2 = len(x), len(y)
    g, ci, notes, details = _hedges_parts(x, y)
    return GroupComparison("hedges_g", g, None, g, "hedges_g", ci, HEDGES_CI_METHOD, (n1, n2),
                           "bias-corrected standardised mean difference (pooled SD)", tuple(notes), details)


def _sum_of_squares(values: np.ndarray) -> float:
    """Σ(v − mean)², exactly 0 for a constant sample.

    Why: floating point leaves ~1e−32 for twenty copies of 0.8, which would make a t statistic
    astronomically large instead of undefined; the power module's vectorised tests use the same rule.
    """
    if len(values) == 0 or np.all(values == values[0]):
        return 0.0
    return float(np.sum((values - values.mean()) ** 2))


def _hedges_parts(x: np.ndarray, y: np.ndarray):
    n1, n2 = len(x), len(y)
    df = n1 + n2 - 2
    undefined = (math.nan, (math.nan, math.nan))
    if n1 == 0 or n2 == 0:
        return *undefined, ["Hedges' g is undefined: a group is empty"], {}
    if df < 2:
        return *undefined, [f"Hedges' g is undefined with {n1 + n2} values in total (needs at least 4)"], {}
    sum_squares = _sum_of_squares(x) + _sum_of_squares(y)
    pooled_sd = math.sqrt(sum_squares / df)
    if pooled_sd == 0:
        return *undefined, ["Hedges' g is undefined: every value within each group is identical (pooled SD 0)"], {}
    d = float((x.mean() - y.mean()) / pooled_sd)
    correction = hedges_correction(df)
    scale = math.sqrt(n1 * n2 / (n1 + n2))  # pooled t = d * scale
    t_obs = d * scale
    ncp_low = _noncentrality_bound(t_obs, df, 0.975)
    ncp_high = _noncentrality_bound(t_obs, df, 0.025)
    ci = (correction * ncp_low / scale, correction * ncp_high / scale)
    return correction * d, ci, [], {"cohens_d": d, "correction_j": correction, "pooled_t": t_obs}


def welch_t(x, y, labels: Sequence[str] = ("x", "y")) -> GroupComparison:
    """Welch's unequal-variance t test of mean(x) − mean(y), two-sided, with Hedges' g."""
    from scipy import stats as sps

    x, y = as_sample(x, labels[0]), as_sample(y, labels[1])
    n1, n2 = len(x), len(y)
    notes = small_group_warnings((n1, n2), labels, "Welch's t test")
    diff = (x.mean() - y.mean()) if n1 and n2 else math.nan
    t_value = p_value = df = diff_low = diff_high = math.nan
    if min(n1, n2) == 1:
        notes.append("Welch's t is undefined: a group with one value has no variance")
    elif n1 and n2:
        share1, share2 = _sum_of_squares(x) / (n1 - 1) / n1, _sum_of_squares(y) / (n2 - 1) / n2
        se = math.sqrt(share1 + share2)
        if se == 0:
            notes.append("Welch's t is undefined: both groups have zero variance")
        else:
            t_value = diff / se
            df = (share1 + share2) ** 2 / (share1**2 / (n1 - 1) + share2**2 / (n2 - 1))
            p_value = float(2 * sps.t.sf(abs(t_value), df))
            half_width = float(sps.t.ppf(0.975, df)) * se
            diff_low, diff_high = diff - half_width, diff + half_width
    effect = hedges_g_result(x, y, labels)
    return GroupComparison(
        test="welch_t",
        statistic=float(t_value),
        p_value=float(p_value),
        effect_size=effect.effect_size,
        effect_size_name="hedges_g",
        ci95=effect.ci95,
        ci95_method=HEDGES_CI_METHOD,
        n=(n1, n2),
        method="Welch two-sided t test (Welch–Satterthwaite df)",
        warnings=tuple(notes) + effect.warnings,
        details={
            "df": float(df),
            "mean_difference": float(diff),
            "mean_difference_ci95_low": float(diff_low),
            "mean_difference_ci95_high": float(diff_high),
        },
    )


# --------------------------------------------------------------------------- bootstrap
def _leave_one_out_rows(sample: np.ndarray, rows: range) -> np.ndarray:
    """Rows of the jackknife: row i is ``sample`` without element i (for i in ``rows``)."""
    keep = np.ones((len(rows), len(sample)), dtype=bool)
    keep[np.arange(len(rows)), np.asarray(rows)] = False
    return np.broadcast_to(sample, keep.shape)[keep].reshape(len(rows), len(sample) - 1)


def _jackknife_values(x: np.ndarray, y: np.ndarray, statistic) -> list[np.ndarray]:
    """Leave-one-out statistics, one array per group (the other group kept whole), in chunks."""
    values = []
    for sample, other, sample_first in ((x, y, True), (y, x, False)):
        step = _chunk_rows(len(sample) + len(other))
        parts = []
        for start in range(0, len(sample), step):
            rows = range(start, min(start + step, len(sample)))
            left_out = _leave_one_out_rows(sample, rows)
            whole = np.broadcast_to(other, (len(rows), len(other)))
            parts.append(statistic(left_out, whole) if sample_first else statistic(whole, left_out))
        values.append(np.concatenate(parts))
    return values


def _chunk_rows(width: int, budget: int = 2_000_000) -> int:
    """Rows per chunk so that a chunk holds about ``budget`` numbers."""
    return max(1, budget // max(width, 1))


def _bca_levels(x, y, statistic, theta_hat: float, theta_boot: np.ndarray) -> tuple[float, float]:
    """BCa quantile levels (Efron & Tibshirani eq. 14.10, 15.36 with per-group jackknife)."""
    below = np.count_nonzero(theta_boot < theta_hat) + np.count_nonzero(theta_boot <= theta_hat)
    z0 = special.ndtri(below / (2 * len(theta_boot)))
    cubes = squares = 0.0
    for values in _jackknife_values(x, y, statistic):
        count = len(values)
        influence = (count - 1) * (values.mean() - values)
        cubes += np.sum(influence**3) / count**3
        squares += np.sum(influence**2) / count**2
    with np.errstate(divide="ignore", invalid="ignore"):
        acceleration = cubes / (6 * squares**1.5)
        levels = []
        for z_alpha in (-_Z975, _Z975):
            shifted = z0 + z_alpha
            levels.append(float(special.ndtr(z0 + shifted / (1 - acceleration * shifted))))
    return levels[0], levels[1]


def bootstrap_interval(
    x, y, statistic: Callable[[np.ndarray, np.ndarray], np.ndarray], *, seed: int,
    n_resamples: int = DEFAULT_RESAMPLES, method: str = "bca",
) -> tuple[tuple[float, float], str, list[str]]:
    """95 % bootstrap CI of ``statistic(x, y)``; groups are resampled independently.

    ``statistic`` must be vectorised over leading axes (samples along the last axis). Draws:
    ``numpy.random.default_rng(seed)``, first all x resamples, then all y resamples.
    Returns the interval, the method actually used, and warnings.
    """
    if method not in ("bca", "percentile"):
        raise ValueError(f"unknown bootstrap method {method!r}; use 'bca' or 'percentile'")
    n1, n2 = len(x), len(y)
    if n1 == 0 or n2 == 0:
        return (math.nan, math.nan), method, ["bootstrap interval undefined: a group is empty"]
    theta_boot = _bootstrap_distribution(x, y, statistic, seed, n_resamples)
    notes: list[str] = []
    levels = (0.025, 0.975)
    if method == "bca":
        if min(n1, n2) < 2:
            notes.append("BCa needs 2+ values per group for its jackknife; percentile interval used instead")
            method = "percentile"
        else:
            theta_hat = float(statistic(x, y))
            bca = _bca_levels(x, y, statistic, theta_hat, theta_boot)
            if all(math.isfinite(level) for level in bca):
                levels = bca
            else:
                notes.append("BCa is undefined for these data (degenerate bootstrap distribution); "
                             "percentile interval used instead")
                method = "percentile"
    low, high = np.quantile(theta_boot, levels)
    return (float(low), float(high)), method, notes


def _bootstrap_distribution(x, y, statistic, seed: int, n_resamples: int) -> np.ndarray:
    """The statistic on each resample. The draws are those of ``scipy.stats.bootstrap`` with
    ``rng=default_rng(seed)``: all x index rows first, then all y rows. Two generators walk that
    one stream in step (the y one skips the x draws first), so memory stays bounded."""
    n1, n2 = len(x), len(y)
    step = _chunk_rows(n1 + n2)
    x_rng, y_rng = np.random.default_rng(seed), np.random.default_rng(seed)
    for start in range(0, n_resamples, step):
        y_rng.integers(0, n1, (min(step, n_resamples - start), n1))
    theta = np.empty(n_resamples)
    for start in range(0, n_resamples, step):
        rows = min(step, n_resamples - start)
        x_rows, y_rows = x_rng.integers(0, n1, (rows, n1)), y_rng.integers(0, n2, (rows, n2))
        theta[start:start + rows] = statistic(x[x_rows], y[y_rows])
    return theta


def mean_difference(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """mean(x) − mean(y) along the last axis (vectorised for the bootstrap)."""
    return np.mean(x, axis=-1) - np.mean(y, axis=-1)


def bootstrap_diff(
    x, y, *, seed: int, n_resamples: int = DEFAULT_RESAMPLES, method: str = "bca",
    labels: Sequence[str] = ("x", "y"),
) -> GroupComparison:
    """Bootstrap CI of mean(x) − mean(y). It is an interval, not a test: ``p_value`` is None."""
    x, y = as_sample(x, labels[0]), as_sample(y, labels[1])
    notes = small_group_warnings((len(x), len(y)), labels, "the bootstrap interval")
    diff = float(mean_difference(x, y)) if len(x) and len(y) else math.nan
    ci, used, ci_notes = bootstrap_interval(x, y, mean_difference, seed=seed, n_resamples=n_resamples, method=method)
    return GroupComparison(
        test="bootstrap_diff",
        statistic=diff,
        p_value=None,
        effect_size=diff,
        effect_size_name="mean_difference",
        ci95=ci,
        ci95_method=f"{used} bootstrap, {n_resamples} resamples, seed {seed}",
        n=(len(x), len(y)),
        method="independent-groups bootstrap of the difference in means",
        warnings=tuple(notes + ci_notes),
        details={"seed": seed, "n_resamples": n_resamples},
    )


# --------------------------------------------------------------------------- Mann–Whitney
def rank_biserial(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(x > y) − P(x < y) along the last axis (vectorised), from the U of x: 2U/(n1·n2) − 1."""
    from scipy import stats as sps

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    lead = np.broadcast_shapes(x.shape[:-1], y.shape[:-1])
    n1, n2 = x.shape[-1], y.shape[-1]
    pooled = np.concatenate([np.broadcast_to(x, lead + (n1,)), np.broadcast_to(y, lead + (n2,))], axis=-1)
    u_x = sps.rankdata(pooled, axis=-1)[..., :n1].sum(axis=-1) - n1 * (n1 + 1) / 2
    return 2 * u_x / (n1 * n2) - 1


def value_codes(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Each value's rank among the distinct values of x and y together, and how many there are.

    Ranks only see order and ties, so any rank statistic of coded rows equals that of the values;
    resampling codes draws the same rows as resampling the values."""
    distinct, codes = np.unique(np.concatenate([x, y]), return_inverse=True)
    return codes[: len(x)], codes[len(x):], len(distinct)


def counted_rank_biserial(levels: int) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """:func:`rank_biserial` of rows of :func:`value_codes` (below ``levels``), bit for bit, without
    sorting each row: U of x is the sum over x of the y codes below it plus half those equal to it."""

    def statistic(x_rows: np.ndarray, y_rows: np.ndarray) -> np.ndarray:
        lead = np.broadcast_shapes(np.shape(x_rows)[:-1], np.shape(y_rows)[:-1])
        x_counts, y_counts = (_counts_per_row(np.broadcast_to(rows, lead + np.shape(rows)[-1:]), levels)
                              for rows in (x_rows, y_rows))
        y_below_or_half = np.cumsum(y_counts, axis=-1) - y_counts / 2
        # Whole and half counts: every partial sum is exact, so U does not depend on the order of summing.
        u_x = np.einsum("...k,...k->...", x_counts, y_below_or_half)
        n1, n2 = np.shape(x_rows)[-1], np.shape(y_rows)[-1]
        return 2 * u_x / (n1 * n2) - 1

    return statistic


def _counts_per_row(codes: np.ndarray, levels: int) -> np.ndarray:
    """How often each of ``levels`` codes occurs in each row (last axis) of ``codes``."""
    flat = codes.reshape(-1, codes.shape[-1])
    offsets = np.arange(len(flat))[:, None] * levels
    counts = np.bincount((flat + offsets).ravel(), minlength=len(flat) * levels).astype(float)
    return counts.reshape(codes.shape[:-1] + (levels,))


@lru_cache(maxsize=64)
def exact_u_counts(n1: int, n2: int) -> tuple[int, ...]:
    """Null counts of U for tie-free samples: coefficients of the Gaussian binomial [n1+n2, n1]_q."""
    small, large = sorted((n1, n2))
    top = small * large
    counts = [1] + [0] * top
    for i in range(1, small + 1):
        step_up = large + i
        for k in range(top, step_up - 1, -1):  # multiply by (1 − q^(large+i))
            counts[k] -= counts[k - step_up]
        for k in range(i, top + 1):  # divide by (1 − q^i)
            counts[k] += counts[k - i]
    return tuple(counts)


def _exact_u_pvalue(u_max: float, n1: int, n2: int) -> float:
    counts = exact_u_counts(n1, n2)
    upper_tail = sum(counts[int(round(u_max)):])
    return min(1.0, 2 * upper_tail / sum(counts))


def mann_whitney(
    x, y, *, seed: int = 0, n_resamples: int = DEFAULT_RESAMPLES, labels: Sequence[str] = ("x", "y"),
) -> GroupComparison:
    """Two-sided Mann–Whitney U (statistic = U of x) with rank-biserial r and its bootstrap CI."""
    from scipy import stats as sps

    x, y = as_sample(x, labels[0]), as_sample(y, labels[1])
    n1, n2 = len(x), len(y)
    notes = small_group_warnings((n1, n2), labels, "the Mann–Whitney test")
    if n1 == 0 or n2 == 0:
        return GroupComparison("mann_whitney", math.nan, math.nan, math.nan, "rank_biserial_r",
                               (math.nan, math.nan), "bootstrap", (n1, n2), "undefined", tuple(notes))
    pooled = np.concatenate([x, y])
    ranks = sps.rankdata(pooled)
    u_x = float(ranks[:n1].sum() - n1 * (n1 + 1) / 2)
    u_max = max(u_x, n1 * n2 - u_x)
    _, tie_sizes = np.unique(pooled, return_counts=True)
    has_ties = bool(np.any(tie_sizes > 1))
    if not has_ties and n1 * n2 <= EXACT_MWU_LIMIT:
        method = "exact null distribution (no ties)"
        p_value = _exact_u_pvalue(u_max, n1, n2)
    else:
        method = "normal approximation with tie and continuity correction"
        p_value = _asymptotic_u_pvalue(u_max, n1, n2, tie_sizes)
        if len(tie_sizes) == 1:
            notes.append("all values are tied: the test has no information (p = 1)")
    r = 2 * u_x / (n1 * n2) - 1
    x_codes, y_codes, levels = value_codes(x, y)  # the same draws, counted instead of sorted row by row
    ci, used, ci_notes = bootstrap_interval(x_codes, y_codes, counted_rank_biserial(levels), seed=seed,
                                            n_resamples=n_resamples)
    return GroupComparison(
        test="mann_whitney",
        statistic=u_x,
        p_value=float(p_value),
        effect_size=float(r),
        effect_size_name="rank_biserial_r",
        ci95=ci,
        ci95_method=f"{used} bootstrap, {n_resamples} resamples, seed {seed}",
        n=(n1, n2),
        method=f"two-sided Mann–Whitney U, {method}",
        warnings=tuple(notes + ci_notes),
        details={"u_y": float(n1 * n2 - u_x), "ties": has_ties},
    )


def _asymptotic_u_pvalue(u_max: float, n1: int, n2: int, tie_sizes: np.ndarray) -> float:
    from scipy import stats as sps

    total = n1 + n2
    tie_term = float(np.sum(tie_sizes.astype(float) ** 3 - tie_sizes))
    variance = n1 * n2 / 12 * ((total + 1) - tie_term / (total * (total - 1)))
    with np.errstate(divide="ignore", invalid="ignore"):
        z = (u_max - n1 * n2 / 2 - 0.5) / math.sqrt(variance) if variance > 0 else -math.inf
    return min(1.0, float(2 * sps.norm.sf(z)))


def compare_groups(x, y, *, seed: int, labels: Sequence[str] = ("x", "y"),
                   n_resamples: int = DEFAULT_RESAMPLES) -> dict[str, GroupComparison]:
    """All three comparisons under their stable ``stats.json`` keys."""
    return {
        "welch_t": welch_t(x, y, labels=labels),
        "mann_whitney": mann_whitney(x, y, seed=seed, n_resamples=n_resamples, labels=labels),
        "bootstrap_diff": bootstrap_diff(x, y, seed=seed, n_resamples=n_resamples, labels=labels),
    }


# --------------------------------------------------------------------------- internal consistency
@dataclass(frozen=True)
class CronbachAlpha:
    """Cronbach's alpha of a scale with its 95 % Feldt interval; NaN (with a warning) where undefined."""

    alpha: float
    ci95: tuple[float, float]
    n: int  # respondents who answered every item
    n_items: int
    warnings: tuple[str, ...] = ()


ALPHA_CI_METHOD = "Feldt (1965) F interval"


def cronbach_alpha(answers) -> CronbachAlpha:
    """α = k/(k−1)·(1 − Σ item variances / variance of the sum) over a respondents × items table.

    Sample variances (n − 1); the ratio is the same with n. Rows must be complete: the caller
    decides what to do with missing answers. The CI is Feldt's: 1 − (1 − α)·F quantiles with
    (n − 1, (n − 1)(k − 1)) df, the interval pingouin and R's psych report.
    """
    table = np.asarray(answers, dtype=float)
    if table.ndim != 2:
        raise ValueError("Cronbach's alpha needs a respondents × items table")
    if np.isnan(table).any():
        raise ValueError("the table contains missing answers (NaN); keep complete rows only")
    n, k = table.shape
    undefined = _alpha_undefined_reason(n, k, table)
    if undefined:
        return CronbachAlpha(math.nan, (math.nan, math.nan), n, k, (undefined,))
    item_variances = sum(_sum_of_squares(table[:, j]) for j in range(k)) / (n - 1)
    total_variance = _sum_of_squares(table.sum(axis=1)) / (n - 1)
    alpha = k / (k - 1) * (1 - item_variances / total_variance)
    return CronbachAlpha(alpha, _feldt_interval(alpha, n, k), n, k, tuple(_alpha_warnings(alpha, n)))


def _alpha_undefined_reason(n: int, k: int, table: np.ndarray) -> str | None:
    if k < 2:
        return f"Cronbach's alpha is undefined for {k} item(s) (needs at least 2)"
    if n < 2:
        return f"Cronbach's alpha is undefined with {n} respondent(s) (needs at least 2)"
    if _sum_of_squares(table.sum(axis=1)) == 0:
        return "Cronbach's alpha is undefined: every respondent has the same total score (variance 0)"
    return None


def _feldt_interval(alpha: float, n: int, k: int) -> tuple[float, float]:
    from scipy import stats as sps

    df_between, df_within = n - 1, (n - 1) * (k - 1)
    return (1 - (1 - alpha) * float(sps.f.ppf(0.975, df_between, df_within)),
            1 - (1 - alpha) * float(sps.f.ppf(0.025, df_between, df_within)))


def _alpha_warnings(alpha: float, n: int) -> list[str]:
    notes = []
    if n < SMALL_GROUP:
        notes.append(f"alpha from only {n} respondents is imprecise (fewer than {SMALL_GROUP})")
    if alpha < 0:
        # Negative alpha means the items covary negatively on average: a scoring problem, not low reliability.
        notes.append("alpha is negative: the items covary negatively on average (is an item scored the other way?)")
    return notes


# --------------------------------------------------------------------------- families of tests
def holm_rows(p_values) -> np.ndarray:
    """Holm (1979) step-down adjusted p values, each row one family (vectorised form).

    Sorted ascending, p_(i) is multiplied by (m − i + 1) and the running maximum taken, capped at
    1; NaN p values are not in their row's family (m counts the others) and stay NaN."""
    p = np.atleast_2d(np.asarray(p_values, dtype=float))
    order = np.argsort(np.where(np.isnan(p), np.inf, p), axis=1, kind="stable")
    ranked = np.take_along_axis(p, order, axis=1)
    m = (~np.isnan(p)).sum(axis=1, keepdims=True)
    scaled = np.minimum(1.0, ranked * (m - np.arange(p.shape[1])[None, :]))
    running = np.fmax.accumulate(scaled, axis=1)
    adjusted = np.empty_like(p)
    np.put_along_axis(adjusted, order, np.where(np.isnan(ranked), np.nan, running), axis=1)
    return adjusted


def holm(p_values) -> np.ndarray:
    """Holm-adjusted p values of one family (scalar form of :func:`holm_rows`)."""
    return holm_rows(np.asarray(p_values, dtype=float)[None, :])[0]


# --------------------------------------------------------------------------- small samples
EXACT_PERMUTATION_LIMIT = 200_000  # splits C(n1 + n2, n1) up to which the permutation test is exact
PERMUTATION_METHOD = "difference in means; two-sided: share of splits with |difference| ≥ observed"


def smallest_rank_p(n1: int, n2: int) -> float:
    """The smallest two-sided p a rank test (exact Mann–Whitney) can give for groups of n1 and n2
    values: the most extreme of the C(n1 + n2, n1) orderings, counted in both tails (2 / C)."""
    if n1 < 1 or n2 < 1:
        return 1.0
    return min(1.0, 2.0 / math.comb(n1 + n2, n1))


def cannot_reach_statement(n1: int, n2: int, labels: Sequence[str] = ("x", "y"), alpha: float = 0.05) -> str | None:
    """A plain sentence when no rank test can give p < alpha at these group sizes, else None."""
    if smallest_rank_p(n1, n2) < alpha:
        return None
    return (f"With {n1} {labels[0]} vs {n2} {labels[1]}, no rank test can give p < {alpha:g}: the smallest "
            f"possible two-sided p is {smallest_rank_p(n1, n2):.3g} (2 of the {math.comb(n1 + n2, n1)} ways "
            "to split the values). A non-significant result at this size says nothing about the effect.")


@lru_cache(maxsize=64)
def _splits(n1: int, n2: int) -> np.ndarray:
    """Every way to choose the first group's n1 positions out of n1 + n2, as a 0/1 matrix."""
    from itertools import combinations

    chosen = np.array(list(combinations(range(n1 + n2), n1)), dtype=np.intp).reshape(-1, n1)
    mask = np.zeros((len(chosen), n1 + n2))
    np.put_along_axis(mask, chosen, 1.0, axis=1)
    return mask


def _split_differences(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(R, splits) mean differences of every split of each row's pooled values."""
    n1, n2 = x.shape[1], y.shape[1]
    if math.comb(n1 + n2, n1) > EXACT_PERMUTATION_LIMIT:
        raise ValueError(f"C({n1 + n2}, {n1}) splits exceed the exact limit {EXACT_PERMUTATION_LIMIT}")
    pooled = np.concatenate([x, y], axis=1)
    first = pooled @ _splits(n1, n2).T  # the first group's sum under each split
    return first / n1 - (pooled.sum(axis=1, keepdims=True) - first) / n2


def _tolerance(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 1e-12 * np.maximum(1.0, np.abs(np.concatenate([x, y], axis=1)).max(axis=1, keepdims=True))


def exact_permutation_pvalues(x_rows, y_rows) -> np.ndarray:
    """Exact two-sided permutation p of the mean difference for each row (vectorised form).

    ``x_rows`` (R, n1) and ``y_rows`` (R, n2): R pairs of groups of the same sizes. Every split of
    the pooled values is enumerated, so C(n1 + n2, n1) must not exceed EXACT_PERMUTATION_LIMIT."""
    x, y = np.atleast_2d(np.asarray(x_rows, float)), np.atleast_2d(np.asarray(y_rows, float))
    observed = x.mean(axis=1, keepdims=True) - y.mean(axis=1, keepdims=True)
    return (np.abs(_split_differences(x, y)) >= np.abs(observed) - _tolerance(x, y)).mean(axis=1)


def smallest_permutation_p(x, y) -> float:
    """The smallest p the exact permutation test could give with these values (the share of
    splits as extreme as the most extreme one), whatever the observed split."""
    x, y = np.atleast_2d(np.asarray(x, float)), np.atleast_2d(np.asarray(y, float))
    spread = np.abs(_split_differences(x, y))
    return float((spread >= spread.max(axis=1, keepdims=True) - _tolerance(x, y)).mean())


def permutation_test(x, y, *, seed: int = 0, n_resamples: int = DEFAULT_RESAMPLES,
                     labels: Sequence[str] = ("x", "y")) -> GroupComparison:
    """Permutation test of the difference in means: exact over every split when there are at most
    EXACT_PERMUTATION_LIMIT, else ``n_resamples`` seeded random splits, p = (1 + count)/(1 + B)."""
    x, y = as_sample(x, labels[0]), as_sample(y, labels[1])
    n1, n2 = len(x), len(y)
    warnings = small_group_warnings((n1, n2), labels, "the permutation test")
    difference = float(x.mean() - y.mean()) if n1 and n2 else math.nan
    exact = bool(n1 and n2) and math.comb(n1 + n2, n1) <= EXACT_PERMUTATION_LIMIT
    smallest = smallest_permutation_p(x, y) if exact else math.nan
    if not (n1 and n2):
        p, method = math.nan, "undefined: an empty group"
    elif exact:
        p, method = float(exact_permutation_pvalues(x, y)[0]), f"exact over all {math.comb(n1 + n2, n1)} splits"
        if smallest >= 0.05:
            warnings.append(f"With {n1} vs {n2} values this exact test cannot give p < 0.05: its smallest "
                            f"possible p is {smallest:.3g}, whatever the data.")
    else:
        p, method = _random_permutation_p(x, y, seed, n_resamples), f"{n_resamples} random splits (seed {seed})"
    return GroupComparison(
        test="permutation", statistic=difference, p_value=p, effect_size=difference,
        effect_size_name="mean_difference", ci95=(math.nan, math.nan), ci95_method="none (a test, not an interval)",
        n=(n1, n2), method=f"{PERMUTATION_METHOD}; {method}", warnings=tuple(warnings),
        details={"exact": exact, "smallest_possible_p": smallest},
    )


def _random_permutation_p(x: np.ndarray, y: np.ndarray, seed: int, n_resamples: int) -> float:
    rng = np.random.default_rng(seed)
    pooled, n1 = np.concatenate([x, y]), len(x)
    observed = abs(x.mean() - y.mean())
    tolerance = 1e-12 * max(1.0, float(np.abs(pooled).max()))
    count = 0
    for start in range(0, n_resamples, _chunk_rows(len(pooled))):
        rows = min(_chunk_rows(len(pooled)), n_resamples - start)
        shuffled = rng.permuted(np.broadcast_to(pooled, (rows, len(pooled))), axis=1)
        count += int((np.abs(shuffled[:, :n1].mean(axis=1) - shuffled[:, n1:].mean(axis=1))
                      >= observed - tolerance).sum())
    return (1 + count) / (1 + n_resamples)


# --------------------------------------------------------------------------- factorial designs
@dataclass(frozen=True)
class ModelTerm:
    """One fixed effect of a model: its estimate, 95 % interval and p or probability of direction."""

    term: str
    estimate: float
    ci95: tuple[float, float]
    p: float | None = None
    prob_direction: float | None = None
    statistic: float | None = None
    df: tuple[float, float] | None = None


@dataclass(frozen=True)
class MixedLogit:
    formula: str
    terms: tuple[ModelTerm, ...]
    random_sd: Mapping[str, float]
    n_trials: int
    n_participants: int
    method: str
    warnings: tuple[str, ...] = ()


MIXED_LOGIT_METHOD = (
    "statsmodels BinomialBayesMixedGLM, variational Bayes (fit_vb); priors: fixed effects N(0, 2²) on the "
    "log-odds scale, log random-effect SDs N(0, 1); random intercept and iteration slope per participant as "
    "independent variance components; optimiser BFGS (beyond 50 participants with an O(n²) inverse-Hessian "
    "update), or L-BFGS-B beyond 500 participants; 95 % interval = posterior mean ± 1.96 posterior SD; "
    "prob_direction = posterior probability that the effect has the sign of its mean"
)


def mixed_logit_formula(factors: Sequence[str]) -> str:
    """``rewarded ~ A * B * iteration + (1 + iteration || participant)`` for the given factors."""
    return f"rewarded ~ {' * '.join([*factors, 'iteration'])} + (1 + iteration || participant)"


def mixed_logit(trials, factors: Sequence[str], seed: int = 0, bfgs_limit: int = 500,
                dense_bfgs_limit: int = 50, progress: Callable[[str], None] | None = None) -> MixedLogit:
    """Trial-level mixed-effects logistic regression of ``rewarded`` (0/1) on the ``factors``
    (columns already coded −½/+½), their product with ``iteration`` (centred, per 10 trials), and
    a random intercept and iteration slope per ``participant``. ``seed`` draws the optimiser's
    starting SDs; rows are sorted first, so the result does not depend on their order. The
    variational optimiser is BFGS: SciPy's up to ``dense_bfgs_limit`` participants, beyond that
    the same BFGS with an O(n²) update (:mod:`babblelab.stats.optimise`), and beyond
    ``bfgs_limit`` participants L-BFGS-B. Past ``dense_bfgs_limit``, ``progress`` hears after each
    evaluation of the objective how many there have been ("evaluation 312")."""
    from scipy import stats as sps
    from statsmodels.genmod.bayes_mixed_glm import BinomialBayesMixedGLM

    order = ["participant", *(["session"] if "session" in trials.columns else []), "iteration"]
    table = trials.sort_values(order, kind="stable")[["rewarded", "participant", "iteration", *factors]]
    table = table.reset_index(drop=True)
    table["iteration"] = (table["iteration"] - table["iteration"].mean()) / 10.0
    fixed = "rewarded ~ " + " * ".join([*factors, "iteration"])
    random = {"participant": "0 + C(participant)", "iteration | participant": "0 + C(participant):iteration"}
    warnings = []
    participants = int(table["participant"].nunique())
    if participants < 2 * (2 ** len(factors)):
        warnings.append(f"only {participants} participants: the random effects and intervals are unreliable")
    method = _variational_optimiser(participants, dense_bfgs_limit, bfgs_limit)
    # Small studies keep statsmodels' own gradient, so their fit is exactly what it always was.
    from babblelab.stats.optimise import summed_gradient_glm

    model_class = BinomialBayesMixedGLM if method == "BFGS" else summed_gradient_glm()
    model = model_class(*_fixed_design(fixed, table), _participant_design(table), np.repeat([0, 1], participants),
                        vcp_p=1, fe_p=2, vcp_names=list(random))
    if progress is not None and method != "BFGS":
        model.after_evaluation = lambda count: progress(f"evaluation {count:,}")
    with np.errstate(all="ignore"), _one_blas_thread_unless(method == "BFGS"):
        fit = model.fit_vb(fit_method=method, rng=np.random.default_rng(seed))
    terms = []
    for name, mean, sd in zip(model.exog_names, fit.fe_mean, fit.fe_sd):
        if name == "Intercept":
            continue
        probability = float(sps.norm.cdf(abs(mean) / sd)) if sd > 0 else math.nan
        terms.append(ModelTerm(name, float(mean), (float(mean - _Z975 * sd), float(mean + _Z975 * sd)),
                               prob_direction=probability))
    return MixedLogit(mixed_logit_formula(factors), tuple(terms),
                      {name: float(np.exp(v)) for name, v in zip(random, fit.vcp_mean)},
                      len(table), participants, MIXED_LOGIT_METHOD, tuple(warnings))


def _one_blas_thread_unless(keep_threads: bool) -> AbstractContextManager:
    """One BLAS thread for the large-study optimisers: their vector steps are too short for threads
    to pay, and on a busy machine waiting threads spin (L-BFGS-B took 40x the CPU with two). SciPy's
    own BFGS keeps the caller's threads, so small studies give exactly what they gave before."""
    if keep_threads:
        return nullcontext()
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def _variational_optimiser(participants: int, dense_bfgs_limit: int, bfgs_limit: int):
    """SciPy's BFGS where its O(n³) inverse-Hessian update is quick; the same BFGS updated in O(n²)
    for a few hundred participants (minutes otherwise); limited-memory BFGS beyond, where even one
    dense inverse Hessian of four variational parameters per participant is gigabytes."""
    if participants <= dense_bfgs_limit:
        return "BFGS"
    if participants <= bfgs_limit:
        from babblelab.stats.optimise import bfgs as bfgs_rank_two

        return bfgs_rank_two
    return "L-BFGS-B"


def _fixed_design(formula: str, table):
    import patsy

    outcome, design = patsy.dmatrices(formula, table, return_type="dataframe")
    return outcome.iloc[:, 0].to_numpy(), design


def _participant_design(table):
    """A sparse intercept and iteration-slope column per participant (sorted levels, as
    ``C(participant)`` orders them): statsmodels' formula route builds these dense, which for a
    few thousand participants is gigabytes."""
    import pandas as pd
    from scipy import sparse

    codes, levels = pd.factorize(table["participant"], sort=True)
    rows = np.arange(len(table))
    shape = (len(table), len(levels))
    intercepts = sparse.csr_array((np.ones(len(table)), (rows, codes)), shape=shape)
    slopes = sparse.csr_array((table["iteration"].to_numpy(dtype=float), (rows, codes)), shape=shape)
    return sparse.hstack([intercepts, slopes], format="csr")


TWO_WAY_METHOD = "OLS with sum-to-zero (effect) coding, Type III F tests (statsmodels anova_lm)"


def two_way_anova(table, outcome: str, a: str = "feedback", b: str = "policy") -> tuple[list[ModelTerm], list[str]]:
    """Two-way ANOVA with interaction of one value per unit (participant), ``a`` and ``b`` coded
    −½/+½: F tests of ``a``, ``b`` and ``a:b``. ``estimate`` is the effect-coded contrast (mean difference between levels,
    averaged over the other factor; for ``a:b`` the difference of differences) with its t interval."""
    import statsmodels.formula.api as smf
    from statsmodels.stats.anova import anova_lm

    data = table[[outcome, a, b]].dropna().rename(columns={outcome: "y", a: "A", b: "B"})
    cells = data.groupby(["A", "B"]).size()
    if len(cells) < 4 or len(data) <= 4:
        return [], [f"{outcome}: the two-way analysis needs all four cells and more than four values "
                    f"(it has {len(cells)} cells, {len(data)} values)"]
    fit = smf.ols("y ~ A * B", data).fit()
    anova = anova_lm(fit, typ=3)
    terms = []
    for label, row in (("A", a), ("B", b), ("A:B", f"{a}:{b}")):
        estimate = float(fit.params[label])
        low, high = fit.conf_int().loc[label]
        terms.append(ModelTerm(row, estimate, (float(low), float(high)), p=float(anova.loc[label, "PR(>F)"]),
                               statistic=float(anova.loc[label, "F"]),
                               df=(float(anova.loc[label, "df"]), float(anova.loc["Residual", "df"]))))
    warnings = []
    if cells.min() < SMALL_GROUP:
        warnings.append(f"{outcome}: the smallest cell has {int(cells.min())} values: the two-way analysis is "
                        f"unreliable with fewer than {SMALL_GROUP} per cell")
    return terms, warnings
