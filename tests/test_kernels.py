"""The compiled rules (babblelab.kernels) give the NumPy rules' results bit for bit.

Each rule runs twice on the same random batch, once in NumPy (the reference) and once
compiled, and every output and every updated table must have the same bytes. Then whole
batches of several study set-ups must record the same trials both ways.
"""

from __future__ import annotations

import copy
import subprocess
import sys

import numpy as np
import pytest

from babblelab import kernels
from babblelab.caregivers import load_caregiver
from babblelab.mind import motivation, rng, words
from babblelab.simulate.batch import run_batch
from babblelab.study import default_study

pytest.importorskip("numba")


def both_ways(rule, *arguments):
    """``rule`` on deep copies of ``arguments`` in NumPy and compiled: (results, arguments after) each."""
    runs = []
    for compiled in (False, True):
        mine = copy.deepcopy(arguments)
        with kernels.using(compiled):
            runs.append((rule(*mine), mine))
    return runs


def same_bits(a, b) -> bool:
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same_bits(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same_bits(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if hasattr(a, "__dict__") and not isinstance(a, type):
        return same_bits(list(vars(a).values()), list(vars(b).values()))
    return a == b


def assert_same_both_ways(rule, *arguments):
    (numpy_result, numpy_state), (compiled_result, compiled_state) = both_ways(rule, *arguments)
    assert same_bits(numpy_result, compiled_result)
    assert same_bits(list(numpy_state), list(compiled_state))


@pytest.fixture
def random():
    return np.random.default_rng(18)


def test_uniforms_and_categorical_draws(random):
    streams = rng.Streams(7, np.arange(1000, 1500))
    rows = random.permutation(500)[:300]
    counter = random.integers(0, 10_000, 300)
    assert_same_both_ways(lambda: streams.uniform("policy", rows, counter))
    weights = random.random((300, 5)) * (random.random((300, 5)) < 0.8)  # zero weights too
    weights[:, 0] += 1e-3
    assert_same_both_ways(rng.categorical, weights, random.random(300))


@pytest.mark.parametrize("threshold", [0.3, 0.9, 1.7])
def test_waiting_for_a_need(random, threshold):
    levels = random.random((400, 3))
    levels[:20] = 1.0  # sated: the longest wait
    stimulus = random.random((400, 3)) * (random.random((400, 3)) < 0.7)
    decay = np.array([0.01, 0.03, 0.002])
    assert_same_both_ways(motivation.wait_for_need, levels, stimulus, decay, threshold, 40)


def test_strongest_need_with_ties(random):
    m = random.integers(0, 4, (500, 3)).astype(float) / 4  # many exact ties
    tie_uniforms = random.random(500)
    assert_same_both_ways(motivation.strongest_need, m, tie_uniforms)


@pytest.mark.parametrize("policy", [words.Policy(), words.Policy("greedy"), words.Policy(epsilon=0.35, alpha=0.7,
                                                                                         success=2.0, failure=0.0)])
def test_word_choice_and_update(random, policy):
    sessions = 300
    values = words.WordValues.zeros(sessions, 3, 6)
    values.q[:] = random.integers(-2, 3, values.q.shape) / 2  # ties between words
    rows = random.permutation(sessions)[:200]
    need = random.integers(0, 3, 200)
    streams = rng.Streams(3, np.arange(sessions))
    iteration = random.integers(1, 50, 200)
    assert_same_both_ways(words.choose, policy, values, rows, need, streams, iteration)
    word = random.integers(0, 6, 200)
    assert_same_both_ways(words.update, policy, values, rows, need, word, random.random(200) < 0.5)


@pytest.mark.parametrize("rule", ["converged", "needs_fulfilled", "max_iterations"])
def test_settling_an_outcome(random, rule):
    """The robot's bookkeeping after a reward, as the rule-by-rule receive does it."""
    from babblelab.session.engine import Robot

    study = default_study().with_overrides(end={"rule": rule, "max_iterations": 12, "fulfilled_times": 1})
    robot = Robot(study, "dot", 4, np.arange(300))
    robot.iteration[:] = random.integers(0, 11, 300)
    robot.reward_sums[:] = np.cumsum(random.choice([-1.0, 1.0], robot.reward_sums.shape), axis=0)
    robot.fulfilled[:] = random.integers(0, 3, robot.fulfilled.shape)
    rows = random.permutation(300)[:200]
    need, reward = random.integers(0, 3, 200), random.choice([-1, 1], 200)
    assert len(robot._end_rule_codes)  # cached before the copies, so both have it

    def settle(robot, rows, need, reward):
        return robot._settle_compiled(rows, need, reward) if kernels.on(len(rows)) else robot._settle(rows, need, reward)

    assert_same_both_ways(settle, robot, rows, need, reward)


def test_consuming_an_object(random):
    levels = random.random((300, 3))
    rows = random.permutation(300)[:250]
    assert_same_both_ways(motivation.consume_one, levels, rows, random.integers(0, 3, 250), 0.4)


# 0.99 a trial: the stored scales pass 1e-100 after 51 trials and are folded back into the traces.
@pytest.mark.parametrize("forgetting", [{"forgetting": 0.3}, {"forgetting": 0.99, "prospective_forgetting": 0.99}])
def test_atp_caregiver_over_many_trials(random, forgetting):
    """Draws and learning of the atp model, with parameters per session and a shrinking batch."""
    study = default_study()
    sessions = np.arange(400)
    vocabulary = [tuple(f"w{k}" for k in range(6))] * len(sessions)

    def trials():
        caregiver = load_caregiver("atp", {"alpha": np.linspace(0.1, 0.9, 400), **forgetting})
        caregiver.reset(study, 5, sessions, vocabulary)
        draws = np.random.default_rng(1)  # the same robot's side both ways
        rows = sessions
        record = []
        for t in range(60):
            iteration = np.full(len(rows), t + 1)
            word = draws.integers(0, 6, len(rows))
            objects, chance = caregiver.draw(rows, iteration, word, draws.integers(0, 3, len(rows)))
            reward = np.where(draws.random(len(rows)) < 0.6, 1, -1)
            expression = np.where(reward > 0, draws.integers(1, 4, len(rows)), 0)
            caregiver.observe(rows, iteration, word, objects, reward, expression)
            record += [objects, chance]
            rows = rows[draws.random(len(rows)) < 0.97]
        return (record, caregiver.retrospective, caregiver.expectancy, caregiver.mediation, caregiver.identity_sum,
                caregiver.scale_r, caregiver.scale_p)

    (numpy_result, _), (compiled_result, _) = both_ways(trials)
    assert same_bits(numpy_result, compiled_result)


SETUPS = {
    "default": ({}, "dot", "atp", None),
    "nondot, fixed length": ({"end": {"rule": "max_iterations", "max_iterations": 30}}, "nondot", "atp", None),
    "needs fulfilled, greedy": ({"end": {"rule": "needs_fulfilled", "fulfilled_times": 2},
                                 "policy": {"name": "greedy"}}, "dot", "atp", None),
    "lapse and perseveration": ({}, "nondot", "atp", {"lapse": 0.2, "perseveration": 0.3}),
    "associative caregiver": ({}, "dot", "associative", None),
    # No compiled prompt for these: the rules run one by one, compiled where they can be.
    "noisy motivation, softmax": ({"motivation": {"noise": 0.02}, "policy": {"name": "softmax"}}, "dot", "atp", None),
    "ucb1, first of ties": ({"policy": {"name": "ucb1", "ties": "first"}}, "nondot", "wsls", None),
}


@pytest.mark.parametrize("setup", SETUPS)
def test_whole_batches_record_the_same_trials(setup):
    overrides, condition, caregiver, params = SETUPS[setup]
    study = default_study().with_overrides(**overrides)
    runs = []
    for compiled in (False, True):
        with kernels.using(compiled):
            batch = run_batch(study, condition, load_caregiver(caregiver, params), 11, np.arange(300))
        runs.append(batch)
    numpy_batch, compiled_batch = runs
    assert numpy_batch.trials.keys() == compiled_batch.trials.keys()
    for name in numpy_batch.trials:
        assert same_bits(numpy_batch.trials[name], compiled_batch.trials[name]), name
    written = np.arange(numpy_batch.levels.shape[0])[:, None] < numpy_batch.iterations
    assert same_bits(numpy_batch.levels[written], compiled_batch.levels[written])
    assert same_bits(numpy_batch.motivation[written], compiled_batch.motivation[written])


def test_the_switch_chooses_which_rules_run(monkeypatch):
    from babblelab.session import kernels as session_kernels

    def compiled_rule_ran(*arguments):
        raise LookupError("the compiled rule ran")

    monkeypatch.setattr(session_kernels, "prompt", compiled_rule_ran)
    study = default_study()
    with kernels.using(True), pytest.raises(LookupError, match="compiled rule ran"):
        run_batch(study, "dot", load_caregiver("atp"), 1, np.arange(5))
    with kernels.using(False):
        assert run_batch(study, "dot", load_caregiver("atp"), 1, np.arange(5)).iterations.min() > 0


@pytest.fixture
def two_trial_study_whose_compiled_prompt_raises(monkeypatch):
    """A study of two trials a session, with the compiled prompt rule replaced by one that raises
    LookupError, so a batch tells which rules it ran."""
    from babblelab.session import kernels as session_kernels

    if not kernels.on(kernels.MIN_ROWS):
        pytest.skip(f"the compiled rules are off ({kernels.SWITCH}=numpy)")

    def compiled_rule_ran(*arguments):
        raise LookupError("the compiled rule ran")

    monkeypatch.setattr(session_kernels, "prompt", compiled_rule_ran)
    return default_study().with_overrides(end={"rule": "max_iterations", "max_iterations": 2, "min_iterations": 1})


def test_small_batches_run_the_numpy_rules_by_default(two_trial_study_whose_compiled_prompt_raises):
    """A live session (a batch of one) never loads numba: below MIN_ROWS rows the NumPy rules run."""
    study = two_trial_study_whose_compiled_prompt_raises
    assert run_batch(study, "dot", load_caregiver("atp"), 1, np.arange(kernels.MIN_ROWS - 1)).iterations.min() == 2
    with pytest.raises(LookupError, match="compiled rule ran"):
        run_batch(study, "dot", load_caregiver("atp"), 1, np.arange(kernels.MIN_ROWS))


def test_a_short_run_keeps_from_loading_the_compiled_rules(two_trial_study_whose_compiled_prompt_raises,
                                                           monkeypatch):
    """A run that expects fewer than WORTH_LOADING row-trials runs the NumPy rules even on MIN_ROWS
    rows (loading numba would cost more than it saves), unless a kernel is loaded already."""
    study = two_trial_study_whose_compiled_prompt_raises
    rows = np.arange(kernels.MIN_ROWS)
    monkeypatch.setitem(kernels._state, "loaded", False)  # as in a process that has loaded no kernel
    with kernels.expecting(kernels.WORTH_LOADING - 1):
        assert run_batch(study, "dot", load_caregiver("atp"), 1, rows).iterations.min() == 2
    with kernels.expecting(kernels.WORTH_LOADING), pytest.raises(LookupError, match="compiled rule ran"):
        run_batch(study, "dot", load_caregiver("atp"), 1, rows)
    monkeypatch.setitem(kernels._state, "loaded", True)
    with kernels.expecting(0), pytest.raises(LookupError, match="compiled rule ran"):
        run_batch(study, "dot", load_caregiver("atp"), 1, rows)
    assert kernels._state["expected"] is None  # each block restores the default rule
    monkeypatch.setitem(kernels._state, "loaded", False)
    with kernels.using(True), kernels.expecting(0), pytest.raises(LookupError, match="compiled rule ran"):
        run_batch(study, "dot", load_caregiver("atp"), 1, rows)  # forced on, however short the run


def _record_with_ends(random, trials: int, sessions: int, words: int) -> tuple[np.ndarray, np.ndarray]:
    """A batch's (word, reward) record as the simulator writes it: int8 words and rewards ±1 while
    a session runs, then -1 and 0 from the trial it ended (some never end, some end after one trial)."""
    word = random.integers(0, words, (trials, sessions)).astype(np.int8)
    reward = np.where(random.random((trials, sessions)) < 0.4, 1, -1).astype(np.int8)
    ended = random.integers(1, trials + 2, sessions)
    after_end = np.arange(trials)[:, None] >= ended
    word[after_end], reward[after_end] = -1, 0
    return word, reward


@pytest.mark.parametrize("shape", [(40, 300, 6), (1, 5, 3), (25, 1, 1), (30, 200, 40), (0, 10, 6)])
def test_the_record_s_paid_off_words_are_word_paid_off(random, shape):
    """The compiled paid_off of a record (simulate.batch) against the reference session.metrics.word_paid_off:
    sessions that end (word -1, reward 0) at any trial or never, a reward 0 in a running session,
    one session, one word, one trial, no trial."""
    from babblelab.session.metrics import word_paid_off
    from babblelab.simulate.batch import _paid_off

    word, reward = _record_with_ends(random, *shape)
    if reward.size:
        reward[0, 0] = 0  # a trial that pays nothing off, though its session goes on
    with kernels.using(True):
        compiled = _paid_off(word, reward)
    reference = word_paid_off(word, reward)
    assert compiled.dtype == np.int8 and same_bits(compiled.astype(bool), reference)
    every_session_runs = word_paid_off(np.maximum(word, 0), reward)  # no -1: the reference's codes start at 0
    with kernels.using(True):
        assert same_bits(_paid_off(np.maximum(word, 0), reward).astype(bool), every_session_runs)


@pytest.mark.parametrize("size", [1, 6, 40])
def test_vocabularies(size):
    from babblelab.mind.phonology import vocabularies

    sessions = np.arange(5000, 5400)
    with kernels.using(False):
        numpy_words = vocabularies(size, 9, sessions)
    with kernels.using(True):
        compiled_words = vocabularies(size, 9, sessions)
    assert numpy_words[:] == compiled_words[:]
    assert all(len(set(words)) == size for words in compiled_words[:])


_LOAD_A_KERNEL = """
import sys
import numpy as np
from babblelab import kernels
from babblelab.mind import rng
with kernels.using(True):
    rng.Streams(7, np.arange(3)).uniform("policy", np.arange(3), np.arange(3))
print("numba" in sys.modules, "scipy.linalg" in sys.modules)
import scipy.linalg
print(scipy.linalg.solve(np.eye(2), np.ones(2)).tolist())
"""


def test_loading_the_compiled_rules_leaves_scipy_linalg_importable():
    """numba's BLAS probe is kept from importing scipy.linalg (a fifth of a second), and only while it runs."""
    out = subprocess.run([sys.executable, "-c", _LOAD_A_KERNEL], check=True, capture_output=True, text=True).stdout
    assert out.split("\n")[:2] == ["True False", "[1.0, 1.0]"]


def test_the_syllable_steps_draw_what_the_lookup_table_draws():
    """The compiled vocabularies count a syllable's steps instead of reading the 4 MB table: the same for every uniform."""
    from babblelab.mind import phonology

    table, starts = phonology._syllable_of_bits(), phonology._syllable_starts()
    assert np.all(np.diff(starts) >= 0) and len(starts) == len(phonology.syllable_table()[0]) - 1
    assert np.array_equal(np.searchsorted(starts, np.arange(len(table)), side="right"), table)
