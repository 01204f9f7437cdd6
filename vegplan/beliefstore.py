"""A belief file shared by missions that run at the same time (several robots on one site).

:class:`SharedBeliefFile` remembers the file as a mission loaded it (the *base*). At the end, it
takes an exclusive lock (``fcntl.flock`` on a sidecar ``.NAME.lock`` beside the file), reads the
file as it is now (another mission may have saved in between), and writes it back with this
mission's evidence added to it: for each type, ``new = current + (mine - base)``, in the
quantities that updates add up in:

- a Normal-Inverse-Gamma belief (:mod:`vegplan.conjugate`) in its natural parameters ``kappa``,
  ``kappa * mu``, ``alpha`` and ``2 beta + kappa mu^2``: a conjugate measurement adds ``1``,
  ``y``, ``1/2`` and ``y^2`` to them, so that two missions' measurements merged give exactly the
  belief of one mission that made them all (the explore learner's other updates, upper bounds and
  ``conflict < 1``, are merged in the same quantities: close to that, not exact);
- a Gaussian belief (the seed paper's) in its precision ``1 / std^2`` and ``mean / std^2``;
- the counts ``observations`` and ``missions`` by their increase (a count this mission does not
  keep, such as the ``missions`` of an ``explore`` file written back by a ``paper`` mission, is
  not lowered).

A type this mission did not change is kept as the file has it now, and so is every type, field
and section of the file this mission does not know. A mission whose belief kind differs from the
file's (a ``paper`` mission on an ``explore`` file) adds its evidence to the file's kind: its
measurements, as many as it counted at their precision-weighted mean, update the file's NIG
(:meth:`vegplan.conjugate.NIG.updated`), which is kept. The result is brought within the limits
the loader checks (:meth:`vegplan.beliefs.BeliefDB.within_file_limits`) and written atomically
while the lock is held; the lock file is removed on the way out (a waiter that locked the removed
file sees it and locks the new one). A writer killed with ``kill -9`` loses only its own
unwritten learning: the lock goes with the process, the file is the last complete one.

Examples
--------
>>> import os, tempfile
>>> from vegplan.beliefs import Belief, BeliefDB
>>> path = os.path.join(tempfile.mkdtemp(), "site.json")
>>> BeliefDB({"tree": Belief(250.0, 6.0)}).save(path)
>>> a, b = SharedBeliefFile.open(path), SharedBeliefFile.open(path)  # two robots load it
>>> a.save(a.loaded.updated("tree", 254.0))
>>> b.save(b.loaded.updated("tree", 254.0))  # b does not replace a's observation: it adds its own
>>> BeliefDB.load(path)["tree"].observations
2
"""

from __future__ import annotations

import errno
import json
import logging
import math
import os
import stat
import time
from pathlib import Path
from typing import Any, Mapping

from ._io import atomic_write, read_json_input
from .beliefs import _SITE_VERSION, MAX_COUNT, Belief, BeliefDB
from .conjugate import NIG
from .errors import BeliefFileError, OutputFileError

__all__ = ["SharedBeliefFile", "merge_belief_files", "LOCK_TIMEOUT_S"]

log = logging.getLogger(__name__)

LOCK_TIMEOUT_S = 60.0
"""Longest wait for another mission's save of the same file (s) before giving up with an error."""

_COUNTS = ("observations", "missions")
_NIG_KEYS = ("kappa", "alpha", "beta")


class SharedBeliefFile:
    """A belief file as one mission loaded it, to be saved back with a lock and a merge.

    Attributes
    ----------
    path : pathlib.Path
        The file.
    loaded : BeliefDB or None
        Its beliefs when it was opened, or None when it did not exist yet.
    """

    def __init__(self, path: str | os.PathLike[str], base: dict[str, Any] | None, loaded: BeliefDB | None) -> None:
        self.path = Path(path)
        self._base = base
        self.loaded = loaded

    @classmethod
    def open(cls, path: str | os.PathLike[str]) -> "SharedBeliefFile":
        """Read ``path`` if it exists (through :meth:`BeliefDB.load`'s checks) and remember it.

        Raises
        ------
        BeliefFileError
            As :meth:`BeliefDB.load` (the file exists but is not a usable belief file).
        """
        p = Path(path)
        if not os.path.exists(p):
            return cls(p, None, None)
        doc = _read(p)
        return cls(p, doc, BeliefDB.from_json(doc, str(p)))

    def save(self, beliefs: BeliefDB, start: Mapping[str, Belief] | None = None) -> None:
        """Write ``beliefs`` (this mission's result) merged into the file as it is now.

        Parameters
        ----------
        beliefs : BeliefDB
            What this mission learnt, from :attr:`loaded` (or from its priors).
        start : mapping of str to Belief, optional
            What the mission started from for the types the file did not have (the scenario's
            priors): the base of their merge, should another mission have added them meanwhile.

        Raises
        ------
        OutputFileError
            The lock or the file cannot be written, or another mission held the lock longer
            than :data:`LOCK_TIMEOUT_S`.
        BeliefFileError
            The file was changed meanwhile into one that is no belief file (it is left as is).
        """
        base = _base_doc(self._base, start)
        mine = beliefs.within_file_limits().to_json()
        with _Lock(self.path):
            # a file changed meanwhile into one that is no belief file is refused, not merged over
            current = _read(self.path) if os.path.exists(self.path) else None
            merged = merge_belief_files(base, mine, current)
            merged["types"] = {name: _within_limits(e) for name, e in merged["types"].items()}
            db = BeliefDB.from_json(merged, str(self.path)).within_file_limits()
            out = dict(merged)
            out["types"] = {**merged["types"], **_entries(db, merged["types"])}
            data = json.dumps(out, indent=2, sort_keys=True).encode() + b"\n"
            atomic_write(self.path, lambda fh: fh.write(data))
        self._base = out
        self.loaded = db


def _within_limits(entry: Any) -> Any:
    """A merged entry brought inside the loader's limits, as saving brings a mission's beliefs
    (a merged NIG's predictive std may exceed them); an entry that is no belief is left as is,
    for the loader to name."""
    try:
        nig = _nig(entry)
        b = Belief(float(entry["mean"]), float(entry["std"]), int(entry.get("observations", 0)), nig,
                   int(entry.get("missions", 0)))
    except (KeyError, TypeError, ValueError, OverflowError, AttributeError):
        return entry
    (_, written), = BeliefDB({"t": b}).within_file_limits().to_json()["types"].items()
    return {**entry, **written}


def _entries(db: BeliefDB, raw: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``db`` as ``to_json`` writes them, each with the unknown keys of ``raw`` kept."""
    out = {}
    written = db.to_json()["types"]
    for name, entry in written.items():
        out[name] = {**{k: v for k, v in raw.get(name, {}).items() if k not in _KNOWN}, **entry}
    return out


_KNOWN = frozenset({"mean", "std", *_COUNTS, *_NIG_KEYS})


def _read(path: Path) -> dict[str, Any]:
    """The file's JSON, refused (one line naming it) when it is no belief file."""
    doc = read_json_input(path, "belief file", error=BeliefFileError)
    BeliefDB.from_json(doc, str(path))
    return doc


def _base_doc(base: dict[str, Any] | None, start: Mapping[str, Belief] | None) -> dict[str, Any]:
    """The file as loaded, with the types it lacked at what the mission started from."""
    doc = dict(base) if base is not None else {}
    types = dict(doc.get("types") or {})
    if start:
        for name, entry in BeliefDB(start).within_file_limits().to_json()["types"].items():
            types.setdefault(name, entry)
    doc["types"] = types
    return doc


def merge_belief_files(base: Mapping[str, Any], mine: Mapping[str, Any], current: Mapping[str, Any] | None
                       ) -> dict[str, Any]:
    """The belief file (as JSON data) of ``current`` with the change from ``base`` to ``mine``
    added (see the module notes): ``new = current + (mine - base)`` per type.

    Parameters
    ----------
    base, mine : mapping
        The file as this mission loaded it and this mission's result (``BeliefDB.to_json``).
    current : mapping or None
        The file as it is now (None: there is none).

    Returns
    -------
    dict
        The merged file: ``mine``'s format and version; the sections of ``current`` this merge
        does not know, or ``mine``'s where this mission changed them.
    """
    cur = dict(current) if current is not None else {}
    out: dict[str, Any] = dict(cur)
    for key, value in mine.items():
        if key == "types":
            continue
        if key in ("format", "version") or value != base.get(key) or key not in cur:
            out[key] = value
    base_t, mine_t, cur_t = (dict(d.get("types") or {}) for d in (base, mine, cur))
    types = dict(cur_t)
    for name, e_mine in mine_t.items():
        e_base = base_t.get(name)
        e_cur = cur_t.get(name)
        if e_cur is None:
            types[name] = e_mine
        elif e_base is None:
            types[name] = _first_learnt(name, e_mine, e_cur)
        elif e_cur == e_base and _counts_grew(e_base, e_mine):  # nobody else changed it: this mission's, to the digit
            types[name] = {**{k: v for k, v in e_cur.items() if k not in _KNOWN}, **e_mine}
        elif e_mine != e_base:
            types[name] = _merged_entry(name, e_base, e_mine, e_cur)
    out["types"] = types
    if "site" in out:  # another mission's site section, kept: the file is of the version that holds it
        out["version"] = max(int(out.get("version", _SITE_VERSION)), _SITE_VERSION)
    return out


def _counts_grew(base: Mapping[str, Any], mine: Mapping[str, Any]) -> bool:
    """Whether every count of ``mine`` is at least ``base``'s (as a mission's result always is)."""
    try:
        return all(int(mine.get(k, 0)) >= int(base.get(k, 0)) for k in _COUNTS)
    except (TypeError, ValueError, OverflowError):
        return False


def _first_learnt(name: str, mine: dict[str, Any], cur: dict[str, Any]) -> dict[str, Any]:
    """A type two missions added at once without a known base: the one with more evidence."""
    if mine == cur:
        return cur
    log.warning("belief type %r was added by two missions at once from unknown priors: kept the one with more "
                "observations", name)
    return mine if mine.get("observations", 0) > cur.get("observations", 0) else cur


def _merged_entry(name: str, base: dict[str, Any], mine: dict[str, Any], cur: dict[str, Any]) -> dict[str, Any]:
    out = dict(cur)
    for key, value in mine.items():  # a field this merge does not know: mine's, where mine changed it
        if key not in _KNOWN and value != base.get(key):
            out[key] = value
    for key in _COUNTS:
        gain = max(0, int(mine.get(key, 0)) - int(base.get(key, 0)))
        total = min(int(cur.get(key, 0)) + gain, MAX_COUNT)
        if total or key in cur:
            out[key] = total
    gained = max(0, int(mine.get("observations", 0)) - int(base.get("observations", 0)))
    state = _merged_state(_nig(base), _nig(mine), _nig(cur), base, mine, cur, gained)
    if state is None:
        log.warning("belief type %r: the merged belief is not a valid one; this mission's is written", name)
        state = _nig(mine) or (float(mine["mean"]), float(mine["std"]))
    for key in _NIG_KEYS:
        out.pop(key, None)
    if isinstance(state, NIG):
        out.update(mean=state.mu, std=state.predictive_std, kappa=state.kappa, alpha=state.alpha, beta=state.beta)
    else:
        out.update(mean=state[0], std=state[1])
    return out


def _nig(e: Mapping[str, Any]) -> NIG | None:
    if all(k in e for k in _NIG_KEYS):
        return NIG(float(e["mean"]), float(e["kappa"]), float(e["alpha"]), float(e["beta"]))
    return None


def _natural(n: NIG) -> tuple[float, float, float, float]:
    """``(kappa, kappa mu, alpha, 2 beta + kappa mu^2)``: what conjugate measurements add to."""
    return n.kappa, n.kappa * n.mu, n.alpha, 2.0 * n.beta + n.kappa * n.mu * n.mu


def _from_natural(k: float, s1: float, a: float, s2: float) -> NIG | None:
    try:
        if not k > 0:
            return None
        mu = s1 / k
        return NIG(mu, k, a, 0.5 * (s2 - s1 * mu))
    except (ValueError, ZeroDivisionError, OverflowError):
        return None


def _precision(mean: float, std: float) -> tuple[float, float]:
    """``(1 / std^2, mean / std^2)``; infinite for a certain belief (a std whose square is 0)."""
    sq = std * std
    if not sq > 0:
        return math.inf, math.inf
    p = 1.0 / sq
    return p, p * mean


def _gaussian_gain(base: Mapping[str, Any], mine: Mapping[str, Any]) -> tuple[float, float] | None:
    """``(precision gained, its precision-weighted mean)`` from ``base`` to ``mine``, or None."""
    pb, hb = _precision(float(base["mean"]), float(base["std"]))
    pm, hm = _precision(float(mine["mean"]), float(mine["std"]))
    if math.isinf(pm):
        return math.inf, float(mine["mean"])
    dp = pm - pb
    if not dp > 0 or not math.isfinite(dp):
        return None
    return dp, (hm - hb) / dp


def _merged_state(nb: NIG | None, nm: NIG | None, nc: NIG | None, base: Mapping[str, Any], mine: Mapping[str, Any],
                  cur: Mapping[str, Any], gained: int) -> NIG | tuple[float, float] | None:
    """The merged belief: a NIG, or a Gaussian ``(mean, std)``; None when it is not a valid one."""
    if nb is not None and nm is not None and nc is not None:  # NIG all along: natural parameters add
        return _from_natural(*(c + m - b for b, m, c in zip(_natural(nb), _natural(nm), _natural(nc))))
    if nm is not None:  # mine became a NIG (an explore mission on a Gaussian file), or the file lost its NIG
        other = _gaussian_gain(base, cur) if cur != base else None
        if other is None:
            return nm
        n_other = max(1, int(cur.get("observations", 0)) - int(base.get("observations", 0)))
        return nm.updated(min(max(other[1], 0.0), 254.0), float(n_other)) if math.isfinite(other[1]) else nm
    gain = _gaussian_gain(base, mine)
    if nc is not None:  # a Gaussian mission (paper) on a NIG file: its evidence into the file's NIG
        if gain is None or gained == 0:
            return nc
        y = gain[1]
        return nc.updated(min(max(y, 0.0), 254.0), float(gained)) if math.isfinite(y) else nc
    if gain is None:
        return float(cur["mean"]), float(cur["std"])
    dp, y = gain
    pc, hc = _precision(float(cur["mean"]), float(cur["std"]))
    if math.isinf(dp):
        return float(mine["mean"]), 0.0
    if math.isinf(pc):
        return float(cur["mean"]), 0.0
    p, h = pc + dp, hc + dp * y
    if not (p > 0 and math.isfinite(p) and math.isfinite(h)):
        return None
    return min(max(h / p, 0.0), 254.0), 1.0 / math.sqrt(p)


class _Lock:
    """An exclusive ``flock`` on ``.NAME.lock`` beside the (resolved) file ``path``."""

    def __init__(self, path: Path) -> None:
        real = Path(os.path.realpath(path))
        self.shown = str(path)
        self.lock_path = real.parent / f".{real.name}.lock"
        self.fd = -1

    def __enter__(self) -> "_Lock":
        import fcntl

        deadline = time.monotonic() + LOCK_TIMEOUT_S
        while True:
            flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0)
            try:  # never through a symbolic link: a planted one could make vegplan create any file
                fd = os.open(self.lock_path, flags | os.O_NONBLOCK, 0o666)
            except OSError as e:
                raise OutputFileError(e.errno, f"cannot create its lock file {self.lock_path} "
                                      f"({e.strerror or e})", self.shown) from None
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                os.close(fd)
                raise OutputFileError(errno.EEXIST, f"its lock file {self.lock_path} is not a regular file",
                                      self.shown)
            try:
                while True:
                    try:
                        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                        break
                    except BlockingIOError:
                        if time.monotonic() > deadline:
                            raise OutputFileError(errno.EWOULDBLOCK, f"another mission has held its lock "
                                                  f"{self.lock_path} for more than {LOCK_TIMEOUT_S:g} s",
                                                  self.shown) from None
                        time.sleep(0.005)
                if _same_file(fd, self.lock_path):  # not a lock file its last holder removed meanwhile
                    self.fd = fd
                    return self
            except BaseException:
                os.close(fd)
                raise
            os.close(fd)

    def __exit__(self, *exc: object) -> None:
        try:
            os.unlink(self.lock_path)  # while held: a waiter on it sees it gone and locks a new one
        except OSError:
            pass
        os.close(self.fd)  # releases the lock
        self.fd = -1


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)
