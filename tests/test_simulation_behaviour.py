"""The whole loop behaves as the model says it should."""

import numpy as np
import pytest

from babblelab.caregivers import load_caregiver
from babblelab.simulate.batch import run_batch
from babblelab.simulate.run import simulate, summary
from babblelab.study import default_study


def _mean_rewards(batch):
    return np.array([batch.summary(i).mean_reward for i in range(len(batch.sessions))])


def test_oracle_converges_within_30_iterations():
    study = default_study().with_overrides(end={"rule": "converged", "max_iterations": 30})
    batch = run_batch(study, "dot", load_caregiver("oracle"), 3, np.arange(2000))
    converged = np.mean([batch.summary(i).converged for i in range(2000)])
    assert converged >= 0.95


def test_random_caregiver_stays_at_chance():
    study = default_study().with_overrides(end={"rule": "max_iterations", "max_iterations": 30})
    batch = run_batch(study, "dot", load_caregiver("random"), 3, np.arange(3000))
    # one object in three satisfies the need: E[r] = 1/3 − 2/3
    assert _mean_rewards(batch).mean() == pytest.approx(-1 / 3, abs=0.02)


@pytest.mark.parametrize("caregiver", ["random", "oracle", "exclusion", "associative"])
def test_caregivers_that_ignore_expressions_show_no_dot_effect(caregiver):
    # Same sessions under both conditions: only the expressions differ, so a caregiver
    # that does not look at them produces exactly the same rewards.
    study = default_study()
    ids = np.arange(500)
    dot = run_batch(study, "dot", load_caregiver(caregiver), 5, ids)
    nondot = run_batch(study, "nondot", load_caregiver(caregiver), 5, ids)
    assert np.array_equal(dot.trials["reward"], nondot.trials["reward"])


def test_atp_learns_more_under_dot():
    result = summary(simulate(default_study(), "atp", ["dot", "nondot"], 2000, seed=11))
    dot, nondot = result["conditions"]["dot"], result["conditions"]["nondot"]
    assert dot["mean_reward"] > nondot["mean_reward"]
    effect = result["effect"]
    low, high = effect["ci95"]
    assert low < effect["hedges_g"] < high
    assert low > 0  # the interval excludes no effect
    # the documented default targets the DOT meta-analysis range (McCormack et al. 2019)
    assert 0.4 < effect["hedges_g"] < 1.5


def test_summary_has_the_promised_keys():
    result = summary(simulate(default_study(), "exclusion", ["dot", "nondot"], 50, seed=1))
    assert {"sessions", "iterations", "seconds", "iterations_per_second", "conditions", "effect"} <= set(result)
    for condition in result["conditions"].values():
        assert {"mean_reward", "mean_mar_by_iteration", "converged_fraction", "median_convergence_time",
                "terminal_accuracy"} <= set(condition)
        assert len(condition["mean_mar_by_iteration"]) <= 30
    assert result["simulated"] is True and result["perception"] == "symbolic"
    assert result["sessions"] == 100
    assert result["iterations_per_second"] == pytest.approx(result["iterations"] / result["seconds"], rel=0.01)
