"""The mission map: obstacles, trajectories, start and end markers, footprints (Fig. 6 style)."""

from __future__ import annotations

import numpy as np

from ._common import (
    _add_polygons,
    _agent_colors,
    _background,
    _check_path,
    _figure,
    _footprint_collection,
    _heading_marker,
    _legend,
    _limits,
    _map_figsize,
    _obstacle_tracks,
    _planar_geoms,
    _polygon_path,
    _posed_geoms,
    _proxy,
)
from .three_d import _draw_3d
from .view import (
    _AGENT_COLORS,
    AREA_HATCH_COLOR,
    AREA_OUTSIDE_COLOR,
    DETECTED_COLOR,
    OBSTACLE_COLOR,
    UNDETECTED_COLOR,
)

__all__ = ["draw_mission", "mission_figure", "plot_mission"]

#: about this many heading arrows along each drawn path
HEADING_ARROWS = 12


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
    Cells outside the coverage area (``view.area``: the unknown space of an
    occupancy map) are drawn light grey and hatched over the background, under
    the obstacles; the artist's gid is ``"outside_area"``.

    Moving obstacles (``view.obstacle_pose``) are filled at their final pose
    with the others (gid ``"obstacles"``), outlined dashed at their first
    recorded pose (gid ``"obstacle_start"``), and the path of each one's
    reference point is a thin line (gid ``"obstacle_path"``).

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
    if view.area is not None and not view.area.all():
        _draw_outside_area(ax, view)
    geoms = _planar_geoms(view.obstacles)
    if len(geoms):
        final = _posed_geoms(view, geoms, -1)  # the moving obstacles at their final pose
        if view.known is None:
            fill = OBSTACLE_COLOR
            patch = _add_polygons(ax, final, fill, label="obstacle")
        else:
            fill = UNDETECTED_COLOR
            patch = _add_polygons(ax, final, fill, label="undetected obstacle")
            known = _add_polygons(ax, view.known, DETECTED_COLOR, label="detected", zorder=1.1)
            if known is None:
                _proxy(ax, "detected", color=DETECTED_COLOR, lw=6)
            else:
                known.set_gid("known")
        if patch is not None:
            patch.set_gid("obstacles")
        if view.moving.any():
            _draw_moving_2d(ax, view, geoms, fill)
    _draw_agents_2d(ax, view)
    lo, hi = _limits(view)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"x [{view.units}]")
    ax.set_ylabel(f"y [{view.units}]")
    return image


def _draw_moving_2d(ax, view, geoms, fill):
    """The moving obstacles' start pose (outlined) and their reference points' paths.

    The start outline's gid is ``"obstacle_start"``, each path's ``"obstacle_path"``;
    the final pose is filled with the other obstacles.
    """
    from matplotlib.colors import to_rgb
    from matplotlib.patches import PathPatch

    which, tracks = _obstacle_tracks(view)
    edge = tuple(0.6 * c for c in to_rgb(fill))
    path = _polygon_path(_posed_geoms(view, geoms, 0, which))
    if path is not None:
        start = PathPatch(path, facecolor="none", edgecolor=fill, linestyle="--", linewidth=0.9,
                          alpha=0.8, zorder=1.05, label="moving obstacle at start")
        start.set_gid("obstacle_start")
        ax.add_patch(start)
    for j in range(which.size):
        (line,) = ax.plot(tracks[:, j, 0], tracks[:, j, 1], color=edge, lw=0.8, zorder=1.2,
                          label="moving obstacle path" if j == 0 else None)
        line.set_gid("obstacle_path")


def _draw_outside_area(ax, view):
    """The cells outside the coverage area: light grey, exactly the cells, hatched on top."""
    from matplotlib.colors import ListedColormap

    g = view.grid
    outside = (~view.area).reshape(g.shape).T  # axis 0 = x -> columns
    image = ax.imshow(
        np.ma.masked_where(~outside, np.ones(outside.shape)),
        origin="lower",
        extent=(g.lo[0], g.hi[0], g.lo[1], g.hi[1]),
        cmap=ListedColormap([AREA_OUTSIDE_COLOR]),
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
        zorder=0.5,
    )
    image.set_gid("outside_area")
    x, y = g.axis_centres(0), g.axis_centres(1)
    if x.size > 1 and y.size > 1:  # the hatching follows the cell centres' contour
        with _hatch_color(AREA_HATCH_COLOR):
            ax.contourf(x, y, outside.astype(float), levels=[0.5, 1.5], colors="none",
                        hatches=["///"], zorder=0.6)
    ax.fill([], [], facecolor=AREA_OUTSIDE_COLOR, edgecolor=AREA_HATCH_COLOR, hatch="///",
            label="unknown / outside the area")
    return image


def _hatch_color(color):
    import matplotlib

    return matplotlib.rc_context({"hatch.color": color, "hatch.linewidth": 0.5})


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
        ax.plot(
            x[-1],
            y[-1],
            marker=_heading_marker(th),
            ms=11,
            color=colors[i],
            mec="k",
            mew=0.6,
            zorder=4,
        )
    arrows = _draw_headings(ax, view, colors)
    if not labelled:
        _proxy(ax, f"trajectories ({n} agents)", color=colors[n // 2], lw=1.3)
    _proxy(ax, "start", marker="o", ls="none", ms=5, mfc="white", mec="k")
    _proxy(ax, "end (heading)", marker=_heading_marker(0.0), ls="none", ms=11, mfc="white", mec="k")
    if arrows:
        _proxy(ax, "heading (unicycles)", marker=r"$\rightarrow$", ls="none", ms=9, color="k")
    if foot is not None:
        tau = "0.5 peak" if view.threshold is None else f"{view.threshold:g}"
        _proxy(ax, f"final footprint (tau = {tau})", color="k", ls="--", lw=1.0)


def _draw_headings(ax, view, colors):
    """Small arrows along the path of each agent in ``view.headings``, every k steps.

    Returns whether any were drawn."""
    if view.headings is None or not view.headings.any():
        return False
    T = view.p.shape[0]
    every = max(1, T // HEADING_ARROWS)
    k = np.arange(0, T, every)
    lo, hi = _limits(view)
    size = 0.025 * float(np.max(np.asarray(hi) - np.asarray(lo)))
    for i in np.flatnonzero(view.headings):
        x, y, th = view.p[k, i, 0], view.p[k, i, 1], view.p[k, i, 2]
        ax.quiver(
            x, y, size * np.cos(th), size * np.sin(th), color=colors[i], angles="xy",
            scale_units="xy", scale=1.0, width=0.004, headwidth=4, headlength=4, zorder=3.5,
        )
    return True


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
    square at the end.  Moving obstacles (``view.obstacle_pose``) at their
    final pose with the path of their reference point, and in 2-D their first
    pose outlined (:func:`draw_mission`).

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
    >>> import numpy as np
    >>> from descswarm_geo.grid import Grid
    >>> from descswarm_geo.plotting import MissionView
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
