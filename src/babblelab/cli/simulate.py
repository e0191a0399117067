"""``babblelab simulate``: model caregivers stand in for people, in batches."""

from __future__ import annotations

import json
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from babblelab.errors import UserError, writing_to


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="simulate a study with model caregivers",
        description="Simulate sessions of a study with a model caregiver. Results are labelled simulated.",
    )
    parser.add_argument("--config", metavar="FILE.toml", help="study config (default: the built-in demo study)")
    parser.add_argument("--caregiver", metavar="NAME",
                        help="random, oracle, wsls, exclusion, associative, atp, path/file.py:Class or package.module:Class "
                             "(default: atp, or the model of --caregiver-population)")
    add_caregiver_options(parser)
    parser.add_argument("--condition", default="both",
                        help="dot, nondot, common, both (every condition of the study), or a condition name; "
                             "common (one positive expression for every need) is added to a study that has none "
                             "(default: both)")
    parser.add_argument("--policy", choices=("greedy", "epsilon_greedy", "softmax", "ucb1", "thompson"),
                        help="override the study's word policy")
    parser.add_argument("--sessions", type=int, default=1000, metavar="N",
                        help="sessions per condition; in a programme study, participants per condition, each "
                             "doing the programme's sessions (all of them, on the due days, unless "
                             "--miss-probability or --late-probability says otherwise; default: 1000)")
    parser.add_argument("--max-iterations", type=int, metavar="N", help="override the end rule's max_iterations")
    parser.add_argument("--seed", type=int, default=0, help="master seed (default: 0)")
    parser.add_argument("--perception", choices=("symbolic", "sift"), help="override the study's perceiver")
    add_execution_options(parser)
    add_programme_options(parser)
    parser.add_argument("--out", metavar="DIR", help="write the data (a Psych-DS dataset: data/…_data.csv, dataset_description.json) and mar.png here; "
                             "a programme's as a live programme's export, with its retention probes, adherence table "
                             "and the sessions' dates, and mar.png per condition and programme session")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def add_caregiver_options(parser) -> None:
    """``--caregiver-param`` and ``--caregiver-population``, shared by simulate and power."""
    parser.add_argument("--caregiver-param", action="append", default=[], metavar="KEY=VALUE",
                        help="a caregiver constructor parameter, e.g. forgetting=0.3 (repeatable); fixes it for "
                             "every participant, also with --caregiver-population")
    parser.add_argument("--caregiver-population", metavar="FIT.json",
                        help="draw each simulated participant's parameters from this fitted group distribution "
                             "(the population_MODEL.json that `babblelab fit --out` writes; docs/caregivers.md)")


def add_programme_options(parser) -> None:
    """``--half-life-days``, ``--miss-probability`` and ``--late-probability``, shared by simulate and
    power: how simulated caregivers forget between sessions, and how they keep to the plan."""
    parser.add_argument("--half-life-days", type=float, default=None, metavar="DAYS",
                        help="in a programme study, the half-life of what a simulated caregiver learned: between two "
                             "sessions every learned value decays towards its start, keeping 0.5^(days/DAYS) over the "
                             "days since the participant's last session; inf: no forgetting (default: 7; docs/model.md)")
    parser.add_argument("--miss-probability", type=float, default=None, metavar="P",
                        help="in a programme study, the chance a participant misses each session after the first "
                             "(no trials; the next takes over; default: 0)")
    parser.add_argument("--late-probability", type=float, default=None, metavar="P",
                        help="in a programme study, the chance a session done after the first is done late, on a day "
                             "drawn uniformly from the window_days after its due day (default: 0: on the due day)")


PROGRAMME_FLAGS = {"half_life_days": "--half-life-days", "miss_probability": "--miss-probability",
                   "late_probability": "--late-probability"}


def refuse_programme_options(args) -> None:
    """A one-off study has no sessions to forget between or to miss: its programme flags are a mistake."""
    for name, flag in PROGRAMME_FLAGS.items():
        if getattr(args, name) is not None:
            raise UserError(f"{flag} is for programme studies ([programme] sessions > 1)")


def forgetting_of(args):
    from babblelab.simulate.programme import DEFAULT_HALF_LIFE_DAYS, Forgetting

    if args.half_life_days is not None and not args.half_life_days > 0:  # NaN too
        raise UserError(f"--half-life-days must be a positive number of days (or inf), got {args.half_life_days}")
    return Forgetting(DEFAULT_HALF_LIFE_DAYS if args.half_life_days is None else args.half_life_days)


def attendance_of(args):
    """``--miss-probability`` and ``--late-probability`` as an ``Attendance``, each checked to be a probability."""
    from babblelab.simulate.programme import Attendance

    values = {}
    for name in ("miss_probability", "late_probability"):
        value = getattr(args, name)
        if value is not None and not 0.0 <= value <= 1.0:  # NaN fails both comparisons
            raise UserError(f"{PROGRAMME_FLAGS[name]} must be a probability between 0 and 1, got {value:g}")
        values[name] = 0.0 if value is None else value
    return Attendance(miss=values["miss_probability"], late=values["late_probability"])


def caregiver_choice(args):
    """(caregiver name, population or None) from --caregiver and --caregiver-population."""
    for flag, value in (("--caregiver", args.caregiver), ("--caregiver-population", args.caregiver_population)):
        if value is not None and not value.strip():  # '' would fall back to the default silently
            raise UserError(f"{flag} is empty")
    if args.caregiver_population is None:
        return args.caregiver or "atp", None
    from babblelab.caregivers.population import load_population

    population = load_population(args.caregiver_population)
    return args.caregiver or population.model, population


def add_execution_options(parser) -> None:
    """``--workers`` and ``--dask``, shared by simulate and power (babblelab.simulate.parallel)."""
    parser.add_argument("--workers", type=int,
                        help="local worker processes (default: every core this process may use, or 1 for a run "
                             "shorter than starting workers takes; 1 = in this process)")
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="run the chunks on a Dask cluster, e.g. tcp://scheduler:8786 (instead of local processes)")


def parse_params(items: list[str]) -> dict:
    params: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.isidentifier():
            raise UserError(f"--caregiver-param {item!r}: expected KEY=VALUE")
        if key in params:  # the later one would win silently
            raise UserError(f"--caregiver-param {key} is given twice")
        try:
            params[key] = float(value) if any(c in value for c in ".eE") else int(value)
        except ValueError:
            params[key] = value
    return params


def load_config(args):
    from babblelab.study import default_study, load_study

    study = load_study(args.config) if args.config else default_study()
    overrides: dict[str, Any] = {}
    if args.policy:
        overrides["policy"] = {"name": args.policy}
        # a --policy applies to every condition, including those with their own policy
        overrides["conditions"] = [{**c.model_dump(), "policy": None} for c in study.conditions]
    if args.max_iterations is not None:
        if args.max_iterations < 1:
            raise UserError("--max-iterations must be at least 1")
        overrides["end"] = {"max_iterations": args.max_iterations,
                            "min_iterations": min(study.end.min_iterations, args.max_iterations)}
    return study.with_overrides(**overrides) if overrides else study


def progress_bar(total: int, enabled: bool, unit: str = "session", desc: str = "simulating"):
    """(update, close) of a tqdm bar on a terminal; (None, no-op) elsewhere or when disabled."""
    if not enabled or not sys.stderr.isatty():
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=total, unit=unit, desc=desc, file=sys.stderr)
    return bar.update, bar.close


@contextmanager
def stage(what: str, enabled: bool):
    """One line on the terminal while a step without a count runs: "summarising … 1.2 s".

    Yields ``show(status)``: the step may put how far it has got at the line's end ("… evaluation
    312") while it runs, at most a few times a second; the time replaces it at the end."""
    if not enabled or not sys.stderr.isatty():
        yield _show_nothing
        return
    started = time.perf_counter()
    print(f"{what} …", end="", file=sys.stderr, flush=True)
    status_width, status_at = 0, started

    def show(status: str) -> None:
        nonlocal status_width, status_at
        now = time.perf_counter()
        if now - status_at >= _STATUS_INTERVAL:
            print(f"\r{what} … {status}", end="", file=sys.stderr, flush=True)
            status_width, status_at = max(status_width, len(status)), now

    try:
        yield show
    finally:
        elapsed = f"{time.perf_counter() - started:.1f} s"
        ending = f"\r{what} … {elapsed.ljust(status_width)}" if status_width else f" {elapsed}"
        print(ending, file=sys.stderr, flush=True)


_STATUS_INTERVAL = 0.25  # seconds between two updates of a step's status on the terminal


def _show_nothing(status: str) -> None:
    """The status of a step whose line is not shown."""


def run(args) -> int:
    # The simulator has no matrix products big enough to share out, so more OpenBLAS threads only
    # cost start-up (about 0.06 s of a run) and crowd a worker per core. It matters only before
    # NumPy loads; a process that has NumPy already (a caller's, a test's) keeps its environment.
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from babblelab.simulate.parallel import workers_option
    from babblelab.simulate.run import (
        resolve_conditions,
        simulate,
        summary,
        with_feedback_condition,
        workers_worth_starting,
    )

    started = getattr(args, "started", None) or time.perf_counter()  # since main() began, when it did
    study = with_feedback_condition(load_config(args), args.condition)
    conditions = resolve_conditions(study, args.condition)
    if study.programme.enabled:
        return _run_programme(args, study, conditions)
    refuse_programme_options(args)
    if args.workers is None and args.dask is None:
        workers = workers_worth_starting(study, conditions, args.sessions, args.perception or study.perception.kind)
    else:
        workers = workers_option(args.workers)
    caregiver, population = caregiver_choice(args)
    update, close = progress_bar(args.sessions * len(conditions), not args.no_progress)
    try:
        result = simulate(study, caregiver, conditions, args.sessions, args.seed, args.perception,
                          parse_params(args.caregiver_param), progress=update, workers=workers,
                          dask_address=args.dask, population=population, record_levels=bool(args.out))
    finally:
        close()
    with stage("summarising", not args.no_progress):
        report = summary(result, started)
    if args.out:
        with writing_to(args.out):
            report = _write_out(Path(args.out), study, result, report, started, not args.no_progress)
    if args.json:
        print(json.dumps(report))
    else:
        _print_summary(report, args.out)
    return 0


def _write_out(out: Path, study, result, report: dict, started: float, progress: bool) -> dict:
    """The dataset, mar.png/svg and summary.json of ``result`` in ``out``; the report with the
    writing counted in its seconds."""
    from babblelab.simulate.array_export import write_run
    from babblelab.simulate.run import plot_mar, with_seconds

    update, close = progress_bar(result.sessions, progress, desc="writing")
    try:
        # The config is part of the data: analyze reads the MAR window and criterion from it.
        write_run(out, result, name=f"{study.title} (simulated)", study=study,
                  materials={"study.json": study.model_dump(mode="json")}, progress=update)
    finally:
        close()
    with stage("plotting", progress):
        plot_mar(result, out / "mar")
    report = with_seconds(report, started)  # the written data is part of the command's work
    (out / "summary.json").write_text(json.dumps(report, indent=2) + "\n")
    return report


def _run_programme(args, study, conditions: list[str]) -> int:
    from babblelab.simulate.programme import programme_report, run_programme

    if args.sessions < 2:
        raise UserError("--sessions: at least 2 participants per condition")
    caregiver, population = caregiver_choice(args)
    forgetting, attendance = forgetting_of(args), attendance_of(args)
    batches = run_programme(study, caregiver, conditions, args.sessions, args.seed, forgetting, args.perception,
                            parse_params(args.caregiver_param), population, memories=bool(args.out),
                            attendance=attendance)
    report = programme_report(study, caregiver, args.seed, args.sessions, forgetting, batches, attendance)
    if args.out:
        with writing_to(args.out):
            _write_programme_out(Path(args.out), study, batches, report, not args.no_progress)
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        print_programme(report)
        if args.out:
            print(f"  wrote {args.out}/ (a Psych-DS dataset: data/ with the adherence table and any retention "
                  "probes' table, dataset_description.json, README.md) and mar.png")
    return 0


def _write_programme_out(out: Path, study, batches: dict, report: dict, progress: bool) -> None:
    """Every participant's sessions as the export of a live programme (``simulate.programme_export``),
    with its adherence table; mar.png/svg; and summary.json: what the command prints."""
    from babblelab.export import write_export
    from babblelab.simulate.array_export import counted
    from babblelab.simulate.programme_export import (
        adherence_rows,
        plot_programme_mar,
        programme_records,
    )
    from babblelab.store.programme import ADHERENCE_COLUMNS

    total = sum(int(batch.days.size - (batch.days < 0).sum()) for batch in batches.values())
    update, close = progress_bar(total, progress, desc="writing")
    try:
        records = programme_records(study, batches, report["caregiver"], report["seed"])
        write_export(out, counted(records, update), name=f"{study.title} (simulated)", study=study,
                     materials={"study.json": study.model_dump(mode="json")},
                     extra_tables={"adherence": (ADHERENCE_COLUMNS, adherence_rows(study, batches, report["seed"]))})
    finally:
        close()
    with stage("plotting", progress):
        plot_programme_mar(report, study, out / "mar")
    (out / "summary.json").write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")


def print_programme(report: dict) -> None:
    inputs = report["programme"]
    half_life = inputs["half_life_days"]
    print(f"SIMULATED programme {report['study']}: {inputs['sessions']} sessions every {inputs['every_days']} days, "
          f"robot {inputs['robot']}, caregiver {report['caregiver']} forgetting with a half-life of "
          f"{'inf' if half_life is None else f'{half_life:g}'} days (keeps {inputs['retained_between_sessions']:.0%} "
          f"between on-time sessions); {report['participants_per_condition']} participants per condition; "
          f"{attendance_phrase(inputs)}")
    grows = bool(inputs.get("progression"))  # the vocabulary differs between sessions and participants only then
    print("  condition       session  done  late  missed  first trials  human acc.  terminal acc.  converged  retention"
          + ("  words (range)" if grows else ""))
    for name, rows in report["conditions"].items():
        for row in rows:
            cells = [_share(row[key]) for key in ("early_accuracy", "human_accuracy", "terminal_accuracy",
                                                   "converged", "retention_accuracy")]
            words = f"  {_words(row['vocabulary_size']):>13}" if grows else ""
            print(f"  {name:<14} {row['session']:>8}  {row['done']:>4}  {row['late']:>4}  {row['missed']:>6}  "
                  f"{cells[0]:>12}  {cells[1]:>10}  {cells[2]:>13}  {cells[3]:>9}  {cells[4]:>9}{words}")
    for name, total in report["adherence"].items():
        print(f"  programme adherence {name}: {total['rate']:.0%} ({total['done']} sessions done, {total['late']} "
              f"of them late, {total['missed']} missed)")


def attendance_phrase(inputs: dict) -> str:
    """How the simulated participants keep to the plan, in words (simulate's and power's headings)."""
    miss, late = inputs["miss_probability"], inputs["late_probability"]
    if not miss and not late:
        return "everyone comes on the due day"
    window = inputs["window_days"]
    return (f"each later session missed with chance {miss:g}, a done one late with chance {late:g} "
            f"(within {window} day{'s' if window != 1 else ''})")


def _words(size: dict | None) -> str:
    """A session's vocabulary size: the mean over the sessions done, and its range."""
    return "-" if size is None else f"{size['mean']:.2f} ({size['min']}-{size['max']})"


def _share(value) -> str:
    return "-" if value is None else f"{value:.3f}"


def _print_summary(report: dict, out) -> None:
    print(f"SIMULATED study {report['study']}: {report['sessions']} sessions, {report['iterations']} iterations "
          f"in {report['seconds']:.2f} s ({report['iterations_per_second']:,.0f} it/s; the simulation itself "
          f"{report['engine_seconds']:.2f} s), caregiver "
          f"{report['caregiver']}, perception {report['perception']}; {report['backend']}, {report['workers']} "
          f"worker{'s' if report['workers'] != 1 else ''}")
    for name, c in report["conditions"].items():
        median = c["median_convergence_time"]
        print(f"  {name:>14}: mean reward {c['mean_reward']:+.3f}, converged {c['converged_fraction']:.1%}, "
              f"median convergence {'censored' if median is None else f'{median:g}'}, "
              f"terminal accuracy {c['terminal_accuracy']:.3f}")
    if "effect" in report:
        e = report["effect"]
        print(f"  effect ({e['dot']} vs {e['nondot']}, mean reward): Hedges' g = {e['hedges_g']:.3f} "
              f"[{e['ci95'][0]:.3f}, {e['ci95'][1]:.3f}]")
    if out:
        print(f"  wrote {out}/ (a Psych-DS dataset: data/, dataset_description.json, README.md) and mar.png")
