"""The robot's trial written row by row for compiling (``babblelab.kernels``).

``prompt`` and ``receive`` take the steps ``Robot.prompt`` and ``Robot.receive`` take in NumPy,
rule by rule (the rules' row steps are those of ``mind.kernels``) and in the same order, so the
recorded trials are the same bits (tests/test_kernels.py). They serve the set-ups whose every
rule has a row step: noiseless motivation, ε-greedy or greedy words with uniform ties, and a
symbolic perceiver for ``receive``; ``Robot`` runs the others rule by rule.
"""

from __future__ import annotations

import numpy as np

from babblelab.kernels import kernel, prefetch, step
from babblelab.mind.kernels import (
    consume_row,
    epsilon_greedy_row,
    expression_row,
    strongest_row,
    tie_pick,
    uniform_at,
    update_row,
    wait_columns,
)

# The end rules and the reasons they give share their codes: ``engine.END_REASONS.index(rule)``.
CONVERGED, NEEDS_FULFILLED, MAX_ITERATIONS = 1, 2, 3
AHEAD = 16  # rows between a prefetch and the row that reads it


@kernel
def prompt(rows, iteration, levels, clock, stimulus, decay, threshold, max_ticks, tie_keys, q, wins, epsilon,
           policy_keys, pending_need, pending_word, after, m, iteration_out, need_out, ticks, word_out, p_word,
           known, known_at_receive):
    """Ticks pass, a need is expressed and a word babbled; updates the state of ``rows`` in place
    and writes each row's levels and motivation into ``after`` and ``m`` (rows, needs), and its
    iteration, need, ticks, word, p_word and word_known into the outputs of those names (in
    whatever types they have: the simulator's record's). With ``known_at_receive``, word_known
    is left to ``receive``, which reads the same entry of ``wins`` to learn.

    Returns (iteration, need, word) per row, as int64 for the caregiver."""
    count, needs = len(rows), levels.shape[1]
    n_out, need, word = np.empty(count, np.int64), np.empty(count, np.int64), np.empty(count, np.int64)
    if count == levels.shape[0]:  # every session is in the step, rows 0, 1, … in order: no gather
        wait_columns(levels, stimulus, decay, threshold, max_ticks, ticks, after, m)
    else:
        before, stimulus_now = np.empty((count, needs)), np.empty((count, needs))
        for j in range(needs):
            for i in range(count):
                before[i, j], stimulus_now[i, j] = levels[rows[i], j], stimulus[rows[i], j]
        wait_columns(before, stimulus_now, decay, threshold, max_ticks, ticks, after, m)
    p = np.empty(q.shape[2])
    for i in range(count):
        row = rows[i]
        n = iteration[row] + 1
        for j in range(needs):
            levels[row, j] = after[i, j]
        clock[row] += ticks[i]
        best, tied = strongest_row(m, i)
        if tied > 1:
            best = tie_pick(m, i, best, tied, uniform_at(tie_keys, row, n))
        chosen, chance = epsilon_greedy_row(q, row, best, epsilon, uniform_at(policy_keys, row, n), p)
        n_out[i], need[i], word[i], p_word[i] = n, best, chosen, chance
        iteration_out[i], need_out[i], word_out[i] = n, best, chosen
        if not known_at_receive:
            known[i] = wins[row, best, chosen] > 0
        pending_need[row], pending_word[row] = best, chosen
    return n_out, need, word


@kernel
def receive(rows, objects, affordance, perceived, from_perception, levels, satiation, pending_need, pending_word,
            q, pulls, wins, alpha, success_reward, failure_reward, iteration, fulfilled, reward_sums, end_rule, positive_table,
            feedback_keys, positives, end_reason, reward_out, expression_out, satisfied, predicted, mar, reason_out,
            known):
    """The object arrives: consume, perceive (symbolically: ``perceived`` is the perceiver's table of
    the need each object satisfies), learn, react, maybe end; updates the state in place and writes
    each row's reward, expression, satisfied and predicted need, MAR and end reason into the
    outputs of those names (in whatever types they have: the simulator's record's), and into
    ``known`` (unless it is empty) whether the word had earned the need before, as the prompt
    would have (nothing changes ``wins`` in between).

    Returns (iteration, reward, expression) per row, as int64 for the caregiver."""
    count = len(rows)
    reward, expression, n_out = np.empty(count, np.int64), np.empty(count, np.int64), np.empty(count, np.int64)
    code, window, criterion, shortest, fulfilled_times, max_iterations = end_rule_of(end_rule)
    # One pass over the rows (each row is its own session, so the order across rows is free).
    for i in range(count):
        if i + AHEAD < count:  # the word values a later row learns, asked for now
            later = rows[i + AHEAD]
            ahead = (later * q.shape[1] + pending_need[later]) * q.shape[2] + pending_word[later]
            prefetch(q, ahead)
            prefetch(pulls, ahead)
            prefetch(wins, ahead)
        row = rows[i]
        need, word = pending_need[row], pending_word[row]
        satisfied_now, predicted_now = affordance[objects[i]], perceived[objects[i]]
        consume_row(levels, row, satisfied_now, satiation)
        success = (predicted_now if from_perception else satisfied_now) == need
        reward[i] = 1 if success else -1
        satisfied[i], predicted[i], reward_out[i] = satisfied_now, predicted_now, reward[i]
        if len(known):
            known[i] = wins[row, need, word] > 0
        update_row(q, pulls, wins, row, need, word, success, alpha, success_reward, failure_reward)
        n = count_outcome(row, need, reward[i], iteration, fulfilled, reward_sums, pending_need, pending_word)
        n_out[i], mar[i] = n, running_mar(reward_sums, row, n, window)
        least = least_fulfilled(fulfilled, row) if code == NEEDS_FULFILLED else 0
        reason = end_reason_at(n, mar[i], least, code, window, criterion, shortest, fulfilled_times, max_iterations)
        expression[i] = expression_row(reward[i], need, positive_table, feedback_keys, row, n_out[i], positives)
        end_reason[row] = reason
        expression_out[i], reason_out[i] = expression[i], reason
    return n_out, reward, expression


@kernel
def settle(rows, need, reward, iteration, fulfilled, reward_sums, pending_need, pending_word, end_rule):
    """Count each row's outcome and advance its iteration, in place; returns (iteration, MAR, end
    reason code) per row. ``end_rule`` is (rule code, window, criterion, min_iterations,
    fulfilled_times, max_iterations) as floats."""
    count = len(rows)
    n_out, mar, reason = np.empty(count, dtype=np.int64), np.empty(count), np.zeros(count, dtype=np.int64)
    settle_rows(rows, need, reward, iteration, fulfilled, reward_sums, pending_need, pending_word, end_rule, n_out, mar,
                reason)
    return n_out, mar, reason


@step
def settle_rows(rows, need, reward, iteration, fulfilled, reward_sums, pending_need, pending_word, end_rule, n_out, mar,
                reason):
    """``settle`` into ``n_out``, ``mar`` and ``reason``."""
    code, window, criterion, shortest, fulfilled_times, max_iterations = end_rule_of(end_rule)
    for i in range(len(rows)):
        row = rows[i]
        n = count_outcome(row, need[i], reward[i], iteration, fulfilled, reward_sums, pending_need, pending_word)
        n_out[i], mar[i] = n, running_mar(reward_sums, row, n, window)
        least = least_fulfilled(fulfilled, row) if code == NEEDS_FULFILLED else 0
        reason[i] = end_reason_at(n, mar[i], least, code, window, criterion, shortest, fulfilled_times, max_iterations)


@step
def end_rule_of(end_rule):
    """(rule code, window, criterion, shortest session, fulfilled times, max iterations) of the
    float array ``end_rule``, each in its own type."""
    return (np.int64(end_rule[0]), np.int64(end_rule[1]), end_rule[2], max(np.int64(end_rule[3]), 1),
            np.int64(end_rule[4]), np.int64(end_rule[5]))


# The steps of settling a row. As one step taking the arrays and branching inside, called once
# per row, it made ``receive`` 10 % slower (numba counted the arrays' references every row), so
# the writes and the decisions are apart.
@step
def count_outcome(row, need, reward, iteration, fulfilled, reward_sums, pending_need, pending_word):
    """Count session ``row``'s outcome and advance its iteration, in place; returns the iteration."""
    n = iteration[row] + 1
    fulfilled[row, need] += np.int64(reward > 0)
    reward_sums[n, row] = reward_sums[n - 1, row] + reward
    iteration[row] = n
    pending_need[row] = -1
    pending_word[row] = -1
    return n


@step
def running_mar(reward_sums, row, n, window):
    """The mean reward of session ``row``'s last ``window`` trials (fewer at first)."""
    start = max(n - window, 0)
    return (reward_sums[n, row] - reward_sums[start, row]) / (n - start)


@step
def least_fulfilled(fulfilled, row):
    least = fulfilled[row, 0]
    for j in range(1, fulfilled.shape[1]):
        least = min(least, fulfilled[row, j])
    return least


@step
def end_reason_at(n, mar, least, code, window, criterion, shortest, fulfilled_times, max_iterations):
    """The end reason code after iteration ``n`` (0 while the session goes on)."""
    if code == CONVERGED and n >= shortest and n >= window and mar >= criterion:
        return CONVERGED
    if code == NEEDS_FULFILLED and n >= shortest and least >= fulfilled_times:
        return NEEDS_FULFILLED
    return MAX_ITERATIONS if n >= max_iterations else 0
