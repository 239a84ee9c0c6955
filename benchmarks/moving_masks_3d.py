"""3-D moving-obstacle masks: the posed box's cells tested vs column runs (issue 12).

Times, for an icosphere of radius R = 4, 8, 16, 32 cells at a pose with yaw
and sub-cell offsets, the mask of one moving mesh obstacle computed

* ``old``: :func:`descswarm_geo.geometry.moving.posed_box_cells`, the path
  of ``mask_changes`` before the column runs (every cell centre of the posed
  bounding box moved into the map frame and tested by ``contains``: work of
  the box's volume, ~R^3);
* ``new``: :func:`descswarm_geo.geometry._posed_mesh.posed_mask_runs` (the
  column count on the moved triangles, z-runs from the crossing events: work
  of the surface, ~R^2, plus a term in the number of faces);

median of ``--repeat`` calls after a warm-up, with the ratio, and checks that
both give the same cells::

    python benchmarks/moving_masks_3d.py
    python benchmarks/moving_masks_3d.py --radii 8 32 64 --subdivisions 4
"""

import argparse
import itertools

import numpy as np
from _timing import median_ms


def bench_one(R, a):
    from descswarm_geo.geometry._footprint import expand_runs
    from descswarm_geo.geometry._posed_mesh import posed_mask_cells, posed_mask_runs
    from descswarm_geo.geometry.mesh import MeshObstacles, sphere
    from descswarm_geo.geometry.motion import ConstantVelocity
    from descswarm_geo.geometry.moving import MovingObstacles, posed_box_cells
    from descswarm_geo.grid import Grid

    h = 1.0  # cell width: R is in cells
    grid = Grid.from_bounds([[-R - 3.0] * 3, [R + 3.0] * 3], h)
    ref = np.zeros(3)
    obs = MeshObstacles([sphere(ref, R, subdivisions=a.subdivisions)])
    pose = np.array([0.37, -0.21, 0.13, 0.3])
    law = ConstantVelocity(ref, velocity=pose[:3], yaw_rate=pose[3])
    moving = MovingObstacles(obs, [law], t=1.0)
    pose = moving.poses()[0]
    box = obs.bounds()[0]
    old = posed_box_cells(obs, box, grid, ref, pose)
    same = np.array_equal(old, posed_mask_cells(obs, 0, grid, ref, pose))
    # and what mask_changes uses
    same = same and np.array_equal(old, expand_runs(*moving._runs_at(0, grid, pose)))
    ms_old = median_ms(lambda: posed_box_cells(obs, box, grid, ref, pose), a.repeat)[0]
    ms_new = median_ms(lambda: posed_mask_runs(obs, 0, grid, ref, pose), a.repeat)[0]
    runs = len(posed_mask_runs(obs, 0, grid, ref, pose)[0])
    print(f"R = {R:3d} cells: {old.size:8d} cells in {runs:6d} runs, old {ms_old:9.2f} ms, "
          f"new {ms_new:8.2f} ms, old / new {ms_old / ms_new:6.1f}x, same cells: {same}")
    return {"R": R, "cells": int(old.size), "runs": runs, "old_ms": ms_old, "new_ms": ms_new,
            "same": bool(same)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--radii", type=int, nargs="+", default=[4, 8, 16, 32])
    p.add_argument("--subdivisions", type=int, default=3, help="icosphere subdivisions (0..6)")
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args(argv)
    print(f"icosphere, {20 * 4 ** a.subdivisions} faces, cell width 1, pose (0.37, -0.21, 0.13, "
          f"yaw 0.3)")
    rows = [bench_one(R, a) for R in a.radii]
    for prev, row in itertools.pairwise(rows):
        f = row["R"] / prev["R"]
        print(f"R x{f:g}: old x{row['old_ms'] / prev['old_ms']:.1f}, "
              f"new x{row['new_ms'] / prev['new_ms']:.1f}")
    return rows


if __name__ == "__main__":
    main()
