"""Running independent tasks on a process pool of the standard library or on a Dask cluster.

`rvspec sweep` and `rvspec check --jobs` use it; neither schedules anything itself. With Dask
and no scheduler address a local cluster of worker processes is started for the call; with an
address the client connects to that cluster, whose workers must have rvspec installed and see
the same files (the scenario, specs and trace paths, and the output directory).

Trust: a task is a pickled function and its arguments, and Dask runs whatever it is sent.
Connecting to a scheduler hands it, and every worker it schedules on, code that runs as the
worker's user with the worker's files; and anyone who can reach the scheduler can do the
same to those workers, and read or replace the results rvspec gets back. So connect only
to a cluster you (or people you trust with your account) run. Without TLS the link is plain
TCP: anyone on the network path can read and change tasks and results. ``TlsFiles`` (the
CLI's ``--tls-ca-file``, ``--tls-cert``, ``--tls-key``) makes the client require TLS and
authenticate with that certificate against that CA; without them distributed's own
configuration (``distributed.comm.tls.*``, ``distributed.comm.require-encryption``, in
``~/.config/dask/`` or ``DASK_DISTRIBUTED__COMM__...`` variables) applies, as it does for
any Dask client.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

EXECUTORS = ("process", "dask")


@dataclass(frozen=True)
class TlsFiles:
    """PEM files for a TLS connection to a Dask scheduler: the CA that signed the cluster's
    certificates, and this client's certificate and private key."""

    ca_file: str
    cert: str
    key: str

    def security(self):
        """distributed's Security for these files, encryption required."""
        from distributed.security import Security

        return Security(tls_ca_file=self.ca_file, tls_client_cert=self.cert,
                        tls_client_key=self.key, require_encryption=True)


class ExecutorError(Exception):
    """The executor cannot be had: Dask missing, or its scheduler unreachable."""


def run_tasks(fn: Callable[[Any], Any], items: Sequence[Any], executor: str = "process",
              workers: int | None = None, scheduler: str | None = None,
              tls: TlsFiles | None = None) -> Iterator[tuple[int, Any]]:
    """Yield ``(index, fn(items[index]))`` as the tasks complete. ``fn`` must be a module-level
    function and the items picklable; an exception in a task is raised here. ``tls``: the
    files to connect to ``scheduler`` with (see the module docstring)."""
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
        yield from _run_dask(fn, items, workers, scheduler, tls)
    else:
        raise ExecutorError(f"unknown executor {executor!r} (one of {', '.join(EXECUTORS)})")


def dask_client(workers: int | None, scheduler: str | None, tls: TlsFiles | None = None):
    """A Dask client and the local cluster it owns (None when connected to ``scheduler``)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ExecutorError("--executor dask needs Dask: pip install 'rvspec[dask]'") from None
    if tls is not None and not scheduler:
        raise ExecutorError("--tls-ca-file, --tls-cert and --tls-key are for connecting to "
                            "a --scheduler")
    if scheduler:
        try:
            security = tls.security() if tls is not None else None
        except (OSError, ValueError) as e:  # ssl reads the files here
            raise ExecutorError(f"--tls-cert/--tls-key/--tls-ca-file: {e}") from None
        try:
            return Client(scheduler, timeout="10s", security=security), None
        except (OSError, TimeoutError, ValueError, TypeError) as e:
            hint = ""
            if scheduler.startswith("tls://") and tls is None:
                hint = (" (a TLS scheduler needs --tls-ca-file, --tls-cert and --tls-key, or "
                        "distributed's comm.tls configuration)")
            elif tls is not None and not scheduler.startswith("tls://"):
                hint = " (with TLS files the address must be tls://HOST:PORT)"
            raise ExecutorError(f"--scheduler {scheduler}: cannot connect: "
                                f"{type(e).__name__}: {e}{hint}") from None
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, dashboard_address=None)
    return Client(cluster), cluster


def _run_dask(fn, items, workers, scheduler, tls=None):
    from distributed import as_completed

    client, cluster = dask_client(workers, scheduler, tls)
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
