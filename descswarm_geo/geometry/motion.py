r"""Pose laws of moving obstacles: where a rigid obstacle is at time t.

A pose ``(d, yaw)`` (``d`` of shape (m,), ``yaw`` in radians about the z
axis) is the rigid transform applied to an obstacle's map geometry at time t:

    x(t) = Rot(yaw) (x_map - ref) + ref + d

with ``ref`` the obstacle's reference point (its centroid in the map, unless
the map says otherwise).  Poses are rows ``(m + 1,)``: ``(dx, dy, yaw)`` in
2-D, ``(dx, dy, dz, yaw)`` in 3-D; a static obstacle's pose is all zeros.

Three laws, one per map form (``docs/map-format.md``, ``motion``):

* :class:`ConstantVelocity` -- ``d = v t``, ``yaw = yaw_rate t``;
* :class:`Waypoints` -- the reference point runs along a polyline at constant
  speed, once (then stops at the end) or round a closed loop;
* :class:`Keyframes` -- piecewise-linear in time between ``(t, position, yaw)``
  rows, held before the first and after the last.

Nothing here imports shapely or trimesh.

Examples
--------
>>> law = ConstantVelocity(np.array([0.0, 0.0]), velocity=np.array([1.0, 0.5]))
>>> law.pose(2.0).tolist()
[2.0, 1.0, 0.0]
>>> path = Waypoints(np.array([0.0, 0.0]), np.array([[0, 0], [4, 0], [4, 3]]), speed=2.0)
>>> path.pose(3.0).tolist(), path.pose(10.0).tolist()
([4.0, 2.0, 0.0], [4.0, 3.0, 0.0])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..rigid import body_to_world, rotation, world_to_body

__all__ = [
    "ConstantVelocity",
    "Keyframes",
    "Motion",
    "Waypoints",
    "body_to_world",
    "rotation",
    "world_to_body",
]


def _vector(name, v, dim):
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (dim,) or not np.all(np.isfinite(a)):
        raise ConfigError(f"{name}: expected {dim} finite numbers, got {np.asarray(v).tolist()}")
    return a


@dataclass(frozen=True, eq=False)
class Motion:
    """A pose law: :meth:`pose` at time t for an obstacle with reference point ``reference``.

    Attributes
    ----------
    reference : ndarray of shape (m,)
        The point the obstacle turns about (its map centroid by default).
    """

    reference: np.ndarray

    @property
    def dim(self) -> int:
        return int(self.reference.shape[0])

    def pose(self, t) -> np.ndarray:
        """The pose ``(m + 1,)`` at time ``t`` (seconds, >= 0)."""
        raise NotImplementedError

    def poses(self, times) -> np.ndarray:
        """Poses ``(T, m + 1)`` at ``times`` ``(T,)``."""
        ts = np.asarray(times, dtype=float).reshape(-1)
        return np.array([self.pose(t) for t in ts]).reshape(ts.shape[0], self.dim + 1)

    def speed_bound(self) -> float:
        """An upper bound of the reference point's speed (map units per second)."""
        raise NotImplementedError

    def yaw_rate_bound(self) -> float:
        """An upper bound of ``|d yaw / dt|`` (radians per second)."""
        return 0.0

    def to_map(self) -> dict:
        """The ``motion`` mapping of a map file that gives this law."""
        raise NotImplementedError


@dataclass(frozen=True, eq=False)
class ConstantVelocity(Motion):
    """``d = velocity t``, ``yaw = yaw_rate t`` (the map's ``velocity`` and ``yaw_rate``)."""

    velocity: np.ndarray = None
    yaw_rate: float = 0.0

    def __post_init__(self):
        ref = _vector("motion.reference", self.reference, self.reference.shape[0])
        object.__setattr__(self, "reference", ref)
        v = _vector("motion.velocity", self.velocity, ref.shape[0])
        object.__setattr__(self, "velocity", v)
        if not math.isfinite(float(self.yaw_rate)):
            raise ConfigError(f"motion.yaw_rate: must be finite, got {self.yaw_rate}")
        object.__setattr__(self, "yaw_rate", float(self.yaw_rate))

    def pose(self, t) -> np.ndarray:
        t = float(t)
        return np.concatenate([self.velocity * t, [self.yaw_rate * t]])

    def speed_bound(self) -> float:
        return float(np.linalg.norm(self.velocity))

    def yaw_rate_bound(self) -> float:
        return abs(self.yaw_rate)

    def to_map(self) -> dict:
        return {"velocity": self.velocity.tolist(), "yaw_rate": self.yaw_rate,
                "reference": self.reference.tolist()}


@dataclass(frozen=True, eq=False)
class Waypoints(Motion):
    """The reference point runs along ``points`` at ``speed``; at t = 0 it is at ``points[0]``.

    ``loop=False`` stops at the last point; ``loop=True`` goes back to the first
    and round again.  The obstacle does not turn (yaw 0).
    """

    points: np.ndarray = None
    speed: float = 1.0
    loop: bool = False

    def __post_init__(self):
        ref = _vector("motion.reference", self.reference, self.reference.shape[0])
        object.__setattr__(self, "reference", ref)
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != ref.shape[0] or pts.shape[0] < 2:
            raise ConfigError(
                f"motion.waypoints: expected at least 2 points of {ref.shape[0]} coordinates, "
                f"got shape {pts.shape}"
            )
        if not np.all(np.isfinite(pts)):
            raise ConfigError("motion.waypoints: must be finite")
        if not (math.isfinite(float(self.speed)) and float(self.speed) > 0):
            raise ConfigError(f"motion.speed: must be > 0, got {self.speed}")
        path = np.concatenate([pts, pts[:1]]) if self.loop else pts
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        if not seg.sum() > 0:
            raise ConfigError("motion.waypoints: the path has length 0 (all points equal)")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "speed", float(self.speed))
        object.__setattr__(self, "loop", bool(self.loop))
        object.__setattr__(self, "_path", path)
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(seg)]))

    def pose(self, t) -> np.ndarray:
        s = self.speed * max(float(t), 0.0)
        cum = self._cum
        total = cum[-1]
        s = math.fmod(s, total) if self.loop else min(s, total)
        j = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(cum) - 2))
        L = cum[j + 1] - cum[j]
        a = 0.0 if L == 0 else (s - cum[j]) / L
        where = self._path[j] + a * (self._path[j + 1] - self._path[j])
        return np.concatenate([where - self.reference, [0.0]])

    def speed_bound(self) -> float:
        return self.speed

    def to_map(self) -> dict:
        return {"waypoints": self.points.tolist(), "speed": self.speed, "loop": self.loop,
                "reference": self.reference.tolist()}


@dataclass(frozen=True, eq=False)
class Keyframes(Motion):
    """Piecewise-linear in time: rows ``(t, position (m,), yaw)``, held outside their times.

    ``times`` ``(F,)`` strictly increasing; ``positions`` ``(F, m)`` where the
    reference point is; ``yaws`` ``(F,)`` radians (0 when the map gives none).
    """

    times: np.ndarray = None
    positions: np.ndarray = None
    yaws: np.ndarray = None

    def __post_init__(self):
        ref = _vector("motion.reference", self.reference, self.reference.shape[0])
        object.__setattr__(self, "reference", ref)
        t = np.asarray(self.times, dtype=float).reshape(-1)
        x = np.asarray(self.positions, dtype=float)
        y = np.zeros(t.shape) if self.yaws is None else np.asarray(self.yaws, float).reshape(-1)
        if t.shape[0] < 2 or x.shape != (t.shape[0], ref.shape[0]) or y.shape != t.shape:
            raise ConfigError(
                f"motion.keyframes: expected at least 2 rows [t, {ref.shape[0]} coordinates"
                f"(, yaw)], got {t.shape[0]}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ConfigError("motion.keyframes: must be finite")
        if not np.all(np.diff(t) > 0):
            raise ConfigError(f"motion.keyframes: times must increase, got {t.tolist()}")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "positions", x)
        object.__setattr__(self, "yaws", y)

    def pose(self, t) -> np.ndarray:
        t = float(t)
        ts = self.times
        if t <= ts[0]:
            x, y = self.positions[0], self.yaws[0]
        elif t >= ts[-1]:
            x, y = self.positions[-1], self.yaws[-1]
        else:
            j = int(np.searchsorted(ts, t, side="right") - 1)
            a = (t - ts[j]) / (ts[j + 1] - ts[j])
            x = self.positions[j] + a * (self.positions[j + 1] - self.positions[j])
            y = self.yaws[j] + a * (self.yaws[j + 1] - self.yaws[j])
        return np.concatenate([x - self.reference, [float(y)]])

    def speed_bound(self) -> float:
        dx = np.linalg.norm(np.diff(self.positions, axis=0), axis=1)
        return float(np.max(dx / np.diff(self.times)))

    def yaw_rate_bound(self) -> float:
        return float(np.max(np.abs(np.diff(self.yaws)) / np.diff(self.times)))

    def to_map(self) -> dict:
        rows = np.column_stack([self.times, self.positions, self.yaws])
        return {"keyframes": rows.tolist(), "reference": self.reference.tolist()}
