"""Run the tasks of a sweep on an executor, recording the runs as they finish.

The executor is a :class:`~vegplan.bench.workers.WorkerPool` (long-lived local workers, each run
isolated in a worker that is replaced when the run kills it; the records written in batches), any
:class:`concurrent.futures.Executor` (a Dask ``Client(address).get_executor()``: each run forked
on its worker), or None to run in this process
(:func:`vegplan.bench.executors.sweep_executor` opens the one a sweep asks for).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import dataclasses
import logging
import os
import signal
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

from .run import Interrupted, RunRecord, RunTask, execute
from .store import ResultStore
from .workers import Job, Outcome, WorkerPool

__all__ = ["SweepResult", "run_sweep", "workers_die_with_parent", "STALL_MARGIN_S", "BATCH_S", "BATCH_RUNS"]

log = logging.getLogger(__name__)

STALL_MARGIN_S = 300.0
"""Seconds beyond a run's time limit that a sweep waits for the next result before it takes the
executor for lost (a worker, a cluster scheduler that stopped answering): the runs not recorded
are then lost (exit 1: run the command again), not waited for forever."""

BATCH_S = 0.5
"""Seconds a finished run may wait in memory before its batch is written to the store."""
BATCH_RUNS = 64
"""Finished runs that make a batch be written at once."""

_PR_SET_PDEATHSIG = 1
_guard_on = False
_forking_pid = 0


def _arm_parent_death_signal(parent: int) -> None:
    """In a forked child: be killed (SIGKILL) when the parent dies; exit at once if it already has."""
    if not _guard_on:
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # no prctl: nothing to arm
        return
    if os.getppid() != parent:  # the parent died between fork and prctl
        os._exit(1)


def _before_fork() -> None:
    global _forking_pid
    _forking_pid = os.getpid()


def _after_fork_in_child() -> None:
    _arm_parent_death_signal(_forking_pid)


_hooks_registered = False


@contextlib.contextmanager
def workers_die_with_parent() -> Iterator[None]:
    """While active, every process forked from this one (pool workers, their forked runs, and so
    on down) is killed when the process that forked it dies: ``kill -9`` of ``vegplan bench``
    leaves no worker running (Linux ``prctl(PR_SET_PDEATHSIG)``; elsewhere nothing changes).
    The children inherit the guard, so their own forks are armed too."""
    global _guard_on, _hooks_registered
    if not sys.platform.startswith("linux"):
        yield
        return
    if not _hooks_registered:
        os.register_at_fork(before=_before_fork, after_in_child=_after_fork_in_child)
        _hooks_registered = True
    was = _guard_on
    _guard_on = True
    try:
        yield
    finally:
        _guard_on = was


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    total : int
        Runs the sweep has.
    skipped : int
        Runs already in the store (not run again).
    executed : int
        Runs executed and recorded now.
    failed : int
        Of those, how many crashed or timed out.
    lost : int
        Runs whose worker was lost (a process pool broken, a cluster worker gone): not recorded,
        so that running the sweep again runs them.
    """

    total: int
    skipped: int
    executed: int
    failed: int
    lost: int


def run_sweep(tasks: Sequence[RunTask], store: ResultStore, executor: cf.Executor | WorkerPool | None = None,
              on_record: Callable[[RunRecord], None] | None = None,
              on_start: Callable[[int, int], None] | None = None,
              stall_timeout_s: float | None = None) -> SweepResult:
    """Execute the tasks whose keys the store lacks, adding each record as it comes.

    Parameters
    ----------
    tasks : sequence of RunTask
    store : ResultStore
    executor : WorkerPool or concurrent.futures.Executor, optional
        Where runs execute (None: one after the other in this process, each run forked).
    on_record : callable, optional
        Called with each record once it is stored (a progress bar; with a worker pool, as each
        batch is written).
    on_start : callable, optional
        Called once with (runs to execute, runs skipped) before the first run.
    stall_timeout_s : float, optional
        With an executor: when no run finishes for this long, the runs still out are cancelled
        and counted lost (a dead or silent worker or scheduler), instead of waited for forever.

    Raises
    ------
    KeyboardInterrupt
        On Ctrl-C, after cancelling the runs not started; what finished is stored.
    """
    done = store.finished()
    todo = [t for t in tasks if t.key.id not in done]
    if len({t.key.id for t in todo}) != len(todo):
        raise ValueError("the sweep has repeated run keys")
    skipped = len(tasks) - len(todo)
    if on_start is not None:
        on_start(len(todo), skipped)
    executed = failed = lost = 0

    def record(rec: RunRecord) -> None:
        nonlocal executed, failed
        if store.add(rec):
            executed += 1
            failed += rec.status in ("crashed", "timeout")
            if on_record is not None:
                on_record(rec)

    if isinstance(executor, WorkerPool):
        executed, failed = _run_pooled(todo, store, executor, on_record)
        return SweepResult(len(tasks), skipped, executed, failed, 0)
    if executor is None:
        for t in todo:
            try:
                record(execute(t))
            except Interrupted:
                raise KeyboardInterrupt from None
        return SweepResult(len(tasks), skipped, executed, failed, 0)
    futures = {executor.submit(execute, t): t for t in todo}
    pending = set(futures)
    try:
        while pending:
            finished, pending = cf.wait(pending, timeout=stall_timeout_s, return_when=cf.FIRST_COMPLETED)
            if not finished:
                log.error("no run finished for %.0f s: the %d runs still out are taken for lost with their workers; "
                          "run the sweep again to run them", stall_timeout_s, len(pending))
                for f in pending:
                    f.cancel()
                lost += len(pending)
                break
            for f in finished:
                try:
                    rec = f.result()
                except Interrupted:
                    raise KeyboardInterrupt from None
                except cf.CancelledError:
                    lost += 1
                    continue
                except Exception as e:  # noqa: BLE001 - a lost worker: the run is not recorded
                    lost += 1
                    log.error("run %s was lost with its worker (%s: %s); run the sweep again to run it",
                              futures[f].key.id, type(e).__name__, e)
                    continue
                record(rec)
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    return SweepResult(len(tasks), skipped, executed, failed, lost)


def _in_worker(task: RunTask, scenario: Any) -> RunRecord:
    """One run in a pool's worker: in the worker's own process (the worker is the isolation)."""
    try:
        return execute(dataclasses.replace(task, scenario=scenario, isolate=False))
    except Interrupted:
        raise KeyboardInterrupt from None


def _record_of(task: RunTask, out: Outcome) -> RunRecord:
    """The record of a run from how its job ended in the pool."""
    from .run import _failure

    if out.kind == "ok":
        rec: RunRecord = out.value
        return rec
    if out.kind == "interrupted":
        raise KeyboardInterrupt
    status = "timeout" if out.kind == "timeout" else "crashed"
    return dataclasses.replace(_failure(task, status, out.error, out.wall_s), pid=out.pid)


def _warm_here(todo: Sequence[RunTask]) -> None:
    """Warm up in this process what the runs need, so that every worker, and every worker that
    replaces a dead one, is forked with it."""
    from .run import _warm

    seen = set()
    for t in todo:
        k = (t.key.planner, t.key.simulator, t.key.mode, t.key.scenario)
        if k not in seen:
            seen.add(k)
            _warm(t)


def _run_pooled(todo: Sequence[RunTask], store: ResultStore, pool: WorkerPool,
                on_record: Callable[[RunRecord], None] | None) -> tuple[int, int]:
    """The runs on the pool's workers, written in batches; (executed, failed)."""
    _warm_here(todo)
    queue = iter(todo)
    batch: list[RunRecord] = []
    last = time.monotonic()
    executed = failed = 0

    def flush() -> None:
        nonlocal last, executed, failed
        last = time.monotonic()
        if not batch:
            return
        recs = list(batch)
        batch.clear()
        for rec, added in zip(recs, store.add_many(recs)):
            if added:
                executed += 1
                failed += rec.status in ("crashed", "timeout")
                if on_record is not None:
                    on_record(rec)

    def next_job() -> Job | None:
        t = next(queue, None)
        if t is None:
            return None
        bare = dataclasses.replace(t, scenario=None)  # type: ignore[arg-type]  # sent once per worker instead
        return Job(bare, t.time_limit_s, t.key.scenario, t.scenario)

    def done(job: Job, out: Outcome) -> None:
        batch.append(_record_of(job.payload, out))
        if len(batch) >= BATCH_RUNS or time.monotonic() - last >= BATCH_S:
            flush()

    def idle() -> None:
        if time.monotonic() - last >= BATCH_S:
            flush()

    try:
        pool.run(_in_worker, next_job, done, idle)
    finally:
        flush()  # what finished is kept, also on Ctrl-C
    return executed, failed
