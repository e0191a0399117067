"""The atp caregiver follows associative two-process theory: the expectancy a word evokes at
choice cues the response, and non-differential outcomes give no extra cue."""

import json
import subprocess
import sys

import numpy as np
import pytest

from babblelab import kernels
from babblelab.caregivers import load_caregiver
from babblelab.caregivers.builtin import ATPCaregiver
from babblelab.errors import UserError
from babblelab.simulate.batch import run_batch
from babblelab.simulate.run import with_feedback_condition
from babblelab.simulate.sensitivity import sensitivity
from babblelab.study import default_study

STUDY = with_feedback_condition(default_study(), "common")
IDS = np.arange(600)


def _run(condition, **params):
    return run_batch(STUDY, condition, load_caregiver("atp", params), 4, IDS)


def test_common_outcomes_give_no_extra_cue_at_all():
    # One positive expression after every word: every word evokes the same outcome identity,
    # so the prospective route is silent and atp chooses exactly as without it (κ = 0).
    common, without_route = _run("common"), _run("common", kappa=0.0)
    assert np.array_equal(common.trials["object"], without_route.trials["object"])
    np.testing.assert_allclose(common.trials["p_object"], without_route.trials["p_object"], rtol=0, atol=0)
    assert not np.array_equal(_run("dot").trials["object"], without_route.trials["object"])


def test_random_outcomes_give_no_cue_on_average_but_interfere():
    # Non-DOT expectancies are noise around the common one: they change choices (interference)
    # and cost reward, while DOT's differential expectancies gain it.
    rewards = {name: run.trials["reward"].sum() / (run.trials["reward"] != 0).sum()
               for name, run in (("dot", _run("dot")), ("nondot", _run("nondot")), ("none", _run("dot", kappa=0.0)))}
    assert rewards["dot"] > rewards["none"] > rewards["nondot"]


def test_without_the_prospective_route_feedback_makes_no_difference():
    runs = [_run(condition, kappa=0.0) for condition in ("dot", "nondot", "common")]
    assert all(np.array_equal(runs[0].trials["reward"], run.trials["reward"]) for run in runs[1:])


def test_the_sensitivity_report_has_every_parameter_and_the_baselines():
    report = sensitivity(default_study(), "atp", sessions=40, seed=1, parameters=["kappa"])
    rows = {row["label"]: row for row in report["rows"]}
    assert [row["value"] for row in report["rows"] if row["parameter"] == "kappa"] == [0.0, 1.0, 2.0, 3.0, 5.0]
    no_route = rows["κ = 0: no prospective route"]
    assert no_route["dot_vs_nondot"]["hedges_g"] == 0.0 and no_route["dot_vs_common"]["hedges_g"] == 0.0
    equal = rows["φ_P = φ_R: expectancies forgotten as fast as S–R links"]
    assert equal["params"] == {"prospective_forgetting": report["defaults"]["forgetting"]}
    assert report["simulated"] is True and set(report["conditions"]) == {"dot", "nondot", "common"}


def test_sensitivity_refuses_an_unknown_parameter():
    with pytest.raises(UserError, match="atp has no parameter zeta"):
        sensitivity(default_study(), "atp", sessions=4, parameters=["zeta"])


def test_sensitivity_refuses_a_model_without_parameters():
    result = subprocess.run([sys.executable, "-m", "babblelab", "sensitivity", "--caregiver", "oracle"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert "sensitivity needs a built-in model with parameters" in result.stderr


def test_simulate_condition_common_adds_the_control(tmp_path):
    result = subprocess.run([sys.executable, "-m", "babblelab", "simulate", "--condition", "common", "--sessions", "20",
                             "--caregiver", "random", "--json", "--no-progress"],
                            capture_output=True, text=True, timeout=120, check=True)
    conditions = json.loads(result.stdout)["conditions"]
    assert list(conditions) == ["common"] and conditions["common"]["feedback"] == "common"
    assert "effect" not in json.loads(result.stdout)


@pytest.mark.parametrize("name", ["alpha", "kappa", "beta", "forgetting", "prospective_forgetting"])
def test_atp_parameters_are_declared(name):
    from babblelab.caregivers import BUILTIN

    assert name in [p.name for p in BUILTIN["atp"].parameters]


class _NeverFolded(ATPCaregiver):
    """The atp caregiver keeping its stored scales however small they get (float64 holds 1e-120)."""

    def _fold_tiny_scales(self, rows):
        pass


@pytest.mark.parametrize("compiled", [False, True])
def test_folding_a_tiny_scale_back_into_the_traces_changes_no_learning(compiled):
    # 0.99 forgetting a trial: the scales pass 1e-100 after 51 trials and are folded back; a fold
    # changes only how the traces are stored, so the true traces and the choices must be the ones
    # of a caregiver that never folds.
    forgetting = {"alpha": np.linspace(0.1, 0.9, 300), "forgetting": 0.99, "prospective_forgetting": 0.99}

    def trials(caregiver):
        caregiver.reset(STUDY, 5, IDS[:300], [tuple(f"w{k}" for k in range(6))] * 300)
        draws, objects = np.random.default_rng(1), []
        for t in range(60):
            rows, iteration = IDS[:300], np.full(300, t + 1)
            word = draws.integers(0, 6, 300)
            given, _ = caregiver.draw(rows, iteration, word, draws.integers(0, 3, 300))
            reward = np.where(draws.random(300) < 0.6, 1, -1)
            caregiver.observe(rows, iteration, word, given, reward, np.where(reward > 0, draws.integers(1, 4, 300), 0))
            objects.append(given)
        true_p = caregiver.scale_p[:, None]
        return (np.array(objects), caregiver.retrospective * caregiver.scale_r[:, None, None],
                caregiver.expectancy * np.repeat(true_p, caregiver.n_words, axis=0),
                caregiver.mediation * caregiver.scale_p)

    with kernels.using(False):
        unfolded = trials(_NeverFolded(**forgetting))
    with kernels.using(compiled):
        folded = trials(load_caregiver("atp", forgetting))
    assert np.array_equal(folded[0], unfolded[0])
    for table, reference in zip(folded[1:], unfolded[1:]):  # to rounding, against each table's own size
        assert np.abs(table - reference).max() <= 1e-9 * np.abs(reference).max()
