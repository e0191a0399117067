"""Caregiver plugins: the documented example loads, and behaves the same alone and batched."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from babblelab.caregivers import PerSessionCaregivers, load_caregiver
from babblelab.errors import UserError
from babblelab.simulate.batch import run_batch
from babblelab.simulate.stepwise import drive_session
from babblelab.study import default_study

DOC = Path(__file__).resolve().parents[1] / "docs" / "caregivers.md"


@pytest.fixture()
def documented_plugin(tmp_path) -> Path:
    code = re.search(r"```python\n(.*?)```", DOC.read_text(), re.S).group(1)
    path = tmp_path / "my_caregiver.py"
    path.write_text(code)
    return path


def test_the_documented_example_loads_and_learns(documented_plugin):
    caregiver = load_caregiver(f"{documented_plugin}:Remembering")
    assert isinstance(caregiver, PerSessionCaregivers)
    study = default_study()
    batch = run_batch(study, "dot", caregiver, 3, np.arange(300))
    rewards = np.array([batch.summary(i).mean_reward for i in range(300)])
    random = run_batch(study, "dot", load_caregiver("random"), 3, np.arange(300))
    chance = np.array([random.summary(i).mean_reward for i in range(300)])
    assert rewards.mean() > chance.mean() + 0.1


def test_a_plugin_gives_the_same_events_alone_and_in_a_batch(documented_plugin):
    spec = f"{documented_plugin}:Remembering"
    study = default_study()
    batch = run_batch(study, "nondot", load_caregiver(spec), 9, np.arange(200))
    alone = drive_session(study, "nondot", load_caregiver(spec), 9, 150)
    assert batch.events(150) == alone.events


def test_a_plugin_by_module_name(documented_plugin, monkeypatch):
    monkeypatch.syspath_prepend(str(documented_plugin.parent))
    caregiver = load_caregiver("my_caregiver:Remembering", {"patience": 2})
    batch = run_batch(default_study(), "dot", caregiver, 1, np.arange(5))
    assert batch.iterations.min() >= 1


@pytest.mark.parametrize("spec, message", [
    ("nobody", "unknown caregiver 'nobody'"),
    ("/no/such/file.py:Thing", "no such file"),
    ("no_such_module_xyz:Thing", "no module named 'no_such_module_xyz'"),
    ("babblelab.caregivers.builtin:Missing", "has no class 'Missing'"),
    ("babblelab.study.config:Study", "lacks"),
])
def test_bad_caregiver_specs_name_the_problem(spec, message):
    with pytest.raises(UserError, match=message):
        load_caregiver(spec)


def test_bad_parameters_are_reported():
    with pytest.raises(UserError, match="bad parameters"):
        load_caregiver("atp", {"no_such_parameter": 1})


CLI = [sys.executable, "-m", "babblelab"]


@pytest.mark.parametrize("arguments, message", [
    (["simulate", "--caregiver", "nobody", "--sessions", "2"], "unknown caregiver"),
    (["simulate", "--policy", "nobody"], "invalid choice"),
    (["simulate", "--caregiver", "/no/such/plugin.py:Thing"], "no such file"),
    (["simulate", "--caregiver", "babblelab.caregivers.builtin:Missing"], "has no class"),
    (["simulate", "--config", "BAD_TOML"], "not valid TOML"),
    (["simulate", "--config", "BAD_FIELD"], "policy.name"),
    (["simulate", "--config", "/no/such/study.toml"], "no such study file"),
    (["simulate", "--condition", "sometimes"], "unknown condition"),
])
def test_cli_bad_input_is_one_clear_line_and_a_nonzero_exit(arguments, message, tmp_path):
    bad_toml = tmp_path / "bad.toml"
    bad_toml.write_text("[end\nrule = 1\n")
    bad_field = tmp_path / "field.toml"
    bad_field.write_text('[policy]\nname = "sometimes"\n')
    arguments = [str(bad_toml) if a == "BAD_TOML" else str(bad_field) if a == "BAD_FIELD" else a for a in arguments]
    result = subprocess.run(CLI + arguments, capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    assert message in result.stderr
    # argparse puts its usage (a line per few options, however many a command has) before the one line
    said = [line for line in result.stderr.strip().splitlines() if not line.startswith(("usage:", " "))]
    assert len(said) == 1, result.stderr
    if "invalid choice" not in message:
        assert len(result.stderr.strip().splitlines()) == 1
