"""``babblelab export STUDY --out DIR``: the tidy export of a live study from the database."""

from __future__ import annotations

import argparse
import json


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export", help="export a live study (trials, sessions, questionnaires, events, codebook)",
        description="Write STUDY as a Psych-DS dataset: dataset_description.json, README.md, data/ (the trials, "
                    "sessions and questionnaires tables as study-<slug>_description-<table>_data.csv, and "
                    "events.jsonl), documentation/codebook.csv and materials/study.json. Pilot sessions are left "
                    "out unless --include-pilot, which writes them to DIR/data/pilot/.")
    parser.add_argument("study", metavar="STUDY", help="study slug")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.add_argument("--db", metavar="URL", help="database URL (default: $BABBLELAB_DATABASE_URL or ./var/babblelab.sqlite)")
    parser.add_argument("--include-pilot", action="store_true", help="also export pilot sessions, into DIR/data/pilot/")
    parser.add_argument("--include-external-ids", action="store_true",
                        help="add the recruitment panel's participant ids (and kept URL parameters) to the sessions "
                             "table; they are identifying-adjacent, so they are left out by default")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from babblelab.errors import writing_to
    from babblelab.store.db import open_read_only
    from babblelab.store.export import export_study

    engine = open_read_only(args.db)  # an export writes nothing into the database, so it reads read-only storage
    try:
        with writing_to(args.out):
            counts = export_study(engine, args.study, args.out, include_pilot=args.include_pilot,
                                  include_external_ids=args.include_external_ids)
    finally:
        engine.dispose()
    print(json.dumps({"out": args.out, **counts}))
    return 0
