"""A keyboard-only participant, axe-core and target-size checks, and a reader of what the
server committed. Shared by the end-to-end tests and ``bench/web.py``.

The participant never clicks: every action is Tab / Shift+Tab, Space, Enter, the arrow
keys or 1/2/3, as a person without a mouse would do it. Waiting uses the app's test hook
``window.__babblelab.state``, which only reports what the app shows.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from PIL import Image
from sqlalchemy import create_engine, text

from babblelab import i18n
from babblelab.study import parse_study
from babblelab.study.godspeed import GODSPEED_ITEMS
from server_helpers import days_pass, listens_on  # noqa: F401  (the e2e tests' one import line for their helpers)

BABBLELAB = str(Path(sys.executable).with_name("babblelab"))  # the installed entry point
AXE_JS = Path(__file__).resolve().parents[2] / "web" / "node_modules" / "axe-core" / "axe.min.js"
WCAG_TAGS = ["wcag2a", "wcag2aa", "wcag21a", "wcag21aa", "wcag22aa"]
CHROMIUM = os.environ.get("BABBLELAB_CHROMIUM", "/usr/bin/chromium")  # Debian's, never a downloaded one
# Flags that make Debian's chromium render WebGL headless on a machine without a GPU, and
# keep it from calling out to the network (refused here, many times a second).
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
]
MIN_TARGET_PX = 44
MAX_TABS = 25  # a screen with more stops than this would be a bug of its own


@dataclass
class Study:
    slug: str
    condition: str
    toml: str


@dataclass
class Server:
    base: str
    db_url: str
    workdir: Path
    process: subprocess.Popen[bytes]
    log: Path
    studies: dict[str, Study]

    def app_url(self, slug: str) -> str:
        return f"{self.base}/app/?study={slug}"


class Participant:
    """Drives one Playwright page through the participant flow by keyboard alone."""

    def __init__(self, page: Any, slug: str, language: str = "en"):
        self.page = page
        self.slug = slug
        # The words the participant is to read (and the buttons to press), from the catalogue.
        self.language = language
        self.text = i18n.catalogue(language)
        # Every HTTP reply and console error, so a test can assert that nothing failed
        # quietly (the app only warns on the console when, say, a sound cannot load).
        self.responses: list[tuple[str, int, str]] = []
        self.console_errors: list[str] = []
        page.on("response", lambda r: self.responses.append((r.url, r.status, r.headers.get("content-type", ""))))
        page.on("console", lambda m: self.console_errors.append(f"{m.text} ({m.location.get('url', '')})") if m.type in ("error", "warning") else None)
        page.on("pageerror", lambda e: self.console_errors.append(f"uncaught: {e}"))

    # Waiting --------------------------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        return self.page.evaluate("window.__babblelab.state")

    def wait_screen(self, screen: str, timeout: float = 20_000) -> None:
        wait_until(self.page, "s => window.__babblelab && window.__babblelab.state.screen === s",
                                    arg=screen, timeout=timeout)

    def wait_ready(self, iteration: int) -> None:
        """The trial screen shows ``iteration`` and accepts a give."""
        wait_until(self.page,
            "i => { const s = window.__babblelab.state; return s.screen === 'trial' && s.iteration === i && !s.busy; }",
            arg=iteration, timeout=30_000)

    # Keyboard ---------------------------------------------------------------------------------

    def focused(self) -> dict[str, Any]:
        return self.page.evaluate("""() => { const e = document.activeElement;
            return {tag: e.tagName.toLowerCase(), type: e.type || null, text: (e.textContent || '').trim(),
                    label: e.getAttribute('aria-label'), name: e.name || null}; }""")

    def tab_to(self, matches: str) -> dict[str, Any]:
        """Press Tab until the focused element matches the CSS selector ``matches``."""
        for _ in range(MAX_TABS):
            self.page.keyboard.press("Tab")
            if self.page.evaluate("sel => document.activeElement && document.activeElement.matches(sel)", matches):
                self.assert_focus_visible()
                return self.focused()
        raise AssertionError(f"Tab never reached {matches!r}; focus is on {self.focused()}")

    def press_button(self, name: str) -> None:
        """Tab to the button whose text is ``name`` and press Enter."""
        for _ in range(MAX_TABS):
            self.page.keyboard.press("Tab")
            focus = self.focused()
            if focus["tag"] == "button" and focus["text"] == name:
                self.assert_focus_visible()
                self.page.keyboard.press("Enter")
                return
        raise AssertionError(f"Tab never reached a button {name!r}; focus is on {self.focused()}")

    def assert_focus_visible(self) -> None:
        """A keyboard user must see where focus is: an outline of >= 2 px on the control, or on
        the picture card that an invisible (opacity 0) SAM radio covers."""
        width = self.page.evaluate("""() => { const e = document.activeElement;
            const shown = getComputedStyle(e).opacity === '0' ? e.nextElementSibling : e;
            const s = getComputedStyle(shown);
            return e.matches(':focus-visible') && s.outlineStyle !== 'none' ? parseFloat(s.outlineWidth) : 0; }""")
        assert width >= 2, f"no visible focus on {self.focused()}"

    def failures(self) -> list[tuple[str, int, str]]:
        """Replies of 400 or more, but the browser's own favicon probe."""
        return [r for r in self.responses if r[1] >= 400 and not r[0].endswith("/favicon.ico")]

    # The flow ---------------------------------------------------------------------------------

    def open(self, base_url: str) -> None:
        self.page.goto(f"{base_url}/app/?study={self.slug}")

    def consent(self) -> None:
        self.wait_screen("consent")
        self.tab_to("input[type=checkbox]")
        self.page.keyboard.press("Space")
        assert self.page.evaluate("document.activeElement.checked"), "Space did not tick the consent box"
        self.press_button(self.text["button.continue"])

    def instructions(self) -> None:
        self.wait_screen("instructions")
        self.press_button(self.text["button.continue"])

    def tap_to_start(self, label: str | None = None) -> None:
        self.wait_screen("start")
        self.press_button(label or self.text["start.button"])
        self.wait_screen("trial")

    def to_first_trial(self, base_url: str) -> None:
        """Open the study, consent, read the instructions and start: the first prompt, with the stage drawn."""
        self.open(base_url)
        self.consent()
        self.instructions()
        self.tap_to_start()
        self.wait_ready(1)
        wait_until(self.page, "() => window.__babblelab.firstFrameAt !== null")

    def give(self, key: str) -> dict[str, Any]:
        """Press 1/2/3 at the pending prompt; returns the server's reply as the app saw it."""
        before = self.state()
        iteration = before["iteration"]
        self.wait_ready(iteration)
        self.page.keyboard.press(key)
        wait_until(self.page,
            "i => { const o = window.__babblelab.state.lastOutcome; return o && o.iteration === i; }",
            arg=iteration, timeout=30_000)
        return self.state()["lastOutcome"]

    def wait_announced(self, message: str) -> None:
        """The aria-live region (#outcome) tells screen-reader users how the robot reacted."""
        wait_until(self.page, "m => document.getElementById('outcome').textContent === m", arg=message)

    def wait_after_give(self, reply: dict[str, Any]) -> None:
        """The feedback has finished: the next prompt, or the first questionnaire screen."""
        if reply["ended"]:
            wait_until(self.page, "() => window.__babblelab.state.screen !== 'trial'", timeout=30_000)
        else:
            self.wait_ready(reply["next"]["iteration"])

    def choose_radio(self, group_selector: str, value: int) -> None:
        """Tab into a radio group, then Space and arrows: selects ``value`` (1-based)."""
        self.tab_to(f"{group_selector} input[type=radio]")
        if not self.page.evaluate("document.activeElement.checked"):
            self.page.keyboard.press("Space")
        current = int(self.page.evaluate("document.activeElement.value"))
        step = "ArrowRight" if value > current else "ArrowLeft"
        for _ in range(abs(value - current)):
            self.page.keyboard.press(step)
        assert int(self.page.evaluate("document.activeElement.value")) == value
        assert self.page.evaluate("document.activeElement.checked")

    def sam(self, answers: dict[str, int]) -> None:
        self.wait_screen("sam")
        for dimension in ("valence", "arousal", "dominance"):
            self.choose_radio(f"fieldset:has(input[data-dimension={dimension}])", answers[dimension])
        self.press_button(self.text["button.continue"])

    def likert(self, answers: dict[str, int]) -> None:
        self.wait_screen("likert")
        for item, value in answers.items():
            self.choose_radio(f"fieldset:has(input[data-item={item}])", value)
        self.press_button(self.text["button.continue"])

    def godspeed_page_items(self) -> list[str]:
        return self.page.evaluate("""() => [...new Set([...document.querySelectorAll('input[data-item]')]
            .map((e) => e.dataset.item))]""")

    def godspeed(self, answers: dict[str, int], on_page: Any = None) -> list[list[str]]:
        """Every Godspeed page (one per series): its rows in their order, then Continue.
        ``on_page(number)`` runs on each page after the first; returns the items of each page."""
        pages = []
        self.wait_screen("godspeed")
        while self.state()["screen"] == "godspeed":
            if pages and on_page:
                on_page(len(pages) + 1)
            items = self.godspeed_page_items()
            for item in items:
                self.choose_radio(f"fieldset:has(input[data-item={item}])", answers[item])
            pages.append(items)
            self.press_button(self.text["button.continue"])
            wait_until(self.page, "first => !document.querySelector(`input[data-item='${first}']`)", arg=items[0])
        return pages

    def comments(self, text_: str) -> None:
        self.wait_screen("comments")
        self.tab_to("textarea")
        self.page.keyboard.type(text_)
        self.press_button(self.text["button.submit"])

    def completion_code(self) -> str:
        self.wait_screen("debrief")
        return self.page.locator("[data-testid=completion-code]").inner_text().strip()

    def token(self) -> str:
        token = self.page.evaluate("slug => localStorage.getItem('babblelab:token:' + slug)", self.slug)
        assert token, "the app kept no session token in localStorage"
        return token

    # Checks ---------------------------------------------------------------------------------

    def axe(self, axe_js: Path) -> list[dict[str, Any]]:
        """axe-core's WCAG 2.x A/AA violations of the page as it is now."""
        inject_axe(self.page, axe_js)
        return self.page.evaluate(
            "tags => axe.run(document, {runOnly: {type: 'tag', values: tags}})"
            ".then(r => r.violations.map(v => ({id: v.id, impact: v.impact, help: v.help,"
            " nodes: v.nodes.map(n => n.target.join(' ')).slice(0, 5)})))",
            WCAG_TAGS)

    def small_targets(self) -> tuple[int, list[dict[str, Any]]]:
        """(number of targets measured, those under 44x44 CSS px).

        A radio or checkbox wrapped in a <label> is hit anywhere on the label, so its
        target is the label's box; any other control is measured by its own box.
        """
        return self.page.evaluate(
            """min => {
              const controls = [...document.querySelectorAll('button, input[type=radio], input[type=checkbox], a[href]')]
                .filter(e => e.getClientRects().length > 0);
              const small = [];
              for (const e of controls) {
                const target = (e.matches('input') && e.closest('label')) || e;
                const r = target.getBoundingClientRect();
                if (r.width < min || r.height < min)
                  small.push({control: e.outerHTML.slice(0, 100), width: Math.round(r.width), height: Math.round(r.height)});
              }
              return [controls.length, small];
            }""",
            MIN_TARGET_PX)


def out_of_view(participant: Participant) -> list[dict[str, Any]]:
    """The caption, the object buttons and the stage where they are not wholly in the viewport
    (scrolled to the top), or where a button is under 44x44 CSS px."""
    return participant.page.evaluate(
        """min => { window.scrollTo(0, 0);
          const W = window.innerWidth, H = window.innerHeight;
          return [...document.querySelectorAll('.caption, .button.object, canvas.stage')].map(e => {
            const r = e.getBoundingClientRect();
            return {what: e.dataset.object || e.className, top: r.top, bottom: r.bottom, left: r.left, right: r.right,
                    small: e.matches('button') && (r.width < min || r.height < min)};
          }).filter(r => r.top < 0 || r.left < 0 || r.bottom > H || r.right > W || r.small); }""",
        MIN_TARGET_PX)


def canvas_frames(participant: Participant, gap_ms: int = 600) -> tuple[bytes, bytes]:
    """Two screenshots of the robot's canvas, ``gap_ms`` apart."""
    canvas = participant.page.locator("canvas.stage")
    first = canvas.screenshot()
    participant.page.wait_for_timeout(gap_ms)
    return first, canvas.screenshot()


# A whole session -------------------------------------------------------------------------------

SAM = {"valence": 4, "arousal": 2, "dominance": 5}
LIKERT = {"reaction_wanted": 5, "visual_wanted": 4, "audible_wanted": 3, "response_unwanted": 2, "appearance": 1}
COMMENT = "The robot nodded when it got a drink. Ünïcode ok?"
# Every score 1..5 appears, the series means differ, and the order is the screen's.
GODSPEED = {item.id: 1 + (number * 2) % 5 for number, item in enumerate(GODSPEED_ITEMS)}


class Audit:
    """Collects axe violations and small targets per screen, to report them all at once."""

    def __init__(self, participant: Participant):
        self.participant = participant
        self.screens: list[str] = []
        self.violations: dict[str, list[dict[str, Any]]] = {}
        self.small: dict[str, list[dict[str, Any]]] = {}
        self.measured = 0

    def check(self, name: str) -> None:
        self.screens.append(name)
        page = self.participant.page
        language = self.participant.language
        assert page.evaluate("document.documentElement.lang") == language, f"{name}: <html lang> is not {language}"
        if language != i18n.SOURCE_LANGUAGE:
            left = english_left(page.evaluate("document.body.innerText"), language)
            assert left == [], f"{name}: English left on a {language} page: {left}"
        found = self.participant.axe(AXE_JS)
        if found:
            self.violations[name] = found
        count, small = self.participant.small_targets()
        self.measured += count
        if small:
            self.small[name] = small

    def assert_clean(self) -> None:
        assert not self.violations, f"axe-core violations: {self.violations}"
        assert not self.small, f"targets under 44 px: {self.small}"


def english_left(shown: str, language: str) -> list[str]:
    """English catalogue wording (runs of 12 characters or more between placeholders) that the
    page shows although its own catalogue words it otherwise."""
    import re

    english, own = i18n.catalogue(i18n.SOURCE_LANGUAGE), i18n.catalogue(language)
    fragments = {part.strip() for key, value in english.items() if value != own[key]
                 for part in re.split(r"\{[a-z_]+\}", value)}
    return sorted(part for part in fragments if len(part) >= 12 and part in shown)


def run_session(base_url: str, context: Any, slug: str, choose: Any, audit: bool = True,
                on_sam: Any = None, on_trial: Any = None, page: Any = None, godspeed: bool = False,
                on_godspeed: Any = None, language: str = "en", shots: Path | None = None,
                on_godspeed_page: Any = None) -> tuple[Participant, Audit, list[dict[str, Any]], str]:
    """Consent to debrief by keyboard; ``choose(participant, iteration)`` returns the key to press.

    ``on_trial(participant, iteration)`` runs at each ready prompt, ``on_sam(participant)``
    on the manikin screen, ``on_godspeed(participant)`` on the first Godspeed page (shown when
    ``godspeed``: the study asks it) and ``on_godspeed_page(participant, number)`` on every
    Godspeed page, the first included; with ``audit`` every screen is checked by axe and for
    target sizes. The study is in ``language``; with ``shots`` the consent, instructions and
    debrief screens are saved there as ``<screen>-<language>.png``.
    """
    participant = Participant(page or context.new_page(), slug, language)
    checks = Audit(participant)
    check = checks.check if audit else (lambda name: None)

    def shoot(name: str) -> None:
        if shots is not None:
            participant.page.screenshot(path=str(shots / f"{name}-{language}.png"), full_page=True)

    participant.open(base_url)
    participant.wait_screen("consent")
    check("consent")
    shoot("consent")
    participant.consent()
    participant.wait_screen("instructions")
    check("instructions")
    shoot("instructions")
    participant.instructions()
    participant.wait_screen("start")
    check("start")
    participant.tap_to_start()
    replies = []
    iteration = 1
    while True:
        participant.wait_ready(iteration)
        if on_trial:
            on_trial(participant, iteration)
        if iteration == 1:
            check("trial")
        reply = participant.give(choose(participant, iteration))
        participant.wait_announced(participant.text["trial.happy" if reply["reward"] > 0 else "trial.sad"])
        if iteration == 1:
            check("feedback")  # the reply is in: status says happy/sad, the gesture plays
        replies.append(reply)
        participant.wait_after_give(reply)
        if reply["ended"]:
            break
        iteration = reply["next"]["iteration"]
    participant.wait_screen("sam")
    check("sam")
    if on_sam:
        on_sam(participant)
    participant.sam(SAM)
    participant.wait_screen("likert")
    check("likert")
    participant.likert(LIKERT)
    if godspeed:
        participant.wait_screen("godspeed")
        check("godspeed")
        if on_godspeed:
            on_godspeed(participant)
        each_page = on_godspeed_page or (lambda _participant, _number: None)
        each_page(participant, 1)

        def later_page(number: int) -> None:
            check(f"godspeed-{number}")
            each_page(participant, number)

        participant.godspeed(GODSPEED, on_page=later_page)
    participant.wait_screen("comments")
    check("comments")
    participant.comments(COMMENT)
    code = participant.completion_code()
    check("debrief")
    shoot("debrief")
    return participant, checks, replies, code


def assert_stored(stored: StoredSession, replies: list[dict[str, Any]], iterations: int, code: str,
                  godspeed: dict[str, int] | None = None) -> None:
    """Every trial once, the answers as entered (Godspeed's only where asked) and one valid
    256x256 PNG per trial."""
    assert stored.status == "done"
    assert stored.completion_code == code
    for kind in ("need_expressed", "babbled", "object_given", "outcome"):
        assert [d["iteration"] for d in stored.of(kind)] == list(range(1, iterations + 1)), kind
    outcomes = stored.of("outcome")
    assert [(o["reward"], o["expression"]) for o in outcomes] == [(r["reward"], r["expression"]) for r in replies]
    ended = stored.of("session_ended")
    assert len(ended) == 1 and ended[0]["reason"] == "max_iterations"
    answers = stored.of("questionnaire_answered")
    assert len(answers) == 1
    assert answers[0]["sam"] == SAM
    assert answers[0]["likert"] == LIKERT
    assert answers[0]["comments"] == COMMENT
    assert answers[0].get("godspeed") == godspeed
    # The export's reaction_time_ms comes only from the client: time from the prompt to the choice.
    times = [g["reaction_time_ms"] for g in stored.of("object_given")]
    assert all(isinstance(t, (int, float)) and 0 < t < 60_000 for t in times), f"reaction times {times}"
    views = [g["view"] for g in stored.of("object_given")]
    assert all(v and v["kind"] == "image" for v in views), views
    for view in views:
        assert png_size(stored.images[view["sha256"]]) == (256, 256)
    assert [seq for seq, _, _ in stored.events] == list(range(len(stored.events))), "seq must be dense"


# What the server committed ---------------------------------------------------------------------

@dataclass
class StoredSession:
    id: str
    condition: str
    status: str
    completion_code: str | None
    events: list[tuple[int, str, dict[str, Any]]]
    images: dict[str, bytes]

    def of(self, kind: str) -> list[dict[str, Any]]:
        return [data for _, k, data in self.events if k == kind]

    def latest_need(self) -> str:
        return self.of("need_expressed")[-1]["need"]


def _json(value: Any) -> Any:
    return json.loads(value) if isinstance(value, str) else value


def read_session(db_url: str, token: str) -> StoredSession:
    """The session behind a participant token, read with plain SQL from the server's database."""
    engine = create_engine(db_url)
    try:
        with engine.connect() as db:
            row = db.execute(text("SELECT id, condition, status, completion_code FROM sessions WHERE token_hash = :h"),
                             {"h": hashlib.sha256(token.encode()).hexdigest()}).one()
            events = [(seq, kind, _json(data)) for seq, kind, data in db.execute(
                text("SELECT seq, type, data FROM events WHERE session_id = :s ORDER BY seq"), {"s": row.id})]
            wanted = {(d.get("view") or {}).get("sha256") for _, k, d in events if k == "object_given"} - {None}
            images = {sha: bytes(data) for sha, data in db.execute(
                text("SELECT sha256, data FROM images")) if sha in wanted}
        return StoredSession(row.id, row.condition, row.status, row.completion_code, events, images)
    finally:
        engine.dispose()


def png_size(data: bytes) -> tuple[int, int]:
    """Decode fully (not just the header): a truncated PNG must fail here."""
    with Image.open(io.BytesIO(data)) as image:
        assert image.format == "PNG"
        image.load()
        return image.size


# Choosing what to give -------------------------------------------------------------------------

def keys_by_need(study_toml: str) -> dict[str, str]:
    """The key (1/2/3) of the object that satisfies each need, from the study's own config."""
    return {o.satisfies: o.key for o in parse_study(study_toml).objects}


def right_key(db_url: str, study_toml: str):
    """A chooser that gives what the robot needs: the need is never shown, so read it from the log."""
    keys = keys_by_need(study_toml)

    def choose(participant: Participant, _iteration: int) -> str:
        return keys[read_session(db_url, participant.token()).latest_need()]

    return choose


def wrong_key(db_url: str, study_toml: str, participant: Participant) -> str:
    keys = keys_by_need(study_toml)
    need = read_session(db_url, participant.token()).latest_need()
    return next(k for n, k in keys.items() if n != need)


def inject_axe(page: Any, axe_js: Path) -> None:
    """axe-core into the page as a function body: the pages' Content-Security-Policy (rightly)
    refuses a <script> tag that Playwright would add, but not code run through DevTools."""
    if not page.evaluate("typeof window.axe !== 'undefined'"):
        page.evaluate("() => {" + axe_js.read_text() + "\n}")


class StayingNavigation:
    """The page's own navigations to ``pattern`` (a panel's return address), each answered at once
    with 204 No Content, so the page stays on the screen that navigated, however long the test
    takes to read it. (A route held unanswered leaves the page mid-navigation, where Playwright's
    evaluate waits until the test's time limit.)"""

    def __init__(self, page: Any, pattern: str):
        self.page = page
        self.requests: list[Any] = []
        page.route(pattern, self._answer)

    def _answer(self, route: Any) -> None:
        self.requests.append(route.request)
        route.fulfill(status=204)

    def first(self, timeout_s: float = 20.0) -> Any:
        """The first such navigation request, waited for (Playwright answers routes while it waits)."""
        for _ in range(int(timeout_s * 10)):
            if self.requests:
                assert self.requests[0].is_navigation_request(), "the page fetched the address instead of going there"
                return self.requests[0]
            self.page.wait_for_timeout(100)
        raise AssertionError(f"the page did not go to the address in {timeout_s} s")


def wait_until(page: Any, function_js: str, arg: Any = None, timeout: float = 30_000) -> Any:
    """Playwright's wait_for_function without its in-page eval, which the app's
    Content-Security-Policy (no 'unsafe-eval') refuses: the predicate is polled every animation
    frame inside one evaluate, whose source DevTools compiles, so the policy does not apply."""
    return page.evaluate(
        "([arg, timeout]) => new Promise((resolve, reject) => {"
        f" const predicate = {function_js};"
        " const deadline = Date.now() + timeout;"
        " const tick = () => { let value;"
        "  try { value = predicate(arg); } catch (error) { reject(error); return; }"
        "  if (value) resolve(value);"
        "  else if (Date.now() > deadline) reject(new Error('timed out after ' + timeout + ' ms'));"
        "  else requestAnimationFrame(tick); };"
        " tick(); })",
        [arg, timeout])
