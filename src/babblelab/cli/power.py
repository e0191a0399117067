"""``babblelab power``: simulated power and sample size for a DOT vs non-DOT study."""

from __future__ import annotations

import json

from babblelab.cli.simulate import (
    add_caregiver_options,
    add_execution_options,
    add_programme_options,
    attendance_of,
    attendance_phrase,
    caregiver_choice,
    forgetting_of,
    load_config,
    parse_params,
    progress_bar,
    refuse_programme_options,
)
from babblelab.errors import UserError, writing_to


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "power",
        help="simulated power and sample size for a DOT vs non-DOT study",
        description=(
            "Monte Carlo power of a DOT vs non-DOT study: for each N per group, simulate --studies studies of "
            "N DOT and N non-DOT sessions with a caregiver model and test each one (Welch's t and Mann-Whitney U "
            "on per-session mean reward, terminal accuracy and human accuracy; log-rank on convergence time with "
            "censoring). Power = share of studies with p < alpha. Results are SIMULATED. See docs/power.md."),
    )
    parser.add_argument("--config", metavar="FILE.toml", help="study config (default: the built-in demo study)")
    parser.add_argument("--caregiver", metavar="NAME",
                        help="random, oracle, wsls, exclusion, associative, atp, path/file.py:Class or package.module:Class "
                             "(default: atp, or the model of --caregiver-population)")
    add_caregiver_options(parser)
    parser.add_argument("--policy", choices=("greedy", "epsilon_greedy", "softmax", "ucb1", "thompson"),
                        help="the robot's word policy in both conditions (default: the study's)")
    parser.add_argument("--max-iterations", type=int, help="override the end rule's max_iterations")
    parser.add_argument("--perception", choices=("symbolic", "sift"),
                        help="override the study's perceiver (sift is far slower)")
    parser.add_argument("--dot", metavar="CONDITION",
                        help="the DOT condition (default: the only DOT condition with a non-DOT twin of the same policy)")
    parser.add_argument("--nondot", metavar="CONDITION", help="the non-DOT condition (default: as for --dot)")
    parser.add_argument("--n", default="5:60:5", metavar="RANGE|LIST",
                        help="N per group: START:STOP[:STEP] with STOP included, or a list such as 10,20,40 "
                             "(default: 5:60:5)")
    parser.add_argument("--studies", type=int, default=1000,
                        help="simulated studies (Monte Carlo replications) per N (default: 1000)")
    parser.add_argument("--alpha", type=float, default=0.05, help="two-sided significance level (default: 0.05)")
    parser.add_argument("--target", type=float, default=0.8,
                        help="power for the smallest-N answer (default: 0.8)")
    parser.add_argument("--seed", type=int, default=0, help="master seed (default: 0)")
    add_execution_options(parser)
    add_programme_options(parser)
    parser.add_argument("--bootstrap-resamples", type=int, default=0, metavar="B",
                        help="also estimate the power of the BCa bootstrap interval of the difference with B resamples "
                             "per study (slow; default 0 = left out, with the reason in the output)")
    parser.add_argument("--out", metavar="DIR", help="write power.json, power.csv, power.png and power.svg here")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def run(args) -> int:
    from babblelab.simulate.parallel import workers_option
    from babblelab.simulate.power import (
        PowerDesign,
        condition_pair,
        parse_n_values,
        report,
        simulate_power,
        write_outputs,
    )

    n_values = parse_n_values(args.n)
    workers = workers_option(args.workers)
    if not 0 < args.target <= 1:
        raise UserError(f"--target {args.target}: a power between 0 and 1")
    study = load_config(args)
    dot, nondot = condition_pair(study, args.dot, args.nondot)
    caregiver, population = caregiver_choice(args)
    design = PowerDesign(study, dot, nondot, caregiver, parse_params(args.caregiver_param), args.perception,
                         args.seed, args.studies, args.bootstrap_resamples, population)
    if study.programme.enabled:
        return _run_programme(args, design, n_values)
    refuse_programme_options(args)
    update, close = progress_bar(args.studies * len(n_values), not args.no_progress, "study", "simulating studies")
    try:
        result = simulate_power(design, n_values, args.alpha, workers, args.dask, on_progress=update)
    finally:
        close()
    output = report(result, args.target, inputs={"config": args.config})
    if args.out:
        with writing_to(args.out):
            write_outputs(output, args.out)
    if args.json:
        print(json.dumps(output, allow_nan=False))
    else:
        _print_table(output, args.out)
    return 0


def _run_programme(args, design, n_values: list[int]) -> int:
    """Power by programme session: how many sessions (and people) a DOT vs non-DOT difference needs to show."""
    from babblelab.simulate.programme_power import programme_power, write_programme_power

    if args.bootstrap_resamples:
        raise UserError("--bootstrap-resamples is not offered for a programme yet: its power is Welch's t per session")
    output = programme_power(design, n_values, args.alpha, forgetting_of(args), attendance_of(args), args.target)
    if args.out:
        with writing_to(args.out):
            write_programme_power(output, args.out)
    if args.json:
        print(json.dumps(output, allow_nan=False))
    else:
        _print_programme_table(output, args.out)
    return 0


def _print_programme_table(output: dict, out) -> None:
    from babblelab.simulate.programme_power import POWER_OUTCOMES

    inputs = output["programme"]
    print(f"SIMULATED power by programme session, study {output['study']} ({output['dot']} vs {output['nondot']}), "
          f"caregiver {output['caregiver']}, {output['studies']} studies per N, Welch's t, alpha {output['alpha']:g}; "
          f"{inputs['sessions']} sessions every {inputs['every_days']} days, caregivers keep "
          f"{inputs['retained_between_sessions']:.0%} between on-time sessions; {attendance_phrase(inputs)}")
    print("     N  session  first trials  human acc.  terminal acc.  retention")
    for row in output["table"]:
        cells = [f"{row[o]['power']:.3f}" if o in row else "-" for o in POWER_OUTCOMES]
        print(f"  {row['n']:>4}  {row['session']:>7}  {cells[0]:>12}  {cells[1]:>10}  {cells[2]:>13}  {cells[3]:>9}")
    print(f"  smallest N with power ≥ {output['target_power']:g} (- : no N of the table reaches it):")
    for session, found in output["smallest_n"].items():
        cells = [("-" if found[o] is None else str(found[o])) if o in found else "" for o in POWER_OUTCOMES]
        print(f"  {'':>4}  {session:>7}  {cells[0]:>12}  {cells[1]:>10}  {cells[2]:>13}  {cells[3]:>9}")
    if out:
        print(f"  wrote {out}/power.json, power.csv, power.png and power.svg")


def _print_table(output: dict, out) -> None:
    inputs = output["inputs"]
    print(f"SIMULATED power, study {inputs['study']} ({inputs['dot']} vs {inputs['nondot']}, policy {inputs['policy']}), "
          f"caregiver {inputs['caregiver']}, {inputs['studies']} studies per N, alpha {inputs['alpha']:g}; "
          f"{output['sessions']:,} sessions in {output['seconds']:.1f} s ({output['backend']})")
    keys = [key.split(".") for key in output["tests"]]
    print("     N  " + "  ".join(f"{_short(o, t):>11}" for o, t in keys))
    for row in output["table"]:
        cells = (f"{row['tests'][o][t]['power']:.3f}±{row['tests'][o][t]['mcse']:.3f}" for o, t in keys)
        print(f"  {row['n']:>4}  " + "  ".join(f"{c:>11}" for c in cells))
    print(f"  smallest N with power ≥ {inputs['target_power']:g}:")
    for outcome, test in keys:
        found = output["smallest_n"][outcome][test]
        print(f"    {outcome}.{test}: {'not reached' if found is None else found}")
    for name, reason in output["omitted"].items():
        print(f"  {name}: {reason}")
    if out:
        print(f"  wrote {out}/power.json, power.csv, power.png, power.svg")


def _short(outcome: str, test: str) -> str:
    return {"mean_reward": "MR", "terminal_accuracy": "TA", "human_accuracy": "HA", "convergence": "conv"}[outcome] + \
        "/" + {"welch_t": "t", "mann_whitney": "U", "bootstrap_diff": "boot", "logrank": "LR"}[test]
