"""What ``babblelab analyze`` shows on a terminal: each step that can take long (reading, the
trial-level model, the tests, figures, writing) gets a line with its time on stderr, never in
the ``--json`` output, and nothing with ``--no-progress``."""

from __future__ import annotations

import io
import json
import re
import sys
from contextlib import contextmanager
from pathlib import Path

from babblelab.cli import main
from babblelab.cli import simulate as simulate_cli

FIXTURE = Path(__file__).parent / "data" / "export_fixture"
STEPS = ("reading", "fitting the trial-level model", "tests, intervals and curves", "the report's other sections",
         "drawing figures", "writing tables, stats.json and report.html")


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_each_step_gets_a_line_with_its_time_on_stderr_and_json_stays_json(monkeypatch, capsys, tmp_path):
    terminal, out, seen, terminal_stage = Terminal(), tmp_path / "report", [], simulate_cli.stage
    monkeypatch.setattr(sys, "stderr", terminal)

    @contextmanager
    def watched(what: str, enabled: bool):  # the real stage, noting what is on disk as each step starts
        seen.append((what, (out / "figures").is_dir(), (out / "stats.json").is_file()))
        with terminal_stage(what, enabled):
            yield

    monkeypatch.setattr(simulate_cli, "stage", watched)
    assert main(["analyze", str(FIXTURE), "--out", str(out), "--resamples", "100", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["study"] == "fixture"
    lines = terminal.getvalue().splitlines()
    assert [line.split(" … ")[0] for line in lines] == [what for what, _, _ in seen]
    assert all(re.fullmatch(r".+ … \d+\.\d s", line) for line in lines)
    assert len(seen) == len(STEPS) and all(what.startswith(step) for (what, _, _), step in zip(seen, STEPS))
    assert seen[1][0] == "fitting the trial-level model (6 participants)"
    states = {what: (figures, stats) for what, figures, stats in seen}
    assert states["drawing figures"] == (False, False)  # each line starts before the work it times
    assert states["writing tables, stats.json and report.html"] == (True, False)


def test_no_progress_leaves_only_the_error_line(monkeypatch, tmp_path):
    missing = str(tmp_path / "missing")
    for flags, shows_step in (([], True), (["--no-progress"], False)):
        terminal = Terminal()
        monkeypatch.setattr(sys, "stderr", terminal)
        assert main(["analyze", missing, "--out", str(tmp_path / "r"), *flags]) == 2
        assert terminal.getvalue().startswith(f"reading {missing} … ") is shows_step
        assert terminal.getvalue().splitlines()[-1] == f"babblelab: error: export folder not found: {missing}"


def test_an_out_folder_that_cannot_be_made_is_named_as_bad_input(capsys, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    assert main(["analyze", str(FIXTURE), "--out", str(blocker / "report"), "--no-progress"]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"babblelab: error: cannot use {blocker}") and "internal error" not in error


def test_a_step_shows_how_far_it_has_got_and_its_time_replaces_that(monkeypatch):
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    monkeypatch.setattr(simulate_cli, "_STATUS_INTERVAL", 0.0)
    with simulate_cli.stage("fitting", enabled=True) as show:
        show("evaluation 9")
        show("evaluation 10")
    written = terminal.getvalue()
    assert written.startswith("fitting …\rfitting … evaluation 9\rfitting … evaluation 10\rfitting … ")
    assert re.fullmatch(r"\d+\.\d s *\n", written.rsplit("… ", 1)[1])
    assert len(written.rsplit("\r", 1)[1]) >= len("fitting … evaluation 10")  # nothing of the status is left
    for stream, enabled in ((io.StringIO(), True), (Terminal(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        with simulate_cli.stage("fitting", enabled) as show:
            show("evaluation 1")
        assert stream.getvalue() == ""


def test_the_large_study_fit_counts_its_evaluations():
    import numpy as np
    import pandas as pd

    from babblelab.stats import scalar

    rng = np.random.default_rng(4)
    trials = pd.DataFrame({"participant": np.repeat([f"p{i:02d}" for i in range(20)], 6),
                           "iteration": np.tile(np.arange(1, 7), 20), "feedback": np.repeat(rng.choice([-0.5, 0.5], 20), 6),
                           "rewarded": rng.integers(0, 2, 120).astype(float)})
    heard: list[str] = []
    scalar.mixed_logit(trials, ["feedback"], dense_bfgs_limit=0, progress=heard.append)
    assert heard[:3] == ["evaluation 1", "evaluation 2", "evaluation 3"] and len(heard) > 3
    quiet: list[str] = []
    scalar.mixed_logit(trials, ["feedback"], progress=quiet.append)  # statsmodels' own small-study fit
    assert quiet == []
