"""Programme adherence in ``analyze``: the export's adherence table (or the store's, for a database
URL), per condition and per programme session, a test between conditions, and whether a session
done late is followed by lower retention.

The per-participant counts are never recomputed here: an export folder's come from its adherence
table, a database's from ``store.programme.study_adherence``, the function the live export writes
that table with. Only the per-session view is built from the sessions table (which session each row
was, and when it was done, against the plan of ``study.schedule.plan``), since the adherence table
has one row per participant.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from datetime import UTC, date, datetime
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from babblelab.errors import UserError

COUNTS = ("planned", "done", "done_late", "missed", "pending")
NOT_DONE = ("running", "abandoned")  # end_reason of a session that did not finish its trials
NO_SESSION = "(no session yet)"  # the condition of an invited participant who never came


@dataclass(frozen=True)
class ProgrammeSource:
    """What the adherence analysis reads beside the sessions table."""

    adherence: pd.DataFrame  # one row per participant: participant and COUNTS (whole numbers)
    programme: Any  # the study's ProgrammeSpec (every_days, window_days, timezone), None without a config
    where: str  # the file or database it came from, for notes and errors


# --------------------------------------------------------------------------- reading
def read_programme_source(source: str, study: str) -> ProgrammeSource | None:
    """The adherence of ``study`` in an export folder or a database URL; None when there is none
    (a one-off study, or an export made before the adherence table)."""
    if "://" in source:
        return _from_database(source, study)
    return _from_folder(Path(source))


def _from_folder(folder: Path) -> ProgrammeSource | None:
    from babblelab.dataset import find_table

    path = find_table(folder, "adherence")
    if not path.is_file():
        return None
    try:
        table = pd.read_csv(path, dtype=str, keep_default_na=False, na_values=[])
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise UserError(f"{path} is not a readable CSV file: {str(error).splitlines()[0]}") from None
    return ProgrammeSource(typed_adherence(table, str(path)), _folder_programme(folder), str(path))


def _folder_programme(folder: Path):
    """The programme of the export's materials/study.json; None without one (lateness is then unknown)."""
    from pydantic import ValidationError

    from babblelab.study.config import ProgrammeSpec

    path = next((p for p in (folder / "materials" / "study.json", folder / "study.json") if p.is_file()), None)
    if path is None:
        return None
    try:
        return ProgrammeSpec.model_validate(json.loads(path.read_text(encoding="utf-8")).get("programme") or {})
    except (ValueError, AttributeError, UnicodeDecodeError, ValidationError) as error:
        raise UserError(f"{path}: its [programme] is not readable: {str(error).splitlines()[0]}") from None


def _from_database(url: str, study: str) -> ProgrammeSource | None:
    """The rows the live export would write today (real participants), from the store's own function."""
    from babblelab.export import cell_text
    from babblelab.store import repo
    from babblelab.store.db import engine_from_url, read_only_factory
    from babblelab.store.models import utcnow
    from babblelab.store.programme import ADHERENCE_COLUMNS, study_adherence
    from babblelab.study import parse_study

    engine = engine_from_url(url)
    try:
        with read_only_factory(engine)() as db, db.begin():
            row = repo.study_by_slug(db, study)
            if row is None:
                return None
            config = parse_study(row.config_toml, source=f"study {study}")
            if not config.programme.enabled:
                return None
            rows = [r.as_row() for r in study_adherence(db, row, config, utcnow(), include_pilot=False)]
    finally:
        engine.dispose()
    # Through the CSV writer's cell text, so the database and its export folder give the same table.
    cells = pd.DataFrame([[cell_text(r[c]) for c in ADHERENCE_COLUMNS] for r in rows], columns=list(ADHERENCE_COLUMNS),
                         dtype=str)
    return ProgrammeSource(typed_adherence(cells, "the database's adherence"), config.programme, "the database")


def typed_adherence(table: pd.DataFrame, where: str) -> pd.DataFrame:
    """participant and the counts as whole numbers; a bad cell is an error naming it."""
    missing = [c for c in ("participant", *COUNTS) if c not in table.columns]
    if missing:
        raise UserError(f"{where} lacks the column(s) {', '.join(missing)} (see docs/programme.md)")
    out = pd.DataFrame({"participant": table["participant"].astype(str)})
    for column in COUNTS:
        text = table[column].astype(str).str.strip()
        bad = ~text.str.fullmatch(r"\d+")
        if bad.any():
            raise UserError(f"{where}, column {column}, row {int(bad.to_numpy().argmax()) + 2}: "
                            f"{text[bad].iloc[0]!r} is not a whole number of sessions")
        out[column] = text.astype("int64").to_numpy()
    return out


# --------------------------------------------------------------------------- per condition
def participant_conditions(sessions: pd.DataFrame) -> dict[str, str]:
    """Each participant's condition: that of their sessions (a programme keeps one per participant)."""
    if sessions.empty:
        return {}
    return sessions.groupby("participant")["condition"].agg(lambda c: c.mode().iloc[0]).to_dict()


def with_conditions(adherence: pd.DataFrame, sessions: pd.DataFrame) -> pd.DataFrame:
    """The adherence table with each participant's condition; one without sessions is kept, apart."""
    conditions = participant_conditions(sessions)
    return adherence.assign(condition=[conditions.get(p, NO_SESSION) for p in adherence["participant"]])


def clustered_wilson(done: np.ndarray, decided: np.ndarray) -> tuple[float, float, float]:
    """95 % Wilson interval of sum(done) / sum(decided) over participants, on the effective number of
    sessions n / deff, deff the design effect of participant clustering (ratio-estimator variance
    over the binomial one, at least 1; Kish's, without a finite-sample factor); (low, high, deff), NaN
    without any decided session."""
    n = float(decided.sum())
    if n == 0:
        return math.nan, math.nan, math.nan
    p = float(done.sum()) / n
    deff = 1.0
    if 0 < p < 1:
        # The ratio's linearised variance sum((done - p * decided)^2) / n^2 over the binomial p(1 - p) / n:
        # exactly 1 when each participant has one session, above it when participants differ.
        deff = max(1.0, float(((done - p * decided) ** 2).sum()) / (n * p * (1 - p)))
    from statsmodels.stats.proportion import proportion_confint

    n_eff = n / deff
    low, high = proportion_confint(p * n_eff, n_eff, alpha=0.05, method="wilson")
    return max(0.0, float(low)), min(1.0, float(high)), deff


def summarise(rows: pd.DataFrame) -> dict:
    """Counts, adherence (done / (done + missed)) and its interval over some participants."""
    decided = (rows["done"] + rows["missed"]).to_numpy(dtype=float)
    low, high, deff = clustered_wilson(rows["done"].to_numpy(dtype=float), decided)
    total = {column: int(rows[column].sum()) for column in COUNTS}
    rate = total["done"] / (total["done"] + total["missed"]) if total["done"] + total["missed"] else None
    return {"participants": len(rows), **total, "adherence": rate, "ci95": [low, high], "design_effect": deff,
            "participants_with_rate": int((decided > 0).sum())}


def by_condition(table: pd.DataFrame, order: list[str]) -> dict[str, dict]:
    """``summarise`` per condition (in ``order``, then any others), then over everyone (key "all")."""
    names = [c for c in order if c in set(table["condition"])] + sorted(set(table["condition"]) - set(order))
    return {**{c: summarise(table[table["condition"] == c]) for c in names}, "all": summarise(table)}


def compare_conditions(table: pd.DataFrame, names: list[str], seed: int, n_resamples: int) -> list[dict]:
    """Each pair of conditions: a permutation test of the mean of participants' adherence rates
    (exact for small samples), Holm-adjusted over the pairs. A participant with no session done or
    missed yet has no rate and is not in it (counted in ``without_rate``)."""
    from babblelab.stats.scalar import holm, permutation_test

    rates = table.assign(decided=table["done"] + table["missed"])
    rates = rates[rates["decided"] > 0].assign(rate=lambda t: t["done"] / t["decided"])
    tests = []
    for a, b in combinations(names, 2):
        x, y = (rates.loc[rates["condition"] == c, "rate"].to_numpy() for c in (a, b))
        result = permutation_test(x, y, seed=seed, n_resamples=n_resamples, labels=(a, b))
        tests.append({"pair": [a, b], "mean_difference": result.effect_size, "p_value": result.p_value,
                      "n": {a: result.n[0], b: result.n[1]}, "method": result.method,
                      "warnings": list(result.warnings),
                      "without_rate": {c: int(((table["condition"] == c) & (table["done"] + table["missed"] == 0))
                                              .sum()) for c in (a, b)}})
    adjusted = holm(np.array([math.nan if t["p_value"] is None else t["p_value"] for t in tests], dtype=float))
    for test, p in zip(tests, adjusted):
        test["p_holm"] = None if math.isnan(p) else float(p)
    return tests


# --------------------------------------------------------------------------- per programme session
def _day(text: str, zone: str) -> date | None:
    """The programme-zone day of an ISO time (UTC when it names no zone); None when empty."""
    from babblelab.study.schedule import local_day

    text = str(text).strip()
    if not text:
        return None
    try:
        moment = datetime.fromisoformat(text)
    except ValueError:
        raise UserError(f"sessions table: {text!r} is not an ISO date and time (started_at / ended_at)") from None
    return local_day(moment if moment.tzinfo else moment.replace(tzinfo=UTC), zone)


def session_status(kept: pd.DataFrame, programme) -> pd.DataFrame:
    """Per programme-session row: ``done`` (its trials finished) and ``late`` (done after its due day,
    by ``schedule.plan`` from the participant's first session's day; None when a time is missing)."""
    done = ~kept["end_reason"].astype(str).isin(NOT_DONE)
    late: dict = {}
    for _, rows in kept.groupby("participant"):
        late.update(_late_of(rows, done[rows.index], programme))
    return kept.assign(done=done, late=pd.Series([late.get(i) for i in kept.index], index=kept.index, dtype=object))


def _late_of(rows: pd.DataFrame, done: pd.Series, programme) -> dict:
    """One participant's sessions done: whether each was late (empty when a start time is missing).
    A session's day is its end's (its start's without one), as the store's plan counts it."""
    from babblelab.study.schedule import plan

    starts = [_day(t, programme.timezone) for t in rows["started_at"]]
    days = [_day(end, programme.timezone) or start for end, start in zip(rows["ended_at"], starts)]
    known = [s for s in starts if s is not None]
    if len(known) < len(starts):
        return {}
    finished = {int(n): d for n, d, ok in zip(rows["programme_session"], days, done) if ok and d is not None}
    plans = {p.number: p for p in plan(programme, min(known), finished, max(known))}
    return {index: plans[int(n)].done_late for index, n, ok in zip(rows.index, rows["programme_session"], done)
            if ok and int(n) in plans}


def by_programme_session(status: pd.DataFrame, adherence: pd.DataFrame, sessions_planned: int) -> list[dict]:
    """Per programme session: participants who plan it, sessions done and done late, and their shares.
    Every participant of the adherence table plans every session, so a session not done (missed, or
    still pending) is counted in ``not_done``."""
    planned = len(adherence)
    rows = []
    for number in range(1, sessions_planned + 1):
        mine = status[(status["programme_session"] == number) & status["done"]]
        known = mine["late"].dropna()
        late = int(known.astype(bool).sum()) if len(known) == len(mine) else None
        rows.append({"programme_session": number, "planned": planned, "done": len(mine), "done_late": late,
                     "not_done": planned - len(mine), "share_done": len(mine) / planned if planned else None,
                     "share_late": late / len(mine) if late is not None and len(mine) else None})
    return rows


# --------------------------------------------------------------------------- late sessions and retention
def late_retention(status: pd.DataFrame) -> dict:
    """Linear mixed model ``retention_accuracy ~ late + C(programme_session) + C(condition)``, random
    intercept per participant, over the sessions done that opened with retention probes: ``late`` is how
    much lower (negative) or higher a late session's probes are than an on-time one's of the same session
    number and condition (a factor with one level is left out).
    ``None`` fields when the data cannot support it (no late or no on-time probed session, or fewer
    than two participants)."""
    import statsmodels.formula.api as smf

    with_probes = status[status["done"] & status["retention_accuracy"].notna()]
    probed = with_probes[with_probes["late"].notna()].copy()
    probed["late"] = probed["late"].astype(bool).astype(float)
    base: dict[str, Any] = {"sessions": len(probed), "late_sessions": int(probed["late"].sum()),
                            "undated_sessions": len(with_probes) - len(probed),  # no start time: left out
                            "participants": int(probed["participant"].nunique()),
                            "late_mean": _mean(probed, 1.0), "on_time_mean": _mean(probed, 0.0),
                            "difference": None, "se": None, "p": None, "ci95": [None, None], "converged": None}
    if base["participants"] < 2 or probed["late"].nunique() < 2:
        return base
    formula = "retention_accuracy ~ late" + "".join(
        f" + C({factor})" for factor in ("programme_session", "condition") if probed[factor].nunique() > 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # convergence chatter; the result says whether it converged
        fit = smf.mixedlm(formula, probed, groups=probed["participant"]).fit(reml=True)
    low, high = (float(v) for v in fit.conf_int().loc["late"])
    return {**base, "difference": float(fit.params["late"]), "se": float(fit.bse["late"]),
            "p": float(fit.pvalues["late"]), "ci95": [low, high], "converged": bool(fit.converged)}


def _mean(probed: pd.DataFrame, late: float) -> float | None:
    values = probed.loc[probed["late"] == late, "retention_accuracy"]
    return float(values.mean()) if len(values) else None


# --------------------------------------------------------------------------- the report's block
INTERVAL = ("Wilson score interval on the effective number of sessions n / deff, deff the design effect of "
            "participant clustering (at least 1)")


def adherence_block(source: ProgrammeSource, sessions: pd.DataFrame, seed: int, n_resamples: int,
                    notes: list[str]) -> dict:
    """stats.json's ``programme.adherence``: per condition, the tests between them, per programme session
    and the late sessions' retention. ``notes`` gets what the reader must know (e.g. no plan to date by)."""
    from babblelab.analysis.programme import programme_sessions
    from babblelab.tables.metrics import condition_order

    kept = programme_sessions(sessions)
    table = with_conditions(source.adherence, kept)
    conditions = by_condition(table, condition_order(sessions) if len(sessions) else [])
    compared = [c for c in conditions if c not in ("all", NO_SESSION)]
    block: dict[str, Any] = {"interval": INTERVAL, "by_condition": conditions,
                             "between_conditions": compare_conditions(table, compared, seed, n_resamples),
                             "by_session": None, "late_retention": None}
    if source.programme is None:
        notes.append(f"adherence: no study config beside {source.where}, so no plan to tell a late session by: "
                     "the per-session shares and the late sessions' retention are left out")
        return block
    status = session_status(kept, source.programme)
    block["by_session"] = by_programme_session(status, table, int(source.programme.sessions))
    block["late_retention"] = late_retention(status)
    _check_totals(block, conditions["all"], notes)
    return block


def _check_totals(block: dict, total: dict, notes: list[str]) -> None:
    """Say so when the sessions table and the adherence table disagree on how many were done."""
    done = sum(row["done"] for row in block["by_session"])
    late = [row["done_late"] for row in block["by_session"]]
    if done != total["done"] or (None not in late and sum(late) != total["done_late"]):
        notes.append(f"adherence: the sessions table has {done} programme sessions done, the adherence table "
                     f"{total['done']} (late: {'?' if None in late else sum(late)} and {total['done_late']}); a live "
                     "session counts as done there only once its questionnaire is answered")
