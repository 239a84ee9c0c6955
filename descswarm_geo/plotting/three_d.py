"""3-D missions: the obstacle meshes (decimated, tinted by detection) and the trajectories.

Moving obstacles are drawn at their final pose with the paths of their reference points.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ._common import _agent_colors, _limits, _obstacle_tracks, _proxy
from .view import _AGENT_COLORS, DETECTED_COLOR, MAX_MESH_FACES, OBSTACLE_COLOR, UNDETECTED_COLOR


def _meshes(obstacles):
    """The (vertices, faces) of each obstacle of a 3-D set."""
    if obstacles is None or len(obstacles) == 0:
        return []
    for attr in ("meshes", "geoms"):
        items = getattr(obstacles, attr, None)
        if items is not None:
            items = list(items)
            if all(hasattr(m, "vertices") and hasattr(m, "faces") for m in items):
                return [
                    (np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64))
                    for m in items
                ]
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


def _decimated(view, max_faces):
    """The drawn triangles ``(F, 3, 3)`` of the map meshes and their owners ``(F,)``, or None.

    At most ``max_faces`` of them (:func:`_face_budget`), at the map pose.
    """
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
    return np.concatenate(tris), np.concatenate(owner)


def _posed_triangles(view, tris, owner, step):
    """``tris`` with each moving obstacle's triangles moved to its pose at ``step``."""
    moving = view.moving
    if not moving.any():
        return tris
    from .poses import transform_points

    out = tris.copy()
    for k in np.flatnonzero(moving):
        sel = owner == k
        pts = transform_points(tris[sel].reshape(-1, 3), view.obstacle_pose[step, k],
                               view.obstacle_ref[k])
        out[sel] = pts.reshape(-1, 3, 3)
    return out


def _mesh_collection(view, max_faces, *, step=-1, which=None):
    """A Poly3DCollection of the obstacle triangles, at most ``max_faces`` of them.

    Moving obstacles are drawn at their pose at recorded step ``step``; ``which``
    (a ``(K,)`` bool mask) keeps only those obstacles (None when it keeps none).
    """
    from matplotlib.colors import to_rgba
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    drawn = _decimated(view, max_faces)
    if drawn is None:
        return None
    tris, owner = drawn
    K = len(view.obstacles)
    if which is not None:
        sel = np.asarray(which)[owner]
        if not sel.any():
            return None
        tris, owner = tris[sel], owner[sel]
    tris = _posed_triangles(view, tris, owner, step)
    if view.detected is not None:
        frac = np.clip(view.detected[-1], 0.0, 1.0)
        red, green = np.array(to_rgba(UNDETECTED_COLOR)), np.array(to_rgba(DETECTED_COLOR))
        colors = (1 - frac)[:, None] * red + frac[:, None] * green
    else:
        colors = np.tile(to_rgba(OBSTACLE_COLOR), (K, 1))
    face = colors[owner]
    face[:, 3] = 0.45
    kw = {"facecolors": face, "edgecolors": (0.19, 0.19, 0.19, 0.25), "linewidths": 0.2}
    try:
        coll = Poly3DCollection(tris, shade=True, **kw)
    except TypeError:  # matplotlib < 3.7 has no shading
        coll = Poly3DCollection(tris, **kw)
    coll.set_gid("obstacles")
    return coll


def _draw_3d(ax, view, *, max_faces=MAX_MESH_FACES):
    coll = _mesh_collection(view, max_faces)
    if coll is not None:
        ax.add_collection3d(coll)
        if view.detected is not None:
            _proxy(ax, "undetected obstacle", color=UNDETECTED_COLOR, lw=6)
            _proxy(ax, "detected", color=DETECTED_COLOR, lw=6)
        else:
            _proxy(ax, "obstacle", color=OBSTACLE_COLOR, lw=6)
    _, tracks = _obstacle_tracks(view)
    for j in range(tracks.shape[1]):
        (line,) = ax.plot(tracks[:, j, 0], tracks[:, j, 1], tracks[:, j, 2], color="0.25",
                          lw=0.8, label="moving obstacle path" if j == 0 else None)
        line.set_gid("obstacle_path")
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
