"""Masks of a mesh obstacle at a pose, as z-runs, at a cost of its surface (issue 12).

A moving obstacle's pose is a translation and a yaw about z
(:mod:`descswarm_geo.rigid`); a rotation about z maps vertical lines to
vertical lines, so the cells of a grid whose centre lies in the posed obstacle
are found by the static column count of :meth:`.mesh.MeshObstacles._mask_cells`
run on the *moved triangles* (a rotation of the F local triangles; the query
geometry of nearest points is not rebuilt).  Instead of a cumulative sum over
every cell of the box, each z column's crossing events are sorted and turned
into the runs of cells inside, so the work and memory are those of the
(triangle, column) crossings, the columns of the box's footprint and the cells
of the few ambiguous columns, not the box's volume.

The tie rule is that of :meth:`.moving.MovingObstacles` today (the cell
centres moved into the obstacle's frame and tested with the static
``contains``): cells within the mesh's tolerance of a face are inside, and
columns within it of a projected edge or vertex are decided point by point by
exactly that test (:func:`~descswarm_geo.rigid.world_to_body` and the static
obstacle's crossing count / winding number).
"""

from __future__ import annotations

import numpy as np

from ..errors import GeometryError
from ..rigid import body_to_world, rotation, world_to_body
from ._triangles import Crossings, expand

__all__ = ["is_mesh_set", "posed_mask_cells", "posed_mask_runs"]


def is_mesh_set(obstacles) -> bool:
    """Whether :func:`posed_mask_runs` takes ``obstacles`` (a :class:`~.mesh.MeshObstacles`;
    the known part of an obstacle that a sensor builds is another set)."""
    from .mesh import MeshObstacles  # loaded already wherever a mesh obstacle exists

    return isinstance(obstacles, MeshObstacles)


def _moved_triangles(obstacles, k: int, ref, pose):
    """Triangles ``(F, 3, 3)`` of mesh k at ``pose`` and the origin ``(3,)`` of their frame.

    The frame is the mesh's local frame carried along by the pose: world
    ``x = origin' + unit * t`` with ``origin'`` the posed local origin, so the
    moved triangles are the local ones rotated about z (unchanged without yaw).
    """
    origin = body_to_world(obstacles._origin[k][None], ref, pose)[0]
    tri = obstacles._triangles[k]
    yaw = float(pose[3])
    if yaw != 0.0:
        tri = (tri.reshape(-1, 3) @ rotation(yaw, 3).T).reshape(tri.shape)  # one product
    return tri, origin


def _column_runs(col, pos, delta, nz: int):
    """Runs ``(col, k0, k1)`` of cells whose winding number is not 0, from column events.

    An event ``(col, pos, delta)`` adds ``delta`` to the winding number of the
    cells ``pos ..`` of column ``col`` (``0 <= pos <= nz``); every column
    starts at 0.
    """
    if len(col) == 0:
        return col, pos, pos
    key = col * (nz + 1) + pos
    uniq, inv = np.unique(key, return_inverse=True)
    total = np.zeros(len(uniq), dtype=np.int64)
    np.add.at(total, inv, delta)
    c, p = np.divmod(uniq, nz + 1)
    first = np.r_[True, c[1:] != c[:-1]]
    run = np.cumsum(total)
    base = (run - total)[first]  # the sum before each column's first event
    wind = run - base[np.cumsum(first) - 1]
    more = np.r_[~first[1:], False]  # the next event is in the same column
    nxt = np.where(more, np.r_[p[1:], 0], nz)
    keep = (wind != 0) & (nxt > p)
    return c[keep], p[keep], nxt[keep]


def _cat(parts) -> np.ndarray:
    """The int64 arrays ``parts`` end to end (empty for none)."""
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, dtype=np.int64)


def _merge(starts, stops):
    """Sorted, disjoint runs covering the union of runs ``[starts, stops)`` (touching merged)."""
    if len(starts) == 0:
        return starts, stops
    order = np.argsort(starts, kind="stable")
    s, e = starts[order], stops[order]
    reach = np.maximum.accumulate(e)
    head = np.flatnonzero(np.r_[True, s[1:] > reach[:-1]])
    end = np.r_[head[1:] - 1, len(s) - 1]
    return s[head], reach[end]


def posed_mask_runs(obstacles, k: int, grid, ref, pose):
    """Cells of a 3-D grid whose centre lies in mesh obstacle k at a pose, as flat runs.

    Parameters
    ----------
    obstacles : MeshObstacles
        The obstacles at their map pose.
    k : int
        Which obstacle.
    grid : Grid
        A 3-D grid (flat index ``(i ny + j) nz + k``, so the cells of a z
        column form runs).
    ref : array_like of shape (3,)
        The reference point the yaw turns about (map frame).
    pose : array_like of shape (4,)
        ``(dx, dy, dz, yaw)``: ``x = Rot_z(yaw) (x_map - ref) + ref + d``.

    Returns
    -------
    starts, stops : ndarray of shape (n,), int64
        Sorted disjoint runs ``[starts, stops)`` of flat cells, touching runs
        merged; empty for a surface obstacle (``solid=False``).  The cells are
        those whose centre, moved into the map frame by
        :func:`~descswarm_geo.rigid.world_to_body`, the static obstacle
        contains (within its tolerance of the surface counts in).

    Notes
    -----
    The column count of :meth:`MeshObstacles.masks` on the moved triangles:
    every (triangle, column) pair whose column crosses the triangle's
    projection by more than tol puts an event at the first cell above its
    plane, cells within tol of the plane are on the surface, and columns
    within tol of a projected edge or vertex are decided point by point.  The
    work is the pairs of triangles and the columns of their projected boxes,
    the cells of their z extents, and the cells of the ambiguous columns.

    Examples
    --------
    >>> from descswarm_geo.geometry.mesh import MeshObstacles, box
    >>> from descswarm_geo.grid import Grid
    >>> obs = MeshObstacles([box([0, 0, 0], [1, 1, 1])])
    >>> grid = Grid([0, 0, 0], [2, 2, 2], 0.5)
    >>> starts, stops = posed_mask_runs(obs, 0, grid, [0.5, 0.5, 0.5], [1.0, 0, 0, 0])
    >>> starts.tolist(), stops.tolist()
    ([32, 36, 48, 52], [34, 38, 50, 54])
    """
    empty = np.zeros(0, dtype=np.int64)
    if getattr(grid, "dim", None) != 3:
        raise GeometryError(
            "masks: mesh obstacles need a 3-D grid, "
            f"got {getattr(grid, 'dim', type(grid).__name__)}-D"
        )
    k = int(k)
    if not obstacles._solid[k]:
        return empty, empty.copy()
    ref = np.asarray(ref, dtype=float)
    pose = np.asarray(pose, dtype=float)
    unit = float(obstacles._unit[k])
    tol = float(obstacles._tol_local[k])
    tri, origin = _moved_triangles(obstacles, k, ref, pose)
    cr = Crossings(tri, tol)

    # the columns and cells of the moved mesh's box (+- tol), in the moved local frame
    lo, hi = cr.tmin.min(axis=0) - tol, cr.tmax.max(axis=0) + tol
    first, axes = [], []
    for a in range(3):
        cen = (grid.axis_centres(a) - origin[a]) / unit  # monotone: stays sorted
        s = int(np.searchsorted(cen, lo[a], side="left"))
        e = int(np.searchsorted(cen, hi[a], side="right"))
        first.append(s)
        axes.append(cen[s:e])
    xs, ys, zs = axes
    nx, ny, nz = (len(c) for c in axes)
    if nx * ny * nz == 0:
        return empty, empty.copy()

    ambiguous = np.zeros(nx * ny, dtype=bool)  # one flag per column: the box's footprint
    ev_col, ev_pos, ev_delta, on_col, on_k = [], [], [], [], []
    for col, pos, delta, oc, ok in cr.column_events(xs, ys, zs, ambiguous):
        ev_col.append(col)
        ev_pos.append(pos)
        ev_delta.append(delta)
        on_col.append(oc)
        on_k.append(ok)

    col, k0, k1 = _column_runs(_cat(ev_col), _cat(ev_pos), _cat(ev_delta), nz)
    on_col, on_k = _cat(on_col), _cat(on_k)
    # the counts of ambiguous columns are not used: their cells are tested one by one
    keep, on_keep = ~ambiguous[col], ~ambiguous[on_col]
    col = np.concatenate([col[keep], on_col[on_keep]])
    k0 = np.concatenate([k0[keep], on_k[on_keep]])
    k1 = np.concatenate([k1[keep], on_k[on_keep] + 1])

    amb = np.flatnonzero(ambiguous)
    if len(amb):
        ac, a0, a1 = _ambiguous_runs(obstacles, k, grid, ref, pose, amb, ny, first, nz)
        col, k0, k1 = np.concatenate([col, ac]), np.concatenate([k0, a0]), \
            np.concatenate([k1, a1])

    ci, cj = np.divmod(col, ny)
    _, Ny, Nz = grid.shape
    base = ((first[0] + ci) * Ny + (first[1] + cj)) * Nz + first[2]
    return _merge((base + k0).astype(np.int64), (base + k1).astype(np.int64))


def _ambiguous_runs(obstacles, k, grid, ref, pose, amb, ny, first, nz):
    """Runs ``(col, k0, k1)`` of the ambiguous columns ``amb``, decided point by point as
    :class:`.moving.MovingObstacles` does: the cell centres moved into the map frame and
    tested by the static obstacle (box check, crossing count, winding number)."""
    ai, aj = np.divmod(amb, ny)
    idx = np.column_stack([
        np.repeat(first[0] + ai, nz), np.repeat(first[1] + aj, nz),
        np.tile(first[2] + np.arange(nz), len(amb)),
    ])
    # the centres as grid.box computes them, so the points are today's to the bit
    pts = np.asarray(grid.lo) + (idx + 0.5) * np.asarray(grid.step)
    q = world_to_body(pts, ref, pose)
    inside = np.zeros(len(q), dtype=bool)
    test = np.flatnonzero(obstacles._in_box(k, q))
    if len(test):
        inside[test] = obstacles._inside(k, obstacles._to_local(k, q[test]))
    edge = np.diff(np.pad(inside.reshape(len(amb), nz), ((0, 0), (1, 1))).astype(np.int8),
                   axis=1)
    r_up, k_up = np.nonzero(edge == 1)
    _, k_down = np.nonzero(edge == -1)  # row-major: pairs up with the rises
    return amb[r_up], k_up, k_down


def posed_mask_cells(obstacles, k: int, grid, ref, pose) -> np.ndarray:
    """The cells of :func:`posed_mask_runs`, expanded: sorted flat indices ``(n,)``, int64.

    Examples
    --------
    >>> from descswarm_geo.geometry.mesh import MeshObstacles, box
    >>> from descswarm_geo.grid import Grid
    >>> obs = MeshObstacles([box([0, 0, 0], [1, 1, 1])])
    >>> grid = Grid([0, 0, 0], [2, 2, 2], 0.5)
    >>> posed_mask_cells(obs, 0, grid, [0.5, 0.5, 0.5], [0, 0, 0, 0]).tolist()
    [0, 1, 4, 5, 16, 17, 20, 21]
    """
    starts, stops = posed_mask_runs(obstacles, k, grid, ref, pose)
    owner, local = expand(stops - starts)
    return starts[owner] + local
