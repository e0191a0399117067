"""``babblelab study create|update|list|validate|schema|preview|withdraw``: check study files, register
them in the database, make preview links and withdraw participants."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("study", help="check study files; create, update, list or preview studies; withdraw participants",
                                   description="Check a study file, print its schema, or create, update and "
                                               "list the studies in the database; make a preview link; withdraw a "
                                               "participant. The file's reference: docs/study-file.md.")
    commands = parser.add_subparsers(dest="study_command", metavar="ACTION")
    validate = commands.add_parser("validate", help="check FILE.toml (no database) and report every problem",
                                   description="Check a study file without touching any database: every problem "
                                               "at once, each with its field and line (list items counted from 1). "
                                               "Exit status 1 when there is any error.")
    validate.add_argument("file", metavar="FILE.toml")
    validate.add_argument("--json", action="store_true",
                          help='print {"ok", "errors": [{"field", "line", "message"}], "warnings": [...]}')
    validate.set_defaults(handler=validate_study)
    schema = commands.add_parser("schema", help="print the JSON Schema of study files",
                                 description="Print the JSON Schema of the study file (the source of docs/study-file.md).")
    schema.set_defaults(handler=print_schema)
    create = commands.add_parser("create", help="add a study from FILE.toml and print its slug",
                                 description="Validate FILE.toml, store it, print the slug. "
                                             "Re-creating the identical file is a no-op.")
    create.add_argument("file", metavar="FILE.toml")
    _db_option(create)
    create.set_defaults(handler=create_study)
    update = commands.add_parser("update", help="store a changed FILE.toml as the next version of its study",
                                 description="Validate FILE.toml and store it as the next version of the study with "
                                             "its slug. Sessions already run keep the version they ran; new "
                                             "sessions run the new one. The identical file changes nothing. "
                                             "Prints SLUG version N.")
    update.add_argument("file", metavar="FILE.toml")
    _db_option(update)
    update.set_defaults(handler=update_study)
    listing = commands.add_parser("list", help="list the studies", description="List studies with session counts.")
    _db_option(listing)
    listing.add_argument("--json", action="store_true", help="print JSON")
    listing.set_defaults(handler=list_studies)
    preview = commands.add_parser(
        "preview", help="print a preview link (a pilot session, kept out of the export)",
        description="Print a signed preview link of SLUG: whoever opens it gets a pilot session, marked "
                    "PREVIEW on screen and kept out of the real export. It expires after --hours.")
    preview.add_argument("slug", metavar="SLUG")
    preview.add_argument("--hours", type=float, default=168.0, help="how long the link stays valid (default 168 = 7 days)")
    preview.add_argument("--base-url", default="http://127.0.0.1:8000", metavar="URL",
                         help="the server's public address the link starts with (default http://127.0.0.1:8000)")
    _db_option(preview)
    preview.set_defaults(handler=preview_link)
    withdraw = commands.add_parser(
        "withdraw", help="withdraw a participant: delete their data, keep an audit record",
        description="Delete every session, event and answer of one participant of SLUG (named by pseudonym "
                    "or by panel id); a 'withdrawn' record without personal data is kept. Prints it as JSON.")
    withdraw.add_argument("slug", metavar="SLUG")
    who = withdraw.add_mutually_exclusive_group(required=True)
    who.add_argument("--participant", metavar="P-ID", help="the participant's pseudonym (P-…)")
    who.add_argument("--external-id", metavar="ID", help="the recruitment panel's id (e.g. a Prolific PID)")
    _db_option(withdraw)
    withdraw.set_defaults(handler=withdraw_participant)
    parser.set_defaults(handler=lambda _args: parser.print_help() or 2)


def _db_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--db", metavar="URL", help="database URL (default: $BABBLELAB_DATABASE_URL or ./var/babblelab.sqlite)")


def validate_study(args: argparse.Namespace) -> int:
    import json

    from babblelab.study.validate import check_file

    report = check_file(args.file)
    if args.json:
        print(json.dumps(report.as_json(), indent=2))
        return 0 if report.ok else 1
    for problem in report.errors:
        print(problem.describe(report.source))
    for problem in report.warnings:
        print(f"warning: {problem.describe(report.source)}")
    if report.ok:
        study = report.study
        print(f"{report.source}: ok: study {study.slug!r}, {_count(study.conditions, 'condition')}, "
              f"{_count(study.objects, 'object')}, {_count(report.warnings, 'warning')}")
    else:
        print(f"{report.source}: {_count(report.errors, 'error')}, {_count(report.warnings, 'warning')}")
    return 0 if report.ok else 1


def _count(items, noun: str) -> str:
    return f"{len(items)} {noun}{'' if len(items) == 1 else 's'}"


def print_schema(_args: argparse.Namespace) -> int:
    import json

    from babblelab.study.config import study_json_schema

    print(json.dumps(study_json_schema(), indent=2, ensure_ascii=False))
    return 0


def _read_study_file(path: Path):
    """(text, study, pictures) of a study file, every problem reported at once; pictures read beside it."""
    from babblelab.errors import UserError
    from babblelab.study import parse_study
    from babblelab.study.pictures import read_picture

    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise UserError(f"{path}: cannot read study file: {error}") from None
    study = parse_study(text, source=str(path), base_dir=path.parent)
    pictures = {o.id: read_picture(path.parent, o.image) for o in study.objects if o.image is not None}
    return text, study, pictures


def _store_study_file(args: argparse.Namespace, store) -> tuple[str, int, bool]:
    """Read FILE (and its pictures) and ``store(db, study, text, pictures)`` it: (slug, version, changed)."""
    from babblelab.store import open_store
    from babblelab.store.db import session_factory

    text, study, pictures = _read_study_file(Path(args.file))
    engine = open_store(args.db)
    try:
        with session_factory(engine)() as db, db.begin():
            row, changed = store(db, study, text, pictures)
            return row.slug, row.version, changed
    finally:
        engine.dispose()


def create_study(args: argparse.Namespace) -> int:
    from babblelab.store import repo

    slug, _version, _created = _store_study_file(args, repo.create_study)
    print(slug)
    return 0


def update_study(args: argparse.Namespace) -> int:
    from babblelab.store import repo

    slug, version, changed = _store_study_file(args, repo.update_study)
    print(f"{slug} version {version}" + ("" if changed else " (unchanged)"))
    return 0


def list_studies(args: argparse.Namespace) -> int:
    import json

    from babblelab.store import open_store, repo
    from babblelab.store.db import read_only_factory

    engine = open_store(args.db)
    try:
        with read_only_factory(engine)() as db, db.begin():
            rows = [{"slug": r.slug, "title": r.title, "version": r.version, "created_at": r.created_at.isoformat(),
                     **repo.session_counts(db, r.id)} for r in repo.list_studies(db)]
    finally:
        engine.dispose()
    if args.json:
        print(json.dumps(rows, indent=2))
    elif not rows:
        print("no studies; add one with: babblelab study create FILE.toml")
    else:
        for r in rows:
            print(f"{r['slug']}\t{r['title']}\tversion={r['version']} sessions={r['sessions']} ended={r['ended']} "
                  f"pilot={r['pilot']}")
    return 0


def preview_link(args: argparse.Namespace) -> int:
    from datetime import timedelta

    from babblelab.cli.values import base_url
    from babblelab.errors import UserError
    from babblelab.server.previews import MAX_LIFETIME, make_preview
    from babblelab.store import open_store, repo
    from babblelab.store.db import session_factory

    longest = MAX_LIFETIME / timedelta(hours=1)
    if not 1 / 60 <= args.hours <= longest:  # before timedelta, which NaN, inf and 1e308 crash
        raise UserError(f"--hours must be from 1/60 to {longest:g}, got {args.hours}")
    lifetime = timedelta(hours=args.hours)
    link_base = base_url("--base-url", args.base_url)
    engine = open_store(args.db)
    try:
        with session_factory(engine)() as db, db.begin():
            if repo.study_by_slug(db, args.slug) is None:
                raise UserError(f"no study {args.slug!r} in this database")
            made = make_preview(db, args.slug, lifetime)
    finally:
        engine.dispose()
    print(made.url(link_base, args.slug))
    print(f"valid until {made.expires_at.isoformat(timespec='minutes')}")
    return 0


def withdraw_participant(args: argparse.Namespace) -> int:
    import getpass
    import json

    from pydantic import ValidationError

    from babblelab.errors import UserError
    from babblelab.server.admin import withdraw_participant as withdraw
    from babblelab.server.admin import withdrawal_out
    from babblelab.server.errors import ApiError
    from babblelab.server.schemas import WithdrawRequest
    from babblelab.store import open_store
    from babblelab.store.db import session_factory

    engine = open_store(args.db)
    try:
        with session_factory(engine)() as db, db.begin():
            try:
                request = WithdrawRequest(participant=args.participant, external_id=args.external_id)
                record, _sessions = withdraw(db, args.slug, request, by=f"cli:{_user(getpass)}")
            except ValidationError as error:
                raise UserError(f"not a participant name or panel id: {error.errors()[0]['msg']}") from None
            except ApiError as error:
                raise UserError(error.detail) from None
            out = withdrawal_out(record).model_dump(mode="json")
    finally:
        engine.dispose()
    print(json.dumps(out))
    return 0


def _user(getpass: object) -> str:
    try:
        return getpass.getuser()  # type: ignore[attr-defined]
    except (KeyError, OSError):  # no name for this uid (some containers)
        return "unknown"
