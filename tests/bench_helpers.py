"""Helpers of the benchmark tests: the command line of a sweep, run as a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def bench_cmd(*args: str) -> list[str]:
    """The command line of ``vegplan bench`` run through the bench module (``vegplan bench`` is the
    same parser inside ``vegplan.cli``)."""
    return [sys.executable, "-m", "vegplan.bench.cli", *args]


def run_cmd(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.run(bench_cmd(*args), capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=env)
