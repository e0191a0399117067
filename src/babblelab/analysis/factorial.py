"""The factorial design in the report: DOT/non-DOT × policy, analysed per participant.

- Trial level: a mixed-effects logistic model of ``rewarded`` (stats.mixed_logit) with a random
  intercept and iteration slope per participant, so several sessions of one person are one person.
- Participant level: each participant's outcome is the mean over their sessions
  (:func:`per_participant`); with two policies, a two-way ANOVA with the interaction.
- The family of outcome tests gets a Holm correction; small groups get exact permutation tests
  and a plain statement of what the sample can and cannot show.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np
import pandas as pd

from babblelab.stats import scalar as stats
from babblelab.tables.metrics import COMMON, DOT, FEEDBACK_LABELS, NONDOT

FEEDBACK_CODES = {DOT: 0.5, NONDOT: -0.5}
"""The feedback factor of the models is DOT against non-DOT; the common-outcome control is compared
with each of them separately (the report's ``common_outcome``)."""
EXPLORING = "epsilon_greedy"  # coded +½ against greedy: the effect of exploration


def participant_ids(sessions: pd.DataFrame) -> pd.Series:
    """The participant of each session; a session without one stands for itself."""
    ids = sessions["participant"].astype(str).str.strip()
    return ids.where(ids != "", "session:" + sessions["session"].astype(str))


def per_participant(sessions: pd.DataFrame, outcomes) -> tuple[pd.DataFrame, list[str]]:
    """One row per participant and cell (condition): the mean of each outcome over their sessions.

    Why: sessions of one person are not independent, so a person counts once in a test."""
    table = sessions.assign(participant=participant_ids(sessions))
    keys = ["participant", "condition", "feedback", "policy"]
    counts = table.groupby(keys, sort=False).size()
    notes = []
    if (counts > 1).any():
        notes.append(f"{int((counts > 1).sum())} participant(s) have several sessions in one condition: each "
                     "participant's outcomes are averaged over their sessions, and tests count participants")
    crossing = table.groupby("participant")["feedback"].nunique()
    if (crossing > 1).any():
        notes.append(f"{int((crossing > 1).sum())} participant(s) have sessions under both feedbacks: the "
                     "between-group tests treat their two means as independent, which they are not")
    if not (counts > 1).any():
        return table, notes
    means = table.groupby(keys, sort=False)[list(outcomes)].mean().reset_index()
    means["sessions_averaged"] = counts.to_numpy()
    return means, notes


def first_sessions(sessions: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """Each participant's first session (by start time, else order), for survival analysis,
    where averaging times makes no sense."""
    table = sessions.assign(_participant=participant_ids(sessions))
    if not table["_participant"].duplicated().any():
        return sessions, []
    order = table.sort_values("started_at", kind="stable") if "started_at" in table.columns else table
    kept = order.drop_duplicates("_participant").sort_index().drop(columns="_participant")
    return kept, [f"convergence: only each participant's first session is used ({len(sessions) - len(kept)} "
                  "later session(s) left out), so every participant counts once"]


def policy_codes(policies: list[str]) -> dict[str, float] | None:
    """−½/+½ codes of two policies (ε-greedy +½ against greedy), or None unless there are two."""
    if len(policies) != 2:
        return None
    high = EXPLORING if EXPLORING in policies else sorted(policies)[1]
    return {p: (0.5 if p == high else -0.5) for p in policies}


def model_trials(trials: pd.DataFrame, sessions: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """The DOT and non-DOT trials coded for the trial-level model (``rewarded``, ``participant``,
    factors at −½/+½), and the model's factors."""
    codes = policy_codes(sorted(set(sessions["policy"])))
    keep = sessions[sessions["feedback"].isin(FEEDBACK_CODES)]
    participant = dict(zip(keep["session"], participant_ids(keep)))
    table = trials[trials["session"].isin(participant)].copy()
    table["participant"] = table["session"].map(participant)
    table["rewarded"] = (table["reward"] > 0).astype(float)
    table["feedback"] = table["feedback"].map(FEEDBACK_CODES)
    if codes:
        table["policy"] = table["session"].map(dict(zip(keep["session"], keep["policy"]))).map(codes)
    return table, (["feedback", "policy"] if codes else ["feedback"])


def factorial_model(trials: pd.DataFrame, sessions: pd.DataFrame, seed: int = 0,
                    progress: Callable[[str], None] | None = None) -> dict:
    """stats.json ``factorial``: the trial-level model, its coding and its terms; ``progress``
    hears how far the fit has got (see stats.mixed_logit)."""
    policies = sorted(set(sessions["policy"]))
    codes = policy_codes(policies)
    table, factors = model_trials(trials, sessions)
    block: dict[str, Any] = {"model": stats.mixed_logit_formula(factors),
             "coding": {"feedback": FEEDBACK_CODES, **({"policy": codes} if codes else {}),
                        "iteration": "centred on the mean iteration, per 10 iterations"},
             "terms": [], "warnings": []}
    if len(policies) > 2:
        block["warnings"].append(f"{len(policies)} policies: the model has the feedback factor only")
    if (sessions["feedback"] == COMMON).any():
        block["warnings"].append("the common-outcome sessions are not in this model (its feedback factor is DOT "
                                 "vs non-DOT); they are compared with each feedback under common_outcome")
    if table.empty or table["feedback"].nunique() < 2 or table["rewarded"].nunique() < 2:
        block["warnings"].append("the model needs DOT and non-DOT trials with both outcomes; not fitted")
        return block
    try:
        fit = stats.mixed_logit(table, factors, seed, progress=progress)
    except (ValueError, np.linalg.LinAlgError) as error:  # a design the library cannot fit
        block["warnings"].append(f"the model could not be fitted: {error}")
        return block
    block.update({
        "method": fit.method, "n_trials": fit.n_trials, "n_participants": fit.n_participants,
        "random_sd": dict(fit.random_sd),
        "terms": [{"term": t.term, "estimate": t.estimate, "ci95": list(t.ci95), "prob_direction": t.prob_direction}
                  for t in fit.terms],
        "warnings": block["warnings"] + list(fit.warnings),
    })
    return block


def two_way(table: pd.DataFrame, outcomes) -> dict | None:
    """Per-participant two-way ANOVA (feedback × policy) of each outcome, or None with one policy."""
    codes = policy_codes(sorted(set(table["policy"])))
    if codes is None:
        return None
    coded = table[table["feedback"].isin(FEEDBACK_CODES)].assign(
        feedback=lambda t: t["feedback"].map(FEEDBACK_CODES), policy=lambda t: t["policy"].map(codes))
    block: dict[str, Any] = {"method": stats.TWO_WAY_METHOD, "coding": {"feedback": FEEDBACK_CODES, "policy": codes}, "outcomes": {}}
    for outcome in outcomes:
        terms, warnings = stats.two_way_anova(coded, outcome)
        block["outcomes"][outcome] = {"terms": [_term_dict(t) for t in terms], "warnings": warnings}
    return block


def _term_dict(term: stats.ModelTerm) -> dict:
    row = {k: v for k, v in asdict(term).items() if v is not None and k != "prob_direction"}
    row["ci95"] = list(term.ci95)
    if term.df is not None:
        row["df"] = list(term.df)
    return row


def holm_family(result: dict, outcomes) -> dict:
    """Holm over the outcome tests: the two-way terms of each outcome when there are two
    policies, else each outcome's Welch t test. Adds ``p_holm`` beside each raw p."""
    entries = []
    anova = result.get("two_way")
    if anova:
        for outcome in outcomes:
            for term in anova["outcomes"][outcome]["terms"]:
                entries.append(({"outcome": outcome, "test": "two_way_anova", "term": term["term"]}, term))
        family = "the feedback, policy and feedback:policy F tests of every outcome (per participant)"
    else:
        for outcome in outcomes:
            entries.append(({"outcome": outcome, "test": "welch_t", "term": "feedback"},
                            result["outcomes"][outcome]["welch_t"]))
        family = "the DOT vs non-DOT Welch t test of every outcome (per participant)"
    raw = [_p_of(test) for _, test in entries]
    adjusted = stats.holm(np.array([math.nan if p is None else p for p in raw], dtype=float))
    tests = []
    for (label, test), p, p_holm in zip(entries, raw, adjusted):
        test["p_holm"] = None if math.isnan(p_holm) else float(p_holm)
        tests.append({**label, "p": p, "p_holm": test["p_holm"]})
    return {"method": "Holm (1979) step-down, family-wise α = 0.05", "family": family, "tests": tests}


def _p_of(test: dict):
    return test.get("p", test.get("p_value"))


def small_sample(n_first: int, n_second: int, pair: tuple[str, str] = (DOT, NONDOT)) -> dict | None:
    """What the sample can show, when a group of the contrast ``pair`` is small (below stats.SMALL_GROUP)."""
    if min(n_first, n_second) >= stats.SMALL_GROUP:
        return None
    first, second = (FEEDBACK_LABELS[g] for g in pair)
    statement = stats.cannot_reach_statement(n_first, n_second, (first, second))
    smallest = stats.smallest_rank_p(n_first, n_second)
    return {
        "n": {pair[0]: n_first, pair[1]: n_second},
        "smallest_rank_p": smallest,
        "can_reach_alpha": smallest < 0.05,
        "statement": statement or (
            f"With {n_first} {first} vs {n_second} {second} participants the groups are small: the exact "
            f"permutation test is reported, and the smallest two-sided p a rank test can give is {smallest:.3g}."),
    }
