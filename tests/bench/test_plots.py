"""The pictures of a sweep are written (valid PNGs of a sensible size, atomically)."""

import numpy as np
import pytest

import vegplan
from vegplan.bench import BenchRequest, ResultStore, RunTask, parse_planners, run_sweep


def _png(path):
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
    return img


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    s = vegplan.load_scenario("resistance_zone")
    tasks = [RunTask(k, s) for k in BenchRequest((s.name,), parse_planners("astar,dstar_lite"), seeds=2).expand()]
    tasks += [RunTask(k, s) for k in BenchRequest((s.name,), parse_planners("astar,dstar_lite"), "mission", seeds=2,
                                                  baselines=("learning", "prior-only")).expand()]
    with ResultStore(out) as st:
        run_sweep(tasks, st)
        return s, list(st.records())


def test_plot_sweep_writes_every_picture(tmp_path, records):
    from vegplan.plot.bench import plot_sweep

    s, recs = records
    files = plot_sweep(tmp_path, recs, {s.name: s})
    assert sorted(p.name for p in files) == sorted(["boxes-query.png", "boxes-mission.png", "paths-resistance_zone.png",
                                                    "paths-resistance_zone-mission.png", "regret.png",
                                                    "beliefs-resistance_zone.png"])
    for p in files:
        _png(p)
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # atomic: no leftovers


def test_paths_picture_draws_each_planner(tmp_path, records):
    """Drawing the same paths twice gives the same picture, and a picture without paths differs."""
    from vegplan.plot.bench import plot_paths

    s, recs = records
    q = [r for r in recs if r.key.mode == "query"]
    plot_paths(tmp_path / "a.png", s, q, seed=0, title="t")
    plot_paths(tmp_path / "b.png", s, q, seed=0, title="t")
    plot_paths(tmp_path / "none.png", s, [], seed=0, title="t")
    a, b, none = (_png(tmp_path / n) for n in ("a.png", "b.png", "none.png"))
    assert np.array_equal(a, b)
    assert a.shape != none.shape or not np.array_equal(a, none)


def test_beliefs_picture_needs_learning_missions(tmp_path, records):
    from vegplan.plot.bench import plot_beliefs

    s, recs = records
    plot_beliefs(tmp_path / "b.png", recs, s.name)
    _png(tmp_path / "b.png")
