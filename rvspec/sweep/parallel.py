"""Running independent tasks on a process pool of the standard library or on a Dask cluster.

`rvspec sweep` and `rvspec check --jobs` use it; neither schedules anything itself. With Dask
and no scheduler address a local cluster of worker processes is started for the call; with an
address the client connects to that cluster, whose workers must have rvspec installed and see
the same files (the scenario, specs and trace paths, and the output directory).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

EXECUTORS = ("process", "dask")


class ExecutorError(Exception):
    """The executor cannot be had: Dask missing, or its scheduler unreachable."""


def run_tasks(fn: Callable[[Any], Any], items: Sequence[Any], executor: str = "process",
              workers: int | None = None, scheduler: str | None = None
              ) -> Iterator[tuple[int, Any]]:
    """Yield ``(index, fn(items[index]))`` as the tasks complete. ``fn`` must be a module-level
    function and the items picklable; an exception in a task is raised here."""
    if not items:
        return
    if executor == "inline":  # in this process, one after the other: for tests and debugging
        for i, item in enumerate(items):
            yield i, fn(item)
    elif executor == "process":
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=min(workers or os.cpu_count() or 1,
                                                 len(items))) as pool:
            futures = {pool.submit(fn, item): i for i, item in enumerate(items)}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
    elif executor == "dask":
        yield from _run_dask(fn, items, workers, scheduler)
    else:
        raise ExecutorError(f"unknown executor {executor!r} (one of {', '.join(EXECUTORS)})")


def dask_client(workers: int | None, scheduler: str | None):
    """A Dask client and the local cluster it owns (None when connected to ``scheduler``)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ExecutorError("--executor dask needs Dask: pip install 'rvspec[dask]'") from None
    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError) as e:
            raise ExecutorError(f"--scheduler {scheduler}: cannot connect: {e}") from None
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, dashboard_address=None)
    return Client(cluster), cluster


def _run_dask(fn, items, workers, scheduler):
    from distributed import as_completed

    client, cluster = dask_client(workers, scheduler)
    try:
        # pure=False: a task is run each time it is asked for, never taken from a cache
        futures = client.map(fn, list(items), pure=False)
        index = {fut.key: i for i, fut in enumerate(futures)}
        for fut in as_completed(futures):
            yield index[fut.key], fut.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
