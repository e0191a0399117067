"""``babblelab demo``: what ``make run`` runs on a fresh machine."""

from __future__ import annotations

import json
from pathlib import Path

from babblelab.cli.serve import add_serve_options


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="simulate both conditions, plot mean MAR, then serve the demo study",
        description="Simulate the demo study under DOT and non-DOT with the atp caregiver, print a summary, "
        "write a plot of mean MAR per condition, then start the server with a demo study.",
    )
    parser.add_argument("--out", default="demo-out", help="folder for the simulated export and plot (default: demo-out)")
    parser.add_argument("--sessions", type=int, default=1000, help="simulated sessions per condition (default: 1000)")
    parser.add_argument("--no-serve", action="store_true", help="only simulate; do not start the server")
    add_serve_options(parser)
    # The console belongs to the summary and the links: only warnings from the server (--log-level to change).
    parser.set_defaults(handler=run, log_level="warning")


def run(args) -> int:
    from babblelab.cli.serve import check_serve_options
    from babblelab.simulate.array_export import write_run
    from babblelab.simulate.run import plot_mar, simulate, summary
    from babblelab.study import default_study

    if not args.no_serve:
        check_serve_options(args)  # a bad server option stops the demo before it writes --out
    study = default_study()
    result = simulate(study, "atp", [c.name for c in study.conditions], args.sessions, seed=0)
    report = summary(result)
    out = Path(args.out)
    write_run(out, result, name="BabbleLab demo (simulated)", study=study)
    figures = plot_mar(result, out / "mar")
    (out / "summary.json").write_text(json.dumps(report, indent=2) + "\n")
    _print(report, figures)
    if args.no_serve:
        return 0
    return _serve(args)


def _print(report: dict, figures) -> None:
    print(f"SIMULATED demo: {report['sessions']} sessions, {report['iterations']} iterations, "
          f"{report['iterations_per_second']:,.0f} iterations/s (caregiver atp, perception symbolic)")
    for name, c in report["conditions"].items():
        print(f"  {name:>7}: mean reward {c['mean_reward']:+.3f}, converged {c['converged_fraction']:.1%}, "
              f"terminal accuracy {c['terminal_accuracy']:.3f}")
    effect = report.get("effect")
    if effect:
        print(f"  DOT vs non-DOT, mean reward: Hedges' g = {effect['hedges_g']:.2f} "
              f"[{effect['ci95'][0]:.2f}, {effect['ci95'][1]:.2f}]")
    print(f"  plot of mean MAR per condition: {', '.join(str(f) for f in figures)}")


DEMO_STUDY = """# The demo study `make run` creates: the built-in defaults (docs/model.md).
slug = "demo"
title = "BabbleLab demo study"
"""


def _serve(args) -> int:
    """Create the demo study (and a demo admin) if the database has none, print the links, serve."""
    import secrets

    from babblelab.cli.serve import run as serve
    from babblelab.store import open_store, repo
    from babblelab.store.db import session_factory
    from babblelab.study import parse_study

    engine = open_store(args.db)
    password = None
    try:
        with session_factory(engine)() as db, db.begin():
            if not repo.list_studies(db):
                repo.create_study(db, parse_study(DEMO_STUDY, source="demo study"), DEMO_STUDY)
            slug = repo.list_studies(db)[0].slug
            if not _has_admin(db):
                password = secrets.token_urlsafe(12)
                repo.create_admin(db, "demo", password)
    finally:
        engine.dispose()
    base = f"http://{args.host}:{args.port}"
    print(f"\nParticipant link: {base}/app/?study={slug}")
    print(f"Admin link:       {base}/app/dashboard.html")
    if password:
        print(f"Admin login:      demo / {password}  (shown once; add admins with `babblelab admin create`)")
    return serve(args)


def _has_admin(db) -> bool:
    from sqlalchemy import select

    from babblelab.store.models import AdminRow

    return db.execute(select(AdminRow.id).limit(1)).first() is not None
