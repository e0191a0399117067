"""``babblelab study create|list``: register study configs in the database."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("study", help="create or list studies in the database",
                                   description="Create a study from a TOML file, or list the studies.")
    commands = parser.add_subparsers(dest="study_command", metavar="ACTION")
    create = commands.add_parser("create", help="add a study from FILE.toml and print its slug",
                                 description="Validate FILE.toml, store it, print the slug. "
                                             "Re-creating the identical file is a no-op.")
    create.add_argument("file", metavar="FILE.toml")
    _db_option(create)
    create.set_defaults(handler=create_study)
    listing = commands.add_parser("list", help="list the studies", description="List studies with session counts.")
    _db_option(listing)
    listing.add_argument("--json", action="store_true", help="print JSON")
    listing.set_defaults(handler=list_studies)
    parser.set_defaults(handler=lambda _args: parser.print_help() or 2)


def _db_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--db", metavar="URL", help="database URL (default: $BABBLELAB_DATABASE_URL or ./var/babblelab.sqlite)")


def create_study(args: argparse.Namespace) -> int:
    from babblelab.errors import UserError
    from babblelab.store import open_store, repo
    from babblelab.store.db import session_factory
    from babblelab.study import parse_study

    path = Path(args.file)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise UserError(f"{path}: cannot read study file: {error}") from None
    study = parse_study(text, source=str(path))
    engine = open_store(args.db)
    try:
        with session_factory(engine)() as db, db.begin():
            row, _created = repo.create_study(db, study, text)
            slug = row.slug
    finally:
        engine.dispose()
    print(slug)
    return 0


def list_studies(args: argparse.Namespace) -> int:
    import json

    from babblelab.store import open_store, repo
    from babblelab.store.db import read_only_factory

    engine = open_store(args.db)
    try:
        with read_only_factory(engine)() as db, db.begin():
            rows = [{"slug": r.slug, "title": r.title, "created_at": r.created_at.isoformat(), **repo.session_counts(db, r.id)}
                    for r in repo.list_studies(db)]
    finally:
        engine.dispose()
    if args.json:
        print(json.dumps(rows, indent=2))
    elif not rows:
        print("no studies; add one with: babblelab study create FILE.toml")
    else:
        for r in rows:
            print(f"{r['slug']}\t{r['title']}\tsessions={r['sessions']} ended={r['ended']} pilot={r['pilot']}")
    return 0
