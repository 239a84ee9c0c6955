"""Masks of a moving 2-D obstacle: the full recompute of before beside the footprint runs.

One obstacle of radius R cells (a 30-gon disc, or an L-shape with a square
hole) on a 1024 x 1024 grid (1 m cells) moves a small step per call (0.3
cells, 0.5 degree).  Per call, median ms over ``--calls`` calls:

* ``old diff``: the previous ``mask_changes`` arithmetic, every cell of the
  moved footprint listed by the row scanline (``scanline_keys``), sorted, and
  old against new by ``searchsorted``;
* ``new diff``: the footprint's column runs (``footprint_runs``), entered and
  left found run against run (``run_changes``) and listed;
* ``numba diff``: the same runs and changes by the numba kernels the moving
  masks use now (``_footprint_kernels``: ``footprint_runs_numba``,
  ``run_change_cells``);
* ``old total`` / ``new total``: the same plus what ``mask_changes`` returns on
  top (the new footprint's cells and the CSR masks, both copies ∝ the area);
  ``new total`` is ``MovingObstacles.mask_changes`` itself.

The diffs should grow about as R^2 (old) and R (new)::

    python benchmarks/moving_masks.py
    python benchmarks/moving_masks.py --radii 8 64 --calls 20 --shape disc
"""

import argparse
import time

import numpy as np


def _shape(kind, R, centre):
    import shapely

    if kind == "disc":
        t = np.linspace(0, 2 * np.pi, 30, endpoint=False)
        return shapely.Polygon(np.column_stack([np.cos(t), np.sin(t)]) * R + centre)
    c = np.asarray(centre, dtype=float)
    ring = np.array([[-1, -1], [1, -1], [1, 0], [0, 0], [0, 1], [-1, 1]]) * R + c
    hole = np.array([[-0.7, -0.7], [-0.3, -0.7], [-0.3, -0.3], [-0.7, -0.3]]) * R + c
    return shapely.Polygon(ring, [hole])


def _members(a, b):
    """``(len(a),)`` bool: which of the sorted ``a`` are in the sorted ``b`` (the membership
    test the previous ``mask_changes`` used; the package no longer has it)."""
    if b.size == 0:
        return np.zeros(a.size, dtype=bool)
    i = np.minimum(np.searchsorted(b, a), b.size - 1)
    return b[i] == a


def _median_ms(fn, calls):
    out = []
    for n in range(calls):
        t = time.perf_counter()
        fn(n)
        out.append(1e3 * (time.perf_counter() - t))
    return float(np.median(out))


def _step(variant, moving, grid):
    """One call of ``variant`` on obstacle 0 of ``moving``: ``fn(n)`` moves it to t = n."""
    from descswarm_geo.geometry._footprint import (
        expand_runs,
        footprint_runs,
        run_changes,
        scanline_keys,
    )
    moving.mask_changes(grid)
    st = moving._grid_state(grid)
    cells, runs = [st.moving_cells[0]], [st.moving_runs[0]]

    def old(n, total):
        moving.set_time(float(n))
        new = scanline_keys(moving._moved_edges([0], moving.poses()[[0]]), grid)
        came, went = new[~_members(new, cells[0])], cells[0][~_members(cells[0], new)]
        cells[0] = new
        if total:
            st.moving_cells[0] = new
            moving._assemble(grid, st)
        return came, went

    def new(n):
        moving.set_time(float(n))
        s, e = footprint_runs(moving._moved_edges([0], moving.poses()[[0]]), grid)
        came, went = (expand_runs(*r) for r in run_changes(s, e, *runs[0]))
        runs[0] = (s, e)
        return came, went

    def fast(n):
        from descswarm_geo.geometry._footprint_kernels import (
            footprint_runs_numba,
            run_change_cells,
        )

        moving.set_time(float(n))
        s, e = footprint_runs_numba(moving._moved_edges([0], moving.poses()[[0]]), grid)
        came, went, _ = run_change_cells(s, e, *runs[0])
        runs[0] = (s, e)
        return came, went

    def full(n):
        moving.set_time(float(n))
        return moving.mask_changes(grid)

    return {"old diff": lambda n: old(n, False), "new diff": new, "numba diff": fast,
            "old total": lambda n: old(n, True), "new total": full}[variant]


def measure(kind, R, calls):
    """Median ms per call ``(old diff, new diff, numba diff, old total, new total)`` for one
    obstacle."""
    from descswarm_geo.geometry.motion import ConstantVelocity
    from descswarm_geo.geometry.moving import MovingObstacles
    from descswarm_geo.geometry.planar import PolygonObstacles
    from descswarm_geo.grid import Grid

    grid = Grid.from_bounds([[0, 0], [1024, 1024]], 1.0)
    geom = _shape(kind, R, (300.0, 300.0))
    law = ConstantVelocity(np.array([300.0, 300.0]), velocity=np.array([0.3, 0.2]),
                           yaw_rate=np.radians(0.5))
    result = []
    for variant in ("old diff", "new diff", "numba diff", "old total", "new total"):
        fn = _step(variant, MovingObstacles(PolygonObstacles([geom]), [law]), grid)
        fn(1)  # warm up
        result.append(_median_ms(lambda n, fn=fn: fn(n + 2), calls))
    return result


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--radii", type=int, nargs="+", default=[8, 32, 128, 256],
                   help="obstacle radii in cells")
    p.add_argument("--shape", choices=("disc", "L", "both"), default="both")
    p.add_argument("--calls", type=int, default=50, help="timed calls per variant")
    a = p.parse_args(argv)
    kinds = ["disc", "L"] if a.shape == "both" else [a.shape]
    print(f"{'shape':6} {'R':>5} {'old diff':>9} {'new diff':>9} {'ratio':>6} {'numba diff':>10} "
          f"{'old total':>10} {'new total':>10} {'ratio':>6}   (ms per call)")
    for kind in kinds:
        for R in a.radii:
            od, nd, fd, ot, nt = measure(kind, R, a.calls)
            print(f"{kind:6} {R:5d} {od:9.3f} {nd:9.3f} {od / nd:6.1f} {fd:10.3f} "
                  f"{ot:10.3f} {nt:10.3f} {ot / nt:6.1f}")


if __name__ == "__main__":
    main()
