"""A French and a Swedish study, consent to debrief, in Chromium: every screen in the study's
language (its <html lang>, no English wording of the catalogue left on it) and clean by axe-core,
the answers stored as entered. The consent, instructions and debrief screens are saved in each
language for a reviewer (artifacts/screenshots/<screen>-<language>.png). The screens such a session
never shows are checked the same way: the loading screen, a preview link's banner, the return to a
recruitment panel and "already taken part", a stale tab's notice, and a programme's home, end of
session, early-return and after-the-programme screens; and the error screen of a broken link."""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import pytest
from e2e_support import (
    BABBLELAB,
    GODSPEED,
    Audit,
    Participant,
    Server,
    StayingNavigation,
    assert_stored,
    days_pass,
    read_session,
    right_key,
    run_session,
    wait_until,
)

from babblelab import i18n
from babblelab.server.previews import make_preview
from babblelab.store import open_store, repo
from babblelab.store.db import session_factory
from babblelab.study import parse_study
from babblelab.study.godspeed import GODSPEED_SERIES

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]


@pytest.mark.parametrize("language", ["fr", "sv"])
def test_a_study_runs_in_its_language_from_consent_to_debrief(server: Server, context: Any, screenshots: Path,
                                                               language: str) -> None:
    study = server.studies[language]
    text = i18n.catalogue(language)
    seen: dict[str, str] = {}

    def on_trial(participant: Any, iteration: int) -> None:
        page = participant.page
        seen[f"title {iteration}"] = page.locator("h1").inner_text()
        seen["objects"] = " | ".join(page.locator(".button.object").all_inner_texts())

    participant, audit, replies, code = run_session(server.base, context, study.slug, right_key(server.db_url, study.toml),
                                                    on_trial=on_trial, godspeed=True, language=language,
                                                    shots=screenshots)
    pages = [f"godspeed-{number}" for number in range(2, len(GODSPEED_SERIES) + 1)]
    assert audit.screens == ["consent", "instructions", "start", "trial", "feedback", "sam", "likert", "godspeed",
                             *pages, "comments", "debrief"]
    audit.assert_clean()
    # The round says how many there are (this study always has two), in the study's language.
    assert seen["title 1"] == text["trial.round_of"].format(round=1, total=2)
    assert seen["title 2"] == text["trial.round_of"].format(round=2, total=2)
    for key in ("object.cookie", "object.drink", "object.teddy"):
        assert text[key] in seen["objects"]
    page = participant.page
    assert page.locator("h1").inner_text() == text["debrief.heading"]
    assert text["debrief.text"] in page.locator(".study-text").inner_text()
    stored = read_session(server.db_url, participant.token())
    assert_stored(stored, replies, 2, code, godspeed=GODSPEED)
    for screen in ("consent", "instructions", "debrief"):
        assert (screenshots / f"{screen}-{language}.png").stat().st_size > 10_000


@pytest.mark.parametrize("language", ["en", "fr", "sv"])
def test_a_broken_link_is_answered_in_the_browsers_language(server: Server, browser: Any, language: str) -> None:
    """Before any study is known the app speaks the browser's language: a link to a study that
    does not exist shows the error screen in it, with its <html lang>, no English wording left
    (fr, sv) and clean by axe-core."""
    context = browser.new_context(viewport={"width": 1280, "height": 900}, locale={"en": "en-GB", "fr": "fr-FR",
                                                                                   "sv": "sv-SE"}[language])
    try:
        participant = Participant(context.new_page(), "no-such-study", language)
        participant.open(server.base)
        participant.wait_screen("error")
        audit = Audit(participant)
        audit.check("error")
        audit.assert_clean()
        assert participant.text["error.not_found"] in participant.page.evaluate("document.body.innerText")
    finally:
        context.close()


# The screens a session from consent to debrief never shows: arrival by a panel or preview link,
# a stale tab, a programme between its sessions, and the loading screen. Each is reached directly
# (sessions played over HTTP, the browser opened on the screen's own link) in one browser context
# per language, so the whole tour costs one robot render (the stale tab's trial).

# One round and no questionnaire: a session played over HTTP is one give.
ONE_ROUND_STUDY = """
slug = "{slug}"
title = "One round e2e"
seed = 41
language = "{language}"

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
"""
PANEL = """
[recruitment]
provider = "prolific"
completion_url = "{base}/panel-done?cc={{code}}"
"""
PROGRAMME = """
[programme]
sessions = 2
every_days = 2
window_days = 1
retention_trials = 1
"""


def register(server: Server, slug: str, toml: str) -> None:
    path = server.workdir / f"{slug}.toml"
    path.write_text(toml, encoding="utf-8")
    out = subprocess.run([BABBLELAB, "study", "create", str(path), "--db", server.db_url],
                         capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr


def with_store(db_url: str, work: Callable[[Any], Any]) -> Any:
    engine = open_store(db_url)
    try:
        with session_factory(engine)() as db, db.begin():
            return work(db)
    finally:
        engine.dispose()


def invite_code(db_url: str, slug: str) -> tuple[str, str]:
    """A personal link's code and its participant, made as the admin API makes them."""
    def make(db: Any) -> tuple[str, str]:
        code, participant = repo.create_invite(db, repo.study_by_slug(db, slug))
        return code, participant.id
    return with_store(db_url, make)


def play_over_http(client: httpx.Client, slug: str, body: dict[str, Any]) -> str:
    """Join, consent, answer any retention probe and give until the (one-round, questionnaire-free)
    session ends; its token."""
    token = join_consented(client, slug, body)
    auth = {"Authorization": f"Bearer {token}"}
    state = client.get("/api/session", headers=auth).json()
    while state["phase"] == "probe":
        client.post("/api/session/probe", headers=auth, json={"probe": state["probe"]["probe"], "object": "cookie"})
        state = client.get("/api/session", headers=auth).json()
    reply = client.post("/api/session/give", headers=auth,
                        json={"iteration": state["prompt"]["iteration"], "object": "cookie"}).json()
    assert reply["ended"], reply
    assert client.get("/api/session", headers=auth).json()["phase"] == "done"
    return token


def join_consented(client: httpx.Client, slug: str, body: dict[str, Any]) -> str:
    token = client.post(f"/api/studies/{slug}/join", json=body).json()["session_token"]
    assert client.post("/api/session/consent", headers={"Authorization": f"Bearer {token}"}, json={}).status_code == 200
    return token


def open_on(context: Any, url: str, slug: str, language: str, screen: str) -> tuple[Participant, Audit]:
    participant = Participant(context.new_page(), slug, language)
    participant.page.goto(url)
    participant.wait_screen(screen)
    return participant, Audit(participant)


def check_heading(participant: Participant, audit: Audit, name: str, key: str, **values: Any) -> None:
    wait_until(participant.page, "h => document.querySelector('h1') && document.querySelector('h1').textContent === h",
               arg=participant.text[key].format(**values))
    audit.check(name)


@pytest.mark.usefixtures("clear_of_midnight")  # its programme days are counted on the real clock
@pytest.mark.parametrize("language", ["fr", "sv"])
def test_every_other_screen_speaks_the_study_language(server: Server, browser: Any, language: str) -> None:
    panel_slug, programme_slug = f"e2e-panel-{language}", f"e2e-programme-{language}"
    register(server, panel_slug, ONE_ROUND_STUDY.format(slug=panel_slug, language=language)
             + PANEL.format(base=server.base))
    register(server, programme_slug, ONE_ROUND_STUDY.format(slug=programme_slug, language=language) + PROGRAMME)
    context = browser.new_context(viewport={"width": 1280, "height": 900},
                                  locale={"fr": "fr-FR", "sv": "sv-SE"}[language])
    context.set_default_timeout(20_000)
    audits: list[Audit] = []
    try:
        with httpx.Client(base_url=server.base, timeout=20) as client:
            audits += check_loading(server, context, panel_slug, language)
            audits += check_panel_screens(server, context, client, panel_slug, language)
            audits += check_stale_tab(server, context, client, language)
            audits += check_programme_screens(server, context, client, programme_slug, language)
    finally:
        context.close()
    for audit in audits:
        audit.assert_clean()
    assert [name for audit in audits for name in audit.screens] == [
        "loading", "preview banner", "return to the panel", "already taken part", "stale-tab notice",
        "programme home", "end of programme session 1", "early return", "retention probe",
        "retention probe answered", "after the programme"]


def check_loading(server: Server, context: Any, slug: str, language: str) -> list[Audit]:
    """The first screen, held there by keeping the study's answer back until it is checked."""
    held: list[Any] = []
    page = context.new_page()
    page.route(f"**/api/studies/{slug}/join", held.append)
    participant = Participant(page, slug, language)
    participant.open(server.base)
    participant.wait_screen("loading")
    audit = Audit(participant)
    check_heading(participant, audit, "loading", "loading.heading")
    assert held, "the app joined before showing its loading screen"
    held[0].continue_()
    participant.wait_screen("consent")
    page.close()
    return [audit]


def check_panel_screens(server: Server, context: Any, client: httpx.Client, slug: str, language: str) -> list[Audit]:
    """A preview link's banner; a finished panel session's return screen; the panel link again."""
    token = with_store(server.db_url, lambda db: make_preview(db, slug).token)
    preview, preview_audit = open_on(context, f"{server.app_url(slug)}&preview={token}", slug, language, "consent")
    banner = preview.page.locator("[data-testid=preview-banner]").inner_text()
    assert preview.text["preview.label"] in banner and preview.text["preview.text"] in banner
    preview_audit.check("preview banner")
    preview.page.close()

    session = play_over_http(client, slug, {"external_id": f"pid-{language}"})
    finished = Participant(context.new_page(), slug, language)
    back = StayingNavigation(finished.page, "**/panel-done?*")  # the return screen stays while it is checked
    finished.page.goto(f"{server.app_url(slug)}&token={session}")
    finished.wait_screen("debrief")
    finished_audit = Audit(finished)
    note = finished.page.locator("[data-testid=return-note]").inner_text()
    assert note == finished.text["debrief.return_note"].format(seconds=5)
    finished_audit.check("return to the panel")
    assert back.first().url.endswith(f"cc={read_session(server.db_url, session).completion_code}")  # by itself
    finished.page.close()

    again, again_audit = open_on(context, f"{server.app_url(slug)}&PROLIFIC_PID=pid-{language}", slug, language, "error")
    check_heading(again, again_audit, "already taken part", "taken_part.heading")
    assert again.page.locator("button").count() == 0
    again.page.close()
    return [preview_audit, finished_audit, again_audit]


def check_stale_tab(server: Server, context: Any, client: httpx.Client, language: str) -> list[Audit]:
    """The session goes on elsewhere (another client gives for round 1); this tab, still on round
    1, gives something else: refused, it says why in its live region and shows round 2."""
    study = server.studies[language]
    joined = client.post(f"/api/studies/{study.slug}/join", json={}).json()
    auth = {"Authorization": f"Bearer {joined['session_token']}"}
    assert client.post("/api/session/consent", headers=auth, json={}).status_code == 200
    tab = Participant(context.new_page(), study.slug, language)
    tab.page.goto(f"{server.app_url(study.slug)}&token={joined['session_token']}")
    tab.instructions()
    tab.tap_to_start()
    tab.wait_ready(1)
    objects = parse_study(study.toml).objects
    need = read_session(server.db_url, joined["session_token"]).latest_need()
    right = next(o for o in objects if o.satisfies == need)
    assert client.post("/api/session/give", headers=auth, json={"iteration": 1, "object": right.id}).status_code == 200
    tab.page.keyboard.press(next(o.key for o in objects if o.id != right.id))
    tab.wait_ready(2)
    notice = f"{tab.text['resync.moved_on']} {tab.text['resync.now_trial']}"
    wait_until(tab.page, "t => document.getElementById('notice').textContent === t", arg=notice)
    audit = Audit(tab)
    audit.check("stale-tab notice")
    tab.page.close()
    return [audit]


def check_programme_screens(server: Server, context: Any, client: httpx.Client, slug: str, language: str) -> list[Audit]:
    """Home, the end of session 1, back too early, session 2's retention probe, and after the programme;
    sessions played over HTTP."""
    code, participant = invite_code(server.db_url, slug)
    link = f"{server.app_url(slug)}&invite={code}"
    home, home_audit = open_on(context, link, slug, language, "home")
    check_heading(home, home_audit, "programme home", "programme.heading", session=1, of=2)
    home.page.close()

    session = play_over_http(client, slug, {"invite": code})
    ended, ended_audit = open_on(context, f"{server.app_url(slug)}&token={session}", slug, language, "debrief")
    assert ended.page.locator("[data-testid=next-due]").is_visible()
    ended_audit.check("end of programme session 1")
    ended.page.close()

    early, early_audit = open_on(context, link, slug, language, "programme_wait")
    check_heading(early, early_audit, "early return", "programme.early_heading")
    early.page.close()

    days_pass(server.db_url, participant, 2)
    probe_audit = check_retention_probe(server, context, join_consented(client, slug, {"invite": code}), slug, language)
    play_over_http(client, slug, {"invite": code})  # session 2 again: its round
    over, over_audit = open_on(context, link, slug, language, "programme_wait")
    check_heading(over, over_audit, "after the programme", "programme.over_heading")
    over.page.close()
    return [home_audit, ended_audit, early_audit, probe_audit, over_audit]


def check_retention_probe(server: Server, context: Any, token: str, slug: str, language: str) -> Audit:
    """Session 2 opens with its retention probe; given an object, the page says only that the answer is saved."""
    probe, audit = open_on(context, f"{server.app_url(slug)}&token={token}", slug, language, "home")
    probe.press_button(probe.text["programme.start"])
    probe.instructions()
    probe.tap_to_start()
    check_heading(probe, audit, "retention probe", "probe.title", probe=1, of=1)
    probe.page.keyboard.press("1")
    wait_until(probe.page, "t => document.querySelector('.trial-status')?.textContent.includes(t)",
               arg=probe.text["probe.noted"])
    audit.check("retention probe answered")
    probe.page.close()
    return audit
