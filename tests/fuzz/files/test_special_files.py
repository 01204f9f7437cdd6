"""Files that cannot be input files (a FIFO, a device, a folder, a sparse file larger than the cap,
a path with a NUL byte) are refused by every reader before it reads: scenarios, belief files,
GeoJSON.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from vegplan.beliefs import BeliefDB, BeliefFileError
from vegplan.errors import ScenarioError
from vegplan.scenario import read_geojson_obstacles

from ..hostile import COUNTS


@pytest.fixture
def special_paths(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:  # sparse: 300 MiB on paper, nothing on disk
        fh.truncate(300 * 2**20)
    folder = tmp_path / "dir.toml"
    folder.mkdir()
    return {"FIFO": fifo, "a device": Path("/dev/zero"), "larger than": big, "folder": folder,
            "NUL": str(tmp_path / "a\x00b.toml")}


def test_special_files_are_refused_before_reading(special_paths):
    from vegplan.scenario import load_scenario

    for needle, path in special_paths.items():
        COUNTS["special input files generated"] += 3
        with pytest.raises(ScenarioError, match=needle):
            load_scenario(path)
        with pytest.raises(BeliefFileError, match=needle):
            BeliefDB.load(path)
        with pytest.raises(ScenarioError, match=needle):
            read_geojson_obstacles(path, ["grass"])
        COUNTS["special input files refused cleanly"] += 3
