"""The README's two commands stay what they say: the main job is a whole default mission with a
picture, the test command runs pytest (``.ci/run`` takes it from the README)."""

import re
from pathlib import Path

import pytest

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
