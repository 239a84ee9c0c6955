"""Sensor field of view and incremental obstacle detection (Section II-E, Fig. 6).

Propositions checked (names as in :mod:`descswarm_geo.sensing`):

* S1  the sensed polygon lies inside the exact disk / sector of ``level_set``
      (inscribed, Hausdorff error ``rho (1 - cos(pi / segments))``); for a
      field of view the sector contains the exact super-level set;
* S2  the known part is a subset of the true obstacle, never shrinks, and
      lies inside the union of what was sensed (2-D, to the snap-rounding
      precision of the overlays);
* S3  an agent whose sensed region does not meet an obstacle learns nothing
      of it;
* S4  a full-coverage (lawnmower) sweep makes the known fraction 1 within
      rasterisation tolerance;
* S5  a mission with detection on never records a state within r of the
      geometry known at that step (nor, with a sensing disk wider than 2r,
      of any obstacle), and its controller terms are those of a fresh
      evaluation against the known geometry of that step;
* S6  an obstacle farther than R from every agent never acts on the
      controller, even when detected (the barrier of eq. 9 is zero there);
* S7  with occlusion, an obstacle hidden behind another stays unknown;
* S8  the same in 3-D: known faces and voxels are subsets, never shrink,
      nothing is learnt out of range, occlusion hides with embree rays.
"""

import json
import math

import numpy as np
import pytest
import shapely
import trimesh
from hypothesis import event, given, settings
from hypothesis import strategies as st
from strategies import (
    SENSING_TAU,
    agent_walks,
    convex_polygons,
    holed_polygons,
    multipolygons,
    polygons,
    sensing_descriptors,
    star_polygons,
)

from descswarm_geo import ConfigError, Grid, ParameterWarning
from descswarm_geo.controller import Controller, ObstacleTerm
from descswarm_geo.descriptors import Gaussian, LevelSet, Sigmoid, SigmoidFOV
from descswarm_geo.geometry import mesh as meshmod
from descswarm_geo.geometry.mesh import MeshObstacles
from descswarm_geo.geometry.planar import PolygonObstacles, box, circle
from descswarm_geo.mapfile import load_map
from descswarm_geo.scenario import Scenario, Sensing, SimulationSettings
from descswarm_geo.sensing import (
    KnownSurfaces,
    MeshSensor,
    PlanarSensor,
    in_sensed_region,
    known_parts,
    make_sensor,
    sensed_region,
    visibility_polygon,
)
from descswarm_geo.simulation import Simulation
from descswarm_geo.tasks import EffectiveTask, StaticTask

ROOT = __import__("pathlib").Path(__file__).resolve().parent.parent
#: a coarse grid over the strategies' [-50, 50]^2 m (the masks are not what these tests check)
WIDE = Grid.from_bounds([[-60, -60], [60, 60]], 1.0)


def _tol(sensor, geom):
    """Area slack of S2: the snap-rounding grid times the boundary length involved."""
    return 4.0 * sensor.precision * (geom.length + 1.0)


# ------------------------------------------------------------- S1 regions
@given(sensing_descriptors(), st.integers(-180, 180))
def test_S1_sensed_polygon_is_inscribed_in_the_level_set(desc, heading_deg):
    """S1: every point of the polygon is in the exact disk/sector; its vertices lie on the
    circle."""
    th = math.radians(heading_deg)
    state = np.array([1.5, -2.0, th])
    poly = sensed_region(desc, state, SENSING_TAU)
    ls = desc.level_set(SENSING_TAU)
    ring = shapely.get_coordinates(poly.exterior)[:-1]
    rho = np.linalg.norm(ring - state[:2], axis=1)
    on_arc = rho > 1e-9
    assert np.allclose(rho[on_arc], ls.radius, rtol=1e-12)
    # the sector is convex for a <= pi/2 and star-shaped otherwise: test its boundary and a sample
    pts = shapely.get_coordinates(shapely.segmentize(poly.exterior, ls.radius / 50))
    sample = np.random.default_rng(0).uniform(
        state[:2] - ls.radius, state[:2] + ls.radius, (2000, 2)
    )
    inside = shapely.contains_xy(poly, sample[:, 0], sample[:, 1])
    grown = LevelSet(ls.radius * (1 + 1e-9), min(math.pi, ls.half_angle + 1e-9))
    assert np.all(in_sensed_region(grown, state, pts))
    assert np.all(in_sensed_region(grown, state, sample[inside]))
    # Hausdorff error of the documented bound: exact-set points are near the polygon
    exact = sample[in_sensed_region(ls, state, sample)]
    gap = shapely.distance(shapely.points(exact), poly).max(initial=0.0)
    assert gap <= ls.radius * (1 - math.cos(math.pi / 64)) + 1e-12


def test_S1_disk_area_error_and_fov_sector_contains_the_exact_set():
    """S1: disk area within 2 pi^2/(3 n^2); the FOV sector holds every point with d >= tau (9 % more
    area)."""
    disk = sensed_region(Sigmoid(range=2.0), np.zeros(3), 0.5)
    assert 1 - disk.area / (math.pi * 4.0) < 2 * math.pi**2 / (3 * 64**2)
    fov = SigmoidFOV(range=2.0, steepness=4.0, fov=math.radians(90), angular_steepness=8.0)
    state = np.array([0.0, 0.0, math.pi / 2])
    sector = sensed_region(fov, state, 0.5)
    h = 0.01
    xs = np.arange(-2.1, 2.1, h) + h / 2
    ys = np.arange(-0.1, 2.1, h) + h / 2
    pts = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    exact = fov.value(state, pts) >= 0.5
    in_sector = shapely.contains_xy(sector.buffer(4e-3), pts[:, 0], pts[:, 1])
    assert np.all(in_sector[exact])
    excess = sector.area / (exact.sum() * h * h) - 1
    assert 0.05 < excess < 0.13  # the docstring's 9 %


def test_region_vertices_sit_at_fixed_absolute_angles():
    """Regions of different headings share vertex angles (their unions stay small)."""
    a = sensed_region(Gaussian(sigma=1.0), np.array([0.0, 0.0, 0.3]), 0.5)
    b = sensed_region(Gaussian(sigma=1.0), np.array([0.0, 0.0, -2.0]), 0.5)
    assert a.equals(b)
    # ten agents with different headings hovering together: translates of one
    # polygon cross at most twice, so their union keeps few vertices
    rng = np.random.default_rng(0)
    states = [
        np.array([0.01 * rng.normal(), 0.01 * rng.normal(), rng.uniform(-3, 3)]) for _ in range(10)
    ]
    fixed = shapely.union_all([sensed_region(Sigmoid(range=2.0), p, 0.5) for p in states])
    t = 2 * math.pi * np.arange(64) / 64
    turned = shapely.union_all(
        [
            shapely.Polygon(
                np.column_stack([p[0] + 2 * np.cos(p[2] + t), p[1] + 2 * np.sin(p[2] + t)])
            )
            for p in states
        ]
    )
    assert shapely.get_num_coordinates(fixed) < 0.75 * shapely.get_num_coordinates(turned)


def test_errors_name_the_rule():
    with pytest.raises(ConfigError, match="sensing.threshold: must be > 0"):
        sensed_region(Gaussian(), np.zeros(3), 0.0)
    obs = PolygonObstacles([box([1, 1], [2, 2])])
    with pytest.raises(ConfigError, match="no agent senses anything"):
        PlanarSensor(obs, WIDE, [Gaussian(peak=1.0)], threshold=1.0)
    with pytest.raises(ConfigError, match="expected 1 flags"):
        PlanarSensor(obs, WIDE, [Gaussian()], threshold=0.5, known=[True, False])
    with pytest.raises(ConfigError, match=r"states: expected shape \(1, 3\)"):
        PlanarSensor(obs, WIDE, [Gaussian()], threshold=0.5).update(np.zeros((2, 3)))


# ---------------------------------------------------------- S2, S3 (2-D)
@settings(max_examples=40)
@given(
    polygons(),
    sensing_descriptors(max_range=6.0),
    agent_walks(max_step=4.0),
    st.tuples(st.integers(-800, 800), st.integers(-800, 800)),
)
def test_S2_S3_known_part_subset_monotone_and_only_what_was_sensed(geom, desc, walk, offset_cm):
    """S2 and S3 along a random walk past a random obstacle (and a second, far one).

    The walk is moved to start within 8 m of a point of the obstacle, so that
    it usually sees part of it (and sometimes none).
    """
    anchor = np.asarray(geom.representative_point().coords[0]) + np.asarray(offset_cm) / 100.0
    walk = walk.copy()
    walk[:, :2] += anchor - walk[0, :2]
    far = box([200, 200], [201, 201])
    obs = PolygonObstacles([geom, far], ["target", "far"])
    s = PlanarSensor(obs, WIDE, [desc], threshold=SENSING_TAU, states=walk[:1])
    seen = sensed_region(desc, walk[0], SENSING_TAU)
    prev = s.known[0]
    prev_frac = s.fractions()
    for k in range(1, len(walk)):
        region = s.sensed_regions(walk[k : k + 1])[0]
        changed = s.update(walk[k : k + 1])
        seen = shapely.union(seen, region)
        cur = s.known[0]
        frac = s.fractions()
        assert np.all(frac >= prev_frac) and np.all((0 <= frac) & (frac <= 1))
        assert s.known[1] is None and frac[1] == 0.0  # S3: never in range
        if not region.intersects(geom):
            assert cur is prev and not changed  # S3
        if cur is not None:
            tol = _tol(s, geom)
            assert cur.difference(geom).area <= tol  # subset of the obstacle
            assert cur.difference(seen).area <= tol  # only what was sensed
            if prev is not None:
                assert prev.difference(cur).area <= tol  # never shrinks
            # known area over true area, clipped to 1 (snap rounding may overshoot by tol)
            assert frac[0] == pytest.approx(min(1.0, cur.area / geom.area), abs=tol / geom.area)
        assert changed == (cur is not prev)
        prev, prev_frac = cur, frac
    assert s.step == len(walk) - 1
    event("learnt part of the obstacle" if prev is not None else "learnt nothing")


def test_S3_touching_learns_nothing_and_first_seen_is_the_step():
    obs = PolygonObstacles([box([3, -1], [4, 1]), box([20, -1], [21, 1])], ["a", "b"])
    desc = Sigmoid(range=2.0)
    fine = Grid.from_bounds([[-5, -5], [25, 5]], 0.1)
    s = PlanarSensor(obs, fine, [desc], threshold=0.5, states=np.array([[0.0, 0.0, 0.0]]))
    assert s.known == (None, None) and s.first_seen.tolist() == [-1, -1]
    assert s.update(np.array([[2.0, 0.0, 0.0]]))
    assert s.first_seen.tolist() == [1, -1]
    for x in (3.0, 4.0, 5.0):
        s.update(np.array([[x, 0.0, 0.0]]))
    assert s.fractions()[0] == pytest.approx(1.0, abs=1e-6)
    assert s.first_seen.tolist() == [1, -1]
    # a step adding less than min_gain (dV / 4) of obstacle area is not merged in
    coarse = PlanarSensor(obs, WIDE, [desc], threshold=0.5, states=np.array([[2.0, 0.0, 0.0]]))
    assert coarse.min_gain == 0.25 and not coarse.update(np.array([[3.0, 0.0, 0.0]]))
    m = s.metrics(None)
    assert m["first_seen_step"] == [1, None]
    assert m["detected_fraction"] == pytest.approx(0.5, abs=1e-6)
    assert m["detected_fraction_per_obstacle"][1] == 0.0


def test_initially_known_obstacles_are_fully_known_from_step_0():
    obs = PolygonObstacles([box([3, -1], [4, 1]), box([20, -1], [21, 1])], ["a", "b"])
    s = PlanarSensor(
        obs,
        WIDE,
        [Sigmoid(range=1.0)],
        threshold=0.5,
        known=[False, True],
        states=np.array([[0.0, 0.0, 0.0]]),
    )
    assert s.known[1] is obs.geoms[1] and s.fractions().tolist() == [0.0, 1.0]
    assert s.first_seen.tolist() == [-1, 0] and s.known_index.tolist() == [1]
    assert s.metrics(None)["known_at_start"] == [False, True]


# ------------------------------------------------------------ S4 sweep
def _lawnmower(geom, radius, *, margin=0.2):
    """States sweeping the bounding box of ``geom`` in lanes 1.2 r apart, steps of r / 3."""
    x0, y0, x1, y1 = geom.bounds
    lanes = np.arange(y0 - margin, y1 + margin + 1.2 * radius, 1.2 * radius)
    xs = np.arange(x0 - radius, x1 + radius + radius / 3, radius / 3)
    rows = []
    for j, y in enumerate(lanes):
        for x in xs if j % 2 == 0 else xs[::-1]:
            rows.append((x, y, 0.0))
    return np.array(rows)


@settings(max_examples=15)
@given(
    st.one_of(
        convex_polygons(max_radius=8.0),
        star_polygons(max_radius=8.0),
        holed_polygons(max_radius=8.0),
        multipolygons(max_radius=4.0),
    )
)
def test_S4_full_coverage_sweep_knows_everything(geom):
    """S4: after a lawnmower sweep the known area is the obstacle's, up to min_gain (dV / 4) per
    part."""
    grid = Grid.from_bounds([[-60, -60], [60, 60]], 0.5)
    obs = PolygonObstacles([geom])
    path = _lawnmower(geom, 3.0)
    s = PlanarSensor(obs, grid, [Sigmoid(range=3.0)], threshold=0.5, states=path[:1])
    for row in path[1:]:
        s.update(row[None])
    missing = geom.area * (1 - s.fractions()[0])
    parts = shapely.get_num_geometries(geom)
    assert missing <= 2 * parts * s.min_gain + _tol(s, geom)
    assert s.known[0].difference(geom).area <= _tol(s, geom)


def test_S4_masks_rows_match_the_planar_backend():
    """known_masks() is what PolygonObstacles.masks gives for the known parts (the controller's
    view)."""
    grid = Grid.from_bounds([[-10, -10], [10, 10]], 0.25)
    obs = PolygonObstacles([circle([2, 0], 2.0), box([-6, -1], [-3, 4])])
    s = PlanarSensor(
        obs,
        grid,
        [Sigmoid(range=2.5)] * 2,
        threshold=0.5,
        states=np.array([[0.0, 0.0, 0.0], [-4.0, -3.0, 1.0]]),
    )
    for k in range(8):
        s.update(np.array([[0.3 * k, -2.5, 0.0], [-4.0 + 0.2 * k, -2.0, 1.0]]))
        a = s.known_masks().toarray()
        b = s.known_obstacles().masks(grid).toarray()
        assert np.array_equal(a, b)


# ------------------------------------------------------------- S5 mission
def _mission(task, steps=120, obstacles=None, known=None):
    grid = Grid.from_bounds([[0, 0], [12, 8]], 0.2)
    obs = obstacles or PolygonObstacles(
        [
            shapely.Polygon([[4, 2], [6, 2], [6, 5], [5, 6], [4, 5]]),
            circle([9, 5.5], 0.8),
            box([8.5, 0.8], [10, 2]),
        ],
        ["pillar", "rock", "crate"],
    )
    descs = [Sigmoid(range=1.2, steepness=4.0)] * 3 + [Gaussian(sigma=1.0)]
    st0 = np.array([[1.0, 1.5, 0.0], [1.0, 3.5, 0.0], [1.0, 5.5, 0.0], [2.0, 7.0, 0.0]])
    return Scenario(
        grid,
        obs,
        descs,
        st0,
        task,
        obstacle_term=ObstacleTerm(0.2, 0.8, 5.0),
        sensing=Sensing(True, 0.5, False),
        known=known,
        simulation=SimulationSettings(dt=0.05, steps=steps),
    )


def test_S5_mission_guard_and_terms_against_the_known_geometry_of_each_step():
    """S5: recorded states keep r from the known set of their step; terms = fresh evaluation on
    it."""
    sc = _mission(EffectiveTask(1.0))
    sensor = make_sensor(sc, history=True)
    res = Simulation(sc, sensor=sensor).run(progress=False)
    r = sc.obstacle_term.r
    T = res.p.shape[0]
    assert sensor.step == T - 1
    assert res.detected.shape == (T, 3) and np.all(np.diff(res.detected, axis=0) >= 0)
    assert res.detected[-1].max() > 0.2  # the mission does detect
    z = sc.task.initial_state(sc.grid)
    for k in range(T):
        parts = sensor.known_at(k)
        idx = [j for j, g in enumerate(parts) if g is not None]
        known = PolygonObstacles([parts[j] for j in idx], [sc.obstacles.names[j] for j in idx])
        if len(known):
            assert known.signed_distance(res.p[k, :, :2]).min() >= r - 1e-9  # guard, known set
        assert np.allclose(
            res.detected[k],
            [0.0 if g is None else g.area / a for g, a in zip(parts, sc.obstacles.measures())],
            atol=1e-12,
        )
        fresh = Controller(
            sc.grid,
            sc.descriptors,
            beta=sc.beta,
            weight=sc.weight,
            obstacle=sc.obstacle_term,
            obstacles=known,
        )
        t = fresh.evaluate(res.p[k], sc.task.target(sc.grid, z))
        for name in ("u_task", "u_obs", "u_ca"):
            assert np.allclose(getattr(res, name)[k], getattr(t, name), rtol=1e-7, atol=1e-9), (
                k,
                name,
            )
        z = sc.task.advance(z, t.D, sc.simulation.dt)
    # the sensing disks (>= 1.2 m) are wider than 2r: no state comes within r of any obstacle
    assert res.metrics["min_obstacle_distance"] >= r and res.metrics["collisions"] == 0
    m = res.metrics
    assert m["first_seen_step"] == [None if s < 0 else int(s) for s in sensor.first_seen]
    assert m["detected_fraction_per_obstacle"] == pytest.approx(res.detected[-1].tolist())
    # known.json round trip: the plotting module reads "parts"
    data = json.loads(json.dumps(res.known_geometry))
    parts = known_parts(data)
    assert [p is None for p in parts] == [g is None for g in sensor.known]
    for p, g in zip(parts, sensor.known):
        if g is not None:
            assert p.symmetric_difference(g).area < 1e-9


def test_S5_u_obs_only_for_known_obstacles_and_d_star_only_on_known_cells():
    sc = _mission(StaticTask(1.0), steps=0)
    sim = Simulation(sc)
    ctrl = sim.controller
    assert len(ctrl.obstacles) == 0 and not np.any(ctrl.on_obstacle)  # nothing in view at t = 0
    true = sc.obstacles.masks(sc.grid)
    s = sim.sensor
    s.update(np.array([[3.3, 3.0, 0.0], [1.0, 3.5, 0.0], [1.0, 5.5, 0.0], [2.0, 7.0, 0.0]]))
    ctrl.set_obstacles(s.known_obstacles(), masks=s.known_masks())
    assert s.known_index.tolist() == [0]
    on = np.zeros(sc.grid.size, dtype=bool)
    on[s.known_masks().indices] = True
    assert np.array_equal(ctrl.on_obstacle, on)
    row = true[[0]].toarray()[0] > 0
    assert on.sum() < row.sum() and np.all(row[on])  # known cells: a strict part of the pillar's


# --------------------------------------------------------------- S6 far
def test_S6_detected_obstacle_beyond_R_never_acts():
    """S6: seen from 1.2..1.5 m with R = 1: no pairs, u_obs = 0 at every state; a near one does
    act."""
    obs = PolygonObstacles([box([4, 2.3], [6, 3]), box([4, -1.0], [6, 0.3])], ["far", "near"])
    grid = Grid.from_bounds([[0, -4], [10, 6]], 0.2)
    descs = [Sigmoid(range=1.5, steepness=4.0)]
    path = np.column_stack([np.linspace(1, 9, 60), np.full(60, 1.0), np.zeros(60)])
    s = PlanarSensor(obs, grid, descs, threshold=0.5, states=path[:1], history=True)
    for row in path[1:]:
        s.update(row[None])
    assert s.fractions()[0] > 0.1  # detected
    assert obs.subset([0]).signed_distance(path[:, :2]).min() >= 1.0 + 0.2
    term = ObstacleTerm(0.2, 1.0, 5.0)
    acted = []
    for k, row in enumerate(path):
        parts = s.known_at(k)
        if parts[0] is None:
            continue
        c = Controller(grid, descs, obstacle=term, obstacles=PolygonObstacles([parts[0]]))
        t = c.evaluate(row[None], np.ones(grid.size))
        assert len(t.pairs) == 0 and np.all(t.u_obs == 0.0)
        if parts[1] is not None:
            c2 = Controller(grid, descs, obstacle=term, obstacles=PolygonObstacles([parts[1]]))
            acted.append(np.any(c2.evaluate(row[None], np.ones(grid.size)).u_obs != 0.0))
    assert any(acted)


# ------------------------------------------------------------ S7 occlusion
def test_S7_visibility_polygon_against_a_segment_oracle():
    """Ray-cast visibility agrees with a per-point line-of-sight oracle away from silhouettes."""
    geoms = [box([2, -1], [3, 1]), box([4, 2], [5, 3.5]), circle([-3, 2], 1.0)]
    o = np.array([0.0, 0.3])
    vis = visibility_polygon(geoms, o, 6.0)
    pts = np.random.default_rng(1).uniform(-6, 6, (3000, 2))
    pts = pts[np.linalg.norm(pts - o, axis=1) < 5.9]

    def oracle(q):
        seg = shapely.LineString([o, q])
        L = seg.length
        for g in geoms:
            inter = seg.intersection(g)
            for part in shapely.get_parts(inter):
                if part.is_empty:
                    continue
                s_far = max(seg.project(shapely.Point(c)) for c in part.coords)
                if s_far < L - 1e-9:
                    return False  # the line of sight leaves an obstacle before q
        return True

    got = shapely.contains_xy(vis.buffer(1e-9), pts[:, 0], pts[:, 1])
    want = np.array([oracle(q) for q in pts])
    bad = pts[got != want]
    # disagreement only within the angular error of the rays of a silhouette
    assert np.all(
        shapely.distance(shapely.points(bad), vis.boundary) < 6.0 * 2 * math.pi / 720 + 1e-9
    )
    assert bad.shape[0] <= 0.01 * pts.shape[0]


def test_S7_hidden_obstacle_stays_unknown_with_occlusion():
    """S7: a crate behind a wall is detected without occlusion and stays unknown with it."""
    obs = PolygonObstacles(
        [box([2, -3], [2.5, 3]), box([3.5, -0.5], [4.5, 0.5])], ["wall", "crate"]
    )
    grid = Grid.from_bounds([[-2, -5], [8, 5]], 0.25)
    path = np.column_stack([np.zeros(10), np.linspace(-1.5, 1.5, 10), np.zeros(10)])
    out = {}
    for occ in (False, True):
        s = PlanarSensor(
            obs, grid, [Sigmoid(range=4.0)], threshold=0.5, occlusion=occ, states=path[:1]
        )
        for row in path[1:]:
            s.update(row[None])
        out[occ] = s
    assert out[False].fractions()[1] > 0.3
    assert out[True].fractions()[1] == 0.0 and out[True].first_seen[1] == -1
    wall_seen = out[True].fractions()[0]
    assert 0 < wall_seen <= out[False].fractions()[0] + 1e-12
    # what is known behind the wall with occlusion: nothing beyond x = 2.5
    assert out[True].known[0].bounds[2] <= 2.5 + 1e-6


def test_S7_field_of_view_agent_sees_only_ahead():
    obs = PolygonObstacles(
        [box([2, -0.5], [3, 0.5]), box([-3, -0.5], [-2, 0.5])], ["ahead", "behind"]
    )
    fov = SigmoidFOV(range=3.5, steepness=4.0, fov=math.radians(90), angular_steepness=8.0)
    for occ in (False, True):
        s = PlanarSensor(
            obs, WIDE, [fov], threshold=0.5, occlusion=occ, states=np.array([[0.0, 0.0, 0.0]])
        )
        assert s.fractions()[0] > 0.5 and s.fractions()[1] == 0.0


# --------------------------------------------------------------- S8 3-D
GRID3 = Grid.from_bounds([[-4, -4, -2], [8, 4, 3]], 0.25)


def test_S8_3d_known_faces_and_voxels_subset_monotone_and_in_range():
    obs = MeshObstacles(
        [meshmod.sphere([3, 0, 0.5], 1.0, subdivisions=2), meshmod.box([20, 0, 0], [21, 1, 1])],
        ["ball", "far"],
    )
    descs = [Sigmoid(range=2.0)]
    path = np.column_stack(
        [np.linspace(-2, 6, 17), np.full(17, -2.2), np.full(17, 0.5), np.zeros(17)]
    )
    s = MeshSensor(obs, GRID3, descs, threshold=0.5, states=path[:1])
    mask = obs.masks(GRID3)
    prev_faces, prev_cells = set(), set()
    for k, row in enumerate(path):
        if k:
            s.update(row[None])
        faces = set(s.known_faces(0).tolist())
        cells = set(s.known_cells(0).tolist())
        assert prev_faces <= faces and prev_cells <= cells  # never shrink
        assert cells <= set(mask[[0]].indices.tolist())  # subset of the true mask
        assert faces <= set(range(len(obs.meshes[0].faces)))
        # every known voxel centre was within range of some visited position
        centres = (
            GRID3.lo
            + (np.stack(np.unravel_index(sorted(cells), GRID3.shape), 1) + 0.5) * GRID3.step
            if cells
            else np.zeros((0, 3))
        )
        if centres.size:
            d = np.linalg.norm(centres[:, None] - path[None, : k + 1, :3], axis=2).min(axis=1)
            assert d.max() <= 2.0 + 1e-9
        assert s.known_faces(1).size == 0 and s.known_cells(1).size == 0
        prev_faces, prev_cells = faces, cells
    f = s.fractions()
    assert 0.2 < f[0] < 1.0 and f[1] == 0.0
    assert f[0] == pytest.approx(len(prev_cells) / mask[[0]].indices.size)
    known = s.known_obstacles()
    assert isinstance(known, KnownSurfaces) and known.names == ("ball",)
    # distances to the known surface are never below the true distance
    q = path[:, :3]
    assert np.all(known.signed_distance(q) >= obs.signed_distance(q) - 1e-9)
    assert np.array_equal(s.known_masks().indices, np.sort(s.known_cells(0)))
    data = json.loads(json.dumps(s.known_geometry()))
    assert data["dim"] == 3 and data["obstacles"][0]["faces"] == sorted(prev_faces)
    assert [a.tolist() for a in known_parts(data)] == [sorted(prev_faces), []]


def test_S8_3d_occlusion_hides_a_ball_behind_a_wall_and_a_cone_looks_ahead():
    wall = meshmod.box([2, -3, -1.5], [2.4, 3, 2.5])
    ball = meshmod.sphere([3.4, 0, 0.5], 0.6, subdivisions=2)
    obs = MeshObstacles([wall, ball], ["wall", "ball"])
    start = np.array([[0.0, 0.0, 0.5, 0.0]])
    seen = {}
    for occ in (False, True):
        s = MeshSensor(obs, GRID3, [Sigmoid(range=4.0)], threshold=0.5, occlusion=occ, states=start)
        seen[occ] = s.fractions()
    assert seen[False][1] > 0.5 and seen[True][1] == 0.0
    assert seen[True][0] > 0
    cone = SigmoidFOV(range=4.0, steepness=4.0, fov=math.radians(60), angular_steepness=10.0)
    back = MeshSensor(
        obs, GRID3, [cone], threshold=0.5, states=np.array([[0.0, 0.0, 0.5, math.pi]])
    )
    assert np.all(back.fractions() == 0.0)


def test_S8_a_surface_wall_hides_what_is_behind_it_from_either_side():
    """A zero-thickness wall (``solid=False``: no inside, no voxels) blocks every ray through
    it, also one that enters it against its normal (no solid would be entered there)."""
    quad = np.array([[2, -3, -1.5], [2, 3, -1.5], [2, 3, 2.5], [2, -3, 2.5]], float)
    ball = meshmod.sphere([3.4, 0, 0.5], 0.6, subdivisions=2)
    start = np.array([[0.0, 0.0, 0.5, 0.0]])
    for faces in ([[0, 2, 1], [0, 3, 2]], [[0, 1, 2], [0, 2, 3]]):  # normal -x (facing us), +x
        wall = trimesh.Trimesh(quad, faces, process=False)
        obs = MeshObstacles([wall, ball], ["wall", "ball"], solid=[False, True])
        seen = {}
        for occ in (False, True):
            s = MeshSensor(
                obs, GRID3, [Sigmoid(range=4.0)], threshold=0.5, occlusion=occ, states=start
            )
            seen[occ] = s.fractions()
            assert s.known_cells(0).size == 0  # a surface has no voxels
        assert seen[False][1] > 0.5 and seen[True][1] == 0.0
        assert seen[True][0] > 0  # the wall itself is seen, by area


def test_S8_mesh_room_detect_map_runs_and_keeps_r_from_known_surfaces():
    sc = load_map(ROOT / "maps" / "mesh_room_detect.yaml")
    assert sc.sensing.detection and sc.known.tolist() == [False] * 5 + [True]
    sensor = make_sensor(sc, history=True)
    res = Simulation(sc, sensor=sensor).run(steps=40, progress=False)
    m = res.metrics
    assert m["collisions"] == 0 and m["min_obstacle_distance"] >= sc.obstacle_term.r
    assert res.detected.shape == (41, 6) and np.all(np.diff(res.detected, axis=0) >= 0)
    assert m["first_seen_step"][5] == 0 and res.detected[0, 5] == 1.0
    assert any(s is not None and s > 0 for s in m["first_seen_step"][:5])
    known = sensor.known_obstacles()
    assert np.all(known.signed_distance(res.p[-1, :, :3]) >= sc.obstacle_term.r - 1e-9)


def test_make_sensor_warns_when_range_is_below_r():
    sc = _mission(StaticTask(1.0), steps=0)
    sc.obstacle_term = ObstacleTerm(1.5, 2.0, 5.0)
    with pytest.warns(ParameterWarning, match="sense no farther than"):
        make_sensor(sc)


def test_import_of_sensing_is_light():
    import subprocess
    import sys

    code = ("import sys, descswarm_geo.sensing; "
            "print('shapely' in sys.modules, 'trimesh' in sys.modules)")
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split() == ["False", "False"]


# ------------------------------------------------------------ Fig. 6 example
def test_fig6_example_dynamic_coverage_detects_more():
    """examples/fig6_detection.py at full length: every printed check holds."""
    import importlib.util

    path = ROOT / "examples" / "fig6_detection.py"
    spec = importlib.util.spec_from_file_location("examples_fig6_detection", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = module.main()
    assert all(out["checks"].values()), out["checks"]
    eff, dyn = out["effective"], out["dynamic"]
    assert dyn["detected_fraction"] > eff["detected_fraction"] + 0.1
    for run in (eff, dyn):
        assert run["collisions"] == 0 and run["min_obstacle_distance"] >= out["r"]
        assert all(s is not None for s in run["first_seen_step"].values())
