"""The whole loop behaves as the model says it should."""

import itertools

import numpy as np
import pytest

from babblelab.caregivers import load_caregiver
from babblelab.dataset import find_table
from babblelab.simulate.batch import run_batch
from babblelab.simulate.run import mean_mar_by_iteration, simulate, summary, with_feedback_condition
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


@pytest.mark.parametrize("caregiver", ["random", "oracle", "wsls", "exclusion", "associative"])
def test_caregivers_that_ignore_expressions_show_no_feedback_effect(caregiver):
    # Same sessions under every feedback: only the expressions differ, so a caregiver that
    # does not look at them produces exactly the same rewards under DOT, non-DOT and common.
    study = with_feedback_condition(default_study(), "common")
    ids = np.arange(500)
    runs = {name: run_batch(study, name, load_caregiver(caregiver), 5, ids) for name in ("dot", "nondot", "common")}
    assert np.array_equal(runs["dot"].trials["reward"], runs["nondot"].trials["reward"])
    assert np.array_equal(runs["dot"].trials["reward"], runs["common"].trials["reward"])
    shown = {name: set(np.unique(run.trials["expression"][run.trials["reward"] > 0])) for name, run in runs.items()}
    assert len(shown["common"]) == 1 and len(shown["dot"]) == len(shown["nondot"]) == 3


def test_atp_learns_more_under_dot():
    result = summary(simulate(default_study(), "atp", ["dot", "nondot"], 2000, seed=11))
    dot, nondot = result["conditions"]["dot"], result["conditions"]["nondot"]
    assert dot["mean_reward"] > nondot["mean_reward"]
    effect = result["effect"]
    low, high = effect["ci95"]
    assert low < effect["hedges_g"] < high
    assert low > 0  # the interval excludes no effect
    # the documented default is calibrated into the DOT meta-analysis range (McCormack et al. 2019)
    assert 0.57 < effect["hedges_g"] < 1.30


def test_mean_mar_by_iteration_is_nanmean_and_nanstd_over_the_running_sessions():
    study = default_study().with_overrides(end={"rule": "converged", "max_iterations": 60})
    # Oracle sessions all converge within a few trials, wsls sessions one after another.
    batches = [run_batch(study, "dot", load_caregiver(caregiver), 4, np.arange(first, first + 300))
               for first, caregiver in ((0, "wsls"), (300, "oracle"))]
    mar = np.concatenate([b.trials["mar"] for b in batches], axis=1)
    running = (~np.isnan(mar)).sum(axis=1)
    curve = mean_mar_by_iteration(batches)
    assert curve["n_running"] == running.tolist() and curve["iteration"] == list(range(1, 61))
    assert curve["mean"] == np.nanmean(mar, axis=1).tolist()  # bit for bit
    assert curve["sd"] == np.nanstd(mar, axis=1, ddof=1).tolist()
    assert len(set(curve["n_running"])) > 10
    oracle = mean_mar_by_iteration(batches[1:])  # the iterations after every session ended are left out
    last = int((~np.isnan(batches[1].trials["mar"])).sum(axis=0).max())
    assert oracle["iteration"] == list(range(1, last + 1)) and last < 60


def test_mean_mar_by_iteration_of_one_session_is_its_mar_without_sd():
    study = default_study().with_overrides(end={"rule": "converged", "max_iterations": 60})
    alone = run_batch(study, "dot", load_caregiver("random"), 4, np.arange(1))
    curve = mean_mar_by_iteration([alone])
    assert curve["mean"] == alone.trials["mar"][:, 0].tolist() and curve["n_running"] == [1] * 60
    assert curve["sd"] == [None] * 60


def test_summary_has_the_promised_keys():
    result = summary(simulate(default_study(), "exclusion", ["dot", "nondot"], 50, seed=1))
    assert {"sessions", "iterations", "seconds", "iterations_per_second", "conditions", "effect"} <= set(result)
    for condition in result["conditions"].values():
        assert {"mean_reward", "mean_mar_by_iteration", "converged_fraction", "median_convergence_time",
                "terminal_accuracy"} <= set(condition)
        assert len(condition["mean_mar_by_iteration"]) <= 30
        running = condition["running_by_iteration"]
        assert len(running) == len(condition["mean_mar_by_iteration"]) and running[0] == 50
        assert all(a >= b for a, b in itertools.pairwise(running))  # sessions only ever leave
    assert result["simulated"] is True and result["perception"] == "symbolic"
    assert result["sessions"] == 100
    assert_rate_of_rounded_seconds(result["iterations_per_second"], result["iterations"], result["seconds"])


def test_median_convergence_is_null_when_fewer_than_half_converge():
    result = summary(simulate(default_study(), "random", ["dot"], 400, seed=2))
    condition = result["conditions"]["dot"]
    assert condition["converged_fraction"] < 0.5
    assert condition["median_convergence_time"] is None


def test_median_convergence_is_the_kaplan_meier_median():
    result = summary(simulate(default_study(), "oracle", ["dot"], 100, seed=2))
    # the oracle is always right, so MAR first reaches 0.9 at n = m = 5
    assert result["conditions"]["dot"]["median_convergence_time"] == 5


def test_out_writes_the_export_schema_flagged_simulated(tmp_path):
    import csv
    import subprocess
    import sys

    from babblelab.export import SESSION_COLUMNS, TRIAL_COLUMNS

    out = tmp_path / "sim"
    subprocess.run([sys.executable, "-m", "babblelab", "simulate", "--sessions", "20", "--caregiver", "exclusion",
                    "--out", str(out), "--no-progress"], check=True, capture_output=True, timeout=120)
    with find_table(out, "trials").open() as file:
        trials = list(csv.DictReader(file))
    with find_table(out, "sessions").open() as file:
        sessions = list(csv.DictReader(file))
    assert tuple(trials[0]) == TRIAL_COLUMNS and tuple(sessions[0]) == SESSION_COLUMNS
    assert len(sessions) == 40 and {s["simulated"] for s in sessions} == {"true"}
    assert sum(int(s["iterations"]) for s in sessions) == len(trials)
    assert {t["perception"] for t in trials} == {"symbolic"}
    censored = [s for s in sessions if s["censored"] == "true"]
    assert censored and all(s["convergence_time"] == "" for s in censored)
    assert all(s["convergence_time"] != "" for s in sessions if s not in censored)
    assert (out / "mar.png").stat().st_size > 1000


def test_summary_seconds_are_all_the_work_and_engine_seconds_the_batches_alone():
    import time

    before = time.perf_counter()
    run = simulate(default_study(), "atp", ["dot"], 60, seed=1)
    result = summary(run)
    assert 0 < result["engine_seconds"] <= result["seconds"] <= time.perf_counter() - before
    assert_rate_of_rounded_seconds(result["engine_iterations_per_second"], result["iterations"], result["engine_seconds"])
    earlier = summary(run, started=time.perf_counter() - 5.0)  # a caller's own start counts too
    assert earlier["seconds"] >= 5.0
    assert_rate_of_rounded_seconds(earlier["iterations_per_second"], result["iterations"], earlier["seconds"])


def assert_rate_of_rounded_seconds(rate: float, iterations: int, seconds: float) -> None:
    """``rate`` is iterations over the seconds before the summary rounded them to 4 decimals:
    within half a unit of the last decimal either way, however short the run (and a float's rounding)."""
    assert iterations / (seconds + 5e-5) * (1 - 1e-9) <= rate <= iterations / max(seconds - 5e-5, 1e-12) * (1 + 1e-9)


def test_a_batch_without_need_levels_records_the_same_trials():
    """`simulate` without --out keeps no need levels: the trials are the same bytes, only the event log is lost."""
    study = default_study()
    full = run_batch(study, "dot", load_caregiver("atp"), 5, np.arange(1200))
    lean = run_batch(study, "dot", load_caregiver("atp"), 5, np.arange(1200), record_levels=False)
    assert full.trials.keys() == lean.trials.keys()
    for name in full.trials:
        assert full.trials[name].tobytes() == lean.trials[name].tobytes(), name
    assert lean.levels is None and lean.motivation is None and full.levels is not None
    with pytest.raises(ValueError, match="record_levels=False"):
        lean.events(0)


def test_the_mar_figures_band_is_the_t_interval_of_the_mean():
    """The simulator's MAR curves carry SD and n; the figure's band is mean ± t(0.975, n − 1)·SD/√n,
    bit for bit what scipy.stats gives (the figure computes it without importing scipy.stats)."""
    from scipy import stats

    from babblelab.figures import _band

    n = np.array([1.0, 2.0, 30.0, 5000.0])
    sd = np.array([np.nan, 0.5, 0.3, 0.1])
    mean = np.array([0.1, 0.2, 0.3, 0.4])
    low, high = _band({"n_running": n.tolist(), "sd": [None, *sd[1:].tolist()]}, mean)
    half = stats.t.ppf(0.975, np.maximum(n - 1, 1)) * sd / np.sqrt(n)
    assert np.array_equal(low, mean - half, equal_nan=True) and np.array_equal(high, mean + half, equal_nan=True)
    assert np.isnan(low[0]) and np.isfinite(high[1:]).all()
