"""``babblelab demo``: what ``make run`` runs on a fresh machine."""

from __future__ import annotations

import json
from pathlib import Path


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
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=8000)
    parser.add_argument("--db", help="database URL (default: the embedded SQLite file)")
    parser.set_defaults(handler=run)


def run(args) -> int:
    from babblelab.export import write_export
    from babblelab.simulate.run import plot_mar, records, simulate, summary
    from babblelab.study import default_study

    study = default_study()
    result = simulate(study, "atp", [c.name for c in study.conditions], args.sessions, seed=0)
    report = summary(result)
    out = Path(args.out)
    write_export(out, records(result), name="BabbleLab demo (simulated)")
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


def _serve(args) -> int:
    try:
        from babblelab.cli.serve import serve_demo
    except ImportError:
        print("(the live server is not part of this build; simulation only)")
        return 0
    return serve_demo(args)
