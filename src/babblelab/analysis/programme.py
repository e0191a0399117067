"""Learning across the sessions of a training programme, from the sessions table.

Each participant's sessions carry ``programme_session`` (1, 2, …; a missed session leaves its
number out). The per-session summary is over every session, censored ones included; the mixed
model asks whether an outcome (the caregiver's accuracy, the robot's MAR) changes with the
session, with a random intercept per participant, as repeated measures of one person require.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pandas as pd

OUTCOMES = ("human_accuracy", "mar_auc", "terminal_accuracy", "retention_accuracy")


def programme_sessions(sessions: pd.DataFrame) -> pd.DataFrame:
    """The sessions that belong to a programme, with ``programme_session`` as a whole number."""
    numbers = pd.to_numeric(sessions.get("programme_session", pd.Series(np.nan, index=sessions.index)),
                            errors="coerce")
    kept = sessions[numbers.notna()].copy()
    kept["programme_session"] = numbers[numbers.notna()].astype("int64")
    for column in OUTCOMES:  # absent from an old export: empty, like any optional column
        kept[column] = pd.to_numeric(kept[column], errors="coerce") if column in kept.columns else np.nan
    if "converged" not in kept.columns:
        kept["converged"] = ""
    return kept.reset_index(drop=True)


def by_session(sessions: pd.DataFrame) -> pd.DataFrame:
    """Per programme session: how many were done, mean human accuracy, robot MAR (area under the
    curve per trial), terminal accuracy, the share that converged, and the mean accuracy of the
    retention probes the session opened with (over the sessions that had any; empty without)."""
    kept = programme_sessions(sessions)
    converged = kept["converged"].astype(str).str.lower() == "true"
    grouped = kept.assign(converged_share=converged.astype(float)).groupby("programme_session")
    summary = grouped.agg(sessions=("session", "count"), participants=("participant", "nunique"),
                          human_accuracy=("human_accuracy", "mean"), mar_auc=("mar_auc", "mean"),
                          terminal_accuracy=("terminal_accuracy", "mean"), converged_share=("converged_share", "mean"),
                          retention_accuracy=("retention_accuracy", "mean"),
                          probed_sessions=("retention_accuracy", "count"))
    return summary.reset_index()


def participant_curves(sessions: pd.DataFrame, outcome: str = "human_accuracy") -> pd.DataFrame:
    """One row per participant, one column per programme session: ``outcome`` across the programme."""
    kept = programme_sessions(sessions)
    return kept.pivot_table(index="participant", columns="programme_session", values=outcome, aggfunc="mean")


def session_effect(sessions: pd.DataFrame, outcome: str = "human_accuracy") -> dict:
    """A linear mixed model ``outcome ~ C(programme_session)`` with a random intercept per participant.

    Returns each later session's difference from session 1 with its standard error and p value,
    and a likelihood-ratio-free Wald test of all of them together; ``None`` fields when the data
    cannot support the model (fewer than two sessions or two participants)."""
    import statsmodels.formula.api as smf

    kept = programme_sessions(sessions).dropna(subset=[outcome])
    levels = sorted(kept["programme_session"].unique()) if len(kept) else []
    base: dict[str, Any] = {"outcome": outcome, "sessions": len(kept), "participants": int(kept["participant"].nunique()),
            "levels": [int(level) for level in levels], "effects": {}, "wald_p": None, "converged": None}
    if len(levels) < 2 or base["participants"] < 2:
        return base
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # convergence chatter; the result says whether it converged
        fit = smf.mixedlm(f"{outcome} ~ C(programme_session)", kept, groups=kept["participant"]).fit(reml=True)
    terms = [name for name in fit.params.index if name.startswith("C(programme_session)")]
    effects = {int(name.split("T.")[1].rstrip("]")): {"difference": float(fit.params[name]),
                                                       "se": float(fit.bse[name]), "p": float(fit.pvalues[name])}
               for name in terms}
    contrast = np.zeros((len(terms), len(fit.params)))
    for row, name in enumerate(terms):
        contrast[row, list(fit.params.index).index(name)] = 1.0
    try:
        wald = float(fit.wald_test(contrast, scalar=True).pvalue)
    except ValueError:  # a singular covariance (e.g. one participant per session): no joint test
        wald = None
    return {**base, "effects": effects, "wald_p": wald, "converged": bool(fit.converged)}
