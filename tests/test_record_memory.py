"""The memory of big batches (the record, the robot's state, the atp caregiver's traces) is kept and
lent again, never while a table carved from it lives, and a lent block starts as fresh memory would."""

from __future__ import annotations

import gc
import mmap
import os

import numpy as np
import pytest

from babblelab import memory
from babblelab.caregivers import builtin, load_caregiver
from babblelab.memory import BlockPool
from babblelab.session import engine
from babblelab.session.engine import Robot
from babblelab.simulate.batch import run_batch
from babblelab.study import default_study

BIG = BlockPool.SMALLEST


def address(array: np.ndarray) -> int:
    return array.__array_interface__["data"][0]


def test_a_block_is_lent_again_only_once_nothing_of_its_result_is_alive():
    memory = BlockPool(keep=2)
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
    memory = BlockPool(keep=1)
    old = memory.take(BIG)
    del old
    bigger = memory.take(2 * BIG)
    assert len(bigger) == 2 * BIG and bigger.flags.writeable
    small = memory.take(1000)
    assert len(small) == 1000 and small.base is None  # plain NumPy memory


def test_a_batch_on_lent_memory_records_what_a_batch_on_fresh_memory_records(monkeypatch):
    from babblelab.simulate import batch

    study = default_study().with_overrides(end={"rule": "max_iterations", "max_iterations": 30, "min_iterations": 1})
    sessions = np.arange(3000)  # a record over BlockPool.SMALLEST
    monkeypatch.setattr(batch, "_RECORD_MEMORY", BlockPool(keep=1))
    other = run_batch(study, "dot", load_caregiver("atp"), 4, sessions)
    used = address(other.trials["reward"])
    del other
    gc.collect()
    lent = run_batch(study, "nondot", load_caregiver("atp"), 5, sessions)
    assert address(lent.trials["reward"]) == used  # on the other batch's memory, its values still there
    monkeypatch.setattr(batch, "_RECORD_MEMORY", BlockPool(keep=0))
    fresh = run_batch(study, "nondot", load_caregiver("atp"), 5, sessions)
    assert lent.trials.keys() == fresh.trials.keys()
    for name in fresh.trials:
        assert lent.trials[name].tobytes() == fresh.trials[name].tobytes(), name
    assert lent.levels.tobytes() == fresh.levels.tobytes() and lent.motivation.tobytes() == fresh.motivation.tobytes()


def test_big_blocks_start_on_a_2_mb_boundary_and_lent_zeroed_tables_are_zero_again():
    pool = BlockPool(keep=1)
    layout = {"counts": ((BIG // 8,), np.dtype(np.int64)), "flags": ((3, 5), np.dtype(np.int8))}
    first = memory.zeroed_tables(pool, layout)
    assert address(first["counts"]) % memory.HUGE_PAGE == 0
    assert address(first["flags"]) % 64 == 0  # each table on its own cache lines
    first["counts"][:], first["flags"][:] = 7, -1
    start = address(first["counts"])
    del first
    gc.collect()
    again = memory.zeroed_tables(pool, layout)
    assert address(again["counts"]) == start
    assert not again["counts"].any() and not again["flags"].any()
    small = memory.zeroed_tables(pool, {"few": ((10,), np.dtype(np.float64))})
    assert small["few"].base is None and not small["few"].any()


def _state(robot: Robot, caregiver) -> list[np.ndarray]:
    return [robot.levels, robot.clock, robot.values.q, robot.values.pulls, robot.values.wins, robot.iteration,
            robot.reward_sums, robot.fulfilled, robot.end_reason, robot.pending_need, robot.pending_word,
            caregiver.retrospective, caregiver.expectancy, caregiver.mediation, caregiver.scale_r, caregiver.scale_p,
            caregiver.identity_sum, caregiver.expecting]


def test_a_robot_and_caregiver_on_lent_state_memory_start_as_on_numpy_s_own(monkeypatch):
    study = default_study()
    sessions = np.arange(20000)  # the robot's state and the caregiver's traces each over BlockPool.SMALLEST

    def ready(seed):
        robot, caregiver = Robot(study, "dot", seed, sessions), load_caregiver("atp")
        caregiver.reset(study, seed, robot.sessions, robot.vocabulary)
        return robot, caregiver

    monkeypatch.setattr(engine, "_STATE_MEMORY", BlockPool(keep=1))
    monkeypatch.setattr(builtin, "_TRACE_MEMORY", BlockPool(keep=1))
    used = ready(4)
    starts = [address(table) for table in _state(*used)]
    for table in _state(*used):
        table[...] = 3  # what a finished batch leaves behind
    del used, table
    gc.collect()
    lent = ready(5)
    assert [address(table) for table in _state(*lent)] == starts
    for pool in (engine._STATE_MEMORY, builtin._TRACE_MEMORY):
        monkeypatch.setattr(pool, "SMALLEST", 1 << 62)  # every table NumPy's own
    plain = ready(5)
    assert address(plain[0].values.q) not in starts
    for on_lent, on_numpy in zip(_state(*lent), _state(*plain)):
        assert on_lent.dtype == on_numpy.dtype and on_lent.tobytes() == on_numpy.tobytes()


def _advised_for_huge_pages(array: np.ndarray) -> bool:
    """Whether the mapping holding ``array`` is advised for 2 MB pages (VmFlags "hg" in smaps)."""
    start, inside = address(array), False
    with open("/proc/self/smaps") as smaps:
        for line in smaps:
            head = line.split()[0]
            if "-" in head and not head.endswith(":"):
                low, high = (int(part, 16) for part in head.split("-"))
                inside = low <= start < high
            elif inside and head == "VmFlags:":
                return "hg" in line.split()[1:]
    raise AssertionError("no mapping holds the array")


@pytest.mark.skipif(not hasattr(mmap, "MADV_HUGEPAGE") or not os.path.exists("/proc/self/smaps"),
                    reason="needs Linux's smaps and MADV_HUGEPAGE")
def test_kept_blocks_ask_for_2_mb_pages_and_a_block_touched_once_does_not():
    pool = BlockPool(keep=1)
    kept, once = pool.take(BIG), pool.take(BIG)  # the one kept block is in use: the second is not kept
    assert _advised_for_huge_pages(kept)
    assert not _advised_for_huge_pages(once)
