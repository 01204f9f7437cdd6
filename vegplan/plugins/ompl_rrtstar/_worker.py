"""Worker processes of the OMPL plugin: one long-lived zygote per planner, one child per solve.

OMPL's ``RNG.setSeed`` takes effect only before any other OMPL randomness in a process, so a
reproducible solve needs a process whose OMPL random state is untouched. Forking one from the
planner's own process costs 30-60 ms (a fork of a large process, ``import ompl``, the FCL world of
lethal polygons rebuilt); here a small *zygote* is forked once per planner instead. It imports
``ompl`` and the compiled kernels (touching no OMPL random numbers), keeps the FCL collision
worlds of the lethal polygon sets it has seen (a few, least recently used first out), and forks a
fresh child per solve, which seeds OMPL first thing, solves and sends its result back.

The field's time multipliers travel through an anonymous shared memory mapping made before the
zygote is forked (inherited by the zygote and each child): the planner copies the field into it
when the field or its :attr:`~vegplan.costs.GridCostField.version` changed, so no per-solve
pickling of the grid. A field larger than the mapping starts a new zygote with a larger one.

Lifetime: the zygote exits when its planner is garbage collected (``weakref.finalize``, also run
at interpreter exit), when the planner's process dies (it checks its parent every second, and
sees the pipe close), or on ``stop``. A solve child dies with the zygote (``PR_SET_PDEATHSIG`` on
Linux, and its termination condition polls its parent). SIGINT is ignored in both: the planner's
process decides. A child that dies (signal, crash) makes the zygote answer with an error, which
:meth:`Zygote.solve` raises as :class:`WorkerDied`; a zygote that dies or does not answer in time
is killed and raised about, and the next solve starts a new one.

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
        self._proc = ctx.Process(target=_zygote_main, args=(theirs, self._buf, os.getpid(), self),
                                 name="vegplan-ompl-zygote", daemon=True)
        self._proc.start()
        theirs.close()
        self.pid: int = self._proc.pid  # type: ignore[assignment]
        self._req = 0
        self._lock = threading.Lock()
        self._synced: tuple[Any, int, tuple[int, int]] | None = None  # (weakref to field, version, shape)
        self._world_key: tuple[Any, bytes] | None = None  # (polygons tuple, lethal mask) sent last
        self._world_digest: str | None = None
        self.closed = False
        _LIVE.add(self)

    # -- state the zygote reads --------------------------------------------------------------
    def sync_multipliers(self, field: Any) -> bool:
        """Copy ``field.multipliers`` into the shared mapping unless this very field at this
        version is already there; returns whether it copied."""
        m = field.multipliers
        if m.nbytes > self.capacity:
            raise ValueError(f"field of {m.nbytes} bytes exceeds the zygote's {self.capacity}")
        s = self._synced
        if s is not None and s[0]() is field and s[1] == field.version and s[2] == m.shape:
            return False
        view = np.ndarray(m.shape, dtype=np.float64, buffer=self._buf)  # type: ignore[call-overload]
        np.copyto(view, m)
        self._synced = (weakref.ref(field), field.version, m.shape)
        return True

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


def _zygote_main(conn: Any, buf: mmap.mmap, parent_pid: int, me: Zygote) -> None:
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

    worlds: OrderedDict[str, Any] = OrderedDict()
    while True:
        try:
            if not conn.poll(_PARENT_CHECK_S):
                if os.getppid() != parent_pid:
                    return
                continue
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg.get("op") != "solve":
            return
        rid = msg["id"]
        try:
            world, how = _world_for(worlds, msg["world"], _solve.build_world)
            problem = msg["problem"]
            rows, cols = problem["shape"]
            m = np.ndarray((rows, cols), dtype=np.float64, buffer=buf)  # type: ignore[call-overload]
            m.setflags(write=False)
        except Exception as e:  # a bad request: say so, stay alive
            conn.send((rid, "error", f"{type(e).__name__}: {e}", {}))
            continue
        answer, child = _fork_and_solve(conn, parent_pid, problem, m, world, _solve.solve)
        del m
        if answer is None:  # the parent went away while the child solved
            return
        try:
            conn.send((rid, *answer, {"collision_world": how}))
        except OSError:
            return
        finally:
            if child:
                os.waitpid(child, 0)  # reap the child, which exits as the planner reads its answer


def _world_for(worlds: OrderedDict[str, Any], spec: Any, build: Any) -> tuple[Any, str | None]:
    """The collision world a request names, and ``"built"``, ``"cached"`` or ``None`` (none)."""
    if spec is None:
        return None, None
    if isinstance(spec, str):
        if spec not in worlds:
            raise KeyError(f"collision world {spec} is not cached")
        worlds.move_to_end(spec)
        return worlds[spec], "cached"
    digest, polygons = spec
    how = "cached"
    if digest not in worlds:
        worlds[digest] = build(polygons)
        how = "built"
        while len(worlds) > _WORLD_CACHE:
            worlds.popitem(last=False)
    worlds.move_to_end(digest)
    return worlds[digest], how


def _set_parent_death_signal() -> None:
    """Linux: be killed when the zygote dies (it is single-threaded, so this is reliable)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _fork_and_solve(conn: Any, parent_pid: int, problem: dict[str, Any], m: np.ndarray, world: Any,
                    solve: Any) -> tuple[tuple[str, Any] | None, int]:
    """Fork a child that solves and writes its pickled result to a pipe; read it.

    Returns the answer, ``("result", bytes)`` or ``("died", how)``, or ``None`` if the planner's
    process went away meanwhile (the child is then killed); and the pid still to be reaped (0 if
    none).
    """
    zygote_pid = os.getpid()
    r, w = os.pipe()
    gc.freeze()  # the child's collector then leaves the zygote's objects (and their pages) alone
    pid = os.fork()
    if pid == 0:  # the child: never returns
        try:
            os.close(r)
            conn.close()
            _set_parent_death_signal()
            if os.getppid() != zygote_pid:
                os._exit(1)
            try:
                out = solve(problem, m, world, orphaned=lambda: os.getppid() != zygote_pid)
                data = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
            except BaseException as e:  # reported to the planner, which raises
                data = pickle.dumps({"error": f"{type(e).__name__}: {e}"})
            view = memoryview(_HEADER.pack(len(data)) + data)
            while view:
                view = view[os.write(w, view):]
            os.close(w)
        finally:
            os._exit(0)
    gc.unfreeze()
    os.close(w)
    chunks: list[bytes] = []
    need: int | None = None
    got = 0
    try:
        while need is None or got < need:
            ready, _, _ = select.select([r, conn], [], [], _PARENT_CHECK_S)
            if conn in ready or (not ready and os.getppid() != parent_pid):
                # only EOF or stop can arrive during a solve: the planner is gone
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return None, 0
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
    if need is not None and got >= need:
        return ("result", b"".join(chunks)[_HEADER.size:need]), pid
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        try:
            name = signal.Signals(sig).name
        except ValueError:
            name = str(sig)
        return ("died", f"signal {sig}, {name}"), 0
    return ("died", f"exit code {os.WEXITSTATUS(status)} before answering"), 0
