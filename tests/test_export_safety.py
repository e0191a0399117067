"""Formula injection: no CSV we write lets a spreadsheet run a participant's text.

A text cell starting with = + - @ tab or CR gets a leading '; numbers stay numbers; events.jsonl
keeps the raw text; the analysis loader reads the raw text back exactly.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from babblelab.csvcells import FORMULA_STARTS, read_cell, safe_cell
from babblelab.dataset import find_table
from babblelab.store import open_store
from babblelab.store.export import export_study
from babblelab.tables import load
from server_helpers import admin_client, bearer, db_url, join, stored_events, wrong_object  # noqa: F401 (fixtures)

HOSTILE = ['=HYPERLINK("http://evil.example/?d="&A1,"click")', "+1 great", "-2 robots", "@SUM(A1:A9)",
           "\tindented", "\rreturn", "'=already quoted", "''+twice", "plain words", "'just a quote", "-0.5"]


def finished_session_with_comment(client, comment: str) -> str:
    token, session_id = join(client, consent=True)
    headers = bearer(token)
    prompt = client.get("/api/session", headers=headers).json()["prompt"]
    while prompt is not None:  # wrong every time: rewards of -1 and negative MARs in trials.csv
        obj = wrong_object(stored_events(client.db_url, session_id))
        prompt = client.post("/api/session/give", headers=headers,
                             json={"iteration": prompt["iteration"], "object": obj}).json()["next"]
    answer = client.post("/api/session/questionnaire", headers=headers, json={
        "sam": {"valence": 3, "arousal": 3, "dominance": 3},
        "likert": {"reaction_wanted": 3, "visual_wanted": 3, "audible_wanted": 3, "response_unwanted": 3,
                   "appearance": 3},
        "comments": comment})
    assert answer.status_code == 200, answer.text
    return session_id


def test_exported_text_cannot_run_as_a_formula_and_reads_back_exactly(admin_client, tmp_path: Path) -> None:
    sessions = {finished_session_with_comment(admin_client, comment): comment for comment in HOSTILE}
    engine = open_store(admin_client.db_url)
    try:
        export_study(engine, "srv", tmp_path / "export")
    finally:
        engine.dispose()
    folder = tmp_path / "export"
    cells = {row["session"]: row["comments"] for row in csv.DictReader(find_table(folder, "questionnaires").open(newline=""))}
    for session, comment in sessions.items():
        written = cells[session]
        assert not written.startswith(FORMULA_STARTS), written
        assert written == ("'" + comment if comment.lstrip("'").startswith(FORMULA_STARTS) else comment)
    trials = list(csv.DictReader(find_table(folder, "trials").open(newline="")))
    assert {t["reward"] for t in trials} == {"-1"}  # numbers are never marked
    assert any(t["mar"].startswith("-") and float(t["mar"]) < 0 for t in trials)
    raw = [json.loads(line) for line in (folder / "data" / "events.jsonl").open()]
    assert sorted(e["data"]["comments"] for e in raw if e["type"] == "questionnaire_answered") == sorted(HOSTILE)
    codebook = list(csv.DictReader((folder / "documentation" / "codebook.csv").open(newline="")))
    assert any(row["file"] == "*.csv" and "leading '" in row["description"] for row in codebook)

    data = load.load_folder(folder)
    read_back = dict(zip(data.questionnaires["session"], data.questionnaires["comments"]))
    assert read_back == sessions
    assert (data.trials["reward"] == -1.0).all()


def test_analysis_tables_mark_text_cells_and_keep_numbers(tmp_path: Path) -> None:
    from babblelab.analysis.report import write_csv

    write_csv(tmp_path / "t.csv", ["label", "value", "text_number"], [["=cmd|' /C calc'!A0", -0.5, "-1.5 (0.2)"]])
    row = next(csv.DictReader((tmp_path / "t.csv").open(newline="")))
    assert row == {"label": "'=cmd|' /C calc'!A0", "value": "-0.5", "text_number": "'-1.5 (0.2)"}


# No deadline: Hypothesis' default 200 ms per example is a wall-clock check a stalled CI worker can fail.
@settings(deadline=None)
@given(st.text(alphabet=st.sampled_from("'=+-@\t\rab1 "), max_size=8))
def test_marking_is_undone_exactly(text: str) -> None:
    written = safe_cell(text)
    assert not written.startswith(FORMULA_STARTS)
    assert read_cell(written) == text


def test_numbers_pass_unchanged() -> None:
    assert safe_cell(-0.5) == -0.5 and safe_cell(-3) == -3 and safe_cell(None) is None
