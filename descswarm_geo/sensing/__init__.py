r"""Sensor field of view and incremental obstacle detection (Section II-E, Fig. 6).

An obstacle is unknown until it enters an agent's sensed region, the
super-level set ``{q : d_i(p_i, q) >= tau}`` of its descriptor; only what is
known acts on the controller.  The model (sensed regions, known parts,
occlusion, safety, fractions) is described in ``docs/sensing.md``.

Modules: :mod:`.base` (checks, :func:`in_sensed_region`, :class:`Sensor`),
:mod:`.visibility` (2-D polygons and ray casting), :mod:`.planar`
(:class:`PlanarSensor`), :mod:`.mesh` (:class:`MeshSensor`); the 3-D known
set is :class:`~descswarm_geo.geometry.known.KnownSurfaces`.  Importing this
package loads neither shapely nor trimesh.

Examples
--------
>>> import numpy as np
>>> from descswarm_geo import Grid
>>> from descswarm_geo.descriptors import Sigmoid
>>> from descswarm_geo.geometry.planar import PolygonObstacles, box
>>> obs = PolygonObstacles([box([2, -1], [4, 1]), box([10, -1], [12, 1])], ["near", "far"])
>>> sensor = PlanarSensor(obs, Grid.from_bounds([[-5, -5], [15, 5]], 0.25), [Sigmoid(range=3.0)],
...                       threshold=0.5, states=np.array([[0.0, 0.0, 0.0]]))
>>> sensor.fractions().round(3).tolist(), sensor.known_obstacles().names
([0.471, 0.0], ('near',))
>>> sensor.update(np.array([[7.5, 0.0, 0.0]]))
True
>>> sensor.fractions().round(3).tolist(), sensor.first_seen.tolist()
([0.471, 0.221], [0, 1])
"""

from __future__ import annotations

import warnings

from ..errors import ParameterWarning
from ..geometry.known import KnownSurfaces
from .base import Sensor, in_sensed_region, known_parts
from .mesh import MeshSensor
from .moving import MovingSensor
from .planar import PlanarSensor
from .visibility import sensed_region, visibility_polygon

__all__ = [
    "KnownSurfaces",
    "MeshSensor",
    "MovingSensor",
    "PlanarSensor",
    "Sensor",
    "in_sensed_region",
    "known_parts",
    "make_sensor",
    "sensed_region",
    "visibility_polygon",
]


def make_sensor(scenario, *, history=False, moving=None, **options) -> Sensor:
    """The sensor of a scenario, having sensed its initial states (step 0).

    Parameters
    ----------
    scenario : Scenario
        Uses ``obstacles``, ``grid``, ``descriptors``, ``sensing`` (threshold,
        occlusion), ``known`` and ``initial_states``.
    history : bool, optional
        Keep the history of changes (see :class:`PlanarSensor`).
    moving : MovingObstacles, optional
        The true obstacles when some move (default: the scenario's at t = 0):
        the sensor is then a :class:`MovingSensor` that senses them at their
        current time.
    **options
        Passed on: ``segments``, ``rays`` (2-D), ``max_edge`` (3-D).

    Returns
    -------
    PlanarSensor or MeshSensor

    Warns
    -----
    UserWarning
        When some agent's sensing range is not larger than the obstacle
        term's safety distance r: it can come within r of an obstacle before
        seeing it.
    """
    sc = scenario
    obstacles = sc.obstacles
    if obstacles is None:
        if sc.grid.dim == 2:
            from ..geometry.planar import PolygonObstacles

            obstacles = PolygonObstacles([])
        else:
            from ..geometry.mesh import MeshObstacles

            obstacles = MeshObstacles([])
    cls = PlanarSensor if sc.grid.dim == 2 else MeshSensor
    if sc.moving:
        cls = MovingSensor
        obstacles = moving if moving is not None else sc.obstacles_at(0.0)
    sensor = cls(
        obstacles,
        sc.grid,
        sc.descriptors,
        threshold=sc.sensing.threshold,
        occlusion=sc.sensing.occlusion,
        known=sc.known,
        states=sc.initial_states,
        history=history,
        **options,
    )
    term = sc.obstacle_term
    if term is not None:
        short = [i for i, ls in enumerate(sensor.level_sets) if ls.empty or ls.radius <= term.r]
        if short:
            warnings.warn(
                f"sensing: agents {short[:5]}{'...' if len(short) > 5 else ''} sense no farther "
                f"than the obstacle term's r = {term.r:g} at tau = {sensor.threshold:g}, so they "
                "can come within r of an obstacle before detecting it",
                ParameterWarning,
                stacklevel=2,
            )
    return sensor
