"""End to end, in Debian's Chromium against a real ``babblelab serve``: a Prolific-style link from
the first screen to the redirect back to the panel, a personal invite link that resumes after a
reload, a preview link made with the dashboard's button whose session stays out of the export,
and a withdrawal from the dashboard. Studies and the admin are made with the real CLI.
"""

from __future__ import annotations

import io
import subprocess
import zipfile
from collections.abc import Iterator
from urllib.parse import parse_qs, urlparse

import httpx
import pytest
from e2e_support import BABBLELAB, Participant, Server, StayingNavigation, keys_by_need, read_session, wait_until
from sqlalchemy import create_engine, text

PASSWORD = "an e2e admin passphrase"
STUDY = """
slug = "{slug}"
title = "Recruitment e2e ({slug})"
seed = {seed}

[[conditions]]
name = "dot"
feedback = "dot"

[end]
rule = "max_iterations"
max_iterations = 2
min_iterations = 1

[questionnaires]
sam = false
likert = false
godspeed = false
comments = false
{extra}
"""


def cli(*args: str, stdin: str | None = None) -> str:
    result = subprocess.run([BABBLELAB, *args], input=stdin, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return result.stdout


def make_study(server: Server, slug: str, seed: int, extra: str = "") -> str:
    toml = STUDY.format(slug=slug, seed=seed, extra=extra)
    path = server.workdir / f"{slug}.toml"
    path.write_text(toml, encoding="utf-8")
    assert cli("study", "create", str(path), "--db", server.db_url).strip() == slug
    return toml


@pytest.fixture(scope="module")
def admin(server: Server) -> Iterator[httpx.Client]:
    cli("admin", "create", "recruiter", "--password-stdin", "--db", server.db_url, stdin=PASSWORD + "\n")
    with httpx.Client(base_url=server.base, timeout=20) as client:
        token = client.post("/api/admin/login", json={"username": "recruiter", "password": PASSWORD}).json()["token"]
        client.headers["Authorization"] = f"Bearer {token}"
        yield client


class LinkParticipant(Participant):
    """A participant who arrives by a given link (the panel's, an invite, a preview)."""

    def __init__(self, page, slug: str, url: str):
        super().__init__(page, slug)
        self.url = url

    def open(self, base_url: str = "") -> None:
        self.page.goto(self.url)


def play_to_the_end(participant: LinkParticipant, server: Server, toml: str) -> None:
    """Consent, instructions, tap to start, then the right object every trial until the end."""
    keys = keys_by_need(toml)
    participant.consent()
    participant.instructions()
    participant.tap_to_start()
    while True:
        key = keys[read_session(server.db_url, participant.token()).latest_need()]
        reply = participant.give(key)
        participant.wait_after_give(reply)
        if reply["ended"]:
            return


def query(db_url: str, sql: str, **params) -> list[tuple]:
    engine = create_engine(db_url)
    try:
        with engine.connect() as db:
            return [tuple(row) for row in db.execute(text(sql), params)]
    finally:
        engine.dispose()


def test_a_prolific_link_from_the_first_screen_to_the_redirect(server: Server, context) -> None:
    slug = "e2e-prolific"
    extra = f"""
[recruitment]
provider = "prolific"
keep_params = ["STUDY_ID", "SESSION_ID"]
completion_url = "{server.base}/healthz?cc={{code}}"
"""
    toml = make_study(server, slug, 21, extra)
    link = f"{server.base}/app/?study={slug}&PROLIFIC_PID=pid-e2e-1&STUDY_ID=st-7&SESSION_ID=se-9"
    participant = LinkParticipant(context.new_page(), slug, link)
    participant.open()
    participant.wait_screen("consent")
    address = parse_qs(urlparse(participant.page.url).query)
    assert address == {"study": [slug]}, f"the panel's parameters stayed in the address: {address}"
    back = StayingNavigation(participant.page, "**/healthz?cc=*")  # the return screen stays while it is read
    play_to_the_end(participant, server, toml)
    code = participant.completion_code()
    button = participant.page.locator("[data-testid=return-button]")
    assert button.get_attribute("href") == f"{server.base}/healthz?cc={code}"
    assert "taken back to the study site" in participant.page.locator("[data-testid=return-note]").inner_text()
    assert back.first().url == f"{server.base}/healthz?cc={code}"  # by itself
    stored = query(server.db_url, "SELECT p.external_id, p.recruitment_params, s.completion_code FROM participants p "
                                  "JOIN sessions s ON s.participant_id = p.id WHERE s.study_id = "
                                  "(SELECT id FROM studies WHERE slug = :slug)", slug=slug)
    assert len(stored) == 1 and stored[0][0] == "pid-e2e-1" and stored[0][2] == code
    assert "st-7" in str(stored[0][1]) and "se-9" in str(stored[0][1])
    assert not participant.failures()

    # The same link again, finished: "already taken part", in words, with no way to start over.
    again = LinkParticipant(context.browser.new_context().new_page(), slug, link)
    again.open()
    wait_until(again.page, "() => document.querySelector('h1') && document.querySelector('h1').textContent === "
                           "'You have already taken part'")
    assert again.page.locator("button").count() == 0
    assert query(server.db_url, "SELECT count(*) FROM sessions WHERE study_id = (SELECT id FROM studies WHERE slug = :s)",
                 s=slug) == [(1,)]


def test_an_invite_link_resumes_after_a_reload_and_on_another_device(server: Server, context, admin) -> None:
    slug = "e2e-invite"
    toml = make_study(server, slug, 22)
    invite = admin.post(f"/api/admin/studies/{slug}/invites", json={"count": 1, "label": "e2e"}).json()["invites"][0]
    participant = LinkParticipant(context.new_page(), slug, invite["join_url"])
    participant.open()
    participant.wait_screen("consent")
    assert parse_qs(urlparse(participant.page.url).query) == {"study": [slug]}, "the invite code stayed in the address bar"
    participant.consent()
    participant.instructions()
    participant.tap_to_start()
    keys = keys_by_need(toml)
    first = read_session(server.db_url, participant.token())
    participant.wait_after_give(participant.give(keys[first.latest_need()]))
    participant.page.reload()  # the address has no code now: the stored token resumes
    participant.tap_to_start("Tap to continue")
    participant.wait_ready(2)
    assert read_session(server.db_url, participant.token()).id == first.id
    rows = query(server.db_url, "SELECT participant_id FROM sessions WHERE id = :s", s=first.id)
    assert rows == [(invite["participant"],)]

    # The personal link opened on another device: the same session, at the same trial.
    other = LinkParticipant(context.browser.new_context().new_page(), slug, invite["join_url"])
    other.open()
    other.tap_to_start("Tap to continue")
    other.wait_ready(2)
    assert read_session(server.db_url, other.token()).id == first.id
    assert not participant.failures() and not other.failures()


def test_a_preview_from_the_dashboard_button_is_marked_and_kept_out_of_the_export(server: Server, context, admin) -> None:
    slug = "e2e-preview"
    toml = make_study(server, slug, 23)
    dashboard = context.new_page()
    dashboard.goto(f"{server.base}/app/dashboard.html#/study/{slug}")
    dashboard.fill("#username", "recruiter")
    dashboard.fill("#password", PASSWORD)
    dashboard.keyboard.press("Enter")
    dashboard.locator("[data-testid=make-preview]").click()
    wait_until(dashboard, "() => document.querySelector('[data-testid=preview-link]').value.includes('preview=')")
    link = dashboard.locator("[data-testid=preview-link]").input_value()
    assert link.startswith(f"{server.base}/app/?study={slug}&preview=")

    participant = LinkParticipant(context.browser.new_context().new_page(), slug, link)
    participant.open()
    participant.wait_screen("consent")
    assert "PREVIEW" in participant.page.locator("[data-testid=preview-banner]").inner_text()
    assert parse_qs(urlparse(participant.page.url).query) == {"study": [slug]}
    play_to_the_end(participant, server, toml)
    participant.completion_code()
    assert participant.page.locator("[data-testid=preview-banner]").is_visible()
    session_id = read_session(server.db_url, participant.token()).id

    def exported(include_pilot: bool) -> str:
        reply = admin.get(f"/api/admin/studies/{slug}/export", params={"include_pilot": str(include_pilot).lower()})
        archive = zipfile.ZipFile(io.BytesIO(reply.content))
        return "".join(archive.read(name).decode() for name in archive.namelist() if "/pilot/" not in name)

    assert session_id not in exported(False)
    reply = admin.get(f"/api/admin/studies/{slug}/export", params={"include_pilot": "true"})
    archive = zipfile.ZipFile(io.BytesIO(reply.content))
    assert any(session_id in archive.read(name).decode() for name in archive.namelist() if "/pilot/" in name)
    assert not participant.failures()


def test_a_withdrawal_from_the_dashboard(server: Server, context, admin) -> None:
    slug = "e2e-withdraw"
    toml = make_study(server, slug, 24)
    participant = LinkParticipant(context.new_page(), slug, f"{server.base}/app/?study={slug}")
    participant.open()
    play_to_the_end(participant, server, toml)
    participant.completion_code()
    session_id = read_session(server.db_url, participant.token()).id
    pseudonym = query(server.db_url, "SELECT participant_id FROM sessions WHERE id = :s", s=session_id)[0][0]

    dashboard = context.browser.new_context().new_page()
    dashboard.goto(f"{server.base}/app/dashboard.html#/study/{slug}")
    dashboard.fill("#username", "recruiter")
    dashboard.fill("#password", PASSWORD)
    dashboard.keyboard.press("Enter")
    row = dashboard.locator("[data-testid=sessions] tr", has_text=session_id)
    assert row.locator("td").nth(7).inner_text().strip() == query(
        server.db_url, "SELECT completion_code FROM sessions WHERE id = :s", s=session_id)[0][0]
    dashboard.once("dialog", lambda dialog: dialog.accept())
    dashboard.locator(f"[data-withdraw='{pseudonym}']").click()
    wait_until(dashboard, "() => document.querySelector('[data-testid=study-status]').textContent.includes('withdrawn')")
    wait_until(dashboard, "() => document.querySelector('[data-testid=sessions]') === null")  # its only session is gone
    assert query(server.db_url, "SELECT count(*) FROM events WHERE session_id = :s", s=session_id) == [(0,)]
    assert query(server.db_url, "SELECT participant, sessions FROM withdrawals WHERE participant = :p", p=pseudonym) == [
        (pseudonym, 1)]
    archive = zipfile.ZipFile(io.BytesIO(admin.get(f"/api/admin/studies/{slug}/export").content))
    everything = "".join(archive.read(name).decode() for name in archive.namelist())
    assert session_id not in everything and pseudonym not in everything
