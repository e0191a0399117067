"""The mind's batch rules written row by row, for compiling (``babblelab.kernels``).

Each kernel does what its NumPy rule does, operation for operation and in the same order, so
the two give the same bits (tests/test_kernels.py): sums run left to right as ``rowwise``
adds columns, products keep their grouping, and nothing is fused or reassociated. What NumPy
computes with its own vector code (``exp``) stays in NumPy, between kernels.
"""

from __future__ import annotations

import numpy as np

from babblelab.kernels import kernel, step

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_TO_UNIT = 1.0 / float(1 << 53)


@step
def mix(z):
    z = z ^ (z >> np.uint64(30))
    z = z * _M1
    z = z ^ (z >> np.uint64(27))
    z = z * _M2
    return z ^ (z >> np.uint64(31))


@step
def uniform_at(keys, row, counter):
    """The uniform of ``Streams.uniform`` for one session (its purpose's ``keys``) at lane 0."""
    z = mix(mix(keys[row] + np.uint64(counter) * _GOLDEN))
    return np.float64(z >> np.uint64(11)) * _TO_UNIT


@kernel
def keyed_uniform(keys, rows, counter):
    """``Streams.uniform(purpose, rows, counter)`` at lane 0, with ``keys`` the purpose's keys."""
    out = np.empty(len(rows))
    for i in range(len(rows)):
        out[i] = uniform_at(keys, rows[i], counter[i])
    return out


@step
def draw(weights, u):
    """``rng.categorical`` for one row: how many running sums are at or below u·total."""
    total = weights[0]
    for j in range(1, len(weights)):
        total += weights[j]
    scaled = u * total
    running = weights[0]
    count = 1 if running <= scaled else 0
    for j in range(1, len(weights) - 1):
        running += weights[j]
        if running <= scaled:
            count += 1
    return count


@kernel
def categorical(weights, u):
    """``rng.categorical``: one index drawn from each row of ``weights``."""
    choice = np.empty(len(weights), dtype=np.int64)
    for i in range(len(weights)):
        choice[i] = draw(weights[i], u[i])
    return choice


@kernel
def categorical_with_chance(weights, keys, rows, counter):
    """``BatchCaregiver.draw``: the index drawn from each row with its session's uniform, and its
    probability (the weight over the row's total, summed left to right as ``row_sum`` does)."""
    choice, chance = np.empty(len(rows), dtype=np.int64), np.empty(len(rows))
    for i in range(len(rows)):
        choice[i] = draw(weights[i], uniform_at(keys, rows[i], counter[i]))
        total = weights[i, 0]
        for j in range(1, weights.shape[1]):
            total += weights[i, j]
        chance[i] = weights[i, choice[i]] / total
    return choice, chance


@kernel
def wait_for_need(levels, stimulus, decay, threshold, max_ticks):
    """``motivation.wait_for_need``: (ticks, levels then, motivation then)."""
    rows, needs = levels.shape
    ticks, after, m = np.empty(rows, dtype=np.int64), np.empty((rows, needs)), np.empty((rows, needs))
    wait_columns(levels, stimulus, decay, threshold, max_ticks, ticks, after, m)
    return ticks, after, m


@step
def wait_columns(levels, stimulus, decay, threshold, max_ticks, ticks, after, m):
    """``wait_for_need`` into ``ticks``, ``after`` and ``m``. Need by need over all rows, as NumPy
    goes: the inner loops run over rows, so they compile to vector instructions."""
    rows, needs = levels.shape
    fewest = np.full(rows, np.inf)
    for j in range(needs):
        for i in range(rows):
            target = 1.0 - threshold / (1.0 + stimulus[i, j])
            per_need = np.ceil(max((levels[i, j] - target) / decay[j] - 1e-9, 0.0))
            fewest[i] = min(fewest[i], per_need if target >= 0.0 else np.inf)
    for i in range(rows):
        ticks[i] = np.int64(min(fewest[i], np.float64(max_ticks)))
    strongest = np.full(rows, -np.inf)
    for j in range(needs):
        for i in range(rows):
            strongest[i] = max(strongest[i], _wait_at(levels, stimulus, decay, i, j, ticks[i], after, m))
    for i in range(rows):
        if strongest[i] < threshold and ticks[i] < max_ticks:  # rounding left m a hair below θ
            ticks[i] += 1
            for j in range(needs):
                _wait_at(levels, stimulus, decay, i, j, ticks[i], after, m)


@step
def _wait_at(levels, stimulus, decay, i, j, ticks, after, m):
    """Need ``j`` of row ``i`` after ``ticks`` ticks, written into ``after`` and ``m``; returns m."""
    level = max(0.0, levels[i, j] - np.float64(ticks) * decay[j])
    drive = 1.0 - level
    after[i, j] = level
    m[i, j] = drive + drive * stimulus[i, j]
    return m[i, j]


@step
def strongest_row(m, i):
    """Row ``i``'s first argmax and how many needs share its value."""
    best = 0
    for j in range(1, m.shape[1]):
        if m[i, j] > m[i, best]:
            best = j
    count = 0
    for j in range(m.shape[1]):
        if m[i, j] >= m[i, best]:
            count += 1
    return best, count


@step
def tie_pick(m, i, best, count, u):
    """``motivation.strongest_need``'s tie-break: the tied need of rank min(⌊u·count⌋, count − 1)."""
    pick = min(np.int64(u * count), count - 1)
    rank = -1
    for j in range(m.shape[1]):
        if m[i, j] >= m[i, best]:
            rank += 1
            if rank == pick:
                return j
    return best


@kernel
def strongest_need(m):
    """``motivation.strongest_need`` before tie-breaking: the first argmax, and whether it ties."""
    rows = m.shape[0]
    need = np.zeros(rows, dtype=np.int64)
    tied = np.zeros(rows, dtype=np.bool_)
    for i in range(rows):
        best, count = strongest_row(m, i)
        need[i], tied[i] = best, count > 1
    return need, tied


@step
def epsilon_greedy_row(q, r, h, epsilon, u, p):
    """The word drawn for session ``r``'s need ``h`` with uniform ``u``, and its probability
    (``p``: scratch of one entry per word)."""
    words = q.shape[2]
    best = q[r, h, 0]
    for w in range(1, words):
        best = max(best, q[r, h, w])
    tied = 0
    for w in range(words):
        if q[r, h, w] >= best:
            tied += 1
    floor = epsilon / words
    # A best word's share is 1/tied and any other's 0/tied = 0: one division gives both, exactly.
    share = 1.0 / tied
    for w in range(words):
        p[w] = floor + (1.0 - epsilon) * (share if q[r, h, w] >= best else 0.0)
    word = draw(p, u)
    return word, p[word]


@kernel
def epsilon_greedy_choice(q, rows, need, epsilon, u):
    """``words.choose`` for ε-greedy with uniform ties (ε = 0: greedy): the word drawn with the
    uniforms ``u`` and its probability. ``q`` is (sessions, needs, words)."""
    word = np.empty(len(rows), dtype=np.int64)
    chance = np.empty(len(rows))
    p = np.empty(q.shape[2])
    for i in range(len(rows)):
        chosen, probability = epsilon_greedy_row(q, rows[i], need[i], epsilon, u[i], p)
        word[i], chance[i] = chosen, probability
    return word, chance


@step
def update_row(q, pulls, wins, r, h, w, satisfied, alpha, success, failure):
    value = q[r, h, w]
    reward = success if satisfied else failure
    q[r, h, w] = value + alpha * (reward - value)
    pulls[r, h, w] += 1
    wins[r, h, w] += 1 if satisfied else 0


@kernel
def update_values(q, pulls, wins, rows, need, word, satisfied, alpha, success, failure):
    """``words.update``: Q ← Q + α(r − Q) and the counts, in place."""
    for i in range(len(rows)):
        update_row(q, pulls, wins, rows[i], need[i], word[i], satisfied[i], alpha, success, failure)


@kernel
def consume_one(levels, rows, need, amount):
    """``motivation.consume_one``: x ← min(1, x + amount) for each row's need, in place."""
    for i in range(len(rows)):
        consume_row(levels, rows[i], need[i], amount)


@step
def consume_row(levels, row, need, amount):
    levels[row, need] = min(1.0, levels[row, need] + amount)


@step
def expression_row(reward, need, table, keys, row, iteration, positives):
    """``feedback.expressions`` for one row: sad (0) on failure; on success the need's expression
    from ``table``, or (an empty table: non-DOT) one drawn from the feedback stream."""
    if reward <= 0:
        return 0
    if len(table):
        return table[need]
    return 1 + min(np.int64(np.floor(uniform_at(keys, row, iteration) * positives)), positives - 1)


@kernel
def first_distinct_words(keys, size, syllable_starts, syllables, reduplicated_below):
    """``phonology.vocabularies``: each session's first ``size`` distinct candidate words in lane
    order, as syllable-pair codes. ``keys`` are the sessions' "vocabulary" keys; candidate k
    is hash (key, k), cut into three 21-bit uniforms (first syllable, reduplicate or not, second).
    ``syllable_starts`` are the first uniforms of syllables 1, 2, …: the lookup table's steps."""
    codes = np.empty((len(keys), size), dtype=np.int64)
    mask = np.uint64((1 << 21) - 1)
    for s in range(len(keys)):
        found, lane = 0, 0
        while found < size:
            bits = mix(mix(keys[s] + np.uint64(lane) * _GOLDEN))
            first = _syllable_at(syllable_starts, np.int64(bits & mask))
            second = _syllable_at(syllable_starts, np.int64((bits >> np.uint64(42)) & mask))
            if np.int64((bits >> np.uint64(21)) & mask) < reduplicated_below:
                second = first
            code = first * syllables + second
            fresh = True
            for k in range(found):
                if codes[s, k] == code:
                    fresh = False
            if fresh:
                codes[s, found] = code
                found += 1
            lane += 1
    return codes


@step
def _syllable_at(starts, uniform):
    """The syllable a 21-bit uniform draws: how many syllables after the first start at or below
    it (the same as the 4 MB table, which a random lookup reads from beyond the cache)."""
    syllable = 0
    for k in range(len(starts)):
        syllable += 1 if starts[k] <= uniform else 0
    return syllable
