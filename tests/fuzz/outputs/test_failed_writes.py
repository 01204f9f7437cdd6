"""Outputs that cannot be written: a full disk, a missing or unmakeable folder, a symlink, the
temporary of a killed writer. The error names the target (never the temporary), nothing
half-written is left, and a result already computed is still printed (exit 4); pictures stay
bounded in size whatever the map's aspect ratio.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from vegplan.scenario import parse_scenario

from ..hostile import COUNTS, base_scenario, cli, user_error


def test_a_failed_plot_still_prints_the_result_and_exits_4(monkeypatch, tmp_path):
    import errno

    import vegplan._io as io_mod

    real_fsync = os.fsync

    def full_disk(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(io_mod.os, "fsync", full_disk)
    png = tmp_path / "p.png"
    code, out, err = cli("plan", "boxed_in", "--plot", str(png))
    monkeypatch.setattr(io_mod.os, "fsync", real_fsync)
    assert code == 4 and "status     exact" in out and "picture" not in out
    assert err.count("\n") == 1 and f"cannot write {png}: No space left on device" in err
    assert list(tmp_path.iterdir()) == []  # no half-written picture, no temporary left behind


def test_write_failures_name_the_target_not_the_temporary(tmp_path):
    from vegplan._io import atomic_write
    from vegplan.errors import OutputFileError

    target = tmp_path / "no-such-dir" / "beliefs.json"
    with pytest.raises(OutputFileError) as e:
        atomic_write(target, lambda fh: fh.write(b"x"))
    assert str(e.value).startswith(f"cannot write {target}:") and ".tmp" not in str(e.value)
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputFileError, match=f"cannot write {tmp_path / 'd'}"):
        atomic_write(tmp_path / "d", lambda fh: fh.write(b"x"))
    assert [p.name for p in tmp_path.iterdir()] == ["d"]


def test_figure_size_is_bounded_whatever_the_aspect_ratio(tmp_path):
    import struct

    from vegplan.costs import GridCostField
    from vegplan.plot.mission import plot_plan

    d = base_scenario()
    d.update(bounds={"xmin": 0.0, "ymin": 0.0, "xmax": 1.0, "ymax": 2000.0}, resolution=1.0,
             start={"x": 0.5, "y": 0.5}, goal={"x": 0.5, "y": 1999.0}, obstacles=[])
    s = parse_scenario(d, "tall.toml")
    png = tmp_path / "tall.png"
    plot_plan(png, s, GridCostField(np.zeros(s.grid_shape)), [])
    width, height = struct.unpack(">II", png.read_bytes()[16:24])
    assert width * height < 4000 * 4000, (width, height)


def test_an_atomic_write_follows_a_symlink_and_leaves_no_temporary_of_a_dead_writer(tmp_path):
    from vegplan._io import atomic_write

    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    orphan = tmp_path / ".real.json.999999999.abcd.tmp"  # a writer killed mid-write
    orphan.write_text("half")
    atomic_write(link, lambda fh: fh.write(b"new"))
    assert link.is_symlink() and real.read_text() == "new" and not orphan.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "real.json"]


@pytest.mark.parametrize("target", ["file/sub", "/proc/no/such", "n" * 300, "a\0b", "/dev/null"])
def test_export_to_a_folder_that_cannot_be_made_is_one_line(tmp_path, target):
    (tmp_path / "file").write_text("x")
    path = target if target.startswith("/") else str(tmp_path / target)
    COUNTS["export hostile output folders generated"] += 1
    code, out, err = cli("export", "boxed_in", "-o", path)
    assert user_error(code, out, err, "-o"), err
    COUNTS["export hostile output folders refused in one line"] += 1
