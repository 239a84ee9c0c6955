"""The view of a finished mission that every figure is drawn from, and the colours.

:class:`MissionView` holds plain arrays (grid, obstacles, trajectories, costs,
final fields, detection record) and checks their shapes once, so the drawing
functions need no checks of their own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..grid import Grid

__all__ = [
    "AREA_HATCH_COLOR",
    "AREA_OUTSIDE_COLOR",
    "DETECTED_COLOR",
    "MAX_MESH_FACES",
    "OBSTACLE_COLOR",
    "POSE_FIELDS",
    "UNDETECTED_COLOR",
    "MissionView",
]

#: fill of obstacles when detection is off
OBSTACLE_COLOR = "#8c8c8c"
#: fill of the parts of obstacles not yet detected (Fig. 6: red)
UNDETECTED_COLOR = "#d62728"
#: fill of the detected (known) parts of obstacles (Fig. 6: green)
DETECTED_COLOR = "#2ca02c"
#: fill of the cells outside the coverage area (unknown space of an occupancy map), hatched
AREA_OUTSIDE_COLOR = "#e3e3e3"
#: hatching over them, lighter than the obstacles' outline
AREA_HATCH_COLOR = "#a8a8a8"
#: 3-D meshes with more triangles than this are decimated before drawing
MAX_MESH_FACES = 5000

#: the components of a pose, by the number of spatial axes
POSE_FIELDS = {2: "dx, dy, yaw", 3: "dx, dy, dz, yaw"}

# tab10 without red, green and grey, which mean "obstacle" here
_AGENT_COLORS = ["#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf"]


def _array(name, value, ndim, shape=None):
    a = np.asarray(value, dtype=float)
    if a.ndim != ndim or (shape is not None and a.shape != shape):
        want = shape if shape is not None else f"{ndim} axes"
        raise ConfigError(f"MissionView.{name}: expected shape {want}, got {a.shape}")
    return a


@dataclass(frozen=True, eq=False)
class MissionView:
    """What the plotting functions need to redraw a finished mission.

    Parameters
    ----------
    grid : Grid
        The discretised domain Q (2 or 3 axes).
    obstacles : ObstacleSet or None
        ``PolygonObstacles`` (2-D, shapely regions in ``.geoms``) or
        ``MeshObstacles`` (3-D, trimesh meshes in ``.meshes``); None for none.
    t : ndarray of shape (T,)
        Times of the saved steps.
    p : ndarray of shape (T, N, n)
        Agent states, position then heading in radians (n = 3 in 2-D, 4 in 3-D).
    J_df, J_ca, J : ndarray of shape (T,), optional
        Coverage cost, collision-avoidance cost and total cost
        ``J = J_df + omega J_ca``; needed only by :func:`plot_cost`.
    J_obs : ndarray of shape (T,), optional
        The part of J_df on known obstacle cells
        (:func:`~descswarm_geo.cost_parts.obstacle_cost`); with it
        :func:`plot_cost` draws J_df's free and obstacle parts apart.
    omega : float, optional
        Weight of J_ca in J (default 1).
    descriptors : sequence of Descriptor, length 0, 1 or N, optional
        Agent descriptors, for the sensor footprints; one descriptor is shared
        by every agent, none draws no footprints.
    threshold : float, optional
        Sensing level tau: a footprint is ``descriptor.level_set(tau)``.
        Default ``0.5 * descriptor.peak`` per agent.
    known : sequence of shapely geometry or None, length K, optional
        2-D only: the known (detected) part of each obstacle, empty or None
        where nothing is known; None when detection is off.
    dstar_final, coverage_final : ndarray of shape (G,), optional
        Final d* (coverage still wanted) and coverage fields, flat in grid
        order; drawn as the 2-D background.
    name : str, optional
        Mission name, used as the title.
    detected : ndarray of shape (T, K), optional
        Detected fraction of each obstacle at each step (detection on).
    units : str, optional
        Length unit of the map, for axis labels (default ``"m"``).
    area : ndarray of shape (G,), bool, optional
        The cells in the coverage area (``Scenario.area_mask``); the others are
        drawn as unknown space in 2-D.  None: the whole domain.
    headings : ndarray of shape (N,) of bool, optional
        Agents whose heading is drawn along the path (small arrows every few
        steps; the unicycles, whose heading is their direction of motion).
    obstacle_pose : ndarray of shape (T, K, m + 1), optional
        The pose of each obstacle at each step, ``(dx, dy, yaw)`` in 2-D and
        ``(dx, dy, dz, yaw)`` in 3-D (:mod:`.poses`): the map geometry
        rotated by yaw about its reference point, then translated; zeros for
        a static obstacle.  None: every obstacle is static.
    obstacle_ref : ndarray of shape (K, m), optional
        The reference point of each obstacle the rotation is about; default
        :func:`~descswarm_geo.plotting.poses.reference_points` (the centroid of
        the map geometry).  Used only with ``obstacle_pose``.

    Raises
    ------
    ConfigError
        A field has the wrong shape, is not finite, or does not match the grid.
    """

    grid: Grid
    obstacles: object
    t: np.ndarray
    p: np.ndarray
    J_df: np.ndarray | None = None
    J_ca: np.ndarray | None = None
    J: np.ndarray | None = None
    omega: float = 1.0
    J_obs: np.ndarray | None = None
    descriptors: tuple = ()
    threshold: float | None = None
    known: tuple | None = None
    dstar_final: np.ndarray | None = None
    coverage_final: np.ndarray | None = None
    name: str = ""
    detected: np.ndarray | None = None
    units: str = "m"
    area: np.ndarray | None = None
    headings: np.ndarray | None = None
    obstacle_pose: np.ndarray | None = None
    obstacle_ref: np.ndarray | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        if not isinstance(self.grid, Grid):
            raise ConfigError(f"MissionView.grid: expected a Grid, got {type(self.grid).__name__}")
        m = self.grid.dim
        t = _array("t", self.t, 1)
        if t.shape[0] == 0 or not np.all(np.isfinite(t)):
            raise ConfigError(
                f"MissionView.t: expected at least one finite time, got {t.shape[0]} values"
            )
        T = t.shape[0]
        p = _array("p", self.p, 3)
        if p.shape[0] != T or p.shape[2] != m + 1:
            raise ConfigError(
                f"MissionView.p: expected shape (T, N, {m + 1}) with T = {T} (len(t)) for a "
                f"{m}-D grid, got {p.shape}"
            )
        if not np.all(np.isfinite(p)):
            raise ConfigError("MissionView.p: states must be finite")
        set_(self, "t", t)
        set_(self, "p", p)
        for key in ("J_df", "J_ca", "J", "J_obs"):
            if getattr(self, key) is not None:
                set_(self, key, _array(key, getattr(self, key), 1, (T,)))
        omega = float(self.omega)
        if not (math.isfinite(omega) and omega >= 0):
            raise ConfigError(f"MissionView.omega: must be >= 0 and finite, got {self.omega}")
        set_(self, "omega", omega)
        descs = tuple(self.descriptors or ())
        if len(descs) not in (0, 1, p.shape[1]):
            raise ConfigError(
                f"MissionView.descriptors: expected 0, 1 or N = {p.shape[1]} descriptors, "
                f"got {len(descs)}"
            )
        set_(self, "descriptors", descs)
        if self.threshold is not None:
            tau = float(self.threshold)
            if not (math.isfinite(tau) and tau > 0):
                raise ConfigError(f"MissionView.threshold: must be > 0, got {self.threshold}")
            set_(self, "threshold", tau)
        obs = self.obstacles
        if obs is not None and getattr(obs, "dim", m) != m:
            raise ConfigError(
                f"MissionView.obstacles: expected {m}-D obstacles for a {m}-D grid, got {obs.dim}-D"
            )
        K = 0 if obs is None else len(obs)
        if self.known is not None:
            if m != 2:
                raise ConfigError(
                    "MissionView.known: known geometry is drawn in 2-D only; pass None in 3-D"
                )
            known = tuple(self.known)
            if len(known) != K:
                raise ConfigError(
                    f"MissionView.known: expected {K} entries (one per obstacle), got {len(known)}"
                )
            set_(self, "known", known)
        for key in ("dstar_final", "coverage_final"):
            if getattr(self, key) is not None:
                set_(self, key, _array(key, getattr(self, key), 1, (self.grid.size,)))
        if self.detected is not None:
            set_(self, "detected", _array("detected", self.detected, 2, (T, K)))
        if self.area is not None:
            area = np.asarray(self.area)
            if area.dtype != bool or area.shape != (self.grid.size,):
                raise ConfigError(
                    f"MissionView.area: expected ({self.grid.size},) bool, got {area.shape} "
                    f"{area.dtype}"
                )
            set_(self, "area", area)
        if self.headings is not None:
            flags = np.asarray(self.headings)
            if flags.shape != (p.shape[1],) or flags.dtype != bool:
                raise ConfigError(
                    f"MissionView.headings: expected {p.shape[1]} flags (one per agent), "
                    f"got shape {flags.shape} of {flags.dtype}"
                )
            set_(self, "headings", flags)
        self._check_poses(T, K, m)
        if not isinstance(self.name, str):
            raise ConfigError(
                f"MissionView.name: expected a string, got {type(self.name).__name__}"
            )

    def _check_poses(self, T, K, m):
        set_ = object.__setattr__
        if self.obstacle_pose is None:
            set_(self, "obstacle_ref", None)
            return
        pose = np.asarray(self.obstacle_pose, dtype=float)
        if pose.shape != (T, K, m + 1):
            raise ConfigError(
                f"MissionView.obstacle_pose: expected shape (T, K, {m + 1}) = {(T, K, m + 1)} "
                f"({POSE_FIELDS[m]} of each of the K = {K} obstacles at each of the T = {T} "
                f"steps), got {pose.shape}"
            )
        if not np.all(np.isfinite(pose)):
            raise ConfigError("MissionView.obstacle_pose: poses must be finite")
        set_(self, "obstacle_pose", pose)
        if self.obstacle_ref is None:
            from .poses import reference_points

            set_(self, "obstacle_ref", reference_points(self.obstacles))
        ref = _array("obstacle_ref", self.obstacle_ref, 2, (K, m))
        if not np.all(np.isfinite(ref)):
            raise ConfigError("MissionView.obstacle_ref: reference points must be finite")
        set_(self, "obstacle_ref", ref)

    @property
    def moving(self) -> np.ndarray:
        """Which obstacles move, ``(K,)`` bool (all False without ``obstacle_pose``)."""
        if self.obstacle_pose is None:
            K = 0 if self.obstacles is None else len(self.obstacles)
            return np.zeros(K, dtype=bool)
        from .poses import moving_obstacles

        return moving_obstacles(self.obstacle_pose)

    @property
    def dim(self) -> int:
        """Number of spatial axes m."""
        return self.grid.dim

    @property
    def n_agents(self) -> int:
        """Number of agents N."""
        return int(self.p.shape[1])

    @property
    def detection(self) -> bool:
        """Whether the mission recorded obstacle detection."""
        return self.known is not None or self.detected is not None

    def descriptor(self, i):
        """Descriptor of agent ``i``, or None when there are none."""
        if not self.descriptors:
            return None
        return self.descriptors[0] if len(self.descriptors) == 1 else self.descriptors[i]
