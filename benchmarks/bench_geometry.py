"""Geometry benchmarks: the shapely raster against rasterising with FCL (the oracle), and oriented
footprint queries per second through FCL's broad-phase manager, on the built-in ``field``.

    python benchmarks/bench_geometry.py
"""

from __future__ import annotations

import time

import numpy as np

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md

from vegplan import load_scenario
from vegplan.geometry import CollisionWorld, obstacle_cells


def main() -> None:
    s = load_scenario("field")
    polys = [o.polygon for o in s.obstacles]
    shape, res, origin, radius = s.grid_shape, s.resolution, s.origin, s.footprint_radius
    t = time.perf_counter()
    cells = obstacle_cells(polys, shape, res, origin, radius)
    t_raster = time.perf_counter() - t
    world = CollisionWorld(polys)
    # FCL raster of a sample of cells, scaled to the whole grid
    rng = np.random.default_rng(0)
    n_cells = shape[0] * shape[1]
    sample = rng.choice(n_cells, 5000, replace=False)
    t = time.perf_counter()
    for k in sample:
        r, c = divmod(int(k), shape[1])
        world.disk_overlapping(origin[0] + (c + 0.5) * res, origin[1] + (r + 0.5) * res, radius)
    t_fcl = (time.perf_counter() - t) * n_cells / sample.size
    poses = np.column_stack([rng.uniform(0, 40, 20000), rng.uniform(0, 30, 20000), rng.uniform(-3.14, 3.14, 20000)])
    t = time.perf_counter()
    hits = sum(1 for x, y, a in poses if world.overlapping(x, y, a))
    t_q = time.perf_counter() - t
    print(f"raster of {len(polys)} obstacles on {shape[0]} x {shape[1]} cells: shapely {t_raster * 1e3:.1f} ms, "
          f"FCL cell by cell ~{t_fcl * 1e3:.0f} ms: {t_fcl / t_raster:.0f}x slower "
          f"({sum(c.size for c in cells)} obstacle cells)")
    print(f"oriented Husky footprint queries: {len(poses) / t_q / 1e3:.0f}k per second "
          f"({hits / len(poses):.0%} of random poses overlap an obstacle)")


if __name__ == "__main__":
    with _results.recorded("bench_geometry"):
        main()
