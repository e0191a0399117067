"""The atp caregiver's rules written row by row, for compiling (``babblelab.kernels``).

Operation for operation the NumPy rules of ``ATPCaregiver`` (tests/test_kernels.py checks the
bits): sums over outcomes run left to right from 0 as ``einsum`` accumulates, or from the first
term as ``rowwise.row_sum`` does, each where its rule uses it. ``exp`` stays in NumPy.
Rows are indices into the sessions; a (session, word) pair is the position session·words + word.
"""

from __future__ import annotations

import numpy as np

from babblelab.kernels import kernel, prefetch, step

AHEAD = 16  # rows between a prefetch and the row that reads it


@step
def cue_at(expectancy, expecting, identity_sum, row, pair, out, i):
    """The cue in stored units, E[w] − |E[w]| · Ī, of session ``row`` hearing the word of ``pair``,
    into column ``i`` of ``out`` (outcomes, ·): ``ATPCaregiver._cue`` for one row."""
    strength = expectancy[pair, 0]
    for e in range(1, expectancy.shape[1]):
        strength += expectancy[pair, e]
    share = strength / max(expecting[row], 1.0)
    for e in range(expectancy.shape[1]):
        out[e, i] = expectancy[pair, e] - share * identity_sum[e, row]


@kernel
def shifted_choice_values(retrospective, scale_r, scale_p, mediation, expectancy, expecting, identity_sum, kappa, beta,
                          rows, word):
    """β (R[w] + κ c · M) less each row's maximum: the exponent of the softmax choice.

    ``retrospective`` is (session·word, objects); ``kappa`` and ``beta`` have one value per session."""
    outcomes, objects = mediation.shape[0], mediation.shape[1]
    words = retrospective.shape[0] // len(scale_r)
    z, cue = np.empty((len(rows), objects)), np.empty((outcomes, 1))
    for i in range(len(rows)):
        if i + AHEAD < len(rows):  # the traces a later row reads, asked for now
            ahead = rows[i + AHEAD] * words + word[i + AHEAD]
            prefetch(retrospective, ahead * retrospective.shape[1])
            prefetch(expectancy, ahead * expectancy.shape[1])
        row = rows[i]
        pair = row * words + word[i]
        cue_at(expectancy, expecting, identity_sum, row, pair, cue, 0)
        cue_factor = kappa[row] * (scale_p[row] * scale_p[row])  # κ and both stored scales (cue and M)
        for o in range(objects):
            prospective = 0.0
            for e in range(outcomes):
                prospective += (cue[e, 0] * cue_factor) * mediation[e, o, row]
            z[i, o] = beta[row] * (retrospective[pair, o] * scale_r[row] + prospective)
        top = z[i, 0]
        for o in range(1, objects):
            top = max(top, z[i, o])
        for o in range(objects):
            z[i, o] = z[i, o] - top
    return z


@kernel
def learn(retrospective, expectancy, mediation, identity_sum, expecting, scale_r, scale_p, alpha, forgetting,
          prospective_forgetting, rows, word, objects, reward, expression):
    """A trial's forgetting, then every route's learning, in place (parameters: one value per session).
    The prospective route learns from the cue at choice, made from the expectancies before the forgetting.
    Row by row: each row is its own session, so its forgetting and learning touch no other row's traces."""
    # Scratch rows, allocated once per call (an allocation per row would cost more than the rule).
    outcomes = mediation.shape[0]
    words = retrospective.shape[0] // len(scale_r)
    c, error, before, after = np.empty(outcomes), np.empty(mediation.shape[1]), np.empty(outcomes), np.empty(outcomes)
    cue = np.empty((outcomes, 1))
    for i in range(len(rows)):
        if i + AHEAD < len(rows):  # the traces a later row learns, asked for now
            ahead = rows[i + AHEAD] * words + word[i + AHEAD]
            prefetch(retrospective, ahead * retrospective.shape[1])
            prefetch(expectancy, ahead * expectancy.shape[1])
        row = rows[i]
        pair = row * words + word[i]
        scale_r[row] *= 1.0 - forgetting[row]
        scale_p[row] *= 1.0 - prospective_forgetting[row]
        if scale_r[row] < 1e-100:
            _fold_retrospective(retrospective, scale_r, row, words)
        folded = scale_p[row] < 1e-100
        if folded:
            _fold_prospective(expectancy, mediation, expecting, identity_sum, scale_p, row, pair, words, cue)
        _learn_retrospective(retrospective, scale_r[row], pair, objects[i], reward[i], alpha[row])
        won = alpha[row] if reward[i] > 0 else 0.0
        # A zero step adds only zeros, which leave every trace as it is (none is ever -0.0).
        if won != 0.0:
            if not folded:  # the forgetting left E as it was (only the scales moved): the cue at choice is the cue now
                cue_at(expectancy, expecting, identity_sum, row, pair, cue, 0)
            _learn_prospective(mediation, cue, scale_p[row], 0, row, objects[i], won, c, error)
            _learn_expectancy(expectancy, identity_sum, expecting, scale_p[row], row, pair, expression[i], won,
                              before, after)


@step
def _fold_retrospective(retrospective, scale_r, row, words):
    """A scale near underflow folded back into the row's retrospective traces."""
    for pair in range(row * words, (row + 1) * words):
        for o in range(retrospective.shape[1]):
            retrospective[pair, o] *= scale_r[row]
    scale_r[row] = 1.0


@step
def _fold_prospective(expectancy, mediation, expecting, identity_sum, scale_p, row, pair, words, cue):
    """The prospective scale near underflow folded back into E and M; the row's cue at choice is
    kept in ``cue`` first, in the folded units."""
    cue_at(expectancy, expecting, identity_sum, row, pair, cue, 0)
    for e in range(expectancy.shape[1]):
        cue[e, 0] *= scale_p[row]
    for e in range(expectancy.shape[1]):
        for p in range(row * words, (row + 1) * words):
            expectancy[p, e] *= scale_p[row]
        for o in range(mediation.shape[1]):
            mediation[e, o, row] *= scale_p[row]
    scale_p[row] = 1.0


@step
def _learn_retrospective(retrospective, scale, pair, given, reward, alpha):
    r = retrospective[pair, given] * scale
    retrospective[pair, given] = (r + alpha * (reward - r)) / scale


@step
def _learn_prospective(mediation, cue, scale, i, row, given, alpha, c, error):
    outcomes, objects = mediation.shape[0], mediation.shape[1]
    for e in range(outcomes):
        c[e] = cue[e, i] * scale
    power = c[0] * c[0]
    for e in range(1, outcomes):
        power += c[e] * c[e]
    step = alpha / (scale * max(power, 1e-12)) if power > 1e-12 else 0.0
    for o in range(objects):
        predicted = 0.0
        for e in range(outcomes):
            predicted += c[e] * mediation[e, o, row]
        error[o] = step * ((1.0 if o == given else 0.0) - predicted * scale)
    for e in range(outcomes):
        for o in range(objects):
            mediation[e, o, row] += c[e] * error[o]


@step
def _learn_expectancy(expectancy, identity_sum, expecting, scale, row, pair, shown, alpha, before, after):
    outcomes = expectancy.shape[1]
    unit = 1.0 / scale
    for e in range(outcomes):
        before[e] = expectancy[pair, e]
        target = unit if shown == e + 1 else 0.0
        after[e] = before[e] + alpha * (target - before[e])
        expectancy[pair, e] = after[e]
    was, old_strength = _strength(before)
    now, new_strength = _strength(after)
    for e in range(outcomes):
        identity_sum[e, row] += after[e] / new_strength - before[e] / old_strength
    expecting[row] += np.float64(now) - np.float64(was)


@step
def _strength(values):
    """Whether a word evokes any outcome, and what its identity E/|E| divides by (1 when none)."""
    total = values[0]
    for e in range(1, len(values)):
        total += values[e]
    return total > 0, total if total > 0 else 1.0
