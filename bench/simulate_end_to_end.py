"""``babblelab simulate`` end to end: the whole command against the simulation inside it, and
the vectorised per-session metrics against the per-session reference path.

Prints one JSON object:
- ``command``: ``babblelab simulate --sessions N --json`` run as a user runs it (the installed
  executable, a child process, one worker), timed from outside (wall and CPU: interpreter
  start-up, imports and shutdown included, which the summary's own ``seconds`` cannot see),
  ``--repeats`` times after one warm-up run, medians and every run. Beside it the summary's
  ``seconds`` (all the work from main() on) and ``engine_seconds`` (the batches alone).
  Targets: the whole command at most 2x the simulation, and at least 1 M iterations per
  second of wall time end to end, in every run.
- ``baseline``: the same command at another revision (``--baseline``, default: main when this
  work began), its ``src/`` unpacked from git and run from this environment with its own
  compiled-rules cache, alternating with this tree's runs so both see the same load.
- ``engine_alone``: the same simulation in this process after a warm-up (imports and loading
  the compiled rules excluded): what the command's CPU time is held to on a loaded machine.
- ``numpy_rules``: the command once with ``BABBLELAB_KERNELS=numpy``.
- ``with_out``: the command with ``--out DIR`` (``--out-sessions`` per condition; 0 skips it).
- ``metrics``: every session's outcomes vectorised per batch against ``summarize`` per session.
On a shared machine the load average says how many cores were really free: compare CPU times.
Not a test: run it with ``nice -n 10 .venv/bin/python bench/simulate_end_to_end.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import machine, timed  # first: one BLAS thread before NumPy loads

BABBLELAB = Path(sys.executable).with_name("babblelab")
# How the executable started a command before it had an entry point of its own.
OLD_ENTRY = "import sys; from babblelab.cli import main; sys.exit(main())"
DEFAULT_BASELINE = "0a6ec7d"
TARGET_RATIO = 2.0
TARGET_RATE = 1_000_000
# timing.py gives this process one BLAS thread; the command runs with the threads a user's has.
THREAD_LIMITS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def command(prefix: list[str], sessions: int, env: dict | None = None, out: str | None = None) -> dict:
    """One ``simulate`` child process: its wall and CPU time from outside, and its summary's timings."""
    argv = [*prefix, "simulate", "--sessions", str(sessions), "--json", "--no-progress", "--workers", "1"]
    if out is not None:
        argv += ["--out", out]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    as_a_user = {name: value for name, value in os.environ.items() if name not in THREAD_LIMITS}
    printed = subprocess.run(argv, check=True, capture_output=True, text=True, env={**as_a_user, **(env or {})}).stdout
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    summary = json.loads(printed)
    return {"iterations": summary["iterations"], "wall_seconds": wall,
            "cpu_seconds": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "summary_seconds": summary["seconds"], "engine_seconds": summary["engine_seconds"],
            # what the summary's seconds cannot see: interpreter start-up, imports before main(), shutdown
            "outside_main_seconds": wall - summary["seconds"],
            "outside_the_simulation_seconds": wall - summary["engine_seconds"],
            "whole_over_engine": wall / summary["engine_seconds"],
            "iterations_per_wall_second": summary["iterations"] / wall}


def medians(runs: list[dict]) -> dict:
    """The median of each figure over the runs, how many met both targets, and the runs."""
    figures = {key: statistics.median(run[key] for run in runs) for key in runs[0] if key != "iterations"}
    met = sum(run["whole_over_engine"] <= TARGET_RATIO and run["iterations_per_wall_second"] >= TARGET_RATE
              for run in runs)
    return {"iterations": runs[0]["iterations"], **figures, "runs_meeting_both_targets": f"{met} of {len(runs)}", "runs": runs}


def alternating(variants: dict[str, tuple[list[str], dict]], sessions: int, repeats: int) -> dict[str, dict]:
    """Each variant once to warm up (its compiled rules load from a filled cache after), then
    ``repeats`` rounds taking turns, so a change in the machine's load falls on all of them."""
    for prefix, env in variants.values():
        command(prefix, sessions, env)
    runs: dict[str, list[dict]] = {name: [] for name in variants}
    for _ in range(repeats):
        for name, (prefix, env) in variants.items():
            runs[name].append(command(prefix, sessions, env))
    return {name: medians(done) for name, done in runs.items()}


def baseline_tree(revision: str, into: Path) -> tuple[list[str], dict]:
    """How to run the command at ``revision``: its own sources and compiled-rules cache."""
    from simulate import source_tree  # bench/simulate.py

    src = source_tree(revision, into)
    return [sys.executable, "-c", OLD_ENTRY], {"PYTHONPATH": str(src), "NUMBA_CACHE_DIR": str(into / "numba-cache")}


def engine_alone(sessions: int, repeats: int) -> dict:
    """The same simulation in this process, after a warm-up: median wall and CPU time."""
    from babblelab.simulate.run import simulate
    from babblelab.study import default_study

    study = default_study()
    conditions = [c.name for c in study.conditions]
    simulate(study, "atp", conditions, 2_000, seed=0)  # loads the compiled rules
    runs = [timed(lambda: simulate(study, "atp", conditions, sessions, seed=0)) for _ in range(repeats)]
    return {"iterations": runs[0][0].iterations, "wall_seconds": statistics.median(wall for _, wall, _ in runs),
            "cpu_seconds": statistics.median(cpu for _, _, cpu in runs)}


def compared(whole: dict, engine: dict) -> dict:
    assert whole["iterations"] == engine["iterations"]  # the same simulation
    return {"command_cpu_over_engine_alone_cpu": whole["cpu_seconds"] / engine["cpu_seconds"],
            "command_wall_over_engine_alone_wall": whole["wall_seconds"] / engine["wall_seconds"],
            "iterations_per_command_cpu_second": whole["iterations"] / whole["cpu_seconds"],
            "non_engine_cpu_seconds": whole["cpu_seconds"] - engine["cpu_seconds"]}


def with_out(sessions: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        written = command([str(BABBLELAB)], sessions, out=os.path.join(tmp, "out"))
    return {"sessions_per_condition": sessions, **written,
            "cpu_over_engine_alone_cpu": written["cpu_seconds"] / engine_alone(sessions, 1)["cpu_seconds"]}


def metrics(sessions: int) -> dict:
    """Per-session outcomes of one run: vectorised per batch vs ``summarize`` session by session."""
    from babblelab.simulate.run import simulate
    from babblelab.study import default_study

    study = default_study()
    run = simulate(study, "atp", [c.name for c in study.conditions], sessions, seed=0)
    batches = [b for chunks in run.batches.values() for b in chunks]
    _, fast_wall, fast_cpu = timed(lambda: [b.metrics for b in batches])
    _, slow_wall, slow_cpu = timed(lambda: [b.summary(i) for b in batches for i in range(len(b.sessions))])
    return {"sessions": run.sessions, "vectorised": {"wall_seconds": fast_wall, "cpu_seconds": fast_cpu},
            "baseline": {"name": "session.metrics.summarize per session", "wall_seconds": slow_wall,
                         "cpu_seconds": slow_cpu},
            "speedup_vs_baseline_cpu": slow_cpu / fast_cpu}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=50_000, help="sessions per condition of the command")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of the command and of its baseline")
    parser.add_argument("--baseline", default=DEFAULT_BASELINE, help="the revision whose command is the baseline")
    parser.add_argument("--out-sessions", type=int, default=2_000, help="sessions per condition with --out (0: skip)")
    parser.add_argument("--metrics-sessions", type=int, default=10_000, help="sessions per condition of the metrics")
    args = parser.parse_args()
    load_at_start = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        variants = {"this tree": ([str(BABBLELAB)], {}), "baseline": baseline_tree(args.baseline, Path(tmp))}
        timings = alternating(variants, args.sessions, args.repeats)
    whole, old = timings["this tree"], timings["baseline"]
    engine = engine_alone(args.sessions, 3)
    numpy_rules = command([str(BABBLELAB)], args.sessions, {"BABBLELAB_KERNELS": "numpy"})
    report = {
        "benchmark": "simulate_end_to_end",
        "model": {"caregiver": "atp", "perception": "symbolic", "study": "built-in demo study, both conditions",
                  "sessions_per_condition": args.sessions},
        "command": {**whole, **compared(whole, engine)},
        "baseline": {"name": f"the same command at {args.baseline}", "revision": args.baseline, **old,
                     **compared(old, engine),
                     "wall_speedup": old["wall_seconds"] / whole["wall_seconds"],
                     "cpu_speedup": old["cpu_seconds"] / whole["cpu_seconds"]},
        "engine_alone": engine,
        "numpy_rules": {"name": "the same command with BABBLELAB_KERNELS=numpy", **numpy_rules},
        "targets": {"whole_over_engine": TARGET_RATIO, "iterations_per_wall_second": TARGET_RATE},
    }
    if args.out_sessions:
        report["with_out"] = with_out(args.out_sessions)
    report["metrics"] = metrics(args.metrics_sessions)
    report["machine"] = {**machine(), "load_average_1_5_15min_at_start": load_at_start}
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
