"""A 3-session training programme in Debian's Chromium against a real ``babblelab serve``: the
home screen (session k of n, next visit, calendar download), each session by keyboard (the later
ones opening with a retention probe that shows no feedback), the early-return screen that records
nothing, and the end of the programme; axe-clean throughout.

Days pass by moving the participant's stored session times back (the schedule is computed from
them and the real clock), so the server runs exactly as it would in a clinic.
"""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from datetime import UTC, date, datetime, timedelta

import httpx
import pytest
from e2e_support import BABBLELAB, Audit, Participant, Server, days_pass, keys_by_need, read_session, wait_until

from babblelab import i18n
from babblelab.store import open_store
from babblelab.store.db import session_factory
from babblelab.store.models import SessionRow

# Their programme days are counted on the real clock.
pytestmark = pytest.mark.usefixtures("clear_of_midnight")

PASSWORD = "a programme e2e passphrase"
SLUG = "e2e-programme"
STUDY = f"""
slug = "{SLUG}"
title = "Programme e2e"
seed = 31

[[conditions]]
name = "dot"
feedback = "dot"

[end]
rule = "max_iterations"
max_iterations = 1
min_iterations = 1

[questionnaires]
sam = false
likert = false
godspeed = false
comments = false

[programme]
sessions = 3
every_days = 2
window_days = 1
retention_trials = 1
"""
TEXT = i18n.catalogue("en")


def cli(*args: str, stdin: str | None = None) -> str:
    result = subprocess.run([BABBLELAB, *args], input=stdin, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return result.stdout


@pytest.fixture(scope="module")
def invite(server: Server) -> Iterator[dict]:
    path = server.workdir / f"{SLUG}.toml"
    path.write_text(STUDY, encoding="utf-8")
    assert cli("study", "create", str(path), "--db", server.db_url).strip() == SLUG
    cli("admin", "create", "clinic", "--password-stdin", "--db", server.db_url, stdin=PASSWORD + "\n")
    with httpx.Client(base_url=server.base, timeout=20) as client:
        token = client.post("/api/admin/login", json={"username": "clinic", "password": PASSWORD}).json()["token"]
        reply = client.post(f"/api/admin/studies/{SLUG}/invites", headers={"Authorization": f"Bearer {token}"},
                            json={"count": 1})
        yield reply.json()["invites"][0]


def session_count(db_url: str, participant: str) -> int:
    engine = open_store(db_url)
    try:
        with session_factory(engine)() as db, db.begin():
            return db.query(SessionRow).filter(SessionRow.participant_id == participant).count()
    finally:
        engine.dispose()


def written_day(day: date) -> str:
    """How the app writes a day in English (Intl with weekday, day and month): the parts that must show."""
    return day.strftime("%A"), str(day.day), day.strftime("%B")


def shows_day(page, day: date) -> bool:
    text = page.inner_text("body")
    return all(part in text for part in written_day(day))


def play_session(participant: Participant, server: Server, number: int, audit: Audit) -> None:
    """From the home screen of session ``number`` to its end, by keyboard, giving the right objects."""
    participant.wait_screen("home")
    heading = participant.page.locator("h1").inner_text()
    assert heading == TEXT["programme.heading"].format(session=number, of=3)
    audit.check(f"home {number}")
    participant.press_button(TEXT["programme.start"])
    participant.consent()
    participant.instructions()
    participant.tap_to_start()
    keys = keys_by_need(STUDY)
    answer_probes(participant, server, audit, check=number == 2)
    while True:
        reply = participant.give(keys[read_session(server.db_url, participant.token()).latest_need()])
        participant.wait_after_give(reply)
        if reply["ended"]:
            break
    participant.wait_screen("debrief")
    audit.check(f"end of session {number}")


def answer_probes(participant: Participant, server: Server, audit: Audit, check: bool) -> None:
    """The retention probe a later session opens with: the right object by keyboard, and nothing shown back."""
    page = participant.page
    keys = keys_by_need(STUDY)
    while (number := participant.state()["probe"]) is not None:
        wait_until(page, "n => { const s = window.__babblelab.state; return s.screen === 'trial' && s.probe === n "
                         "&& !s.busy; }", arg=number)
        assert page.locator("h1").inner_text() == TEXT["probe.title"].format(probe=number, of=1)
        if check:
            audit.check("retention probe")
        page.keyboard.press(keys[read_session(server.db_url, participant.token()).of("probe_prompted")[-1]["need"]])
        # The neutral message's page is audited in French and Swedish (test_e2e_languages): here it must show.
        wait_until(page, "t => document.querySelector('.trial-status')?.innerText.includes(t)",
                   arg=TEXT["probe.noted"])
        wait_until(page, "n => { const s = window.__babblelab.state; return s.probe !== n && !s.busy; }", arg=number)
    assert participant.state()["lastOutcome"] is None, "a retention probe showed the robot's reaction"


def test_a_three_session_programme_in_the_browser(server: Server, context, invite) -> None:
    today = datetime.now(UTC).date()
    page = context.new_page()
    participant = Participant(page, SLUG)
    audit = Audit(participant)

    page.goto(invite["join_url"])
    participant.wait_screen("home")
    assert shows_day(page, today + timedelta(days=2)), "the home screen does not say when the next session is"
    with page.expect_download() as download:
        participant.press_button(TEXT["programme.calendar_download"])
    calendar = download.value.path().read_bytes().decode("utf-8")
    assert calendar.startswith("BEGIN:VCALENDAR\r\n") and calendar.count("BEGIN:VEVENT") == 3
    for k in range(3):
        assert f"DTSTART;VALUE=DATE:{(today + timedelta(days=2 * k)).strftime('%Y%m%d')}" in calendar
    play_session(participant, server, 1, audit)
    assert shows_day(page, today + timedelta(days=2)), "the end of session 1 does not say when to come back"

    # Back the next day: too early. A friendly screen with the date, and nothing recorded.
    days_pass(server.db_url, invite["participant"], 1)
    before = session_count(server.db_url, invite["participant"])
    early = context.new_page()
    early.goto(invite["join_url"])
    waiting = Participant(early, SLUG)
    waiting.wait_screen("programme_wait")
    assert early.locator("[data-testid=programme-early]").is_visible()
    assert shows_day(early, today + timedelta(days=1)), "the early-return screen does not give the date"
    early_audit = Audit(waiting)
    early_audit.check("early return")
    assert session_count(server.db_url, invite["participant"]) == before
    early.close()

    for number in (2, 3):
        days_pass(server.db_url, invite["participant"], 1 if number == 2 else 2)
        page.goto(invite["join_url"])
        play_session(participant, server, number, audit)
    assert not page.locator("[data-testid=next-due]").count(), "the last session still announces another"

    over = context.new_page()
    over.goto(invite["join_url"])
    after = Participant(over, SLUG)
    after.wait_screen("programme_wait")
    wait_until(over, "() => !!document.querySelector('[data-testid=programme-over]')")
    over_audit = Audit(after)
    over_audit.check("after the programme")
    assert session_count(server.db_url, invite["participant"]) == 3
    probed = read_session(server.db_url, participant.token())  # the last session's log
    assert [a["correct"] for a in probed.of("probe_answered")] == [True]
    assert probed.of("outcome")[0]["iteration"] == 1  # the probe was no training trial
    for checked in (audit, early_audit, over_audit):
        checked.assert_clean()

    # The clinic's dashboard: the participant's adherence and the programme's.
    dashboard = context.new_page()
    dashboard.goto(f"{server.base}/app/dashboard.html#/study/{SLUG}")
    dashboard.fill("#username", "clinic")
    dashboard.fill("#password", PASSWORD)
    dashboard.keyboard.press("Enter")
    wait_until(dashboard, "() => !!document.querySelector('[data-testid=adherence] tbody tr')")
    row = dashboard.locator("[data-testid=adherence] tbody tr").first.inner_text().split("\t")
    assert row[:7] == [invite["participant"], "3", "0", "0", "0", "100 %", "programme over"], row
    assert "Programme adherence: 100 %" in dashboard.locator("[data-testid=programme-adherence]").inner_text()
    assert not participant.failures() and not waiting.failures() and not after.failures()
    assert [e for e in participant.console_errors if e.startswith("uncaught")] == []
