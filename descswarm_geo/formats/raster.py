"""Occupancy rasters to obstacle polygons.

A raster map is an ``(H, W)`` boolean array ``occupied`` whose row 0 is the
TOP of the map (image order), with a square cell of side ``resolution`` and the
ROS map_server placement: ``origin = (x0, y0)`` is the lower-left corner of the
lower-left cell, and a non-zero ``yaw`` rotates the whole map
counter-clockwise about that corner.  With ``yaw = 0`` cell ``(r, c)`` covers::

    x in [x0 + c * res, x0 + (c + 1) * res]
    y in [y0 + (H - 1 - r) * res, y0 + (H - r) * res]

:func:`occupancy_to_polygons` turns each 4-connected occupied region into one
shapely polygon, exactly the union of its cells (holes included), traced from
the boundary edges of the region (no per-cell union), then simplified by at
most half a cell.  :class:`RasterMap` is what the ROS and MovingAI readers
return.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError

__all__ = ["RasterMap", "occupancy_to_polygons", "raster_extent"]

# Directions of boundary edges, counter-clockwise: 0 = +x, 1 = +y, 2 = -x, 3 = -y.
_DI = np.array([1, 0, -1, 0])
_DJ = np.array([0, 1, 0, -1])


@dataclass(frozen=True, eq=False)
class RasterMap:
    """An occupancy-grid map read from a file, with its obstacle polygons.

    Attributes
    ----------
    polygons : tuple of shapely.Polygon
        One polygon per 4-connected occupied region (see
        :func:`occupancy_to_polygons`), in map coordinates (metres).
    bounds : ndarray of shape (2, 2)
        ``[[xmin, ymin], [xmax, ymax]]`` of the whole map rectangle (the
        axis-aligned box around it when the map is rotated).
    resolution : float
        Side of a cell in metres.
    origin : tuple of float
        ``(x0, y0, yaw)``: lower-left corner of the lower-left cell, and the
        counter-clockwise rotation of the map about it in radians.
    occupied, free, unknown : ndarray of shape (H, W), bool
        Cell classes, row 0 = top of the map; every cell is in exactly one.
    source : pathlib.Path
        The file the map was read from.
    """

    polygons: tuple
    bounds: np.ndarray
    resolution: float
    origin: tuple
    occupied: np.ndarray
    free: np.ndarray
    unknown: np.ndarray
    source: Path

    @property
    def shape(self) -> tuple:
        """``(H, W)``: rows and columns of the grid."""
        return self.occupied.shape


def _check_placement(resolution, origin, yaw):
    resolution = float(resolution)
    if not (np.isfinite(resolution) and resolution > 0):
        raise ConfigError(f"resolution must be a finite number > 0, got {resolution!r}")
    origin = np.asarray(origin, dtype=np.float64)
    if origin.shape != (2,):
        raise ConfigError(f"origin must be (x0, y0), got shape {origin.shape}")
    x0, y0 = float(origin[0]), float(origin[1])
    yaw = float(yaw)
    if not (np.isfinite(x0) and np.isfinite(y0) and np.isfinite(yaw)):
        raise ConfigError(f"origin and yaw must be finite, got origin={origin!r}, yaw={yaw!r}")
    return resolution, x0, y0, yaw


def _to_map(i, j, resolution, x0, y0, yaw):
    """Grid vertex (i, j) (i along columns, j up from the bottom) to map coordinates."""
    u = i * resolution
    v = j * resolution
    if yaw == 0.0:
        return np.column_stack([x0 + u, y0 + v])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack([x0 + (c * u - s * v), y0 + (s * u + c * v)])


def raster_extent(shape, *, resolution, origin=(0.0, 0.0), yaw=0.0) -> np.ndarray:
    """Axis-aligned bounds of an ``(H, W)`` raster placed in the map frame.

    Parameters
    ----------
    shape : tuple of int
        ``(H, W)``.
    resolution : float
        Cell side in metres, > 0.
    origin : (2,) float
        Lower-left corner of the lower-left cell.
    yaw : float
        Counter-clockwise rotation of the map about ``origin``, radians.

    Returns
    -------
    ndarray of shape (2, 2)
        ``[[xmin, ymin], [xmax, ymax]]``; for ``yaw != 0`` the box around the
        rotated map rectangle.

    Examples
    --------
    >>> raster_extent((2, 3), resolution=0.5, origin=(-1.0, 0.0)).tolist()
    [[-1.0, 0.0], [0.5, 1.0]]
    """
    height, width = (int(v) for v in shape)
    resolution, x0, y0, yaw = _check_placement(resolution, origin, yaw)
    corners = _to_map(
        np.array([0, width, width, 0]), np.array([0, 0, height, height]), resolution, x0, y0, yaw
    )
    return np.array([corners.min(axis=0), corners.max(axis=0)])


def _cycles(succ):
    """Cycles of the permutation ``succ``, each listed in successor order.

    Returns ``order`` (all elements, cycle by cycle, each cycle starting at
    its smallest element) and the offsets ``starts`` of the cycles in it.
    Vectorised: cycle labels from a graph labelling, positions along the
    cycles by pointer jumping (log2 of the longest cycle rounds).
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n = succ.size
    index = np.arange(n)
    graph = csr_matrix((np.ones(n, dtype=np.int8), (index, succ)), shape=(n, n))
    _, cycle = connected_components(graph, directed=True, connection="weak")
    root = np.full(cycle.max() + 1, n, dtype=np.int64)
    np.minimum.at(root, cycle, index)
    # Cut each cycle just before its root, then rank by distance to the cut.
    jump = succ.copy()
    last = succ == root[cycle]
    jump[last] = index[last]
    dist = (~last).astype(np.int64)
    active = np.flatnonzero(~last)
    while active.size:
        dist[active] += dist[jump[active]]
        jump[active] = jump[jump[active]]
        active = active[jump[active] != jump[jump[active]]]
    order = np.lexsort((-dist, cycle))
    starts = np.flatnonzero(np.diff(cycle[order], prepend=-1))
    return order, starts


def _trace_rings(grid, labels):
    """Boundary rings of the 4-connected regions of ``grid`` (row 0 = bottom).

    Returns the corner vertices ``(i, j)`` of all rings, concatenated, the
    ring offsets, and for each ring the cell on its left (its region).
    Exterior rings run counter-clockwise, holes clockwise (interior on the
    left).  Where two regions meet only at a corner, the trace turns left,
    which keeps diagonal neighbours apart and gives rings that touch at a
    vertex instead of crossing: every ring is simple.
    """
    height, width = grid.shape
    pad = np.zeros((height + 2, width + 2), dtype=bool)
    pad[1:-1, 1:-1] = grid
    core = pad[1:-1, 1:-1]
    out = np.zeros((4, height + 1, width + 1), dtype=bool)
    out[0, :height, :width] = core & ~pad[:-2, 1:-1]  # bottom edge of a cell, runs +x
    out[1, :height, 1:] = core & ~pad[1:-1, 2:]  # right edge, runs +y
    out[2, 1:, 1:] = core & ~pad[2:, 1:-1]  # top edge, runs -x
    out[3, 1:, :width] = core & ~pad[1:-1, :-2]  # left edge, runs -y

    d, j, i = np.nonzero(out)
    n_edges = d.size
    ids = np.full(out.shape, -1, dtype=np.int64)
    ids[d, j, i] = np.arange(n_edges)
    ei, ej = i + _DI[d], j + _DJ[d]
    # Successor: the left turn if it exists, else straight on, else the right turn.
    nxt = ids[(d + 1) % 4, ej, ei]
    right = ids[(d + 3) % 4, ej, ei]
    for turn in (d, (d + 3) % 4):
        missing = nxt < 0
        nxt[missing] = ids[turn[missing], ej[missing], ei[missing]]
    # At a saddle (both turns possible) whose two occupied cells are in the
    # same region, turn right instead: that region's ring would otherwise pass
    # the vertex twice.  Its two free cells then lie in different holes.
    saddle = np.flatnonzero((nxt != right) & (right >= 0))
    if saddle.size:
        sd, si, sj = d[saddle], ei[saddle], ej[saddle]
        # Cell on the left of the incoming edge, and the one diagonally across.
        lr = sj - ((sd == 1) | (sd == 2))
        lc = si - ((sd == 0) | (sd == 1))
        dr = sj - ((sd == 0) | (sd == 3))
        dc = si - ((sd == 2) | (sd == 3))
        merge = labels[lr, lc] == labels[dr, dc]
        nxt[saddle[merge]] = right[saddle[merge]]

    # Keep only corner edges (the successor changes direction) and link each
    # to the next corner edge along its ring by jumping along straight runs.
    corner = d[nxt] != d
    cgrid = np.zeros(out.shape, dtype=bool)
    cgrid[d[corner], j[corner], i[corner]] = True
    big = np.iinfo(np.int64).max
    col = np.arange(width + 1)[None, :]
    row = np.arange(height + 1)[:, None]
    run_end = np.empty(4, dtype=object)
    # +x runs end at the first corner at or after i, -x at the last at or before.
    run_end[0] = np.minimum.accumulate(np.where(cgrid[0], col, big)[:, ::-1], axis=1)[:, ::-1]
    run_end[2] = np.maximum.accumulate(np.where(cgrid[2], col, -1), axis=1)
    run_end[1] = np.minimum.accumulate(np.where(cgrid[1], row, big)[::-1], axis=0)[::-1]
    run_end[3] = np.maximum.accumulate(np.where(cgrid[3], row, -1), axis=0)
    end_edge = np.empty(n_edges, dtype=np.int64)
    for k in range(4):
        sel = d == k
        if k % 2 == 0:
            end_edge[sel] = ids[k, j[sel], run_end[k][j[sel], i[sel]]]
        else:
            end_edge[sel] = ids[k, run_end[k][j[sel], i[sel]], i[sel]]

    corner_edges = np.flatnonzero(corner)
    corner_index = np.full(n_edges, -1, dtype=np.int64)
    corner_index[corner_edges] = np.arange(corner_edges.size)
    cnext = corner_index[end_edge[nxt[corner_edges]]]
    order, starts = _cycles(cnext)
    edges = corner_edges[order]
    # A ring's vertices are the end points of its corner edges.
    vi, vj = ei[edges], ej[edges]
    first_edge = edges[starts]
    fd, fi, fj = d[first_edge], i[first_edge], j[first_edge]
    # Cell on the left of each ring's first edge, as (row from bottom, column).
    left_row = fj - (fd >= 2)
    left_col = fi - ((fd == 1) | (fd == 2))
    return vi, vj, starts, left_row, left_col


def occupancy_to_polygons(
    occupied, *, resolution, origin=(0.0, 0.0), yaw=0.0, simplify=True
) -> list:
    """Obstacle polygons of an occupancy grid, one per 4-connected region.

    Parameters
    ----------
    occupied : array_like of shape (H, W), bool
        Occupied cells, row 0 = TOP of the map (image order).
    resolution : float
        Cell side in metres, > 0.
    origin : (2,) float
        ``(x0, y0)``: lower-left corner of the lower-left cell (ROS convention).
    yaw : float
        Counter-clockwise rotation of the map about ``origin``, in radians
        (ROS map_server ``origin: [x, y, yaw]``).
    simplify : bool
        If true (default), each polygon is passed through
        ``simplify(resolution / 2, preserve_topology=True)``.

    Returns
    -------
    list of shapely.Polygon
        One valid polygon per 4-connected occupied region, ordered by the
        region's first cell in image raster order.  Regions are 4-connected:
        cells that touch only at a corner belong to different polygons, which
        then touch at that corner point.  Unsimplified, polygon k is exactly
        the union of the cells of region k, holes included, with vertices only
        at corners of the staircase.  Simplified, it stays valid and its
        boundary lies within ``resolution / 2`` of the exact one (Hausdorff
        distance), so it differs from the cell union by at most half a cell.
        Simplification is per polygon: two simplified polygons that met at a
        corner may then overlap by a sliver of at most half a cell.

    Notes
    -----
    The boundary of every region is traced from its cell edges (an edge
    between an occupied and a free cell, oriented with the occupied cell on
    its left), keeping only the corners; at a vertex where two occupied cells
    meet diagonally the trace keeps them apart if they belong to different
    regions and keeps the two free cells apart otherwise, so every ring is
    simple.  All of it is vectorised (numpy, scipy.sparse.csgraph, shapely):
    cost is linear in the number of cells plus O(C log C) in the number C of
    ring corners.  A 1536 x 1504 map of rooms takes about 0.3 s, the 566 x 608
    willow SLAM map about 20 ms.

    Examples
    --------
    >>> grid = np.array([[1, 1, 0],
    ...                  [1, 0, 1]], dtype=bool)
    >>> polys = occupancy_to_polygons(grid, resolution=0.5, simplify=False)
    >>> [p.area for p in polys]
    [0.75, 0.25]
    >>> polys[1].bounds
    (1.0, 0.0, 1.5, 0.5)
    """
    import shapely
    from scipy import ndimage

    grid = np.asarray(occupied)
    if grid.ndim != 2:
        raise ConfigError(f"occupied must be a 2-D (H, W) array, got shape {grid.shape}")
    grid = grid.astype(bool, copy=False)
    resolution, x0, y0, yaw = _check_placement(resolution, origin, yaw)
    if not grid.any():
        return []
    flipped = grid[::-1]  # row 0 = bottom, so row index = j
    labels, _ = ndimage.label(grid)  # default structure: 4-connectivity
    labels = labels[::-1]

    vi, vj, starts, left_row, left_col = _trace_rings(flipped, labels)
    ring_label = labels[left_row, left_col]
    # Shells (counter-clockwise, positive area) before holes, per region.
    ends = np.append(starts[1:], vi.size)
    ring_of_vertex = np.repeat(np.arange(starts.size), ends - starts)
    nxt = np.arange(vi.size) + 1
    nxt[ends - 1] = starts
    twice_area = np.bincount(
        ring_of_vertex, weights=(vi * vj[nxt] - vi[nxt] * vj).astype(np.float64)
    )
    ring_order = np.lexsort((twice_area < 0, ring_label))
    coords = _to_map(vi, vj, resolution, x0, y0, yaw)
    rings = shapely.linearrings(coords, indices=ring_of_vertex)
    polygons = shapely.polygons(rings[ring_order], indices=ring_label[ring_order] - 1)
    if simplify:
        polygons = shapely.simplify(polygons, resolution / 2.0, preserve_topology=True)
    return list(polygons)
