"""Long-lived worker processes that run jobs one at a time, replaced when they die.

:class:`WorkerPool` is how a sweep (:func:`vegplan.bench.sweep.run_sweep`) and a campaign
(:func:`vegplan.bench.campaign.run_campaign`) run on this machine. A worker is forked once and then
runs job after job in its own interpreter, so that what it has built (compiled code, a scenario's
contact world, the registry) serves every later job; the parent sends each worker one job at a
time, so that a job that kills its worker is known:

- a worker that dies (a segfault, ``kill -9``, an exit) gives its job the outcome ``died``;
- a job past its wall-clock limit gets ``timeout``: its worker is killed;
- a worker whose resident memory passes the pool's limit gets ``memory``: it is killed;

and the worker is replaced by a fresh fork of the parent before the next job. Objects that many
jobs share (a scenario) are sent to each worker once, not with every job.

Ctrl-C is the parent's alone (workers ignore SIGINT): the parent ends its workers and raises
:class:`KeyboardInterrupt`; a job itself interrupted (its function raised ``KeyboardInterrupt``)
gives ``interrupted``.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import multiprocessing.connection as mpc
import gc
import os
import signal
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Hashable, Literal

__all__ = ["Job", "Outcome", "WorkerPool", "default_memory_limit_mb", "POLL_S"]

log = logging.getLogger(__name__)

POLL_S = 0.1
"""Seconds between two looks at the busy workers' memory and deadlines."""

OutcomeKind = Literal["ok", "raised", "interrupted", "timeout", "died", "memory"]


@dataclass(frozen=True)
class Job:
    """One job for a worker.

    Attributes
    ----------
    payload : object
        The job's argument (pickled to the worker).
    limit_s : float
        Wall-clock seconds before the worker is killed (``timeout``).
    shared_key : hashable, optional
        The name of an object many jobs share (a scenario's name); the worker gets ``shared``
        once and keeps it under this key.
    shared : object, optional
        That object: the job's function receives ``(payload, shared)``.
    """

    payload: Any
    limit_s: float
    shared_key: Hashable | None = None
    shared: Any = None


@dataclass(frozen=True)
class Outcome:
    """How a job ended.

    Attributes
    ----------
    kind : {"ok", "raised", "interrupted", "timeout", "died", "memory"}
        ``ok``: ``value`` is what the function returned; ``raised``: it raised (``error``);
        ``interrupted``: it raised KeyboardInterrupt; ``timeout``, ``died``, ``memory``: the worker
        was killed or died (``error`` says how) and was replaced.
    value : object
    error : str
    wall_s : float
        Seconds from sending the job to its end.
    pid : int
        The worker's process id.
    """

    kind: OutcomeKind
    value: Any = None
    error: str = ""
    wall_s: float = 0.0
    pid: int = 0


def default_memory_limit_mb(jobs: int) -> float:
    """Resident memory a worker may use by default (MB): 80 % of the machine's memory shared by
    ``jobs`` workers (at least 256 MB; infinite where the memory size is unknown)."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**20
    except (ValueError, OSError, AttributeError):
        return float("inf")
    return max(256.0, 0.8 * total / max(1, jobs))


def _rss_mb(pid: int) -> float:
    """The resident memory of a process (MB), 0 when unknown (not Linux, or gone)."""
    try:
        with open(f"/proc/{pid}/statm", "rb") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return 0.0


def _serve(conn: mpc.Connection, fn: Callable[[Any, Any], Any]) -> None:
    """A worker's loop: receive ``(payload, key, shared)``, answer ``(kind, value, error)``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it ends the workers
    kept: dict[Any, Any] = {}
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        payload, key, shared = msg
        if shared is not None:
            kept[key] = shared
        try:
            answer: tuple[str, Any, str] = ("ok", fn(payload, kept.get(key)), "")
        except KeyboardInterrupt:
            answer = ("interrupted", None, "")
        except BaseException as e:  # noqa: BLE001 - the job's error is its outcome
            tb = traceback.extract_tb(e.__traceback__)
            where = f" (at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
            answer = ("raised", None, f"{type(e).__name__}: {e}{where}")
        try:
            conn.send(answer)
        except Exception as e:  # noqa: BLE001 - an answer that does not pickle
            conn.send(("raised", None, f"the job's result cannot be sent back ({type(e).__name__}: {e})"))


def _context() -> Any:
    try:
        return mp.get_context("fork")  # a fork inherits the parent's compiled code and caches
    except ValueError:
        return mp.get_context("spawn")


class _Worker:
    def __init__(self, fn: Callable[[Any, Any], Any]) -> None:
        ctx = _context()
        self.conn, child = ctx.Pipe(duplex=True)
        self.process = ctx.Process(target=_serve, args=(child, fn), name="vegplan-worker", daemon=False)
        gc.freeze()  # the parent's objects out of the collector's reach: a fork's pages stay shared
        try:
            self.process.start()
        finally:
            gc.unfreeze()
        child.close()
        self.kept: set[Any] = set()
        self.job: Job | None = None
        self.tag: Any = None
        self.t0 = 0.0

    @property
    def pid(self) -> int:
        return int(self.process.pid or 0)

    def send(self, job: Job, tag: Any) -> None:
        shared = None
        if job.shared_key is not None and job.shared_key not in self.kept:
            shared = job.shared
            self.kept.add(job.shared_key)
        self.job, self.tag, self.t0 = job, tag, time.perf_counter()
        self.conn.send((job.payload, job.shared_key, shared))

    def kill(self) -> None:
        if self.conn.closed:
            return
        if self.process.is_alive():
            try:
                os.kill(self.pid, signal.SIGKILL)
            except OSError:
                pass
        self.process.join(5.0)
        self.conn.close()

    def stop(self) -> None:
        """Ask to leave, then kill if it does not within a second."""
        try:
            self.conn.send(None)
        except OSError:
            pass
        self.process.join(1.0)
        self.kill()

    def death(self) -> str:
        self.process.join(5.0)
        code = self.process.exitcode
        if code is not None and code < 0:
            sig = -code
            try:
                name = signal.Signals(sig).name
            except ValueError:
                name = "unknown"
            return f"the run's process died of signal {sig} ({name})"
        return f"the run's process exited with status {code} and no answer"


class WorkerPool:
    """``jobs`` long-lived worker processes (see the module notes).

    Parameters
    ----------
    jobs : int
        Worker processes (at least 1).
    memory_limit_mb : float, optional
        Resident memory (MB) past which a busy worker is killed and its job given ``memory``;
        default :func:`default_memory_limit_mb`.

    Examples
    --------
    >>> pool = WorkerPool(2)
    >>> jobs = [Job(n, limit_s=10.0) for n in range(4)]
    >>> got = {}
    >>> pool.run(lambda x, _: x * x, lambda: jobs.pop() if jobs else None,
    ...          lambda job, out: got.__setitem__(job.payload, out.value))
    >>> sorted(got.items())
    [(0, 0), (1, 1), (2, 4), (3, 9)]
    """

    def __init__(self, jobs: int = 1, *, memory_limit_mb: float | None = None) -> None:
        if jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {jobs}")
        self.jobs = int(jobs)
        self.memory_limit_mb = float(memory_limit_mb) if memory_limit_mb is not None \
            else default_memory_limit_mb(self.jobs)
        self.replaced = 0
        """Workers replaced after they died or were killed (over all :meth:`run` calls)."""

    def __repr__(self) -> str:
        return f"WorkerPool({self.jobs})"

    def run(self, fn: Callable[[Any, Any], Any], next_job: Callable[[], Job | None],
            done: Callable[[Job, Outcome], None], idle: Callable[[], None] | None = None) -> None:
        """Run jobs until ``next_job`` has none left and none is out.

        Parameters
        ----------
        fn : callable
            ``fn(payload, shared)`` in a worker (with the ``fork`` start method any callable; else
            a module-level function).
        next_job : callable
            The next job ready to run, or None when there is none now (it is asked again after
            each job's end, so that a job may become ready when another ends).
        done : callable
            Called in this process with each job and its :class:`Outcome`, in the order they end.
        idle : callable, optional
            Called about every :data:`POLL_S` seconds while the workers are busy (to write
            results in batches).

        Raises
        ------
        KeyboardInterrupt
            On Ctrl-C, after the workers are ended (the jobs out are not given to ``done``).
        """
        free: list[_Worker] = []
        busy: dict[Any, _Worker] = {}  # connection -> worker
        started: list[_Worker] = []
        try:
            while True:
                while len(busy) < self.jobs:
                    job = next_job()
                    if job is None:
                        break
                    if not free:
                        free.append(_Worker(fn))
                        started.append(free[-1])
                    w = free.pop()
                    w.send(job, None)
                    busy[w.conn] = w
                if not busy:
                    return
                ready = mpc.wait(list(busy), timeout=POLL_S)
                for conn in ready:
                    w = busy.pop(conn)
                    if self._finish(w, done):
                        free.append(w)
                self._watch(busy, free, done)
                if idle is not None:
                    idle()
        finally:  # every worker started ends here, also when ``done`` raised
            for w in started:
                if w.job is not None:
                    w.kill()  # a job still out: not waited for
                elif not w.conn.closed:
                    w.stop()

    def _finish(self, w: _Worker, done: Callable[[Job, Outcome], None]) -> bool:
        """A busy worker's connection is ready: its answer, or its death. True when it lives on."""
        job, wall = w.job, time.perf_counter() - w.t0
        assert job is not None
        w.job = None
        try:
            kind, value, error = w.conn.recv()
        except (EOFError, OSError):
            err = w.death()
            w.kill()
            self.replaced += 1
            done(job, Outcome("died", error=err, wall_s=wall, pid=w.pid))
            return False
        except Exception as e:  # noqa: BLE001 - an answer that does not unpickle here
            w.kill()
            self.replaced += 1
            done(job, Outcome("raised", error=f"unreadable answer from the run's process: {e}", wall_s=wall,
                              pid=w.pid))
            return False
        done(job, Outcome(kind, value, error, wall, w.pid))
        return True

    def _watch(self, busy: dict[Any, _Worker], free: list[_Worker], done: Callable[[Job, Outcome], None]) -> None:
        """Kill the busy workers past their job's deadline or the memory limit."""
        now = time.perf_counter()
        for conn, w in list(busy.items()):
            job = w.job
            assert job is not None
            wall = now - w.t0
            if wall > job.limit_s:
                out = Outcome("timeout", error=f"killed after the time limit of {job.limit_s:g} s (wall clock)",
                              wall_s=wall, pid=w.pid)
            else:
                rss = _rss_mb(w.pid)
                if rss <= self.memory_limit_mb:
                    continue
                out = Outcome("memory", error=f"killed at {rss:.0f} MB resident, over the memory limit of "
                                              f"{self.memory_limit_mb:.0f} MB per worker", wall_s=wall, pid=w.pid)
            del busy[conn]
            w.job = None
            w.kill()
            self.replaced += 1
            done(job, out)
