"""descswarm_geo: swarm coverage control with obstacle and collision avoidance
on real geometry, after the descriptor-function framework of Innocenti, Pollini
et al.

The top level is flat and lazy::

    import descswarm_geo as ds

    scenario = ds.load_map("maps/fig3.yaml")        # a Scenario
    result = ds.Simulation(scenario).run()          # a Result
    ds.save_run(result, "runs/fig3")                # a run directory
    run = ds.load_run("runs/fig3")                  # read back: arrays, metrics, map
    result = ds.run_mission("maps/fig8.yaml", steps=200)

``load_map``, ``Simulation``, ``run_mission``, ``load_run`` and ``save_run``
load their modules on first use (PEP 562), so ``import descswarm_geo`` stays
light: heavy dependencies (scipy, shapely, trimesh, numba, matplotlib, dask)
load only when used.
"""

import importlib

from .errors import (
    ConfigError,
    DescswarmError,
    GainWarning,
    GeometryError,
    GeometryWarning,
    MapError,
    ParameterWarning,
    ResourceError,
)
from .grid import Grid

__version__ = "0.1.0"

#: public names loaded on first access: name -> module that defines it
_LAZY = {
    "load_map": "mapfile",
    "Simulation": "simulation",
    "run_mission": "rundir",
    "load_run": "rundir",
    "save_run": "rundir",
}

__all__ = [
    "ConfigError",
    "DescswarmError",
    "GainWarning",
    "GeometryError",
    "GeometryWarning",
    "Grid",
    "MapError",
    "ParameterWarning",
    "ResourceError",
    "Simulation",
    "__version__",
    "load_map",
    "load_run",
    "run_mission",
    "save_run",
]


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later accesses skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
