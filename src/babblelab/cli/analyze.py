"""``babblelab analyze SOURCE --out DIR``: the paper's figures and table plus sound statistics."""

from __future__ import annotations

import argparse
import json

from babblelab.errors import UserError

DESCRIPTION = """\
Analyse a study: Fig. 3 (mean MAR per condition with its 95 % interval, over the sessions still
running and with ended sessions carried forward), Fig. 4 (SAM means ± SE), Table 1 (Likert mean
(SD)), time to 90 % MAR as Kaplan–Meier curves with medians and a log-rank test, the trial-level
factorial model, and DOT vs non-DOT tests per participant (Welch's t with Hedges' g, Mann–Whitney
U with rank-biserial r, bootstrap CI of the difference, exact permutation) on mean reward,
terminal accuracy and human accuracy; with a common-outcome control, DOT vs common and non-DOT
vs common too. Writes DIR/report.html (self-contained), DIR/figures/*.png|svg, DIR/tables/*.csv and
DIR/stats.json (keys documented in docs/analysis.md).

With --fit DIR (or when DIR/fit holds one), the report also shows the caregiver models fitted by
`babblelab fit EXPORT --out DIR/fit`: model evidence, parameters per condition and the fitted
predictive check.

Pilot sessions are left out unless --include-pilot. Censored sessions are always kept.
Simulated data are analysed and labelled SIMULATED; a mix of simulated and real sessions is
refused unless you pass --exclude-simulated or --allow-mixed.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "analyze",
        help="figures, tables and statistics for a study (report.html, stats.json)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("source", metavar="SOURCE",
                        help="an export folder (trials.csv, sessions.csv, questionnaires.csv) or a database URL")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to write the report into")
    parser.add_argument("--study", metavar="SLUG", help="which study to analyse when the source holds several")
    parser.add_argument("--include-pilot", action="store_true", help="keep pilot sessions (left out by default)")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="seed of the bootstrap resampling (default 0), so reports are reproducible")
    parser.add_argument("--resamples", type=int, default=9999, metavar="B",
                        help="bootstrap resamples (default 9999)")
    mix = parser.add_mutually_exclusive_group()
    mix.add_argument("--exclude-simulated", action="store_true", help="drop simulated sessions, analyse real ones")
    mix.add_argument("--allow-mixed", action="store_true",
                     help="analyse simulated and real sessions together (labelled as mixed)")
    parser.add_argument("--fit", metavar="FIT_DIR",
                        help="a `babblelab fit --out` folder whose model fit the report shows "
                             "(default: DIR/fit when it holds a fit.json)")
    parser.add_argument("--json", action="store_true", help="print stats.json to stdout as well")
    parser.add_argument("--no-progress", action="store_true",
                        help="no step lines on the terminal (they go to stderr, never into --json output)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from babblelab.analysis.report import analyze  # heavy imports only when the command runs
    from babblelab.cli.simulate import stage
    from babblelab.stats.scalar import MIN_RESAMPLES

    if args.resamples < MIN_RESAMPLES:
        raise UserError(f"--resamples must be at least {MIN_RESAMPLES} (got {args.resamples})")
    include_simulated = False if args.exclude_simulated else (True if args.allow_mixed else None)
    result = analyze(
        args.source, args.out, study=args.study, include_pilot=args.include_pilot,
        include_simulated=include_simulated, seed=args.seed, n_resamples=args.resamples, fit_dir=args.fit,
        stage=lambda what: stage(what, not args.no_progress),
    )
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        label = " (SIMULATED)" if result["simulated"] else ""
        shown = f", with the model fit of {result['fit']['folder']}" if "fit" in result else ""
        print(f"analysed {result['sessions']['total']} sessions of study {result['study']}{label}: "
              f"{args.out}/report.html{shown}")
    return 0
