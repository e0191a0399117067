"""Bad input from outside, command by command: each is one clear error line naming the flag, file or
field (exit status 2), never "internal error", and nothing is written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from babblelab.cli import main
from babblelab.errors import UserError

QUICK = ["--max-iterations", "5", "--no-progress"]


def refused(argv: list[str], capsys) -> str:
    """The error line of a command that must refuse ``argv`` (argparse's own refusals exit)."""
    try:
        code = main(argv)
    except SystemExit as exit:
        code = exit.code
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert "internal error" not in err and "Traceback" not in err
    return err.splitlines()[-1]


@pytest.mark.parametrize("command", [
    ["simulate", "--sessions", "2", *QUICK],
    ["power", "--studies", "2", "--n", "3", *QUICK],
    ["sensitivity", "--sessions", "2"],
    ["fit", "recover", "--model", "wsls", "--participants", "3"],
    ["perception", "eval", "--train-per-class", "1", "--test-per-class", "1"],
])
@pytest.mark.parametrize("seed", ["-1", "18446744073709551616"])
def test_a_seed_outside_unsigned_64_bits_is_refused_by_name(command, seed, capsys):
    err = refused([*command, "--seed", seed], capsys)
    assert err == f"babblelab: error: --seed must be 0 or more and below 2^64, got {seed}"


def test_the_largest_seed_still_runs(capsys):
    assert main(["simulate", "--sessions", "2", *QUICK, "--seed", str(2**64 - 1), "--json"]) == 0


@pytest.mark.parametrize("argv,fragment", [
    (["--caregiver", ""], "--caregiver is empty"),
    (["--caregiver-population", ""], "--caregiver-population is empty"),
    (["--caregiver-param", "alpha=0.1", "--caregiver-param", "alpha=0.2"], "--caregiver-param alpha is given twice"),
])
def test_an_empty_or_repeated_caregiver_flag_is_not_a_silent_default(argv, fragment, capsys):
    assert fragment in refused(["simulate", "--sessions", "2", *QUICK, *argv], capsys)


def test_power_refuses_a_bootstrap_of_too_few_resamples(capsys):
    err = refused(["power", "--studies", "2", "--n", "3", *QUICK, "--bootstrap-resamples", "3"], capsys)
    assert "--bootstrap-resamples must be 0 (off) or at least 100, got 3" in err


def test_demo_checks_the_server_options_before_it_simulates_and_writes(tmp_path, capsys):
    out = tmp_path / "demo-out"
    assert "--port must be 1–65535" in refused(["demo", "--sessions", "2", "--out", str(out), "--port", "0"], capsys)
    assert not out.exists()


@pytest.mark.parametrize("flag,value", [("--joins-per-minute", "nan"), ("--logins-per-minute", "nan")])
def test_a_nan_rate_limit_is_refused(flag, value, tmp_path, capsys):
    out = tmp_path / "demo-out"
    assert f"{flag} must be 0 (no limit) or positive, got nan" in refused(
        ["demo", "--sessions", "2", "--out", str(out), flag, value], capsys)
    assert not out.exists()


@pytest.fixture
def study_db(tmp_path) -> str:
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    study = tmp_path / "study.toml"
    study.write_text('slug = "bad-input"\n')
    assert main(["study", "create", str(study), "--db", url]) == 0
    return url


@pytest.mark.parametrize("hours", ["nan", "inf", "1e308", "0", "2161"])
def test_a_preview_lifetime_that_is_not_a_number_of_hours_is_refused(hours, study_db, capsys):
    err = refused(["study", "preview", "bad-input", "--db", study_db, "--hours", hours], capsys)
    assert "--hours must be from 1/60 to 2160" in err


@pytest.mark.parametrize("command", [["study", "preview", "bad-input"], ["programme", "invite", "bad-input"]])
@pytest.mark.parametrize("url", ["not a url", "lab.example.org", "https://lab.example/?x=1", ""])
def test_a_link_base_that_is_not_a_server_address_is_refused(command, url, study_db, capsys):
    assert "--base-url must be the server's address" in refused([*command, "--db", study_db, "--base-url", url], capsys)


PLUGINS = '''
class Base:
    def reset(self, rng, study): pass
    def choose(self, word, view): return view.objects[0]
    def observe(self, word, obj, reward, expression): pass

class InConstructor(Base):
    def __init__(self): raise RuntimeError("no constructor today")

class InReset(Base):
    def reset(self, rng, study): raise KeyError("missing")

class InChoose(Base):
    def choose(self, word, view): raise RuntimeError("cannot choose")

class InObserve(Base):
    def observe(self, word, obj, reward, expression): return 1 / 0

class InProbabilities(Base):
    def probabilities(self, word, view): raise ValueError("no idea")

class NotNumbers(Base):
    def probabilities(self, word, view): return ["a", "b", "c"]

class NotAnObject(Base):
    def choose(self, word, view): return 3
'''


@pytest.mark.parametrize("name,fragment", [
    ("InConstructor", "its constructor raised RuntimeError: no constructor today"),
    ("InReset", "its reset raised KeyError: 'missing'"),
    ("InChoose", "its choose raised RuntimeError: cannot choose"),
    ("InObserve", "its observe raised ZeroDivisionError: division by zero"),
    ("InProbabilities", "its probabilities raised ValueError: no idea"),
    ("NotNumbers", "probabilities must be 3 non-negative numbers summing to 1, got ['a', 'b', 'c']"),
    ("NotAnObject", "chose 3, not one of cookie, drink, teddy"),
])
def test_a_plugin_caregiver_that_raises_is_named_with_its_method(name, fragment, tmp_path, capsys):
    plugin = tmp_path / "plugins.py"
    plugin.write_text(PLUGINS)
    out = tmp_path / "out"
    err = refused(["simulate", "--sessions", "2", *QUICK, "--caregiver", f"{plugin}:{name}", "--out", str(out)], capsys)
    assert f"{plugin}:{name}" in err and fragment in err
    assert not out.exists()


def test_a_plugin_that_raises_in_a_worker_process_is_named_too(tmp_path, capsys):
    plugin = tmp_path / "plugins.py"
    plugin.write_text(PLUGINS)
    err = refused(["simulate", "--sessions", "50", *QUICK, "--workers", "2", "--caregiver", f"{plugin}:InObserve"],
                  capsys)
    assert "its observe raised ZeroDivisionError" in err


def test_the_plugin_base_class_itself_runs(tmp_path, capsys):
    plugin = tmp_path / "plugins.py"
    plugin.write_text(PLUGINS)
    assert main(["simulate", "--sessions", "2", *QUICK, "--caregiver", f"{plugin}:Base", "--json"]) == 0


def test_no_output_folder_is_left_by_a_refused_seed(tmp_path: Path, capsys):
    out = tmp_path / "out"
    refused(["simulate", "--sessions", "2", *QUICK, "--seed", "-1", "--out", str(out)], capsys)
    assert not out.exists()


@pytest.mark.parametrize("seed", ["-1", str(2**63)])
def test_a_vocabulary_seed_outside_the_seed_range_is_refused_when_the_study_is_read(seed, tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(f'slug = "vocab"\n[vocabulary]\nseed = {seed}\n')
    assert "vocabulary.seed" in refused(["simulate", "--sessions", "2", *QUICK, "--config", str(study)], capsys)
    assert main(["study", "validate", str(study)]) == 1
    assert f"{study}:3: vocabulary.seed:" in capsys.readouterr().out


def test_a_population_sd_whose_square_overflows_is_refused_by_name(tmp_path, capsys):
    population = tmp_path / "population.json"
    population.write_text('{"model": "atp", "parameters": {"alpha": {"mean": 0, "sd": 1e200}}}')
    err = refused(["simulate", "--sessions", "2", *QUICK, "--caregiver-population", str(population)], capsys)
    assert f"{population}: parameters.alpha.sd is too large" in err


# Data files: an export folder, a backup -----------------------------------------------------------

@pytest.fixture(scope="module")
def export(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("export") / "run"
    assert main(["simulate", "--sessions", "3", *QUICK, "--out", str(out)]) == 0
    return out


def copied(export: Path, tmp_path: Path) -> Path:
    import shutil

    return Path(shutil.copytree(export, tmp_path / "copy"))


def test_fit_of_an_export_without_trials_names_the_problem(export, tmp_path, capsys):
    folder = copied(export, tmp_path)
    trials = next((folder / "data").glob("*trials_data.csv"))
    trials.write_text(trials.read_text().splitlines()[0] + "\n")
    assert "trials.csv has no trials of study 'demo' to fit" in refused(["fit", str(folder), "--models", "wsls"], capsys)


@pytest.mark.parametrize("end,fragment", [({"window": -3}, "end.window"), ({"criterion": 7}, "end.criterion"),
                                          ({"window": "many"}, "end.window")])
@pytest.mark.parametrize("command", ["analyze", "fit"])
def test_an_export_whose_study_json_has_an_impossible_end_rule_is_refused(end, fragment, command, export, tmp_path,
                                                                         capsys):
    import json

    folder = copied(export, tmp_path)
    config = folder / "materials" / "study.json"
    study = json.loads(config.read_text())
    study["end"].update(end)
    config.write_text(json.dumps(study))
    out = tmp_path / "report"
    argv = ["analyze", str(folder), "--out", str(out), "--resamples", "100", "--no-progress"] if command == "analyze" \
        else ["fit", str(folder), "--models", "wsls"]
    err = refused(argv, capsys)
    assert f"{config} is not a readable study config: {fragment}" in err
    assert not out.exists()


@pytest.mark.parametrize("value", ["999", "0", "-7", "5.5"])
def test_a_questionnaire_answer_off_the_scale_is_refused_with_its_cell(value, export, tmp_path, capsys):
    import csv

    folder = copied(export, tmp_path)
    table = next((folder / "data").glob("*questionnaires_data.csv"))
    header = table.read_text().splitlines()[0].split(",")
    row = dict.fromkeys(header, "") | {"study": "demo", "participant": "model-0-0", "session": "sim-0-0",
                                        "condition": "dot", "feedback": "dot", "pilot": "false", "simulated": "true",
                                        "sam_valence": "3", "likert_appearance": value}
    with table.open("a", newline="") as file:
        csv.DictWriter(file, header).writerow(row)
    out = tmp_path / "report"
    err = refused(["analyze", str(folder), "--out", str(out), "--resamples", "100", "--no-progress"], capsys)
    assert f"questionnaires.csv, column likert_appearance, row 2: {float(value):g} is outside the answer scale 1 to 5" in err
    assert not out.exists()


@pytest.fixture(scope="module")
def backup_file(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("backup")
    study = folder / "study.toml"
    study.write_text('slug = "backed-up"\n')
    url = f"sqlite:///{folder / 'live.sqlite'}"
    assert main(["study", "create", str(study), "--db", url]) == 0
    assert main(["backup", "--db", url, "--out", str(folder / "live.backup")]) == 0
    return folder / "live.backup"


def damaged(backup: Path, tmp_path: Path) -> Path:
    data = bytearray(backup.read_bytes())
    data[8192:8192 + 4096] = b"\xff" * 4096  # the third page, inside the file: its size stays right
    path = tmp_path / "damaged.backup"
    path.write_bytes(data)
    return path


def foreign(_backup: Path, tmp_path: Path) -> Path:
    import sqlite3

    path = tmp_path / "other-program.sqlite"
    with sqlite3.connect(path) as connection:
        connection.execute("CREATE TABLE notes (text)")
    return path


def from_the_future(backup: Path, tmp_path: Path) -> Path:
    import shutil
    import sqlite3

    path = Path(shutil.copy(backup, tmp_path / "future.backup"))
    with sqlite3.connect(path) as connection:
        connection.execute("UPDATE alembic_version SET version_num = 'ffffffffffff'")
    return path


@pytest.mark.parametrize("make,fragment", [
    (damaged, "is a damaged SQLite backup: Page 3"),
    (foreign, "is a SQLite file but not a BabbleLab database"),
    (from_the_future, "Can't locate revision identified by 'ffffffffffff'"),
])
def test_a_restore_that_fails_leaves_no_database_behind(make, fragment, backup_file, tmp_path, capsys):
    source = make(backup_file, tmp_path)
    target = tmp_path / "restored.sqlite"
    assert fragment in refused(["restore", str(source), "--db", f"sqlite:///{target}"], capsys)
    assert not target.exists()


def test_a_sound_backup_still_restores(backup_file, tmp_path, capsys):
    assert main(["restore", str(backup_file), "--db", f"sqlite:///{tmp_path / 'restored.sqlite'}"]) == 0


# More flags: fit, sensitivity, the server's -------------------------------------------------------

def test_fit_refuses_an_empty_model_list_rather_than_fitting_the_default_five(export, capsys):
    assert "--models needs at least one model name" in refused(["fit", str(export), "--models", ""], capsys)


@pytest.mark.parametrize("depth", ["0", "-1"])
def test_a_hierarchical_fit_refuses_a_tree_depth_below_one(depth, export, capsys):
    pytest.importorskip("numpyro")
    err = refused(["fit", str(export), "--models", "wsls", "--method", "hierarchical", "--max-tree-depth", depth],
                  capsys)
    assert f"--max-tree-depth must be at least 1, got {depth}" in err


@pytest.mark.parametrize("names,fragment", [(",", "needs at least one parameter name"),
                                            ("alpha,alpha", "names a parameter twice")])
def test_sensitivity_refuses_an_empty_or_repeated_parameter_list(names, fragment, capsys):
    assert fragment in refused(["sensitivity", "--sessions", "2", "--parameters", names], capsys)


def serve_options(*argv: str):
    from babblelab.cli import build_parser
    from babblelab.cli.serve import check_serve_options

    return check_serve_options(build_parser(("serve",)).parse_args(["serve", *argv]))


@pytest.mark.parametrize("proxies", ["garbage!!", "10.0.0.1O", "127.0.0.1,", "*,10.0.0.1"])
def test_a_trusted_proxy_that_is_no_address_is_refused(proxies):
    with pytest.raises(UserError, match=r"--trusted-proxies: .* is not an IP address or network"):
        serve_options("--trusted-proxies", proxies)


@pytest.mark.parametrize("proxies", ["127.0.0.1,::1", "10.0.0.0/8, 192.168.1.7", "*"])
def test_addresses_and_networks_are_trusted_proxies(proxies):
    assert serve_options("--trusted-proxies", proxies) is None  # no mail settings, no error


def test_an_audio_folder_that_is_a_file_is_refused(tmp_path):
    blocker = tmp_path / "audio"
    blocker.write_text("not a folder")
    with pytest.raises(UserError, match=re.escape(f"--audio-dir {blocker} is not a folder")):
        serve_options("--audio-dir", str(blocker))


def test_a_run_too_big_for_memory_is_the_users_to_shrink_not_an_internal_error(capsys):
    # 10^15 studies ask for some 7 PiB, beyond any address space, so the allocation fails at once.
    err = refused(["power", "--studies", str(10**15), "--n", "3", *QUICK], capsys)
    assert err.startswith("babblelab: error: this run needs more memory than there is")


def test_a_reader_that_stops_reading_ends_the_command_quietly(monkeypatch, capsys):
    """`babblelab … | head`: the pipe's reader is gone (a real pipe, its read end closed), so the
    first write fails with EPIPE; the command ends as SIGPIPE would end it, saying nothing."""
    import os

    read_end, write_end = os.pipe()
    os.close(read_end)
    with os.fdopen(write_end, "w", buffering=1) as broken:
        monkeypatch.setattr("sys.stdout", broken)
        assert main(["study", "schema"]) == 141
    assert capsys.readouterr().err == ""
