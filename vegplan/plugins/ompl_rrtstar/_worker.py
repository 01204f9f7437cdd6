"""Worker processes of the OMPL plugin: one long-lived zygote per planner, one child per solve.

OMPL's ``RNG.setSeed`` takes effect only before any other OMPL randomness in a process, so a
reproducible solve needs a process whose OMPL random state is untouched. Forking one from the
planner's own process is costly (a fork of a large process, ``import ompl``, the FCL world of
lethal polygons rebuilt); here a small *zygote* is forked once per planner instead. It imports
``ompl`` and the compiled kernels (touching no OMPL random numbers), keeps the FCL collision
worlds of the lethal polygon sets it has seen (a few, least recently used first out), and forks a
fresh child per solve, which seeds OMPL first thing, solves and sends its result back. The child
is forked ahead of its request (right after the previous answer), so a replan does not wait for
the fork; when the lethal polygons changed, that child builds the new world itself and the zygote
builds its own copy after answering, for the solves to come.

The field's time multipliers travel through an anonymous shared memory mapping made before the
zygote is forked (inherited by the zygote and each child), so no per-solve pickling of the grid:
before a solve the planner copies into it the cells changed since the previous solve on the same
field (read with a :class:`~vegplan.costs.ChangeCursor`), or the whole grid for another field or
after many changes. A field larger than the mapping starts a new zygote with a larger one.

Lifetime: the zygote exits when its planner is garbage collected (``weakref.finalize``, also run
at interpreter exit), when the planner's process dies (it checks its parent every second, and
sees the pipe close), or on ``stop``. A solve child dies with the zygote (``PR_SET_PDEATHSIG`` on
Linux, and its termination condition polls its parent). SIGINT is ignored in both: the planner's
process decides. A child that dies (signal, crash) makes the zygote answer with an error, which
:meth:`Zygote.solve` raises as :class:`WorkerDied`; a zygote that dies or does not answer in time
is killed and raised about, and the next solve starts a new one.

Costs and caveats: the zygote is forked from the planner's process at its first solve, so it
shares (copy-on-write) that process's memory as it was then; pages the planner's process later
frees or rewrites stay with the zygote until it ends (close the planner to release them). If that
process used OMPL's random numbers itself before the first solve, seeds are not honoured (as with
any fork of it). ``benchmarks/bench_ompl.py --overhead-only`` measures the time per solve outside
OMPL's ``solve()`` and the start of the zygote.

Only Unix (``os.fork``); the planner falls back to a spawned process per solve elsewhere.
"""

from __future__ import annotations

import gc
import hashlib
import logging
import mmap
import multiprocessing as mp
import os
import pickle
import select
import signal
import struct
import threading
import time
import weakref
from collections import OrderedDict
from typing import Any, Sequence

import numpy as np

__all__ = ["Zygote", "WorkerDied", "WorkerTimeout", "world_digest", "fork_available"]

log = logging.getLogger(__name__)

_WORLD_CACHE = 4
"""Collision worlds a zygote keeps (a tree flipping between lethal and not reuses its world)."""
_HEADER = struct.Struct("<Q")
_PARENT_CHECK_S = 1.0
_LIVE: "weakref.WeakSet[Zygote]" = weakref.WeakSet()


class WorkerDied(RuntimeError):
    """An OMPL worker process (zygote or solve child) died before answering."""


class WorkerTimeout(RuntimeError):
    """The OMPL zygote did not answer within its deadline (it has been killed)."""


def fork_available() -> bool:
    """True where the zygote design works (``os.fork`` and the ``fork`` start method)."""
    return hasattr(os, "fork") and "fork" in mp.get_all_start_methods()


def world_digest(polygons: Sequence[np.ndarray]) -> str:
    """A digest of a polygon set (vertices in m, in order): the collision-world cache key."""
    h = hashlib.blake2b(digest_size=16)
    for p in polygons:
        a = np.ascontiguousarray(p, dtype=float)
        h.update(struct.pack("<q", a.shape[0]))
        h.update(a.tobytes())
    return h.hexdigest()


class Zygote:
    """The planner-side handle of one zygote process.

    Parameters
    ----------
    nbytes : int
        Size of the shared multiplier mapping (bytes); fields up to ``nbytes / 8`` cells fit.
    """

    def __init__(self, nbytes: int) -> None:
        if not fork_available():
            raise RuntimeError("the OMPL zygote needs os.fork")
        self.capacity = max(int(nbytes), 8)
        self._buf = mmap.mmap(-1, self.capacity)  # MAP_SHARED | MAP_ANONYMOUS: shared with the fork
        ctx = mp.get_context("fork")
        self._conn, theirs = ctx.Pipe(duplex=True)
        self._proc = ctx.Process(target=_zygote_entry, args=(theirs, self._buf, os.getpid(), self),
                                 name="vegplan-ompl-zygote", daemon=True)
        self._proc.start()
        theirs.close()
        self.pid: int = self._proc.pid  # type: ignore[assignment]
        self._req = 0
        self._lock = threading.Lock()
        self._synced: tuple[Any, int, tuple[int, int]] | None = None  # (weakref to field, version, shape)
        self._cursor: Any = None  # the synced field's ChangeCursor
        self._world_key: tuple[Any, bytes] | None = None  # (polygons tuple, lethal mask) sent last
        self._world_digest: str | None = None
        self.closed = False
        _LIVE.add(self)

    # -- state the zygote reads --------------------------------------------------------------
    def sync_multipliers(self, field: Any) -> str:
        """Bring the shared mapping up to ``field.multipliers``.

        Returns ``"none"`` (this very field at this version is there already), ``"cells"`` (only
        the cells changed since, read with the field's :class:`~vegplan.costs.ChangeCursor`) or
        ``"full"`` (another field, or many changes: the whole grid copied).
        """
        m = field.multipliers
        if m.nbytes > self.capacity:
            raise ValueError(f"field of {m.nbytes} bytes exceeds the zygote's {self.capacity}")
        view = np.ndarray(m.shape, dtype=np.float64, buffer=self._buf)  # type: ignore[call-overload]
        s = self._synced
        same = s is not None and s[0]() is field and s[2] == m.shape
        if same and s is not None and s[1] == field.version:
            return "none"
        cur = self._cursor if same else None
        if cur is not None and s is not None and cur.version == s[1] and cur.pending() <= m.size // 8:
            rows, cols = cur.read()
            view[rows, cols] = m[rows, cols]
            self._synced = (s[0], field.version, m.shape)
            return "cells"
        if self._cursor is not None:
            self._cursor.close()
        make_cursor = getattr(field, "change_cursor", None)
        self._cursor = make_cursor() if callable(make_cursor) else None
        np.copyto(view, m)
        self._synced = (weakref.ref(field), field.version, m.shape)
        return "full"

    def shared_multipliers(self, shape: tuple[int, int]) -> np.ndarray:
        """A read-only view of the shared mapping as a ``shape`` grid (what the zygote reads)."""
        v = np.ndarray(shape, dtype=np.float64, buffer=self._buf)  # type: ignore[call-overload]
        v.setflags(write=False)
        return v

    def world_spec(self, field: Any, use_world: bool) -> Any:
        """What to tell the zygote about the collision world for ``field``: ``None`` (none), a
        digest it holds, or ``(digest, polygons)`` to build and cache."""
        polys, costs = (field.polygons, field.polygon_costs) if use_world else (None, None)
        if polys is None or costs is None:
            return None
        from vegplan.costs import LETHAL

        mask = np.asarray(costs) >= LETHAL
        key = (polys, mask.tobytes())
        if self._world_key is not None and self._world_key[0] is polys and self._world_key[1] == key[1]:
            return self._world_digest
        lethal = [np.asarray(p, dtype=float) for p, k in zip(polys, mask) if k]
        self._world_key = key
        self._world_digest = world_digest(lethal) if lethal else None
        return None if not lethal else (self._world_digest, lethal)

    # -- solving -----------------------------------------------------------------------------
    def solve(self, problem: dict[str, Any], world: Any, timeout_s: float) -> dict[str, Any]:
        """Solve ``problem`` in a fresh child of the zygote; returns the solver's result dict.

        Raises
        ------
        WorkerDied
            The child or the zygote died before answering.
        WorkerTimeout
            No answer within ``timeout_s`` seconds (the zygote is killed).
        """
        with self._lock:
            if self.closed:
                raise WorkerDied("ompl_rrtstar: the OMPL zygote is shut down")
            self._req += 1
            req = self._req
            ok = False
            try:
                try:
                    self._conn.send({"op": "solve", "id": req, "problem": problem, "world": world})
                except (BrokenPipeError, ConnectionResetError, EOFError):
                    raise WorkerDied(self._died_message()) from None
                out = self._wait(req, timeout_s)
                ok = True
                return out
            finally:
                if not ok:  # a failed, timed-out or interrupted request: never reuse this zygote
                    self.close(kill=True)

    def _wait(self, req: int, timeout_s: float) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise WorkerTimeout(f"ompl_rrtstar: the OMPL worker did not answer within {timeout_s:.0f} s")
            try:
                ready = self._conn.poll(min(left, 0.5))
                msg = self._conn.recv() if ready else None
            except (EOFError, ConnectionResetError, OSError):
                raise WorkerDied(self._died_message()) from None
            if msg is None:
                if not self._proc.is_alive():
                    raise WorkerDied(self._died_message())
                continue
            rid, kind, payload, info = msg
            if rid != req:
                continue  # an answer to an abandoned request (never happens: those close the zygote)
            if kind == "died":  # the zygote survives it, but is closed all the same (see solve)
                raise WorkerDied(f"ompl_rrtstar: the OMPL solve process died ({payload})")
            if kind == "error":
                raise RuntimeError(f"ompl_rrtstar: the OMPL worker failed: {payload}")
            out = pickle.loads(payload)
            out.update(info)
            return out

    def _died_message(self) -> str:
        self._proc.join(timeout=1.0)
        code = self._proc.exitcode
        how = "still running" if code is None else (f"signal {-code}" if code < 0 else f"exit code {code}")
        return f"ompl_rrtstar: the OMPL zygote process died ({how})"

    # -- shutdown ----------------------------------------------------------------------------
    def close(self, kill: bool = False) -> None:
        """Stop the zygote (and any solve child) and release the mapping; idempotent."""
        if self.closed:
            return
        self.closed = True
        _LIVE.discard(self)
        if self._cursor is not None:
            self._cursor.close()
            self._cursor = None
        if not kill:
            try:
                self._conn.send({"op": "stop"})
            except (OSError, EOFError, ValueError):
                pass
        try:
            self._conn.close()
        except OSError:
            pass
        proc = self._proc
        if kill and proc.is_alive():
            proc.kill()
        proc.join(timeout=2.0)
        if proc.is_alive():
            proc.kill()
            proc.join()
        try:
            self._buf.close()
        except (BufferError, ValueError):
            pass  # a view is still alive somewhere; the mapping goes with it

    def _forget_in_fork(self) -> None:
        """In a freshly forked zygote: drop another zygote's parent-side handles, so that this
        process does not keep that one's pipe open or its mapping alive."""
        try:
            self._conn.close()
        except OSError:
            pass
        try:
            self._buf.close()
        except (BufferError, ValueError):
            pass
        self.closed = True


# ---------------------------------------------------------------------------------------------
# the zygote process


def _zygote_entry(conn: Any, buf: mmap.mmap, parent_pid: int, me: Zygote) -> None:
    """The zygote process: logs (never prints) what ends it abnormally; the planner then raises
    :class:`WorkerDied` with the exit code."""
    try:
        _zygote_main(conn, buf, parent_pid, me)
    except BaseException:
        log.exception("ompl_rrtstar: the OMPL zygote failed")
        raise SystemExit(70) from None


def _zygote_main(conn: Any, buf: mmap.mmap, parent_pid: int, me: Zygote) -> None:
    _zygote_prepare(me)
    from vegplan.plugins.ompl_rrtstar import _solve

    server = _ZygoteServer(conn, buf, parent_pid, _solve)
    try:
        server.spare = server.fork()  # the first solve's child, forked ahead
        while True:
            msg = server.next_request()
            if msg is None or not server.serve(msg):
                return
    finally:
        server.close()


def _zygote_prepare(me: Zygote) -> None:
    """In a new zygote: forget the other zygotes the fork copied, and import and compile what the
    solves need, so that no child pays for it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the planner's process decides about ^C
    for other in list(_LIVE):
        if other is not me:
            other._forget_in_fork()
    me._conn.close()
    _LIVE.clear()

    from vegplan.plugins.ompl_rrtstar import _solve
    from vegplan.plugins.ompl_rrtstar.kernels import warm_up

    warm_up()
    _solve.quiet()
    _solve.build_world([])  # imports only
    import shapely.geometry  # noqa: F401  (so that no child imports it)

    import vegplan.geometry.collision  # noqa: F401


class _ZygoteServer:
    """The zygote's state between requests: the collision worlds it holds, the spare child
    forked ahead of the next request, and the children that answered and are exiting."""

    def __init__(self, conn: Any, buf: mmap.mmap, parent_pid: int, solve_module: Any) -> None:
        self.conn, self.buf, self.parent_pid, self.solve_module = conn, buf, parent_pid, solve_module
        self.worlds: OrderedDict[str, Any] = OrderedDict()
        self.spare: _Child | None = None
        self.exiting: list[_Child] = []  # children that answered, reaped as they finish exiting

    def fork(self) -> _Child:
        return _Child(self.conn, self.buf, self.worlds, self.solve_module.solve)

    def reap_exited(self) -> None:
        self.exiting = [c for c in self.exiting if not c.reap(block=False)]

    def next_request(self) -> Any:
        """The next message from the planner, ``None`` once it is gone."""
        while True:
            try:
                if not self.conn.poll(_PARENT_CHECK_S):
                    self.reap_exited()
                    if os.getppid() != self.parent_pid:
                        return None
                    continue
                return self.conn.recv()
            except (EOFError, OSError):
                return None

    def serve(self, msg: dict[str, Any]) -> bool:
        """Answer one request; ``False`` when the zygote should end."""
        if msg.get("op") != "solve":
            return False
        rid = msg["id"]
        spec = msg["world"]
        if isinstance(spec, str) and spec not in self.worlds:  # never happens: the planner tracks it
            self.conn.send((rid, "error", f"KeyError: collision world {spec} is not cached", {}))
            return True
        digest, polygons = (None, None) if spec is None else (spec, None) if isinstance(spec, str) else spec
        if digest is not None and digest in self.worlds:
            self.worlds.move_to_end(digest)
        child, how, fresh = self._take_child(digest, polygons)
        # a world the child lacks it builds itself from the polygons: no fork on this path
        answer = child.run(msg["problem"], digest, polygons if fresh else None, self.conn, self.parent_pid)
        if answer is None:  # the planner's process went away while the child solved
            return False
        try:
            self.conn.send((rid, *answer, {"collision_world": how}))
        except OSError:
            return False
        finally:
            self._after_solve(child, digest, polygons)
        return True

    def _take_child(self, digest: str | None, polygons: Any) -> tuple[_Child, str | None, bool]:
        """The child for a request (the spare, or a new one when the spare lacks a cached world
        it needs), how the request's world comes (``None``, ``"built"`` or ``"cached"``), and
        whether the child builds it."""
        spare = self.spare
        if spare is None or (digest is not None and polygons is None and digest not in spare.worlds):
            if spare is not None:
                spare.discard()
            spare = self.spare = self.fork()
        fresh = digest is not None and digest not in spare.worlds
        how = None if digest is None else "built" if fresh else "cached"
        self.spare = None
        return spare, how, fresh

    def _after_solve(self, child: _Child, digest: str | None, polygons: Any) -> None:
        """Cache a world sent with its polygons, fork the next spare (off the critical path) and
        reap the children that have exited."""
        if digest is not None and polygons is not None and digest not in self.worlds:
            try:
                self.worlds[digest] = self.solve_module.build_world(polygons)  # for the solves to come
            except Exception:  # the child reported it; the next request says again
                log.debug("building a collision world failed", exc_info=True)
            while len(self.worlds) > _WORLD_CACHE:
                self.worlds.popitem(last=False)
        self.spare = self.fork()
        self.exiting.append(child)
        self.reap_exited()

    def close(self) -> None:
        if self.spare is not None:
            self.spare.discard()
        for c in self.exiting:
            c.reap()


def _set_parent_death_signal() -> None:
    """Linux: be killed when the zygote dies (it is single-threaded, so this is reliable)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _write_message(fd: int, data: bytes) -> None:
    view = memoryview(_HEADER.pack(len(data)) + data)
    while view:
        view = view[os.write(fd, view):]


def _read_message(fd: int) -> bytes | None:
    """A length-prefixed message from ``fd``, or ``None`` at EOF."""
    head = b""
    while len(head) < _HEADER.size:
        chunk = os.read(fd, _HEADER.size - len(head))
        if not chunk:
            return None
        head += chunk
    need = _HEADER.unpack(head)[0]
    parts, got = [], 0
    while got < need:
        chunk = os.read(fd, min(need - got, 1 << 20))
        if not chunk:
            return None
        parts.append(chunk)
        got += len(chunk)
    return b"".join(parts)


class _Child:
    """A solve child forked ahead of its request (the zygote's handle).

    The child blocks reading its request, so the fork is paid between solves rather than inside
    one. It has touched no OMPL random numbers when the request comes; it solves once, writes
    its pickled result and exits. It inherits the zygote's collision worlds as they were at the
    fork (:attr:`worlds` names them) and reads the multipliers from the shared mapping.
    """

    __slots__ = ("pid", "worlds", "_req_w", "_res_r", "_reaped")

    def __init__(self, conn: Any, buf: mmap.mmap, worlds: OrderedDict[str, Any], solve: Any) -> None:
        zygote_pid = os.getpid()
        req_r, req_w = os.pipe()
        res_r, res_w = os.pipe()
        gc.freeze()  # the child's collector then leaves the zygote's objects (and their pages) alone
        pid = os.fork()
        if pid == 0:  # the child: never returns
            try:
                os.close(req_w)
                os.close(res_r)
                conn.close()
                _set_parent_death_signal()
                if os.getppid() == zygote_pid:
                    _child_main(req_r, res_w, buf, worlds, solve, zygote_pid)
            finally:
                os._exit(0)
        gc.unfreeze()
        os.close(req_r)
        os.close(res_w)
        self.pid = pid
        self.worlds = frozenset(worlds)
        self._req_w, self._res_r = req_w, res_r
        self._reaped = False

    def run(self, problem: dict[str, Any], digest: str | None, polygons: list[np.ndarray] | None, conn: Any,
            parent_pid: int) -> tuple[str, Any] | None:
        """Hand the child its request and wait for its answer: ``("result", bytes)`` or
        ``("died", how)``; ``None`` if the planner's process went away meanwhile (the child is
        then killed). ``digest`` names the collision world (``None``: none); ``polygons`` are
        its lethal polygons when the child has to build it."""
        try:
            _write_message(self._req_w, pickle.dumps((problem, digest, polygons), protocol=pickle.HIGHEST_PROTOCOL))
        except OSError:
            pass  # the child is dead: its status says how, below
        finally:
            os.close(self._req_w)
            self._req_w = -1
        chunks: list[bytes] = []
        need: int | None = None
        got = 0
        r = self._res_r
        orphaned = False
        try:
            while need is None or got < need:
                ready, _, _ = select.select([r, conn], [], [], _PARENT_CHECK_S)
                if conn in ready or (not ready and os.getppid() != parent_pid):
                    orphaned = True  # only EOF or stop can arrive during a solve: the planner is gone
                    break
                if r not in ready:
                    continue
                chunk = os.read(r, 1 << 20)
                if not chunk:
                    break  # EOF before the whole answer: the child died
                chunks.append(chunk)
                got += len(chunk)
                if need is None and got >= _HEADER.size:
                    need = _HEADER.size + _HEADER.unpack(b"".join(chunks)[:_HEADER.size])[0]
        finally:
            os.close(r)
            self._res_r = -1
        if orphaned:
            self.discard()
            return None
        if need is not None and got >= need:
            return ("result", b"".join(chunks)[_HEADER.size:need])
        self._reaped = True
        _, status = os.waitpid(self.pid, 0)
        if os.WIFSIGNALED(status):
            sig = os.WTERMSIG(status)
            try:
                name = signal.Signals(sig).name
            except ValueError:
                name = str(sig)
            return ("died", f"signal {sig}, {name}")
        return ("died", f"exit code {os.WEXITSTATUS(status)} before answering")

    def reap(self, block: bool = True) -> bool:
        """Collect the child's exit status (it exits once it has answered); returns whether it
        has been collected (always, when ``block``)."""
        if not self._reaped:
            try:
                pid, _ = os.waitpid(self.pid, 0 if block else os.WNOHANG)
            except ChildProcessError:
                pid = self.pid
            self._reaped = pid == self.pid
        return self._reaped

    def discard(self) -> None:
        """Kill the child (unused, or abandoned) and reap it."""
        for fd in (self._req_w, self._res_r):
            if fd >= 0:
                os.close(fd)
        self._req_w = self._res_r = -1
        if not self._reaped:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.reap()


def _child_main(req_r: int, res_w: int, buf: mmap.mmap, worlds: OrderedDict[str, Any], solve: Any,
                zygote_pid: int) -> None:
    msg = _read_message(req_r)  # blocks until the solve request (EOF: not needed after all)
    if msg is None:
        return
    try:
        problem, digest, polygons = pickle.loads(msg)
        if digest is None:
            world = None
        elif polygons is not None:
            from vegplan.plugins.ompl_rrtstar._solve import build_world

            world = build_world(polygons)
        else:
            world = worlds[digest]
        m = np.ndarray(tuple(problem["shape"]), dtype=np.float64, buffer=buf)  # type: ignore[call-overload]
        m.setflags(write=False)
        out = solve(problem, m, world, orphaned=lambda: os.getppid() != zygote_pid)
        data = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
    except BaseException as e:  # reported to the planner, which raises
        data = pickle.dumps({"error": f"{type(e).__name__}: {e}"})
    _write_message(res_w, data)
    os.close(res_w)
