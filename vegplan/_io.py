"""File input and output with the failures a user can cause turned into clear errors.

- :func:`atomic_write`: a half-written output file never replaces a good one, and a failure
  (missing folder, permission, full disk) names the target file, never the temporary one.
- :func:`read_input`: reads a regular file of at most :data:`MAX_INPUT_BYTES`; a FIFO, a device
  (``/dev/zero``), a folder, a path with a NUL byte or a larger file is refused before it is read,
  so that a bad path can neither block nor exhaust memory.
- :func:`check_output_path`: an output file or folder refused before any work when it cannot be
  created (an empty name, a NUL byte, a name too long, a file in the way, no writable folder above
  it) or when what it names is not a regular file (a device such as ``/dev/null``, a FIFO, a
  socket, a folder; through symbolic links): vegplan creates or replaces regular files only.
- :func:`check_outputs`: every output of one run through :func:`check_output_path`, then no two
  naming one file (through symbolic and hard links), none inside an output folder, and none naming
  an input of the run (every file :func:`read_input` read inside :func:`inputs_read`, and the
  inputs a command names itself, such as bags), unless it is the one input that output rewrites
  (``--beliefs``).
- :func:`read_json_input`: a user's JSON file through :func:`read_input`, decoded with the
  parser's failures (not UTF-8, malformed, nesting deeper than the recursion limit, integers with
  more digits than Python converts) turned into one-line errors naming the file.

The map formats' readers built on :func:`read_input` (YAML without aliases, images with a pixel
cap read from the header) are in :mod:`vegplan.maps.files`, where the format libraries may be
imported.
"""

from __future__ import annotations

import contextlib
import errno as _errno
import os
import stat
import tempfile
from pathlib import Path
from typing import IO, Any, Callable, Collection, Iterable, Iterator, Mapping, NamedTuple

from .errors import InputFileError, OutputFileError, VegplanError

__all__ = ["atomic_write", "read_input", "read_json_input", "short_error", "short_repr", "check_output_path",
           "check_outputs", "inputs_read", "InputRead", "file_kind", "MAX_INPUT_BYTES"]

MAX_INPUT_BYTES = 256 * 2**20
"""Largest input file read (scenario TOML, GeoJSON, belief JSON, map image): 256 MiB."""

def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, for messages: ``"a regular file"``, ``"a folder"``,
    ``"a FIFO (named pipe)"``, ``"a device"``, ``"a socket"``."""
    if stat.S_ISREG(mode):
        return "a regular file"
    return ("a folder" if stat.S_ISDIR(mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(mode)
            else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "a socket" if stat.S_ISSOCK(mode) else "not a regular file")


class InputRead(NamedTuple):
    """A file :func:`read_input` read."""

    what: str
    path: str
    st_dev: int
    st_ino: int


_TRACKERS: list[list[InputRead]] = []


@contextlib.contextmanager
def inputs_read() -> Iterator[list[InputRead]]:
    """A context in which every file :func:`read_input` reads (the scenario, its GeoJSON and
    static map, a belief file) is appended to the list it gives, for :func:`check_outputs`."""
    seen: list[InputRead] = []
    _TRACKERS.append(seen)
    try:
        yield seen
    finally:
        _TRACKERS.remove(seen)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], object]) -> None:
    """Write ``path`` by calling ``write(fileobj)`` on a temporary file in the same folder, then
    renaming it into place. On any error the temporary file is removed and ``path`` is untouched.

    A symbolic link is followed on purpose: the file it points to is replaced, the link stays.
    The temporary file's name carries the writer's process id (``.NAME.PID.XXXX.tmp``): those
    of writers that are gone (killed mid-write, ``kill -9``) are removed at the next write of the
    same file, so that they cannot pile up.

    Raises
    ------
    OutputFileError
        When the operating system refuses (no such folder, no permission, disk full, ...); the
        message names ``path``. Errors raised by ``write`` itself that are not ``OSError`` pass
        through unchanged.
    """
    target = Path(path)
    if "\0" in str(target):
        raise OutputFileError(_errno.EINVAL, "the path contains a NUL byte", repr(str(target)))
    try:
        if target.is_symlink():  # write through the link, not over it
            target = Path(os.path.realpath(target))
    except OSError as e:
        raise OutputFileError(e.errno, e.strerror or str(e), str(path)) from e
    _refuse_non_regular(target, str(path))
    folder = target.parent
    _remove_orphans(folder, target.name)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=folder)
    except OSError as e:
        raise OutputFileError(e.errno, e.strerror or str(e), str(path)) from e
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(e, OSError) and not isinstance(e, OutputFileError):
            raise OutputFileError(e.errno, e.strerror or str(e), str(path)) from e
        raise


def _refuse_non_regular(target: Path, shown: str) -> None:
    """Refuse to replace anything but a regular file (``/dev/null`` as root, a FIFO, a socket)."""
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return
    except OSError as e:
        raise OutputFileError(e.errno, e.strerror or str(e), shown) from e
    if not stat.S_ISREG(st.st_mode):
        raise OutputFileError(_errno.EEXIST, f"it is {file_kind(st.st_mode)}, and vegplan replaces only regular "
                              "files", shown)


def _remove_orphans(folder: Path, name: str) -> None:
    """Remove the temporary files of ``name`` in ``folder`` left by writers no longer running."""
    prefix = f".{name}."
    try:
        entries = [e for e in os.scandir(folder) if e.name.startswith(prefix) and e.name.endswith(".tmp")]
    except OSError:
        return  # the write itself reports an unusable folder
    for entry in entries:
        pid_text = entry.name[len(prefix):].split(".", 1)[0]
        if not pid_text.isdigit() or int(pid_text) == os.getpid():
            continue
        try:
            os.kill(int(pid_text), 0)
            continue  # its writer runs (or the pid was reused): leave it
        except ProcessLookupError:
            pass
        except (PermissionError, OverflowError, OSError):
            continue
        try:
            os.unlink(entry.path)
        except OSError:
            pass


def read_input(path: str | os.PathLike[str], what: str = "file", *,
               error: type[VegplanError] = InputFileError, max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the regular file ``path``, refusing what cannot be an input file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        What the file is, for messages (``"scenario file"``).
    error : type
        The :class:`~vegplan.errors.VegplanError` subclass to raise (``ScenarioError``, ...).
    max_bytes : int
        Largest size read (bytes).

    Raises
    ------
    VegplanError
        (``error``, by default :class:`~vegplan.errors.InputFileError`) naming the file: not found, a path with a NUL byte, not a regular file (a
        folder, a FIFO, a device such as ``/dev/zero``), larger than ``max_bytes``, or unreadable.
    """
    name = str(path)
    if "\0" in name:
        raise error(f"{name!r}: a {what} path cannot contain a NUL byte")
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; it is refused just below
        fd = os.open(name, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise error(f"{name}: {what} not found") from None
    except IsADirectoryError:
        raise error(f"{name}: is a folder, not a {what}") from None
    except OSError as e:
        raise error(f"{name}: cannot read {what} ({e.strerror or e})") from None
    except ValueError:  # a name that cannot be encoded (lone surrogates)
        raise error(f"{name!r}: a {what} path must be text the file system can encode") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{name}: is {file_kind(st.st_mode)}, not a {what}")
        for seen in _TRACKERS:
            seen.append(InputRead(what, name, st.st_dev, st.st_ino))
        if st.st_size > max_bytes:
            raise error(f"{name}: {what} is {st.st_size / 2**20:.0f} MiB, larger than the {max_bytes / 2**20:.0f} "
                        "MiB read at most")
        os.set_blocking(fd, True)
        chunks: list[bytes] = []
        total = 0
        while True:  # the size may have grown since fstat: read at most max_bytes + 1
            b = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            if not b:
                break
            chunks.append(b)
            total += len(b)
            if total > max_bytes:
                raise error(f"{name}: {what} is larger than the {max_bytes / 2**20:.0f} MiB read at most")
        return b"".join(chunks)
    except OSError as e:
        raise error(f"{name}: cannot read {what} ({e.strerror or e})") from None
    finally:
        os.close(fd)


def short_error(e: BaseException | str, limit: int = 120) -> str:
    """An exception's message on one line of at most ``limit`` characters."""
    text = " ".join(str(e).split())
    if "integer string conversion" in text:
        return "an integer with more digits than Python converts"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def short_repr(v: Any, limit: int = 80) -> str:
    """A value's repr on one line of at most ``limit`` characters, for an error message (a huge
    integer by its number of digits, a value whose repr fails by its type)."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 10**30:
        return f"<an integer of about {int(v.bit_length() * 0.30103) + 1} digits>"
    try:
        text = " ".join(repr(v).split())
    except Exception:  # noqa: BLE001 - a value whose repr fails cannot be named in full
        return f"<{type(v).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def read_json_input(path: str | os.PathLike[str], what: str = "JSON file", *,
                    error: type[VegplanError] = InputFileError, max_bytes: int = MAX_INPUT_BYTES) -> Any:
    """The decoded JSON of the file ``path`` (:func:`read_input`, then :func:`json.loads`).

    Raises
    ------
    VegplanError
        (``error``) naming the file: every refusal of :func:`read_input`, not UTF-8, not valid
        JSON (with the line), nesting deeper than the recursion limit, or an integer with more
        digits than Python converts.
    """
    import json

    raw = read_input(path, what, error=error, max_bytes=max_bytes)
    name = str(path)
    try:
        return json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise error(f"{name}: not a UTF-8 text file (a {what} is JSON)") from None
    except json.JSONDecodeError as e:
        raise error(f"{name}: not valid JSON (line {e.lineno}: {e.msg})") from None
    except RecursionError:
        raise error(f"{name}: JSON nested too deeply") from None
    except ValueError as e:  # an integer with more digits than Python converts
        raise error(f"{name}: not usable JSON ({short_error(e)})") from None


def check_output_path(path: str | os.PathLike[str], what: str, *, folder: bool,
                      error: type[VegplanError] = VegplanError) -> None:
    """Refuse, before any work, an output path that cannot be created: a NUL byte, a name longer
    than the system takes, a file where a folder is wanted (or the reverse), or a first existing
    ancestor that is not a writable folder. ``what`` names the option (``--out``) in messages;
    ``error`` is the :class:`~vegplan.errors.VegplanError` subclass raised (not an ``OSError``
    one)."""
    text = os.fspath(path)
    if not text:
        raise error(f"{what} '': an empty name is not a file name")
    path = Path(text)
    if "\0" in text:
        raise error(f"{what} {text!r}: a path cannot contain a NUL byte")
    try:
        os.fsencode(text)
    except UnicodeError:
        raise error(f"{what} {text!r}: the path is not text the file system can encode") from None
    try:
        max_name = os.pathconf(".", "PC_NAME_MAX")
    except (OSError, ValueError):
        max_name = 255
    long = [part for part in path.parts if len(os.fsencode(part)) > max_name]
    if long:
        raise error(f"{what} {text[:80]}...: a name in the path is longer than the {max_name} bytes the file "
                    "system takes")
    try:
        if path.is_dir() if not folder else (path.exists() and not path.is_dir()):
            raise error(f"{what} {text}: " + ("is a folder, not a file" if not folder else
                                              "exists and is not a folder"))
        if not folder and path.exists() and not path.is_file():  # through symbolic links
            raise error(f"{what} {text}: is {file_kind(os.stat(path).st_mode)}; vegplan creates or replaces only "
                        "regular files")
        parent = path if folder else path.parent
        while not parent.exists():
            if parent.is_symlink():
                raise error(f"{what} {text}: {parent} is a broken symbolic link")
            parent = parent.parent
        if not parent.is_dir():
            raise error(f"{what} {text}: {parent} is not a folder")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise error(f"{what} {text}: cannot write in {parent} (permission denied)")
    except OSError as e:  # a path longer than the system takes, a loop of links, ...
        raise error(f"{what} {text[:200]}: unusable path ({e.strerror or e})") from None


def _identity(path: str) -> tuple[Any, ...]:
    """What names one file: its device and inode when it exists (through symbolic and hard
    links), else its resolved absolute path (case-folded on a case-insensitive folder)."""
    try:
        st = os.stat(path)
        return ("inode", st.st_dev, st.st_ino)
    except (OSError, ValueError):
        pass
    real = os.path.realpath(os.path.abspath(path))
    folder, name = os.path.split(real)
    return ("path", os.path.join(folder, name.casefold() if _case_insensitive(folder) else name))


def _case_insensitive(folder: str) -> bool:
    """Whether ``folder``'s file system ignores case (macOS, Windows shares): its own name with
    the case swapped names it too."""
    head, tail = os.path.split(folder)
    swapped = tail.swapcase()
    if swapped == tail:
        return False
    try:
        return os.path.samefile(folder, os.path.join(head, swapped))
    except OSError:
        return False


def _inside(path: str, folder: str) -> bool:
    real, top = os.path.realpath(os.path.abspath(path)), os.path.realpath(os.path.abspath(folder))
    return real.startswith(top.rstrip(os.sep) + os.sep)


def check_outputs(outputs: Mapping[str, str | os.PathLike[str]], *, folders: Collection[str] = (),
                  inputs: Iterable[InputRead | tuple[str, str]] = (),
                  rewrites: Mapping[str, str] | None = None,
                  error: type[VegplanError] = VegplanError) -> None:
    """Refuse, before any work, the outputs of one run that would destroy what they name.

    Parameters
    ----------
    outputs : mapping of str to path
        ``{what: path}`` of every output (``what`` names the option in messages: ``--geojson``).
    folders : collection of str
        The ``what`` of the outputs that are folders (a rosbag2 recording); a mapping gives each
        a description for messages (``{"--record": "rosbag2 folder"}``).
    inputs : iterable
        The run's inputs: :class:`InputRead` (:func:`inputs_read`) or ``(what, path)``; an input
        that is a folder (a rosbag2 bag) has no output inside it either.
    rewrites : mapping of str to str, optional
        ``{output: input kind}``: the output may name an input read as that kind and only as that
        (``{"--beliefs": "belief file"}``: the belief file is read, then written back; were the
        same file read as the scenario's GeoJSON too, it is refused).
    error : type
        The :class:`~vegplan.errors.VegplanError` subclass raised.

    Raises
    ------
    VegplanError
        (``error``) on one line naming the option and the path: every refusal of
        :func:`check_output_path` (an empty name, a device, a FIFO, ...), two outputs naming one
        file (through symbolic or hard links), an output inside an output folder or an input
        folder, or an output naming an input of the run.
    """
    named = {what: os.fspath(p) for what, p in outputs.items()}
    for what, text in named.items():
        check_output_path(text, what, folder=what in folders, error=error)
    ids = {what: _identity(text) for what, text in named.items()}
    flags = list(named)
    for i, a in enumerate(flags):
        for b in flags[i + 1:]:
            if ids[a] == ids[b]:
                raise error(f"{a} {named[a]} and {b} {named[b]} name one file: give each output its own")
            for f, g in ((a, b), (b, a)):
                if f in folders and _inside(named[g], named[f]):
                    kind = folders[f] if isinstance(folders, Mapping) else "output folder"
                    raise error(f"{g} {named[g]} lies inside the {kind} {f} {named[f]}: write it elsewhere")
    rewrites = rewrites or {}
    for entry in inputs:
        what_in, path_in = (entry.what, entry.path) if isinstance(entry, InputRead) else (str(entry[0]), os.fspath(entry[1]))
        key = ("inode", entry.st_dev, entry.st_ino) if isinstance(entry, InputRead) else _identity(path_in)
        is_folder = os.path.isdir(path_in)
        for what, text in named.items():
            if ids[what] == key and rewrites.get(what) != what_in:
                raise error(f"{what} {text}: is the {what_in} {path_in} that this run reads; vegplan never writes "
                            "over its inputs: give the output another name")
            if is_folder and _inside(text, path_in):
                raise error(f"{what} {text}: lies inside {what_in} {path_in} that this run reads: write it elsewhere")
