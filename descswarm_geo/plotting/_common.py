"""Drawing helpers shared by the 2-D map, the 3-D map, the cost plot and the animation.

matplotlib and shapely are imported inside the functions, never at import time.
"""

from __future__ import annotations

import math
import os
import pathlib

import numpy as np

from ..errors import ConfigError
from .view import _AGENT_COLORS


def _agent_colors(n):
    if n <= len(_AGENT_COLORS):
        return _AGENT_COLORS[:n]
    from matplotlib import colormaps

    return [colormaps["plasma"](v) for v in np.linspace(0.0, 0.9, n)]


def _polygon_parts(geoms):
    """Non-empty Polygons among ``geoms``, multi-part geometries exploded."""
    import shapely

    arr = np.empty(len(geoms), dtype=object)
    arr[:] = list(geoms)
    arr = arr[~shapely.is_missing(arr)]
    while arr.size:
        types = shapely.get_type_id(arr)
        if not np.any(types >= 4):  # MultiPoint, MultiLineString, MultiPolygon, collection
            break
        arr = shapely.get_parts(arr)
    if arr.size == 0:
        return arr
    return arr[(shapely.get_type_id(arr) == 3) & ~shapely.is_empty(arr)]


def _polygon_path(geoms):
    """One compound matplotlib Path of every polygon in ``geoms``, or None.

    Exteriors are oriented counter-clockwise and holes clockwise, so under
    matplotlib's non-zero fill rule holes stay empty and overlapping
    obstacles fill their union.  Built with vectorised shapely calls: one
    Path for thousands of polygons.
    """
    import shapely
    from matplotlib.path import Path

    parts = _polygon_parts(geoms)
    if parts.size == 0:
        return None
    if hasattr(shapely, "orient_polygons"):  # shapely >= 2.1
        parts = shapely.orient_polygons(parts, exterior_cw=False)
    else:
        from shapely.geometry.polygon import orient

        parts = np.array([orient(g, 1.0) for g in parts], dtype=object)
    rings = shapely.get_rings(parts)
    coords, ring = shapely.get_coordinates(rings, return_index=True)
    codes = np.full(coords.shape[0], Path.LINETO, dtype=Path.code_type)
    starts = np.concatenate([[0], np.flatnonzero(np.diff(ring)) + 1])
    codes[starts] = Path.MOVETO
    codes[np.concatenate([starts[1:] - 1, [coords.shape[0] - 1]])] = Path.CLOSEPOLY
    return Path(coords, codes)


def _add_polygons(ax, geoms, color, *, label=None, zorder=1.0):
    """Fill ``geoms`` (holes kept) as one PathPatch; None when nothing is polygonal."""
    from matplotlib.colors import to_rgb
    from matplotlib.patches import PathPatch

    path = _polygon_path(geoms)
    if path is None:
        return None
    # the outline is a darker shade of the fill, so thin walls keep their colour
    edge = tuple(0.6 * c for c in to_rgb(color))
    patch = PathPatch(
        path, facecolor=color, edgecolor=edge, linewidth=0.6, label=label, zorder=zorder
    )
    ax.add_patch(patch)
    return patch


def _heading_marker(theta):
    """An arrow-head marker path pointing along ``theta`` (radians from +x)."""
    from matplotlib.path import Path

    v = np.array([[1.0, 0.0], [-0.7, 0.65], [-0.3, 0.0], [-0.7, -0.65], [1.0, 0.0]])
    c, s = math.cos(theta), math.sin(theta)
    v = v @ np.array([[c, s], [-s, c]])
    return Path(v, [Path.MOVETO, Path.LINETO, Path.LINETO, Path.LINETO, Path.CLOSEPOLY])


def _footprint_patches(view, k):
    """Patches (disk or sector) of the sensor footprints at step ``k`` (2-D)."""
    from matplotlib.patches import Circle, Wedge

    patches, owners = [], []
    for i in range(view.n_agents):
        d = view.descriptor(i)
        if d is None:
            continue
        tau = view.threshold if view.threshold is not None else 0.5 * d.peak
        ls = d.level_set(tau)
        if ls.empty or not math.isfinite(ls.radius):
            continue
        x, y, th = view.p[k, i, :3]
        if ls.half_angle >= math.pi:
            patches.append(Circle((x, y), ls.radius))
        else:
            a, h = math.degrees(th), math.degrees(ls.half_angle)
            patches.append(Wedge((x, y), ls.radius, a - h, a + h))
        owners.append(i)
    return patches, owners


def _footprint_collection(view, k, colors):
    from matplotlib.collections import PatchCollection

    patches, owners = _footprint_patches(view, k)
    if not patches:
        return None
    return PatchCollection(
        patches,
        facecolors="none",
        edgecolors=[colors[i] for i in owners],
        linestyles="--",
        linewidths=1.0,
        zorder=2.5,
    )


def _planar_geoms(obstacles):
    """The shapely regions of a 2-D obstacle set, ``()`` for none."""
    if obstacles is None or len(obstacles) == 0:
        return ()
    geoms = getattr(obstacles, "geoms", None)
    if geoms is None:
        raise ConfigError(
            f"obstacles: cannot draw a 2-D {type(obstacles).__name__}; "
            "expected an attribute 'geoms' of shapely polygons (PolygonObstacles)"
        )
    return tuple(geoms)


def _posed_geoms(view, geoms, step, which=None):
    """The 2-D regions ``geoms`` (one per obstacle) at recorded step ``step``.

    The moving obstacles (``view.moving``) at their pose, the others as in the
    map; with ``which`` (indices), only those obstacles, in that order.
    """
    idx = range(len(geoms)) if which is None else which
    moving = view.moving
    if not moving.any():
        return tuple(geoms[k] for k in idx)
    from .poses import posed_geometry

    pose, ref = view.obstacle_pose[step], view.obstacle_ref
    return tuple(
        posed_geometry(geoms[k], pose[k], ref[k]) if moving[k] else geoms[k] for k in idx
    )


def _obstacle_tracks(view):
    """The moving obstacles' indices ``(M,)`` and reference point paths ``(T, M, m)``."""
    k = np.flatnonzero(view.moving)
    if k.size == 0:
        return k, np.zeros((view.t.shape[0], 0, view.dim))
    return k, view.obstacle_ref[k][None, :, :] + view.obstacle_pose[:, k, : view.dim]


def _limits(view):
    pos = view.p[:, :, : view.dim].reshape(-1, view.dim)
    lo = np.minimum(view.grid.lo, pos.min(axis=0))
    hi = np.maximum(view.grid.hi, pos.max(axis=0))
    return lo, hi


def _background(view, which):
    """The 2-D background field ``(G,)`` and its label, or ``(None, None)``."""
    if which not in ("auto", "dstar", "coverage", "none"):
        raise ConfigError(
            f"background: expected 'auto', 'dstar', 'coverage' or 'none', got {which!r}"
        )
    if which == "auto":
        which = "dstar" if view.dstar_final is not None else "coverage"
    field = {"dstar": view.dstar_final, "coverage": view.coverage_final}.get(which)
    if field is None:
        return None, None
    return field, ("final d*" if which == "dstar" else "final coverage")


def _proxy(ax, label, **kw):
    """An empty artist that only gives the legend an entry."""
    ax.plot([], [], label=label, **kw)


def _check_path(path, suffixes=None):
    path = pathlib.Path(os.fspath(path))
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise ConfigError(
            f"path: expected a file name ending in {' or '.join(suffixes)}, got {str(path)!r}"
        )
    return path


def _figure(figsize, dpi, *, layout="constrained"):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def _map_figsize(view):
    lo, hi = _limits(view)
    aspect = float((hi[1] - lo[1]) / (hi[0] - lo[0]))
    width = 7.5
    return width, float(np.clip(width * aspect * 0.8 + 1.5, 3.5, 11.0))


def _legend(fig, ax):
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(
            handles,
            labels,
            loc="outside lower center",
            ncols=min(4, len(handles)),
            fontsize=8,
            frameon=False,
        )
