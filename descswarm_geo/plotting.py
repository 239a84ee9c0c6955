"""Figures of a finished mission, drawn from plain arrays.

Everything here works from a :class:`MissionView`: the grid, the obstacles,
the saved trajectories and costs, and optionally the final fields and the
detection record.  ``descswarm plot RUN_DIR`` builds one from the files of a
run and redraws without re-running the simulation.

* :func:`plot_mission` -- map, obstacles (red / green by detection as in
  Fig. 6 of the paper), trajectories, start / end markers and final sensor
  footprints; 3-D missions get a 3-D axes with the obstacle meshes.
* :func:`plot_cost` -- J, J_df and omega J_ca against time (Figs. 8c, 9c).
* :func:`animate_mission` -- a GIF of the agents moving, with trails.

matplotlib is imported inside the functions, never at import time.  Figures
are :class:`matplotlib.figure.Figure` objects on an Agg canvas that are never
registered with pyplot, so no global backend is switched, nothing needs
closing, and the functions are safe to call from worker threads.

Examples
--------
>>> import numpy as np
>>> from descswarm_geo.grid import Grid
>>> view = MissionView(Grid.from_bounds([[0, 0], [10, 10]], 1.0), None,
...                    t=np.arange(3.0), p=np.zeros((3, 2, 3)))
>>> view.n_agents, view.dim
(2, 2)
"""

from __future__ import annotations

import math
import os
import pathlib
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError
from .grid import Grid

__all__ = [
    "DETECTED_COLOR",
    "MAX_MESH_FACES",
    "OBSTACLE_COLOR",
    "UNDETECTED_COLOR",
    "MissionView",
    "animate_mission",
    "cost_figure",
    "draw_mission",
    "mission_figure",
    "plot_cost",
    "plot_mission",
]

#: fill of obstacles when detection is off
OBSTACLE_COLOR = "#8c8c8c"
#: fill of the parts of obstacles not yet detected (Fig. 6: red)
UNDETECTED_COLOR = "#d62728"
#: fill of the detected (known) parts of obstacles (Fig. 6: green)
DETECTED_COLOR = "#2ca02c"
#: 3-D meshes with more triangles than this are decimated before drawing
MAX_MESH_FACES = 5000

# tab10 without red, green and grey, which mean "obstacle" here
_AGENT_COLORS = ["#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf"]


# ------------------------------------------------------------------ the view
def _array(name, value, ndim, shape=None):
    a = np.asarray(value, dtype=float)
    if a.ndim != ndim or (shape is not None and a.shape != shape):
        want = shape if shape is not None else f"{ndim} axes"
        raise ConfigError(f"MissionView.{name}: expected shape {want}, got {a.shape}")
    return a


@dataclass(frozen=True, eq=False)
class MissionView:
    """What the plotting functions need to redraw a finished mission.

    Parameters
    ----------
    grid : Grid
        The discretised domain Q (2 or 3 axes).
    obstacles : ObstacleSet or None
        ``PolygonObstacles`` (2-D, shapely regions in ``.geoms``) or
        ``MeshObstacles`` (3-D, trimesh meshes in ``.meshes``); None for none.
    t : ndarray of shape (T,)
        Times of the saved steps.
    p : ndarray of shape (T, N, n)
        Agent states, position then heading in radians (n = 3 in 2-D, 4 in 3-D).
    J_df, J_ca, J : ndarray of shape (T,), optional
        Coverage cost, collision-avoidance cost and total cost
        ``J = J_df + omega J_ca``; needed only by :func:`plot_cost`.
    omega : float, optional
        Weight of J_ca in J (default 1).
    descriptors : sequence of Descriptor, length 0, 1 or N, optional
        Agent descriptors, for the sensor footprints; one descriptor is shared
        by every agent, none draws no footprints.
    threshold : float, optional
        Sensing level tau: a footprint is ``descriptor.level_set(tau)``.
        Default ``0.5 * descriptor.peak`` per agent.
    known : sequence of shapely geometry or None, length K, optional
        2-D only: the known (detected) part of each obstacle, empty or None
        where nothing is known; None when detection is off.
    dstar_final, coverage_final : ndarray of shape (G,), optional
        Final d* (coverage still wanted) and coverage fields, flat in grid
        order; drawn as the 2-D background.
    name : str, optional
        Mission name, used as the title.
    detected : ndarray of shape (T, K), optional
        Detected fraction of each obstacle at each step (detection on).
    units : str, optional
        Length unit of the map, for axis labels (default ``"m"``).

    Raises
    ------
    ConfigError
        A field has the wrong shape, is not finite, or does not match the grid.
    """

    grid: Grid
    obstacles: object
    t: np.ndarray
    p: np.ndarray
    J_df: np.ndarray | None = None
    J_ca: np.ndarray | None = None
    J: np.ndarray | None = None
    omega: float = 1.0
    descriptors: tuple = ()
    threshold: float | None = None
    known: tuple | None = None
    dstar_final: np.ndarray | None = None
    coverage_final: np.ndarray | None = None
    name: str = ""
    detected: np.ndarray | None = None
    units: str = "m"

    def __post_init__(self):
        set_ = object.__setattr__
        if not isinstance(self.grid, Grid):
            raise ConfigError(f"MissionView.grid: expected a Grid, got {type(self.grid).__name__}")
        m = self.grid.dim
        t = _array("t", self.t, 1)
        if t.shape[0] == 0 or not np.all(np.isfinite(t)):
            raise ConfigError(f"MissionView.t: expected at least one finite time, got {t.shape[0]} values")
        T = t.shape[0]
        p = _array("p", self.p, 3)
        if p.shape[0] != T or p.shape[2] != m + 1:
            raise ConfigError(
                f"MissionView.p: expected shape (T, N, {m + 1}) with T = {T} (len(t)) for a "
                f"{m}-D grid, got {p.shape}"
            )
        if not np.all(np.isfinite(p)):
            raise ConfigError("MissionView.p: states must be finite")
        set_(self, "t", t)
        set_(self, "p", p)
        for key in ("J_df", "J_ca", "J"):
            if getattr(self, key) is not None:
                set_(self, key, _array(key, getattr(self, key), 1, (T,)))
        omega = float(self.omega)
        if not (math.isfinite(omega) and omega >= 0):
            raise ConfigError(f"MissionView.omega: must be >= 0 and finite, got {self.omega}")
        set_(self, "omega", omega)
        descs = tuple(self.descriptors or ())
        if len(descs) not in (0, 1, p.shape[1]):
            raise ConfigError(
                f"MissionView.descriptors: expected 0, 1 or N = {p.shape[1]} descriptors, got {len(descs)}"
            )
        set_(self, "descriptors", descs)
        if self.threshold is not None:
            tau = float(self.threshold)
            if not (math.isfinite(tau) and tau > 0):
                raise ConfigError(f"MissionView.threshold: must be > 0, got {self.threshold}")
            set_(self, "threshold", tau)
        obs = self.obstacles
        if obs is not None and getattr(obs, "dim", m) != m:
            raise ConfigError(f"MissionView.obstacles: expected {m}-D obstacles for a {m}-D grid, got {obs.dim}-D")
        K = 0 if obs is None else len(obs)
        if self.known is not None:
            if m != 2:
                raise ConfigError("MissionView.known: known geometry is drawn in 2-D only; pass None in 3-D")
            known = tuple(self.known)
            if len(known) != K:
                raise ConfigError(f"MissionView.known: expected {K} entries (one per obstacle), got {len(known)}")
            set_(self, "known", known)
        for key in ("dstar_final", "coverage_final"):
            if getattr(self, key) is not None:
                set_(self, key, _array(key, getattr(self, key), 1, (self.grid.size,)))
        if self.detected is not None:
            set_(self, "detected", _array("detected", self.detected, 2, (T, K)))
        if not isinstance(self.name, str):
            raise ConfigError(f"MissionView.name: expected a string, got {type(self.name).__name__}")

    @property
    def dim(self) -> int:
        """Number of spatial axes m."""
        return self.grid.dim

    @property
    def n_agents(self) -> int:
        """Number of agents N."""
        return int(self.p.shape[1])

    @property
    def detection(self) -> bool:
        """Whether the mission recorded obstacle detection."""
        return self.known is not None or self.detected is not None

    def descriptor(self, i):
        """Descriptor of agent ``i``, or None when there are none."""
        if not self.descriptors:
            return None
        return self.descriptors[0] if len(self.descriptors) == 1 else self.descriptors[i]


# ------------------------------------------------------------------ helpers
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
    patch = PathPatch(path, facecolor=color, edgecolor=edge, linewidth=0.6, label=label, zorder=zorder)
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
            f"obstacles: cannot draw a 2-D {type(obstacles).__name__}; expected an attribute 'geoms' "
            "of shapely polygons (PolygonObstacles)"
        )
    return tuple(geoms)


def _meshes(obstacles):
    """The (vertices, faces) of each obstacle of a 3-D set."""
    if obstacles is None or len(obstacles) == 0:
        return []
    for attr in ("meshes", "geoms"):
        items = getattr(obstacles, attr, None)
        if items is not None:
            items = list(items)
            if all(hasattr(m, "vertices") and hasattr(m, "faces") for m in items):
                return [(np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)) for m in items]
    raise ConfigError(
        f"obstacles: cannot draw a 3-D {type(obstacles).__name__}; expected an attribute 'meshes' "
        "(or 'geoms') of meshes with .vertices and .faces"
    )


def _face_budget(counts, budget):
    """Faces to keep per mesh, ``(K,)``, at most ``budget`` in all.

    Small meshes are kept whole; what is left is shared equally by the larger
    ones (water filling), so a box next to a dense scan keeps its 12 faces.
    """
    counts = np.asarray(counts, dtype=np.int64)
    if counts.sum() <= budget:
        return counts
    keep = np.zeros_like(counts)
    remaining, left = int(budget), counts.size
    for k in np.argsort(counts, kind="stable"):
        keep[k] = min(int(counts[k]), remaining // left)
        remaining -= int(keep[k])
        left -= 1
    return keep


def _mesh_collection(view, max_faces):
    """A Poly3DCollection of the obstacle triangles, at most ``max_faces`` of them."""
    from matplotlib.colors import to_rgba
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    meshes = _meshes(view.obstacles)
    if not meshes:
        return None
    keep = _face_budget([f.shape[0] for _, f in meshes], max_faces)
    tris, owner = [], []
    for k, ((v, f), n) in enumerate(zip(meshes, keep)):
        # an even spread of the mesh's faces: crude, but fast and dependency-free
        rows = np.unique(np.linspace(0, f.shape[0] - 1, n).round().astype(np.int64)) if n else []
        tris.append(v[f[rows]].reshape(-1, 3, 3))
        owner.append(np.full(len(rows), k))
    tris, owner = np.concatenate(tris), np.concatenate(owner)
    if view.detected is not None:
        frac = np.clip(view.detected[-1], 0.0, 1.0)
        red, green = np.array(to_rgba(UNDETECTED_COLOR)), np.array(to_rgba(DETECTED_COLOR))
        colors = (1 - frac)[:, None] * red + frac[:, None] * green
    else:
        colors = np.tile(to_rgba(OBSTACLE_COLOR), (len(meshes), 1))
    face = colors[owner]
    face[:, 3] = 0.45
    kw = {"facecolors": face, "edgecolors": (0.19, 0.19, 0.19, 0.25), "linewidths": 0.2}
    try:
        return Poly3DCollection(tris, shade=True, **kw)
    except TypeError:  # matplotlib < 3.7 has no shading
        return Poly3DCollection(tris, **kw)


def _limits(view):
    pos = view.p[:, :, : view.dim].reshape(-1, view.dim)
    lo = np.minimum(view.grid.lo, pos.min(axis=0))
    hi = np.maximum(view.grid.hi, pos.max(axis=0))
    return lo, hi


def _background(view, which):
    """The 2-D background field ``(G,)`` and its label, or ``(None, None)``."""
    if which not in ("auto", "dstar", "coverage", "none"):
        raise ConfigError(f"background: expected 'auto', 'dstar', 'coverage' or 'none', got {which!r}")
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
        raise ConfigError(f"path: expected a file name ending in {' or '.join(suffixes)}, got {str(path)!r}")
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


# ------------------------------------------------------------------ the map
def draw_mission(ax, view, *, background="auto"):
    """Draw a mission on an existing axes (2-D axes, or a 3-D axes in 3-D).

    Parameters
    ----------
    ax : matplotlib.axes.Axes or mpl_toolkits.mplot3d.Axes3D
        Target axes; a 3-D view needs ``projection="3d"``.
    view : MissionView
        The mission.
    background : {"auto", "dstar", "coverage", "none"}, optional
        2-D field drawn under the map: "auto" takes the final d* if present,
        else the final coverage.

    Returns
    -------
    matplotlib.image.AxesImage or None
        The background image (for a colorbar), None when there is none.

    Notes
    -----
    Artists carry labels (obstacles, agents, start, end, footprint) so that
    ``ax.legend()`` describes the figure; :func:`mission_figure` adds the
    legend, the colorbar and the title.
    """
    if view.dim == 3:
        _draw_3d(ax, view)
        return None
    field, field_label = _background(view, background)
    image = None
    g = view.grid
    if field is not None:
        img = field.reshape(g.shape).T  # axis 0 = x -> columns
        image = ax.imshow(
            img,
            origin="lower",
            extent=(g.lo[0], g.hi[0], g.lo[1], g.hi[1]),
            cmap="Blues",
            alpha=0.6,
            interpolation="antialiased",
            zorder=0,
            label=field_label,
        )
    geoms = _planar_geoms(view.obstacles)
    if len(geoms):
        if view.known is None:
            _add_polygons(ax, geoms, OBSTACLE_COLOR, label="obstacle")
        else:
            _add_polygons(ax, geoms, UNDETECTED_COLOR, label="undetected obstacle")
            known = _add_polygons(ax, view.known, DETECTED_COLOR, label="detected", zorder=1.1)
            if known is None:
                _proxy(ax, "detected", color=DETECTED_COLOR, lw=6)
    _draw_agents_2d(ax, view)
    lo, hi = _limits(view)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"x [{view.units}]")
    ax.set_ylabel(f"y [{view.units}]")
    return image


def _draw_agents_2d(ax, view):
    n = view.n_agents
    colors = _agent_colors(n)
    foot = _footprint_collection(view, -1, colors)
    if foot is not None:
        ax.add_collection(foot, autolim=False)
    labelled = n <= len(_AGENT_COLORS)
    for i in range(n):
        x, y, th = view.p[:, i, 0], view.p[:, i, 1], view.p[-1, i, 2]
        ax.plot(x, y, color=colors[i], lw=1.3, zorder=3, label=f"agent {i}" if labelled else None)
        ax.plot(x[0], y[0], "o", ms=5, mfc=colors[i], mec="k", mew=0.6, zorder=4)
        ax.plot(x[-1], y[-1], marker=_heading_marker(th), ms=11, color=colors[i], mec="k", mew=0.6, zorder=4)
    if not labelled:
        _proxy(ax, f"trajectories ({n} agents)", color=colors[n // 2], lw=1.3)
    _proxy(ax, "start", marker="o", ls="none", ms=5, mfc="white", mec="k")
    _proxy(ax, "end (heading)", marker=_heading_marker(0.0), ls="none", ms=11, mfc="white", mec="k")
    if foot is not None:
        tau = "0.5 peak" if view.threshold is None else f"{view.threshold:g}"
        _proxy(ax, f"final footprint (tau = {tau})", color="k", ls="--", lw=1.0)


def _draw_3d(ax, view, *, max_faces=MAX_MESH_FACES):
    coll = _mesh_collection(view, max_faces)
    if coll is not None:
        ax.add_collection3d(coll)
        if view.detected is not None:
            _proxy(ax, "undetected obstacle", color=UNDETECTED_COLOR, lw=6)
            _proxy(ax, "detected", color=DETECTED_COLOR, lw=6)
        else:
            _proxy(ax, "obstacle", color=OBSTACLE_COLOR, lw=6)
    n = view.n_agents
    colors = _agent_colors(n)
    labelled = n <= len(_AGENT_COLORS)
    for i in range(n):
        x, y, z = view.p[:, i, 0], view.p[:, i, 1], view.p[:, i, 2]
        ax.plot(x, y, z, color=colors[i], lw=1.3, label=f"agent {i}" if labelled else None)
        ax.plot([x[0]], [y[0]], [z[0]], "o", ms=5, mfc=colors[i], mec="k", mew=0.6)
        ax.plot([x[-1]], [y[-1]], [z[-1]], "s", ms=6, mfc=colors[i], mec="k", mew=0.6)
    if not labelled:
        _proxy(ax, f"trajectories ({n} agents)", color=colors[n // 2], lw=1.3)
    _proxy(ax, "start", marker="o", ls="none", ms=5, mfc="white", mec="k")
    _proxy(ax, "end", marker="s", ls="none", ms=6, mfc="white", mec="k")
    _set_3d_limits(ax, view)


def _set_3d_limits(ax, view):
    lo, hi = _limits(view)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(float(v) for v in (hi - lo)))
    u = view.units
    ax.set_xlabel(f"x [{u}]")
    ax.set_ylabel(f"y [{u}]")
    ax.set_zlabel(f"z [{u}]")


def _legend(fig, ax):
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=min(4, len(handles)), fontsize=8,
                   frameon=False)


def mission_figure(view, *, background="auto", dpi=120):
    """The mission map as a matplotlib Figure (not registered with pyplot).

    Parameters
    ----------
    view : MissionView
        The mission.
    background : {"auto", "dstar", "coverage", "none"}, optional
        See :func:`draw_mission` (2-D only).
    dpi : float, optional
        Figure resolution.

    Returns
    -------
    matplotlib.figure.Figure
        One axes (``fig.axes[0]``) with the map, plus a colorbar axes when a
        background is drawn; a legend below; title = ``view.name``.
    """
    if view.dim == 3:
        fig = _figure((8.0, 7.0), dpi)
        ax = fig.add_subplot(projection="3d")
        draw_mission(ax, view)
    else:
        fig = _figure(_map_figsize(view), dpi)
        ax = fig.add_subplot()
        image = draw_mission(ax, view, background=background)
        if image is not None:
            fig.colorbar(image, ax=ax, shrink=0.8, label=image.get_label())
    ax.set_title(view.name)
    _legend(fig, ax)
    return fig


def plot_mission(view, path, *, background="auto", dpi=120):
    """Draw the mission map and save it (Fig. 6 style in 2-D).

    2-D: the final d* (or coverage) as a light background; obstacles filled
    with their holes, grey when detection is off, red with the known part
    green on top when it is on; one trajectory per agent with a circle at the
    start and an arrow head along the final heading at the end; the final
    sensor footprints ``descriptor.level_set(tau)`` (disk or sector) dashed.
    3-D: the obstacle meshes (decimated above :data:`MAX_MESH_FACES`
    triangles; tinted from red to green by the final detected fraction when
    ``view.detected`` is given), trajectories, a circle at the start and a
    square at the end.

    Parameters
    ----------
    view : MissionView
        The mission.
    path : str or os.PathLike
        Output file; the format follows the suffix (``.png``, ``.pdf``, ...).
    background : {"auto", "dstar", "coverage", "none"}, optional
        See :func:`draw_mission`.
    dpi : float, optional
        Resolution of raster output.

    Returns
    -------
    pathlib.Path
        ``path``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from descswarm_geo.grid import Grid
    >>> view = MissionView(Grid.from_bounds([[0, 0], [4, 4]], 1.0), None,
    ...                    t=np.arange(2.0), p=np.array([[[1, 1, 0]], [[2, 3, 1]]]))
    >>> out = plot_mission(view, pathlib.Path(tempfile.mkdtemp()) / "map.png")
    >>> out.stat().st_size > 0
    True
    """
    path = _check_path(path)
    fig = mission_figure(view, background=background, dpi=dpi)
    fig.savefig(path, dpi=dpi)
    fig.clear()
    return path


# ------------------------------------------------------------------ the cost
def cost_figure(view, *, dpi=120):
    """J, J_df and omega J_ca against t as a Figure (Figs. 8c and 9c).

    The y axis is logarithmic when J and J_df are positive and the values
    span more than three decades; zeros of omega J_ca are then left out and
    the axis stops three decades below the smallest J or J_df.

    Raises
    ------
    ConfigError
        ``view`` has no costs.
    """
    if view.J is None or view.J_df is None or view.J_ca is None:
        raise ConfigError("MissionView: plot_cost needs J, J_df and J_ca, got None for at least one")
    series = [
        (view.J, "J", "k", "-"),
        (view.J_df, r"$J_{df}$", "#1f77b4", "--"),
        (view.omega * view.J_ca, rf"$\omega J_{{ca}}$  ($\omega$ = {view.omega:g})", "#ff7f0e", "-."),
    ]
    fig = _figure((7.0, 4.0), dpi)
    ax = fig.add_subplot()
    for y, label, color, ls in series:
        ax.plot(view.t, y, color=color, ls=ls, lw=1.4, label=label)
    values = np.concatenate([s[0] for s in series])
    values = values[np.isfinite(values)]
    positive = values[values > 0]
    log = (
        positive.size > 0
        and np.all(view.J > 0)
        and np.all(view.J_df > 0)
        and np.all(values >= 0)
        and positive.max() / positive.min() > 1e3
    )
    if log:
        ax.set_yscale("log", nonpositive="mask")
        # omega J_ca far below the cost says nothing: show three decades under min J
        floor = max(float(positive.min()), 1e-3 * float(min(view.J.min(), view.J_df.min())))
        ax.set_ylim(bottom=floor / 1.5, top=float(positive.max()) * 1.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("cost")
    ax.set_title(view.name)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend()
    return fig


def plot_cost(view, path, *, dpi=120):
    """Plot J, J_df and omega J_ca against t and save it (Figs. 8c, 9c).

    Parameters
    ----------
    view : MissionView
        The mission, with ``J``, ``J_df`` and ``J_ca``.
    path : str or os.PathLike
        Output file (format from the suffix).
    dpi : float, optional
        Resolution of raster output.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = _check_path(path)
    fig = cost_figure(view, dpi=dpi)
    fig.savefig(path, dpi=dpi)
    fig.clear()
    return path


# ------------------------------------------------------------------ the film
def _frame_steps(T, frames):
    if isinstance(frames, bool) or int(frames) != frames or frames < 1:
        raise ConfigError(f"frames: must be an integer >= 1, got {frames}")
    return np.unique(np.linspace(0, T - 1, min(int(frames), T)).round().astype(np.int64))


def _history_lookup(view, known_history, known_steps):
    """For each step, the index of the latest ``known_history`` entry at or before it."""
    T, K = view.t.shape[0], len(view.obstacles) if view.obstacles is not None else 0
    hist = [tuple(h) for h in known_history]
    if not hist:
        raise ConfigError("known_history: expected at least one entry, got none")
    for f, h in enumerate(hist):
        if len(h) != K:
            raise ConfigError(f"known_history[{f}]: expected {K} geometries (one per obstacle), got {len(h)}")
    if known_steps is None:
        steps = np.linspace(0, T - 1, len(hist)).round().astype(np.int64)
    else:
        steps = np.asarray(known_steps)
        if steps.shape != (len(hist),) or not np.issubdtype(steps.dtype, np.integer):
            raise ConfigError(
                f"known_steps: expected {len(hist)} integer step indices, got shape {steps.shape}"
            )
        if np.any(np.diff(steps) < 0) or (steps.size and (steps[0] < 0 or steps[-1] >= T)):
            raise ConfigError(f"known_steps: expected non-decreasing indices in [0, {T}), got {steps.tolist()}")
    return hist, steps


def animate_mission(view, path, *, frames=60, fps=10, known_history=None, known_steps=None, dpi=80):
    """Write a GIF of the agents moving with their trails.

    At most ``frames`` steps, evenly spread over the mission, are drawn.
    With ``known_history`` (2-D), obstacles start red and their known parts
    turn green as they are detected; without it obstacles stay grey.  The
    title shows the time and, when ``view.detected`` is given, the detected
    fraction (mean over obstacles).

    Parameters
    ----------
    view : MissionView
        The mission.
    path : str or os.PathLike
        Output file, ending in ``.gif``.
    frames : int, optional
        Largest number of frames (default 60).
    fps : float, optional
        Frames per second (default 10).
    known_history : sequence of sequence of shapely geometry, optional
        ``(F,)`` snapshots of the known part of every obstacle, each of
        length K (entries may be None or empty).
    known_steps : array_like of int, shape (F,), optional
        Step index (into ``view.t``) of each snapshot, non-decreasing;
        default spread evenly from the first to the last step.
    dpi : float, optional
        Resolution of the frames (default 80).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from matplotlib.animation import PillowWriter

    path = _check_path(path, (".gif",))
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError(f"fps: must be > 0, got {fps}")
    steps = _frame_steps(view.t.shape[0], frames)
    if known_history is not None and view.dim != 2:
        raise ConfigError("known_history: known geometry is drawn in 2-D only; pass None in 3-D")
    hist = None
    if known_history is not None:
        hist, hist_steps = _history_lookup(view, known_history, known_steps)
    fig = _figure(_map_figsize(view) if view.dim == 2 else (6.5, 6.0), dpi, layout="tight")
    if view.dim == 2:
        update = _animation_2d(fig, view, hist, hist_steps if hist else None)
    else:
        update = _animation_3d(fig, view)
    # lay out once, on the last frame, then freeze: a layout pass per frame
    # would double the drawing time
    update(int(steps[-1]))
    fig.canvas.draw()
    fig.set_layout_engine("none")
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi):
        for s in steps:
            update(int(s))
            writer.grab_frame()
    fig.clear()
    return path


def _title(view, s):
    text = f"{view.name}  t = {view.t[s]:.3g} s" if view.name else f"t = {view.t[s]:.3g} s"
    if view.detected is not None and view.detected.shape[1]:
        text += f"  detected {float(np.mean(view.detected[s])):.0%}"
    return text


def _animation_2d(fig, view, hist, hist_steps):
    ax = fig.add_subplot()
    geoms = _planar_geoms(view.obstacles)
    _add_polygons(ax, geoms, UNDETECTED_COLOR if hist is not None else OBSTACLE_COLOR)
    lo, hi = _limits(view)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"x [{view.units}]")
    ax.set_ylabel(f"y [{view.units}]")
    n = view.n_agents
    colors = _agent_colors(n)
    trails = [ax.plot([], [], color=colors[i], lw=1.2, zorder=3)[0] for i in range(n)]
    heads = ax.scatter(view.p[0, :, 0], view.p[0, :, 1], s=28, c=colors, edgecolors="k", linewidths=0.6,
                       zorder=4)
    state = {"known": None, "entry": None, "foot": None}

    def update(s):
        if hist is not None:
            entry = int(np.searchsorted(hist_steps, s, side="right")) - 1
            if entry != state["entry"]:
                if state["known"] is not None:
                    state["known"].remove()
                state["known"] = _add_polygons(ax, hist[entry], DETECTED_COLOR, zorder=1.1) if entry >= 0 \
                    else None
                state["entry"] = entry
        for i, line in enumerate(trails):
            line.set_data(view.p[: s + 1, i, 0], view.p[: s + 1, i, 1])
        heads.set_offsets(view.p[s, :, :2])
        if state["foot"] is not None:
            state["foot"].remove()
        state["foot"] = _footprint_collection(view, s, colors)
        if state["foot"] is not None:
            ax.add_collection(state["foot"], autolim=False)
        ax.set_title(_title(view, s), fontsize=10)

    return update


def _animation_3d(fig, view):
    ax = fig.add_subplot(projection="3d")
    coll = _mesh_collection(view, 1500)
    if coll is not None:
        ax.add_collection3d(coll)
    _set_3d_limits(ax, view)
    n = view.n_agents
    colors = _agent_colors(n)
    trails = [ax.plot([], [], [], color=colors[i], lw=1.2)[0] for i in range(n)]
    heads = [ax.plot([], [], [], "o", ms=5, mfc=colors[i], mec="k", mew=0.6)[0] for i in range(n)]

    def update(s):
        for i in range(n):
            trails[i].set_data_3d(view.p[: s + 1, i, 0], view.p[: s + 1, i, 1], view.p[: s + 1, i, 2])
            heads[i].set_data_3d(view.p[s : s + 1, i, 0], view.p[s : s + 1, i, 1], view.p[s : s + 1, i, 2])
        ax.set_title(_title(view, s), fontsize=10)

    return update


# ------------------------------------------------------------- run files
def _known_from_json(known, dim):
    """Per-obstacle known parts (2-D shapely geometries) from ``known.json`` content."""
    if known is None or dim != 2:
        return None
    import shapely.geometry

    parts = known.get("parts") if isinstance(known, dict) else known
    if parts is None:
        return None
    return [None if g is None else shapely.geometry.shape(g) for g in parts]


def _view(scenario, arrays, *, known=None, collision_omega=None):
    sc = scenario
    omega = collision_omega if collision_omega is not None else (
        sc.collision_term.omega if sc.collision_term is not None else 1.0)
    return MissionView(
        grid=sc.grid,
        obstacles=sc.obstacles,
        t=arrays["t"],
        p=arrays["p"],
        J_df=arrays.get("J_df"),
        J_ca=arrays.get("J_ca"),
        J=arrays.get("J"),
        omega=omega,
        descriptors=tuple(sc.descriptors),
        threshold=sc.sensing.threshold if sc.sensing.detection else None,
        known=_known_from_json(known, sc.grid.dim),
        dstar_final=arrays.get("final_dstar"),
        coverage_final=arrays.get("final_coverage"),
        name=sc.name,
        detected=arrays.get("detected"),
    )


def plot_run(result, out_dir, *, plots=True, animate=False):
    """Draw ``mission.png`` and ``cost.png`` (and ``mission.gif``) for a finished run.

    Returns the list of files written.
    """
    from pathlib import Path

    from .results import trajectory_arrays

    out = Path(out_dir)
    view = _view(result.scenario, trajectory_arrays(result), known=result.known_geometry)
    history = None
    sensor = result.sensor
    if animate and sensor is not None and view.dim == 2 and getattr(sensor, "history", None) is not None:
        steps = _frame_steps(view.t.shape[0], 60)
        history = ([sensor.known_at(int(k)) for k in steps], steps)
    return _draw_all(view, out, plots=plots, animate=animate, history=history)


def _draw_all(view, out, *, plots, animate, history=None):
    from .fileio import atomic_write

    written = []
    jobs = []
    if plots:
        jobs += [(plot_mission, "mission.png"), (plot_cost, "cost.png")]
    if animate:
        def gif(v, path):
            if history is None:
                return animate_mission(v, path)
            return animate_mission(v, path, known_history=history[0], known_steps=history[1])

        jobs.append((gif, "mission.gif"))
    for fn, name in jobs:
        target = out / name
        # draw to a temporary name, then rename: never a half-written figure
        tmp = out / f".{target.stem}.partial{target.suffix}"
        fn(view, tmp)
        with atomic_write(target, "wb") as fh:
            fh.write(tmp.read_bytes())
        tmp.unlink()
        written.append(target)
    return written


def plot_saved_run(run_dir, *, animate=False):
    """Redraw the figures of a run directory from its saved files (``descswarm plot``)."""
    from pathlib import Path

    from .errors import MapError
    from .mapfile import load_map
    from .results import load_run

    run = load_run(run_dir)
    out = Path(run_dir)
    if not (out / "resolved.yaml").exists():
        raise MapError(f"{out}: no resolved.yaml to rebuild the map from")
    sc = load_map(out / "resolved.yaml", check_memory=False)
    view = _view(sc, run["arrays"], known=run["known"])
    return _draw_all(view, out, plots=True, animate=animate)
