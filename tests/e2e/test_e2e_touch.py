"""A phone: touch only, a narrow portrait screen. Targets stay >= 44 px, nothing scrolls
sideways, axe-core finds nothing, and a tap on an object's button gives that object."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from e2e_support import AXE_JS, Participant, Server, read_session

pytestmark = [pytest.mark.browser, pytest.mark.timeout(120)]


def no_sideways_scroll(participant: Participant) -> bool:
    return participant.page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")


def checked_screen(participant: Participant, screen: str) -> None:
    participant.wait_screen(screen)
    assert participant.axe(AXE_JS) == [], screen
    count, small = participant.small_targets()
    assert count > 0 and small == [], (screen, small)
    assert no_sideways_scroll(participant), screen


def test_phone_by_touch(server: Server, browser: Any, screenshots: Path) -> None:
    # Scale 1: the checks are in CSS px, and SwiftShader renders a quarter of the pixels of scale 2.
    context = browser.new_context(viewport={"width": 390, "height": 844}, device_scale_factor=1,
                                  is_mobile=True, has_touch=True)
    try:
        study = server.studies["nondot"]
        participant = Participant(context.new_page(), study.slug)
        page = participant.page
        participant.open(server.base)
        checked_screen(participant, "consent")
        page.get_by_label("I have read the information above and I agree to take part.").tap()
        page.get_by_role("button", name="Continue").tap()
        checked_screen(participant, "instructions")
        page.get_by_role("button", name="Continue").tap()
        checked_screen(participant, "start")
        page.get_by_role("button", name="Tap to start").tap()
        participant.wait_ready(1)
        checked_screen(participant, "trial")
        box = page.locator("canvas.stage").bounding_box()
        assert box and abs(box["width"] - box["height"]) < 2, "the stage should be square on a phone"
        page.screenshot(path=str(screenshots / "phone-trial.png"), full_page=True)
        page.get_by_role("button", name="Drink", exact=True).tap()
        participant.wait_ready(2)
        given = read_session(server.db_url, participant.token()).of("object_given")
        assert [(g["iteration"], g["object"]) for g in given] == [(1, "drink")]
    finally:
        context.close()
