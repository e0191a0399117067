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
