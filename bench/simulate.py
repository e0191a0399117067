"""Throughput of the batched simulator against the step-by-step (live server) path.

Prints one JSON object. Both paths run the same sessions of the same study with the `atp`
caregiver and the symbolic perceiver, in the same process, on one core. The baseline is the
step-by-step path: one session at a time through ``Session.give``, as the server drives it.
Not a test: run it with ``.venv/bin/python bench/simulate.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(variable, "1")

import numpy as np  # noqa: E402

from babblelab.caregivers import load_caregiver  # noqa: E402
from babblelab.simulate.batch import run_batch  # noqa: E402
from babblelab.simulate.run import simulate  # noqa: E402
from babblelab.simulate.stepwise import drive_session  # noqa: E402
from babblelab.study import default_study  # noqa: E402


def _timed(work):
    wall, cpu = time.perf_counter(), time.process_time()
    result = work()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def batched(study, sessions: int, repeats: int) -> dict:
    """The simulator's own path (``simulate``: chunked batches), best CPU time of ``repeats``."""
    best = None
    for _ in range(repeats):
        run, wall, cpu = _timed(lambda: simulate(study, "atp", ["dot"], sessions, seed=1))
        if best is None or cpu < best["cpu_seconds"]:
            best = {"sessions": sessions, "iterations": run.iterations, "wall_seconds": wall, "cpu_seconds": cpu}
    best["iterations_per_second"] = best["iterations"] / best["cpu_seconds"]
    return best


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
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    study = default_study().with_overrides(end={"rule": "max_iterations", "max_iterations": args.iterations,
                                                "min_iterations": 1})
    run_batch(study, "dot", load_caregiver("atp"), 1, np.arange(10))  # warm imports and caches
    fast = batched(study, args.sessions, args.repeats)
    slow = stepwise(study, args.stepwise_sessions)
    print(json.dumps({
        "benchmark": "simulate",
        "model": {"caregiver": "atp", "perception": "symbolic", "policy": study.policy.name,
                  "end_rule": f"max_iterations={args.iterations}"},
        "measure": "iterations per CPU second of this process (one core)",
        "batched": fast,
        "baseline": {"name": "step-by-step Session.give path", **slow},
        "speedup_vs_baseline": fast["iterations_per_second"] / slow["iterations_per_second"],
        "targets": {"iterations_per_second": 2_000_000, "speedup_vs_baseline": 20},
        "machine": {"python": platform.python_version(), "numpy": np.__version__, "cpus": os.cpu_count(),
                    "load_average_1min": os.getloadavg()[0]},
    }, indent=2))


if __name__ == "__main__":
    main()
