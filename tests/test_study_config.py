"""Study files: the shipped presets validate, and a bad file names the field."""

import re
from pathlib import Path

import numpy as np
import pytest

from babblelab.bodies.daemon_link import DaemonAddress
from babblelab.bodies.registry import BODIES, BodySpec, parse_body_spec
from babblelab.server.live import study_info
from babblelab.simulate.run import simulate
from babblelab.study import StudyError, default_study, load_study, parse_study
from babblelab.study.config import study_json_schema

STUDIES = Path(__file__).resolve().parents[1] / "studies"
DOCS = STUDIES.parent / "docs"


def _studies_the_docs_run() -> list[str]:
    """The study files the docs' commands name (lower case: STUDY.toml is a placeholder)."""
    pages = [*DOCS.glob("*.md"), STUDIES.parent / "README.md"]
    return sorted({name for page in pages
                   for name in re.findall(r"--config studies/([a-z0-9-]+\.toml)", page.read_text(encoding="utf-8"))})


def test_the_docs_run_several_shipped_studies():
    assert {"pilot-2023.toml", "memory-programme.toml", "two-conditions-programme.toml"} <= set(_studies_the_docs_run())


@pytest.mark.parametrize("name", _studies_the_docs_run())
def test_every_study_a_doc_simulates_is_shipped_and_valid(name):
    """A newcomer can run each `--config studies/…` command of the docs as it is written."""
    assert load_study(STUDIES / name).slug == name.removesuffix(".toml")


def test_the_programme_worked_example_is_the_shipped_file():
    text = (DOCS / "programme.md").read_text(encoding="utf-8")
    listing = text.split("`studies/memory-programme.toml`:\n\n```toml\n", 1)[1].split("```", 1)[0]
    assert listing == (STUDIES / "memory-programme.toml").read_text(encoding="utf-8")


@pytest.mark.parametrize("name", ["pilot-2023.toml", "heikkinen-2024.toml"])
def test_shipped_studies_validate(name):
    study = load_study(STUDIES / name)
    assert study.needs == ("hunger", "thirst", "curiosity")
    assert {c.feedback for c in study.conditions} == {"dot", "nondot"}


def test_pilot_preset_matches_the_paper_setup():
    study = load_study(STUDIES / "pilot-2023.toml")
    assert (study.end.min_iterations, study.end.max_iterations) == (12, 16)
    labels = [study.object_label(o, study.messages()) for o in study.objects]
    assert labels == ["Cookie", "Drink", "Teddy bear"]
    # No condition converged in the paper; sessions ended on the robot's needs, within 12-16.
    assert (study.end.rule, study.end.fulfilled_times) == ("needs_fulfilled", 2)
    # Participants heard the word and saw the movement, nothing written.
    assert (study.ui.caption, study.ui.outcome_text) == (False, False)


def test_pilot_sessions_end_between_12_and_16_on_the_needs_rule():
    study = load_study(STUDIES / "pilot-2023.toml")
    run = simulate(study, "atp", ["dot", "nondot"], 300, seed=0)
    batches = [b for chunks in run.batches.values() for b in chunks]
    lengths = np.concatenate([b.iterations for b in batches])
    reasons = {r for b in batches for r in b.end_reasons}
    assert lengths.min() >= 12 and lengths.max() <= 16
    assert reasons == {"needs_fulfilled", "max_iterations"} and (lengths < 16).any()


def test_study_info_tells_the_app_what_participants_see():
    info = study_info(load_study(STUDIES / "pilot-2023.toml"))
    assert (info.caption, info.outcome_text) == (False, False)
    assert (study_info(default_study()).caption, study_info(default_study()).outcome_text) == (True, True)


def test_heikkinen_crosses_dot_with_policy():
    study = load_study(STUDIES / "heikkinen-2024.toml")
    cells = {(c.feedback, study.policy_for(c.name).name) for c in study.conditions}
    assert cells == {("dot", "greedy"), ("nondot", "greedy"), ("dot", "epsilon_greedy"), ("nondot", "epsilon_greedy")}
    # The combination docs/model.md judges most likely for the paper's robot, stated in the file.
    assert (study.reward.success, study.reward.failure, study.reward.from_) == (1.0, -1.0, "affordance")
    assert {(study.policy_for(c.name).ties, study.policy_for(c.name).initial_q) for c in study.conditions} == {
        ("uniform", 0.0)}


@pytest.mark.parametrize("text, fragment", [
    ('[policy]\nname = "sometimes"', "policy.name: Input should be 'greedy', 'epsilon_greedy', 'softmax', 'ucb1' or 'thompson' (got 'sometimes')"),
    ("[end]\nmax_iterations = 0", "end.max_iterations"),
    ('[end]\nrule = "whenever"', "end.rule"),
    ("[vocabulary]\nsize = 50", "vocabulary.size"),
    ("colour = 'blue'", "colour: unknown key"),
    ('[[objects]]\nid = "cookie"\nlabel = "Cookie"\nkey = "1"\nsatisfies = "boredom"', "objects[1].satisfies: must be one of hunger, thirst, curiosity"),
    ('[feedback.dot]\nhunger = "dance"\nthirst = "head_nod"\ncuriosity = "antenna_wag"', "feedback.dot.hunger: must be one of happy_arms, head_nod, antenna_wag"),
    ("[motivation]\ninitial_low = 0.9\ninitial_high = 0.1", "initial_low must not exceed initial_high"),
    ("[end\n", "not valid TOML"),
    ('[body]\nname = "pepper"', "body.name: unknown body 'pepper'; bodies are browser, reachy-mini"),
    ('[body]\naddress = "192.168.50.10"', "body.address: the browser body has no address"),
    ('[body]\nname = "reachy-mini"\naddress = "robot:0"', "body.address: body 'reachy-mini=robot:0': the address must be HOST or HOST:PORT"),
    ('[body]\nname = "reachy-mini"\naddress = 8000', "body.address: Input should be a valid string"),
    ('[body]\nview = "nao"', "body.view: Input should be 'reachy' or 'reachy-mini' (got 'nao')"),
    ('[body]\nrobot = "reachy-mini"', "body.robot: unknown key"),
    ('[perception]\nkind = "sift"\n[perception.params]\n"sift.octave_layers" = 0',
     "perception: perception parameter sift.octave_layers must be between 1 and 10, got 0"),
    ('[perception.params]\nlearning_rate = nan', "perception: perception parameter learning_rate must be above 0"),
    ('[perception.params]\n"som.rows" = 2.5', "perception: perception parameter 'som.rows' must be int, got 2.5"),
])
def test_bad_study_names_the_field(text, fragment):
    with pytest.raises(StudyError) as caught:
        parse_study(text, source="bad.toml")
    assert fragment in str(caught.value)
    assert str(caught.value).startswith("bad.toml")


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(StudyError, match="no such study file"):
        load_study(tmp_path / "absent.toml")


def test_a_study_names_its_body_as_serve_body_does():
    mini = parse_study('[body]\nname = "reachy-mini"\naddress = "192.168.50.10:8001"')
    assert (mini.body.spec, mini.body.shown_as) == ("reachy-mini=192.168.50.10:8001", "reachy-mini")
    assert parse_body_spec(mini.body.spec) == BodySpec("reachy-mini", DaemonAddress("192.168.50.10", 8001))
    online = parse_study('[body]\nview = "reachy-mini"')
    assert (online.body.spec, online.body.shown_as) == ("browser", "reachy-mini")
    assert (default_study().body.spec, default_study().body.shown_as) == ("browser", "reachy")
    # A study without the table keeps the fingerprint its stored sessions carry; one with it does not.
    assert parse_study('[body]\nname = "browser"').fingerprint() == default_study().fingerprint()
    assert mini.fingerprint() != default_study().fingerprint()


def test_the_body_names_of_the_schema_are_the_registrys():
    schema = study_json_schema()["$defs"]["BodyConfig"]["properties"]["name"]
    assert schema["enum"] == list(BODIES)
