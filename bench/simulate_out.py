"""``babblelab simulate --out``: the export written from the batches' arrays, against the
event-based writer (the named baseline, the live server's export), each beside the simulation
it writes.

Prints one JSON object with, for each ``--sessions`` size (sessions per condition, two conditions):
- ``stages``: a child process per run does what the command does (simulate, summarise, write
  the export, plot mar.png/svg) and times each stage, CPU and wall; ``array_writer`` and
  ``event_writer`` take turns for ``--repeats`` rounds; medians, and every run. Plotting is
  split into importing matplotlib and drawing.
- ``ratios``: the event writer's time over the array writer's, and the array writer's over
  the simulation's (the brief's aim: writing no more than a few times the simulation); and the
  command's wall time over the engine seconds it reports, with ``--out`` and without (the
  baseline), issue 18's figure. Each stage's CPU is split into user and system time: system time
  is mostly the kernel taking the bytes into the page cache, which no formatting can cut.
- ``disk_floor``: writing as many bytes of constant text to the same folder, which no writer can
  beat: what the file system alone costs.
- ``command``: ``babblelab simulate --sessions N --json --no-progress --workers 1`` as a user runs
  it, with and without ``--out``, timed from outside (interpreter start-up and imports included).
- ``bytes``: the size of every file written.
One warm-up run comes first, untimed, so no timed run compiles the batch engine's rules.
On a shared machine the load average says how many cores were really free: compare CPU times.
Not a test: run it with ``nice -n 10 .venv/bin/python bench/simulate_out.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import machine  # first: one BLAS thread before NumPy loads

BABBLELAB = Path(sys.executable).with_name("babblelab")
WRITERS = ("array_writer", "event_writer")
STAGES = ("simulate", "summary", "write", "plot_import", "plot_draw")


def _clock() -> tuple[float, float, float]:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return time.perf_counter(), usage.ru_utime, usage.ru_stime


def _since(start: tuple[float, float, float]) -> dict:
    """Wall and CPU seconds since ``start``; CPU split into user (formatting, in Python) and system
    (the kernel taking the bytes into the page cache, and fresh memory's first touch)."""
    wall, user, system = _clock()
    return {"wall": wall - start[0], "cpu": (user - start[1]) + (system - start[2]), "user": user - start[1],
            "sys": system - start[2]}


def child(writer: str, sessions: int, folder: Path) -> dict:
    """One run of the command's stages in this process; each stage's wall and CPU seconds."""
    from babblelab.simulate.run import plot_mar, simulate, summary
    from babblelab.study import default_study

    study = default_study()
    timings: dict[str, dict] = {}
    start = _clock()
    run = simulate(study, "atp", [c.name for c in study.conditions], sessions, seed=0, workers=1)
    timings["simulate"] = _since(start)
    start = _clock()
    summary(run)
    timings["summary"] = _since(start)
    options = {"name": f"{study.title} (simulated)", "study": study,
               "materials": {"study.json": study.model_dump(mode="json")}}
    start = _clock()
    if writer == "array_writer":
        from babblelab.simulate.array_export import covers, write_run

        assert covers(run), "the array writer would hand this run to the event-based writer"
        write_run(folder, run, **options)
    else:
        from babblelab.export import write_export
        from babblelab.simulate.run import records

        write_export(folder, records(run), **options)
    timings["write"] = _since(start)
    start = _clock()
    import babblelab.figures  # noqa: F401  (matplotlib and its pyplot)

    timings["plot_import"] = _since(start)
    start = _clock()
    plot_mar(run, folder / "mar")
    timings["plot_draw"] = _since(start)
    return {"iterations": run.iterations, "engine_seconds": run.engine_seconds, "stages": timings,
            "bytes": {str(p.relative_to(folder)): p.stat().st_size for p in sorted(folder.rglob("*")) if p.is_file()}}


def _child_run(writer: str, sessions: int, root: Path) -> dict:
    folder = Path(tempfile.mkdtemp(dir=root))
    try:
        printed = subprocess.run([sys.executable, __file__, "--child", writer, str(sessions), str(folder)],
                                 check=True, capture_output=True, text=True).stdout
        return json.loads(printed)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _median_stages(runs: list[dict]) -> dict:
    return {stage: {clock: statistics.median(run["stages"][stage][clock] for run in runs)
                    for clock in ("wall", "cpu", "user", "sys")}
            for stage in STAGES}


def disk_floor(total_bytes: int, root: Path) -> dict:
    """Writing ``total_bytes`` of constant text to a file in ``root``, as the writers write theirs."""
    block = "x" * (25 << 20)
    folder = Path(tempfile.mkdtemp(dir=root))
    try:
        start = _clock()
        with (folder / "floor.txt").open("w", encoding="utf-8") as file:
            left = total_bytes
            while left > 0:
                file.write(block[: min(left, len(block))])
                left -= len(block)
        return {"bytes": total_bytes, **_since(start)}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def command(sessions: int, root: Path, with_out: bool) -> dict:
    """The installed command in a child process, timed from outside."""
    folder = Path(tempfile.mkdtemp(dir=root))
    argv = [str(BABBLELAB), "simulate", "--sessions", str(sessions), "--json", "--no-progress", "--workers", "1"]
    if with_out:
        argv += ["--out", str(folder / "out")]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    try:
        printed = subprocess.run(argv, check=True, capture_output=True, text=True).stdout
    finally:
        wall = time.perf_counter() - started
        shutil.rmtree(folder, ignore_errors=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    report = json.loads(printed)
    return {"wall": wall, "cpu": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "summary_seconds": report["seconds"], "engine_seconds": report["engine_seconds"]}


def size(sessions: int, repeats: int, root: Path) -> dict:
    runs: dict[str, list[dict]] = {writer: [] for writer in WRITERS}
    commands: dict[str, list[dict]] = {"with_out": [], "without_out": []}
    for _ in range(repeats):
        for writer in WRITERS:
            runs[writer].append(_child_run(writer, sessions, root))
        for name in commands:
            commands[name].append(command(sessions, root, name == "with_out"))
    stages = {writer: _median_stages(writer_runs) for writer, writer_runs in runs.items()}
    written = runs["array_writer"][0]["bytes"]
    assert written == runs["event_writer"][0]["bytes"], "the two writers wrote files of different sizes"
    array, events = stages["array_writer"], stages["event_writer"]
    command_medians = {name: {key: statistics.median(run[key] for run in rows) for key in rows[0]}
                       for name, rows in commands.items()}
    return {
        "sessions_per_condition": sessions,
        "iterations": runs["array_writer"][0]["iterations"],
        "stages": stages,
        "ratios": {
            "event_writer_over_array_writer_cpu": events["write"]["cpu"] / array["write"]["cpu"],
            "event_writer_over_array_writer_wall": events["write"]["wall"] / array["write"]["wall"],
            "array_write_over_simulate_cpu": array["write"]["cpu"] / array["simulate"]["cpu"],
            "array_write_over_simulate_wall": array["write"]["wall"] / array["simulate"]["wall"],
            "array_write_and_plot_over_simulate_wall": (array["write"]["wall"] + array["plot_import"]["wall"]
                                                        + array["plot_draw"]["wall"]) / array["simulate"]["wall"],
            "command_with_out_over_without_wall": (command_medians["with_out"]["wall"]
                                                   / command_medians["without_out"]["wall"]),
            # issue 18's figure: the whole command's wall time over the simulation it reports
            # (engine_seconds), with --out and, the baseline, without
            "command_with_out_wall_over_engine": (command_medians["with_out"]["wall"]
                                                  / command_medians["with_out"]["engine_seconds"]),
            "command_without_out_wall_over_engine": (command_medians["without_out"]["wall"]
                                                     / command_medians["without_out"]["engine_seconds"]),
        },
        "disk_floor": disk_floor(sum(written.values()), root),
        "command": command_medians,
        "bytes": written,
        "runs": runs,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, nargs="+", default=[2_000, 20_000],
                        help="sessions per condition, one measurement each (default: 2000 20000)")
    parser.add_argument("--repeats", type=int, default=2, help="rounds of each writer and command (default: 2)")
    parser.add_argument("--root", default=tempfile.gettempdir(),
                        help="where the exports are written (default: the temporary folder; /dev/shm leaves the disk out)")
    parser.add_argument("--child", nargs=3, metavar=("WRITER", "SESSIONS", "DIR"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        writer, sessions, folder = args.child
        print(json.dumps(child(writer, int(sessions), Path(folder))))
        return
    root = Path(args.root)
    _child_run("array_writer", 1_000, root)  # a warm-up: 1,000 sessions or more run the compiled rules, now cached
    results = [size(sessions, args.repeats, root) for sessions in args.sessions]
    print(json.dumps({"bench": "simulate_out", "baseline": "event_writer", "machine": machine(),
                      "root": str(root), "repeats": args.repeats, "sizes": results,
                      "load_average_after": os.getloadavg()}, indent=2))


if __name__ == "__main__":
    main()
