"""``vegplan run``'s outputs: refused before the mission when unusable (exit 2, one line naming
them), and never the cause of a lost result (a recording that fails on a full disk, or under a
file size limit, exits 4 with the report printed and the beliefs saved)."""

import json
import os
import resource
import subprocess
import sys

import pytest

from vegplan.cli import main

RUN = ["run", "field", "--sim", "kinematic", "-q"]


def one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vegplan: error:"), err
    return err[0]


@pytest.mark.parametrize("a, b", [
    (["--record", "x.mcap"], ["--beliefs", "x.mcap"]),
    (["--beliefs", "b.png"], ["--plot", "b.png"]),
    (["--geojson", "g.json"], ["--beliefs", "./g.json"]),
    (["--plot", "mission.png"], ["--record", "sub/../mission.png"]),
])
def test_two_outputs_naming_one_file_are_refused_before_the_mission(tmp_path, monkeypatch, capsys, a, b):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    assert main(RUN + a + b) == 2
    line = one_error_line(capsys)
    assert a[0] in line and b[0] in line and "one file" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sub"]  # nothing ran, nothing written


def test_an_output_inside_the_rosbag2_folder_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bag").mkdir()
    assert main(RUN + ["--record", "bag/", "--plot", "bag/m.png"]) == 2
    assert "inside the rosbag2 folder" in one_error_line(capsys)


@pytest.mark.parametrize("flag, suffix", [("--beliefs", ".json"), ("--plot", ".png"), ("--record", ".mcap"),
                                          ("--record", "/"), ("--geojson", ".json")])
def test_names_over_the_system_limit_are_user_errors(tmp_path, capsys, flag, suffix):
    long = str(tmp_path / ("a" * 300)) + suffix
    assert main(RUN + ["--no-plot"] * (flag != "--plot") + [flag, long]) == 2
    assert flag in one_error_line(capsys)
    nested = str(tmp_path / ("b" * 300) / "x") + suffix
    assert main(RUN + ["--no-plot"] * (flag != "--plot") + [flag, nested]) == 2
    assert flag in one_error_line(capsys)


@pytest.mark.parametrize("args, needle", [(["-o", "self=1"], "-o self=1"), (["-o", "name=1"], "-o name=1"),
                                          (["--sim-option", "self=1"], "--sim-option self=1"),
                                          (["--learner-option", "name=x"], "--learner-option name=")])
def test_reserved_option_names_are_user_errors(capsys, args, needle):
    assert main(RUN + ["--no-plot"] + args) == 2
    assert needle in one_error_line(capsys)


def test_geojson_without_a_frame_is_a_user_error(tmp_path, capsys):
    assert main(RUN + ["--no-plot", "--geojson", str(tmp_path / "g.json")]) == 2
    assert "[frame]" in one_error_line(capsys)


def _limit_file_size(limit_bytes):
    def pre():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return pre


@pytest.mark.parametrize("record", ["run.mcap", "bag/"])
def test_a_recording_over_the_file_size_limit_keeps_the_result(tmp_path, record):
    """``ulimit -f``: the recording cannot be written; the report is printed, the beliefs saved, exit 4."""
    out = subprocess.run([sys.executable, "-m", "vegplan", *RUN, "--no-plot", "--json", "--record", record,
                          "--beliefs", "b.json"], cwd=tmp_path, capture_output=True, text=True, timeout=120,
                         preexec_fn=_limit_file_size(40_000))
    assert out.returncode == 4, out.stderr
    report = json.loads(out.stdout)
    assert report["reached"] is True
    err = out.stderr.strip().splitlines()
    assert err == [f"vegplan: error: --record: cannot write {record.rstrip('/')}: File too large"], err
    saved = json.loads((tmp_path / "b.json").read_text())
    assert "grass" in json.dumps(saved)
    assert sorted(os.listdir(tmp_path)) == ["b.json"]  # no recording, no temporary file left


def test_a_full_disk_keeps_the_result(tmp_path):
    """A small tmpfs filled by the recording, where one can be mounted (else the test is skipped)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        out = subprocess.run([sys.executable, "-m", "vegplan", *RUN, "--no-plot", "--json", "--record",
                              str(mnt / "run.mcap"), "--beliefs", str(mnt / "b.json")],
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 4, out.stderr
        assert json.loads(out.stdout)["reached"] is True
        assert "No space left on device" in out.stderr and len(out.stderr.strip().splitlines()) == 1
        assert (mnt / "b.json").exists() and sorted(os.listdir(mnt)) == ["b.json"]
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


@pytest.mark.parametrize("delay_s", [0.25, 0.45])
def test_ctrl_c_during_start_up_is_one_line_and_exit_130(delay_s, tmp_path):
    """``import vegplan`` is lazy, so ``vegplan``'s own handler is in place within a few tens of
    milliseconds: an interrupt while the scenario, the registry or the planner load is exit 130."""
    import signal
    import subprocess
    import sys
    import time

    p = subprocess.Popen([sys.executable, "-m", "vegplan", "run", "--sim", "kinematic", "--no-plot", "-q"],
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # as from a terminal
    time.sleep(delay_s)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert "Traceback" not in err, err
    # 130 and one line; or, rarely, the interpreter's own start-up or shutdown took the signal
    # (killed by it: nothing printed, or the one line already out)
    assert p.returncode in (130, -signal.SIGINT), (p.returncode, err)
    assert err.strip() in ("vegplan: interrupted", "") and (err.strip() or p.returncode != 130)


def test_an_interrupt_swallowed_by_a_c_callback_still_ends_the_command_quietly():
    """Python loses a KeyboardInterrupt raised inside a ctypes callback (numba's compiler calls back
    so): printed as "Exception ignored", and the command ran on. The CLI's guard counts the
    interrupt, keeps it quiet, and raises it at the next safe point."""
    import subprocess
    import sys

    code = """if True:
        import ctypes, os, signal
        from vegplan.cli.common import interrupt_guard, check_interrupted
        def cb():
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10000):
                pass
        with interrupt_guard() as g:
            ctypes.CFUNCTYPE(None)(cb)()
            print("swallowed", g.interrupted)
            try:
                check_interrupted()
            except KeyboardInterrupt:
                print("raised")
        print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    """
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.split() == ["swallowed", "True", "raised", "True"], (r.stdout, r.stderr)
    assert r.stderr == ""


def test_plot_and_no_plot_together_are_refused(tmp_path, monkeypatch, capsys):
    """``--plot FILE --no-plot`` wrote nothing and said nothing; it is one usage line, and
    without either the default picture is written."""
    monkeypatch.chdir(tmp_path)
    assert main(RUN + ["--plot", "a.png", "--no-plot"]) == 2
    assert one_error_line(capsys) == "vegplan: error: --plot a.png and --no-plot together: give one"
    assert not list(tmp_path.iterdir())
    assert main(RUN + ["--time-limit", "5"]) in (0, 1)
    assert (tmp_path / "mission.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
