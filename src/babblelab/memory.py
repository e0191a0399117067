"""Memory for a big batch's tables: one block each for the robot's state, the caregiver's and the
record, in 2 MB pages, kept when a batch ends and lent to the next batch of the same size.

The engine walks every table of a batch session by session, each trial. In 4 KB pages the
tables of 10,000 sessions span thousands of pages, one address translation each, and on a
virtual machine every missed translation walks two sets of page tables. Private anonymous
memory advised for transparent huge pages holds the same tables in a few 2 MB pages (where the
system's setting is "never" the advice is ignored: plain pages, the same values). Freed, the
memory of a big table went back to the kernel and was faulted in again by a later batch, so
blocks are kept and reused instead.
"""

from __future__ import annotations

import mmap
import threading
import weakref
from collections.abc import Mapping

import numpy as np

HUGE_PAGE = 1 << 21
Layout = Mapping[str, tuple[tuple[int, ...], np.dtype]]


class BlockPool:
    """Blocks of memory kept for the next batch. A block is lent again only once no table carved
    from it is alive (its base array is gone); at most ``keep`` blocks are kept, and a block of
    another size makes room when all are kept (that size is the one in use now)."""

    SMALLEST = 1 << 22  # below 4 MB malloc keeps freed memory anyway

    def __init__(self, keep: int = 2):
        self.keep = keep
        self._blocks: list[tuple[mmap.mmap, weakref.ref]] = []
        self._lock = threading.Lock()  # batches may run in threads (a Dask worker's)

    def take(self, nbytes: int) -> np.ndarray:
        """``nbytes`` of memory as a uint8 array, unfilled, starting on a 2 MB boundary when big."""
        if nbytes < self.SMALLEST:
            return np.empty(nbytes, dtype=np.uint8)
        with self._lock:
            free = [k for k, (_, user) in enumerate(self._blocks) if user() is None]
            same = [k for k in free if len(self._blocks[k][0]) == _mapped_size(nbytes)]
            if same:
                return self._lend(same[0], self._blocks[same[0]][0], nbytes)
            if len(self._blocks) < self.keep:
                self._blocks.append((anonymous(_mapped_size(nbytes), huge_pages=True), weakref.ref(_NOBODY)))
                return self._lend(len(self._blocks) - 1, self._blocks[-1][0], nbytes)
            if free:
                self._blocks[free[0]][0].close()
                return self._lend(free[0], anonymous(_mapped_size(nbytes), huge_pages=True), nbytes)
        # Every kept block is in use (a caller keeps many results): this one is touched once, so it
        # is not worth 2 MB pages (their first touch cost up to 5 times as much system time here).
        return _aligned(np.frombuffer(anonymous(_mapped_size(nbytes), huge_pages=False), dtype=np.uint8), nbytes)

    def _lend(self, k: int, block: mmap.mmap, nbytes: int) -> np.ndarray:
        whole = np.frombuffer(block, dtype=np.uint8)  # every table carved from it keeps it as its base
        self._blocks[k] = (block, weakref.ref(whole))
        return _aligned(whole, nbytes)


def _mapped_size(nbytes: int) -> int:
    """A block's mapping: room to start on a 2 MB boundary wherever the kernel places it."""
    return nbytes + HUGE_PAGE


def _aligned(whole: np.ndarray, nbytes: int) -> np.ndarray:
    start = -whole.__array_interface__["data"][0] % HUGE_PAGE
    return whole[start:start + nbytes]


def anonymous(nbytes: int, huge_pages: bool) -> mmap.mmap:
    """Private anonymous memory (mmap's default, shared memory, costs several times as much
    system time to touch first), advised for 2 MB pages if ``huge_pages``. Where the kernel has
    free 2 MB pages their first touch is cheaper than 4 KB pages' (40 MB: ~7 against ~16 ms of
    system time); where it must compact memory to find them, it is dearer (~70 against ~12 ms)."""
    block = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    if huge_pages and hasattr(mmap, "MADV_HUGEPAGE"):
        try:
            block.madvise(mmap.MADV_HUGEPAGE)
        except OSError:  # a kernel built without transparent huge pages: plain pages
            pass
    return block


_NOBODY = np.empty(0)  # a weak reference to it stays alive: a block just made is not free before it is lent


def carve(block: np.ndarray, layout: Layout) -> dict[str, np.ndarray]:
    """The tables of ``layout`` (name -> (shape, dtype)) as views of ``block``, each on its own cache lines."""
    tables, start = {}, 0
    for name, (shape, dtype) in layout.items():
        size = int(np.prod(shape)) * np.dtype(dtype).itemsize
        tables[name] = block[start:start + size].view(dtype).reshape(shape)
        start += _lines(size)
    return tables


def size_of(layout: Layout) -> int:
    return sum(_lines(int(np.prod(shape)) * np.dtype(dtype).itemsize) for shape, dtype in layout.values())


def _lines(size: int) -> int:
    return -(-size // 64) * 64


def zeroed_tables(pool: BlockPool, layout: Layout) -> dict[str, np.ndarray]:
    """The tables of ``layout``, all zero: carved from one of ``pool``'s blocks when they are big
    together, else NumPy's own zeroed arrays (a live session's batch of one)."""
    nbytes = size_of(layout)
    if nbytes < pool.SMALLEST:
        return {name: np.zeros(shape, dtype) for name, (shape, dtype) in layout.items()}
    block = pool.take(nbytes)
    block[:] = 0  # a lent block holds its last batch's values
    return carve(block, layout)
