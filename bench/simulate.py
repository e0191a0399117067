"""Throughput of the batched simulator against the step-by-step (live server) path, and the
wall time of one simulation on all local workers against one worker.

Prints one JSON object. Both paths run the same sessions of the same study with the `atp`
caregiver and the symbolic perceiver, in the same process, on one core. The baseline is the
step-by-step path: one session at a time through ``Session.give``, as the server drives it.
``old_engine`` runs the batched engine of another revision (``--old-engine``, default: the commit
before this benchmark's engine work) and of this tree side by side, each in a child process
importing its own ``src/``, alternating so both see the same load.
``numpy_rules`` runs the same batches with the compiled rules off (``BABBLELAB_KERNELS=numpy``:
the NumPy reference the kernels are tested equal to), and ``compile`` what a machine pays once:
importing numba and compiling every kernel into a fresh cache, then a process that loads them.
``parallel`` times one simulation (``--parallel-sessions`` of the same study) end to end, worker
start-up included, with ``--workers 1`` (its baseline) and with every core; on a shared machine
the load average says how many of those cores were really free.
Not a test: run it with ``.venv/bin/python bench/simulate.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
from contextlib import nullcontext
from io import BytesIO
from pathlib import Path

from timing import timed as _timed  # first: one BLAS thread before NumPy loads

# isort: split

import numpy as np

from babblelab import kernels
from babblelab.caregivers import load_caregiver
from babblelab.simulate.batch import run_batch
from babblelab.simulate.parallel import default_workers
from babblelab.simulate.run import simulate
from babblelab.simulate.stepwise import drive_session
from babblelab.study import default_study

# A process's first two batches of a size fault in the memory it keeps for the next ones (the
# result still alive and the next one's: records, robot state, caregiver traces, in 2 MB pages,
# for which the kernel may first compact memory): tens of ms of system time each, paid once.
SETTLING_RUNS = 2


def batched(study, sessions: int, repeats: int) -> dict:
    """The simulator's own path (``simulate``: chunked batches), best CPU time of ``repeats``
    after ``SETTLING_RUNS`` runs, reported apart; every repeat's CPU seconds and the median too."""
    def run_once() -> tuple[int, float, float]:
        # Only the figures are kept: a run kept alive keeps its record's memory from the next runs.
        run, wall, cpu = _timed(lambda: simulate(study, "atp", ["dot"], sessions, seed=1, workers=1))
        return run.iterations, wall, cpu

    settling = [run_once()[2] for _ in range(SETTLING_RUNS)]
    runs = [run_once() for _ in range(repeats)]
    iterations, wall, cpu = min(runs, key=lambda timed: timed[2])
    cpus = sorted(timed[2] for timed in runs)
    return {"sessions": sessions, "iterations": iterations, "wall_seconds": wall, "cpu_seconds": cpu,
            "iterations_per_second": iterations / cpu, "median_iterations_per_second": iterations / cpus[len(cpus) // 2],
            "cpu_seconds_of_repeats": [timed[2] for timed in runs], "settling_runs_cpu_seconds": settling}


def as_the_command_runs(sessions: int, repeats: int) -> dict:
    """The engine as ``simulate --sessions N --json`` runs it: the default study (sessions end when
    they converge, so the batches shrink), both conditions, no need levels kept; best CPU of
    ``repeats``, compiled and with the NumPy rules. Loading the compiled rules is in ``compile``."""
    study, figures = default_study(), {}
    for name, compiled in (("compiled_rules", True), ("numpy_rules", False)):
        best = None
        for _ in range(repeats):
            # Compiled: the switch as a command has it (from kernels.MIN_ROWS rows on).
            with nullcontext() if compiled else kernels.using(False):
                run, wall, cpu = _timed(lambda: simulate(study, "atp", ["dot", "nondot"], sessions, seed=0, workers=1,
                                                         record_levels=False))
            if best is None or cpu < best["cpu_seconds"]:
                best = {"iterations": run.iterations, "wall_seconds": wall, "cpu_seconds": cpu}
        best["iterations_per_second"] = best["iterations"] / best["cpu_seconds"]
        figures[name] = best
    return {"sessions_per_condition": sessions, "end_rule": "converged (the default study)", **figures,
            "speedup_of_compiled": figures["compiled_rules"]["iterations_per_second"]
            / figures["numpy_rules"]["iterations_per_second"]}


def numpy_rules(study, sessions: int, repeats: int) -> dict:
    with kernels.using(False):
        return batched(study, sessions, repeats)


# A first run in a fresh process: numba's import, then one short batch big enough to run compiled
# (kernels.MIN_ROWS sessions, 2 trials each), which compiles or loads every kernel it uses.
_FIRST_RUN = """
import json, time
import numpy as np
t = {"started": (time.perf_counter(), time.process_time())}
def lap(name):
    t[name] = (time.perf_counter(), time.process_time())
import numba
lap("numba_imported")
from babblelab import kernels
from babblelab.caregivers import load_caregiver
from babblelab.simulate.batch import run_batch
from babblelab.study import default_study
lap("babblelab_imported")
short = default_study().with_overrides(end={"rule": "max_iterations", "max_iterations": 2, "min_iterations": 1})
run_batch(short, "dot", load_caregiver("atp"), 1, np.arange(kernels.MIN_ROWS))
lap("first_batch_done")
names = list(t)
print(json.dumps({f"{b}_after_{a}": {"wall_seconds": t[b][0] - t[a][0], "cpu_seconds": t[b][1] - t[a][1]}
                  for a, b in zip(names, names[1:])}))
"""


def compile_cost() -> dict:
    """What the first run on a machine pays (empty cache) and what every later process pays."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "OMP_NUM_THREADS": "1"}
        runs = [json.loads(subprocess.run([sys.executable, "-c", _FIRST_RUN], check=True, capture_output=True,
                                          text=True, env=env).stdout) for _ in range(2)]
    return {"measure": "child processes sharing one fresh numba cache directory; the first batch is "
                       "kernels.MIN_ROWS sessions of 2 trials",
            "first_process_empty_cache": runs[0], "second_process_cache_filled": runs[1]}


def parallel(study, sessions: int, workers: int, repeats: int) -> dict:
    """Best wall time of ``repeats`` for the same simulation on 1 worker and on ``workers``."""
    def best_wall(count: int) -> dict:
        runs = [_timed(lambda: simulate(study, "atp", ["dot"], sessions, seed=1, workers=count)) for _ in range(repeats)]
        run, wall, _ = min(runs, key=lambda timed: timed[1])
        return {"workers": run.workers, "backend": run.backend, "iterations": run.iterations, "wall_seconds": wall}

    one, many = best_wall(1), best_wall(workers)
    assert one["iterations"] == many["iterations"]  # the same simulation, wherever it ran
    return {"sessions": sessions, "measure": "wall seconds of simulate(), worker start-up included; best of repeats",
            "baseline": {"name": "1 worker (this process)", **one}, "all_workers": many,
            "speedup_vs_1_worker": one["wall_seconds"] / many["wall_seconds"]}


REPO = Path(__file__).resolve().parents[1]
OLD_ENGINE = "2b23b2a"  # main before this engine work (a7e9ebe: main before the atp rework, 761ed0e)
# Runs in a child process against one tree's src/: only calls every revision has.
_ENGINE_RUN = """
import json, sys, time
import numpy as np
from babblelab.caregivers import load_caregiver
from babblelab.simulate.batch import run_batch
from babblelab.study import default_study
sessions, iterations, repeats = map(int, sys.argv[1:4])
study = default_study().with_overrides(end={"rule": "max_iterations", "max_iterations": iterations, "min_iterations": 1})
run_batch(study, "dot", load_caregiver("atp"), 1, np.arange(2000))  # big enough to load any compiled rules
best = None
for _ in range(repeats):
    wall, cpu = time.perf_counter(), time.process_time()
    done = int(run_batch(study, "dot", load_caregiver("atp"), 1, np.arange(sessions)).iterations.sum())
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    if best is None or cpu < best["cpu_seconds"]:
        best = {"iterations": done, "cpu_seconds": cpu, "wall_seconds": wall}
print(json.dumps(best))
"""


def source_tree(revision: str, into: Path) -> Path:
    """``src/`` of ``revision`` of this repository, unpacked under ``into``."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", revision, "src"],
                             check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return into / "src"


def engine_run(src: Path, sessions: int, iterations: int, repeats: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", _ENGINE_RUN, str(sessions), str(iterations), str(repeats)],
                         check=True, capture_output=True, text=True, env=env, cwd=src).stdout
    return json.loads(out)


# Batches a child process times, after its warm-up: its first big batch touches fresh memory
# (tens of ms of system time, more where the kernel compacts memory for 2 MB pages).
BATCHES_PER_CHILD = 3


def old_engine(revision: str, sessions: int, iterations: int, rounds: int) -> dict:
    """Best CPU time of a batch of ``sessions`` on this tree's engine and on ``revision``'s."""
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": REPO / "src", revision: source_tree(revision, Path(tmp))}
        best = {}
        for _ in range(rounds):  # alternating, so both see the same load
            for name, src in trees.items():
                run = engine_run(src, sessions, iterations, BATCHES_PER_CHILD)
                if name not in best or run["cpu_seconds"] < best[name]["cpu_seconds"]:
                    best[name] = run
    for run in best.values():
        run["iterations_per_second"] = run["iterations"] / run["cpu_seconds"]
    this, old = best["this tree"], best[revision]
    return {"sessions": sessions, "measure": f"run_batch, best CPU time of {BATCHES_PER_CHILD} batches in each round's own process",
            "this_tree": this, "baseline": {"name": f"engine at {revision}", "revision": revision, **old},
            "speedup_vs_old_engine": this["iterations_per_second"] / old["iterations_per_second"]}


def stepwise(study, sessions: int) -> dict:
    def work():
        return sum(int(drive_session(study, "dot", load_caregiver("atp"), 1, k).robot.iteration[0])
                   for k in range(sessions))

    iterations, wall, cpu = _timed(work)
    return {"sessions": sessions, "iterations": iterations, "wall_seconds": wall, "cpu_seconds": cpu,
            "iterations_per_second": iterations / cpu}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=10_000, help="sessions in the batch")
    parser.add_argument("--iterations", type=int, default=40, help="fixed iterations per session")
    parser.add_argument("--stepwise-sessions", type=int, default=100)
    parser.add_argument("--command-sessions", type=int, default=20_000,
                        help="sessions per condition of the default-study run (as_the_command_runs)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batched-repeats", type=int, default=7,
                        help="timed repeats of the batched engine (0.1 s each): the machine's slow phases last "
                             "seconds, so a few more repeats find its fast ones more often; the median is reported too")
    parser.add_argument("--parallel-sessions", type=int, default=40_000, help="sessions of the 1 vs all workers run")
    parser.add_argument("--workers", type=int, default=default_workers(), help="all workers (default: every core)")
    parser.add_argument("--old-engine", default=OLD_ENGINE, metavar="REVISION",
                        help=f"the revision whose engine is the second baseline (default: {OLD_ENGINE})")
    args = parser.parse_args()
    load_at_start = os.getloadavg()
    study = default_study().with_overrides(end={"rule": "max_iterations", "max_iterations": args.iterations,
                                                "min_iterations": 1})
    run_batch(study, "dot", load_caregiver("atp"), 1, np.arange(2000))  # warm imports, caches, compiled rules
    fast = batched(study, args.sessions, args.batched_repeats)
    command = as_the_command_runs(args.command_sessions, args.repeats)
    reference = numpy_rules(study, args.sessions, args.repeats)
    slow = stepwise(study, args.stepwise_sessions)
    side_by_side = parallel(study, args.parallel_sessions, args.workers, args.repeats)
    engines = old_engine(args.old_engine, args.sessions, args.iterations, args.repeats)
    print(json.dumps({
        "benchmark": "simulate",
        "model": {"caregiver": "atp", "perception": "symbolic", "policy": study.policy.name,
                  "end_rule": f"max_iterations={args.iterations}"},
        "measure": "iterations per CPU second of this process (one core)",
        "batched": fast,
        "baseline": {"name": "step-by-step Session.give path", **slow},
        "speedup_vs_baseline": fast["iterations_per_second"] / slow["iterations_per_second"],
        "compiled_rules": kernels.on(args.sessions),
        "as_the_command_runs": command,
        "numpy_rules": {"name": "the same batches with BABBLELAB_KERNELS=numpy (the reference rules)", **reference,
                        "speedup_of_compiled": fast["iterations_per_second"] / reference["iterations_per_second"]},
        "compile": compile_cost(),
        "targets": {"iterations_per_second": 5_000_000, "speedup_vs_baseline": 20},
        "old_engine": engines,
        "parallel": side_by_side,
        "machine": {"python": platform.python_version(), "numpy": np.__version__, "cpus": os.cpu_count(),
                    "load_average_1_5_15min_at_start": load_at_start, "load_average_1_5_15min_at_end": os.getloadavg()},
    }, indent=2))


if __name__ == "__main__":
    main()
