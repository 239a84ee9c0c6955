"""Obstacle geometry: one interface, a 2-D (shapely) and a 3-D (trimesh + FCL) backend.

The backends are imported lazily, so importing this package (or the
controller, which only needs :mod:`.base`) does not load shapely or trimesh.
:class:`~.known.KnownSurfaces` is the known part of 3-D obstacles that a
sensor builds.
"""

from .base import NearestPoints, ObstacleSet, empty_nearest

__all__ = [
    "KnownSurfaces",
    "MeshObstacles",
    "NearestPoints",
    "ObstacleSet",
    "PolygonObstacles",
    "empty_nearest",
]


def __getattr__(name):
    if name == "PolygonObstacles":
        from .planar import PolygonObstacles

        return PolygonObstacles
    if name == "MeshObstacles":
        from .mesh import MeshObstacles

        return MeshObstacles
    if name == "KnownSurfaces":
        from .known import KnownSurfaces

        return KnownSurfaces
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
