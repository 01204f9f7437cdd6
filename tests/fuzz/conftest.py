"""Fixtures of the fuzz tests, and the report of what they generated (:data:`hostile.COUNTS`)."""

from __future__ import annotations

import json
import os
import sys

import pytest

from .hostile import COUNTS


@pytest.fixture(scope="session", autouse=True)
def _report_counts():
    """At the end of the session: how many inputs of each kind were generated and how each was
    handled (shown with ``-s``, or in the captured output of a failure)."""
    yield
    if COUNTS:
        sys.stderr.write("\nfuzz counts: " + json.dumps(dict(sorted(COUNTS.items()))) + "\n")


@pytest.fixture
def special_files(tmp_path):
    """Paths that are no regular file: a FIFO, a device, a folder, and a name with a NUL byte
    (written ``a\\0b``, as a YAML or TOML string spells it)."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    folder = tmp_path / "folder"
    folder.mkdir()
    return {"fifo": str(fifo), "device": "/dev/zero", "folder": str(folder), "nul": "a\\0b"}
