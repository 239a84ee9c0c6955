"""Footprints as runs (geometry/_footprint.py): the runs hold exactly the cells of the row
scanline (the rasterisation rule of the moving masks), and the run set operations are the set
operations on the cells they cover."""

import numpy as np
import shapely
import shapely.affinity
from hypothesis import given, settings
from hypothesis import strategies as hs

from descswarm_geo.geometry._footprint import (
    expand_runs,
    footprint_runs,
    run_changes,
    scanline_keys,
)
from descswarm_geo.geometry._footprint_kernels import footprint_runs_numba, run_change_cells
from descswarm_geo.geometry.moving import _edges
from descswarm_geo.grid import Grid
from tests import strategies as st

# small grids, not square (nx != ny catches a swapped index), some cut through the shapes
GRIDS = [Grid.from_bounds([[-30, -20], [25, 30]], 1.0),
         Grid.from_bounds([[-12, -12], [12, 10]], 0.5),
         Grid.from_bounds([[-50, -50], [50, 50]], 2.5)]


def _moved(geom, pose):
    c = geom.centroid.coords[0]
    g = shapely.affinity.rotate(geom, pose[2], origin=c, use_radians=True)
    return shapely.affinity.translate(g, pose[0], pose[1])


def _check_runs(geoms, grid):
    edges = [_edges(g) for g in geoms]
    starts, stops = footprint_runs(edges, grid)
    # sorted, disjoint, merged, non-empty runs
    assert np.all(stops > starts) and np.all(starts[1:] > stops[:-1])
    cells = expand_runs(starts, stops)
    G = grid.size
    ref = np.unique(scanline_keys(edges, grid))
    b, c = np.divmod(ref, G)
    assert np.array_equal(cells, b * (G + 1) + c)
    # the numba kernel the moving masks use: the same runs, bit for bit
    fast = footprint_runs_numba(edges, grid)
    assert np.array_equal(fast[0], starts) and np.array_equal(fast[1], stops)


@settings(max_examples=40)
@given(geoms=hs.lists(st.polygons(), min_size=1, max_size=2),
       pose=st.obstacle_poses(2), which=hs.integers(0, len(GRIDS) - 1))
def test_footprint_runs_are_the_row_scanline_cells(geoms, pose, which):
    # the masks' rasterisation rule (cell centre inside, half-open vertex rule, interval ends
    # in): the column runs list exactly the row scanline's cells, holes and multipolygons too
    _check_runs([_moved(g, pose) for g in geoms], GRIDS[which])


@settings(max_examples=40)
@given(geom=st.lattice_polygons(), quarter=hs.integers(0, 3),
       shift=hs.tuples(hs.integers(-8, 8), hs.integers(-8, 8)))
def test_footprint_runs_keep_the_rule_on_ties(geom, quarter, shift):
    # edges and vertices through cell centres (a 0.25 m lattice, centres on it): the runs
    # decide those centres as the row scanline does (a column scan would not)
    g = shapely.affinity.rotate(geom, 90 * quarter, origin=(0, 0))
    g = shapely.affinity.translate(g, 0.25 * shift[0], 0.25 * shift[1])
    _check_runs([g], GRIDS[1])


def _runs(member):
    """Sorted, disjoint, merged runs of the True entries of a bool list."""
    m = np.concatenate([[False], np.asarray(member, dtype=bool), [False]])
    edge = np.flatnonzero(m[1:] != m[:-1])
    return edge[0::2].astype(np.int64), edge[1::2].astype(np.int64)


_MEMBERS = hs.lists(hs.booleans(), max_size=50)


@given(a=_MEMBERS, b=_MEMBERS)
def test_run_changes_are_the_set_differences(a, b):
    # A minus B and B minus A, computed on runs, are the set differences of the integers
    ra, rb = _runs(a), _runs(b)
    (s, e), (t, f) = run_changes(*ra, *rb)
    ca, cb = set(expand_runs(*ra).tolist()), set(expand_runs(*rb).tolist())
    assert expand_runs(s, e).tolist() == sorted(ca - cb)
    assert expand_runs(t, f).tolist() == sorted(cb - ca)
    for x, y in ((s, e), (t, f)):  # merged: no two runs touch
        assert np.all(y > x) and np.all(x[1:] > y[:-1])
    # the numba kernel the moving masks use: the same cells, and A's
    came, went, cells = run_change_cells(*ra, *rb)
    assert came.tolist() == sorted(ca - cb) and went.tolist() == sorted(cb - ca)
    assert cells.tolist() == sorted(ca)


def test_touching_pieces_share_a_cell_once():
    # two triangles of a multipolygon touching at a cell centre: the row through it has two
    # intervals sharing that cell (the row scanline lists it twice), the runs hold it once
    grid = GRIDS[1]
    p = (0.25, 0.25)  # a cell centre
    bowtie = shapely.MultiPolygon([shapely.Polygon([(-2, -1), p, (-2, 1.5)]),
                                   shapely.Polygon([p, (2, -1), (2, 1.5)])])
    edges = [_edges(bowtie)]
    key = scanline_keys(edges, grid)
    assert key.size > np.unique(key).size
    _check_runs([bowtie], grid)


def test_whole_columns_merge_into_one_run():
    # columns covered from bottom to top are consecutive flat cells: one run, and a hole
    # splits exactly the columns it cuts
    grid = GRIDS[1]
    ny = grid.shape[1]
    starts, stops = footprint_runs([_edges(shapely.box(-5.1, -20, 3.1, 20))], grid)
    i0, i1 = np.ceil((-5.1 + 12) / 0.5 - 0.5), np.floor((3.1 + 12) / 0.5 - 0.5) + 1
    assert starts.tolist() == [i0 * ny] and stops.tolist() == [i1 * ny]
    _check_runs([shapely.box(-5.1, -20, 3.1, 20)], grid)
    holed = shapely.box(-5.1, -20, 3.1, 20).difference(shapely.box(-1.1, -1.1, 1.1, 1.1))
    starts, stops = footprint_runs([_edges(holed)], grid)
    assert len(starts) == 1 + 4  # the four columns through the hole are cut once each
    _check_runs([holed], grid)
