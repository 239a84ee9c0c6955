"""descswarm_geo: swarm coverage control with obstacle and collision avoidance
on real geometry, after the descriptor-function framework of Innocenti, Pollini
et al.

Heavy dependencies (shapely, trimesh, matplotlib, dask) load only when used.
"""

from .errors import (
    ConfigError,
    DescswarmError,
    GainWarning,
    GeometryError,
    MapError,
    ParameterWarning,
    ResourceError,
)
from .grid import Grid

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "DescswarmError",
    "GainWarning",
    "GeometryError",
    "Grid",
    "MapError",
    "ParameterWarning",
    "ResourceError",
    "__version__",
]
