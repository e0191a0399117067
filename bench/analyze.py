"""``babblelab analyze`` of large simulated exports: this tree against a named baseline revision.

Prints one JSON object. For each export size (sessions per condition of the demo study; default
2 x 2,000), the export is simulated once, then ``babblelab analyze EXPORT --out DIR`` runs as a
user runs it (a child process, default options, no progress lines), ``--repeats`` rounds taking
turns with the same command at ``--baseline`` (its ``src/`` unpacked from git and run from this
environment), so a change in the machine's load falls on both. Each run gives its wall and CPU
time (user + system, from outside: start-up and imports included); the medians, the speed-up and
whether both trees wrote the same files, byte for byte (stats.json, the tables, report.html and
the figures), follow. Before timing, each tree analyses the small test export once, so neither
pays for compiling its Python files in the timed runs.
On a shared machine the load average says how many cores were really free: compare CPU times.
Not a test: run it with ``nice -n 10 .venv/bin/python bench/analyze.py``.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from simulate import source_tree  # bench/simulate.py
from timing import machine

BABBLELAB = Path(sys.executable).with_name("babblelab")
# How the executable started a command before it had an entry point of its own.
OLD_ENTRY = "import sys; from babblelab.cli import main; sys.exit(main())"
DEFAULT_BASELINE = "b7783f7"  # main when this work began
SMALL_EXPORT = Path(__file__).resolve().parents[1] / "tests" / "data" / "export_fixture"
# timing.py gives this process one BLAS thread; the command runs with the threads a user's has.
THREAD_LIMITS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def simulated_export(sessions: int, folder: Path) -> Path:
    export = folder / f"export-{sessions}"
    subprocess.run([str(BABBLELAB), "simulate", "--sessions", str(sessions), "--out", str(export), "--no-progress",
                    "--json", "--workers", "1"], check=True, capture_output=True)
    return export


def analyze(prefix: list[str], env: dict, export: Path, out: Path) -> dict:
    """One ``analyze`` child process: its wall and CPU time from outside."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    as_a_user = {name: value for name, value in os.environ.items() if name not in THREAD_LIMITS}
    subprocess.run([*prefix, "analyze", str(export), "--out", str(out), "--no-progress"], check=True,
                   capture_output=True, env={**as_a_user, **env})
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"wall_seconds": wall, "cpu_seconds": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "load_average_after": os.getloadavg()[0]}


def differing_files(left: Path, right: Path) -> list[str]:
    """Files of either report folder that the other lacks or holds with other bytes."""
    names = {p.relative_to(left) for p in left.rglob("*") if p.is_file()} | \
            {p.relative_to(right) for p in right.rglob("*") if p.is_file()}
    return sorted(str(name) for name in names
                  if not ((left / name).is_file() and (right / name).is_file()
                          and filecmp.cmp(left / name, right / name, shallow=False)))


def compared(variants: dict[str, tuple[list[str], dict]], export: Path, scratch: Path, repeats: int) -> dict:
    runs: dict[str, list[dict]] = {name: [] for name in variants}
    for round_number in range(repeats):
        for name, (prefix, env) in variants.items():
            runs[name].append(analyze(prefix, env, export, scratch / f"{name}-{round_number}".replace(" ", "-")))
    result: dict = {}
    for name, done in runs.items():
        result[name] = {"median_wall_seconds": statistics.median(r["wall_seconds"] for r in done),
                        "median_cpu_seconds": statistics.median(r["cpu_seconds"] for r in done), "runs": done}
    ours, old = result["this tree"], result["baseline"]
    result["speedup_cpu"] = old["median_cpu_seconds"] / ours["median_cpu_seconds"]
    result["speedup_wall"] = old["median_wall_seconds"] / ours["median_wall_seconds"]
    result["files_that_differ"] = differing_files(scratch / "this-tree-0", scratch / "baseline-0")
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[2000], help="sessions per condition")
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds of both trees per size")
    parser.add_argument("--baseline", default=DEFAULT_BASELINE, help="the revision whose analyze is the baseline")
    args = parser.parse_args()
    load_at_start = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp)
        variants = {"this tree": ([str(BABBLELAB)], {}),
                    "baseline": ([sys.executable, "-c", OLD_ENTRY],
                                 {"PYTHONPATH": str(source_tree(args.baseline, scratch / "baseline"))})}
        for name, (prefix, env) in variants.items():
            analyze(prefix, env, SMALL_EXPORT, scratch / f"warm-up-{name}".replace(" ", "-"))
        sizes = {}
        for sessions in args.sizes:
            export = simulated_export(sessions, scratch)
            sizes[f"2x{sessions}"] = compared(variants, export, scratch / f"reports-{sessions}", args.repeats)
    print(json.dumps({"benchmark": "analyze", "command": "babblelab analyze EXPORT --out DIR --no-progress",
                      "export": "babblelab simulate --sessions N --out EXPORT (demo study, both conditions)",
                      "baseline": args.baseline, "repeats": args.repeats,
                      "machine": {**machine(), "load_average_at_start": load_at_start}, "sizes": sizes}, indent=2))


if __name__ == "__main__":
    main()
