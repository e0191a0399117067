"""Screenshots for a reviewer, written to artifacts/screenshots/ by the end-to-end run:
the trial screen, the positive DOT expression of each need, the sad expression (the
manikin screen is taken by test_e2e_session). Each is taken while its gesture plays.

The robot's need is never shown to the participant, so the test reads it from the
latest ``need_expressed`` event and gives the right object (or, once, a wrong one).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from conftest import Server
from e2e_support import Participant, keys_by_need, read_session

pytestmark = [pytest.mark.browser, pytest.mark.timeout(180)]

DOT = {"hunger": "happy_arms", "thirst": "head_nod", "curiosity": "antenna_wag"}
# When to shoot, after the gesture's first frame: near each gesture's most telling pose
# (arms up; head down; antennas apart; head and antennas down), minus ~0.1 s capture lag.
SHOOT_AFTER_MS = {"happy_arms": 700, "head_nod": 150, "antenna_wag": 100, "sad": 900}
DURATION_MS = {"happy_arms": 2400, "head_nod": 1600, "antenna_wag": 2000, "sad": 2600}


def shoot_feedback(participant: Participant, key: str, path: Path) -> dict[str, Any]:
    """Give with ``key``; screenshot at the moment chosen for the expression that comes back."""
    page = participant.page
    participant.wait_ready(participant.state()["iteration"])
    before = page.evaluate("window.__babblelab.lastFeedbackFrameAt")
    reply = participant.give(key)
    page.wait_for_function("t => window.__babblelab.lastFeedbackFrameAt !== t", arg=before, timeout=20_000)
    expression = reply["expression"]
    started = page.evaluate("window.__babblelab.lastFeedbackFrameAt")
    page.wait_for_function("([t, ms]) => performance.now() - t >= ms", arg=[started, SHOOT_AFTER_MS[expression]])
    page.screenshot(path=str(path))
    # Proof the picture shows the gesture, not the rest pose after it.
    elapsed = page.evaluate("t => performance.now() - t", started)
    assert elapsed < DURATION_MS[expression], f"{expression} had ended ({elapsed:.0f} ms) when the screenshot was taken"
    assert page.locator(".trial-status").inner_text() == ("The robot is happy." if reply["reward"] > 0 else "The robot is sad.")
    return reply


def test_screenshots_of_trial_and_expressions(server: Server, context: Any, screenshots: Path) -> None:
    study = server.studies["shots"]
    keys = keys_by_need(study.toml)
    participant = Participant(context.new_page(), study.slug)
    participant.open(server.base)
    participant.consent()
    participant.instructions()
    participant.tap_to_start()
    participant.wait_ready(1)
    participant.page.wait_for_function("window.__babblelab.firstFrameAt !== null")
    participant.page.screenshot(path=str(screenshots / "trial.png"), full_page=True)

    wanted = {f"dot-{expression}-{need}" for need, expression in DOT.items()} | {"sad"}
    taken: set[str] = set()
    for _ in range(20):  # the robot expresses every need long before this
        if taken == wanted:
            break
        need = read_session(server.db_url, participant.token()).latest_need()
        name = f"dot-{DOT[need]}-{need}"
        if name in taken:  # this need is done: spend the trial on the sad one, or just move on
            name = "sad" if "sad" not in taken else "skip"
            key = next(k for n, k in keys.items() if n != need) if name == "sad" else keys[need]
        else:
            key = keys[need]
        reply = shoot_feedback(participant, key, screenshots / f"{name}.png")
        expected = "sad" if name == "sad" else DOT[need]
        assert reply["expression"] == expected
        if name != "skip":
            taken.add(name)
        participant.wait_after_give(reply)
    (screenshots / "skip.png").unlink(missing_ok=True)
    assert taken == wanted
