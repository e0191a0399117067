"""``babblelab serve``: the live experiment server (FastAPI on uvicorn)."""

from __future__ import annotations

import argparse
import ipaddress
import os
from pathlib import Path

from babblelab.errors import UserError
from babblelab.server.limits import DEFAULT_JOINS_PER_MINUTE, DEFAULT_LOGINS_PER_MINUTE, DEFAULT_MAX_IMAGE_PIXELS
from babblelab.server.reminders import DEFAULT_SEND_HOUR, SmtpSettings, smtp_settings

DEFAULT_TRUSTED_PROXIES = "127.0.0.1,::1"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "serve", help="run the live study server",
        description="Run the participant/admin API, WebSocket and web app. The database schema is migrated at start.",
    )
    add_serve_options(parser)
    parser.set_defaults(handler=run)


def add_serve_options(parser: argparse.ArgumentParser) -> None:
    """Every option of the server, in one place: ``serve`` and ``demo`` both take them from here."""
    parser.add_argument("--db", metavar="URL", help="database URL (default: $BABBLELAB_DATABASE_URL, "
                        "else sqlite:///./var/babblelab.sqlite); PostgreSQL: postgresql+psycopg://USER:PW@HOST/DB")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    parser.add_argument("--audio-dir", metavar="DIR", help="cache of spoken words (default ./var/audio)")
    parser.add_argument("--max-image-bytes", type=int, default=2 * 1024 * 1024, help="largest accepted PNG (bytes)")
    parser.add_argument("--max-image-pixels", type=int, default=DEFAULT_MAX_IMAGE_PIXELS, metavar="N",
                        help=f"most pixels an uploaded PNG may declare, checked from its header before decoding "
                             f"(default {DEFAULT_MAX_IMAGE_PIXELS} = 2048×2048); only 8-bit PNGs are accepted")
    parser.add_argument("--joins-per-minute", type=float, default=DEFAULT_JOINS_PER_MINUTE, metavar="N",
                        help=f"joins allowed per client address and minute, in bursts of up to N; 0: no limit "
                             f"(default {DEFAULT_JOINS_PER_MINUTE}; this machine's own clients are never limited)")
    parser.add_argument("--logins-per-minute", type=float, default=DEFAULT_LOGINS_PER_MINUTE, metavar="N",
                        help=f"admin logins allowed per client address and minute, in bursts of up to N, this "
                             f"machine included; 0: no limit (default {DEFAULT_LOGINS_PER_MINUTE})")
    parser.add_argument("--trusted-proxies", default=DEFAULT_TRUSTED_PROXIES, metavar="ADDRESSES",
                        help="comma-separated addresses or networks of reverse proxies whose X-Forwarded-For and "
                             "X-Forwarded-Proto are believed (the client address for the join and login limits, "
                             f"HTTPS for the Secure cookie); '*' trusts everyone (default {DEFAULT_TRUSTED_PROXIES})")
    parser.add_argument("--secure-cookies", action="store_true",
                        help="always mark the admin cookie Secure (it is anyway when the request came over HTTPS)")
    parser.add_argument("--body", metavar="BODY[=HOST:PORT]",
                        help="also play each expression and babble on a robot as the browser shows it: "
                             "reachy-mini (its daemon at 127.0.0.1:8000), reachy-mini=HOST:PORT, "
                             "reachy-mini=unix:SOCKET or reachy2=HOST[:PORT] (a Reachy 2, not yet tried on a "
                             "robot); if it stops answering, sessions go on in the browser "
                             "and each session's log records it. It overrides every study's [body] table "
                             "(--body browser: no robot today); left out, each study's [body] chooses")
    parser.add_argument("--smtp", metavar="URL",
                        help="send programme participants who have an e-mail address (see `programme invite "
                             "--email`) a reminder on each session's due day: smtp://[USER[:PASSWORD]@]HOST[:PORT] "
                             "(port 25, or 587 with --smtp-starttls) or smtps://... (TLS from the start, port 465); "
                             "the password may be in $BABBLELAB_SMTP_PASSWORD instead (default: no reminders)")
    parser.add_argument("--smtp-from", metavar="ADDRESS", help="the reminders' sender address (needed with --smtp)")
    parser.add_argument("--smtp-starttls", action="store_true",
                        help="upgrade an smtp:// connection with STARTTLS before logging in or sending")
    parser.add_argument("--reminder-hour", type=int, default=DEFAULT_SEND_HOUR, metavar="H",
                        help=f"send a due day's reminders from this hour on, in the programme's time zone "
                             f"(default {DEFAULT_SEND_HOUR})")
    parser.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    parser.add_argument("--no-access-log", action="store_true", help="do not log each request")


def _freeze_startup_heap() -> None:
    """Keep the imported libraries out of the garbage collector's full passes.

    A full collection walks every tracked object; with FastAPI, SQLAlchemy, NumPy and OpenCV
    loaded that took 60–130 ms on this 2-core machine, every few seconds under load, and
    was the whole p99 of bench/serve.py at N = 200. Objects alive now live as long as the
    process, so moving them to the permanent generation loses nothing.
    """
    import gc

    gc.collect()
    gc.freeze()


def mail_settings(args: argparse.Namespace) -> SmtpSettings | None:
    """The reminders' mail server, checked before anything starts (UserError names the problem)."""
    if not 0 <= args.reminder_hour <= 23:
        raise UserError(f"--reminder-hour must be 0–23, got {args.reminder_hour}")
    if args.smtp is None:
        if args.smtp_from or args.smtp_starttls:
            raise UserError("--smtp-from and --smtp-starttls need --smtp URL")
        return None
    return smtp_settings(args.smtp, args.smtp_from, args.smtp_starttls)


def check_serve_options(args: argparse.Namespace) -> SmtpSettings | None:
    """Every serve option checked, before anything runs or is written (``demo`` calls it before
    its simulation); the mail settings."""
    if not 0 < args.port < 65536:
        raise UserError(f"--port must be 1–65535, got {args.port}")
    if args.max_image_bytes <= 0:
        raise UserError("--max-image-bytes must be positive")
    if args.max_image_pixels <= 0:
        raise UserError("--max-image-pixels must be positive")
    if not args.joins_per_minute >= 0:  # NaN too: it would pass a < 0 test and limit nothing
        raise UserError(f"--joins-per-minute must be 0 (no limit) or positive, got {args.joins_per_minute}")
    if not args.logins_per_minute >= 0:  # NaN too: it would pass a < 0 test and limit nothing
        raise UserError(f"--logins-per-minute must be 0 (no limit) or positive, got {args.logins_per_minute}")
    check_trusted_proxies(args.trusted_proxies)
    if args.audio_dir is not None:
        check_audio_dir(Path(args.audio_dir))
    return mail_settings(args)


def check_trusted_proxies(text: str) -> None:
    """Each entry '*', an IP address or network. Uvicorn keeps any other text as a literal that no
    client address ever equals, so a typo ("10.0.0.1O") trusted no proxy, silently."""
    entries = [entry.strip() for entry in text.split(",")]
    if entries == ["*"]:
        return
    for entry in entries:
        try:
            ipaddress.ip_network(entry, strict=False) if "/" in entry else ipaddress.ip_address(entry)
        except ValueError:
            raise UserError(f"--trusted-proxies: {entry!r} is not an IP address or network (or '*' alone)") from None


def check_audio_dir(directory: Path) -> None:
    """The spoken-word cache is written on a word's first request: a file or a read-only folder here
    made every word's audio a 500 while the server ran on."""
    if directory.exists() and not directory.is_dir():
        raise UserError(f"--audio-dir {directory} is not a folder")
    existing = next((p for p in (directory, *directory.parents) if p.exists()), None)
    if existing is not None and not os.access(existing, os.W_OK | os.X_OK):
        raise UserError(f"--audio-dir {directory}: {existing} is not writable")


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from babblelab.server.app import BODY_OVERHEAD, create_app

    smtp = check_serve_options(args)
    app = create_app(args.db, max_image_bytes=args.max_image_bytes, audio_dir=args.audio_dir,
                     joins_per_minute=args.joins_per_minute or None, max_image_pixels=args.max_image_pixels,
                     logins_per_minute=args.logins_per_minute or None, secure_cookies=args.secure_cookies,
                     body=args.body, smtp=smtp, reminder_hour=args.reminder_hour)
    _freeze_startup_heap()
    uvicorn.run(app, host=args.host, port=args.port, log_level=args.log_level, access_log=not args.no_access_log,
                ws_max_size=(args.max_image_bytes * 4) // 3 + BODY_OVERHEAD, timeout_graceful_shutdown=5,
                # Messages are small JSON: compressing each costs more CPU than it saves on loopback or LAN.
                ws_per_message_deflate=False,
                proxy_headers=True, forwarded_allow_ips=args.trusted_proxies)
    return 0
