"""The array-based writer of a simulated run writes the same bytes as the event-based writer
(the live server's), in every file of the dataset, for many set-ups; and it reports progress."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest

from babblelab import export
from babblelab.caregivers import load_caregiver
from babblelab.export import write_export
from babblelab.simulate import array_export
from babblelab.simulate.batch import BatchResult, run_batch
from babblelab.simulate.run import SimulationRun, records, simulate, with_feedback_condition
from babblelab.study import default_study

# name -> (study overrides, caregiver, caregiver parameters)
SETUPS = {
    "default": ({}, "atp", None),
    "fixed length": ({"end": {"rule": "max_iterations", "max_iterations": 7, "min_iterations": 1}}, "atp", None),
    "greedy, needs fulfilled": ({"end": {"rule": "needs_fulfilled", "fulfilled_times": 2},
                                 "policy": {"name": "greedy"}}, "atp", None),
    "ucb1, first of ties": ({"policy": {"name": "ucb1", "ties": "first"}}, "wsls", None),
    "softmax, noisy motivation": ({"motivation": {"noise": 0.02}, "policy": {"name": "softmax"}}, "atp", None),
    "lapse and perseveration": ({}, "atp", {"lapse": 0.2, "perseveration": 0.3}),
    "associative caregiver": ({}, "associative", None),
    "random caregiver, fixed words": ({"vocabulary": {"words": ["lumo", "kita", "peso", "naru"]}}, "random", None),
}


def _files(folder: Path) -> dict[str, bytes]:
    return {str(path.relative_to(folder)): path.read_bytes() for path in sorted(folder.rglob("*")) if path.is_file()}


def _both_writers(run: SimulationRun, tmp_path: Path) -> tuple[dict, dict]:
    """Every file of the run's export from each writer, after checking the array writer covers the run."""
    assert array_export.covers(run), "the array writer would hand this run to the event-based writer"
    study = run.study
    options = {"name": f"{study.title} (simulated)", "study": study,
               "materials": {"study.json": study.model_dump(mode="json")}}
    from_events = write_export(tmp_path / "events", records(run), **options)
    from_arrays = array_export.write_run(tmp_path / "arrays", run, **options)
    assert from_arrays == from_events
    return _files(tmp_path / "events"), _files(tmp_path / "arrays")


def _assert_same_files(events: dict, arrays: dict) -> None:
    assert sorted(arrays) == sorted(events)
    for name, content in events.items():
        assert arrays[name] == content, f"{name} differs"


def _sessions(files: dict) -> list[dict]:
    name = next(n for n in files if n.endswith("sessions_data.csv"))
    return list(csv.DictReader(io.StringIO(files[name].decode())))


@pytest.mark.parametrize("setup", SETUPS)
def test_both_writers_write_the_same_bytes(setup, tmp_path, monkeypatch):
    overrides, caregiver, params = SETUPS[setup]
    study = default_study().with_overrides(**overrides) if overrides else default_study()
    monkeypatch.setattr(array_export, "WRITE_CHUNK", 7)  # several chunks per batch, the last one short
    run = simulate(study, caregiver, [c.name for c in study.conditions], 24, seed=5, caregiver_params=params)
    events, arrays = _both_writers(run, tmp_path)
    _assert_same_files(events, arrays)
    assert any(name.endswith("events.jsonl") for name in events) and len(events) >= 8
    sessions = _sessions(events)
    assert len(sessions) == 48 and {row["condition"] for row in sessions} == {"dot", "nondot"}


def test_censored_sessions_a_common_condition_and_several_batches(tmp_path):
    """Censored and converged sessions side by side, a feedback kind the study lacks, a condition
    whose sessions came in two batches (as the chunks of a large run do), and vocabularies held as
    tuples of words rather than codes."""
    study = with_feedback_condition(default_study(), "common")
    caregiver = load_caregiver("atp")
    batches = {"dot": [run_batch(study, "dot", caregiver, 3, np.arange(0, 9)),
                       run_batch(study, "dot", caregiver, 3, np.arange(9, 30))],
               "common": [run_batch(study, "common", caregiver, 3, np.arange(30, 50))]}
    common = batches["common"][0]
    common.vocabulary = [common.vocabulary[i] for i in range(len(common.sessions))]  # words as tuples, not codes
    run = SimulationRun(study, "atp", 3, "symbolic", batches=batches)
    events, arrays = _both_writers(run, tmp_path)
    _assert_same_files(events, arrays)
    censored = [row["censored"] for row in _sessions(events)]
    assert "true" in censored and "false" in censored
    questionnaires = next(content for name, content in events.items() if "questionnaires" in name)
    assert questionnaires.count(b"\n") == 1  # a model caregiver answers no questionnaire: the header alone


def test_rendered_pictures_are_logged_alike(tmp_path):
    """A SIFT batch records each given object's rendered view by its seed. Here the seeds are set
    on a symbolic batch (SIFT itself takes seconds to start and is not what is compared)."""
    study = default_study()
    batch = run_batch(study, "dot", load_caregiver("atp"), 1, np.arange(8))
    seeds = np.random.default_rng(0).integers(0, 2**40, batch.trials["view_seed"].shape)
    batch.trials["view_seed"] = np.where(batch.trials["reward"] != 0, seeds, -1)
    batch.trials["view_seed"][:, 0] = -1  # one session without pictures
    run = SimulationRun(study, "atp", 1, "sift", batches={"dot": [batch]})
    events, arrays = _both_writers(run, tmp_path)
    _assert_same_files(events, arrays)
    assert b'"view": {"kind": "rendered", "seed": ' in events["data/events.jsonl"]
    assert b'"view": null' in events["data/events.jsonl"]


class _BatchLoggingMore(BatchResult):
    """A batch whose outcome events carry a key the array writer has no array for."""

    def events(self, i: int):
        log = super().events(i)
        for event in log:
            if event.type == "outcome":
                event.data["note"] = "seen"
        return log


def test_a_run_the_array_writer_does_not_cover_is_written_from_its_events(tmp_path):
    study = default_study()
    batch = run_batch(study, "dot", load_caregiver("atp"), 2, np.arange(6))
    more = _BatchLoggingMore(**{name: getattr(batch, name) for name in BatchResult.__dataclass_fields__})
    run = SimulationRun(study, "atp", 2, "symbolic", batches={"dot": [more]})
    assert not array_export.covers(run)
    progress: list[int] = []
    counts = array_export.write_run(tmp_path / "out", run, name="x", study=study, progress=progress.append)
    assert counts["sessions"] == 6 and progress == [1] * 6
    assert b'"note": "seen"' in (tmp_path / "out" / "data" / "events.jsonl").read_bytes()


def test_progress_is_reported_chunk_by_chunk(tmp_path, monkeypatch):
    monkeypatch.setattr(array_export, "WRITE_CHUNK", 4)
    study = default_study()
    run = simulate(study, "atp", ["dot", "nondot"], 10, seed=0)
    progress: list[int] = []
    array_export.write_run(tmp_path / "out", run, name="x", study=study, progress=progress.append)
    assert progress == [4, 4, 2, 4, 4, 2]


def test_a_column_keeps_each_values_own_text():
    """Distinct values are formatted once: -0.0 and 0.0 (equal numbers) and NaN keep their texts."""
    values = np.array([0.0, -0.0, math.nan, 0.1, math.inf, 0.1, -0.0, 1e-300, 2.5e16])
    column = array_export.coded(values, array_export._cells)
    texts = [column.texts[code] for code in column.codes]
    assert texts == [export.cell_text(v) for v in values.tolist()]
    assert texts[:3] == ["0.0", "-0.0", ""]
    as_json = array_export.coded(values, array_export._jsons)
    assert [as_json.texts[code] for code in as_json.codes] == [array_export._json(v) for v in values.tolist()]


def test_cells_are_quoted_as_the_csv_writer_quotes_them():
    cells = ["plain", "a,b", 'say "hi"', "two\nlines", "", "'=1+2", "end\r"]
    buffer = io.StringIO()
    csv.writer(buffer).writerow(cells)
    assert ",".join(export.csv_fields(cells)) + "\r\n" == buffer.getvalue()
    assert export.csv_fields(["a", "b"]) == ["a", "b"]
    assert export.csv_fields([""]) == [""] and export.csv_field(",") == '","'


def test_a_failed_write_is_raised_where_the_export_is_written(tmp_path):
    """The files are written in a thread of their own; its failure (a full disk, a closed file)
    reaches the writer's caller instead of vanishing with the thread."""
    closed = (tmp_path / "closed.txt").open("w")
    closed.close()
    with pytest.raises(ValueError, match="closed file"), array_export._WritingBehind() as behind:
        behind.write([(closed, "text")])


def test_an_out_folder_that_cannot_be_written_is_a_clear_error(tmp_path, capsys):
    from babblelab.cli import main

    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    assert main(["simulate", "--sessions", "3", "--max-iterations", "4", "--out", str(blocker / "out"),
                 "--no-progress"]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"babblelab: error: cannot write {blocker / 'out'}: ") and "Traceback" not in error
