"""Learning across the sessions of a training programme: per session, each participant's curve,
the mixed model of the session's effect, and the retention probes. Absent outside a programme."""

from __future__ import annotations

import math
from pathlib import Path

from babblelab.analysis.adherence import COUNTS, adherence_block
from babblelab.analysis.programme import by_session, participant_curves, programme_sessions, session_effect
from babblelab.analysis.report.section import Section, SectionInput
from babblelab.analysis.report.tables import write_csv

PROGRAMME_TABLES = ("programme_by_session.csv", "programme_curves.csv")
ADHERENCE_TABLES = ("programme_adherence.csv", "programme_adherence_by_session.csv")
ADHERENCE_COLUMNS = ("condition", "participants", *COUNTS, "adherence", "ci95_low", "ci95_high", "design_effect")
ADHERENCE_SESSION_COLUMNS = ("programme_session", "planned", "done", "done_late", "not_done", "share_done",
                             "share_late")
BY_SESSION_COLUMNS = ("programme_session", "sessions", "participants", "human_accuracy", "mar_auc",
                      "terminal_accuracy", "converged_share", "retention_accuracy", "probed_sessions")
MODELLED = ("human_accuracy", "mar_auc", "retention_accuracy")


def programme(given: SectionInput) -> dict | None:
    sessions = given.data.sessions
    if "programme_session" not in sessions.columns or programme_sessions(sessions).empty:
        return None
    summary = by_session(sessions)
    curves = participant_curves(sessions)
    adherence = {} if given.programme is None else {
        "adherence": adherence_block(given.programme, sessions, given.seed, given.n_resamples, given.warnings)}
    return {
        "by_session": [{column: _number(row[column]) for column in BY_SESSION_COLUMNS}
                       for _, row in summary.iterrows()],
        "curves": {str(participant): {str(int(k)): _number(v) for k, v in row.items()}
                   for participant, row in curves.iterrows()},
        "session_effect": {outcome: _plain(session_effect(sessions, outcome)) for outcome in MODELLED},
        **adherence,
    }


def _number(value):
    """A JSON number, or None for a missing one (NaN)."""
    value = float(value)
    return None if math.isnan(value) else (int(value) if value.is_integer() and abs(value) < 2**53 else value)


def _plain(effect: dict) -> dict:
    """The model's result with its per-session effects keyed by text (JSON keys) and NaN as None."""
    effects = {str(k): {name: _number(v) for name, v in e.items()} for k, e in effect["effects"].items()}
    return {**effect, "effects": effects,
            "wald_p": None if effect["wald_p"] is None else _number(effect["wald_p"])}


def write_programme_tables(block: dict, folder: Path) -> None:
    by_session_csv, curves_csv = PROGRAMME_TABLES
    write_csv(folder / by_session_csv, list(BY_SESSION_COLUMNS),
              [[row[column] for column in BY_SESSION_COLUMNS] for row in block["by_session"]])
    numbers = [str(row["programme_session"]) for row in block["by_session"]]
    write_csv(folder / curves_csv, ["participant", *(f"session_{k}" for k in numbers)],
              [[participant, *(curve.get(k) for k in numbers)] for participant, curve in block["curves"].items()])
    _write_adherence_tables(block.get("adherence"), folder)


def _write_adherence_tables(adherence: dict | None, folder: Path) -> None:
    """Per condition (and "all"), and per programme session when there is a plan; none without a table."""
    per_condition, per_session = (folder / name for name in ADHERENCE_TABLES)
    for path in (per_condition, per_session):
        path.unlink(missing_ok=True)  # an earlier run's, in a reused folder
    if adherence is None:
        return
    rows = [[name, *(row[c] for c in ADHERENCE_COLUMNS[1:-3]), *row["ci95"], row["design_effect"]]
            for name, row in adherence["by_condition"].items()]
    write_csv(per_condition, list(ADHERENCE_COLUMNS), rows)
    if adherence["by_session"] is not None:
        write_csv(per_session, list(ADHERENCE_SESSION_COLUMNS),
                  [[row[c] for c in ADHERENCE_SESSION_COLUMNS] for row in adherence["by_session"]])


def draw_programme(block: dict, folder: Path, simulated: bool) -> dict[str, list[Path]]:
    """Human accuracy across the programme: each participant's curve, thin, and the mean per session;
    beside it the retention probes' accuracy per session."""
    from babblelab import figures

    plt = figures.plt
    figure, (learning, retention) = plt.subplots(1, 2, figsize=(9, 3.8), sharey=True)
    for curve in block["curves"].values():
        points = sorted((int(k), v) for k, v in curve.items() if v is not None)
        if points:
            learning.plot(*zip(*points), color="#9ca3af", linewidth=0.7, alpha=0.6)
    rows = block["by_session"]
    numbers = [row["programme_session"] for row in rows]
    learning.plot(numbers, [_nan(row["human_accuracy"]) for row in rows], "o-", color="#0b6e99", linewidth=2,
                  label="mean")
    learning.set_title("Human accuracy by programme session", fontsize=10)
    learning.legend(fontsize=8, frameon=False)
    probed = [row for row in rows if row["retention_accuracy"] is not None]
    retention.plot([row["programme_session"] for row in probed], [row["retention_accuracy"] for row in probed],
                   "s-", color="#c2410c", linewidth=2)
    if not probed:
        retention.text(0.5, 0.5, "no retention probes", transform=retention.transAxes, ha="center", va="center")
    retention.set_title("Retention probes: accuracy", fontsize=10)
    for axes in (learning, retention):
        axes.set_xlabel("programme session")
        axes.set_xticks(numbers)
        axes.set_ylim(0, 1.05)
    learning.set_ylabel("share correct")
    figures.mark_simulated(figure, simulated)
    return {"programme": figures.save(figure, folder / "programme_sessions")}


def _nan(value):
    return math.nan if value is None else value


SECTION = Section(key="programme", compute=programme, write_tables=write_programme_tables,
                  tables=PROGRAMME_TABLES + ADHERENCE_TABLES, draw=draw_programme)
