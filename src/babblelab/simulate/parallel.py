"""Where batch work runs: in this process, on local worker processes, or on a Dask cluster.

One implementation for ``babblelab simulate`` and ``babblelab power``. The caller gives a
picklable function ``work(shared, item)`` and its items; results come back in completion order,
so the caller places each one by what it carries (a session id, a study index). The simulator's
randomness is counter-based per session, so a result never depends on where its item ran.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator, Sequence

from babblelab.errors import UserError

DASK_CONNECT_TIMEOUT = "20s"  # long enough for a scheduler across a network, short enough to wait for

THIS_PROCESS, LOCAL_PROCESSES, DASK = "this process", "local processes", "dask"


def default_workers() -> int:
    """Every core this process may use (a container or taskset may allow fewer than the machine has)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def workers_option(value: int | None) -> int:
    """The ``--workers`` flag: absent means every core; fewer than one is an error."""
    if value is None:
        return default_workers()
    if value < 1:
        raise UserError("--workers must be at least 1")
    return value


class Workers:
    """A place to run work: ``with Workers(4) as pool: for r in pool.map(f, shared, items): …``.

    ``dask_address`` (a scheduler address, or a cluster object) wins over ``processes``.
    ``preload`` names the modules a local worker imports once, before it takes any work.
    After ``map`` starts, ``backend`` and ``workers`` say where the work went."""

    def __init__(self, processes: int = 1, dask_address=None, preload: Sequence[str] = (),
                 connect_timeout: str = DASK_CONNECT_TIMEOUT):
        self.processes, self.dask_address, self.preload = processes, dask_address, list(preload)
        self.connect_timeout = connect_timeout
        self.client = None
        self.backend, self.workers = THIS_PROCESS, 1

    def __enter__(self) -> Workers:
        if self.dask_address is not None:
            self.client = _connect(self.dask_address, self.connect_timeout)
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None

    @property
    def capacity(self) -> int:
        """How many items can run at once: for planning how finely to cut the work."""
        if self.client is not None:
            return max(1, sum(w.get("nthreads", 1) for w in _dask_workers(self.client).values()))
        return max(1, self.processes)

    def map(self, work: Callable, shared, items: Iterable) -> Iterator:
        """``work(shared, item)`` for every item, yielded in completion order."""
        items = list(items)
        if self.client is not None:
            self.backend, self.workers = DASK, len(_dask_workers(self.client))
            return _on_dask(self.client, work, shared, items)
        if self.processes <= 1 or len(items) <= 1:
            self.backend, self.workers = THIS_PROCESS, 1
            return (work(shared, item) for item in items)
        self.backend, self.workers = LOCAL_PROCESSES, min(self.processes, len(items))
        return _on_processes(work, shared, items, self.workers, self.preload)


def _on_processes(work, shared, items, workers: int, preload: list[str]) -> Iterator:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # forkserver, not fork: safe when the parent has threads (a progress bar, a Dask client);
    # the server preloads the given modules so each worker starts without re-importing SciPy.
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(preload)
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = [pool.submit(work, shared, item) for item in items]
        try:
            for future in as_completed(futures):
                yield future.result()
        except BaseException:
            for future in futures:
                future.cancel()
            raise


def _connect(address, timeout: str):
    from dask.distributed import Client

    try:
        return Client(address, timeout=timeout) if isinstance(address, str) else Client(address)
    except (OSError, TimeoutError, ValueError) as error:
        raise UserError(f"--dask {address}: cannot connect to the Dask scheduler: {error}") from None


def _dask_workers(client) -> dict:
    return client.scheduler_info().get("workers", {})


def _on_dask(client, work, shared, items) -> Iterator:
    from dask.distributed import as_completed

    shared_future = client.scatter(shared, broadcast=True)  # sent to each worker once, not with every item
    futures = [client.submit(work, shared_future, item, pure=False) for item in items]
    for future in as_completed(futures):
        yield future.result()
