"""Where a sweep's runs execute: local worker processes, or a Dask cluster.

:func:`sweep_executor` opens the executor a sweep asks for and closes it whatever happens; it is
the only place of :mod:`vegplan.bench` that imports Dask (``distributed``, the ``cluster``
extra), and only when a cluster address is given.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import os
import threading
from typing import Any, Iterator

from .request import BenchError
from .workers import WorkerPool

__all__ = ["connect_cluster", "local_jobs", "sweep_executor"]

log = logging.getLogger(__name__)


def connect_cluster(address: str, timeout_s: float) -> Any:
    """A Dask client of the scheduler at ``address``, connected within ``timeout_s`` seconds
    (plus 5) whatever the peer does.

    Dask's own ``timeout`` bounds the connection, not the handshake, so a server that accepts
    and never answers (or an HTTP server, whose reply Dask reads as a message length) would block
    or exhaust memory. The connection runs in a daemon thread, given up on at the deadline.

    Raises
    ------
    BenchError
        When Dask distributed is not installed, or no Dask scheduler answers in time.
    """
    try:
        from distributed import Client
    except ImportError:
        raise BenchError("--cluster needs Dask distributed: pip install 'vegplan[cluster]'") from None
    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["client"] = Client(address, timeout=timeout_s)  # type: ignore[no-untyped-call]
        except BaseException as e:  # noqa: BLE001 - whatever a foreign peer makes Dask raise (MemoryError, ...)
            box["error"] = e

    thread = threading.Thread(target=connect, name="vegplan-cluster-connect", daemon=True)
    thread.start()
    thread.join(timeout_s + 5.0)
    if thread.is_alive():
        raise BenchError(f"--cluster {address}: cannot reach the scheduler: nothing answered as a Dask scheduler "
                         f"within {timeout_s + 5.0:g} s (a server that accepts connections but does not speak Dask)")
    if "error" in box:
        e = box["error"]
        if isinstance(e, (KeyboardInterrupt, SystemExit)):
            raise e
        raise BenchError(f"--cluster {address}: cannot reach the scheduler ({type(e).__name__}: "
                         f"{' '.join(str(e).split())[:160]})") from None
    return box["client"]


def local_jobs(requested: int, runs: int) -> int:
    """``requested`` worker processes capped at the runs to execute and the CPUs this process
    may use (at least 1)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    jobs = max(1, min(requested, runs, cpus))
    if jobs < requested:
        log.info("--jobs %d capped at %d (%d runs to execute, %d CPUs)", requested, jobs, runs, cpus)
    return jobs


def _close(executor: cf.Executor | WorkerPool | None, client: Any, address: str | None, timeout_s: float) -> None:
    if isinstance(executor, cf.Executor):  # Dask's takes no cancel_futures (the sweep cancelled what it left)
        executor.shutdown(wait=False)  # waiting would wait on a scheduler that stopped answering
    if client is not None:
        try:
            client.close(timeout=timeout_s)
        except Exception as e:  # noqa: BLE001 - a scheduler gone or silent: the results are stored
            log.warning("--cluster %s: closing the client: %s: %s", address, type(e).__name__, e)


@contextlib.contextmanager
def sweep_executor(runs: int, *, jobs: int = 1, cluster: str | None = None, cluster_timeout_s: float = 10.0,
                   memory_limit_mb: float | None = None) -> Iterator[tuple[cf.Executor | WorkerPool, str]]:
    """The executor of a sweep with ``runs`` runs to execute, and its description.

    Parameters
    ----------
    runs : int
        Runs the sweep will execute (a process pool has no more workers than that).
    jobs : int
        Local worker processes asked for, capped by :func:`local_jobs`: a
        :class:`~vegplan.bench.workers.WorkerPool` of that many long-lived workers.
    cluster : str, optional
        A Dask scheduler's address (``tcp://host:port``): the runs execute on its workers and
        ``jobs`` is unused.
    cluster_timeout_s : float
        Seconds to connect to the scheduler, and to close the client.
    memory_limit_mb : float, optional
        Resident memory a local worker may use (MB) before it is killed and its run recorded as
        crashed; default :func:`~vegplan.bench.workers.default_memory_limit_mb`.

    Yields
    ------
    (WorkerPool or concurrent.futures.Executor, str)
        The executor and its description (``processes x 4``, ``dask tcp://...``). On the way
        out a Dask client is closed (a pool's workers end with each of its runs).
    """
    executor: cf.Executor | WorkerPool
    client: Any = None
    if cluster:
        client = connect_cluster(cluster, cluster_timeout_s)
        executor, name = client.get_executor(pure=False), f"dask {cluster}"
    else:
        n = local_jobs(jobs, runs)
        executor, name = WorkerPool(n, memory_limit_mb=memory_limit_mb), f"processes x {n}"
    try:
        yield executor, name
    finally:
        _close(executor, client, cluster, cluster_timeout_s)
