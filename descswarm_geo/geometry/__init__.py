"""Obstacle geometry: one interface, a 2-D (shapely) and a 3-D (trimesh + FCL) backend.

The backends are imported lazily, so importing this package (or the
controller, which only needs :mod:`.base`) does not load shapely or trimesh.
"""

from .base import NearestPoints, ObstacleSet, empty_nearest, nearest

__all__ = ["MeshObstacles", "NearestPoints", "ObstacleSet", "PolygonObstacles", "empty_nearest", "nearest"]


def __getattr__(name):
    if name == "PolygonObstacles":
        from .planar import PolygonObstacles

        return PolygonObstacles
    if name == "MeshObstacles":
        from .mesh import MeshObstacles

        return MeshObstacles
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
