"""``babblelab programme adherence STUDY``: who has done, done late or missed which sessions of a programme;
``babblelab programme invite STUDY [--email ADDRESS]``: a personal link, with an address for reminders."""

from __future__ import annotations

import argparse
import json


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("programme", help="training programmes: adherence per participant",
                                   description="Training programmes (a study's [programme] table; docs/programme.md).")
    commands = parser.add_subparsers(dest="programme_command", metavar="COMMAND", required=True)
    adherence = commands.add_parser(
        "adherence", help="per participant: sessions done, done late, missed and pending, and the next due date",
        description="Per participant of a programme study: sessions planned, done (of which late), missed (the "
                    "window closed) and pending, their adherence (done among done and missed), the session they "
                    "are on and when it is due; then the programme's adherence over everyone. Days are counted "
                    "in the programme's time zone; today is the day the command runs.")
    adherence.add_argument("study", metavar="STUDY", help="study slug")
    adherence.add_argument("--db", metavar="URL",
                           help="database URL (default: $BABBLELAB_DATABASE_URL or ./var/babblelab.sqlite)")
    adherence.add_argument("--include-pilot", action="store_true", help="also list pilot participants")
    adherence.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    adherence.set_defaults(handler=run_adherence)
    invite = commands.add_parser(
        "invite", help="make a personal link for one participant, optionally with an e-mail address for reminders",
        description="Make a personal link (an invite) to a programme study and print it. With --email the "
                    "participant gets a reminder on each session's due day when the server runs with --smtp. "
                    "The address is kept apart from the research data, never exported, and deleted when the "
                    "participant withdraws or the programme is over.")
    invite.add_argument("study", metavar="STUDY", help="study slug")
    invite.add_argument("--email", metavar="ADDRESS", help="where to send the session reminders")
    invite.add_argument("--label", default="", help="a note for the clinic (not shown to the participant)")
    invite.add_argument("--base-url", default="http://127.0.0.1:8000", metavar="URL",
                        help="the server's address as participants reach it (default http://127.0.0.1:8000)")
    invite.add_argument("--db", metavar="URL",
                        help="database URL (default: $BABBLELAB_DATABASE_URL or ./var/babblelab.sqlite)")
    invite.set_defaults(handler=run_invite)


def run_adherence(args: argparse.Namespace) -> int:
    from babblelab.errors import UserError
    from babblelab.store import repo
    from babblelab.store.db import open_read_only, read_only_factory
    from babblelab.store.models import utcnow
    from babblelab.store.programme import programme_rate, study_adherence
    from babblelab.study import parse_study

    engine = open_read_only(args.db)
    try:
        with read_only_factory(engine)() as db, db.begin():
            study_row = repo.study_by_slug(db, args.study)
            if study_row is None:
                raise UserError(f"no study {args.study!r} in this database")
            study = parse_study(study_row.config_toml, source=f"study {args.study}")
            if not study.programme.enabled:
                raise UserError(f"study {args.study!r} is not a programme (its [programme] sessions is 1)")
            rows = study_adherence(db, study_row, study, utcnow(), include_pilot=args.include_pilot)
    finally:
        engine.dispose()
    if args.json:
        print(json.dumps({"study": args.study, "sessions": study.programme.sessions, "adherence": programme_rate(rows),
                          "participants": [r.as_row() for r in rows]}))
        return 0
    print(f"{'participant':<14} {'done':>4} {'late':>4} {'missed':>6} {'pending':>7} {'adherence':>9}  next due")
    for r in rows:
        rate = "-" if r.adherence is None else f"{r.adherence:.0%}"
        due = f"session {r.current_session} on {r.next_due.isoformat()} ({r.current_status})" if r.next_due else "over"
        print(f"{r.participant:<14} {r.done:>4} {r.done_late:>4} {r.missed:>6} {r.pending:>7} {rate:>9}  {due}")
    overall = programme_rate(rows)
    print(f"programme adherence: {'-' if overall is None else f'{overall:.0%}'} over {len(rows)} participants")
    return 0


def run_invite(args: argparse.Namespace) -> int:
    from babblelab.cli.values import base_url
    from babblelab.errors import UserError
    from babblelab.store import contacts, open_store, repo
    from babblelab.store.db import session_factory
    from babblelab.study import parse_study

    link_base = base_url("--base-url", args.base_url)
    if len(args.label) > 200:
        raise UserError("--label has at most 200 characters")
    try:
        address = contacts.checked_email(args.email) if args.email is not None else None
    except ValueError as error:
        raise UserError(f"--email: {error}") from None
    engine = open_store(args.db)
    try:
        with session_factory(engine)() as db, db.begin():
            study_row = repo.study_by_slug(db, args.study)
            if study_row is None:
                raise UserError(f"no study {args.study!r} in this database")
            if not parse_study(study_row.config_toml, source=f"study {args.study}").programme.enabled:
                raise UserError(f"study {args.study!r} is not a programme (its [programme] sessions is 1)")
            code, participant = repo.create_invite(db, study_row, args.label)
            if address is not None:
                contacts.set_contact(db, participant.id, address)
    finally:
        engine.dispose()
    print(f"{participant.id} {link_base}/app/?study={args.study}&invite={code}")
    return 0
