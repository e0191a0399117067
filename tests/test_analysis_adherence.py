"""Programme adherence in `babblelab analyze`: from a simulated programme's --out (late and missed
sessions), from an export without the adherence table, and the statistics it is reported with."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import psychds_rules
from babblelab.analysis.adherence import (
    clustered_wilson,
    compare_conditions,
    late_retention,
    session_status,
)
from babblelab.cli import main
from babblelab.dataset import find_table
from babblelab.study.config import ProgrammeSpec
from programme_studies import memory_programme_toml

PARTICIPANTS = 10  # per condition
LATE_AND_MISSED = ("--miss-probability", "0.3", "--late-probability", "0.5")


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> tuple[Path, dict]:
    """A programme simulated with --out and late and missed sessions: (its folder, what --json printed)."""
    import contextlib
    import io

    folder = tmp_path_factory.mktemp("adherence")
    config = folder / "programme.toml"
    config.write_text(memory_programme_toml())
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["simulate", "--config", str(config), "--sessions", str(PARTICIPANTS), "--out",
                     str(folder / "sim"), "--json", "--no-progress", *LATE_AND_MISSED]) == 0
    return folder / "sim", json.loads(printed.getvalue())


def table(path: Path) -> list[dict]:
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def analysed(source: Path, out: Path) -> dict:
    assert main(["analyze", str(source), "--out", str(out), "--resamples", "200"]) == 0
    return json.loads((out / "stats.json").read_text())


def test_analyze_counts_the_adherence_the_table_and_simulate_give(simulated, tmp_path):
    out, summary = simulated
    stats = analysed(out, tmp_path / "report")
    block = stats["programme"]["adherence"]
    rows = table(find_table(out, "adherence"))
    condition = {r["participant"]: r["condition"] for r in table(find_table(out, "sessions"))}
    for name, printed in summary["adherence"].items():
        mine = [r for r in rows if condition[r["participant"]] == name]
        got = block["by_condition"][name]
        assert got["participants"] == len(mine) == PARTICIPANTS
        for key, column in (("done", "done"), ("late", "done_late"), ("missed", "missed")):
            assert got[column] == sum(int(r[column]) for r in mine) == printed[key]
        assert got["adherence"] == pytest.approx(printed["rate"], abs=1e-12)
        assert got["ci95"][0] < got["adherence"] < got["ci95"][1]
    everyone = block["by_condition"]["all"]
    assert everyone["missed"] == sum(c["missed"] for c in summary["adherence"].values()) > 0
    assert everyone["done_late"] == sum(c["late"] for c in summary["adherence"].values()) > 0
    assert everyone["planned"] == 2 * PARTICIPANTS * 3 and everyone["pending"] == 0
    # per programme session: what simulate counted done and late, summed over the conditions
    for row in block["by_session"]:
        printed = [sessions[row["programme_session"] - 1] for sessions in summary["conditions"].values()]
        assert row["done"] == sum(p["done"] for p in printed)
        assert row["done_late"] == sum(p["late"] for p in printed)
        assert row["not_done"] == sum(p["missed"] for p in printed)  # nothing pending in a simulation
        assert row["planned"] == 2 * PARTICIPANTS
    assert block["by_session"][0]["done_late"] == 0  # session 1 starts the programme
    (test,) = block["between_conditions"]
    assert test["pair"] == ["dot", "nondot"] and 0 <= test["p_value"] <= 1 and test["p_holm"] == test["p_value"]
    assert "exact" in test["method"]
    # the late sessions' retention: every probed session done (sessions 2 and 3 open with probes)
    probed = [r for r in table(find_table(out, "sessions")) if r["retention_probes"] not in ("", "0")]
    assert block["late_retention"]["sessions"] == len(probed) and block["late_retention"]["undated_sessions"] == 0
    assert block["late_retention"]["late_sessions"] == everyone["done_late"]
    assert block["late_retention"]["difference"] is not None
    assert not [w for w in stats["warnings"] if w.startswith("adherence:")]  # the two tables agree


def test_the_report_shows_the_adherence_labelled_simulated_with_its_tables(simulated, tmp_path):
    out, _ = simulated
    report = tmp_path / "report"
    stats = analysed(out, report)
    page = (report / "report.html").read_text()
    assert "Adherence to the programme" in page and "Is a session done late followed by lower retention?" in page
    section = page[page.index('id="programme-adherence"'):]
    assert "SIMULATED data (model caregivers, not people). Sessions planned" in section
    per_condition = table(report / "tables" / "programme_adherence.csv")
    assert [r["condition"] for r in per_condition] == ["dot", "nondot", "all"]
    assert int(per_condition[-1]["missed"]) == stats["programme"]["adherence"]["by_condition"]["all"]["missed"]
    assert len(table(report / "tables" / "programme_adherence_by_session.csv")) == 3


def test_the_export_names_its_adherence_table_and_stays_psychds(simulated):
    out, _ = simulated
    name = find_table(out, "adherence").name
    assert f"`data/{name}`: {2 * PARTICIPANTS} rows" in (out / "README.md").read_text()
    assert name in json.loads((out / "dataset_description.json").read_text())["description"]
    found = psychds_rules.validate(out)
    assert not found.errors, found.errors


def test_an_export_without_the_adherence_table_analyses_without_the_block(simulated, tmp_path):
    import shutil

    out, _ = simulated
    older = tmp_path / "older"
    shutil.copytree(out, older)
    find_table(older, "adherence").unlink()  # as an export made before the adherence table
    report = tmp_path / "report"
    analysed(out, report)  # first with the table, into the folder reused below
    assert (report / "tables" / "programme_adherence.csv").is_file()
    stats = analysed(older, report)
    assert "programme" in stats and "adherence" not in stats["programme"]
    assert "Adherence to the programme" not in (report / "report.html").read_text()
    assert not (report / "tables" / "programme_adherence.csv").exists()  # the earlier run's is gone


def test_a_one_off_study_has_no_programme_block(tmp_path):
    config = tmp_path / "one-off.toml"
    config.write_text('slug = "one-off"\n[end]\nrule = "max_iterations"\nmax_iterations = 8\n')
    assert main(["simulate", "--config", str(config), "--sessions", "3", "--out", str(tmp_path / "sim"),
                 "--no-progress"]) == 0
    stats = analysed(tmp_path / "sim", tmp_path / "report")
    assert "programme" not in stats and not find_table(tmp_path / "sim", "adherence").exists()


def test_a_broken_adherence_cell_is_a_clear_error(simulated, tmp_path, capsys):
    import shutil

    out, _ = simulated
    broken = tmp_path / "broken"
    shutil.copytree(out, broken)
    path = find_table(broken, "adherence")
    rows = table(path)
    rows[1]["missed"] = "two"
    with path.open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    capsys.readouterr()
    assert main(["analyze", str(broken), "--out", str(tmp_path / "report")]) == 2
    error = capsys.readouterr().err
    assert "column missed, row 3: 'two' is not a whole number" in error and "Traceback" not in error


# --------------------------------------------------------------------------- the statistics
def test_the_interval_is_wilsons_when_each_participant_has_one_session_and_wider_when_clustered():
    low, high, deff = clustered_wilson(np.array([1.0] * 8 + [0.0] * 2), np.ones(10))
    assert deff == pytest.approx(1.0, abs=1e-12) and (low, high) == pytest.approx((0.4902, 0.9433), abs=5e-5)  # Wilson, 8 of 10
    # the same 8 of 10 sessions from two participants, one who came to all, one to 3 of 5: clustered
    low_c, high_c, deff_c = clustered_wilson(np.array([5.0, 3.0]), np.array([5.0, 5.0]))
    assert deff_c > 1 and low_c < low and high_c > high
    assert clustered_wilson(np.array([4.0, 3.0]), np.array([4.0, 3.0]))[:2] == pytest.approx((0.6457, 1.0), abs=5e-5)
    assert all(math.isnan(v) for v in clustered_wilson(np.zeros(3), np.zeros(3)))


def _participants(rates: dict[str, list[tuple[int, int]]]) -> pd.DataFrame:
    rows = [{"participant": f"{c}-{i}", "condition": c, "planned": done + missed, "done": done, "done_late": 0,
             "missed": missed, "pending": 0} for c, counts in rates.items() for i, (done, missed) in enumerate(counts)]
    return pd.DataFrame(rows)


def test_the_test_between_conditions_finds_a_difference_and_none_where_there_is_none():
    apart = _participants({"a": [(6, 0)] * 7 + [(5, 1)] * 3, "b": [(3, 3)] * 6 + [(2, 4)] * 4})
    (test,) = compare_conditions(apart, ["a", "b"], seed=1, n_resamples=999)
    assert test["mean_difference"] > 0.4 and test["p_value"] < 0.001 and "exact" in test["method"]
    alike = _participants({"a": [(5, 1), (6, 0), (4, 2)] * 3, "b": [(6, 0), (4, 2), (5, 1)] * 3})
    (same,) = compare_conditions(alike, ["a", "b"], seed=1, n_resamples=999)
    assert same["mean_difference"] == pytest.approx(0) and same["p_value"] == 1.0


def test_a_participant_with_nothing_decided_is_counted_but_has_no_rate():
    counts = _participants({"a": [(3, 0), (0, 0)], "b": [(1, 2)]})
    (test,) = compare_conditions(counts, ["a", "b"], seed=1, n_resamples=99)
    assert test["n"] == {"a": 1, "b": 1} and test["without_rate"] == {"a": 1, "b": 0}


def test_lateness_is_the_plans_in_the_programmes_time_zone():
    programme = ProgrammeSpec(sessions=3, every_days=2, window_days=1, timezone="Europe/Stockholm")
    kept = pd.DataFrame({
        "participant": ["p"] * 3 + ["q"] * 2,
        "programme_session": [1, 2, 3, 1, 2],
        # p: session 2 due 3 Jan, done the 4th (late); session 3 due the 5th, on 22:30 UTC = 23:30 in
        # Stockholm (on time). q: day 0 at 23:30 UTC is 2 Jan there, so 4 Jan is session 2's due day.
        "started_at": ["2026-01-01T10:00:00+00:00", "2026-01-04T09:00:00+00:00", "2026-01-05T22:30:00+00:00",
                       "2026-01-01T23:30:00+00:00", "2026-01-04T08:00:00+00:00"],
        "ended_at": ["", "", "", "", ""],
        "end_reason": ["converged", "max_iterations", "converged", "converged", "converged"],
        "retention_accuracy": [np.nan] * 5,
    })
    status = session_status(kept, programme)
    assert list(status["late"]) == [False, True, False, False, False]
    abandoned = session_status(kept.assign(end_reason=["converged", "abandoned", "converged", "converged",
                                                       "converged"]), programme)
    assert list(abandoned["done"]) == [True, False, True, True, True] and abandoned["late"][1] is None


def test_the_late_retention_model_finds_a_planted_drop_and_none_where_there_is_none():
    rng = np.random.default_rng(4)
    rows = []
    for p in range(30):
        person = rng.normal(0, 0.05)
        for k in (2, 3):
            late = bool(rng.random() < 0.5)
            rows.append({"participant": f"p{p}", "programme_session": k, "condition": "ab"[p % 2], "done": True,
                         "late": late, "retention_accuracy": 0.8 - 0.05 * k + person + rng.normal(0, 0.05)})
    frame = pd.DataFrame(rows).astype({"late": object})
    flat = late_retention(frame)
    assert flat["sessions"] == 60 and flat["participants"] == 30 and flat["p"] > 0.01
    dropped = frame.assign(retention_accuracy=frame["retention_accuracy"] - 0.2 * frame["late"].astype(float))
    result = late_retention(dropped)
    assert result["difference"] == pytest.approx(flat["difference"] - 0.2, abs=1e-6) and result["p"] < 1e-6
    assert result["ci95"][0] < result["difference"] < result["ci95"][1] < 0
    on_time = late_retention(frame.assign(late=False))
    assert on_time["difference"] is None and on_time["late_sessions"] == 0
    undated = frame.copy()
    undated.loc[:4, "late"] = None  # no start time: counted apart, not in the model
    assert late_retention(undated)["undated_sessions"] == 5 and late_retention(undated)["sessions"] == 55


def test_the_per_session_counts_keep_missed_sessions_as_not_done(simulated):
    from babblelab.analysis.adherence import by_programme_session, read_programme_source
    from babblelab.analysis.programme import programme_sessions
    from babblelab.tables.load import load_folder

    out, _ = simulated
    source = read_programme_source(str(out), "memory-programme")
    assert source is not None and source.programme.every_days == 2
    status = session_status(programme_sessions(load_folder(out).sessions), source.programme)
    rows = by_programme_session(status, source.adherence, 3)
    assert sum(r["not_done"] for r in rows) == sum(int(r["missed"]) for r in table(find_table(out, "adherence")))
    assert all(r["share_done"] == r["done"] / r["planned"] for r in rows)
