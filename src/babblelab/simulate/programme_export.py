"""A simulated programme's export: every participant's sessions as the live server logs them.

Each programme session becomes an export record like any simulated session's (the batch's own
event log, ``BatchResult.events``), with what a live programme session adds: its number in the
programme (``programme_session``), one participant pseudonym for all of a participant's sessions,
the digest of the memory a persistent robot started from in its ``session_started`` event, and
its retention probes (``probe_prompted``/``probe_answered`` pairs after ``session_started``,
before the first trial). So the logs replay, session after session, with the live session's
code (``session.programme.replay_programme``; tests/test_simulate_programme_out.py does), and the
event-based export writes them (``export.write_export``), probes table included.

A missed session has no record (a live one has no row either). Each session's ``session_started``
carries its day: participant day 0 is ``SIMULATED_START``, a session starts at ``SESSION_HOUR`` in
the programme's time zone, and no other event has a time (a simulated trial takes none, so no
reaction time is made up). The adherence table is the live one's (``store.programme``), from the
same plan (``study.schedule``) on the day after the last session's window closed.
"""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, date, datetime, time, timedelta
from pathlib import Path
from typing import TYPE_CHECKING
from zoneinfo import ZoneInfo

from babblelab.session import events as ev
from babblelab.session.events import Event
from babblelab.simulate.run import participant_pseudonym, session_pseudonym

if TYPE_CHECKING:
    from babblelab.export import SessionRecord
    from babblelab.simulate.batch import BatchResult
    from babblelab.simulate.programme import ProbeAnswers, ProgrammeBatch
    from babblelab.study.config import Study


SIMULATED_START = date(2027, 1, 4)  # a Monday: every simulated participant's session 1 (an assumption, docs/model.md)
SESSION_HOUR = time(10, 0)  # when, in the programme's time zone, a simulated session starts


def programme_records(study: Study, batches: dict[str, ProgrammeBatch], caregiver: str,
                      seed: int) -> Iterator[SessionRecord]:
    """Export records of every simulated programme session done: each participant's, in order."""
    from babblelab.export import SessionRecord

    count = study.programme.sessions
    for batch in batches.values():
        for row in range(len(batch.sessions[0].sessions)):
            for k, result in enumerate(batch.sessions):
                if batch.days[row, k] < 0:
                    continue  # missed: no session, no log
                session = int(result.sessions[row])
                memories = batch.memories[k]
                memory = memories[row] if memories is not None else None
                events = session_log(result, row, batch.probes[k], memory)
                yield SessionRecord(study=study.slug, session=session_pseudonym(seed, session),
                                    participant=participant_pseudonym(seed, session // count),
                                    events=events, simulated=True, caregiver=caregiver,
                                    times=[started_at(study.programme, int(batch.days[row, k]))],
                                    window=study.end.window, criterion=study.end.criterion, programme_session=k + 1)


def started_at(programme, day: int) -> str:
    """When a simulated session on participant day ``day`` starts, as a live event's time (UTC, ISO 8601)."""
    local = datetime.combine(SIMULATED_START + timedelta(days=day), SESSION_HOUR, ZoneInfo(programme.timezone))
    return local.astimezone(UTC).isoformat()


def adherence_rows(study: Study, batches: dict[str, ProgrammeBatch], seed: int) -> list[dict]:
    """The export's adherence table: one row per simulated participant, as a live programme's."""
    from babblelab.store.programme import ParticipantAdherence
    from babblelab.study.schedule import adherence, current, plan

    programme = study.programme
    over = SIMULATED_START + timedelta(days=(programme.sessions - 1) * programme.every_days + programme.window_days + 1)
    rows = []
    for batch in batches.values():
        for row, participant in enumerate(batch.sessions[0].sessions // programme.sessions):
            done = {k + 1: SIMULATED_START + timedelta(days=int(day)) for k, day in enumerate(batch.days[row]) if day >= 0}
            plans = plan(programme, SIMULATED_START, done, over)
            summary, upcoming = adherence(plans), current(plans)
            rows.append(ParticipantAdherence(
                study=study.slug, participant=participant_pseudonym(seed, int(participant)), pilot=False,
                planned=summary.planned, done=summary.done, done_late=summary.done_late, missed=summary.missed,
                pending=summary.pending, adherence=summary.rate, current_session=upcoming.number if upcoming else None,
                current_status=upcoming.status if upcoming else None,
                next_due=upcoming.due if upcoming else None).as_row())
    return rows


def plot_programme_mar(report: dict, study: Study, stem: Path) -> list[Path]:
    """mar.png/svg: the mean MAR curve of each condition's programme sessions, from the report's numbers."""
    from babblelab.figures import plot_mar_curves

    return plot_mar_curves(mar_curves(report), simulated=True, stem=stem, window=study.end.window,
                           criterion=study.end.criterion)


MOST_CURVES = 6  # beyond this many, each condition's first and last session only: more would not read


def mar_curves(report: dict) -> dict[str, dict]:
    """The curves mar.png draws, labelled by condition and session: every session done by anyone,
    or, when conditions × sessions > MOST_CURVES, each condition's first and last session."""
    total = sum(len(rows) for rows in report["conditions"].values())
    curves = {}
    for condition, rows in report["conditions"].items():
        shown = rows if total <= MOST_CURVES else [rows[0], rows[-1]]
        for row in shown:
            if row["mar_by_iteration"] is None:
                continue  # nobody did it
            label = f"{condition}, session {row['session']}"
            if total > MOST_CURVES:
                label += f" of {len(rows)} (first and last shown)"
            curves[label] = row["mar_by_iteration"]
    return curves


def session_log(result: BatchResult, row: int, probes: ProbeAnswers | None, memory: str | None) -> list[Event]:
    """Session ``row``'s log: the batch's, with the robot's starting memory and the probes added."""
    started, *trials = result.events(row)
    data = started.data if memory is None else {**started.data, "robot_memory": memory}
    added = [] if probes is None else _probe_events(result, row, probes)
    ordered = [(started.type, data), *added, *((event.type, event.data) for event in trials)]
    return [Event(seq, kind, values) for seq, (kind, values) in enumerate(ordered)]


def _probe_events(result: BatchResult, row: int, probes: ProbeAnswers) -> list[tuple[str, dict]]:
    study, vocabulary = result.study, result.vocabulary[row]
    count = probes.needs.shape[1]
    events = []
    for j in range(count):
        need, word = study.needs[int(probes.needs[row, j])], vocabulary[int(probes.words[row, j])]
        given = study.objects[int(probes.objects[row, j])].id
        events += [("probe_prompted", ev.probe_prompted(j + 1, count, need, word)),
                   ("probe_answered", ev.probe_answered(j + 1, given, bool(probes.correct[row, j]), None))]
    return events
