"""The simulator's record of a trial written row by row, for compiling (``babblelab.kernels``).

Once sessions have ended, a trial's values go to scattered columns of the record (and the
fill to the others): NumPy's fancy assignment costs about three times these loops. Values are cast as NumPy's assignment
casts them (the record's small integer types hold every value the engine gives).
"""

from __future__ import annotations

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
