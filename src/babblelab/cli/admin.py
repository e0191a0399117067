"""``babblelab admin create USERNAME``: add an experimenter login."""

from __future__ import annotations

import argparse
import getpass
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("admin", help="manage experimenter logins",
                                   description="Create admin (experimenter) accounts for the admin API.")
    commands = parser.add_subparsers(dest="admin_command", metavar="ACTION")
    create = commands.add_parser("create", help="create an admin", description=(
        "Create an admin. The password is read from stdin with --password-stdin, else prompted for twice; "
        "it is stored as an argon2id hash."))
    create.add_argument("username")
    create.add_argument("--password-stdin", action="store_true", help="read the password from the first line of stdin")
    create.add_argument("--db", metavar="URL", help="database URL (default: $BABBLELAB_DATABASE_URL or ./var/babblelab.sqlite)")
    create.set_defaults(handler=create_admin)
    parser.set_defaults(handler=lambda _args: parser.print_help() or 2)


def _read_password(from_stdin: bool) -> str:
    from babblelab.errors import UserError

    if from_stdin:
        return sys.stdin.readline().rstrip("\r\n")
    if not sys.stdin.isatty():
        raise UserError("no terminal to prompt on; pass --password-stdin")
    first = getpass.getpass("Password: ")
    if getpass.getpass("Again: ") != first:
        raise UserError("the passwords differ")
    return first


def create_admin(args: argparse.Namespace) -> int:
    from babblelab.store import open_store, repo
    from babblelab.store.db import session_factory

    password = _read_password(args.password_stdin)
    engine = open_store(args.db)
    try:
        with session_factory(engine)() as db, db.begin():
            row = repo.create_admin(db, args.username, password)
            name = row.username
    finally:
        engine.dispose()
    print(f"admin {name} created")
    return 0
