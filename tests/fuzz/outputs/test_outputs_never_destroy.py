"""Outputs never destroy what they name. Every output option of every command, given what a
hostile or careless user gives (a device, a FIFO, a socket, a folder, a symbolic link to one of
them, an empty name, an input of the same run through a symbolic or a hard link, two outputs on
one file), is refused before anything runs: exit 2, one line naming the option, and what it
named is untouched (the same kind of file, the same inode, the same bytes). A recording into a
symbolic link lands where the link points."""

from __future__ import annotations

import os
import shutil
import socket
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vegplan._io import atomic_write, check_outputs, inputs_read, read_input
from vegplan.errors import OutputFileError, VegplanError

from ..hostile import COUNTS, cli, examples, user_error

GEO = Path(__file__).resolve().parents[2] / "data" / "geo"
RUN = ["run", "boxed_in", "--sim", "kinematic", "-q"]


def _snapshot(path: Path) -> tuple:
    st = os.lstat(path)
    body = path.read_bytes() if stat.S_ISREG(st.st_mode) else None
    return stat.S_IFMT(st.st_mode), st.st_ino, body, os.readlink(path) if stat.S_ISLNK(st.st_mode) else None


def _hostile_targets(tmp: Path, suffix: str) -> dict[str, Path]:
    """The things a careless user names as an output file: each made for real."""
    out = {}
    fifo = tmp / f"fifo{suffix}"
    os.mkfifo(fifo)
    out["a FIFO"] = fifo
    sock_path = tmp / f"sock{suffix}"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock_path))
    s.close()
    out["a socket"] = sock_path
    folder = tmp / f"folder{suffix}"
    folder.mkdir()
    (folder / "keep").write_text("keep")
    out["a folder"] = folder
    for kind, target in list(out.items()):
        link = tmp / f"link-to-{target.stem}{suffix}"
        link.symlink_to(target)
        out[f"a symbolic link to {kind}"] = link
    dev = tmp / f"devlink{suffix}"
    dev.symlink_to("/dev/null")
    out["a symbolic link to /dev/null"] = dev
    return out


# every output option of every command that names a file, and what else the command needs
FILE_OUTPUTS = [
    (RUN + ["--no-plot"], "--beliefs", ".json"),
    (RUN, "--plot", ".png"),
    (RUN + ["--no-plot"], "--record", ".mcap"),
    (["run", str(GEO / "geo_field.toml"), "--sim", "kinematic", "-q", "--no-plot"], "--geojson", ".json"),
    (["plan", "boxed_in"], "--plot", ".png"),
]


@pytest.mark.parametrize("argv, flag, suffix", FILE_OUTPUTS, ids=[f"{a[0]} {f}" for a, f, _ in FILE_OUTPUTS])
def test_no_output_option_replaces_what_is_not_a_regular_file(tmp_path, argv, flag, suffix):
    for kind, target in _hostile_targets(tmp_path, suffix).items():
        before = {p: _snapshot(p) for p in tmp_path.iterdir()}
        COUNTS["non-regular output targets generated"] += 1
        code, out, err = cli(*argv, flag, str(target))
        assert user_error(code, out, err, flag), (kind, code, err)
        assert {p: _snapshot(p) for p in tmp_path.iterdir()} == before, kind  # nothing replaced, nothing added
        COUNTS["non-regular output targets refused untouched"] += 1


def test_dev_null_is_never_replaced_even_as_root(tmp_path):
    """As root, a rename over /dev/null replaces the device node by a regular file."""
    before = os.stat("/dev/null")
    for argv, flag, _ in FILE_OUTPUTS:
        code, out, err = cli(*argv, flag, "/dev/null")
        assert user_error(code, out, err, flag), (flag, err)
    with pytest.raises(OutputFileError, match="cannot write /dev/null: it is a device"):
        atomic_write("/dev/null", lambda fh: fh.write(b"x"))
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino and after.st_rdev == before.st_rdev


@pytest.mark.parametrize("argv, flag", [(RUN + ["--no-plot"], "--record"), (RUN + ["--no-plot"], "--beliefs"),
                                        (RUN, "--plot"), (RUN + ["--no-plot"], "--geojson"), (["plan", "boxed_in"], "--plot"),
                                        (["export", "boxed_in"], "-o"), (["bench", "boxed_in", "--seeds", "1"], "--out"),
                                        (["generate"], "OUT")])
def test_an_empty_output_name_is_an_error_not_ignored(tmp_path, monkeypatch, argv, flag):
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(*argv, *([flag] if flag.startswith("-") else []), "")  # generate's OUT is positional
    assert user_error(code, out, err, flag), err
    assert list(tmp_path.iterdir()) == []


def _geo_copy(tmp: Path) -> Path:
    for f in GEO.iterdir():
        shutil.copy(f, tmp / f.name)
    return tmp / "geo_field.toml"


@pytest.mark.parametrize("how", ["same name", "symbolic link", "hard link", "dot path"])
def test_an_output_over_an_input_of_the_same_run_is_refused(tmp_path, how):
    scenario = _geo_copy(tmp_path)
    veg = tmp_path / "geo_field.geojson"
    name = {"same name": veg, "symbolic link": tmp_path / "l.json", "hard link": tmp_path / "h.json",
            "dot path": tmp_path / "." / "geo_field.geojson"}[how]
    if how == "symbolic link":
        name.symlink_to(veg)
    elif how == "hard link":
        os.link(veg, name)
    before = {p: _snapshot(p) for p in tmp_path.iterdir()}
    base = ["run", str(scenario), "--sim", "kinematic", "-q", "--no-plot"]
    cases = [("--geojson", [str(name)]), ("--beliefs", [str(name)]),  # the scenario's own GeoJSON
             ("--geojson", [str(scenario)])]
    for flag, value in cases:
        COUNTS["outputs over an input generated"] += 1
        code, out, err = cli(*base, flag, *value)
        assert user_error(code, out, err, flag) and "reads" in err, (how, flag, err)
        COUNTS["outputs over an input refused"] += 1
    assert {p: _snapshot(p) for p in tmp_path.iterdir()} == before


def test_an_output_over_the_belief_file_read_is_refused_but_beliefs_rewrite_it(tmp_path):
    b = tmp_path / "b.json"
    code, _, err = cli(*RUN, "--no-plot", "--beliefs", str(b))
    assert code == 0, err
    os.link(b, tmp_path / "hard.json")
    before = _snapshot(b)
    code, out, err = cli("run", str(_geo_copy(tmp_path)), "--sim", "kinematic", "-q", "--no-plot",
                         "--beliefs", str(b), "--geojson", str(tmp_path / "hard.json"))
    assert user_error(code, out, err, "--geojson"), err
    assert _snapshot(b) == before
    code, out, err = cli("plan", "boxed_in", "--beliefs", str(b), "--plot", str(tmp_path / "x.png"))
    assert code == 0, err


def test_export_never_writes_two_of_its_files_to_one(tmp_path):
    out = tmp_path / "out"
    code, _, err = cli("export", "boxed_in", "-o", str(out))
    assert code == 0, err
    params = out / "nav2_params.yaml"
    (out / "m2.yaml").symlink_to("nav2_params.yaml")  # the map YAML of --name m2 is the parameter file
    os.link(params, out / "m3.pgm")  # the map image of --name m3 is the parameter file
    before = {p: _snapshot(p) for p in out.iterdir()}
    for name, needle in (("nav2_params", "parameter file"), ("m2", "one file"), ("m3", "one file")):
        code, stdout, err = cli("export", "boxed_in", "-o", str(out), "--name", name)
        assert code == 2 and stdout == "" and err.count("\n") == 1 and needle in err, (name, err)
    base = tmp_path / "base.yaml"
    shutil.copy(params, base)
    code, stdout, err = cli("export", "boxed_in", "-o", str(tmp_path), "--name", "base", "--nav2-params", str(base))
    assert code == 2 and "reads" in err, err
    assert {p: _snapshot(p) for p in out.iterdir()} == before and base.read_bytes() == params.read_bytes()


def test_learn_never_writes_over_a_bag(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "bridges"))
    from bagdrives import straight_drive, write_bag  # tests/bridges/bagdrives.py

    bag = write_bag(tmp_path / "drive.bag", straight_drive(), storage="ros1")  # one file
    before = _snapshot(bag)
    code, out, err = cli("learn", str(bag), "--scenario", "field", "--beliefs", str(bag))
    assert user_error(code, out, err, "--beliefs") and "bag" in err, err
    folder = write_bag(tmp_path / "rosbag", straight_drive(), storage="sqlite3")  # a rosbag2 folder
    listing = sorted(p.name for p in folder.iterdir())
    code, out, err = cli("learn", str(folder), "--scenario", "field", "--plot", str(folder / "p.png"))
    assert user_error(code, out, err, "--plot") and "inside" in err, err
    assert _snapshot(bag) == before and sorted(p.name for p in folder.iterdir()) == listing


def test_check_outputs_in_the_library(tmp_path):
    f = tmp_path / "in.json"
    f.write_text("{}")
    with inputs_read() as inputs:
        read_input(f, "belief file")
    assert [(i.what, i.path) for i in inputs] == [("belief file", str(f))]
    with pytest.raises(VegplanError, match="is the belief file"):
        check_outputs({"--x": f}, inputs=inputs)
    check_outputs({"--beliefs": f}, inputs=inputs, rewrites={"--beliefs": "belief file"})  # read, written back
    with pytest.raises(VegplanError, match="is the belief file"):  # only the kind of input it rewrites
        check_outputs({"--beliefs": f}, inputs=inputs, rewrites={"--beliefs": "GeoJSON file"})
    with pytest.raises(VegplanError, match="name one file"):
        check_outputs({"--a": tmp_path / "n.json", "--b": tmp_path / "sub" / ".." / "n.json"})
    read_input(f)  # outside the context: not recorded
    assert len(inputs) == 1


@pytest.mark.parametrize("kind", ["folder", "file"])
def test_a_recording_into_a_symbolic_link_lands_where_it_points(tmp_path, kind):
    real = tmp_path / "elsewhere"
    real.mkdir()
    if kind == "folder":
        (real / "bag").mkdir()
        link, target = tmp_path / "bag-link", real / "bag"
        link.symlink_to(target)
        arg = str(link) + "/"
    else:
        link, target = tmp_path / "run.mcap", real / "real.mcap"
        target.write_bytes(b"old")
        link.symlink_to(target)
        arg = str(link)
    code, out, err = cli(*RUN, "--no-plot", "--record", arg)
    assert code == 0, err
    assert link.is_symlink() and os.readlink(link) == str(target)  # the link stays
    if kind == "folder":
        assert sorted(p.name for p in target.iterdir()) == ["bag-link_0.mcap", "metadata.yaml"]
        assert (target / "bag-link_0.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
    else:
        assert target.read_bytes()[:8] == b"\x89MCAP0\r\n"
    leftovers = [p for p in [*tmp_path.iterdir(), *real.iterdir()] if p.name.endswith(".tmp")]
    assert leftovers == []


def _start(tmp_path: Path, *extra: str) -> subprocess.Popen:
    """``vegplan run`` in a process, returned once vegplan's first line has run (its SIGTERM
    handler is in place: before it, the interpreter's start-up takes the signal)."""
    import time

    p = subprocess.Popen([sys.executable, "-m", "vegplan", "run", "field", "--sim", "kinematic", "-q", "--no-plot",
                          "--record", "run.mcap", "--beliefs", "b.json", *extra], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and p.poll() is None:
        caught = next(int(line.split()[1], 16) for line in Path(f"/proc/{p.pid}/status").read_text().splitlines()
                      if line.startswith("SigCgt:"))
        if caught >> (15 - 1) & 1:
            break
        time.sleep(0.002)
    return p


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.6, 1.2, 1.8])
def test_sigterm_cleans_up_as_sigint_does(tmp_path, delay_s):
    """systemd, docker and ros2 launch stop a program with SIGTERM: the temporary recording is
    removed (as on Ctrl-C), nothing half-written is left, one line, exit 143."""
    import signal
    import time

    from vegplan.beliefs import BeliefDB

    for sig in (signal.SIGINT, signal.SIGTERM):
        d = tmp_path / sig.name
        d.mkdir()
        p = _start(d)
        time.sleep(delay_s)
        p.send_signal(sig)
        out, err = p.communicate(timeout=120)
        left = sorted(x.name for x in d.iterdir())
        if p.returncode == -sig and not err:  # taken in the interpreter's shutdown: the mission had ended
            assert left == ["b.json", "run.mcap"], (sig, left)
        elif p.returncode != 0:
            assert p.returncode == (143 if sig == signal.SIGTERM else 130), (p.returncode, err)
            assert err.strip() == ("vegplan: terminated" if sig == signal.SIGTERM else "vegplan: interrupted"), err
        # no temporary file; what is there is complete (the recording is renamed into place first)
        assert left in ([], ["run.mcap"], ["b.json", "run.mcap"]), (sig, left)
        if "run.mcap" in left:
            data = (d / "run.mcap").read_bytes()
            assert data[:8] == data[-8:] == b"\x89MCAP0\r\n"
        if "b.json" in left:
            BeliefDB.load(d / "b.json")
    COUNTS["SIGTERM at a random moment cleaned as SIGINT"] += 1


def test_an_interrupt_in_the_first_50_ms_gives_no_traceback_from_vegplan(tmp_path):
    """Until vegplan's own code runs, the interpreter's start-up may take the signal (killed by
    it, or its site module's traceback); from the first line of vegplan on, no traceback."""
    import signal
    import time

    import vegplan

    ours = (str(Path(vegplan.__file__).parent) + os.sep, "vegplan_entry")
    script = Path(sys.executable).parent / "vegplan"
    argv = [str(script)] if script.exists() else [sys.executable, "-m", "vegplan"]
    for i in range(12):
        p = subprocess.Popen([*argv, "run", "--sim", "kinematic", "--no-plot", "-q"], cwd=tmp_path,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        sig = (signal.SIGINT, signal.SIGTERM)[i % 2]
        time.sleep(i * 0.0045)
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
        frames = [line for line in err.splitlines() if line.strip().startswith("File ")]
        # the entry module's own imports, before main() installs the handler, are still the
        # interpreter's start-up: a signal pending from it is raised at their first bytecode
        startup = [f for f in frames if "vegplan_entry" in f and f.rstrip().endswith("in <module>")]
        assert not [f for f in frames if any(o in f for o in ours) and f not in startup], err
        if p.returncode == 128 + sig:  # vegplan's handler took it: one line
            assert err.strip() == ("vegplan: interrupted" if sig == signal.SIGINT else "vegplan: terminated"), err
        else:  # the interpreter's start-up took it, before vegplan's first line: killed by it
            assert p.returncode in (-sig, 1), (p.returncode, err)
        COUNTS["interrupts in the first 50 ms without a traceback of vegplan"] += 1


_names = st.lists(st.sampled_from(["a", "/", ".", "..", " ", "\n", "\0", "\udcff", "é", "x" * 200, "*", "~"]),
                  max_size=6).map("".join)


@examples(200)
@given(st.dictionaries(st.sampled_from(["--a", "--b", "--c"]), _names, min_size=1, max_size=3))
def test_check_outputs_refuses_in_one_line_or_accepts_any_name(tmp_path_factory, outputs):
    """Whatever names a careless user types, the check refuses them with a one-line error or
    accepts them; it never fails with an error of the system's (a name too long, a NUL byte, a
    name the file system cannot encode)."""
    d = tmp_path_factory.mktemp("o")
    cwd = os.getcwd()
    os.chdir(d)
    try:
        check_outputs(outputs, folders={"--c"}, inputs=[("bag", str(d))])
        COUNTS["generated output names accepted"] += 1
    except VegplanError as e:
        assert "\n" not in str(e).strip() or "\n" in "".join(outputs.values()), str(e)
        COUNTS["generated output names refused in one line"] += 1
    finally:
        os.chdir(cwd)
