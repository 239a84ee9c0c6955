"""Figures of a finished mission, drawn from plain arrays.

Everything here works from a :class:`MissionView`: the grid, the obstacles,
the saved trajectories and costs, and optionally the final fields and the
detection record.  Nothing here reads a run directory or a map file:
:mod:`descswarm_geo.rundir` builds the view from the files of a run
(``descswarm plot RUN_DIR`` redraws without re-running the simulation).

* :func:`plot_mission` -- map, obstacles (red / green by detection as in
  Fig. 6 of the paper), trajectories, start / end markers and final sensor
  footprints; 3-D missions get a 3-D axes with the obstacle meshes
  (:mod:`.mission`, :mod:`.three_d`).
* :func:`plot_cost` -- J, J_df and omega J_ca against time (Figs. 8c, 9c;
  :mod:`.cost`).
* :func:`animate_mission` -- a GIF of the agents moving, with trails
  (:mod:`.animation`).
* :func:`posed_geometry` -- an obstacle's map geometry at a recorded pose
  (moving obstacles, ``obstacle_pose``; :mod:`.poses`).

matplotlib is imported inside the functions, never at import time.  Figures
are :class:`matplotlib.figure.Figure` objects on an Agg canvas that are never
registered with pyplot, so no global backend is switched, nothing needs
closing, and the functions are safe to call from worker threads.

Examples
--------
>>> import numpy as np
>>> from descswarm_geo.grid import Grid
>>> view = MissionView(Grid.from_bounds([[0, 0], [10, 10]], 1.0), None,
...                    t=np.arange(3.0), p=np.zeros((3, 2, 3)))
>>> view.n_agents, view.dim
(2, 2)
"""

from .animation import animate_mission, frame_steps
from .cost import cost_figure, plot_cost
from .mission import draw_mission, mission_figure, plot_mission
from .poses import posed_geometry, reference_points
from .view import DETECTED_COLOR, MAX_MESH_FACES, OBSTACLE_COLOR, UNDETECTED_COLOR, MissionView

__all__ = [
    "DETECTED_COLOR",
    "MAX_MESH_FACES",
    "OBSTACLE_COLOR",
    "UNDETECTED_COLOR",
    "MissionView",
    "animate_mission",
    "cost_figure",
    "draw_mission",
    "frame_steps",
    "mission_figure",
    "plot_cost",
    "plot_mission",
    "posed_geometry",
    "reference_points",
]
