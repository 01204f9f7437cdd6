"""Write a benchmark's figures into its own section of ``docs/results.md``.

Every benchmark script ends with::

    if __name__ == "__main__":
        with _results.recorded("bench_grid"):
            main()

What the script prints to stdout still goes to stdout; when it ends without an error, the
section between ``<!-- results:bench_grid -->`` and ``<!-- /results:bench_grid -->`` is replaced
by that output, with the command line that produced it, the date and the machine. A section
that does not exist yet is appended at the end of the page.

A run writes nothing when ``VEGPLAN_RESULTS=0`` is set, when it was given one of ``skip`` (by
default ``--quick``: a smoke test's figures are not results; ``--row``: a benchmark's own
subprocess for one row), or when it failed. A benchmark with several modes names its section
after the mode flags given (``modes=("--campaign",)``: ``bench_learning-campaign``), so that one
mode does not overwrite another's figures.
"""

from __future__ import annotations

import contextlib
import datetime
import io
import os
import platform
import re
import shlex
import sys
from pathlib import Path
from typing import Iterator, Sequence, TextIO

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results.md"
SKIP = ("--quick", "--row")


class _Tee(io.TextIOBase):
    """A text stream writing to ``stream`` and keeping a copy."""

    def __init__(self, stream: TextIO) -> None:
        self.stream, self.copy = stream, io.StringIO()

    def write(self, s: str) -> int:
        self.copy.write(s)
        return self.stream.write(s)

    def flush(self) -> None:
        self.stream.flush()


def machine() -> str:
    """One line naming the machine: CPU model, cores, OS, Python."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def command(argv: Sequence[str]) -> str:
    """The command line of a benchmark run, as a user types it from the repository's root."""
    return shlex.join(["python", f"benchmarks/{Path(argv[0]).name}", *argv[1:]])


def _markdown(text: str) -> str:
    """Printed markdown tables made to render: a blank line around every table."""
    out: list[str] = []
    for line in text.strip("\n").splitlines():
        table = line.startswith("|")
        if out and out[-1] and out[-1].startswith("|") != table:
            out.append("")
        out.append(line)
    return "\n".join(out)


def section(name: str, output: str, argv: Sequence[str], *, markdown: bool = False,
            when: datetime.datetime | None = None) -> str:
    """The text of section ``name``, markers included."""
    when = when or datetime.datetime.now(datetime.timezone.utc)
    body = _markdown(output) if markdown else "```text\n" + output.strip("\n") + "\n```"
    return (f"<!-- results:{name} -->\n"
            f"Written by `{command(argv)}` on {when:%Y-%m-%d %H:%M} UTC, {machine()}.\n\n"
            f"{body}\n"
            f"<!-- /results:{name} -->")


def replace_section(page: str, name: str, text: str) -> str:
    """``page`` with section ``name`` replaced by ``text`` (appended when it has none)."""
    pattern = re.compile(rf"<!-- results:{re.escape(name)} -->.*?<!-- /results:{re.escape(name)} -->", re.S)
    if pattern.search(page):
        return pattern.sub(lambda _: text, page, count=1)
    return page.rstrip("\n") + f"\n\n## {name}\n\n{text}\n"


def write(name: str, output: str, argv: Sequence[str] | None = None, *, markdown: bool = False,
          path: Path = RESULTS) -> None:
    """Replace section ``name`` of ``path`` (``docs/results.md``) by ``output``."""
    argv = list(sys.argv if argv is None else argv)
    page = path.read_text() if path.exists() else "# Results\n"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(replace_section(page, name, section(name, output, argv, markdown=markdown)))
    tmp.replace(path)
    print(f"results: wrote section {name} of {path}", file=sys.stderr)


@contextlib.contextmanager
def recorded(name: str, *, modes: Sequence[str] = (), markdown: bool = False,
             skip: Sequence[str] = SKIP) -> Iterator[None]:
    """Tee stdout while the block runs; on success write it as section ``name`` (+ its modes)."""
    argv = list(sys.argv)
    if os.environ.get("VEGPLAN_RESULTS") == "0" or any(a in argv for a in skip):
        yield
        return
    key = "-".join([name, *(m.lstrip("-") for m in modes if m in argv)])
    tee = _Tee(sys.stdout)
    sys.stdout = tee
    try:
        yield
    except SystemExit as e:
        if e.code not in (None, 0):
            raise
        sys.stdout = tee.stream
        write(key, tee.copy.getvalue(), argv, markdown=markdown)
        raise
    finally:
        sys.stdout = tee.stream
    write(key, tee.copy.getvalue(), argv, markdown=markdown)
