"""`babblelab power --out` for a programme study: power.json, power.csv and power.png/svg, session by session."""

from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path

from babblelab.cli import main
from programme_studies import programme_toml

OUTCOMES = ("early_accuracy", "human_accuracy", "terminal_accuracy", "retention_accuracy")


def _cli(*arguments: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(arguments))
    return code, out.getvalue(), err.getvalue()


def _config(tmp_path: Path) -> Path:
    path = tmp_path / "programme.toml"
    path.write_text(programme_toml(window_days=1, probes=2, conditions=("dot", "nondot")))
    return path


def test_power_out_writes_the_table_it_prints_session_by_session(tmp_path: Path) -> None:
    out = tmp_path / "power"
    code, printed, err = _cli("power", "--config", str(_config(tmp_path)), "--n", "4,8,16", "--studies", "40",
                              "--target", "0.6", "--miss-probability", "0.2", "--out", str(out), "--json")
    assert code == 0, err
    result = json.loads(printed)
    assert json.loads((out / "power.json").read_text()) == result
    assert result["simulated"] is True and result["target_power"] == 0.6
    with (out / "power.csv").open(newline="", encoding="utf-8") as file:
        rows = list(csv.DictReader(file))
    cells = {(int(r["n"]), int(r["session"]), r["outcome"]): r for r in rows}
    expected = {(row["n"], row["session"], o): row[o] for row in result["table"] for o in OUTCOMES if o in row}
    assert cells.keys() == expected.keys()
    assert ("4", "1", "retention_accuracy") not in {(r["n"], r["session"], r["outcome"]) for r in rows}  # no probes
    for key, cell in expected.items():
        assert float(cells[key]["power"]) == cell["power"] and int(cells[key]["rejections"]) == cell["rejections"]
        assert cells[key]["simulated"] == "true" and cells[key]["test"] == "welch_t"
    for session in ("1", "2", "3"):  # the smallest N, recounted from the table
        for outcome in OUTCOMES:
            reaching = sorted(n for (n, k, o), cell in expected.items()
                              if str(k) == session and o == outcome and cell["power"] >= 0.6)
            if any(str(k) == session and o == outcome for _, k, o in expected):
                assert result["smallest_n"][session][outcome] == (reaching[0] if reaching else None)
    assert (out / "power.png").stat().st_size > 10_000
    assert "SIMULATED" in (out / "power.svg").read_text(encoding="utf-8")


def test_power_of_a_programme_prints_the_smallest_n_per_session(tmp_path: Path) -> None:
    code, printed, err = _cli("power", "--config", str(_config(tmp_path)), "--n", "4,8", "--studies", "20")
    assert code == 0, err
    assert "SIMULATED power by programme session" in printed and "smallest N with power ≥ 0.8" in printed


def test_power_of_a_programme_names_what_it_cannot_do(tmp_path: Path) -> None:
    config = str(_config(tmp_path))
    code, _, err = _cli("power", "--config", config, "--n", "4", "--studies", "5", "--bootstrap-resamples", "99")
    assert code == 2 and "--bootstrap-resamples is not offered for a programme" in err and "Traceback" not in err
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    code, _, err = _cli("power", "--config", config, "--n", "4", "--studies", "5", "--out", str(blocker / "out"))
    assert code == 2 and err.startswith(f"babblelab: error: cannot write {blocker / 'out'}: ") and "Traceback" not in err
