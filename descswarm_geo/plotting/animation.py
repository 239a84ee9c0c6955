"""A GIF of the agents moving with their trails, obstacles turning green as they are detected.

Moving obstacles are drawn at their recorded pose in every frame.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from ._common import (
    _add_polygons,
    _agent_colors,
    _check_path,
    _figure,
    _footprint_collection,
    _limits,
    _map_figsize,
    _planar_geoms,
    _posed_geoms,
)
from .three_d import _decimated, _mesh_collection, _posed_triangles, _set_3d_limits
from .view import DETECTED_COLOR, OBSTACLE_COLOR, UNDETECTED_COLOR

__all__ = ["animate_mission", "frame_steps"]


def frame_steps(T, frames):
    """Indices of at most ``frames`` of ``T`` recorded steps, evenly spread, ends included.

    Examples
    --------
    >>> frame_steps(11, 3).tolist()
    [0, 5, 10]
    """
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
            raise ConfigError(
                f"known_history[{f}]: expected {K} geometries (one per obstacle), got {len(h)}"
            )
    if known_steps is None:
        steps = np.linspace(0, T - 1, len(hist)).round().astype(np.int64)
    else:
        steps = np.asarray(known_steps)
        if steps.shape != (len(hist),) or not np.issubdtype(steps.dtype, np.integer):
            raise ConfigError(
                f"known_steps: expected {len(hist)} integer step indices, got shape {steps.shape}"
            )
        if np.any(np.diff(steps) < 0) or (steps.size and (steps[0] < 0 or steps[-1] >= T)):
            raise ConfigError(
                f"known_steps: expected non-decreasing indices in [0, {T}), got {steps.tolist()}"
            )
    return hist, steps


def animate_mission(view, path, *, frames=60, fps=10, known_history=None, known_steps=None, dpi=80):
    """Write a GIF of the agents moving with their trails.

    At most ``frames`` steps, evenly spread over the mission, are drawn.
    With ``known_history`` (2-D), obstacles start red and their known parts
    turn green as they are detected; without it obstacles stay grey.  Moving
    obstacles (``view.obstacle_pose``) are drawn at their pose in each frame.  The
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
    steps = frame_steps(view.t.shape[0], frames)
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
    fill = UNDETECTED_COLOR if hist is not None else OBSTACLE_COLOR
    moving = view.moving
    if len(geoms) and moving.any():  # the static ones once, the moving ones in every frame
        _add_polygons(ax, [g for g, m in zip(geoms, moving) if not m], fill)
        movers = np.flatnonzero(moving)
    else:
        _add_polygons(ax, geoms, fill)
        movers = None
    lo, hi = _limits(view)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"x [{view.units}]")
    ax.set_ylabel(f"y [{view.units}]")
    n = view.n_agents
    colors = _agent_colors(n)
    trails = [ax.plot([], [], color=colors[i], lw=1.2, zorder=3)[0] for i in range(n)]
    heads = ax.scatter(
        view.p[0, :, 0], view.p[0, :, 1], s=28, c=colors, edgecolors="k", linewidths=0.6, zorder=4
    )
    state = {"known": None, "entry": None, "foot": None, "moving": None}

    def update(s):
        if movers is not None:
            if state["moving"] is not None:
                state["moving"].remove()
            state["moving"] = _add_polygons(ax, _posed_geoms(view, geoms, s, movers), fill)
            if state["moving"] is not None:
                state["moving"].set_gid("moving_obstacles")
        if hist is not None:
            entry = int(np.searchsorted(hist_steps, s, side="right")) - 1
            if entry != state["entry"]:
                if state["known"] is not None:
                    state["known"].remove()
                state["known"] = (
                    _add_polygons(ax, hist[entry], DETECTED_COLOR, zorder=1.1)
                    if entry >= 0
                    else None
                )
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
    moving = view.moving
    coll = _mesh_collection(view, 1500, which=~moving if moving.any() else None)
    if coll is not None:
        ax.add_collection3d(coll)
    movers = None
    if moving.any():  # the moving meshes' triangles, moved in every frame
        tris, owner = _decimated(view, 1500)
        sel = moving[owner]
        tris, owner = tris[sel], owner[sel]
        movers = _mesh_collection(view, 1500, step=0, which=moving)
        movers.set_gid("moving_obstacles")
        ax.add_collection3d(movers)
    _set_3d_limits(ax, view)
    n = view.n_agents
    colors = _agent_colors(n)
    trails = [ax.plot([], [], [], color=colors[i], lw=1.2)[0] for i in range(n)]
    heads = [ax.plot([], [], [], "o", ms=5, mfc=colors[i], mec="k", mew=0.6)[0] for i in range(n)]

    def update(s):
        if movers is not None:
            movers.set_verts(_posed_triangles(view, tris, owner, s))
        for i in range(n):
            trails[i].set_data_3d(
                view.p[: s + 1, i, 0], view.p[: s + 1, i, 1], view.p[: s + 1, i, 2]
            )
            heads[i].set_data_3d(
                view.p[s : s + 1, i, 0], view.p[s : s + 1, i, 1], view.p[s : s + 1, i, 2]
            )
        ax.set_title(_title(view, s), fontsize=10)

    return update
