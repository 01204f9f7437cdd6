"""The result store of a sweep: ``DIR/results.sqlite`` (stdlib :mod:`sqlite3`), one row per run.

Records are inserted and committed in small batches as their runs finish (a batch at least every
half second, :meth:`ResultStore.add_many`), so that a sweep killed midway keeps every run of the
batches committed (SQLite's journal makes each commit atomic); running the same sweep again asks
:meth:`ResultStore.finished` which keys are there and runs only the others. A key is never written
twice (the key is the primary key; a second insert is refused and logged).

Tables: ``runs`` (one row per :class:`~vegplan.bench.run.RunRecord`: the key's fields, the
metrics, ``details`` as JSON) and ``scenarios`` (each scenario's TOML, so that the store alone is
enough to redraw its pictures).
"""

from __future__ import annotations

import json
import logging
import math
import sqlite3
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

from .request import BenchError, RunKey
from .run import RunRecord

__all__ = ["ResultStore", "RESULTS_FILE"]

log = logging.getLogger(__name__)

RESULTS_FILE = "results.sqlite"

_KEY_COLS = ("scenario", "label", "planner", "options", "mode", "seed", "pair", "baseline", "simulator")
_VAL_COLS = (("status", "TEXT"), ("outcome", "TEXT"), ("success", "INTEGER"), ("time_s", "REAL"),
             ("expansions", "INTEGER"), ("length_m", "REAL"), ("cost", "REAL"), ("time_driven_s", "REAL"),
             ("replans", "INTEGER"), ("measurements", "INTEGER"), ("replan_median_s", "REAL"),
             ("replan_max_s", "REAL"), ("wall_s", "REAL"), ("error", "TEXT"), ("host", "TEXT"), ("pid", "INTEGER"),
             ("finished_at", "TEXT"), ("details", "TEXT"))
_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    scenario TEXT NOT NULL, label TEXT NOT NULL, planner TEXT NOT NULL, options TEXT NOT NULL,
    mode TEXT NOT NULL, seed INTEGER NOT NULL, pair INTEGER NOT NULL, baseline TEXT NOT NULL,
    simulator TEXT NOT NULL,
    {", ".join(f"{c} {t}" for c, t in _VAL_COLS)}
);
CREATE TABLE IF NOT EXISTS scenarios (name TEXT PRIMARY KEY, toml TEXT NOT NULL);
"""


def _row(record: RunRecord) -> list[Any]:
    k = record.key
    vals = [k.id] + [_sql(getattr(k, c)) for c in _KEY_COLS]
    for c, _ in _VAL_COLS:
        vals.append(_sql(json.dumps(record.details) if c == "details" else getattr(record, c)))
    return vals


def _sql(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None  # SQLite has no NaN: NULL
    if isinstance(v, bool):
        return int(v)
    return v


class ResultStore:
    """The runs of a sweep in ``folder/results.sqlite`` (the folder is created).

    Use as a context manager, or call :meth:`close`.

    Examples
    --------
    >>> import tempfile
    >>> with ResultStore(tempfile.mkdtemp()) as store:
    ...     len(store)
    0
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / RESULTS_FILE
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise BenchError(f"{self.folder}: exists and is not a folder (the result store's folder)") from None
        except OSError as e:
            raise BenchError(f"{self.folder}: cannot create the result store's folder ({e.strerror or e})") from None
        except ValueError as e:  # a NUL byte
            raise BenchError(f"{str(self.folder)!r}: not a usable folder name ({e})") from None
        if self.path.exists() and not self.path.is_file():
            raise BenchError(f"{self.path}: is not a file; the result store must be an SQLite file of that name")
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0)
        except sqlite3.Error as e:
            raise BenchError(f"{self.path}: cannot open the result store ({e})") from None
        try:
            self._check_foreign()  # before anything is written into the file
            self._db.execute("PRAGMA journal_mode=WAL")  # readers (a watching user) do not block the writer
            self._db.execute("PRAGMA synchronous=NORMAL")  # durable against a killed process; atomic commits
            self._db.executescript(_SCHEMA)
            self._db.commit()
        except BaseException as e:
            self._db.close()
            if isinstance(e, BenchError):
                raise
            if isinstance(e, sqlite3.Error):
                raise BenchError(f"{self.path}: not a usable result store ({e}); move it away or give "
                                 "another --out") from None
            raise

    def _check_foreign(self) -> None:
        """Refuse an SQLite file that holds other tables than a result store's, or ``runs`` and
        ``scenarios`` tables without the columns this store writes."""
        tables = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        foreign = sorted(t for t in tables - {"runs", "scenarios"} if not t.startswith("sqlite_"))
        if foreign:
            raise BenchError(f"{self.path}: not a vegplan result store (it holds the tables "
                             f"{', '.join(foreign[:5])}); move it away or give another --out")
        want = {"runs": {"key", *_KEY_COLS, *(c for c, _ in _VAL_COLS)}, "scenarios": {"name", "toml"}}
        for table, cols in want.items():
            if table not in tables:
                continue
            have = {r[1] for r in self._db.execute(f"PRAGMA table_info({table})")}
            missing = sorted(cols - have)
            if missing:
                raise BenchError(f"{self.path}: its table {table} is not a vegplan result store's (no columns "
                                 f"{', '.join(missing[:5])}{', ...' if len(missing) > 5 else ''}); move it away or "
                                 "give another --out")

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    def __len__(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def finished(self) -> set[str]:
        """The ids (:attr:`RunKey.id`) of every run recorded."""
        return {r[0] for r in self._db.execute("SELECT key FROM runs")}

    def add(self, record: RunRecord) -> bool:
        """Insert and commit one record; False (and a warning) when its key is already there."""
        return self.add_many([record])[0]

    def add_many(self, records: Sequence[RunRecord]) -> list[bool]:
        """Insert and commit records in one transaction (all or none of them are written); for each,
        False (and a warning) when its key is already there."""
        cols = ("key",) + _KEY_COLS + tuple(c for c, _ in _VAL_COLS)
        sql = f"INSERT INTO runs ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})"
        added = []
        try:
            with self._db:
                for record in records:
                    try:
                        self._db.execute(sql, _row(record))
                    except sqlite3.IntegrityError:  # this row only: the others of the batch go in
                        added.append(False)
                    else:
                        added.append(True)
        except sqlite3.Error as e:  # a full disk, a lock held past the timeout, the file removed
            raise BenchError(f"{self.path}: cannot record a run ({e}); the runs recorded so far are kept: run the "
                             "same command again to resume") from None
        for record, ok in zip(records, added):
            if not ok:
                log.warning("run %s is already recorded; not written again", record.key.id)
        return added

    def forget(self, statuses: Iterable[str]) -> int:
        """Delete the records with these statuses (to run them again); returns how many."""
        st = list(statuses)
        with self._db:
            cur = self._db.execute(f"DELETE FROM runs WHERE status IN ({', '.join('?' * len(st))})", st)
        return int(cur.rowcount)

    def put_scenario(self, name: str, toml: str) -> None:
        """Keep a scenario's TOML (replacing an older one of that name)."""
        with self._db:
            self._db.execute("INSERT OR REPLACE INTO scenarios (name, toml) VALUES (?, ?)", (name, toml))

    def records(self, keys: Iterable[str] | None = None) -> Iterator[RunRecord]:
        """The recorded runs (all, or those with these key ids), in key order."""
        cols = _KEY_COLS + tuple(c for c, _ in _VAL_COLS)
        rows = self._db.execute(f"SELECT key, {', '.join(cols)} FROM runs ORDER BY key")
        want = None if keys is None else set(keys)
        for row in rows:
            if want is not None and row[0] not in want:
                continue
            d = dict(zip(cols, row[1:]))
            key = RunKey(**{c: d.pop(c) for c in _KEY_COLS})
            d["details"] = json.loads(d["details"] or "{}")
            d["success"] = bool(d["success"])
            d["error"] = d["error"] or ""
            for c, t in _VAL_COLS:
                if t == "REAL" and d[c] is None:
                    d[c] = math.nan
                elif t == "INTEGER" and d[c] is None:
                    d[c] = 0
            yield RunRecord(key, **d)
