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
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType

import numpy as np
from scipy import optimize, special
from scipy import stats as sps

SMALL_GROUP = 10
"""Groups smaller than this get a warning: tests and intervals are unreliable with so few values."""

DEFAULT_RESAMPLES = 9999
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
    """P(T ≤ t_obs); SciPy's nct.cdf can return NaN far in a tail, where the value is 1 or 0."""
    value = float(sps.nct.cdf(t_obs, df, ncp))
    if not math.isfinite(value):
        value = 1.0 - float(sps.nct.sf(t_obs, df, ncp))
    if not math.isfinite(value):
        value = 1.0 if ncp < t_obs else 0.0
    return value


def _noncentrality_bound(t_obs: float, df: float, target: float) -> float:
    """The ncp with P(T ≤ t_obs | df, ncp) = target; the cdf falls as ncp grows.

    The search starts from the normal approximation's spread, so the solver stays away from the
    far tails where the noncentral t is hard to evaluate."""

    def excess(ncp: float) -> float:
        return _noncentral_cdf(t_obs, df, ncp) - target

    spread = 4 * math.sqrt(1 + t_obs**2 / (2 * df)) + 1
    low, high = t_obs - spread, t_obs + spread
    while excess(low) < 0:
        low -= spread
    while excess(high) > 0:
        high += spread
    return float(optimize.brentq(excess, low, high, xtol=1e-13, rtol=4 * np.finfo(float).eps, maxiter=500))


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
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    lead = np.broadcast_shapes(x.shape[:-1], y.shape[:-1])
    n1, n2 = x.shape[-1], y.shape[-1]
    pooled = np.concatenate([np.broadcast_to(x, lead + (n1,)), np.broadcast_to(y, lead + (n2,))], axis=-1)
    u_x = sps.rankdata(pooled, axis=-1)[..., :n1].sum(axis=-1) - n1 * (n1 + 1) / 2
    return 2 * u_x / (n1 * n2) - 1


@lru_cache(maxsize=64)
def _exact_u_counts(n1: int, n2: int) -> tuple[int, ...]:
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
    counts = _exact_u_counts(n1, n2)
    upper_tail = sum(counts[int(round(u_max)):])
    return min(1.0, 2 * upper_tail / sum(counts))


def mann_whitney(
    x, y, *, seed: int = 0, n_resamples: int = DEFAULT_RESAMPLES, labels: Sequence[str] = ("x", "y"),
) -> GroupComparison:
    """Two-sided Mann–Whitney U (statistic = U of x) with rank-biserial r and its bootstrap CI."""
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
    ci, used, ci_notes = bootstrap_interval(x, y, rank_biserial, seed=seed, n_resamples=n_resamples)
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
