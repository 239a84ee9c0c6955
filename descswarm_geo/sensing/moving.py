"""Detection of moving obstacles (2-D): :class:`MovingSensor`.

A moving obstacle is a rigid body, so what is known of it is kept in its own
map frame: the agents' states are moved into that frame
(:func:`~descswarm_geo.geometry.motion.world_to_body`, heading minus yaw) and
sensed there by a :class:`~.planar.PlanarSensor` of that obstacle alone, which
is the image of sensing the obstacle where it is.  The static obstacles share
one :class:`~.planar.PlanarSensor`.  The known part's *pose* is the obstacle's
current pose while some agent's sensed region meets it, and the pose it had
when last sensed otherwise (``docs/moving-obstacles.md``).

With moving obstacles, occlusion is computed within each group (the static
obstacles hide one another, a moving obstacle hides nothing else).
"""

from __future__ import annotations

import numpy as np

from ..descriptors import wrap_angle
from ..errors import ConfigError
from ..geometry.motion import Motion, body_to_world, world_to_body
from .base import check_states

__all__ = ["MovingSensor", "Tracked"]


class Tracked(Motion):
    """The pose at which a moving obstacle is known: the true law's while it is in view.

    ``pose(t)`` is ``law.pose(t)`` while :attr:`seen`, else ``law.pose(seen_at)``
    (the last time it was sensed; never seen: its map pose, t = 0).
    """

    def __init__(self, law: Motion):
        object.__setattr__(self, "reference", law.reference)
        object.__setattr__(self, "law", law)
        object.__setattr__(self, "seen", False)
        object.__setattr__(self, "seen_at", 0.0)

    def __repr__(self) -> str:
        return f"Tracked({self.law!r}, seen={self.seen}, seen_at={self.seen_at:g})"

    def see(self, seen: bool, t: float):
        """Record whether the obstacle is in view at time ``t``."""
        object.__setattr__(self, "seen", bool(seen))
        if seen:
            object.__setattr__(self, "seen_at", float(t))

    def pose(self, t) -> np.ndarray:
        return self.law.pose(t if self.seen else self.seen_at)

    def speed_bound(self) -> float:
        return self.law.speed_bound() if self.seen else 0.0

    def yaw_rate_bound(self) -> float:
        return self.law.yaw_rate_bound() if self.seen else 0.0


def _in_frame(states, ref, pose):
    """Agent states ``(N, 3)`` in an obstacle's map frame at ``pose``."""
    out = states.copy()
    out[:, :2] = world_to_body(states[:, :2], ref, pose)
    out[:, 2] = wrap_angle(states[:, 2] - pose[2])
    return out


class MovingSensor:
    """Incremental detection when some obstacles move (2-D), with :class:`~.base.Sensor`'s
    interface as the simulation uses it.

    Parameters
    ----------
    obstacles : MovingObstacles
        The true obstacles; their current time is the sensing time.
    grid, descriptors, threshold, occlusion, known, states, history
        As :class:`~.planar.PlanarSensor`.
    """

    dim = 2

    def __init__(self, obstacles, grid, descriptors, *, threshold, occlusion=False, known=None,
                 states=None, history=False, **options):
        from .planar import PlanarSensor

        if obstacles.dim != 2:
            raise ConfigError(
                "sensing.detection: detection of moving obstacles is implemented in 2-D only; "
                "turn detection off or make the 3-D obstacles static"
            )
        self.obstacles = obstacles
        self.grid = grid
        self.K = K = len(obstacles)
        known = np.zeros(K, dtype=bool) if known is None else np.asarray(known, dtype=bool)
        self.initially_known = known.copy()
        p = None if states is None else check_states(states, len(descriptors), 2)
        kw = dict(threshold=threshold, occlusion=occlusion, history=history, **options)
        static = obstacles.static
        self.groups = []  # (true ids, sensor, law or None)
        still = obstacles.still
        if still.size:
            self.groups.append((still, PlanarSensor(static.subset(still), grid, descriptors,
                                                    known=known[still], states=p, **kw), None))
        self.tracked = {}
        for k in obstacles.moving:
            k = int(k)
            law = Tracked(obstacles.motions[k])
            self.tracked[k] = law
            q = None if p is None else _in_frame(p, law.reference, obstacles.poses()[k])
            sensor = PlanarSensor(static.subset([k]), grid, descriptors, known=known[[k]],
                                  states=q, **kw)
            self.groups.append((np.array([k]), sensor, law))
            if p is not None:
                law.see(self._in_view(sensor, q), obstacles.t)
        first = self.groups[0][1]
        self.level_sets, self.threshold, self.occlusion = (
            first.level_sets, first.threshold, first.occlusion)
        self.history = [] if history else None
        self.step = 0
        self._known_set = None
        self._poses = [self._known_poses()]

    # ------------------------------------------------------------ sensing
    @staticmethod
    def _in_view(sensor, states):
        import shapely

        regions = sensor.sensed_regions(states)
        return bool(np.any(shapely.intersects(regions, sensor.obstacles.geoms[0])))

    def _known_poses(self):
        out = np.zeros((self.K, 3))
        for k, law in self.tracked.items():
            out[k] = law.pose(self.obstacles.t)
        return out

    def update(self, states) -> bool:
        """Sense at new states (the obstacles at their current time); True when a known part
        grew (then :meth:`known_obstacles` is a new set)."""
        p = check_states(states, len(self.level_sets), 2)
        self.step += 1
        changed = False
        poses = self.obstacles.poses()
        for ids, sensor, law in self.groups:
            if law is None:
                changed |= sensor.update(p)
                continue
            q = _in_frame(p, law.reference, poses[ids[0]])
            changed |= sensor.update(q)
            law.see(self._in_view(sensor, q), self.obstacles.t)
        if changed:
            self._known_set = None
        self._poses.append(self._known_poses())
        return changed

    # ------------------------------------------------------------- state
    def _per_obstacle(self, get):
        out = np.zeros(self.K)
        for ids, sensor, _ in self.groups:
            out[ids] = get(sensor)
        return out

    def fractions(self) -> np.ndarray:
        """Known fraction of each obstacle ``(K,)``, never decreasing."""
        return self._per_obstacle(lambda s: s.fractions())

    @property
    def first_seen(self) -> np.ndarray:
        return self._per_obstacle(lambda s: s.first_seen).astype(np.int64)

    @property
    def sensing_time(self) -> float:
        return float(sum(s.sensing_time for _, s, _ in self.groups))

    def _parts(self, step=None):
        """Known part of each obstacle in its map frame ``(K,)`` (None: nothing known)."""
        out = [None] * self.K
        for ids, sensor, _ in self.groups:
            parts = sensor.known if step is None else sensor.known_at(step)
            for k, g in zip(ids, parts):
                out[int(k)] = g
        return out

    def known_obstacles(self):
        """The known parts as a :class:`~descswarm_geo.geometry.moving.MovingObstacles` at their
        known poses (rows: :attr:`known_index`)."""
        from ..geometry.moving import MovingObstacles
        from ..geometry.planar import PolygonObstacles

        if self._known_set is None:
            parts = self._parts()
            idx = np.array([k for k in range(self.K) if parts[k] is not None], dtype=np.intp)
            self.known_index = idx
            names = self.obstacles.names
            static = PolygonObstacles.from_valid([parts[k] for k in idx], [names[k] for k in idx])
            laws = [self.tracked.get(int(k)) for k in idx]
            self._known_set = MovingObstacles(static, laws, t=self.obstacles.t)
        self._known_set.set_time(self.obstacles.t)
        return self._known_set

    def known_masks(self):
        """Masks ``(J, G)`` of the known parts at their known poses."""
        return self.known_obstacles().masks(self.grid)

    def _world(self, parts, poses):
        import shapely

        out = []
        for k, g in enumerate(parts):
            if g is None or k not in self.tracked:
                out.append(g)
                continue
            ref, pose = self.tracked[k].reference, poses[k]
            out.append(shapely.transform(g, lambda xy, r=ref, q=pose: body_to_world(xy, r, q)))
        return out

    def known_at(self, step):
        """The known parts ``(K,)`` after sensing at ``step``, at the poses known then."""
        return tuple(self._world(self._parts(step), self._poses[min(step, len(self._poses) - 1)]))

    def known_geometry(self) -> dict:
        """What is known (``known.json``): as :meth:`PlanarSensor.known_geometry
        <descswarm_geo.sensing.PlanarSensor.known_geometry>`, each part at the pose it is known
        at, and ``known_pose`` ``(K, 3)`` those poses (zeros for static obstacles)."""
        from shapely.geometry import mapping

        poses = self._poses[-1]
        parts = self._world(self._parts(), poses)
        fr, seen = self.fractions(), self.first_seen
        return {
            "dim": 2,
            "step": int(self.step),
            "threshold": self.threshold,
            "occlusion": self.occlusion,
            "parts": [None if g is None else mapping(g) for g in parts],
            "known_pose": poses.tolist(),
            "obstacles": [
                {"index": k, "name": self.obstacles.names[k], "fraction": float(fr[k]),
                 "first_seen_step": None if seen[k] < 0 else int(seen[k]),
                 "known_at_start": bool(self.initially_known[k])}
                for k in range(self.K)
            ],
        }

    def metrics(self, result) -> dict:
        """Detection metrics, as :meth:`Sensor.metrics <descswarm_geo.sensing.Sensor.metrics>`."""
        frac = self.fractions()
        T = None
        if result is not None and getattr(result, "detected", None) is not None \
                and len(result.detected):
            frac = np.asarray(result.detected[-1], dtype=float)
            T = int(result.detected.shape[0])
        w = self.obstacles.measures()
        total = float(np.sum(w))
        seen = [None if (s < 0 or (T is not None and s >= T)) else int(s)
                for s in self.first_seen]
        return {
            "detected_fraction": float(np.sum(w * frac) / total) if total > 0 else 0.0,
            "detected_fraction_per_obstacle": [float(f) for f in frac],
            "first_seen_step": seen,
            "known_at_start": [bool(k) for k in self.initially_known],
            "sensing_time_s": self.sensing_time,
        }
