"""``babblelab simulate`` gives the same trials and summary in this process, on local worker
processes and on a Dask cluster; a bad ``--dask`` address is one clear line."""

from __future__ import annotations

import json

import pytest

from babblelab.cli import main
from babblelab.dataset import find_table
from babblelab.errors import UserError
from babblelab.simulate.parallel import Workers
from babblelab.simulate.run import plan_chunks

WHERE_IT_RAN = ("seconds", "iterations_per_second", "engine_seconds", "engine_iterations_per_second", "backend", "workers")


@pytest.fixture(scope="module")
def dask_cluster():
    """A real cluster of two worker processes, so chunks and results really cross processes."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def _simulate(tmp_path, capsys, name: str, argv: list[str]) -> dict:
    """Summary (``--json``) and the exported trial and session tables of one CLI run."""
    out = tmp_path / name
    assert main(["simulate", "--json", "--no-progress", "--out", str(out), *argv]) == 0
    summary = json.loads(capsys.readouterr().out)
    return {"summary": summary, "trials": find_table(out, "trials").read_text(),
            "sessions": find_table(out, "sessions").read_text()}


def _results(run: dict) -> dict:
    """What must not depend on where the run happened (everything but timing and placement)."""
    return {**run, "summary": {k: v for k, v in run["summary"].items() if k not in WHERE_IT_RAN}}


def _assert_identical(runs: dict) -> None:
    reference = _results(runs["workers 1"])
    assert runs["workers 1"]["summary"]["backend"] == "this process"
    for label, run in runs.items():
        assert _results(run) == reference, label


def test_symbolic_results_are_identical_on_every_backend(tmp_path, capsys, dask_cluster):
    base = ["--sessions", "120", "--seed", "4"]
    runs = {label: _simulate(tmp_path, capsys, label.replace(" ", "-"), base + argv) for label, argv in {
        "workers 1": ["--workers", "1"],
        "workers 2": ["--workers", "2"],   # one chunk per condition
        "workers 3": ["--workers", "3"],   # each condition cut in two, chunks finishing in any order
        "dask": ["--dask", dask_cluster],
    }.items()}
    _assert_identical(runs)
    assert runs["workers 1"]["summary"]["sessions"] == 240 and "effect" in runs["workers 1"]["summary"]
    assert (runs["workers 2"]["summary"]["backend"], runs["workers 2"]["summary"]["workers"]) == ("local processes", 2)
    assert (runs["workers 3"]["summary"]["backend"], runs["workers 3"]["summary"]["workers"]) == ("local processes", 3)
    assert (runs["dask"]["summary"]["backend"], runs["dask"]["summary"]["workers"]) == ("dask", 2)


def test_sift_results_are_identical_on_every_backend(tmp_path, capsys, dask_cluster):
    # Real SIFT; a shorter visual development (which every worker process computes once) keeps it fast.
    config = tmp_path / "sift.toml"
    config.write_text('[perception]\nkind = "sift"\n\n[perception.params]\n"som.pretrain_views" = 8\n')
    # One condition, so two workers split its sessions between them.
    base = ["--config", str(config), "--condition", "dot", "--sessions", "4", "--max-iterations", "4", "--seed", "2"]
    runs = {label: _simulate(tmp_path, capsys, label.replace(" ", "-"), base + argv) for label, argv in {
        "workers 1": ["--workers", "1"],
        "workers 2": ["--workers", "2"],
        "dask": ["--dask", dask_cluster],
    }.items()}
    _assert_identical(runs)
    assert runs["workers 1"]["summary"]["perception"] == "sift"
    assert runs["workers 2"]["summary"]["workers"] == 2 and runs["dask"]["summary"]["backend"] == "dask"


def _bounds(chunks, condition: str) -> list[tuple[int, int]]:
    return [(c.first, c.stop) for c in chunks if c.condition == condition]


def test_chunks_tile_each_conditions_session_ids():
    # At most `chunk` sessions each: 11 sessions in 3 equal chunks.
    chunks = plan_chunks(["dot", "nondot"], 11, capacity=1, chunk=4)
    assert _bounds(chunks, "dot") == [(0, 3), (3, 7), (7, 11)]
    assert _bounds(chunks, "nondot") == [(11, 14), (14, 18), (18, 22)]
    # Enough chunks for 8 workers over two conditions: four per condition.
    assert _bounds(plan_chunks(["dot", "nondot"], 11, capacity=8), "nondot") == [(11, 13), (13, 16), (16, 19), (19, 22)]
    assert len(plan_chunks(["dot"], 3, capacity=8)) == 3  # never an empty chunk


@pytest.mark.parametrize("command", [["simulate", "--sessions", "5"], ["power", "--studies", "2", "--n", "3"]])
@pytest.mark.parametrize("address,fragment", [("nonsense", "missing port"), ("foo://host:1", "unknown address scheme")])
def test_bad_dask_address_is_one_clear_line(command, address, fragment, capsys):
    assert main([*command, "--no-progress", "--dask", address]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert err.startswith(f"babblelab: error: --dask {address}: cannot connect") and fragment in err


def test_unreachable_scheduler_names_the_address():
    with pytest.raises(UserError, match=r"--dask tcp://127\.0\.0\.1:1: cannot connect.*Timed out"), \
            Workers(dask_address="tcp://127.0.0.1:1", connect_timeout="1s"):
        pass


def test_workers_below_one_is_an_error(capsys):
    assert main(["simulate", "--sessions", "5", "--workers", "0", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "babblelab: error: --workers must be at least 1"


def test_by_default_only_a_long_run_starts_workers():
    from babblelab.simulate.parallel import default_workers
    from babblelab.simulate.run import workers_worth_starting
    from babblelab.study import default_study

    study = default_study()
    assert workers_worth_starting(study, ["dot", "nondot"], 100, "symbolic") == 1
    # Sending a symbolic batch's trials back costs about what simulating them does.
    assert workers_worth_starting(study, ["dot", "nondot"], 400_000, "symbolic") == 1
    assert workers_worth_starting(study, ["dot", "nondot"], 100, "sift") == default_workers()
    assert workers_worth_starting(study, ["dot", "nondot"], 1_000_000, "symbolic") == default_workers()
