"""The sensor base: input checks, the exact region test and :class:`Sensor`.

What is sensed, what becomes known and what the controller sees are described
in ``docs/sensing.md``; the 2-D polygons and ray casting are in
:mod:`.visibility`, the two sensors in :mod:`.planar` and :mod:`.mesh`.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod

import numpy as np

from ..errors import ConfigError
from ..geometry.base import ObstacleSet

__all__ = ["Sensor", "check_count", "check_states", "check_threshold", "in_sensed_region",
           "known_parts"]


# ----------------------------------------------------------------- checks
def check_threshold(tau) -> float:
    """The threshold tau of the super-level sets as a float, > 0 and finite.

    Raises
    ------
    ConfigError
        ``sensing.threshold: must be > 0 and finite, got ...``.

    Examples
    --------
    >>> check_threshold("0.5")
    0.5
    """
    try:
        t = float(tau)
    except (TypeError, ValueError):
        raise ConfigError(f"sensing.threshold: expected a number > 0, got {tau!r}") from None
    if not (math.isfinite(t) and t > 0):
        raise ConfigError(f"sensing.threshold: must be > 0 and finite, got {tau!r}")
    return t


def check_count(name, value, least) -> int:
    """``value`` as an int >= ``least`` (vertex and ray counts); ``name`` is for the message.

    Examples
    --------
    >>> check_count("rays", 720.0, 8)
    720
    """
    if isinstance(value, bool) or int(value) != value or value < least:
        raise ConfigError(f"{name}: must be an integer >= {least}, got {value!r}")
    return int(value)


def _level_sets(descriptors, tau):
    sets = [d.level_set(tau) for d in descriptors]
    for i, ls in enumerate(sets):
        if not math.isfinite(ls.radius):
            raise ConfigError(
                f"agents[{i}]: the level set of tau = {tau:g} is unbounded; choose tau > 0"
            )
    if sets and all(ls.empty for ls in sets):
        peak = max(d.peak for d in descriptors)
        raise ConfigError(
            f"sensing.threshold: tau = {tau:g} is at or above what every agent's descriptor "
            f"reaches (largest peak {peak:g}), so no agent senses anything; choose tau below "
            "the peak"
        )
    return sets


def check_states(states, n_agents, m) -> np.ndarray:
    """Agent states as a finite float array of shape ``(n_agents, m + 1)``.

    Raises
    ------
    ConfigError
        Another shape, or a non-finite entry.
    """
    p = np.asarray(states, dtype=float)
    if p.shape != (n_agents, m + 1):
        raise ConfigError(f"states: expected shape ({n_agents}, {m + 1}), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ConfigError("states: must be finite")
    return p


def _known_flags(known, K):
    if known is None:
        return np.zeros(K, dtype=bool)
    flags = np.asarray(known, dtype=bool).reshape(-1)
    if flags.shape != (K,):
        raise ConfigError(f"known: expected {K} flags (one per obstacle), got {flags.shape[0]}")
    return flags


def in_sensed_region(level_set, state, points) -> np.ndarray:
    """Whether points lie in an agent's sensed region (exact, 2-D and 3-D).

    Parameters
    ----------
    level_set : LevelSet
        ``descriptor.level_set(tau)``: range rho and half-angle a.
    state : ndarray of shape (m + 1,)
        Agent state, position then heading (radians); in 3-D the heading
        direction is ``(cos psi, sin psi, 0)``.
    points : ndarray of shape (W, m)
        Query points.

    Returns
    -------
    ndarray of shape (W,), bool
        ``|q - x| <= rho`` and, when ``a < pi``, the angle between ``q - x``
        and the heading at most a (the agent's own position counts as
        inside a non-empty region).

    Examples
    --------
    >>> from descswarm_geo.descriptors import LevelSet
    >>> cone = LevelSet(2.0, math.radians(30))
    >>> pts = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [3.0, 0.0, 0.0]])
    >>> in_sensed_region(cone, np.array([0.0, 0.0, 0.0, 0.0]), pts).tolist()
    [True, False, False]
    """
    points = np.asarray(points, dtype=float)
    state = np.asarray(state, dtype=float)
    m = points.shape[1] if points.ndim == 2 else state.shape[0] - 1
    if points.size == 0:
        return np.zeros(0, dtype=bool)
    if level_set.empty:
        return np.zeros(points.shape[0], dtype=bool)
    delta = points - state[:m]
    rho = np.sqrt(np.einsum("ij,ij->i", delta, delta))
    inside = rho <= level_set.radius
    if level_set.half_angle < math.pi:
        psi = state[m]
        hdir = np.zeros(m)
        hdir[0], hdir[1] = math.cos(psi), math.sin(psi)
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.where(rho > 0, (delta @ hdir) / np.where(rho > 0, rho, 1.0), 1.0)
        inside &= np.arccos(np.clip(c, -1.0, 1.0)) <= level_set.half_angle
    return inside


def known_parts(known_geometry):
    """The known part of each obstacle from :meth:`Sensor.known_geometry` (e.g. ``known.json``).

    Parameters
    ----------
    known_geometry : dict
        As written to ``known.json``.

    Returns
    -------
    list, length K
        2-D: a shapely geometry per obstacle, or None where nothing is known
        (what :class:`~descswarm_geo.plotting.MissionView` takes as
        ``known``).  3-D: per obstacle an ``(F_k,)`` int array of the known
        face indices of its mesh.

    Examples
    --------
    >>> from descswarm_geo.geometry.planar import PolygonObstacles, box
    >>> from descswarm_geo.descriptors import Sigmoid
    >>> from descswarm_geo import Grid
    >>> from descswarm_geo.sensing import PlanarSensor
    >>> s = PlanarSensor(PolygonObstacles([box([1, -1], [3, 1])]),
    ...                  Grid.from_bounds([[-4, -4], [4, 4]], 0.5),
    ...                  [Sigmoid(range=2.0)], threshold=0.5, states=np.zeros((1, 3)))
    >>> [round(g.area, 2) for g in known_parts(s.known_geometry())]
    [1.82]
    """
    if known_geometry.get("dim", 2) == 2:
        from shapely.geometry import shape

        return [None if g is None else shape(g) for g in known_geometry["parts"]]
    return [np.asarray(e.get("faces", []), dtype=np.int64) for e in known_geometry["obstacles"]]


# ------------------------------------------------------------------ sensors
class Sensor(ABC):
    """What :class:`~descswarm_geo.simulation.Simulation` drives (see ``docs/sensing.md``).

    Attributes
    ----------
    step : int
        Number of :meth:`update` calls so far; the initial sensing is step 0,
        so it is the index of the recorded state the known geometry belongs to.
    first_seen : ndarray of shape (K,), int
        Step at which something of each obstacle first became known (0 for
        obstacles known from the start), -1 if never.
    sensing_time : float
        Seconds spent in sensing so far.
    """

    dim: int

    def __init__(self, obstacles, grid, descriptors, *, threshold, occlusion, known, history):
        if grid.dim != self.dim:
            raise ConfigError(
                f"grid: a {self.dim}-D sensor needs a {self.dim}-D grid, got {grid.dim}-D"
            )
        if obstacles is not None and getattr(obstacles, "dim", self.dim) != self.dim:
            raise ConfigError(
                f"obstacles: a {self.dim}-D sensor needs {self.dim}-D obstacles, "
                f"got {obstacles.dim}-D"
            )
        self.obstacles = obstacles
        self.grid = grid
        self.descriptors = list(descriptors)
        self.threshold = check_threshold(threshold)
        self.occlusion = bool(occlusion)
        self.level_sets = _level_sets(self.descriptors, self.threshold)
        self.K = 0 if obstacles is None else len(obstacles)
        self.initially_known = _known_flags(known, self.K)
        self.step = 0
        self.first_seen = np.where(self.initially_known, 0, -1).astype(np.int64)
        self.sensing_time = 0.0
        self._fractions = np.where(self.initially_known, 1.0, 0.0)
        self.history = [] if history else None
        self._known_set = None
        self._known_rows = None
        self._known_index = np.zeros(0, dtype=np.intp)

    # ----------------------------------------------------------- interface
    @property
    def known_index(self) -> np.ndarray:
        """True obstacle id of each row of :meth:`known_obstacles`, ``(J,)``."""
        self.known_obstacles()
        return self._known_index.copy()

    def update(self, states) -> bool:
        """Sense at new states; True when the known geometry changed.

        Parameters
        ----------
        states : ndarray of shape (N, m + 1)
            Agent states, position then heading (radians).

        Returns
        -------
        bool
            True when some obstacle's known part grew (then
            :meth:`known_obstacles` and :meth:`known_masks` give the new
            set).  Advances :attr:`step` by one: the simulation calls it once
            per step, after moving the agents.
        """
        self.step += 1
        return self._sense(states)

    def _sense(self, states) -> bool:
        t0 = time.perf_counter()
        p = check_states(states, len(self.descriptors), self.dim)
        changed = np.zeros(self.K, dtype=bool)
        if self.K:
            changed = self._sense_all(p)
        if np.any(changed):
            new = changed & (self.first_seen < 0) & (self._measure_known() > 0)
            self.first_seen[new] = self.step
            self._fractions = np.maximum(self._fractions, self._compute_fractions())
            self._known_set = None
            self._known_rows = None
            if self.history is not None:
                self._record(np.flatnonzero(changed))
        self.sensing_time += time.perf_counter() - t0
        return bool(np.any(changed))

    def fractions(self) -> np.ndarray:
        """Known fraction of each obstacle, ``(K,)`` in [0, 1], never decreasing."""
        return self._fractions.copy()

    def detected_fraction(self) -> float:
        """Known measure over true measure, all obstacles together (area / volume weighted)."""
        w = self._weights()
        total = float(np.sum(w))
        return float(np.sum(w * self._fractions) / total) if total > 0 else 0.0

    def metrics(self, result) -> dict:
        """Detection metrics merged into ``metrics.json``.

        Parameters
        ----------
        result : Result or None
            The finished run; its ``detected`` record, when present, gives
            the fractions of the last recorded state (and steps beyond it
            are not reported as seen).

        Returns
        -------
        dict
            ``detected_fraction`` (overall, weighted by area in 2-D and mask
            volume in 3-D), ``detected_fraction_per_obstacle`` and
            ``first_seen_step`` (per obstacle, None if never seen; 0 for
            obstacles known from the start), ``known_at_start``,
            ``sensing_time_s``.
        """
        frac = self._fractions
        T = None
        if (
            result is not None
            and getattr(result, "detected", None) is not None
            and len(result.detected)
        ):
            frac = np.asarray(result.detected[-1], dtype=float)
            T = int(result.detected.shape[0])
        w = self._weights()
        total = float(np.sum(w))
        seen = [None if (s < 0 or (T is not None and s >= T)) else int(s) for s in self.first_seen]
        return {
            "detected_fraction": float(np.sum(w * frac) / total) if total > 0 else 0.0,
            "detected_fraction_per_obstacle": [float(f) for f in frac],
            "first_seen_step": seen,
            "known_at_start": [bool(k) for k in self.initially_known],
            "sensing_time_s": float(self.sensing_time),
        }

    @abstractmethod
    def known_obstacles(self) -> ObstacleSet:
        """The known geometry as an obstacle set (rows: :attr:`known_index`)."""

    @abstractmethod
    def known_masks(self):
        """Masks of the known cells, ``scipy.sparse.csr_array (J, G)``.

        Rows as :meth:`known_obstacles`.
        """

    @abstractmethod
    def known_geometry(self) -> dict:
        """JSON-serialisable description of what is known (``known.json``)."""

    # ------------------------------------------------------------ backend
    @abstractmethod
    def _sense_all(self, p) -> np.ndarray:
        """Sense at states ``p``; returns ``(K,)`` bool: which obstacles changed."""

    @abstractmethod
    def _measure_known(self) -> np.ndarray:
        """``(K,)`` measure of what is known of each obstacle (> 0 once seen)."""

    @abstractmethod
    def _compute_fractions(self) -> np.ndarray:
        """``(K,)`` known fraction from the current state."""

    @abstractmethod
    def _weights(self) -> np.ndarray:
        """``(K,)`` weights of the overall detected fraction."""

    @abstractmethod
    def _record(self, changed):
        """Append the changed obstacles' known state to :attr:`history`."""

    def _entry(self, k):
        seen = int(self.first_seen[k])
        return {
            "index": int(k),
            "name": self.obstacles.names[k],
            "fraction": float(self._fractions[k]),
            "first_seen_step": None if seen < 0 else seen,
            "known_at_start": bool(self.initially_known[k]),
        }
