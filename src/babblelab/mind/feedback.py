"""DOT feedback module (paper §3.1).

Failure always shows the same sad expression. Success shows a positive expression: under
differential outcomes training (DOT) the one mapped to the satisfied need; under non-DOT one
of the positive expressions drawn uniformly from the seed, independently of the need.
"""

from __future__ import annotations

import numpy as np

from babblelab.mind import rng

SAD = "sad"
POSITIVE = ("happy_arms", "head_nod", "antenna_wag")
EXPRESSIONS = (SAD, *POSITIVE)  # index 0 is sad, 1.. are the positive ones


def dot_table(needs: tuple[str, ...], mapping: dict[str, str]) -> np.ndarray:
    """Expression index shown under DOT for each need index."""
    return np.asarray([EXPRESSIONS.index(mapping[need]) for need in needs], dtype=np.int64)


def expressions(reward: np.ndarray, need: np.ndarray, differential: bool, table: np.ndarray,
                streams: rng.Streams, rows: np.ndarray, iteration: np.ndarray) -> np.ndarray:
    """Expression index per row (0 = sad)."""
    if differential:
        positive = table[need]
    else:
        # Drawn from its own stream, so the draw never shifts any other random number.
        positive = 1 + streams.integers(len(POSITIVE), "feedback", rows, iteration)
    return np.where(reward > 0, positive, 0)
