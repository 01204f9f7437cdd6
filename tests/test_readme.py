"""The README's two commands stay what they say: the main job is a whole default mission with a
picture, the test command runs pytest (``.ci/run`` takes it from the README); its Python blocks
run, and it stays a README (a newcomer's page, not the manual)."""

import re
from pathlib import Path

import pytest

from test_docs import python_blocks, run_block
from vegplan.cli import main

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def block(marker: str) -> str:
    m = re.search(rf"<!-- {marker} -->\s*```sh\n(.*?)```", README, re.S)
    assert m, f"README has no {marker} block"
    return m.group(1).strip()


def test_commands_set_up_a_venv_first():
    for marker in ("main-command", "test-command"):
        cmd = block(marker)
        assert cmd.startswith("python3.11 -m venv .venv && .venv/bin/pip install"), cmd
    assert block("test-command").endswith("-m pytest")


@pytest.mark.slow
def test_main_job_runs_a_whole_mission_with_a_picture(tmp_path, monkeypatch, capsys):
    """The main command's own arguments (none: defaults) give a mission on the default scenario,
    with PyBullet and D* Lite, reaching the goal, and writing mission.png."""
    cmd = block("main-command")
    argv = cmd.split("vegplan ", 1)[1].split()
    assert argv[0] == "run"
    monkeypatch.chdir(tmp_path)
    code = main(argv + ["-q"])
    out = capsys.readouterr().out
    assert code == 0 and "goal reached" in out and "dstar_lite on pybullet" in out
    assert (tmp_path / "mission.png").read_bytes()[:4] == b"\x89PNG"


BLOCKS = python_blocks(README)


def test_readme_has_examples_and_few_are_skipped():
    assert len(BLOCKS) >= 3
    assert sum(skipped for _, _, skipped in BLOCKS) <= 1


@pytest.mark.parametrize("line, code", [(n, c) for n, c, s in BLOCKS if not s],
                         ids=[f"README.md:{n}" for n, _, s in BLOCKS if not s])
def test_readme_python_block_runs(line, code, tmp_path, monkeypatch):
    run_block(code, f"README.md:{line}", tmp_path, monkeypatch)


def test_readme_stays_short_and_links_into_the_docs():
    lines = README.count("\n")
    assert lines <= 250, f"README.md has {lines} lines: move the details into docs/"
    for link in re.findall(r"\]\((docs/[^)#]+)", README):
        assert (Path(__file__).resolve().parents[1] / link).exists(), link
