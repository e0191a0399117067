"""A participant completes whole sessions in a real Chromium against a real server, by
keyboard alone, and the database then holds every trial, the answers and the images.

Accessibility is checked on the way: axe-core (WCAG 2.0-2.2 A/AA) on every screen of
the flow, and every button, radio and checkbox is at least 44x44 CSS px.
"""

from __future__ import annotations

import csv
import re
import subprocess
from pathlib import Path
from statistics import fmean
from typing import Any

import pytest
from e2e_support import (
    AXE_JS,
    BABBLELAB,
    COMMENT,
    GODSPEED,
    LIKERT,
    SAM,
    Audit,
    Participant,
    Server,
    Study,
    assert_stored,
    canvas_frames,
    read_session,
    right_key,
    run_session,
    wrong_key,
)

from babblelab import i18n
from babblelab.dataset import find_table
from babblelab.study.godspeed import GODSPEED_ITEMS, GODSPEED_SERIES

pytestmark = [pytest.mark.browser, pytest.mark.timeout(180)]


def assert_nothing_failed(participant: Participant, stored: Any) -> None:
    """No failed request and no console error; every word and feedback sound was served as WAV."""
    assert participant.failures() == []
    # Not app errors: the browser's favicon probe, and SwiftShader's performance note on the
    # robot eye's synchronous readPixels (one 256x256 read per trial, by design).
    errors = [e for e in participant.console_errors
              if not e.endswith("/favicon.ico)") and "GPU stall due to ReadPixels" not in e]
    assert errors == [], "\n".join(errors)
    audio = {url.split("/api/audio/", 1)[1]: (status, kind) for url, status, kind in participant.responses if "/api/audio/" in url}
    words = {f"word/{b['word']}.wav" for b in stored.of("babbled")}
    sounds = {f"feedback/{o['sound'] or o['expression']}.wav" for o in stored.of("outcome")}
    for name in words | sounds:
        assert name in audio, f"the app never fetched {name}"
        assert audio[name][0] == 200 and audio[name][1].startswith("audio/"), (name, audio[name])


def assert_exported(server: Server, slug: str, stored: Any, out: Path) -> dict[str, str]:
    """The tidy export (``babblelab export``) carries the browser's trials and answers; returns
    the session's row of questionnaires.csv."""
    done = subprocess.run([BABBLELAB, "export", slug, "--db", server.db_url, "--out", str(out / "export")],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    trials = [t for t in csv.DictReader(find_table(out / "export", "trials").open()) if t["session"] == stored.id]
    given = stored.of("object_given")
    assert [(t["iteration"], t["object"]) for t in trials] == [(str(g["iteration"]), g["object"]) for g in given]
    assert [float(t["reaction_time_ms"]) for t in trials] == [g["reaction_time_ms"] for g in given]
    answers = [a for a in csv.DictReader(find_table(out / "export", "questionnaires").open()) if a["session"] == stored.id]
    assert len(answers) == 1
    assert (answers[0]["sam_valence"], answers[0]["likert_appearance"], answers[0]["comments"]) == (
        str(SAM["valence"]), str(LIKERT["appearance"]), COMMENT)
    return answers[0]


def test_dot_session_by_keyboard(server: Server, context: Any, screenshots: Path, tmp_path: Path) -> None:
    """Every give is right, so every outcome must be the need's own DOT expression."""
    study = server.studies["dot"]

    def shoot(participant: Participant) -> None:
        participant.page.screenshot(path=str(screenshots / "manikin.png"), full_page=True)

    participant, audit, replies, code = run_session(server.base, context, study.slug,
                                                    right_key(server.db_url, study.toml), on_sam=shoot,
                                                    shots=screenshots)
    stored = read_session(server.db_url, participant.token())
    assert stored.condition == "dot"
    assert_stored(stored, replies, 6, code)
    # DOT: every right give gets the need's own expression.
    mapping = {"hunger": "happy_arms", "thirst": "head_nod", "curiosity": "antenna_wag"}
    for need, outcome in zip(stored.of("need_expressed"), stored.of("outcome")):
        assert outcome["reward"] == 1 and outcome["expression"] == mapping[need["need"]]
    assert audit.screens == ["consent", "instructions", "start", "trial", "feedback", "sam", "likert", "comments", "debrief"]
    assert audit.measured > 20
    audit.assert_clean()
    assert_nothing_failed(participant, stored)
    assert_exported(server, study.slug, stored, tmp_path)
    # The debrief survives a reload, with the same code (the server holds it).
    participant.page.reload()
    assert participant.completion_code() == code


def test_nondot_session_by_keyboard_with_reduced_motion(server: Server, context: Any) -> None:
    """Right and wrong gives alternate: sad for every wrong one, a positive expression otherwise.

    This participant's browser asks for reduced motion (one test for both, to keep the suite
    short): the idle robot keeps still, and the session still completes. SAM drafts survive
    a reload on the way.
    """
    study = server.studies["nondot"]
    right = right_key(server.db_url, study.toml)
    page = context.new_page()
    page.emulate_media(reduced_motion="reduce")

    def alternate(participant: Participant, iteration: int) -> str:
        return right(participant, iteration) if iteration % 2 else wrong_key(server.db_url, study.toml, participant)

    participant, audit, replies, code = run_session(server.base, context, study.slug, alternate, page=page,
                                                    on_trial=still_when_idle, on_sam=reload_keeps_drafts)
    assert participant.page.evaluate("matchMedia('(prefers-reduced-motion: reduce)').matches")
    # still_when_idle waited >= 600 ms at the first prompt before the key press: the reaction time
    # runs from the prompt to the choice, so it must include that wait.
    assert read_session(server.db_url, participant.token()).of("object_given")[0]["reaction_time_ms"] >= 600
    stored = read_session(server.db_url, participant.token())
    assert stored.condition == "nondot"
    assert_stored(stored, replies, 6, code)
    for outcome in stored.of("outcome"):
        if outcome["iteration"] % 2:
            assert outcome["reward"] == 1 and outcome["expression"] in {"happy_arms", "head_nod", "antenna_wag"}
        else:
            assert outcome["reward"] == -1 and outcome["expression"] == "sad"
    audit.assert_clean()
    assert_nothing_failed(participant, stored)


def still_when_idle(participant: Participant, iteration: int) -> None:
    # The control is in test_e2e_resume: without reduced motion the idle robot moves.
    if iteration == 1:
        first, second = canvas_frames(participant)
        assert first == second, "with prefers-reduced-motion the idle robot must keep still"


def reload_keeps_drafts(participant: Participant) -> None:
    """A choice on the manikin screen survives a reload (localStorage), then the run goes on."""
    participant.choose_radio("fieldset:has(input[data-dimension=valence])", SAM["valence"])
    participant.page.reload()
    participant.wait_screen("sam")
    assert participant.page.locator("input[data-dimension=valence]:checked").get_attribute("value") == str(SAM["valence"])


def audit_the_finish_screen(participant: Participant) -> None:
    """The finish screen (no questions, one Finish button) shows when the server asks for a
    questionnaire but the study names none; no real session is in that state, so its page is
    audited on the server's real reply with the study's questionnaire flags cleared, and the
    next reload goes back to the real flow."""
    page = participant.page

    def flags_cleared(route: Any) -> None:
        response = route.fetch()
        state = response.json()
        state["study"]["questionnaires"] = dict.fromkeys(state["study"]["questionnaires"], False)
        route.fulfill(response=response, json=state)

    page.route("**/api/session", flags_cleared)
    page.reload()
    participant.wait_screen("finish")
    assert page.locator("h1").inner_text() == participant.text["finish.heading"]
    audit = Audit(participant)
    audit.check("finish")
    audit.assert_clean()
    page.unroute("**/api/session", flags_cleared)
    page.reload()
    participant.wait_screen("sam")


@pytest.mark.timeout(300)
def test_godspeed_in_plain_words_by_keyboard(server: Server, context: Any, plain_study: Study) -> None:
    """A study with ``godspeed_wording = "plain"``: every Godspeed page shows the plain anchors of
    its items ("Quiet and still", not "Quiescent") and none of the published words they replace,
    passes axe and the target sizes, and the answers are stored against the same items."""
    study = plain_study
    text = i18n.catalogue(i18n.SOURCE_LANGUAGE)
    shown: dict[int, list[str]] = {}

    def plain_anchors_only(participant: Participant, number: int) -> None:
        items = participant.godspeed_page_items()
        shown[number] = items
        body = participant.page.evaluate("document.body.innerText")
        for item in items:
            for side in ("left", "right"):
                plain, published = text[f"godspeed_plain.{item}.{side}"], text[f"godspeed.{item}.{side}"]
                assert plain in body, (item, side, plain)
                if plain != published:
                    assert not re.search(rf"\b{re.escape(published)}\b", body), (item, side, published)

    participant, audit, replies, code = run_session(server.base, context, study.slug,
                                                    right_key(server.db_url, study.toml), godspeed=True,
                                                    on_sam=audit_the_finish_screen, on_godspeed_page=plain_anchors_only)
    audit.assert_clean()
    assert [item for number in sorted(shown) for item in shown[number]] == [item.id for item in GODSPEED_ITEMS]
    assert_stored(read_session(server.db_url, participant.token()), replies, 1, code, godspeed=GODSPEED)


@pytest.mark.timeout(300)  # five Godspeed pages, each checked by axe: slow in software WebGL on a loaded machine
def test_godspeed_session_by_keyboard(server: Server, context: Any, screenshots: Path, tmp_path: Path) -> None:
    """A study that asks Godspeed: after the Likert items, 24 semantic differentials on five
    pages (one per series) answered by keyboard, stored as entered, exported as items and series
    means. Every page passes axe and the target sizes; the first also narrowed to a phone,
    without sideways scrolling."""
    study = server.studies["godspeed"]

    def on_a_phone(participant: Participant) -> None:
        page = participant.page
        page.screenshot(path=str(screenshots / "godspeed.png"), full_page=True)
        page.set_viewport_size({"width": 390, "height": 844})
        try:
            assert participant.axe(AXE_JS) == []
            count, small = participant.small_targets()
            first_series = [item.id for item in GODSPEED_ITEMS if item.series == GODSPEED_SERIES[0].id]
            assert participant.godspeed_page_items() == first_series
            assert count >= 5 * len(first_series) and small == [], small
            assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")
            page.screenshot(path=str(screenshots / "godspeed-phone.png"), full_page=True)
        finally:
            page.set_viewport_size({"width": 1280, "height": 900})
        refused_until_complete(participant)

    participant, audit, replies, code = run_session(server.base, context, study.slug,
                                                    right_key(server.db_url, study.toml),
                                                    godspeed=True, on_godspeed=on_a_phone)
    pages = [f"godspeed-{number}" for number in range(2, len(GODSPEED_SERIES) + 1)]
    assert audit.screens == ["consent", "instructions", "start", "trial", "feedback", "sam", "likert", "godspeed",
                             *pages, "comments", "debrief"]
    audit.assert_clean()
    stored = read_session(server.db_url, participant.token())
    assert_stored(stored, replies, 2, code, godspeed=GODSPEED)
    assert_nothing_failed(participant, stored)
    row = assert_exported(server, study.slug, stored, tmp_path)
    assert {item.id: int(row[f"godspeed_{item.id}"]) for item in GODSPEED_ITEMS} == GODSPEED
    for series in GODSPEED_SERIES:
        expected = fmean(GODSPEED[i.id] for i in GODSPEED_ITEMS if i.series == series.id)
        assert abs(float(row[f"godspeed_{series.id}"]) - expected) < 1e-9, series.id


def refused_until_complete(participant: Participant) -> None:
    """Continue with a row unanswered stays on the screen, says so, and takes focus to that row."""
    page = participant.page
    page.get_by_role("button", name="Continue").focus()
    page.keyboard.press("Enter")
    assert participant.state()["screen"] == "godspeed"
    first_series = [item for item in GODSPEED_ITEMS if item.series == GODSPEED_SERIES[0].id]
    assert f"{len(first_series)} left" in page.locator(".form-error").inner_text()
    assert page.evaluate("document.activeElement.dataset.item") == GODSPEED_ITEMS[0].id
    page.locator("h1").focus()  # where the screen put focus on arrival: Tab reaches the first row next


def test_a_study_picture_is_what_the_robot_sees(server: Server, context: Any) -> None:
    """An object with the study's own picture stands on the table as that picture: the app
    fetches it from the server, and the robot's eye view of the give shows its colour."""
    from io import BytesIO

    from PIL import Image

    study = server.studies["picture"]
    participant, _audit, replies, _code = run_session(server.base, context, study.slug, lambda *_: "3", audit=False)
    fetched = [(url, status) for url, status, _kind in participant.responses if "/api/object-pictures/" in url]
    assert fetched and all(status == 200 for _url, status in fetched)
    stored = read_session(server.db_url, participant.token())
    views = [stored.images[g["view"]["sha256"]] for g in stored.of("object_given")]
    assert len(views) == len(replies) == 2
    for view in views:
        rgb = Image.open(BytesIO(view)).convert("RGB").tobytes()
        pixels = [rgb[i:i + 3] for i in range(0, len(rgb), 3)]
        magenta = sum(1 for r, g, b in pixels if r > 150 and b > 150 and g < 90)
        assert magenta / len(pixels) > 0.05, f"only {magenta} picture-coloured pixels in the robot's view"
    assert_nothing_failed(participant, stored)
