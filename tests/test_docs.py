"""The documentation builds and its examples run: ``mkdocs build --strict`` (every page, every
generated API page, every link and anchor), and every ``python`` block of the docs pages executed
in a fresh namespace, in a temporary directory. A block preceded by ``<!-- skip -->`` (or
``<!-- skip: why -->``) is not run; only a few may be."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
_BLOCK = re.compile(r"(?P<skip><!-- skip(?::[^>]*)? -->\s*\n)?^```python\n(?P<code>.*?)^```", re.M | re.S)
MAX_SKIPPED = 2


def python_blocks(text: str) -> list[tuple[int, str, bool]]:
    """``(line, code, skipped)`` of every fenced ``python`` block of a markdown text."""
    return [(text.count("\n", 0, m.start("code")) + 1, m.group("code"), m.group("skip") is not None)
            for m in _BLOCK.finditer(text)]


def run_block(code: str, name: str, where: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Execute one block as a fresh script would, in ``where``."""
    monkeypatch.chdir(where)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    exec(compile(code, name, "exec"), {"__name__": "__docs__"})


def _doc_blocks() -> list[tuple[str, int, str, bool]]:
    return [(str(p.relative_to(ROOT)), line, code, skipped)
            for p in sorted(DOCS.rglob("*.md")) for line, code, skipped in python_blocks(p.read_text())]


DOC_BLOCKS = _doc_blocks()


def test_docs_have_examples_and_few_are_skipped():
    assert len(DOC_BLOCKS) >= 8, "the docs lost their examples"
    skipped = [f"{page}:{line}" for page, line, _, skipped in DOC_BLOCKS if skipped]
    assert len(skipped) <= MAX_SKIPPED, f"too many skipped examples: {skipped}"


@pytest.mark.parametrize("page, line, code", [(p, n, c) for p, n, c, s in DOC_BLOCKS if not s],
                         ids=[f"{p}:{n}" for p, n, _, s in DOC_BLOCKS if not s])
def test_docs_python_block_runs(page, line, code, tmp_path, monkeypatch):
    run_block(code, f"{page}:{line}", tmp_path, monkeypatch)


def test_mkdocs_build_strict(tmp_path):
    """The site builds with no warning: every page in the nav, every ``:::`` module importable by
    mkdocstrings, every link and anchor resolved."""
    pytest.importorskip("mkdocs", reason="mkdocs comes with the 'test' and 'docs' extras")
    pytest.importorskip("mkdocstrings")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, f"mkdocs build --strict failed:\n{out.stdout}\n{out.stderr}"
    assert (tmp_path / "site" / "api" / "plugins" / "index.html").exists()


def _results_module():
    spec = importlib.util.spec_from_file_location("_results", ROOT / "benchmarks" / "_results.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_results_page_has_a_section_per_benchmark():
    text = (DOCS / "results.md").read_text()
    names = set(re.findall(r"<!-- results:([\w.-]+) -->", text))
    assert names == set(re.findall(r"<!-- /results:([\w.-]+) -->", text))
    for bench in ("bench_learning", "bench_sensing", "bench_mission_scale", "bench_scale", "bench_live-pybullet"):
        assert bench in names


def test_a_benchmark_replaces_only_its_own_section(tmp_path, monkeypatch, capsys):
    results = _results_module()
    page = tmp_path / "results.md"
    page.write_text("# Results\n\n<!-- results:bench_a -->\nold a\n<!-- /results:bench_a -->\n\n"
                    "<!-- results:bench_b -->\nold b\n<!-- /results:bench_b -->\n")
    monkeypatch.setattr(results, "RESULTS", page)
    monkeypatch.setattr(sys, "argv", ["benchmarks/bench_a.py", "--seeds", "3"])
    monkeypatch.delenv("VEGPLAN_RESULTS", raising=False)
    write = results.write
    monkeypatch.setattr(results, "write", lambda *a, **k: write(*a, **{**k, "path": page}))
    with results.recorded("bench_a", markdown=True):
        print("figures\n| a | b |\n| --- | --- |\n| 1 | 2 |")
    text = page.read_text()
    assert "old a" not in text and "old b" in text
    assert "`python benchmarks/bench_a.py --seeds 3`" in text and "UTC" in text
    assert "figures\n\n| a | b |" in text  # a blank line before the table, so that it renders
    assert "figures" in capsys.readouterr().out  # still printed
    with results.recorded("bench_c"):  # a section the page lacks is appended
        print("c")
    assert "## bench_c" in page.read_text() and "```text\nc\n```" in page.read_text()
    monkeypatch.setattr(sys, "argv", ["benchmarks/bench_a.py", "--quick"])
    with results.recorded("bench_a"):  # a smoke test writes nothing
        print("quick")
    assert "quick" not in page.read_text()
    with pytest.raises(RuntimeError), results.recorded("bench_b"):  # nor does a failed run
        print("half")
        raise RuntimeError
    assert "old b" in page.read_text()
