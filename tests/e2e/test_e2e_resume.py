"""Nothing lost on reload, and reduced motion honoured, in a real browser.

A reload re-reads ``GET /api/session`` only, so the stored log must not change, and the
participant must land on the same prompt (same iteration, same word) after the new
"Tap to continue" that every page load needs before it may play sound.
"""

from __future__ import annotations

from typing import Any

import pytest

from e2e_support import Participant, SAM, Server, assert_stored, read_session, right_key, run_session

pytestmark = [pytest.mark.browser, pytest.mark.timeout(180)]


def start(server: Server, context: Any, slug: str) -> Participant:
    participant = Participant(context.new_page(), slug)
    participant.open(server.base)
    participant.consent()
    participant.instructions()
    participant.tap_to_start()
    return participant


def resume_after_reload(participant: Participant) -> None:
    participant.page.reload()
    participant.wait_screen("start")
    assert participant.page.locator("h1").inner_text() == "Welcome back"
    participant.tap_to_start("Tap to continue")


def caption(participant: Participant) -> str:
    return participant.page.locator(".caption").inner_text()


def test_reload_mid_session_resumes_at_the_same_iteration(server: Server, context: Any) -> None:
    study = server.studies["dot"]
    choose = right_key(server.db_url, study.toml)
    participant = start(server, context, study.slug)
    participant.wait_after_give(participant.give(choose(participant, 1)))

    # A reload while the prompt of iteration 2 waits: same prompt, nothing written.
    participant.wait_ready(2)
    word = participant.state()["word"]
    before = read_session(server.db_url, participant.token()).events
    resume_after_reload(participant)
    participant.wait_ready(2)
    assert participant.state()["word"] == word
    assert word in caption(participant)
    assert read_session(server.db_url, participant.token()).events == before

    # A reload while the feedback of iteration 2 plays: the give is committed, so the
    # resumed page shows iteration 3 and the give is not applied twice.
    reply = participant.give(choose(participant, 2))
    resume_after_reload(participant)
    participant.wait_ready(3)
    assert participant.state()["word"] == reply["next"]["word"]
    stored = read_session(server.db_url, participant.token())
    assert [o["iteration"] for o in stored.of("object_given")] == [1, 2]
    assert [o["iteration"] for o in stored.of("outcome")] == [1, 2]
    assert [b["iteration"] for b in stored.of("babbled")] == [1, 2, 3]
    assert [b["word"] for b in stored.of("babbled")][1:] == [word, reply["next"]["word"]]


def canvas_frames(participant: Participant, gap_ms: int = 600) -> tuple[bytes, bytes]:
    canvas = participant.page.locator("canvas.stage")
    first = canvas.screenshot()
    participant.page.wait_for_timeout(gap_ms)
    return first, canvas.screenshot()


def test_idle_robot_moves_without_reduced_motion(server: Server, context: Any) -> None:
    """The control for the next test: an idle robot breathes and looks around."""
    participant = start(server, context, server.studies["nondot"].slug)
    participant.wait_ready(1)
    first, second = canvas_frames(participant)
    assert first != second, "the idle robot should move (breathing, gaze)"


def test_reduced_motion_session_completes(server: Server, context: Any) -> None:
    study = server.studies["nondot"]
    page = context.new_page()
    page.emulate_media(reduced_motion="reduce")

    def reload_keeps_drafts(participant: Participant) -> None:
        # Questionnaire drafts survive a reload too (localStorage), then the run goes on.
        participant.choose_radio("fieldset:has(input[data-dimension=valence])", SAM["valence"])
        participant.page.reload()
        participant.wait_screen("sam")
        assert participant.page.locator("input[data-dimension=valence]:checked").get_attribute("value") == str(SAM["valence"])

    participant, _audit, replies, code = run_session(
        server.base, context, study.slug, right_key(server.db_url, study.toml), audit=False,
        on_sam=reload_keeps_drafts, page=page, on_trial=still_when_idle)
    assert participant.page.evaluate("matchMedia('(prefers-reduced-motion: reduce)').matches")
    assert_stored(read_session(server.db_url, participant.token()), replies, 6, code)


def still_when_idle(participant: Participant, iteration: int) -> None:
    if iteration == 1:
        first, second = canvas_frames(participant)
        assert first == second, "with prefers-reduced-motion the idle robot must keep still"
