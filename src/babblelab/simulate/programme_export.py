"""A simulated programme's export: every participant's sessions as the live server logs them.

Each programme session becomes an export record like any simulated session's (the batch's own
event log, ``BatchResult.events``), with what a live programme session adds: its number in the
programme (``programme_session``), one participant pseudonym for all of a participant's sessions,
the digest of the memory a persistent robot started from in its ``session_started`` event, and
its retention probes (``probe_prompted``/``probe_answered`` pairs after ``session_started``,
before the first trial). So the logs replay, session after session, with the live session's
code (``session.programme.replay_programme``; tests/test_simulate_programme_out.py does), and the
event-based export writes them (``export.write_export``), probes table included.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

from babblelab.session import events as ev
from babblelab.session.events import Event
from babblelab.simulate.run import participant_pseudonym, session_pseudonym

if TYPE_CHECKING:
    from babblelab.export import SessionRecord
    from babblelab.simulate.batch import BatchResult
    from babblelab.simulate.programme import ProbeAnswers, ProgrammeBatch
    from babblelab.study.config import Study


def programme_records(study: Study, batches: dict[str, ProgrammeBatch], caregiver: str,
                      seed: int) -> Iterator[SessionRecord]:
    """Export records of every simulated programme session: each participant's, in order."""
    from babblelab.export import SessionRecord

    count = study.programme.sessions
    for batch in batches.values():
        for row in range(len(batch.sessions[0].sessions)):
            for k, result in enumerate(batch.sessions):
                session = int(result.sessions[row])
                memories = batch.memories[k]
                memory = memories[row] if memories is not None else None
                yield SessionRecord(study=study.slug, session=session_pseudonym(seed, session),
                                    participant=participant_pseudonym(seed, session // count),
                                    events=session_log(result, row, batch.probes[k], memory), simulated=True,
                                    caregiver=caregiver, window=study.end.window, criterion=study.end.criterion,
                                    programme_session=k + 1)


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
