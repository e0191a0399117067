"""The numbers of the report: one plain dict (the future stats.json) computed from a study.

The figures, the CSV tables and the HTML page are all drawn from this dict, so they cannot
disagree. The keys are stable and documented in docs/analysis.md. Optional sections add their own
block after the core ones (``sections``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, nullcontext
from dataclasses import asdict
from typing import Any

import numpy as np
import pandas as pd

from babblelab.analysis import factorial
from babblelab.session.metrics import OUTCOMES
from babblelab.stats.scalar import GroupComparison, compare_groups, holm, permutation_test
from babblelab.stats.survival import KaplanMeier, LogRank, kaplan_meier, logrank
from babblelab.study.config import LIKERT_LABELS
from babblelab.tables import metrics
from babblelab.tables.load import LIKERT_ITEMS, SAM_DIMENSIONS, StudyData

SCHEMA = "babblelab.analysis/1"
TESTS = ("welch_t", "mann_whitney", "bootstrap_diff", "permutation")
DOT, NONDOT, COMMON = metrics.FEEDBACK_GROUPS
MAIN_CONTRAST = (DOT, NONDOT)


Stage = Callable[[str], AbstractContextManager]
"""``stage(what)`` wraps a step that can take a while, e.g. to show it on a terminal with its time."""


def silent(what: str) -> AbstractContextManager:
    """The stage of a caller who shows no progress."""
    return nullcontext()


def core_numbers(data: StudyData, *, seed: int, n_resamples: int, include_pilot: bool, warnings: list[str],
                 stage: Stage = silent) -> dict:
    """Every block of stats.json that each study has (the optional sections add theirs after)."""
    sessions = data.sessions
    with stage(f"fitting the trial-level model ({factorial.participant_ids(sessions).nunique():,} participants)") as show:
        model = factorial.factorial_model(data.trials, sessions, seed, progress=show)
    with stage("tests, intervals and curves"):
        return _blocks_around(data, model, seed, n_resamples, include_pilot, warnings)


def _blocks_around(data: StudyData, model: dict, seed: int, n_resamples: int, include_pilot: bool,
                   warnings: list[str]) -> dict:
    """The core blocks, with the trial-level ``model`` fitted before (the longest step on large studies)."""
    sessions = data.sessions
    people, people_notes = factorial.per_participant(sessions, OUTCOMES)
    firsts, first_notes = factorial.first_sessions(sessions)
    result = {
        "schema": SCHEMA,
        "study": data.study,
        "source": data.source,
        "simulated": data.simulated,
        "perception": sorted(set(sessions["perception"])),
        "mixed_simulated_and_real": bool(sessions["simulated"].any() and not sessions["simulated"].all()),
        "include_pilot": include_pilot,
        "seed": seed,
        "bootstrap_resamples": n_resamples,
        "sessions": _session_counts(sessions),
        "participants": _participant_counts(sessions, people),
        "outcomes": compare_outcomes(people, seed, n_resamples, warnings),
        "convergence": convergence(firsts, warnings, data.window, data.criterion),
        "factorial": model,
        "fig3": metrics.condition_mar_curves(data.trials, sessions, data.window),
        "fig4": _fig4(data),
        "table1": _table1(data),
        "notes": (list(data.notes) + _unused_feedback_notes(sessions) + _running_notes(sessions) + people_notes
                  + first_notes),
    }
    two_way = factorial.two_way(people, OUTCOMES)
    if two_way:
        result["two_way"] = two_way
    result["outcome_family"] = factorial.holm_family(result, OUTCOMES)
    n_first, n_second = (int((people["feedback"] == g).sum()) for g in MAIN_CONTRAST)
    small = factorial.small_sample(n_first, n_second)
    if small:
        result["small_sample"] = small
    control = common_outcome(people, firsts, seed, n_resamples, warnings, (data.window, data.criterion))
    if control:
        result["common_outcome"] = control
    policies = sorted(set(sessions["policy"]))
    if len(policies) > 1:
        result["by_policy"] = {
            policy: _policy_block(sessions[sessions["policy"] == policy], people[people["policy"] == policy],
                                  firsts[firsts["policy"] == policy], seed, n_resamples, warnings, policy,
                                  (data.window, data.criterion))
            for policy in policies
        }
    return result


def _session_counts(sessions: pd.DataFrame) -> dict:
    return {
        "total": len(sessions),
        "by_condition": {c: int((sessions["condition"] == c).sum()) for c in metrics.condition_order(sessions)},
        "by_feedback": {g: int((sessions["feedback"] == g).sum()) for g in metrics.feedback_groups(sessions)},
        "policies": sorted(set(sessions["policy"])),
        "pilot": int(sessions["pilot"].sum()),
        "censored": int((~sessions["converged"]).sum()),
    }


def _participant_counts(sessions: pd.DataFrame, people: pd.DataFrame) -> dict:
    ids = factorial.participant_ids(sessions)
    per_person = ids.value_counts()
    return {"total": int(ids.nunique()), "with_several_sessions": int((per_person > 1).sum()),
            "units_in_tests": len(people)}


def _unused_feedback_notes(sessions: pd.DataFrame) -> list[str]:
    other = sessions[~sessions["feedback"].isin(metrics.FEEDBACK_GROUPS)]
    if other.empty:
        return []
    values = ", ".join(sorted(repr(v) for v in set(other["feedback"])))
    return [f"{len(other)} session(s) with feedback {values} are described but not in the feedback tests"]


def _running_notes(sessions: pd.DataFrame) -> list[str]:
    running = int((sessions["end_reason"] == "running").sum()) if "end_reason" in sessions.columns else 0
    if not running:
        return []
    return [f"{running} session(s) are still running: they are censored at their current iteration"]


def _policy_block(sessions, people, firsts, seed, n_resamples, warnings, policy, end) -> dict:
    scoped: list[str] = []
    block = {
        "sessions": _session_counts(sessions),
        "outcomes": compare_outcomes(people, seed, n_resamples, scoped),
        "convergence": convergence(firsts, scoped, *end),
    }
    n_first, n_second = (int((people["feedback"] == g).sum()) for g in MAIN_CONTRAST)
    small = factorial.small_sample(n_first, n_second)
    if small:
        block["small_sample"] = small
    control = common_outcome(people, firsts, seed, n_resamples, scoped, end)
    if control:
        block["common_outcome"] = control
    warnings.extend(f"policy {policy}: {note}" for note in scoped)
    return block


def compare_outcomes(sessions: pd.DataFrame, seed: int, n_resamples: int, warnings: list[str]) -> dict:
    """DOT vs non-DOT on each per-session outcome, every test (keys: OUTCOMES × TESTS)."""
    return compare_by_feedback(sessions, {outcome: outcome for outcome in OUTCOMES}, seed, n_resamples, warnings)


def compare_by_feedback(table: pd.DataFrame, columns: dict[str, str], seed: int, n_resamples: int,
                        warnings: list[str], pair: tuple[str, str] = MAIN_CONTRAST) -> dict:
    """One feedback group against another (``pair``, DOT vs non-DOT unless told) on each column of a
    one-row-per-unit table, every test: {key: {descriptives, TESTS…}} for ``columns`` = {key: column}."""
    block = {}
    first, second = pair
    for key, name in columns.items():
        groups = {}
        for group in pair:
            column = table.loc[table["feedback"] == group, name]
            if column.isna().any():
                warnings.append(f"{name}: {int(column.isna().sum())} {group} session(s) have no value and are left out")
            groups[group] = column.dropna().to_numpy(float)
        tests = compare_groups(groups[first], groups[second], seed=seed, labels=pair, n_resamples=n_resamples)
        tests["permutation"] = permutation_test(groups[first], groups[second], seed=seed, n_resamples=n_resamples,
                                                labels=pair)
        block[key] = {
            "descriptives": {g: asdict(metrics.summarise(v)) for g, v in groups.items()},
            **{test_name: _comparison(test, pair) for test_name, test in tests.items()},
        }
    return block


def contrast_name(pair: tuple[str, str]) -> str:
    return f"{pair[0]}_vs_{pair[1]}"


def common_outcome(people: pd.DataFrame, firsts: pd.DataFrame, seed: int, n_resamples: int,
                   warnings: list[str], end: tuple[int, float]) -> dict | None:
    """DOT vs common outcome and non-DOT vs common outcome, when the study has the control: the
    outcome tests (Holm-corrected over both contrasts and every outcome), the log-rank test and the
    small-sample statement of each contrast; None without common-outcome sessions."""
    if not (people["feedback"] == COMMON).any():
        return None
    times, events = metrics.convergence_durations(firsts)
    feedback = firsts["feedback"].to_numpy()
    contrasts = {}
    for pair in metrics.CONTROL_CONTRASTS:
        block: dict[str, Any] = {
            "groups": list(pair),
            "outcomes": compare_by_feedback(people, {o: o for o in OUTCOMES}, seed, n_resamples, warnings, pair),
            "logrank": _logrank_between(times, events, feedback, pair),
        }
        n_first, n_second = (int((people["feedback"] == g).sum()) for g in pair)
        small = factorial.small_sample(n_first, n_second, pair=pair)
        if small:
            block["small_sample"] = small
        contrasts[contrast_name(pair)] = block
    family = [block["outcomes"][o]["welch_t"] for block in contrasts.values() for o in OUTCOMES]
    raw = np.array([math.nan if t["p_value"] is None else t["p_value"] for t in family], dtype=float)
    for test, adjusted in zip(family, holm(raw)):
        test["p_holm"] = None if math.isnan(adjusted) else float(adjusted)
    return {"window": end[0], "level": end[1], "contrasts": contrasts,
            "holm": "Holm (1979) over the Welch t tests of both contrasts and every outcome (p_holm beside p)"}


def _comparison(test: GroupComparison, pair: tuple[str, str] = MAIN_CONTRAST) -> dict:
    return {
        "statistic": test.statistic,
        "p_value": test.p_value,
        "effect_size": test.effect_size,
        "effect_size_name": test.effect_size_name,
        "ci95": list(test.ci95),
        "ci95_method": test.ci95_method,
        "n": {pair[0]: test.n[0], pair[1]: test.n[1]},
        "method": test.method,
        "warnings": list(test.warnings),
        "details": dict(test.details),
    }


def convergence(sessions: pd.DataFrame, warnings: list[str], window: int = metrics.MAR_WINDOW,
                criterion: float = metrics.CONVERGENCE_LEVEL) -> dict:
    """KM per condition and per feedback group, and the DOT vs non-DOT log-rank test."""
    times, events = metrics.convergence_durations(sessions)

    def curve_of(mask: np.ndarray, name: str) -> dict:
        km = kaplan_meier(times[mask], events[mask], name=name)
        warnings.extend(km.warnings)
        return _km_dict(km)

    conditions = sessions["condition"].to_numpy()
    feedback = sessions["feedback"].to_numpy()
    return {
        "level": criterion,
        "window": window,
        "by_condition": {c: curve_of(conditions == c, c) for c in metrics.condition_order(sessions)},
        "by_feedback": {g: curve_of(feedback == g, g) for g in metrics.feedback_groups(sessions)},
        "logrank": _logrank_between(times, events, feedback, MAIN_CONTRAST),
    }


def _logrank_between(times: np.ndarray, events: np.ndarray, feedback: np.ndarray, pair: tuple[str, str]) -> dict:
    first, second = (feedback == g for g in pair)
    return _logrank_dict(logrank(times[first], events[first], times[second], events[second], names=pair), pair)


def _km_dict(km: KaplanMeier) -> dict:
    return {
        "n": km.n,
        "n_events": km.n_events,
        "n_censored": km.n - km.n_events,
        "median": km.median,
        "median_reached": math.isfinite(km.median),
        "median_ci95": list(km.median_ci95),
        "ci_method": "log(-log) pointwise bands (Greenwood), inverted at S = 0.5 (Brookmeyer-Crowley)",
        "warnings": list(km.warnings),
        "curve": {
            "time": list(km.time), "survival": list(km.survival), "ci_lower": list(km.ci_lower),
            "ci_upper": list(km.ci_upper), "at_risk": list(km.at_risk), "events": list(km.events),
            "censored": list(km.censored),
        },
    }


def _logrank_dict(test: LogRank, pair: tuple[str, str]) -> dict:
    return {
        "statistic": test.statistic,
        "df": 1,
        "p_value": test.p_value,
        "observed": dict(zip(pair, test.observed)),
        "expected": dict(zip(pair, test.expected)),
        "n": dict(zip(pair, test.n)),
        "warnings": list(test.warnings),
    }


def with_se(groups: dict[str, dict[str, metrics.Summary]]) -> dict:
    """{group: {key: {n, mean, sd, se}}} from grouped summaries."""
    return {g: {key: {**asdict(s), "se": s.se} for key, s in summaries.items()} for g, summaries in groups.items()}


def _fig4(data: StudyData) -> dict:
    return {
        "dimensions": list(SAM_DIMENSIONS),
        "groups": with_se(metrics.sam_summary(data.questionnaires, data.sessions)),
    }


def _table1(data: StudyData) -> dict:
    table = metrics.likert_table(data.questionnaires, data.sessions)
    return {
        "items": list(LIKERT_ITEMS),
        "questions": dict(LIKERT_LABELS),
        "groups": {g: {item: asdict(s) for item, s in items.items()} for g, items in table.items()},
    }


def plain(value: Any) -> Any:
    """JSON-ready copy: NaN and ±inf become null (docs/analysis.md says why), numpy → Python."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def scopes(result: dict) -> Iterator[tuple[str, dict]]:
    """(scope, block) of the whole study, then of each policy."""
    yield "all", result
    for policy, block in result.get("by_policy", {}).items():
        yield f"policy={policy}", block


def _contrasts(block: dict) -> Iterator[tuple[str, dict]]:
    """(contrast, its outcome tests) of a scope: DOT vs non-DOT, then those with the common-outcome control."""
    yield contrast_name(MAIN_CONTRAST), block["outcomes"]
    for contrast, control in block.get("common_outcome", {}).get("contrasts", {}).items():
        yield contrast, control["outcomes"]


def comparisons(result: dict) -> Iterator[tuple[str, str, str, str, dict]]:
    """(scope, contrast, outcome, test name, test) of every between-feedback test in the result:
    the outcomes of each scope and contrast, then the Godspeed series scores (outcome ``godspeed_<series>``)."""
    for scope, block in scopes(result):
        for contrast, outcomes in _contrasts(block):
            for outcome in OUTCOMES:
                for name in TESTS:
                    yield scope, contrast, outcome, name, outcomes[outcome][name]
    godspeed_block = result.get("godspeed", {})
    by_contrast = {contrast_name(MAIN_CONTRAST): godspeed_block.get("between_conditions", {}),
                   **godspeed_block.get("versus_common", {})}
    for contrast, series_tests in by_contrast.items():
        for series, tests in series_tests.items():
            for name in TESTS:
                yield "all", contrast, metrics.GODSPEED_SCORES[series], name, tests[name]


def logranks(result: dict) -> Iterator[tuple[str, str, dict]]:
    """(scope, contrast, log-rank test) of every scope: DOT vs non-DOT, then those with the control."""
    for scope, block in scopes(result):
        yield scope, contrast_name(MAIN_CONTRAST), block["convergence"]["logrank"]
        for contrast, control in block.get("common_outcome", {}).get("contrasts", {}).items():
            yield scope, contrast, control["logrank"]
