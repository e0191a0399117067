"""The simulator's record of a trial written row by row, for compiling (``babblelab.kernels``).

Once sessions have ended, a trial's values go to scattered columns of the record (and the
fill to the others): NumPy's fancy assignment costs about three times these loops. Values are cast as NumPy's assignment
casts them (the record's small integer types hold every value the engine gives).
"""

from __future__ import annotations

import numpy as np

from babblelab.kernels import kernel


@kernel
def write_row(table, t, rows, values, fill):
    """``table[t] = fill; table[t, rows] = values`` for a (trials, sessions) table."""
    for s in range(table.shape[1]):
        table[t, s] = fill
    for i in range(len(rows)):
        table[t, rows[i]] = values[i]


@kernel
def write_rows(table, t, rows, values):
    """``table[t, rows] = values`` for a (trials, sessions, needs) table."""
    for i in range(len(rows)):
        for j in range(values.shape[1]):
            table[t, rows[i], j] = values[i, j]


@kernel
def paid_off(words, rewards, width, paid):
    """``session.metrics.word_paid_off`` of a batch's record into ``paid``: per trial, whether the
    session's word had been followed by a positive outcome before. ``words`` is -1 where a session
    has ended (its reward 0 then, which pays nothing off), so word w is slot w + 1 of a session's
    ``width`` slots."""
    seen = np.zeros(words.shape[1] * width, dtype=np.bool_)
    for t in range(words.shape[0]):
        for s in range(words.shape[1]):
            slot = s * width + np.int64(words[t, s]) + 1
            paid[t, s] = seen[slot]
            seen[slot] = seen[slot] | (rewards[t, s] > 0)  # no branch: a reward is as good as random
