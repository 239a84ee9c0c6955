"""Readers for the map formats robotics users already have.

Each reader takes a path (and ``where``, the caller's file and key path used
to prefix error messages, e.g. ``"maps/x.yaml: obstacles[3].occupancy"``;
default: the path itself) and returns plain shapely polygons in metres plus
the map's extent, ready for the 2-D obstacle backend:

* :func:`read_ros_map` -- ROS map_server / Nav2 YAML + PGM or PNG image;
* :func:`read_movingai` -- MovingAI ``.map`` grid benchmarks;
* :func:`read_geojson` -- GeoJSON floor plans (lon/lat or metres);
* :func:`occupancy_to_polygons` -- any boolean occupancy raster.

Every malformed input raises :class:`~descswarm_geo.errors.MapError` whose
message starts with ``where`` and the file read, then the key path inside
that file: ``maps/x.yaml: obstacles[3].occupancy: ros/map.yaml: resolution:
must be > 0, got -0.05``.  The file is not repeated when ``where`` already
names it; without ``where`` the message starts with the file.  Bad keyword
arguments of the Python API itself (not of a file) raise ``ValueError`` /
:class:`~descswarm_geo.errors.ConfigError`.
"""

from .geojson import TangentPlane, VectorMap, read_geojson
from .movingai import read_movingai
from .raster import RasterMap, occupancy_to_polygons, raster_extent
from .ros import read_ros_map

__all__ = [
    "RasterMap",
    "TangentPlane",
    "VectorMap",
    "occupancy_to_polygons",
    "raster_extent",
    "read_geojson",
    "read_movingai",
    "read_ros_map",
]
