"""Obstacle geometry at a pose: the rigid motion that ``obstacle_pose`` records.

A pose is ``(dx, dy, yaw)`` in 2-D and ``(dx, dy, dz, yaw)`` in 3-D: the
obstacle's map geometry is rotated by ``yaw`` (radians, counter-clockwise
about +z) about its reference point ``c``, then translated by ``d``::

    x' = R(yaw) (x - c) + c + d

so the reference point itself moves to ``c + d``.  The zero pose is the map
geometry.  shapely (2-D) and trimesh (3-D) are imported inside the functions.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..rigid import body_to_world, rotation

__all__ = [
    "moving_obstacles",
    "pose_matrix",
    "posed_geometry",
    "reference_points",
    "transform_points",
]


def _checked(pose, ref):
    """``(pose, ref)`` as float arrays of shapes (m + 1,) and (m,), m = 2 or 3."""
    pose = np.asarray(pose, dtype=float)
    ref = np.asarray(ref, dtype=float)
    m = ref.shape[0] if ref.ndim == 1 else 0
    if m not in (2, 3) or pose.shape != (m + 1,):
        raise ConfigError(
            f"pose: expected (m + 1,) values for a reference point of m = 2 or 3 coordinates, "
            f"got pose {pose.shape} and reference point {ref.shape}"
        )
    return pose, ref


def pose_matrix(pose, ref):
    """The homogeneous matrix of a pose about a reference point.

    Parameters
    ----------
    pose : array_like of shape (m + 1,)
        ``(dx, dy, yaw)`` (m = 2) or ``(dx, dy, dz, yaw)`` (m = 3), yaw in radians.
    ref : array_like of shape (m,)
        The reference point the rotation is about (the obstacle's centroid in the map).

    Returns
    -------
    ndarray of shape (m + 1, m + 1)
        ``M`` with ``M @ [x, 1] = [R(yaw) (x - ref) + ref + d, 1]``.

    Examples
    --------
    >>> M = pose_matrix([1.0, 0.0, np.pi / 2], [2.0, 2.0])
    >>> np.round(M @ [3.0, 2.0, 1.0], 12).tolist()  # (3, 2) turns to (2, 3), then moves +x
    [3.0, 3.0, 1.0]
    """
    pose, ref = _checked(pose, ref)
    m = ref.shape[0]
    rot = rotation(pose[-1], m)
    M = np.eye(m + 1)
    M[:m, :m] = rot
    M[:m, m] = ref - rot @ ref + pose[:m]
    return M


def posed_geometry(geom, pose, ref):
    """An obstacle's map geometry moved to ``pose``; the input is not modified.

    Parameters
    ----------
    geom : shapely geometry (2-D) or trimesh.Trimesh (3-D)
        The obstacle as given in the map.
    pose : array_like of shape (3,) or (4,)
        ``(dx, dy, yaw)`` for a shapely geometry, ``(dx, dy, dz, yaw)`` for a mesh.
    ref : array_like of shape (2,) or (3,)
        Its reference point (:func:`reference_points`).

    Returns
    -------
    shapely geometry or trimesh.Trimesh
        A new geometry, rotated by yaw about ``ref`` then translated
        (:func:`shapely.affinity.affine_transform`; a transformed copy of the mesh).

    Examples
    --------
    >>> import shapely
    >>> square = shapely.box(0.0, 0.0, 2.0, 2.0)
    >>> moved = posed_geometry(square, [5.0, 0.0, np.pi / 4], [1.0, 1.0])
    >>> [round(v, 9) for v in moved.bounds]  # a diamond around (6, 1)
    [4.585786438, -0.414213562, 7.414213562, 2.414213562]
    """
    M = pose_matrix(pose, ref)
    if M.shape == (3, 3):
        from shapely import affinity

        return affinity.affine_transform(geom, [M[0, 0], M[0, 1], M[1, 0], M[1, 1], M[0, 2],
                                                M[1, 2]])
    moved = geom.copy()
    moved.apply_transform(M)
    return moved


def transform_points(points, pose, ref):
    """Points ``(P, m)`` moved by a pose about ``ref`` (the vertices of a posed mesh): the
    simulation's own transform, :func:`~descswarm_geo.rigid.body_to_world`."""
    pose, ref = _checked(pose, ref)
    return body_to_world(points, ref, pose)


def reference_points(obstacles):
    """The reference point of each obstacle: its centroid in the map.

    Parameters
    ----------
    obstacles : ObstacleSet or None
        2-D: ``.geoms`` of shapely regions; 3-D: ``.meshes`` (or ``.geoms``)
        of trimesh meshes.

    Returns
    -------
    ndarray of shape (K, m)
        2-D: the area centroid (:func:`shapely.centroid`; a circle's or a box's
        centre); 3-D: the mesh's ``centroid`` (area-weighted over its faces; a
        box's or a sphere's centre).  ``(0, 2)`` for no obstacles.
    """
    if obstacles is None or len(obstacles) == 0:
        return np.zeros((0, getattr(obstacles, "dim", 2)))
    meshes = getattr(obstacles, "meshes", None)
    if meshes is None and getattr(obstacles, "dim", 2) == 3:
        meshes = getattr(obstacles, "geoms", None)
    if meshes is not None:
        return np.array([np.asarray(m.centroid, dtype=float) for m in meshes]).reshape(-1, 3)
    import shapely

    geoms = np.empty(len(obstacles.geoms), dtype=object)
    geoms[:] = list(obstacles.geoms)
    return shapely.get_coordinates(shapely.centroid(geoms)).reshape(-1, 2)


def moving_obstacles(obstacle_pose):
    """Which obstacles move: ``(K,)`` bool, True where any recorded pose is not zero.

    Parameters
    ----------
    obstacle_pose : ndarray of shape (T, K, m + 1) or None
        The recorded poses; None (a run without moving obstacles) gives ``(0,)``.
    """
    if obstacle_pose is None:
        return np.zeros(0, dtype=bool)
    return np.any(np.asarray(obstacle_pose) != 0.0, axis=(0, 2))
