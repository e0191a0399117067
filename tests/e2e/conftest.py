"""Fixtures of the end-to-end tests: a built web app, a real ``babblelab serve`` on a
fresh SQLite file, studies created with ``babblelab study create`` (run in the test process),
and Debian's headless Chromium driven by Playwright (never a downloaded browser).

Nothing here is mocked: the browser talks HTTP to the server subprocess, and the
tests read what the server committed from the same database URL.
"""

from __future__ import annotations

import io
import os
import shutil
import socket
import subprocess
import time
from collections.abc import Iterator
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import httpx
import pytest
from e2e_support import AXE_JS, BABBLELAB, CHROMIUM, CHROMIUM_ARGS, Server, Study, listens_on

from babblelab import cli

REPO_ROOT = Path(__file__).resolve().parents[2]
WEB_DIR = REPO_ROOT / "web"
APP_INDEX = REPO_ROOT / "src" / "babblelab" / "server" / "static" / "app" / "index.html"
SCREENSHOTS = REPO_ROOT / "artifacts" / "screenshots"

# One condition per study, so each test knows its condition without peeking at the
# allocation; six trials keep a keyboard session to ~30 s in software WebGL.
STUDY_TOML = """
slug = "{slug}"
title = "End-to-end test study ({condition})"
seed = {seed}
language = "{language}"

[[conditions]]
name = "{condition}"
feedback = "{condition}"

[allocation]
method = "balanced"
block_size = 1

[end]
rule = "max_iterations"
max_iterations = {iterations}
min_iterations = 1

[ui]
caption = true

[questionnaires]
sam = true
likert = true
godspeed = {godspeed}
comments = true
"""

def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every test in this folder needs the browser; skip them all, with the reason, without it."""
    here = Path(__file__).parent
    missing = not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK))
    for item in items:
        if here in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.browser)
            if missing:
                item.add_marker(pytest.mark.skip(
                    reason=f"Debian chromium not found at {CHROMIUM} (apt-get install -y chromium; make test installs it)"))


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="session")
def built_app() -> Path:
    """The participant app's build; built with the README's commands only if it is missing."""
    if not APP_INDEX.is_file():
        npm = shutil.which("npm")
        if npm is None:
            pytest.fail("the web app is not built and npm is missing (see web/README.md)")
        if not (WEB_DIR / "node_modules").is_dir():
            subprocess.run([npm, "ci", "--no-audit", "--no-fund"], cwd=WEB_DIR, check=True)
        subprocess.run([npm, "run", "build"], cwd=WEB_DIR, check=True)
    assert APP_INDEX.is_file(), "npm run build did not write the app"
    assert AXE_JS.is_file(), f"axe-core is missing at {AXE_JS} (cd web && npm ci)"
    return APP_INDEX


def create_study(db_url: str, workdir: Path, slug: str, condition: str, iterations: int, seed: int,
                 godspeed: bool = False, language: str = "en", extra: str = "") -> Study:
    toml = STUDY_TOML.format(slug=slug, condition=condition, iterations=iterations, seed=seed,
                             godspeed=str(godspeed).lower(), language=language) + extra
    path = workdir / f"{slug}.toml"
    path.write_text(toml)
    # The command runs in this process: as a child it paid ~0.6 s of imports per study, nine of
    # them per worker. The server reads studies from the database, so it sees them either way.
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = cli.main(["study", "create", str(path), "--db", db_url])
    assert code == 0, err.getvalue()
    assert out.getvalue().strip().splitlines()[-1] == slug
    return Study(slug, condition, toml)


PICTURE_RGB = (255, 0, 255)  # a colour no built-in object has, so the robot's eye shows whether it sees the picture


def picture_objects(workdir: Path) -> str:
    """Objects of the picture study: the teddy brings its own picture (a magenta square with a white ring)."""
    from PIL import Image, ImageDraw

    (workdir / "objects").mkdir(exist_ok=True)
    picture = Image.new("RGB", (128, 128), PICTURE_RGB)
    ImageDraw.Draw(picture).ellipse((24, 24, 104, 104), outline="white", width=10)
    picture.save(workdir / "objects" / "teddy.png")
    return ('[[objects]]\nid = "cookie"\nlabel = "Cookie"\nkey = "1"\nsatisfies = "hunger"\n'
            '[[objects]]\nid = "drink"\nlabel = "Drink"\nkey = "2"\nsatisfies = "thirst"\n'
            '[[objects]]\nid = "teddy"\nlabel = "Teddy"\nkey = "3"\nsatisfies = "curiosity"\nimage = "objects/teddy.png"\n')


def wait_healthy(server: Server, timeout: float = 120.0) -> None:  # a loaded CI machine may take a minute
    port = int(server.base.rsplit(":", 1)[1])
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if server.process.poll() is not None:
            raise RuntimeError(f"babblelab serve exited: {server.log.read_text()[-3000:]}")
        try:
            if httpx.get(f"{server.base}/healthz", timeout=1.0).status_code == 200 and listens_on(server.process, port):
                return  # ours answered, not another process that took the port
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise RuntimeError(f"babblelab serve did not answer /healthz: {server.log.read_text()[-3000:]}")


@pytest.fixture(scope="session")
def server(built_app: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """``babblelab serve`` on a fresh SQLite file and a free loopback port, with its studies."""
    workdir = tmp_path_factory.mktemp("e2e")
    db_url = f"sqlite:///{workdir / 'babblelab.sqlite'}"
    studies = {
        # Any seeds pass: the screenshot test gives until every need has come up.
        "dot": create_study(db_url, workdir, "e2e-dot", "dot", 6, 5),
        "nondot": create_study(db_url, workdir, "e2e-nondot", "nondot", 6, 6),
        "shots": create_study(db_url, workdir, "e2e-shots", "dot", 24, 7),
        "godspeed": create_study(db_url, workdir, "e2e-godspeed", "dot", 2, 8, godspeed=True),
        # The seed paper's labs: Cergy and Gothenburg.
        "fr": create_study(db_url, workdir, "e2e-fr", "dot", 2, 9, godspeed=True, language="fr"),
        "sv": create_study(db_url, workdir, "e2e-sv", "nondot", 2, 10, godspeed=True, language="sv"),
        "picture": create_study(db_url, workdir, "e2e-picture", "dot", 2, 11, extra=picture_objects(workdir)),
    }
    port = free_port()
    log = workdir / "serve.log"
    env = {k: v for k, v in os.environ.items() if k != "BABBLELAB_DATABASE_URL"}
    env["PYTHONUNBUFFERED"] = "1"
    with log.open("ab") as sink:
        process = subprocess.Popen(
            [BABBLELAB, "serve", "--db", db_url, "--host", "127.0.0.1", "--port", str(port),
             "--audio-dir", str(workdir / "audio"), "--log-level", "warning", "--no-access-log"],
            cwd=workdir, env=env, stdout=sink, stderr=subprocess.STDOUT)
    srv = Server(f"http://127.0.0.1:{port}", db_url, workdir, process, log, studies)
    try:
        wait_healthy(srv)
        yield srv
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)


@pytest.fixture
def plain_study(server: Server) -> Study:
    """A study with Godspeed in plain words, created while the server runs (it reads studies from
    its database), so only the test that needs it pays for it. One round is enough to reach the
    questionnaires; [questionnaires] is the file's last table."""
    return create_study(server.db_url, server.workdir, "e2e-plain", "dot", 1, 12, godspeed=True,
                        extra='godspeed_wording = "plain"\n')


@pytest.fixture(scope="session")
def browser() -> Iterator[object]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        # launch() gives every browser a fresh temporary profile (user-data-dir).
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            yield chromium
        finally:
            chromium.close()


@pytest.fixture
def context(browser: object) -> Iterator[object]:
    """A fresh browser context (its own localStorage: a new participant) at a desktop size."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 900}, locale="en-GB")  # type: ignore[attr-defined]
    ctx.set_default_timeout(20_000)
    try:
        yield ctx
    finally:
        ctx.close()


@pytest.fixture(scope="session")
def screenshots() -> Path:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    return SCREENSHOTS
