"""What ``babblelab simulate`` shows on a terminal after the simulation: the steps that take
longer than a blink say so (a count while writing sessions, a line for the summary and plot)."""

from __future__ import annotations

import io

from babblelab.cli import simulate as cli


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_step_without_a_count_shows_a_line_with_its_time_on_a_terminal(monkeypatch):
    terminal = Terminal()
    monkeypatch.setattr(cli.sys, "stderr", terminal)
    with cli.stage("summarising", enabled=True):
        pass
    assert terminal.getvalue().startswith("summarising … ") and terminal.getvalue().endswith(" s\n")


def test_no_line_off_a_terminal_or_with_no_progress(monkeypatch):
    for stream, enabled in ((io.StringIO(), True), (Terminal(), False)):
        monkeypatch.setattr(cli.sys, "stderr", stream)
        with cli.stage("summarising", enabled):
            pass
        assert stream.getvalue() == ""
