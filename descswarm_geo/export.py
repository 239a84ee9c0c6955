"""Export a run directory to the tools robotics users view results with.

``descswarm export RUN --format rosbag2 --out DIR`` writes a ROS 2 bag with MCAP
storage through the ``rosbags`` library (the ``ros`` extra); the messages are
standard ROS 2 types only, so ``ros2 bag play``, RViz and Foxglove open it
without extra message packages.  Topics, frames, stamps and the coverage scale
are described in ``docs/outputs.md`` ("ROS 2 bag"); in short:

* ``/map`` (``nav_msgs/msg/OccupancyGrid``): the true obstacles rasterised on
  the grid, map_server's convention, once at the first stamp; -1 (unknown)
  outside the coverage area (``domain.area``); with moving obstacles, the static
  ones only;
* ``/obstacles`` (``visualization_msgs/msg/MarkerArray``), only when some
  obstacle moves (``obstacle_pose``): one marker per moving obstacle at every
  recorded state, its map geometry in the marker's frame and its pose as the
  marker's pose (same ``ns`` and ``id`` throughout, so a viewer moves it);
* ``/coverage`` (``nav_msgs/msg/OccupancyGrid``): the coverage D every K steps,
  ``round(100 * min(D / scale, 1))``;
* ``/agents/poses`` (``geometry_msgs/msg/PoseArray``): every recorded state;
* ``/agents/agent_<i>/path`` (``nav_msgs/msg/Path``): all poses of agent i, once
  at the last stamp (or growing every K steps with ``path_every``);
* ``/tf`` (``tf2_msgs/msg/TFMessage``): ``map -> agent_<i>/base_link`` per state;
* ``/tf_static``: the identity ``world -> map``, once, transient local.

Stamps are ``epoch_ns + round(t * 1e9)`` with ``t`` from ``trajectory.npz``.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from .errors import ConfigError, DependencyError, MapError

__all__ = [
    "FORMATS",
    "ObstacleMarkers",
    "coverage_raster",
    "export_grid",
    "export_rosbag2",
    "map_raster",
    "obstacle_markers",
    "parse_epoch",
    "stamps_ns",
]

FORMATS = ("rosbag2",)

#: frame names (REP 105: ``map`` is the world-fixed frame the run's coordinates are in)
WORLD_FRAME, MAP_FRAME = "world", "map"
#: occupancy values of nav_msgs/OccupancyGrid
OCCUPIED, FREE, UNKNOWN = 100, 0, -1
#: visualization_msgs/Marker: the type and action used, the namespace, the colour (RGBA)
TRIANGLE_LIST, ADD = 11, 0
MARKER_NS = "moving_obstacles"
MARKER_RGBA = (0.85, 0.33, 0.1, 0.9)
_INT32_MAX = 2**31 - 1


# ------------------------------------------------------------------ reading
def _load(run):
    """``(dir, arrays, scenario)`` of a run directory path or of a run already read back."""
    if isinstance(run, (str, os.PathLike)):
        run = _read_run(Path(run))
    run_dir = Path(run.dir)
    arrays = run.arrays
    _check_arrays(run_dir / "trajectory.npz", arrays)
    return run_dir, arrays, _scenario(run_dir)


def _read_run(run_dir: Path):
    from .rundir import load_run

    return load_run(run_dir)  # names a missing directory and a damaged file


def _check_arrays(file: Path, arrays):
    from .rundir import check_arrays

    check_arrays(file, arrays)


def _scenario(run_dir: Path):
    from .mapfile import load_map

    path = run_dir / "resolved.yaml"
    if not path.exists():
        raise MapError(f"{path}: missing; the map and the coverage need the run's resolved map")
    return load_map(path, check_memory=False)


# ------------------------------------------------------------------ rasters
def export_grid(grid):
    """The grid the occupancy rasters are drawn on.

    ``nav_msgs/OccupancyGrid`` has one ``resolution`` for both axes.  When the
    run's cells are square (x and y steps equal to 1e-9) that is the run's own
    grid; otherwise a grid from the same lower corner with square cells of the
    requested ``resolution`` that covers the domain (z, in 3-D, is kept).
    """
    from .grid import Grid

    sx, sy = grid.step[:2]
    if math.isclose(sx, sy, rel_tol=1e-9, abs_tol=0.0):
        return grid
    h = grid.resolution
    n = np.ceil((grid.hi[:2] - grid.lo[:2]) / h - 1e-9)
    hi = grid.hi.copy()
    hi[:2] = grid.lo[:2] + n * h
    return Grid(grid.lo, hi, h)


def _rows(field, grid) -> np.ndarray:
    """A flat ``(G,)`` field as map_server rows ``(height, width)``, row 0 at the lowest y.

    3-D fields are projected along z by their maximum.
    """
    a = np.asarray(field).reshape(grid.shape)
    if grid.dim == 3:
        a = a.max(axis=2)
    return a.T


def map_raster(scenario, grid=None, *, leave_out=None) -> np.ndarray:
    """Occupancy of the true obstacles as map_server rows.

    Parameters
    ----------
    scenario : Scenario
    grid : Grid, optional
        Default :func:`export_grid` of the scenario's grid.
    leave_out : array_like of shape (K,), bool, optional
        Obstacles not painted (the moving ones, which ``/obstacles`` carries);
        their cells are free (or unknown outside the coverage area) unless a
        painted obstacle covers them.

    Returns
    -------
    ndarray of shape (ny, nx), int8
        100 where the cell centre lies in an obstacle (the obstacle masks; in
        3-D, any cell of the column), else -1 (unknown) where it lies outside
        the scenario's coverage area (in 3-D, no cell of the column in it), 0
        elsewhere; ``[row, col]`` is the cell with y index ``row`` and x index
        ``col``.
    """
    g = export_grid(scenario.grid) if grid is None else grid
    occupied = np.zeros(g.size, dtype=bool)
    obstacles = scenario.obstacles
    if obstacles is not None and len(obstacles):
        masks = obstacles.masks(g)
        if leave_out is not None:
            keep = ~np.asarray(leave_out, dtype=bool)
            if keep.shape != (len(obstacles),):
                raise ConfigError(f"leave_out: expected {len(obstacles)} flags, "
                                  f"got shape {keep.shape}")
            masks = masks[np.flatnonzero(keep)]
        occupied[masks.indices] = True
    rows = np.where(_rows(occupied, g), OCCUPIED, FREE).astype(np.int8)
    if scenario.area is not None:
        outside = ~_rows(scenario.area.contains(g.centres()), g)
        rows[outside & (rows != OCCUPIED)] = UNKNOWN
    return rows


@dataclass(frozen=True)
class ObstacleMarkers:
    """The moving obstacles of a run as marker geometry and a pose per recorded state.

    Attributes
    ----------
    index : ndarray of shape (M,), int
        The moving obstacles (pose not zero at some state), in map order; the
        markers' ``id``.
    names : tuple of str, length M
    moving : ndarray of shape (K,), bool
        The same obstacles as flags over the map's K obstacles.
    triangles : tuple of M ndarrays of shape (3 F, 3)
        Each obstacle's map geometry as triangle corners, relative to its
        reference point ``c`` (z = 0 in 2-D), counter-clockwise seen from +z in
        2-D, the mesh's outward winding in 3-D.
    position : ndarray of shape (T, M, 3)
        ``c + d`` at each recorded state (z = 0 in 2-D): where the marker frame is.
    yaw : ndarray of shape (T, M)
        The pose's yaw (radians about +z): the marker frame's heading.
    """

    index: np.ndarray
    names: tuple
    moving: np.ndarray
    triangles: tuple
    position: np.ndarray
    yaw: np.ndarray


def _triangles_2d(geom) -> np.ndarray:
    """A shapely region as ``(F, 3, 2)`` counter-clockwise triangles (constrained Delaunay)."""
    import shapely

    parts = shapely.get_parts(shapely.constrained_delaunay_triangles(geom))
    if len(parts) == 0:
        return np.zeros((0, 3, 2))
    tri = shapely.get_coordinates(shapely.get_exterior_ring(parts)).reshape(-1, 4, 2)[:, :3]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    tri = tri[cross != 0.0]
    flip = cross[cross != 0.0] < 0.0
    tri[flip] = tri[flip][:, ::-1]
    return tri


def obstacle_markers(scenario, obstacle_pose, *, file="trajectory.npz"):
    """The moving obstacles of a run, as the ``/obstacles`` markers draw them.

    A marker's points are the obstacle's map geometry relative to its reference
    point ``c`` (``motion.reference``), and its pose is ``(c + d, yaw)``, so a
    viewer draws ``R(yaw) (x - c) + c + d``: the pose transform of
    ``obstacle_pose`` (``docs/moving-obstacles.md``).

    Parameters
    ----------
    scenario : Scenario
        The run's map (from ``resolved.yaml``).
    obstacle_pose : ndarray of shape (T, K, m + 1) or None
        The recorded poses (``trajectory.npz``), checked against the map's K
        obstacles.
    file : str or Path
        Named in the message of a damaged ``obstacle_pose``.

    Returns
    -------
    ObstacleMarkers or None
        None when no obstacle moves (no ``obstacle_pose``, or only zeros in it).

    Raises
    ------
    MapError
        ``obstacle_pose`` is not finite floats of shape (T, K, m + 1).
    """
    if obstacle_pose is None:
        return None
    from .plotting.poses import moving_obstacles
    from .rundir import _check_obstacle_pose, _obstacle_references

    m = scenario.dim
    K = len(scenario.obstacles) if scenario.obstacles is not None else 0
    pose = np.asarray(obstacle_pose)
    _check_obstacle_pose(file, pose, pose.shape[0] if pose.ndim else 0, m, K)
    moving = moving_obstacles(pose)
    if not moving.any():
        return None
    index = np.flatnonzero(moving)
    ref = np.asarray(_obstacle_references(scenario, pose), dtype=float)[index]
    if m == 2:
        geoms = [scenario.obstacles.geoms[k] for k in index]
        tris = [_triangles_2d(g) - ref[j] for j, g in enumerate(geoms)]
        tris = [np.concatenate([t, np.zeros(t.shape[:2] + (1,))], axis=2) for t in tris]
    else:
        meshes = scenario.obstacles.meshes
        tris = [np.asarray(meshes[k].triangles, dtype=float) - ref[j]
                for j, k in enumerate(index)]
    d = pose[:, index, :m]
    position = np.zeros(d.shape[:2] + (3,))
    position[:, :, :m] = ref + d
    names = tuple(scenario.obstacles.names[k] for k in index)
    return ObstacleMarkers(index=index, names=names, moving=moving,
                           triangles=tuple(t.reshape(-1, 3) for t in tris),
                           position=position, yaw=pose[:, index, m].astype(float))


def coverage_raster(coverage, grid, scale: float) -> np.ndarray:
    """Coverage D ``(G,)`` as map_server rows, ``round(100 min(D / scale, 1))`` in 0..100."""
    v = np.clip(np.rint(100.0 * _rows(coverage, grid) / scale), 0, 100)
    return v.astype(np.int8)


# ------------------------------------------------------------------ stamps
def parse_epoch(value) -> int:
    """Seconds since the Unix epoch (a number or a decimal string) as integer nanoseconds.

    Examples
    --------
    >>> parse_epoch("1700000000.25"), parse_epoch(0)
    (1700000000250000000, 0)
    """
    try:
        d = Decimal(str(value).strip())
    except InvalidOperation:
        raise ConfigError(
            f"epoch: expected seconds since 1970 (e.g. 1700000000), got {value!r}") from None
    if not d.is_finite() or d < 0:
        raise ConfigError(f"epoch: expected seconds >= 0, got {value!r}")
    try:
        return int((d * 1_000_000_000).to_integral_value())
    except ArithmeticError:  # decimal.Overflow: beyond any stamp
        raise ConfigError(
            f"epoch: expected seconds since 1970, got a number too large ({value!r})"
        ) from None


def stamps_ns(t, epoch_ns: int) -> np.ndarray:
    """Integer nanosecond stamps ``epoch_ns + round(t * 1e9)``, ``(T,)`` int64."""
    ns = np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64) + int(epoch_ns)
    if ns.size and int(ns.max()) // 1_000_000_000 > _INT32_MAX:
        raise ConfigError(f"epoch: stamps past {_INT32_MAX} s do not fit builtin_interfaces/Time")
    return ns


# ------------------------------------------------------------------ writing
def _rosbags():
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise DependencyError(
            "export --format rosbag2 needs the 'rosbags' package: pip install 'descswarm_geo[ros]'"
        ) from exc
    return Writer, StoragePlugin, get_typestore(Stores.ROS2_HUMBLE)


def _latched():
    """QoS offered by a latched publisher (map_server, static tf): reliable, transient local."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    zero = QosTime(0, 0)  # RMW_DURATION_UNSPECIFIED: the middleware default (infinite)
    return [
        Qos(
            QosHistory.KEEP_LAST,
            1,
            QosReliability.RELIABLE,
            QosDurability.TRANSIENT_LOCAL,
            zero,
            zero,
            QosLiveliness.AUTOMATIC,
            zero,
            False,
        )
    ]


class _Messages:
    """Builds the standard messages from arrays (typestore classes, no serialisation here)."""

    def __init__(self, typestore, dim: int):
        self.T = typestore.types
        self.dim = dim

    def time(self, ns):
        ns = int(ns)
        return self.T["builtin_interfaces/msg/Time"](
            sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
        )

    def header(self, ns, frame=MAP_FRAME):
        return self.T["std_msgs/msg/Header"](stamp=self.time(ns), frame_id=frame)

    def _xyz_q(self, state):
        """Position ``(x, y, z)`` (z = 0 in 2-D) and the yaw quaternion of a state."""
        x, y = float(state[0]), float(state[1])
        z = float(state[2]) if self.dim == 3 else 0.0
        half = 0.5 * float(state[self.dim])
        return (x, y, z), (0.0, 0.0, math.sin(half), math.cos(half))

    def pose(self, state):
        (x, y, z), (qx, qy, qz, qw) = self._xyz_q(state)
        return self.T["geometry_msgs/msg/Pose"](
            position=self.T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
            orientation=self.T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )

    def transform(self, ns, parent, child, state=None):
        (x, y, z), (qx, qy, qz, qw) = (
            ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)) if state is None else self._xyz_q(state)
        )
        tf = self.T["geometry_msgs/msg/Transform"](
            translation=self.T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
            rotation=self.T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )
        return self.T["geometry_msgs/msg/TransformStamped"](
            header=self.header(ns, parent), child_frame_id=child, transform=tf
        )

    def tf(self, transforms):
        return self.T["tf2_msgs/msg/TFMessage"](transforms=transforms)

    def pose_array(self, ns, states):
        return self.T["geometry_msgs/msg/PoseArray"](
            header=self.header(ns), poses=[self.pose(s) for s in states]
        )

    def path(self, ns, stamps, states):
        poses = [
            self.T["geometry_msgs/msg/PoseStamped"](header=self.header(s), pose=self.pose(q))
            for s, q in zip(stamps, states)
        ]
        return self.T["nav_msgs/msg/Path"](header=self.header(ns), poses=poses)

    def point(self, xyz):
        return self.T["geometry_msgs/msg/Point"](x=float(xyz[0]), y=float(xyz[1]),
                                                 z=float(xyz[2]))

    def marker(self, ns, ident, name, position, yaw, points):
        """A ``TRIANGLE_LIST`` marker of ``points`` (Point messages) at ``(position, yaw)``."""
        T = self.T
        half = 0.5 * float(yaw)
        pose = T["geometry_msgs/msg/Pose"](
            position=self.point(position),
            orientation=T["geometry_msgs/msg/Quaternion"](
                x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)),
        )
        empty = np.zeros(0, dtype=np.uint8)
        return T["visualization_msgs/msg/Marker"](
            header=self.header(ns), ns=MARKER_NS, id=int(ident), type=TRIANGLE_LIST,
            action=ADD, pose=pose,
            scale=T["geometry_msgs/msg/Vector3"](x=1.0, y=1.0, z=1.0),
            color=T["std_msgs/msg/ColorRGBA"](*MARKER_RGBA),
            lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
            frame_locked=False, points=points, colors=[], texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](
                header=self.header(ns), format="", data=empty),
            uv_coordinates=[], text=name, mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=empty),
            mesh_use_embedded_materials=False,
        )

    def marker_array(self, markers):
        return self.T["visualization_msgs/msg/MarkerArray"](markers=markers)

    def occupancy(self, ns, rows, grid):
        height, width = rows.shape
        origin = self.T["geometry_msgs/msg/Pose"](
            position=self.T["geometry_msgs/msg/Point"](
                x=float(grid.lo[0]),
                y=float(grid.lo[1]),
                z=float(grid.lo[2]) if grid.dim == 3 else 0.0,
            ),
            orientation=self.T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        info = self.T["nav_msgs/msg/MapMetaData"](
            map_load_time=self.time(ns),
            resolution=float(grid.step[0]),
            width=width,
            height=height,
            origin=origin,
        )
        return self.T["nav_msgs/msg/OccupancyGrid"](
            header=self.header(ns),
            info=info,
            data=np.ascontiguousarray(rows, dtype=np.int8).ravel(),
        )


def _coverage_steps(T: int, every: int) -> list:
    """Recorded states with a ``/coverage`` frame: 0, K, 2K, ... and the last one."""
    if every <= 0:
        return []
    steps = list(range(0, T, every))
    if steps[-1] != T - 1:
        steps.append(T - 1)
    return steps


def _path_steps(T: int, every: int) -> list:
    """Recorded states after which each agent's ``Path`` is published (the last one always)."""
    return _coverage_steps(T, every) if every > 0 else [T - 1]


def export_rosbag2(
    run,
    out,
    *,
    coverage_every: int = 10,
    path_every: int = 0,
    epoch_ns: int = 0,
    coverage_scale: float | None = None,
) -> dict:
    """Write a run as a ROS 2 bag (MCAP storage) in the new directory ``out``.

    Parameters
    ----------
    run : str, Path, or a run read back (``load_run``: a dict or an object with
        ``dir`` and ``arrays``)
        The run directory; its ``resolved.yaml`` rebuilds the map.
    out : str or Path
        The bag directory to create (it must not exist); written beside it and
        renamed into place when complete.
    coverage_every : int
        A ``/coverage`` frame every K recorded states (and at the last); 0: none.
    path_every : int
        0: each agent's ``Path`` once, at the last stamp; K > 0: the path so far
        every K states (and at the last).
    epoch_ns : int
        Added to every stamp: ``stamp = epoch_ns + round(t * 1e9)`` nanoseconds.
    coverage_scale : float, optional
        D at which ``/coverage`` reads 100; default the largest demand d* on the
        grid (1 when the demand is 0 everywhere).

    Returns
    -------
    dict
        ``bag`` (the directory), ``topics`` (message count per topic),
        ``coverage_scale`` and ``resolution`` of the rasters.

    Raises
    ------
    MapError
        The run directory is missing or a file of it is damaged (named).
    DependencyError
        ``rosbags`` is not installed (the ``ros`` extra).
    """
    for name, v in (("coverage_every", coverage_every), ("path_every", path_every)):
        if int(v) != v or v < 0:
            raise ConfigError(f"{name}: expected an integer >= 0, got {v}")
    if coverage_scale is not None and not (math.isfinite(coverage_scale) and coverage_scale > 0):
        raise ConfigError(f"coverage_scale: expected a number > 0, got {coverage_scale}")
    out = Path(out)
    if out.exists():
        raise ConfigError(f"{out}: exists already; the bag is written to a new directory")
    Writer, StoragePlugin, typestore = _rosbags()
    run_dir, arrays, sc = _load(run)
    p = np.asarray(arrays["p"], dtype=float)
    T, N, _ = p.shape
    if N != sc.n_agents or p.shape[2] != sc.dim + 1:
        raise MapError(
            f"{run_dir / 'trajectory.npz'}: p: expected {sc.n_agents} agents with "
            f"{sc.dim + 1} state components (resolved.yaml), got shape {p.shape}"
        )
    ns = stamps_ns(arrays["t"], epoch_ns)
    grid = export_grid(sc.grid)
    moved = obstacle_markers(sc, arrays.get("obstacle_pose"), file=run_dir / "trajectory.npz")
    if moved is not None and moved.position.shape[0] != T:
        raise MapError(f"{run_dir / 'trajectory.npz'}: obstacle_pose: expected {T} poses "
                       f"(one per state of p), got {moved.position.shape[0]}")
    if coverage_scale is None:
        dmax = float(np.max(sc.task.demand_field(sc.grid))) if sc.grid.size else 0.0
        coverage_scale = dmax if dmax > 0 else 1.0

    msg = _Messages(typestore, sc.dim)
    plan = []  # (topic, msgtype, latched)
    plan += [
        ("/map", "nav_msgs/msg/OccupancyGrid", True),
        ("/tf_static", "tf2_msgs/msg/TFMessage", True),
        ("/tf", "tf2_msgs/msg/TFMessage", False),
        ("/agents/poses", "geometry_msgs/msg/PoseArray", False),
    ]
    plan += [(f"/agents/agent_{i}/path", "nav_msgs/msg/Path", True) for i in range(N)]
    if moved is not None:
        plan.append(("/obstacles", "visualization_msgs/msg/MarkerArray", False))
    cov_steps = _coverage_steps(T, int(coverage_every))
    if cov_steps:
        plan.append(("/coverage", "nav_msgs/msg/OccupancyGrid", True))

    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    except OSError as exc:
        raise ConfigError(f"{out}: cannot create the bag directory ({exc.strerror})") from exc
    counts = {}
    try:
        writer = Writer(tmp / out.name, version=8, storage_plugin=StoragePlugin.MCAP)
        writer.set_custom_data("descswarm.run", str(run_dir))
        writer.set_custom_data("descswarm.coverage_scale", repr(float(coverage_scale)))
        writer.set_custom_data("descswarm.epoch_ns", str(int(epoch_ns)))
        with writer:
            conns = {
                topic: writer.add_connection(
                    topic,
                    kind,
                    typestore=typestore,
                    offered_qos_profiles=_latched() if latched else (),
                )
                for topic, kind, latched in plan
            }

            def put(topic, stamp, message):
                writer.write(
                    conns[topic], int(stamp), typestore.serialize_cdr(message, message.__msgtype__)
                )
                counts[topic] = counts.get(topic, 0) + 1

            leave_out = None if moved is None else moved.moving
            put("/map", ns[0], msg.occupancy(ns[0], map_raster(sc, grid, leave_out=leave_out),
                                             grid))
            put("/tf_static", ns[0], msg.tf([msg.transform(ns[0], WORLD_FRAME, MAP_FRAME)]))
            if cov_steps:
                from .controller import Controller

                coverage = Controller(grid, sc.descriptors).coverage
            path_at = set(_path_steps(T, int(path_every)))
            if moved is not None:  # the same Point messages at every state
                points = [[msg.point(v) for v in tri] for tri in moved.triangles]
            cov_at = set(cov_steps)
            for k in range(T):
                put(
                    "/tf",
                    ns[k],
                    msg.tf(
                        [
                            msg.transform(ns[k], MAP_FRAME, f"agent_{i}/base_link", p[k, i])
                            for i in range(N)
                        ]
                    ),
                )
                put("/agents/poses", ns[k], msg.pose_array(ns[k], p[k]))
                if moved is not None:
                    put("/obstacles", ns[k], msg.marker_array([
                        msg.marker(ns[k], ident, name, moved.position[k, j], moved.yaw[k, j],
                                   points[j])
                        for j, (ident, name) in enumerate(zip(moved.index, moved.names))
                    ]))
                if k in cov_at:
                    D = coverage(p[k])[0]
                    put(
                        "/coverage",
                        ns[k],
                        msg.occupancy(ns[k], coverage_raster(D, grid, coverage_scale), grid),
                    )
                if k in path_at:
                    for i in range(N):
                        put(
                            f"/agents/agent_{i}/path",
                            ns[k],
                            msg.path(ns[k], ns[: k + 1], p[: k + 1, i]),
                        )
        os.rename(tmp / out.name, out)
    finally:
        with contextlib.suppress(FileNotFoundError):
            shutil.rmtree(tmp)
    return {
        "bag": str(out),
        "topics": counts,
        "coverage_scale": float(coverage_scale),
        "resolution": float(grid.step[0]),
    }
