"""Run the tasks of a sweep on an executor, recording each run as it finishes.

The executor is any :class:`concurrent.futures.Executor`: a process pool (the command's default),
a Dask ``Client(address).get_executor()`` (``--cluster``), or None to run in this process. This
package never imports Dask: the command builds the executor.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
from dataclasses import dataclass
from typing import Callable, Sequence

from .run import Interrupted, RunRecord, RunTask, execute
from .store import ResultStore

__all__ = ["SweepResult", "run_sweep"]

log = logging.getLogger(__name__)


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


def run_sweep(tasks: Sequence[RunTask], store: ResultStore, executor: cf.Executor | None = None,
              on_record: Callable[[RunRecord], None] | None = None,
              on_start: Callable[[int, int], None] | None = None) -> SweepResult:
    """Execute the tasks whose keys the store lacks, adding each record as it comes.

    Parameters
    ----------
    tasks : sequence of RunTask
    store : ResultStore
    executor : concurrent.futures.Executor, optional
        Where runs execute (None: one after the other in this process).
    on_record : callable, optional
        Called with each record once it is stored (a progress bar).
    on_start : callable, optional
        Called once with (runs to execute, runs skipped) before the first run.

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

    if executor is None:
        for t in todo:
            try:
                record(execute(t))
            except Interrupted:
                raise KeyboardInterrupt from None
        return SweepResult(len(tasks), skipped, executed, failed, 0)
    futures = {executor.submit(execute, t): t for t in todo}
    try:
        for f in cf.as_completed(futures):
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
