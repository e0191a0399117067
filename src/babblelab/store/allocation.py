"""Condition allocation and per-session seeds: pure functions of (study seed, index).

Balanced allocation uses permuted blocks: participants 0..B-1 form block 0, B..2B-1
block 1 and so on, with B = block_size × number of conditions; each block holds every
condition block_size times in a seeded order. Because the k-th participant's condition
is a function of (seed, k) alone, concurrent joins from several processes only need a
distinct k each, which the join transaction takes from a locked counter row.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

MAX_SEED = 2**63 - 1


def _hash_int(*parts: object) -> int:
    digest = hashlib.sha256("\x1f".join(str(p) for p in parts).encode()).digest()
    return int.from_bytes(digest[:8], "big") & MAX_SEED


def block_order(seed: int, block: int, conditions: Sequence[str], per_condition: int, lane: str = "main") -> list[str]:
    """The seeded order of one permuted block."""
    items = [c for c in conditions for _ in range(per_condition)]
    keyed = sorted(range(len(items)), key=lambda i: _hash_int("allocation", lane, seed, block, i))
    return [items[i] for i in keyed]


def condition_for(index: int, seed: int, conditions: Sequence[str], method: str = "balanced",
                  per_condition: int = 1, pilot: bool = False) -> str:
    """Condition of the ``index``-th participant (from 0) of a study.

    ``balanced``/``blocked``: permuted blocks (exactly balanced after every full block).
    ``seeded``: an independent seeded draw per participant (simple randomisation).
    Pilot participants use their own sequence so that piloting never unbalances the
    real allocation.
    """
    if not conditions:
        raise ValueError("a study needs at least one condition")
    lane = "pilot" if pilot else "main"
    if method == "seeded":
        return conditions[_hash_int("allocation-draw", lane, seed, index) % len(conditions)]
    size = per_condition * len(conditions)
    block, position = divmod(index, size)
    return block_order(seed, block, conditions, per_condition, lane)[position]


def session_seed(study_seed: int, allocation_index: int, session_index: int, pilot: bool) -> int:
    """The robot's seed for one session, reproducible from the study seed."""
    return _hash_int("session-seed", "pilot" if pilot else "main", study_seed, allocation_index, session_index)
