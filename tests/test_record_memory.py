"""The record memory of big batches is kept and lent again, never while a table of its result lives."""

from __future__ import annotations

import gc

import numpy as np

from babblelab.caregivers import load_caregiver
from babblelab.simulate.batch import RecordMemory, run_batch
from babblelab.study import default_study

BIG = RecordMemory.SMALLEST


def address(array: np.ndarray) -> int:
    return array.__array_interface__["data"][0]


def test_a_block_is_lent_again_only_once_nothing_of_its_result_is_alive():
    memory = RecordMemory(keep=2)
    first = memory.take(BIG)
    table = first[64:128].view(np.int64)  # a table carved from the block, as a record's are
    start = address(first)
    del first
    second = memory.take(BIG)
    assert address(second) != start  # the table still holds the first block
    del table
    gc.collect()
    third = memory.take(BIG)
    assert address(third) == start
    assert address(memory.take(BIG)) not in (start, address(second))  # both kept blocks lent: a fresh one
    del second, third


def test_a_kept_block_of_another_size_makes_room_and_small_records_are_not_kept():
    memory = RecordMemory(keep=1)
    old = memory.take(BIG)
    del old
    bigger = memory.take(2 * BIG)
    assert len(bigger) == 2 * BIG and bigger.flags.writeable
    small = memory.take(1000)
    assert len(small) == 1000 and small.base is None  # plain NumPy memory


def test_a_batch_on_lent_memory_records_what_a_batch_on_fresh_memory_records(monkeypatch):
    from babblelab.simulate import batch

    study = default_study().with_overrides(end={"rule": "max_iterations", "max_iterations": 30, "min_iterations": 1})
    sessions = np.arange(3000)  # a record over RecordMemory.SMALLEST
    monkeypatch.setattr(batch, "_RECORD_MEMORY", RecordMemory(keep=1))
    other = run_batch(study, "dot", load_caregiver("atp"), 4, sessions)
    used = address(other.trials["reward"])
    del other
    gc.collect()
    lent = run_batch(study, "nondot", load_caregiver("atp"), 5, sessions)
    assert address(lent.trials["reward"]) == used  # on the other batch's memory, its values still there
    monkeypatch.setattr(batch, "_RECORD_MEMORY", RecordMemory(keep=0))
    fresh = run_batch(study, "nondot", load_caregiver("atp"), 5, sessions)
    assert lent.trials.keys() == fresh.trials.keys()
    for name in fresh.trials:
        assert lent.trials[name].tobytes() == fresh.trials[name].tobytes(), name
    assert lent.levels.tobytes() == fresh.levels.tobytes() and lent.motivation.tobytes() == fresh.motivation.tobytes()
