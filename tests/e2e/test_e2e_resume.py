"""Nothing lost or repeated, in a real browser: reloads, double presses, a second tab, lost replies.

A reload re-reads ``GET /api/session`` only, so the stored log must not change, and the
participant must land on the same prompt (same iteration, same word) after the new
"Tap to continue" that every page load needs before it may play sound.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import pytest
from e2e_support import AXE_JS, Participant, Server, canvas_frames, out_of_view, read_session, right_key, wait_until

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


def gives_sent(participant: Participant) -> list[int]:
    return [status for url, status, _ in participant.responses if url.endswith("/api/session/give")]


def test_reload_double_press_and_second_tab_apply_each_give_once(server: Server, context: Any) -> None:
    study = server.studies["dot"]
    choose = right_key(server.db_url, study.toml)
    participant = start(server, context, study.slug)
    participant.wait_ready(1)
    # The control for the reduced-motion test: without it an idle robot breathes and looks around.
    first, second = canvas_frames(participant)
    assert first != second, "the idle robot should move (breathing, gaze)"

    # 1 then 2 at once: the second press comes while the first give is under way and is ignored.
    participant.page.keyboard.press("1")
    participant.page.keyboard.press("2")
    participant.wait_ready(2)
    assert gives_sent(participant) == [200]
    stored = read_session(server.db_url, participant.token())
    assert [(g["iteration"], g["object"]) for g in stored.of("object_given")] == [(1, "cookie")]

    # A reload while the prompt of iteration 2 waits: same prompt, nothing written.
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

    # The same link in a second tab (same localStorage, so the same session). The first tab
    # answers iteration 3; the second, still showing it, gives another object: it is refused,
    # nothing is stored, and the stale tab catches up with the next prompt.
    second = Participant(context.new_page(), study.slug)
    second.open(server.base)
    second.tap_to_start("Tap to continue")
    second.wait_ready(3)
    participant.wait_after_give(participant.give("3"))
    second.page.keyboard.press("2")
    second.wait_ready(4)
    assert second.state()["word"] == participant.state()["word"]
    # Refused (409), so the stale tab shows no feedback: the robot's reaction was to the teddy.
    assert gives_sent(second) == [409]
    assert second.state()["lastOutcome"] is None
    stored = read_session(server.db_url, participant.token())
    assert [(g["iteration"], g["object"]) for g in stored.of("object_given")][2:] == [(3, "teddy")]
    assert len(stored.of("outcome")) == 3 and len(stored.of("babbled")) == 4


def notice(participant: Participant) -> str:
    return participant.page.locator("#notice").inner_text().strip()


def wait_notice(participant: Participant, text: str) -> None:
    wait_until(participant.page, "t => document.getElementById('notice').textContent === t", arg=text)


STALE_NOTICE = "This session went on in another window. "


def test_a_stale_tab_says_why_it_moved_on_and_gives_nothing_twice(server: Server, browser: Any, screenshots: Path) -> None:
    """Two pages on one session (the same localStorage, so the same token), in a 2-round study.
    Whichever page is behind gives another object for a round the other page answered: refused
    (409), it says so in its live region, politely, and continues where the session is: the
    pending prompt, or the questionnaire after the last round. Each round is stored once.

    Phone-sized windows: two robots render at once in software WebGL, and small canvases keep
    that quick; the notice must also leave the phone's trial screen unscrolled."""
    context = browser.new_context(viewport={"width": 390, "height": 844}, device_scale_factor=1)
    try:
        check_stale_tabs(server, context, screenshots)
    finally:
        context.close()


def check_stale_tabs(server: Server, context: Any, screenshots: Path) -> None:
    study = server.studies["godspeed"]
    ahead = start(server, context, study.slug)
    ahead.wait_ready(1)
    behind = Participant(context.new_page(), study.slug)
    behind.open(server.base)
    behind.tap_to_start()
    behind.wait_ready(1)

    first = ahead.give("1")  # round 1: the cookie (stored once the reply is in; its feedback may play on)
    behind.page.keyboard.press("2")  # round 1 again, from the page that still shows it: the drink
    behind.wait_ready(2)
    wait_notice(behind, STALE_NOTICE + "Here is where it is now.")
    live = behind.page.locator("#notice")
    assert (live.get_attribute("role"), live.get_attribute("aria-live")) == ("status", "polite")
    assert behind.state()["word"] == first["next"]["word"] and first["next"]["word"] in caption(behind)
    assert behind.state()["lastOutcome"] is None, "a refused give must show no feedback"
    assert notice(ahead) == ""
    assert out_of_view(behind) == [] and behind.axe(AXE_JS) == []
    behind.page.screenshot(path=str(screenshots / "stale-tab-notice.png"))

    # Round 2 from the page that caught up: the notice goes with its next give.
    reply = behind.give("1")
    assert notice(behind) == "" and reply["ended"]
    ahead.wait_ready(2)
    ahead.page.keyboard.press("3")  # now the first page is behind, and the trials are over
    ahead.wait_screen("sam")
    wait_notice(ahead, STALE_NOTICE + "All the rounds are done, so here are the questions.")

    assert gives_sent(behind) == [409, 200] and gives_sent(ahead) == [200, 409]
    stored = read_session(server.db_url, ahead.token())
    assert [(g["iteration"], g["object"]) for g in stored.of("object_given")] == [(1, "cookie"), (2, "cookie")]
    assert [o["iteration"] for o in stored.of("outcome")] == [1, 2]
    assert [b["iteration"] for b in stored.of("babbled")] == [1, 2]
    assert stored.status == "questionnaire"


def test_a_lost_reply_is_resent_unchanged_and_applied_once(server: Server, context: Any) -> None:
    """The give reaches the server but every reply is lost on the way back (the route fetches
    from the real server, then drops the answer). After the client's retries the app says the
    connection was lost; the participant presses another key, and the app resends the first
    choice, which the server answers from its log: one give stored, the first object."""
    study = server.studies["dot"]
    participant = start(server, context, study.slug)
    page = participant.page
    participant.wait_ready(1)
    reached: list[int] = []

    def drop_reply(route: Any) -> None:
        reached.append(route.fetch().status)  # the server has it
        route.abort("connectionreset")

    page.route("**/api/session/give", drop_reply)
    page.keyboard.press("1")
    status = page.locator(".trial-status")
    status.filter(has_text="The connection was lost").wait_for(timeout=30_000)
    assert "cookie" in status.inner_text()
    assert len(reached) > 1 and set(reached) == {200}, reached  # retried, each answered
    page.unroute("**/api/session/give")
    page.keyboard.press("2")  # a different key: the app must resend the cookie, not give a drink
    participant.wait_ready(2)
    stored = read_session(server.db_url, participant.token())
    assert [(g["iteration"], g["object"]) for g in stored.of("object_given")] == [(1, "cookie")]
    outcome = stored.of("outcome")[0]
    shown = participant.state()["lastOutcome"]
    assert (shown["iteration"], shown["reward"], shown["expression"]) == (1, outcome["reward"], outcome["expression"])


def test_a_give_for_an_answered_iteration_with_another_object_is_refused(server: Server) -> None:
    """What the stale second tab above needs from the server (HTTP only, so it costs no browser time).

    Only an identical resend may be answered from the log. A different object for an answered
    iteration comes from a stale tab; answering it 200 with the stored outcome makes that tab show
    the teddy's feedback after a cookie, as if the cookie had caused it (GiveResponse does not say
    which object it was for), which misleads a participant who is learning from feedback.
    """
    base = server.base
    token = httpx.post(f"{base}/api/studies/{server.studies['dot'].slug}/join", json={},
                       timeout=30).json()["session_token"]
    headers = {"Authorization": f"Bearer {token}"}
    assert httpx.post(f"{base}/api/session/consent", headers=headers, json={}, timeout=30).status_code == 200
    teddy = {"iteration": 1, "object": "teddy"}
    first = httpx.post(f"{base}/api/session/give", headers=headers, json=teddy, timeout=30)
    resend = httpx.post(f"{base}/api/session/give", headers=headers, json=teddy, timeout=30)
    assert first.status_code == resend.status_code == 200 and resend.json() == first.json()
    other = httpx.post(f"{base}/api/session/give", headers=headers, json={"iteration": 1, "object": "cookie"},
                       timeout=30)
    assert other.status_code == 409, f"answered {other.status_code} {other.json()} for an object never given"
    assert len(read_session(server.db_url, token).of("object_given")) == 1
