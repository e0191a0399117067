"""``babblelab sensitivity``: how a caregiver model's simulated DOT effect moves with its parameters."""

from __future__ import annotations

import json


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "sensitivity",
        help="how the simulated DOT effect moves with each caregiver parameter",
        description="Vary each parameter of a caregiver model one at a time (and its baselines, for atp: "
                    "kappa = 0 and phi_P = phi_R), simulate the same sessions under DOT, non-DOT and common-outcome "
                    "feedback, and report mean rewards and Hedges' g. Results are simulated.",
    )
    parser.add_argument("--config", metavar="FILE.toml", help="study config (default: the built-in demo study)")
    parser.add_argument("--caregiver", default="atp", help="a built-in model with parameters (default: atp)")
    parser.add_argument("--sessions", type=int, default=2000, help="sessions per feedback and row (default: 2000)")
    parser.add_argument("--seed", type=int, default=0, help="master seed (default: 0)")
    parser.add_argument("--parameters", metavar="NAME,…", help="sweep only these parameters (default: all)")
    output = parser.add_mutually_exclusive_group()
    output.add_argument("--json", action="store_true", help="print the report as one JSON object")
    output.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    parser.set_defaults(handler=run)


def run(args) -> int:
    from babblelab.cli.simulate import load_config
    from babblelab.simulate.sensitivity import markdown, sensitivity

    args.policy, args.max_iterations = None, None
    chosen = None if args.parameters is None else _parameter_names(args.parameters)
    report = sensitivity(load_config(args), args.caregiver, args.sessions, args.seed, chosen)
    if args.json:
        print(json.dumps(report))
        return 0
    if not args.markdown:
        print(f"SIMULATED sensitivity of caregiver {report['caregiver']} on study {report['study']}: "
              f"{report['sessions_per_feedback']} sessions per feedback and row, seed {report['seed']}, "
              f"{report['seconds']:.1f} s")
    print(markdown(report))
    return 0


def _parameter_names(text: str) -> list[str]:
    """--parameters as names; none at all (",", "") would sweep every parameter, a repeat twice."""
    from babblelab.errors import UserError

    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise UserError("--parameters needs at least one parameter name")
    if len(set(names)) != len(names):
        raise UserError(f"--parameters names a parameter twice: {text}")
    return names
