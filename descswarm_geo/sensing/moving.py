"""Detection of moving obstacles (2-D and 3-D): :class:`MovingSensor`.

A moving obstacle is a rigid body, so what is known of it is kept in its own
map frame: the agents' states are moved into that frame
(:func:`~descswarm_geo.geometry.motion.world_to_body`, heading minus yaw) and
sensed there by a sensor of that obstacle alone (:class:`~.planar.PlanarSensor`
in 2-D; in 3-D a :class:`~.mesh.MeshSensor` on a grid of its own, the world
grid's cells over the mesh's map box), which is the image of sensing the
obstacle where it is.  The static obstacles share one sensor.  The known
part's *pose* is the obstacle's current pose while some agent's sensed region
meets it, and the pose it had when last sensed otherwise (``docs/moving-obstacles.md``).

With moving obstacles, occlusion is computed within each group (the static
obstacles hide one another, a moving obstacle hides nothing else).
"""

from __future__ import annotations

import numpy as np

from ..descriptors import wrap_angle
from ..geometry.known import KnownSurfaces
from ..geometry.motion import Motion, body_to_world, world_to_body
from .base import check_states

__all__ = ["KnownParts", "MovingSensor", "Tracked", "body_grid"]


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
    """Agent states ``(N, m + 1)`` in an obstacle's map frame at ``pose`` (heading minus yaw,
    about z in 3-D)."""
    m = states.shape[1] - 1
    out = states.copy()
    out[:, :m] = world_to_body(states[:, :m], ref, pose)
    out[:, m] = wrap_angle(states[:, m] - pose[m])
    return out


def body_grid(grid, bounds):
    """The cells of ``grid`` over a map box ``(2, 3)``, one cell of margin, as a grid of their
    own (the voxels of a moving mesh live there, in its map frame).

    Examples
    --------
    >>> from descswarm_geo import Grid
    >>> g = body_grid(Grid.from_bounds([[0, 0, 0], [8, 8, 4]], 0.5), np.array([[1.2, 3, 1],
    ...                                                                      [2, 5, 3]]))
    >>> g.lo.tolist(), g.shape
    ([0.5, 2.5, 0.5], (4, 6, 6))
    """
    from ..grid import Grid

    step = np.asarray(grid.step, dtype=float)
    start = np.floor((bounds[0] - grid.lo) / step) - 1
    stop = np.ceil((bounds[1] - grid.lo) / step) + 1
    return Grid(grid.lo + start * step, grid.lo + stop * step, grid.resolution)


class KnownParts(KnownSurfaces):
    """:class:`~descswarm_geo.geometry.known.KnownSurfaces` whose voxels lie on a grid per
    obstacle (a moving mesh's on its :func:`body_grid`, in its map frame).

    ``grids`` has one grid per obstacle; :meth:`masks` needs them all to be the grid asked
    for (the static ones; a moving one's masks come from :meth:`contains`, by
    :class:`~descswarm_geo.geometry.moving.MovingObstacles`).
    """

    def __init__(self, surfaces, names, cells, grids):
        self._grids = list(grids)
        super().__init__(surfaces, names, cells, self._grids[0] if self._grids else None)

    def contains(self, points) -> np.ndarray:
        """``(N,)`` bool: the cell of its obstacle's grid holding each point is a known voxel."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.zeros(p.shape[0], dtype=bool)
        for g, cells in zip(self._grids, self._cells):
            on = np.flatnonzero(np.all((p >= g.lo) & (p <= g.hi), axis=1) & ~out)
            if on.size and cells.size:
                out[on] = np.isin(g.flat_index(g.cell_index(p[on])), cells)
        return out

    def masks(self, grid):
        """Known voxels as masks ``(J, G)`` (every obstacle's grid must be ``grid``)."""
        if any(g is not grid for g in self._grids):
            from ..errors import GeometryError

            raise GeometryError("masks: the known voxels of a moving obstacle lie on its own "
                                "grid; move them with MovingObstacles")
        if not self._grids:
            import scipy.sparse as sp

            return sp.csr_array((0, grid.size))
        return super().masks(grid)

    def measures(self) -> np.ndarray:
        """Known voxel volume of each obstacle ``(J,)``."""
        return np.array([c.size * g.dV for c, g in zip(self._cells, self._grids)], dtype=float)

    def subset(self, indices) -> KnownParts:
        from ..geometry.base import subset_indices

        idx = subset_indices(indices, len(self))
        return KnownParts([self._surfaces[i] for i in idx], [self._names[i] for i in idx],
                          [self._cells[i] for i in idx], [self._grids[i] for i in idx])


class MovingSensor:
    """Incremental detection when some obstacles move, with :class:`~.base.Sensor`'s
    interface as the simulation uses it.

    Parameters
    ----------
    obstacles : MovingObstacles
        The true obstacles (2-D polygons or 3-D meshes); their current time is the sensing time.
    grid, descriptors, threshold, occlusion, known, states, history
        As :class:`~.planar.PlanarSensor` (2-D) or :class:`~.mesh.MeshSensor` (3-D).

    Notes
    -----
    In 3-D each moving mesh's voxels are on :attr:`body_grids` ``[k]``, the world grid's cells
    over its map box, and its known part is in view while some agent senses some sample of it
    (:meth:`MeshSensor.in_view <descswarm_geo.sensing.MeshSensor.in_view>`).

    Examples
    --------
    A box driven away from an agent at the origin that senses 2 m: known where it was last seen.

    >>> from descswarm_geo import Grid
    >>> from descswarm_geo.descriptors import Sigmoid
    >>> from descswarm_geo.geometry.mesh import MeshObstacles, box
    >>> from descswarm_geo.geometry.motion import ConstantVelocity
    >>> from descswarm_geo.geometry.moving import MovingObstacles
    >>> law = ConstantVelocity(reference=np.array([2.0, 0, 0]), velocity=np.array([1.0, 0, 0]))
    >>> obs = MovingObstacles(MeshObstacles([box([1, -1, -1], [3, 1, 1])]), [law])
    >>> agent = np.zeros((1, 4))
    >>> s = MovingSensor(obs, Grid.from_bounds([[-2, -2, -2], [8, 2, 2]], 0.25),
    ...                  [Sigmoid(range=2.0)], threshold=0.5, states=agent)
    >>> obs.set_time(0.5); _ = s.update(agent)  # the box at x 1.5-3.5: in view
    >>> obs.set_time(4.0); _ = s.update(agent)  # at x 5-7: out of range
    >>> s.tracked[0].seen, s.known_geometry()["known_pose"]
    (False, [[0.5, 0.0, 0.0, 0.0]])
    """

    def __init__(self, obstacles, grid, descriptors, *, threshold, occlusion=False, known=None,
                 states=None, history=False, **options):
        from .mesh import MeshSensor
        from .planar import PlanarSensor

        self.dim = m = obstacles.dim
        cls = PlanarSensor if m == 2 else MeshSensor
        self.obstacles = obstacles
        self.grid = grid
        self.K = K = len(obstacles)
        known = np.zeros(K, dtype=bool) if known is None else np.asarray(known, dtype=bool)
        self.initially_known = known.copy()
        p = None if states is None else check_states(states, len(descriptors), m)
        kw = dict(threshold=threshold, occlusion=occlusion, history=history, **options)
        static = obstacles.static
        self.groups = []  # (true ids, sensor, law or None)
        still = obstacles.still
        if still.size:
            self.groups.append((still, cls(static.subset(still), grid, descriptors,
                                           known=known[still], states=p, **kw), None))
        self.tracked = {}
        self.body_grids = {}
        for k in obstacles.moving:
            k = int(k)
            law = Tracked(obstacles.motions[k])
            self.tracked[k] = law
            q = None if p is None else _in_frame(p, law.reference, obstacles.poses()[k])
            single = static.subset([k])
            own = grid if m == 2 else body_grid(grid, single.bounds()[0])
            self.body_grids[k] = own
            sensor = cls(single, own, descriptors, known=known[[k]], states=q, **kw)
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
        if sensor.dim == 3:
            return bool(sensor.in_view(states).any())
        import shapely

        regions = sensor.sensed_regions(states)
        return bool(np.any(shapely.intersects(regions, sensor.obstacles.geoms[0])))

    def _known_poses(self):
        out = np.zeros((self.K, self.dim + 1))
        for k, law in self.tracked.items():
            out[k] = law.pose(self.obstacles.t)
        return out

    def update(self, states) -> bool:
        """Sense at new states (the obstacles at their current time); True when a known part
        grew (then :meth:`known_obstacles` is a new set)."""
        p = check_states(states, len(self.level_sets), self.dim)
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

    @property
    def known_index(self) -> np.ndarray:
        """True obstacle id of each row of :meth:`known_obstacles`, ``(J,)``."""
        self.known_obstacles()
        return self._known_index.copy()

    def known_obstacles(self):
        """The known parts as a :class:`~descswarm_geo.geometry.moving.MovingObstacles` at their
        known poses (rows: :attr:`known_index`)."""
        from ..geometry.moving import MovingObstacles

        if self._known_set is None and self.dim == 3:
            self._known_set = self._known_meshes()
        if self._known_set is None:
            from ..geometry.planar import PolygonObstacles

            parts = self._parts()
            idx = np.array([k for k in range(self.K) if parts[k] is not None], dtype=np.intp)
            self._known_index = idx
            names = self.obstacles.names
            static = PolygonObstacles.from_valid([parts[k] for k in idx], [names[k] for k in idx])
            laws = [self.tracked.get(int(k)) for k in idx]
            self._known_set = MovingObstacles(static, laws, t=self.obstacles.t)
        self._known_set.set_time(self.obstacles.t)
        return self._known_set

    def _known_meshes(self):
        """3-D :meth:`known_obstacles`: each group's known surfaces and voxels, in true order."""
        from ..geometry.moving import MovingObstacles

        rows = {}  # true id -> (surface, cells, grid)
        for ids, sensor, _ in self.groups:
            for j in sensor.known_index:
                rows[int(ids[j])] = (sensor._surface(int(j)), sensor.known_cells(int(j)),
                                     sensor.grid)
        idx = np.array(sorted(rows), dtype=np.intp)
        self._known_index = idx
        names = self.obstacles.names
        static = KnownParts([rows[k][0] for k in idx], [names[k] for k in idx],
                            [rows[k][1] for k in idx], [rows[k][2] for k in idx])
        laws = [self.tracked.get(int(k)) for k in idx]
        return MovingObstacles(static, laws, t=self.obstacles.t)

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

    def known_poses_at(self, step) -> np.ndarray:
        """Known poses ``(K, m + 1)`` after sensing at ``step`` (zeros for static obstacles)."""
        return self._poses[min(step, len(self._poses) - 1)].copy()

    def known_at(self, step):
        """The known parts ``(K,)`` after sensing at ``step``, at the poses known then.

        2-D: shapely geometries in world coordinates.  3-D: as :meth:`MeshSensor.known_at
        <descswarm_geo.sensing.MeshSensor.known_at>` per obstacle, in its map frame (a moving
        mesh's cells index :attr:`body_grids` ``[k]``); the poses are :meth:`known_poses_at`.
        """
        if self.dim == 3:
            out = [None] * self.K
            for ids, sensor, _ in self.groups:
                for k, part in zip(ids, sensor.known_at(step)):
                    out[int(k)] = part
            return tuple(out)
        return tuple(self._world(self._parts(step), self._poses[min(step, len(self._poses) - 1)]))

    def known_geometry(self) -> dict:
        """What is known (``known.json``): as :meth:`PlanarSensor.known_geometry
        <descswarm_geo.sensing.PlanarSensor.known_geometry>`, each part at the pose it is known
        at, and ``known_pose`` ``(K, 3)`` those poses (zeros for static obstacles)."""
        poses = self._poses[-1]
        if self.dim == 3:
            return self._mesh_geometry(poses)
        from shapely.geometry import mapping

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

    def _mesh_geometry(self, poses) -> dict:
        """3-D :meth:`known_geometry`: :meth:`MeshSensor.known_geometry
        <descswarm_geo.sensing.MeshSensor.known_geometry>`'s entries (faces of the map-frame
        mesh; a moving mesh's voxels counted on its own grid) and ``known_pose`` ``(K, 4)``."""
        entries = [None] * self.K
        edge = None
        for ids, sensor, _ in self.groups:
            g = sensor.known_geometry()
            edge = g["max_edge"] if edge is None else edge
            for k, e in zip(ids, g["obstacles"]):
                entries[int(k)] = dict(e, index=int(k))
        return {
            "dim": 3,
            "step": int(self.step),
            "threshold": self.threshold,
            "occlusion": self.occlusion,
            "max_edge": edge,
            "known_pose": poses.tolist(),
            "obstacles": entries,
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
