"""``descswarm bench``: the fast path against the naive full-grid evaluation.

Scenarios (issue 5); lengths are in metres, every 2-D map has 0.1 m cells:

``grid1024``
    1024 x 1024 cells (102.4 m), 32 Gaussian agents with sigma = 2 % of the
    map width, 50 polygon obstacles (boxes, discs, convex polygons),
    collision term on, static task.
``grid1024_moving``
    ``grid1024`` with 10 of its 50 obstacles moving (issue 12): constant
    velocity at half the agents' top speed in a random direction, turning at
    0.2 rad/s.  Its step time is reported next to ``grid1024``'s (target:
    within 1.5x).
``grid4096``
    4096 x 4096 cells (409.6 m), the same agents and obstacles (the
    ``grid1024`` map placed at the centre): the step must cost what the
    agents see, not what the map holds.
``agents1000``
    1000 agents (the same agent as in ``grid1024``, sigma = 2.048 m) on
    2048 x 2048 cells, 500 obstacles, collision term on.
``mesh3d``
    128^3 voxels (12.8 m cube), 32 Gaussian agents (sigma = 2 % of the width),
    20 mesh obstacles (icospheres and boxes), collision on.
``effective1024``
    ``grid1024`` with effective coverage (eq. 7).
``realmap``
    A ROS map given with ``--realmap PATH``: a map_server ``.yaml``, or a
    folder whose largest map by cell count is taken (the shared real-map
    folder gives ``willow-2010-02-18-0.10``, 566 x 608 cells of 0.1 m).  Its
    occupied regions are polygon obstacles, importance is 1 on mapped (free
    or occupied) cells and 0 on unknown ones, 64 Gaussian agents (sigma =
    1 m) are placed on free cells.  Without ``--realmap`` the scenario is
    skipped (with a line that says so).
``warehouse_fov``
    Field-of-view agents on a fine ROS map (issue 16): the nav2
    ``warehouse`` map when the ``--realmap`` folder has it, else the nav2
    ``depot`` map of the same package (the shared real-map folder has only
    the depot: 30.2 x 15.35 m), on 0.03 m cells (1007 x 512 for the depot).
    4 Gaussian agents (sigma = 1 m) and 4 ``sigmoid_fov`` agents (range 2 m,
    steepness 4, 90 degrees, angular steepness 8), effective coverage of
    the mapped cells, collision term on, obstacle detection on (the
    obstacles become known when seen).  Skipped without ``--realmap`` as
    ``realmap`` is.

In the synthetic 2-D maps a quarter of the agents start within the obstacle
term's R of an obstacle, the others clear of every obstacle.

Each scenario runs in its own process: the mission runner
(:class:`~descswarm_geo.simulation.Simulation`, fast path, with the safety
guard and speed cap on) takes ``warmup`` steps (numba kernels loaded or
compiled, first full evaluation), then ``steps`` timed steps (300, 300,
30, 150, 300, 200, 100 in the order above).  Peak memory is the process's
``ru_maxrss`` at that point (it includes the Python, NumPy, shapely and numba
runtime, about 180 MB).  The same number of steps then goes through
:meth:`Simulation.run` (recording, stop checks, the :class:`Result` and its
metrics): ``run ms`` per step, the share of it spent outside the
controller's ``evaluate`` (a target: below one half) and the peak memory
with the result (``peak_rss_run_mb``).  Then
:class:`~descswarm_geo.fast.NaiveController` (the full-grid reference beside
the fast controller) evaluates the same terms at recorded states (the
first and the last timed state; only the last for ``agents1000``, where one
naive evaluation takes about 9 minutes); the naive rate is measured over
those evaluations, and every term (u_task, u_obs, u_ca, u, J_df, J_ca, J) is
checked against the fast path's: a relative difference above 1e-6 fails the
benchmark (exit code 1).  A full run takes about 15 minutes, most of it in
the naive path.

Examples
--------
Command line::

    descswarm bench --scenarios grid1024,mesh3d --out bench.json
    descswarm bench --quick --out /tmp/smoke.json --realmap ../shared/data/realmaps
"""

from __future__ import annotations

import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .controller import CollisionTerm, ObstacleTerm, Weight
from .descriptors import Gaussian, Sigmoid, SigmoidFOV
from .grid import Grid

__all__ = ["SCENARIOS", "TOLERANCE", "build", "largest_ros_map", "main", "run_scenario", "warm_up"]

#: relative agreement required between the fast and the naive path
TOLERANCE = 1e-6
SCENARIOS = ("grid1024", "grid1024_moving", "grid4096", "agents1000", "mesh3d", "effective1024",
             "realmap", "warehouse_fov")
#: the scenarios built from a ROS map given with ``--realmap`` (skipped without it)
MAP_SCENARIOS = ("realmap", "warehouse_fov")
#: timed steps per scenario (``--steps`` overrides)
_STEPS = {"grid1024": 300, "grid1024_moving": 300, "grid4096": 300, "agents1000": 30, "mesh3d": 150,
          "effective1024": 300, "realmap": 200, "warehouse_fov": 100}
_WARMUP = 5
#: naive evaluations per scenario (the states checked): 2 = the first and the last timed
#: state, 1 = the last one (agents1000: one naive evaluation takes about 9 minutes)
_NAIVE_EVALS = {"agents1000": 1}
_TERMS = ("u_task", "u_obs", "u_ca", "u", "J_df", "J_ca", "J")
#: the issue's targets (measured figures are compared in the JSON and the printout)
TARGETS = {
    "grid1024": {"fast_steps_per_s": 200.0, "ratio": 50.0, "peak_rss_mb_below": 500.0},
    "agents1000": {"fast_steps_per_s": 10.0},
    "mesh3d": {"fast_steps_per_s": 20.0},
    "warehouse_fov": {"fast_steps_per_s": 40.0},
}


# ---------------------------------------------------------------- warm-up
def warm_up():
    """Load (or compile, the first time on a machine) every kernel, on a tiny problem.

    numba compiles a kernel on its first call, and loads it from its cache on
    the first call of each process; benchmarks call this first so that
    neither is counted in step rates, and the command line before a mission
    whose kernels are not cached yet.  Needs shapely (planar obstacles).
    """
    from .fast import FastController
    from .geometry.planar import PolygonObstacles, box
    from .task_target import TaskTarget
    from .tasks import EffectiveTask

    g = Grid.from_bounds([[0, 0], [4, 3]], 0.25)
    descs = [
        Gaussian(sigma=0.4),
        Sigmoid(range=0.5, steepness=6.0),
        SigmoidFOV(range=0.6, steepness=6.0),
    ]
    obst = PolygonObstacles([box([1.8, 1.2], [2.2, 1.6])])
    ctl = FastController(g, descs, resync=2, weight=Weight("quadratic"),
                         obstacle=ObstacleTerm(0.05, 0.8, 2.0),
                         collision=CollisionTerm(r=0.05, R=0.1, D=0.5, d=1.0), obstacles=obst)
    p = np.array([[1.0, 1.0, 0.0], [2.6, 1.4, 1.0], [1.5, 2.0, -1.0]])
    target = TaskTarget(EffectiveTask(1.0), g)
    changed = None
    for k in range(4):
        t = ctl.evaluate(p + 0.05 * k, target.dstar, changed=changed)
        changed = target.advance(t, 0.1, ctl.support)
    ctl.evaluate(p, target.dstar)
    # a Gaussian-only swarm's window pass: compiled without the sigmoid rows
    gauss = FastController(g, [descs[0], descs[0]], weight=Weight("quadratic"))
    for k in range(2):
        gauss.evaluate(p[:2] + 0.05 * k, target.dstar)
    # and what a swarm of many Gaussian agents adds: the sub-block pass, the parallel tables
    gauss._block_bytes = 0
    gauss._parallel_tables = 0
    gauss.evaluate(p[:2] + 0.1, target.dstar)
    # the moving 2-D masks' kernels
    from .geometry._footprint_kernels import warm_up as warm_up_footprints

    warm_up_footprints()


# --------------------------------------------------------------- scenarios
def _polygons(rng, count, lo, hi, size):
    """``count`` obstacles inside ``[lo, hi]^2``: boxes, discs and convex polygons."""
    import shapely

    from .geometry.planar import box, circle

    out = []
    for k in range(count):
        c = rng.uniform(lo + size[1], hi - size[1], 2)
        s = rng.uniform(*size)
        kind = k % 3
        if kind == 0:
            half = np.array([s, rng.uniform(0.3, 1.0) * s]) / 2
            out.append(box(c - half, c + half))
        elif kind == 1:
            out.append(circle(c, s / 2, segments=32))
        else:
            pts = c + rng.uniform(-s / 2, s / 2, (9, 2))
            out.append(shapely.convex_hull(shapely.MultiPoint(pts)))
    return out


def _place(
    rng, count, lo, hi, clearance, spacing, obstacles=None, free=None, pts=None, below=math.inf
):
    """Random agent positions ``(count, m)``: obstacle distance in (clearance, below), apart by
    spacing.

    ``pts`` are positions already placed (kept, and kept apart from).
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    start = 0 if pts is None else len(pts)
    count += start
    pts = np.zeros((0, lo.size)) if pts is None else pts
    for _ in range(400):
        cand = rng.uniform(lo, hi, (4 * count, lo.size))
        ok = np.ones(len(cand), dtype=bool)
        if obstacles is not None and len(obstacles):
            sd = obstacles.signed_distance(cand)
            ok &= (sd > clearance) & (sd < below)
        if free is not None:
            ok &= free(cand)
        for c in cand[ok]:
            if len(pts) == 0 or np.min(np.linalg.norm(pts - c, axis=1)) > spacing:
                pts = np.vstack([pts, c])
                if len(pts) == count:
                    return pts
    raise RuntimeError(f"could not place {count} agents")  # pragma: no cover


def _states(rng, pos):
    return np.column_stack([pos, rng.uniform(-math.pi, math.pi, len(pos))])


def build(name: str, *, quick: bool = False, realmap=None):
    """The benchmark scenario ``name`` (``quick``: a tiny version for smoke tests).

    ``realmap`` (the ``realmap`` scenario only, required there) is a ROS
    map_server ``.yaml`` or a folder searched for the largest one
    (:func:`largest_ros_map`).

    Returns
    -------
    Scenario
    """
    from .geometry.planar import PolygonObstacles
    from .scenario import Scenario, SimulationSettings
    from .tasks import EffectiveTask, StaticTask

    if name not in SCENARIOS:
        from .errors import ConfigError

        raise ConfigError(f"scenario: expected one of {', '.join(SCENARIOS)}, got {name!r}")
    if name == "grid1024_moving":
        return _moving(build("grid1024", quick=quick), rng=np.random.default_rng(6))
    rng = np.random.default_rng(5)
    h = 0.1
    if name in ("grid1024", "grid4096", "effective1024", "agents1000"):
        cells = {"grid1024": 1024, "grid4096": 4096, "effective1024": 1024, "agents1000": 2048}[
            name
        ]
        n_agents, n_obst, base = (1000, 500, 2048) if name == "agents1000" else (32, 50, 1024)
        size = (1.0, 3.0) if name == "agents1000" else (1.5, 6.0)
        if quick:
            cells, base = cells // 16, base // 16
            n_agents, n_obst = (60, 30) if name == "agents1000" else (4, 5)
            size = (0.3, 0.8)
        width = cells * h
        sigma = 0.02 * base * h if name != "agents1000" else 0.02 * (base // 2) * h
        u = sigma / 2.048  # lengths below are for sigma = 2.048 m (1 for the full sizes)
        settings = SimulationSettings(dt=0.05, steps=10**6, max_speed=1.0 * u, guard=True)
        col = CollisionTerm(omega=1.0, r=0.3 * u, R=1.0 * u, D=6.0 * u, d=12.0 * u, M=100.0)
        obst_term = ObstacleTerm(r=0.3 * u, R=2.0 * u, M=5.0)
        off = (width - base * h) / 2  # grid4096: the grid1024 map at the centre
        obstacles = PolygonObstacles(_polygons(rng, n_obst, off, off + base * h, size))
        box_lo, box_hi = [off + 2 * sigma] * 2, [off + base * h - 2 * sigma] * 2
        # a quarter of the agents start within R of an obstacle (the obstacle term at work),
        # the others clear of them
        r, R = obst_term.r, obst_term.R
        pos = _place(rng, n_agents // 4, box_lo, box_hi, r + 0.6 * (R - r), 1.5 * col.R, obstacles,
                     below=0.95 * R)
        pos = _place(rng, n_agents - len(pos), box_lo, box_hi, R, 1.5 * col.R, obstacles, pts=pos)
        grid = Grid.from_bounds([[0, 0], [width, width]], h)
        task = EffectiveTask(1.0) if name == "effective1024" else StaticTask(1.0)
        return Scenario(grid, obstacles, [Gaussian(1.0, sigma)] * n_agents, _states(rng, pos), task,
                        obstacle_term=obst_term, collision_term=col, simulation=settings, name=name)
    if name == "mesh3d":
        from .geometry.mesh import MeshObstacles, box, sphere

        cells = 16 if quick else 128
        n_agents, n_obst = (3, 4) if quick else (32, 20)
        width = cells * h
        sigma = 0.02 * width
        meshes = []
        for k in range(n_obst):
            c = rng.uniform(0.15 * width, 0.85 * width, 3)
            s = rng.uniform(0.04, 0.09) * width
            meshes.append(sphere(c, s, subdivisions=2) if k % 2 else box(c - s, c + s))
        obstacles = MeshObstacles(meshes)
        term = ObstacleTerm(r=0.1, R=0.6, M=5.0)
        col3 = CollisionTerm(omega=1.0, r=0.1, R=0.3, D=1.5, d=3.0, M=100.0)
        pos = _place(
            rng, n_agents, [2 * sigma] * 3, [width - 2 * sigma] * 3, term.R, 1.5 * col3.R, obstacles
        )
        grid = Grid.from_bounds([[0, 0, 0], [width] * 3], h)
        return Scenario(
            grid,
            obstacles,
            [Gaussian(1.0, sigma)] * n_agents,
            _states(rng, pos),
            StaticTask(1.0),
            obstacle_term=term,
            collision_term=col3,
            simulation=SimulationSettings(dt=0.05, steps=10**6, max_speed=0.5, guard=True),
            name=name,
        )
    if name == "warehouse_fov":
        return _warehouse_fov(rng, quick, realmap)
    # realmap
    from .formats.ros import read_ros_map

    if realmap is None:
        from .errors import ConfigError

        raise ConfigError(
            "--realmap: the realmap scenario needs a ROS map (a map_server .yaml, or a "
            "folder searched for the largest one), got none"
        )
    path = largest_ros_map(realmap)
    rm = read_ros_map(path)
    obstacles = PolygonObstacles(rm.polygons, repair=True)
    grid = Grid.from_bounds(rm.bounds, rm.resolution)
    free = rm.free[::-1, :].T  # image rows (top first) to grid order (axis 0 = x)
    known_cells = ~rm.unknown[::-1, :].T
    n_agents = 64
    if quick:
        n_agents = 4
    # importance 1 on the mapped cells (free and occupied), 0 on the unknown ones
    importance = known_cells.reshape(-1).astype(float) if free.shape == grid.shape else 1.0

    def in_free(p):
        k = grid.cell_index(p)
        return free[k[:, 0], k[:, 1]] if free.shape == grid.shape else np.ones(len(p), dtype=bool)

    sigma = 1.0
    term = ObstacleTerm(r=0.2, R=1.0, M=5.0)
    col_r = CollisionTerm(omega=1.0, r=0.2, R=0.6, D=3.0, d=6.0, M=100.0)
    pos = _place(
        rng, n_agents, grid.lo + 1.0, grid.hi - 1.0, term.R, 1.5 * col_r.R, obstacles, in_free
    )
    return Scenario(
        grid,
        obstacles,
        [Gaussian(1.0, sigma)] * n_agents,
        _states(rng, pos),
        StaticTask(1.0),
        obstacle_term=term,
        collision_term=col_r,
        importance=importance,
        simulation=SimulationSettings(dt=0.05, steps=10**6, max_speed=1.0, guard=True),
        name=name,
    )


def _moving(sc, *, rng, every=5):
    """``grid1024_moving``: the scenario ``sc`` with every ``every``-th obstacle (10 of 50)
    moving at half the agents' top speed in a random direction, turning at 0.2 rad/s."""
    import dataclasses

    from .geometry.motion import ConstantVelocity

    speed = 0.5 * sc.simulation.max_speed
    laws = []
    for k, g in enumerate(sc.obstacles.geoms):
        if k % every:
            laws.append(None)
            continue
        a = rng.uniform(0, 2 * np.pi)
        ref = np.asarray(g.centroid.coords[0], dtype=float)
        laws.append(ConstantVelocity(ref, velocity=speed * np.array([np.cos(a), np.sin(a)]),
                                     yaw_rate=0.2 * (1 if k % 2 else -1)))
    return dataclasses.replace(sc, motion=tuple(laws), name="grid1024_moving")


def _raster_at(rm, mask, points):
    """``mask`` (image rows, top first) of the ROS map ``rm`` at ``points`` (N, 2)."""
    h, w = mask.shape
    k = np.floor((points - rm.bounds[0]) / rm.resolution).astype(np.int64)
    col = np.clip(k[:, 0], 0, w - 1)
    row = np.clip(h - 1 - k[:, 1], 0, h - 1)
    return mask[row, col]


def fine_ros_map(root) -> Path:
    """The map of ``warehouse_fov``: ``root`` itself when it is a file, else the nav2
    ``warehouse.yaml`` under the folder ``root``, else its nav2 ``depot.yaml``."""
    root = Path(root)
    if root.is_file():
        return root
    for stem in ("warehouse", "depot"):
        found = sorted(root.glob(f"**/nav2_bringup/maps/{stem}.yaml"))
        if found:
            return found[0]
    raise FileNotFoundError(
        f"--realmap: expected a folder with nav2_bringup/maps/warehouse.yaml or depot.yaml "
        f"(warehouse_fov), got {root}"
    )


def _warehouse_fov(rng, quick, realmap):
    """The ``warehouse_fov`` scenario (module docstring): the map's cells at 0.03 m."""
    from .formats.ros import read_ros_map
    from .geometry.planar import PolygonObstacles
    from .scenario import Scenario, Sensing, SimulationSettings
    from .tasks import EffectiveTask

    if realmap is None:
        from .errors import ConfigError

        raise ConfigError(
            "--realmap: the warehouse_fov scenario needs a ROS map (a map_server .yaml, or a "
            "folder with the nav2 warehouse or depot map), got none"
        )
    rm = read_ros_map(fine_ros_map(realmap))
    obstacles = PolygonObstacles(rm.polygons, repair=True)
    grid = Grid.from_bounds(rm.bounds, 0.3 if quick else 0.03)
    # importance 1 on the mapped cells (free and occupied), 0 on the unknown ones
    importance = (~_raster_at(rm, rm.unknown, grid.centres())).astype(float)
    descs = [Gaussian(1.0, 1.0)] * 4 + [
        SigmoidFOV(1.0, 2.0, 4.0, fov=math.pi / 2, angular_steepness=8.0)
    ] * 4
    if quick:
        descs = descs[2:6]
    term = ObstacleTerm(r=0.2, R=1.0, M=5.0)
    col = CollisionTerm(omega=1.0, r=0.2, R=0.6, D=3.0, d=6.0, M=100.0)
    pos = _place(rng, len(descs), grid.lo + 1.0, grid.hi - 1.0, term.R, 1.5 * col.R, obstacles,
                 lambda p: _raster_at(rm, rm.free, p))
    return Scenario(grid, obstacles, descs, _states(rng, pos), EffectiveTask(1.0),
                    obstacle_term=term, collision_term=col, importance=importance,
                    sensing=Sensing(detection=True),
                    simulation=SimulationSettings(dt=0.05, steps=10**6, max_speed=1.0, guard=True),
                    name="warehouse_fov")


def largest_ros_map(root) -> Path:
    """The ROS map_server map with the most cells under the folder ``root`` (``root`` itself
    when it is a file)."""
    from .errors import MapError
    from .formats.ros import read_ros_map

    root = Path(root)
    if root.is_file():
        return root
    if not root.is_dir():
        raise FileNotFoundError(
            f"--realmap: expected a ROS map .yaml or a folder, got {root} (no such path)"
        )
    best, cells = None, -1
    for y in sorted(root.glob("ros/**/*.yaml")) or sorted(root.glob("**/*.yaml")):
        try:
            m = read_ros_map(y)
        except MapError:  # test maps with a missing image are skipped
            m = None
        if m is None:
            continue
        n = m.shape[0] * m.shape[1]
        if n > cells:
            best, cells = y, n
    if best is None:
        raise FileNotFoundError(f"no readable ROS map under {root}")
    return best


# ----------------------------------------------------------------- running
def _rel(x, y):
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return float(np.abs(x - y).max() / max(np.abs(y).max(), 1e-300)) if y.size else 0.0


def run_scenario(name: str, *, steps=None, quick=False, window_tol=None, progress=False,
                 realmap=None) -> dict:
    """Build, time and check one scenario in this process (see the module docstring).

    ``window_tol`` (default: the controller's) tightens or widens the fast
    path's windows; the naive path is always the full grid.  ``progress``
    prints a line to stderr after the fast part and after the naive one.
    ``realmap`` is the map of the ``realmap`` scenario (:func:`build`).
    """
    from . import __version__
    from .fast import NaiveController
    from .simulation import Simulation, frozen_heap

    warm_up()  # kernels loaded from numba's cache (or compiled) before anything is timed
    t0 = time.perf_counter()
    sc = build(name, quick=quick, realmap=realmap)
    steps = int(steps) if steps is not None else (5 if quick else _STEPS[name])
    warmup = 2 if quick else _WARMUP
    sim = Simulation(sc, fast=True)
    # the same run with other windows (Simulation builds the default ones)
    if window_tol is not None:
        sim.controller = sc.controller(
            sim.controller.obstacles, fast=True, window_tol=float(window_tol)
        )
        sim._terms = sim._evaluate()
    setup_s = time.perf_counter() - t0
    spent = [0.0]
    evaluate = sim.controller.evaluate

    def timed_evaluate(*a, **k):
        s = time.perf_counter()
        out = evaluate(*a, **k)
        spent[0] += time.perf_counter() - s
        return out

    sim.controller.evaluate = timed_evaluate
    for _ in range(warmup):
        sim.step()
    # check states: the first and the last timed state
    checks = []

    def keep():
        t = sim._terms
        known = sim.controller.obstacles
        checks.append(
            {
                "state": sim.state.copy(),
                "dstar": t.dstar.copy() if sc.task.stateful else None,
                "pairs": len(t.pairs),
                # what the controller knew at this state (detection reveals more later), its
                # masks, and where moving obstacles were: the naive path is checked there
                "known": known,
                "masks": None if known is None else sim.controller.masks.copy(),
                "poses": known.poses() if hasattr(known, "poses") else None,
                **{k: np.array(getattr(t, k)) for k in _TERMS},
            }
        )

    keep()
    spent[0] = 0.0
    c1 = time.process_time()
    t1 = time.perf_counter()
    with frozen_heap():  # as Simulation.run
        for _ in range(steps):
            sim.step()
    wall = time.perf_counter() - t1
    cpu = time.process_time() - c1
    keep()
    step_spent = spent[0]
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux
    # the same number of steps through Simulation.run: recording into the preallocated
    # arrays, the deadlock and stop checks and the Result (after the checked states)
    t3 = time.perf_counter()
    sim.run(steps, progress=False)
    run_wall = time.perf_counter() - t3
    run_eval = spent[0] - step_spent
    # with the recorded arrays, the Result (final coverage and d*: two (G,) fields) and its metrics
    peak_run = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    moved = float(np.abs(checks[-1]["state"][:, : sc.dim] - checks[0]["state"][:, : sc.dim]).max())

    naive = NaiveController(sc.grid, sc.descriptors, beta=sc.beta, weight=sc.weight,
                            obstacle=sc.obstacle_term,
                            collision=sc.collision_term, obstacles=sim.controller.obstacles,
                            importance=sc.importance)
    static_dstar = sc.task.target(sc.grid, None) if not sc.task.stateful else None
    agreement = {k: 0.0 for k in _TERMS}
    if not quick and _NAIVE_EVALS.get(name, 2) == 1:
        checks = checks[-1:]
    if progress:
        print(f"bench: {name}: fast path {steps / wall:.1f} steps/s; naive full-grid evaluation of "
              f"{len(checks)} state(s) ...", file=sys.stderr, flush=True)
    t2 = time.perf_counter()
    for c in checks:
        if c["poses"] is not None:
            c["known"].set_poses(c["poses"])
        naive.set_obstacles(c["known"], masks=c["masks"])
        ref = naive.evaluate(c["state"], c["dstar"] if c["dstar"] is not None else static_dstar)
        for k in _TERMS:
            agreement[k] = max(agreement[k], _rel(c[k], getattr(ref, k)))
    naive_s = (time.perf_counter() - t2) / len(checks)
    worst = max(agreement.values())
    if progress:
        print(
            f"bench: {name}: naive {naive_s:.3g} s per state, "
            f"largest relative difference {worst:.2g}",
            file=sys.stderr,
            flush=True,
        )
    G = sc.grid.size
    return {
        "name": name,
        "quick": bool(quick),
        "grid": list(sc.grid.shape),
        "cells": int(G),
        "agents": sc.n_agents,
        "obstacles": len(sc.obstacles),
        "task": sc.task.kind,
        "window_tol": sim.controller.window_tol,
        "warmup_steps": warmup,
        "steps": steps,
        "fast_steps_per_s": steps / wall,
        "fast_ms_per_step": 1e3 * wall / steps,
        "evaluate_ms_per_step": 1e3 * step_spent / steps,
        "runner_ms_per_step": 1e3 * (wall - step_spent) / steps,
        "cpu_ms_per_step": 1e3 * cpu / steps,
        # Simulation.run over as many steps: its overhead over evaluate is guard, cap, task,
        # recording and stop checks
        "run_ms_per_step": 1e3 * run_wall / steps,
        "run_overhead_ms_per_step": 1e3 * (run_wall - run_eval) / steps,
        "guard_interventions": int(sim.guard_interventions),
        "naive_evaluations": len(checks),
        "naive_s_per_step": naive_s,
        "naive_steps_per_s": 1.0 / naive_s,
        "ratio": (steps / wall) * naive_s,
        "peak_rss_mb": peak,
        "peak_rss_run_mb": peak_run,
        "max_move_m": moved,
        # the obstacle and collision terms are on and active in the checked states
        "obstacle_pairs": [c["pairs"] for c in checks],
        "max_abs_u_obs": max(float(np.abs(c["u_obs"]).max()) for c in checks),
        "max_abs_u_ca": max(float(np.abs(c["u_ca"]).max()) for c in checks),
        # the known obstacles' cells at each checked state (detection reveals more as it runs;
        # the naive path is evaluated with what was known there)
        "known_obstacle_cells": [0 if c["masks"] is None else int(c["masks"].nnz)
                                 for c in checks],
        "agreement": agreement,
        "max_rel_diff": worst,
        "agree": bool(worst <= TOLERANCE),
        "setup_s": setup_s,
        "version": __version__,
    }


def _run_isolated(name, steps, quick, window_tol=None, realmap=None) -> dict:
    """:func:`run_scenario` in a fresh process (so that its peak memory is its own)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / f"{name}.json"
        cmd = [
            sys.executable,
            "-m",
            "descswarm_geo.bench",
            name,
            str(steps),
            "1" if quick else "0",
            str(out),
            str(window_tol),
            str(Path(realmap).resolve()) if realmap is not None else "None",
        ]
        # ``python -m`` puts the working directory first on sys.path: run the worker from the
        # folder this package was imported from, so that it times this same package and not a
        # descswarm_geo folder that happens to be in the user's working directory.  The
        # worker's progress lines and any error go straight to this process's stderr.
        home = Path(__file__).resolve().parents[1]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, cwd=home)
        try:
            proc.wait()
        except BaseException:
            # Ctrl-C or SIGTERM (raised here by main's raise_on_signals), or anything else:
            # the worker must not run on alone (a SIGTERM reaches this process only)
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            raise
        if proc.returncode != 0:
            raise RuntimeError(f"bench: scenario {name} failed (exit {proc.returncode})")
        return json.loads(out.read_text())


def _worker(name, steps, quick, out, window_tol="None", realmap="None"):
    res = run_scenario(
        name,
        steps=None if steps in (None, "None") else int(steps),
        quick=quick == "1",
        window_tol=None if window_tol == "None" else float(window_tol),
        progress=True,
        realmap=None if realmap == "None" else realmap,
    )
    Path(out).write_text(json.dumps(res))


def _machine() -> dict:
    import numba
    import scipy
    import shapely

    return {"cpus": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "shapely": shapely.__version__, "numba": numba.__version__,
            "numba_threads": numba.config.NUMBA_NUM_THREADS, "platform": platform.platform(),
            "load_avg_start": os.getloadavg()}


def _table(rows) -> str:
    head = (
        f"{'scenario':<14}{'cells':>11}{'agents':>7}{'fast st/s':>11}{'ms/step':>9}{'eval ms':>9}"
        f"{'run ms':>8}{'cpu ms':>8}{'naive st/s':>12}{'naive n':>8}{'ratio':>9}{'peak MB':>9}"
        f"{'max rel diff':>14}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['name']:<14}{r['cells']:>11d}{r['agents']:>7d}{r['fast_steps_per_s']:>11.1f}"
            f"{r['fast_ms_per_step']:>9.2f}{r['evaluate_ms_per_step']:>9.2f}"
            f"{r['run_ms_per_step']:>8.2f}{r['cpu_ms_per_step']:>8.2f}"
            f"{r['naive_steps_per_s']:>12.4f}{r['naive_evaluations']:>8d}{r['ratio']:>9.0f}"
            f"{r['peak_rss_mb']:>9.0f}{r['max_rel_diff']:>14.2e}"
        )
    return "\n".join(lines)


def check_targets(rows) -> list:
    """``(scenario, what, target, measured, met)`` for the issue's targets among ``rows``."""
    by = {r["name"]: r for r in rows if not r.get("quick")}
    out = []
    for name, want in TARGETS.items():
        r = by.get(name)
        if r is None:
            continue
        for key, target in want.items():
            if key == "peak_rss_mb_below":
                peak = r["peak_rss_mb"]
                out.append((name, "peak_rss_mb", f"< {target:g}", peak, peak < target))
            else:
                out.append((name, key, f">= {target:g}", r[key], r[key] >= target))
    for name, r in by.items():  # the runner's own work must not dominate a step
        share = r["run_overhead_ms_per_step"] / r["run_ms_per_step"]
        out.append((name, "run overhead share", "< 0.5", share, share < 0.5))
    if "grid1024" in by and "grid1024_moving" in by:  # issue 12: moving obstacles cost
        q = by["grid1024_moving"]["fast_ms_per_step"] / by["grid1024"]["fast_ms_per_step"]
        out.append(("grid1024_moving", "step time / grid1024", "<= 1.5", q, q <= 1.5))
    if "grid1024" in by and "grid4096" in by:
        q = by["grid4096"]["fast_ms_per_step"] / by["grid1024"]["fast_ms_per_step"]
        out.append(("grid4096", "step time / grid1024", "<= 1.5", q, q <= 1.5))
    return out


def main(args) -> int:
    """Entry point of ``descswarm bench`` (``args``: scenarios, steps, out, quick; optional
    window_tol and realmap).

    Without ``realmap`` the ``realmap`` scenario is skipped when all
    scenarios run (a line says so) and an error when it is named.  Returns 0
    when every scenario's fast and naive terms agree within
    :data:`TOLERANCE`, 1 otherwise (after writing the JSON).
    """
    from .errors import ConfigError

    realmap = getattr(args, "realmap", None)
    if args.scenarios in (None, "all"):
        names = SCENARIOS
        if realmap is None:
            names = tuple(n for n in names if n not in MAP_SCENARIOS)
            print("bench: realmap: skipped (no --realmap PATH: a ROS map_server .yaml, or a folder "
                  "searched for the largest one)", file=sys.stderr, flush=True)
            print("bench: warehouse_fov: skipped (no --realmap PATH: a folder with the nav2 "
                  "warehouse or depot map)", file=sys.stderr, flush=True)
    else:
        names = tuple(s.strip() for s in args.scenarios.split(","))
    for n in names:
        if n not in SCENARIOS:
            raise ConfigError(
                f"--scenarios: expected 'all' or names from {', '.join(SCENARIOS)}, got {n!r}"
            )
    if args.steps is not None and args.steps < 1:
        raise ConfigError(f"--steps: must be >= 1, got {args.steps}")
    maps = {}
    for n in MAP_SCENARIOS:
        if n not in names:
            continue
        if realmap is None:
            what = ("searched for the largest one" if n == "realmap"
                    else "with the nav2 warehouse or depot map")
            raise ConfigError(
                f"--realmap: the {n} scenario needs a ROS map (a map_server .yaml, or a "
                f"folder {what}), got none"
            )
        # a wrong path fails here, before any scenario runs
        maps[n] = largest_ros_map(realmap) if n == "realmap" else fine_ros_map(realmap)
    from .interrupts import raise_on_signals

    rows = []
    machine = _machine()
    with raise_on_signals():  # SIGTERM unwinds like Ctrl-C: the running worker is stopped
        for n in names:
            print(f"bench: {n} ...", file=sys.stderr, flush=True)
            rows.append(
                _run_isolated(
                    n,
                    args.steps,
                    bool(args.quick),
                    getattr(args, "window_tol", None),
                    maps.get(n),
                )
            )
    machine["load_avg_end"] = os.getloadavg()
    targets = [
        dict(zip(("scenario", "what", "target", "measured", "met"), t)) for t in check_targets(rows)
    ]
    doc = {"tolerance": TOLERANCE, "machine": machine, "targets": targets, "scenarios": rows}
    from .fileio import atomic_write

    with atomic_write(args.out, "w") as fh:
        fh.write(json.dumps(doc, indent=2) + "\n")
    print(_table(rows))
    for t in targets:
        print(f"target {t['scenario']} {t['what']} {t['target']}: {t['measured']:.4g} "
              f"{'met' if t['met'] else 'NOT met'}")
    print(f"wrote {args.out}")
    bad = [r["name"] for r in rows if not r["agree"]]
    if bad:
        print(f"bench: FAILED: fast and naive terms differ by more than {TOLERANCE:g} relative in "
              f"{', '.join(bad)}", file=sys.stderr)
        return 1
    return 0


# worker: python -m descswarm_geo.bench NAME STEPS QUICK OUT [TOL [REALMAP]]
if __name__ == "__main__":
    _worker(*sys.argv[1:7])
