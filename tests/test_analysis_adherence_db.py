"""Programme adherence in `babblelab analyze` of a database URL: the store's adherence (as the live
export writes it), the same block as analysing that export folder, on SQLite and PostgreSQL."""

from __future__ import annotations

import json

import pytest

import psychds_rules
from babblelab.cli import main
from babblelab.dataset import find_table
from babblelab.store import open_store
from babblelab.store.export import export_study
from server_helpers import days_pass, db_url  # noqa: F401  (db_url is a fixture)
from test_programme_server import _invite, _join, _play, programme  # noqa: F401  (programme is a fixture)

pytestmark = pytest.mark.usefixtures("clear_of_midnight")


def _analysed(source: str, out) -> dict:
    assert main(["analyze", source, "--study", "prog", "--out", str(out), "--resamples", "100"]) == 0
    return json.loads((out / "stats.json").read_text())


def test_analyze_of_the_database_reports_the_adherence_of_its_export(programme, tmp_path):
    client = programme
    done, missed = _invite(client), _invite(client)
    _play(client, _join(client, done["code"]))
    days_pass(client.db_url, done["participant"], 2)
    _play(client, _join(client, done["code"]))
    days_pass(client.db_url, done["participant"], 4)  # session 3's window has closed: missed
    _play(client, _join(client, missed["code"]))  # the second is on session 1, the rest pending
    engine = open_store(client.db_url)
    export_study(engine, "prog", client.out)
    engine.dispose()
    name = find_table(client.out, "adherence").name  # the live export names its adherence table
    assert f"`data/{name}`: 2 rows" in (client.out / "README.md").read_text()
    assert name in json.loads((client.out / "dataset_description.json").read_text())["description"]
    found = psychds_rules.validate(client.out)
    assert not found.errors, found.errors

    from_database = _analysed(client.db_url, tmp_path / "from-db")["programme"]["adherence"]
    from_folder = _analysed(str(client.out), tmp_path / "from-folder")["programme"]["adherence"]
    assert from_database == from_folder
    everyone = from_database["by_condition"]["all"]
    assert {k: everyone[k] for k in ("participants", "planned", "done", "done_late", "missed", "pending")} == {
        "participants": 2, "planned": 6, "done": 3, "done_late": 0, "missed": 1, "pending": 2}
    assert everyone["adherence"] == pytest.approx(3 / 4)
    assert [(r["done"], r["not_done"]) for r in from_database["by_session"]] == [(2, 0), (1, 1), (0, 2)]
