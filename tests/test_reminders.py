"""E-mail reminders of a training programme, sent to a real SMTP server (aiosmtpd on a free loopback
port), on SQLite and PostgreSQL: once per planned session on its due day, never twice (not after a
restart either), in the study's language with no health information, and the address kept only
for that: never exported, gone on withdrawal and once the programme is over.
"""

from __future__ import annotations

import email
import email.policy
import re
import socket
from collections.abc import Iterator
from datetime import UTC, datetime
from email.message import Message
from pathlib import Path

import pytest
from aiosmtpd.controller import Controller
from aiosmtpd.smtp import AuthResult, LoginPassword

from babblelab import i18n
from babblelab.cli import main
from babblelab.server.reminders import PASSWORD_VARIABLE, Reminders, SmtpMailer, SmtpSettings, smtp_settings
from babblelab.store import contacts, open_store, repo
from babblelab.store.db import session_factory
from babblelab.store.export import export_study
from babblelab.store.models import ContactRow, ReminderRow
from server_helpers import (  # noqa: F401  (db_url is a fixture)
    BABBLELAB,
    app_client,
    bearer,
    create_admin,
    create_study,
    days_pass,
    db_url,
    row_counts,
)

# Their programme days are counted on the real clock.
pytestmark = pytest.mark.usefixtures("clear_of_midnight")

ADDRESS = "anna.svensson@example.se"
SENDER = "clinic@example.org"
STUDY = """
slug = "remind"
title = "Memory training for mild cognitive impairment"
seed = 5
language = "sv"

[end]
rule = "max_iterations"
max_iterations = 1
min_iterations = 1

[questionnaires]
sam = false
likert = false
comments = false

[programme]
sessions = 2
every_days = 2
window_days = 1
"""
# Words a reminder must never carry: the study's title and aim, the health condition.
HEALTH_WORDS = ("memory", "minne", "cognitive", "kognitiv", "dementia", "demens", "training", "träning")


class Inbox:
    """Keeps every message the SMTP server accepted."""

    def __init__(self) -> None:
        self.messages: list[tuple[list[str], Message]] = []

    async def handle_DATA(self, server, session, envelope) -> str:
        self.messages.append((list(envelope.rcpt_tos), email.message_from_bytes(envelope.content, policy=email.policy.default)))
        return "250 OK"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def accept_only(login: str, password: str):
    def authenticate(server, session, envelope, mechanism, auth_data) -> AuthResult:
        ok = isinstance(auth_data, LoginPassword) and (auth_data.login, auth_data.password) == (
            login.encode(), password.encode())
        return AuthResult(success=ok, handled=False)  # not handled: the server answers 535 itself
    return authenticate


@pytest.fixture
def smtp_server(request) -> Iterator[tuple[Inbox, int]]:
    """A real SMTP server; with ``indirect`` parametrisation (login, password) it requires AUTH."""
    inbox = Inbox()
    credentials = getattr(request, "param", None)
    options = {} if credentials is None else {
        "authenticator": accept_only(*credentials), "auth_required": True, "auth_require_tls": False}
    controller = Controller(inbox, hostname="127.0.0.1", port=free_port(), **options)
    controller.start()
    try:
        yield inbox, controller.port
    finally:
        controller.stop()


@pytest.fixture
def clinic(db_url, tmp_path):
    """The app with the programme study and a logged-in admin; ``client.service`` is its LiveService."""
    create_study(db_url, STUDY)
    username, password = create_admin(db_url)
    with app_client(db_url, tmp_path / "audio") as client:
        token = client.post("/api/admin/login", json={"username": username, "password": password}).json()["token"]
        client.admin = bearer(token)
        client.service = client.app.state.service
        yield client


def reminders(client, port: int, url: str | None = None, send_hour: int = 0) -> Reminders:
    """The server's reminder sweep, as `serve --smtp` builds it (a new one is a restarted server)."""
    return Reminders(client.service, SmtpMailer(smtp_settings(url or f"smtp://127.0.0.1:{port}", SENDER)),
                     send_hour=send_hour)


def invite(client, **body) -> dict:
    reply = client.post("/api/admin/studies/remind/invites", headers=client.admin, json={"count": 1, **body})
    assert reply.status_code == 200, reply.text
    return reply.json()["invites"][0]


def play_session(client, code: str) -> None:
    token = client.post("/api/studies/remind/join", json={"invite": code}).json()["session_token"]
    assert client.post("/api/session/consent", headers=bearer(token), json={}).status_code == 200
    iteration = client.get("/api/session", headers=bearer(token)).json()["prompt"]["iteration"]
    reply = client.post("/api/session/give", headers=bearer(token), json={"iteration": iteration, "object": "cookie"})
    assert reply.json()["ended"]


def stored(url: str, row) -> list[tuple]:
    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            if row is ContactRow:
                return [(r.participant_id, r.email) for r in db.query(ContactRow)]
            return [(r.participant_id, r.programme_session) for r in db.query(ReminderRow)]
    finally:
        engine.dispose()


def test_one_reminder_per_session_on_its_due_day_in_the_study_language(clinic, smtp_server, tmp_path) -> None:
    inbox, port = smtp_server
    person = invite(clinic, email=f"  {ADDRESS} ", label="room 4")
    sweep = reminders(clinic, port)
    assert sweep.sweep() == [f"{person['participant']}/1"]  # the programme starts the day of the invite
    assert reminders(clinic, port).sweep() == [] and sweep.sweep() == []  # a restart sends nothing again

    [(recipients, message)] = inbox.messages
    text = i18n.catalogue("sv")
    assert recipients == [ADDRESS] and message["To"] == ADDRESS and message["From"] == SENDER
    assert message["Subject"] == text["reminder.subject"].format(session=1, of=2)
    assert message["Content-Language"] == "sv" and message["Auto-Submitted"] == "auto-generated"
    body = message.get_content().replace("\r\n", "\n")  # mail travels with CRLF line ends
    assert body.strip() == text["reminder.body"].format(session=1, of=2).strip()
    words = set(re.findall(r"\w+", (message["Subject"] + " " + body).lower()))
    assert words.isdisjoint(HEALTH_WORDS) and "http" not in words and "remind" not in words, words

    play_session(clinic, person["code"])
    assert sweep.sweep() == []  # session 2 is not due yet
    days_pass(clinic.db_url, person["participant"], 2)
    assert sweep.sweep() == [f"{person['participant']}/2"]
    assert inbox.messages[-1][1]["Subject"] == text["reminder.subject"].format(session=2, of=2)
    assert sweep.sweep() == [] and len(inbox.messages) == 2

    export_study(clinic.service.engine, "remind", tmp_path / "export", include_pilot=True)
    exported = "".join(p.read_text(errors="replace") for p in (tmp_path / "export").rglob("*") if p.is_file())
    assert person["participant"] in exported and ADDRESS not in exported

    play_session(clinic, person["code"])
    assert stored(clinic.db_url, ContactRow) == [(person["participant"], ADDRESS)]
    # A server without --smtp runs the same sweep without a mailer: it only deletes.
    assert Reminders(clinic.service, None, send_hour=0).sweep() == [] and len(inbox.messages) == 2
    assert stored(clinic.db_url, ContactRow) == [], "the address outlived the programme"


def test_a_withdrawal_deletes_the_address_and_the_reminder_record(clinic, smtp_server) -> None:
    inbox, port = smtp_server
    person = invite(clinic, email=ADDRESS)
    assert reminders(clinic, port).sweep() == [f"{person['participant']}/1"]
    assert stored(clinic.db_url, ReminderRow) == [(person["participant"], 1)]
    reply = clinic.post("/api/admin/studies/remind/withdraw", headers=clinic.admin,
                        json={"participant": person["participant"]})
    assert reply.status_code == 200, reply.text
    assert stored(clinic.db_url, ContactRow) == [] and stored(clinic.db_url, ReminderRow) == []
    assert reminders(clinic, port).sweep() == [] and len(inbox.messages) == 1


@pytest.mark.parametrize("smtp_server", [("clinic", "s3cret pass")], indirect=True)
def test_a_refused_login_sends_nothing_and_the_next_sweep_tries_again(clinic, smtp_server) -> None:
    inbox, port = smtp_server
    person = invite(clinic, email=ADDRESS)
    assert reminders(clinic, port, f"smtp://clinic:wrong@127.0.0.1:{port}").sweep() == []
    assert inbox.messages == [] and stored(clinic.db_url, ReminderRow) == []
    assert reminders(clinic, port, f"smtp://clinic:s3cret%20pass@127.0.0.1:{port}").sweep() == [
        f"{person['participant']}/1"]
    assert [recipients for recipients, _ in inbox.messages] == [[ADDRESS]]


def test_reminders_wait_for_the_hour_of_the_programme_day(clinic, smtp_server) -> None:
    inbox, port = smtp_server
    invite(clinic, email=ADDRESS)
    day = datetime.now(UTC).date()
    clinic.service.clock = lambda: datetime(day.year, day.month, day.day, 7, 59, tzinfo=UTC)
    assert reminders(clinic, port, send_hour=8).sweep() == []
    clinic.service.clock = lambda: datetime(day.year, day.month, day.day, 8, 0, tzinfo=UTC)
    assert len(reminders(clinic, port, send_hour=8).sweep()) == 1 and len(inbox.messages) == 1


def test_an_address_is_refused_where_it_has_no_use_and_nothing_is_made(clinic) -> None:
    create_study(clinic.db_url, "slug = \"one-off\"\n")
    before = row_counts(clinic.db_url)
    for slug, body, problem in [
        ("remind", {"count": 1, "email": "not an address"}, "is not an e-mail address"),
        ("remind", {"count": 2, "email": ADDRESS}, "count 1"),
        ("one-off", {"count": 1, "email": ADDRESS}, "is not a programme"),
    ]:
        reply = clinic.post(f"/api/admin/studies/{slug}/invites", headers=clinic.admin, json=body)
        assert reply.status_code == 422 and problem in reply.json()["detail"], reply.text
    assert row_counts(clinic.db_url) == before


@pytest.mark.parametrize(("arguments", "problem"), [
    (["--smtp", "ftp://mail.example.org"], "use smtp://HOST[:PORT] or smtps://HOST[:PORT]"),
    (["--smtp", "smtp://mail.example.org:99999", "--smtp-from", SENDER], "Port out of range"),
    (["--smtp", "smtp://mail.example.org"], "--smtp needs --smtp-from ADDRESS"),
    (["--smtp", "smtp://mail.example.org", "--smtp-from", "clinic"], "--smtp-from: 'clinic' is not an e-mail"),
    (["--smtp", "smtps://mail.example.org", "--smtp-from", SENDER, "--smtp-starttls"], "smtps:// is TLS"),
    (["--smtp-from", SENDER], "need --smtp URL"),
])
def test_a_bad_mail_server_setting_stops_serve_at_start_with_its_reason(arguments, problem, tmp_path: Path,
                                                                         capsys) -> None:
    """The CLI's own entry point in this process (a subprocess per case would cost seconds each)."""
    database = tmp_path / "db.sqlite"
    assert main(["serve", "--db", f"sqlite:///{database}", "--port", "1", *arguments]) == 2
    printed = capsys.readouterr().err
    assert printed.startswith("babblelab: error: ") and problem in printed, printed
    assert "Traceback" not in printed and not database.exists(), "serve started before checking its mail server"


def test_smtp_urls_as_a_lab_writes_them(monkeypatch) -> None:
    monkeypatch.delenv(PASSWORD_VARIABLE, raising=False)
    assert smtp_settings("smtp://mail.lab.se", SENDER) == SmtpSettings("mail.lab.se", 25, "none", SENDER)
    assert smtp_settings("smtp://mail.lab.se", SENDER, starttls=True).port == 587
    tls = smtp_settings("smtps://robot%40lab.se:p%C3%A5ss@mail.lab.se", SENDER)
    assert (tls.port, tls.security, tls.username, tls.password) == (465, "tls", "robot@lab.se", "påss")
    assert "påss" not in tls.describe()
    monkeypatch.setenv(PASSWORD_VARIABLE, "from the environment")
    assert smtp_settings("smtp://robot@mail.lab.se:2525", SENDER).password == "from the environment"


@pytest.fixture
def certificate(tmp_path: Path) -> tuple[Path, Path]:
    """A self-signed certificate for 127.0.0.1, made by the openssl command (no download)."""
    import shutil
    import subprocess

    openssl = shutil.which("openssl")
    if openssl is None:
        pytest.skip("the openssl command is missing (apt-get install openssl)")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run([openssl, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj", "/CN=127.0.0.1",
                    "-addext", "subjectAltName=IP:127.0.0.1", "-keyout", str(key), "-out", str(cert)],
                   check=True, capture_output=True, timeout=60)
    return cert, key


def test_starttls_then_login_with_the_certificate_checked(clinic, certificate) -> None:
    """A mail server that takes no login before STARTTLS: refused without --smtp-starttls, sent with it
    (the client checks the server's certificate against the CA it is given)."""
    import ssl

    cert, key = certificate
    server_tls = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    server_tls.load_cert_chain(cert, key)
    inbox = Inbox()
    controller = Controller(inbox, hostname="127.0.0.1", port=free_port(), tls_context=server_tls,
                            require_starttls=True, auth_required=True, authenticator=accept_only("clinic", "pw"))
    controller.start()
    try:
        person = invite(clinic, email=ADDRESS)
        url = f"smtp://clinic:pw@127.0.0.1:{controller.port}"
        trusting = ssl.create_default_context(cafile=str(cert))
        plain = Reminders(clinic.service, SmtpMailer(smtp_settings(url, SENDER), trusting), send_hour=0)
        assert plain.sweep() == [] and inbox.messages == []
        upgraded = SmtpMailer(smtp_settings(url, SENDER, starttls=True), trusting)
        assert Reminders(clinic.service, upgraded, send_hour=0).sweep() == [f"{person['participant']}/1"]
        assert [recipients for recipients, _ in inbox.messages] == [[ADDRESS]]
    finally:
        controller.stop()


def test_the_server_sweeps_for_reminders_while_it_runs(smtp_server, tmp_path: Path) -> None:
    """What `serve --smtp` builds: the app's own background sweep sends the due reminder (polled, bounded)."""
    import time

    inbox, port = smtp_server
    url = f"sqlite:///{tmp_path / 'served.sqlite'}"
    create_study(url, STUDY)
    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            _, participant = repo.create_invite(db, repo.study_by_slug(db, "remind"))
            contacts.set_contact(db, participant.id, ADDRESS)
    finally:
        engine.dispose()
    with app_client(url, tmp_path / "audio", smtp=smtp_settings(f"smtp://127.0.0.1:{port}", SENDER),
                    reminder_hour=0, reminder_sweep_seconds=0.2):
        deadline = time.monotonic() + 30
        while not inbox.messages and time.monotonic() < deadline:
            time.sleep(0.1)
    assert [recipients for recipients, _ in inbox.messages] == [[ADDRESS]]
    assert stored(url, ReminderRow) == [(participant.id, 1)]
