"""`babblelab simulate --out` for a programme study: the export of a live programme (one participant
over several sessions, programme_session, retention probes, the robot's memory), which replays with
the live session's code and which `babblelab analyze` reads into the same means the simulation printed."""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path

import pytest

from babblelab.cli import main
from babblelab.dataset import DATA_FOLDER, EVENTS_FILE
from babblelab.session.events import Event
from babblelab.session.programme import PastSession, replay_programme
from babblelab.study import parse_study
from programme_studies import memory_programme_toml

PARTICIPANTS = 6


ADHERENCE = ("--miss-probability", "0.3", "--late-probability", "0.6")


def simulated(tmp_path: Path, capsys, robot: str = "persistent", probes: int = 3, *flags: str,
              participants: int = PARTICIPANTS, grows: str | None = None) -> tuple[Path, dict]:
    """A small programme simulated with --out: (its folder, the summary --json printed); ``grows``:
    with a progression rule adding two words after such sessions ("converged" or "any")."""
    config = tmp_path / f"{robot}.toml"
    config.write_text(memory_programme_toml(robot, probes, grows))
    out = tmp_path / f"sim-{robot}"
    capsys.readouterr()
    assert main(["simulate", "--config", str(config), "--sessions", str(participants), "--out", str(out),
                 "--json", "--no-progress", *flags]) == 0
    return out, json.loads(capsys.readouterr().out)


def table(out: Path, kind: str) -> list[dict]:
    path = next((out / DATA_FOLDER).glob(f"*_description-{kind}_data.csv"))
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def logs(out: Path) -> dict[str, list[Event]]:
    by_session: dict[str, list[Event]] = defaultdict(list)
    with (out / DATA_FOLDER / EVENTS_FILE).open() as file:
        for line in file:
            event = json.loads(line)
            by_session[event["session"]].append(Event(event["seq"], event["type"], event["data"]))
    return by_session


def test_a_programme_out_has_each_participant_through_every_session_with_probes(tmp_path, capsys):
    out, summary = simulated(tmp_path, capsys)
    sessions = table(out, "sessions")
    assert len(sessions) == 2 * PARTICIPANTS * 3 and (out / "summary.json").is_file()
    assert json.loads((out / "summary.json").read_text()) == summary
    by_participant = defaultdict(list)
    for row in sessions:
        by_participant[row["participant"]].append(row)
    assert len(by_participant) == 2 * PARTICIPANTS
    for rows in by_participant.values():
        assert sorted(row["programme_session"] for row in rows) == ["1", "2", "3"]
        assert len({row["condition"] for row in rows}) == 1
        assert [row["retention_probes"] for row in sorted(rows, key=lambda r: r["programme_session"])] == ["0", "3", "3"]
    probes = table(out, "probes")
    assert len(probes) == 2 * PARTICIPANTS * 2 * 3  # sessions 2 and 3 open with three each
    # the probes table and the sessions table say the same of each session
    for row in sessions:
        mine = [p for p in probes if p["session"] == row["session"]]
        if mine:
            share = sum(p["correct"] == "true" for p in mine) / len(mine)
            assert float(row["retention_accuracy"]) == pytest.approx(share)


GROWTH = [None, "converged", "any"]


@pytest.mark.parametrize("grows", GROWTH, ids=["no-progression", "grows-after-converged", "grows-after-any"])
@pytest.mark.parametrize("flags", [(), ADHERENCE], ids=["on-time", "late-and-missed"])
def test_the_exported_logs_replay_with_the_live_sessions_code(tmp_path, capsys, flags, grows):
    """Each participant's sessions, replayed in order from their logs (each from the memory the one
    before left), give back every event: the trials, the probes and the robot_memory digests. With
    missed sessions, the session after one starts from the last one done, as a live one would. With
    a progression rule, each robot's vocabulary grows as the live server grows it (memory_after), so
    the vocabularies and memory digests the logs record are those the replay makes."""
    out, summary = simulated(tmp_path, capsys, "persistent", 3, *flags, grows=grows, participants=20)
    study = parse_study(memory_programme_toml("persistent", 3, grows))
    by_session = logs(out)
    order = defaultdict(list)
    conditions = {}
    for row in table(out, "sessions"):
        order[row["participant"]].append((int(row["programme_session"]), row["session"]))
        conditions[row["participant"]] = row["condition"]
    sizes: dict[tuple[str, int], list[int]] = defaultdict(list)
    for participant, sessions in order.items():
        numbers = [k for k, _ in sorted(sessions)]
        past = [PastSession(study, by_session[name], {}) for _, name in sorted(sessions)]
        replayed, _ = replay_programme(past)  # raises ReplayError on any event that differs
        assert [len(s.events) for s in replayed] == [len(p.events) for p in past]
        assert "robot_memory" not in past[0].events[0].data
        assert all("robot_memory" in p.events[0].data for p in past[1:]), participant
        for k, session in zip(numbers, replayed):
            sizes[(conditions[participant], k)].append(len(session.robot.vocabulary[0]))
    # the vocabulary sizes simulate reports are those of the sessions the logs replay
    for condition, rows in summary["conditions"].items():
        for row in rows:
            replayed_sizes = sizes[(condition, row["session"])]
            assert row["vocabulary_size"]["mean"] == pytest.approx(sum(replayed_sizes) / len(replayed_sizes))
            assert (row["vocabulary_size"]["min"], row["vocabulary_size"]["max"]) == (min(replayed_sizes),
                                                                                        max(replayed_sizes))
    largest = max(max(found) for found in sizes.values())
    assert largest > 6 if grows else largest == 6  # grown past the six words of session 1, or never
    if flags:  # a session done after a missed one: it starts from the last one done, which a miss does not grow
        assert any(sorted(k for k, _ in sessions) == [1, 3] for sessions in order.values())


@pytest.mark.parametrize(("flags", "grows"), [((), None), (ADHERENCE, None), (ADHERENCE, "converged")],
                         ids=["on-time", "late-and-missed", "late-and-missed-growing"])
def test_analyze_reads_a_programme_out_into_the_means_the_simulation_printed(tmp_path, capsys, flags, grows):
    out, summary = simulated(tmp_path, capsys, "persistent", 3, *flags, grows=grows)
    report = tmp_path / "report"
    assert main(["analyze", str(out), "--out", str(report), "--resamples", "100"]) == 0
    stats = json.loads((report / "stats.json").read_text())
    assert (report / "figures" / "programme_sessions.png").is_file()
    conditions = list(summary["conditions"].values())
    for row in stats["programme"]["by_session"]:
        printed = [rows[row["programme_session"] - 1] for rows in conditions]
        # the sessions analyze finds are those simulate says were done
        assert row["sessions"] == row["participants"] == sum(p["done"] for p in printed)
        # the pooled mean is the conditions' means weighted by how many did the session
        for key in ("human_accuracy", "terminal_accuracy", "retention_accuracy"):
            values = [(p[key], p["done"]) for p in printed if p["done"]]
            if any(value is None for value, _ in values):
                assert row[key] is None
            else:
                pooled = sum(value * done for value, done in values) / sum(done for _, done in values)
                assert row[key] == pytest.approx(pooled, abs=1e-12)
    if flags:
        assert any(p["missed"] for rows in conditions for p in rows)  # else this case tests nothing new


def test_the_adherence_table_and_the_dates_say_what_simulate_printed(tmp_path, capsys):
    from datetime import datetime

    from babblelab.simulate.programme_export import SIMULATED_START

    out, summary = simulated(tmp_path, capsys, "persistent", 3, *ADHERENCE, participants=20)
    adherence = table(out, "adherence")
    assert len(adherence) == 2 * 20 and {row["planned"] for row in adherence} == {"3"}
    for key, column in (("done", "done"), ("late", "done_late"), ("missed", "missed")):
        assert sum(int(row[column]) for row in adherence) == sum(c[key] for c in summary["adherence"].values())
    assert all(row["pending"] == "0" and row["current_session"] == "" for row in adherence)  # all over
    assert sum(c["late"] for c in summary["adherence"].values()) > 0
    assert sum(c["missed"] for c in summary["adherence"].values()) > 0
    sessions = table(out, "sessions")
    assert len(sessions) == sum(c["done"] for c in summary["adherence"].values())  # a missed one has no row
    late = defaultdict(int)
    for row in sessions:
        day = (datetime.fromisoformat(row["started_at"]).date() - SIMULATED_START).days
        due = (int(row["programme_session"]) - 1) * 2
        assert due <= day <= due + 1  # on the due day or within the one-day window
        late[row["participant"]] += day > due
    for row in adherence:
        assert int(row["done_late"]) == late[row["participant"]]
        assert int(row["done"]) == sum(r["participant"] == row["participant"] for r in sessions)


def test_mar_png_is_drawn_from_the_curves_simulate_reports(tmp_path, capsys):
    from babblelab.simulate.programme_export import mar_curves

    out, summary = simulated(tmp_path, capsys, "persistent", 3, *ADHERENCE)
    assert (out / "mar.png").stat().st_size > 0 and (out / "mar.svg").stat().st_size > 0
    curves = mar_curves(summary)
    # 2 conditions x 3 sessions: every curve, labelled by condition and session
    assert list(curves) == [f"{c}, session {k}" for c in ("dot", "nondot") for k in (1, 2, 3)]
    first_trials: dict[str, list[float]] = defaultdict(list)
    number = {row["session"]: row["programme_session"] for row in table(out, "sessions")}
    for trial in table(out, "trials"):
        if trial["iteration"] == "1":
            first_trials[f"{trial['condition']}, session {number[trial['session']]}"].append(float(trial["mar"]))
    for label, curve in curves.items():
        condition, k = label.split(", session ")
        assert curve["mean"] == summary["conditions"][condition][int(k) - 1]["mar_by_iteration"]["mean"]
        # and the same as the exported trials: the first point is the mean MAR of the first trials done
        assert curve["mean"][0] == pytest.approx(sum(first_trials[label]) / len(first_trials[label]), abs=1e-12)
        assert curve["n_running"][0] == len(first_trials[label])


def test_more_than_six_curves_show_each_conditions_first_and_last_session(tmp_path, capsys):
    from babblelab.simulate.programme_export import mar_curves

    config = tmp_path / "four.toml"
    config.write_text(memory_programme_toml("persistent", 0).replace("sessions = 3", "sessions = 4"))
    assert main(["simulate", "--config", str(config), "--sessions", "4", "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out)
    curves = mar_curves(summary)
    assert list(curves) == [f"{c}, session {k} of 4 (first and last shown)" for c in ("dot", "nondot") for k in (1, 4)]
    assert curves["dot, session 4 of 4 (first and last shown)"]["mean"] == \
        summary["conditions"]["dot"][3]["mar_by_iteration"]["mean"]


def test_a_fresh_robots_programme_out_has_no_probes_and_no_memory(tmp_path, capsys):
    out, _ = simulated(tmp_path, capsys, robot="fresh", probes=0)
    assert not list((out / DATA_FOLDER).glob("*_description-probes_data.csv"))
    assert {row["programme_session"] for row in table(out, "sessions")} == {"1", "2", "3"}
    assert not any("robot_memory" in log[0].data for log in logs(out).values())


def test_a_programme_out_folder_that_cannot_be_written_is_a_clear_error(tmp_path: Path, capsys) -> None:
    config = tmp_path / "programme.toml"
    config.write_text(memory_programme_toml("persistent", 3))
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    out = blocker / "out"
    assert main(["simulate", "--config", str(config), "--sessions", "2", "--out", str(out), "--no-progress"]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"babblelab: error: cannot write {out}: ") and "Traceback" not in error
    assert blocker.read_text() == "not a folder"
