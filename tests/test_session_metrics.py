"""The vectorised per-session metrics equal the one-session reference (``summarize``), on random
batches and on simulated ones with censored sessions."""

from __future__ import annotations

import numpy as np
import pytest

from babblelab import kernels
from babblelab.caregivers import load_caregiver
from babblelab.session import metrics
from babblelab.simulate.batch import run_batch
from babblelab.study import default_study


def _random_batch(rng, steps: int, sessions: int):
    """±1 rewards and word indices of sessions of random lengths; 0 / −1 after each one ended."""
    lengths = rng.integers(1, steps + 1, sessions)
    running = np.arange(steps)[:, None] < lengths
    rewards = np.where(running, rng.choice([-1, 1], (steps, sessions), p=[0.4, 0.6]), 0).astype(np.int8)
    words = np.where(running, rng.integers(0, 6, (steps, sessions)), -1).astype(np.int8)
    return rewards, words, lengths


def _assert_equal_to_summarize(vectorised: dict, rewards, words, window: int, criterion: float):
    lengths = vectorised["iterations"]
    for i in range(rewards.shape[1]):
        s = metrics.summarize(rewards[: lengths[i], i], words[: lengths[i], i], window, criterion)
        assert lengths[i] == s.iterations
        assert vectorised["mean_reward"][i] == s.mean_reward
        assert vectorised["terminal_accuracy"][i] == s.terminal_accuracy
        assert np.array_equal(vectorised["human_accuracy"][i], s.human_accuracy, equal_nan=True)
        assert bool(vectorised["converged"][i]) == s.converged
        expected_time = np.nan if s.convergence_time is None else s.convergence_time
        assert np.array_equal(vectorised["convergence_time"][i], expected_time, equal_nan=True)
        assert vectorised["survival_time"][i] == (s.convergence_time if s.converged else s.iterations)
        # both sum in trial order, so the exported digits agree
        assert vectorised["mar_auc"][i] == s.mar_auc


@pytest.mark.parametrize("window, criterion", [(5, 0.9), (3, 0.5), (1, 1.0), (8, 0.75)])
def test_vectorised_metrics_equal_summarize_on_random_batches(window, criterion):
    rng = np.random.default_rng(window)
    rewards, words, lengths = _random_batch(rng, steps=14, sessions=400)
    vectorised = metrics.session_metrics(rewards, metrics.word_paid_off(words, rewards), window, criterion)
    assert vectorised["iterations"].tolist() == lengths.tolist()
    _assert_equal_to_summarize(vectorised, rewards, words, window, criterion)
    assert 0 < vectorised["converged"].sum() < len(lengths)  # both converged and censored sessions compared


@pytest.mark.parametrize("end", [{}, {"rule": "max_iterations", "max_iterations": 7, "min_iterations": 1},
                                 {"window": 3, "criterion": 0.6}])
@pytest.mark.parametrize("compiled", [False, True])
def test_batch_metrics_equal_each_session_summary(end, compiled):
    """The batch's metrics take the MAR the engine recorded (NumPy or compiled rules), the
    reference works it out again from the rewards."""
    study = default_study().with_overrides(end=end) if end else default_study()
    with kernels.using(compiled):
        batch = run_batch(study, "nondot", load_caregiver("atp"), 11, np.arange(300))
    trials = batch.trials
    _assert_equal_to_summarize(batch.metrics, trials["reward"], trials["word"], study.end.window, study.end.criterion)
    assert not batch.metrics["converged"].all()  # the comparison covered censored sessions


def test_mar_matrix_columns_are_each_sessions_mar_series():
    rewards, _, lengths = _random_batch(np.random.default_rng(3), steps=9, sessions=50)
    matrix = metrics.mar_matrix(rewards, window=4)
    for i, n in enumerate(lengths):
        assert np.array_equal(matrix[:n, i], metrics.mar_series(rewards[:n, i], window=4))
