"""Map files: YAML missions (format version 1) and the formats they refer to.

:func:`load_map` reads a map with :func:`descswarm_geo.safeyaml.load`, applies any
overrides, checks it against the spec (:mod:`descswarm_geo.spec`, which owns
every key, its type, default and range), builds the geometry, the swarm, the
task and the parameters, and returns a :class:`~descswarm_geo.scenario.Scenario`.
Every mistake is a :class:`~descswarm_geo.errors.MapError` whose message starts
with the file and the key path, says what was expected and shows what came::

    maps/x.yaml: agents[3].descriptor.sigma: must be > 0, got -1

Paths inside a map are relative to the map file.  Lengths are in the map's
unit; keys ending in ``_deg`` are degrees, everything inside the code is
radians.  ``docs/map-format.md`` documents every key.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from .errors import DescswarmError, GeometryError, MapError, ResourceError
from .overrides import apply_overrides, parse_overrides

__all__ = [
    "apply_overrides",
    "load_map",
    "memory_estimate",
    "parse_overrides",
    "plan_domain",
    "plan_extents",
    "plan_resolution",
]


class _Ctx:
    def __init__(self, file):
        self.file = file
        self.rasters = {}  # obstacle path -> RasterMap
        self.motions = None  # the obstacles' pose laws (geometry.motion), None: all static
        self.entry_motion = {}  # obstacle entry index -> its pose law

    def fail(self, path, msg):
        raise MapError(f"{self.file}: {path}: {msg}" if path else f"{self.file}: {msg}")


# ------------------------------------------------------------------ shapes
def _shape_2d(entry):
    """A shapely polygon for a checked polygon / circle / box entry."""
    from .geometry import planar

    if entry.kind == "polygon":
        return planar.from_coords(np.array(entry.polygon), [np.array(h) for h in entry.holes])
    if entry.kind == "circle":
        return planar.circle(np.array(entry.circle.center), entry.circle.radius)
    if entry.kind == "box":
        return planar.box(np.array(entry.box.min), np.array(entry.box.max))
    raise AssertionError(entry.kind)


def _region_geom(region, dim):
    """A predicate ``inside(points) -> bool array`` and the bbox ``(2, dim)`` of a checked
    region."""
    if dim == 2:
        import shapely

        geom = _shape_2d(region)

        def inside(pts):
            return shapely.intersects_xy(geom, pts[:, 0], pts[:, 1])

        return inside, np.array(geom.bounds).reshape(2, 2)
    if region.kind == "box":
        lo, hi = np.array(region.box.min), np.array(region.box.max)
        return (lambda pts: np.all((pts >= lo) & (pts <= hi), axis=1)), np.stack([lo, hi])
    c, r = np.array(region.sphere.center), region.sphere.radius
    return (lambda pts: np.linalg.norm(pts - c, axis=1) <= r), np.stack([c - r, c + r])


def _raster_extent(ctx, spec):
    """The raster map of the first occupancy / movingai obstacle, if any."""
    for i, entry in enumerate(spec.obstacles):
        if entry.kind in ("occupancy", "movingai"):
            return _read_raster(ctx, f"obstacles[{i}]", entry)
    return None


#: a GeoJSON plan's domain, when ``domain.bounds`` is left out, is its projected extent grown by
#: max(GEOJSON_MARGIN_MIN, GEOJSON_MARGIN_FRACTION * the extent's longer side) on every side
GEOJSON_MARGIN_MIN = 1.0
GEOJSON_MARGIN_FRACTION = 0.05
#: ... and, when ``domain.resolution`` is left out, the cell width is the domain's longer side
#: over GEOJSON_CELLS, rounded down to 1, 2 or 5 times a power of ten
GEOJSON_CELLS = 100


def plan_extents(file, spec) -> list:
    """The GeoJSON plans of a map: ``[(key path, VectorMap), ...]`` in obstacle order.

    ``spec`` is the checked :class:`~descswarm_geo.spec.MapSpec` or a
    ``resolved.yaml`` mapping (``descswarm info`` reads the plans of a loaded
    map from its ``resolved``); each file is read with
    :func:`~descswarm_geo.formats.geojson.read_geojson`, so a plan's
    ``bounds`` is its projected extent and ``projection`` says how it was
    projected.  ``file`` prefixes error messages.
    """
    from .formats.geojson import read_geojson

    entries = spec.get("obstacles") if isinstance(spec, dict) else spec.obstacles
    out = []
    for i, entry in enumerate(entries or []):
        if isinstance(entry, dict):
            source = entry.get("geojson")
        else:
            source = getattr(entry, "geojson", None)
        if source is not None:
            p = Path(source)
            where = f"{file}: obstacles[{i}].geojson ({p})"
            out.append((f"obstacles[{i}]", read_geojson(p, where=where)))
    return out


def plan_domain(lo, hi):
    """The default domain ``(lo, hi)`` of a GeoJSON plan with projected extent ``[lo, hi]``.

    The margin is ``max(1, 5 % of the extent's longer side)`` on every side
    (map units: metres for lon/lat files): the walls on the plan's edge keep
    free cells around them, and a small plan still has room for an agent's
    safety distance.

    Examples
    --------
    >>> lo, hi = plan_domain([0.0, 0.0], [10.0, 4.0])
    >>> lo.tolist(), hi.tolist()
    ([-1.0, -1.0], [11.0, 5.0])
    >>> lo, hi = plan_domain([-29.0, -31.0], [29.0, 31.0])
    >>> lo.tolist(), hi.tolist()
    ([-32.1, -34.1], [32.1, 34.1])
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    margin = max(GEOJSON_MARGIN_MIN, GEOJSON_MARGIN_FRACTION * float(np.max(hi - lo)))
    return lo - margin, hi + margin


def plan_resolution(lo, hi) -> float:
    """The default cell width of a domain ``[lo, hi]`` taken from a GeoJSON plan.

    The longer side over 100, rounded down to 1, 2 or 5 times a power of ten,
    so the grid has 100 to 250 cells along its longer side.

    Examples
    --------
    >>> plan_resolution([-1.0, -1.0], [11.0, 5.0]), plan_resolution([-32.1, -34.1], [32.1, 34.1])
    (0.1, 0.5)
    """
    width = float(np.max(np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)))
    width /= GEOJSON_CELLS
    power = 10.0 ** math.floor(math.log10(width))
    mantissa = max(m for m in (1.0, 2.0, 5.0) if m * power <= width * (1 + 1e-12))
    return float(f"{mantissa * power:.12g}")


def _plan_extent(ctx, spec):
    """The union of the projected extents of the map's GeoJSON plans, or None without one."""
    plans = plan_extents(ctx.file, spec)
    if not plans:
        return None
    bounds = np.array([vm.bounds for _, vm in plans])
    return bounds[:, 0].min(axis=0), bounds[:, 1].max(axis=0)


def _read_raster(ctx, path, entry):
    """The raster of an obstacle entry, read once per load (the domain may need it first)."""
    from .formats.movingai import read_movingai
    from .formats.ros import read_ros_map

    if path in ctx.rasters:
        return ctx.rasters[path]
    if entry.kind == "occupancy":
        raster = read_ros_map(
            entry.occupancy, where=f"{ctx.file}: {path}.occupancy ({entry.occupancy})"
        )
    else:
        raster = read_movingai(
            entry.movingai,
            cell_size=entry.cell_size,
            where=f"{ctx.file}: {path}.movingai ({entry.movingai})",
        )
    ctx.rasters[path] = raster
    return raster


def _feature_filter(ctx, path, entry, properties):
    """Which GeoJSON features to keep: ``select`` / ``exclude`` map a property to allowed values."""
    keep = [True] * len(properties)
    for rule, want in ((entry.select, True), (entry.exclude, False)):
        for prop, values in (rule or {}).items():
            if not isinstance(values, list):
                values = [values]
            for j, props in enumerate(properties):
                if (props.get(prop) in values) != want:
                    keep[j] = False
    if not any(keep):
        ctx.fail(path, "the select / exclude rules leave no feature")
    return keep


def _obstacles(ctx, spec, dim, rasters=None):
    """Build the true obstacle set; returns (ObstacleSet, known flag or None per obstacle).

    The raster maps read on the way are appended to ``rasters`` (if given).
    """
    geoms, names, entry_of, known, solid, motion = [], [], [], [], [], []
    for i, entry in enumerate(spec.obstacles):
        path = f"obstacles[{i}]"
        kind, name = entry.kind, entry.name
        if dim == 2:
            if kind in ("polygon", "circle", "box"):
                new = [(_shape_2d(entry), name or f"obstacle_{i}")]
            elif kind == "geojson":
                from .formats.geojson import read_geojson

                p = Path(entry.geojson)
                vm = read_geojson(p, where=f"{ctx.file}: {path}.geojson ({p})")
                keep = _feature_filter(ctx, path, entry, vm.properties)
                new = [
                    (g, f"{name or p.stem}/{n}")
                    for g, n, k in zip(vm.polygons, vm.names, keep)
                    if k
                ]
            else:
                rm = _read_raster(ctx, path, entry)
                if rasters is not None:
                    rasters.append(rm)
                new = [(g, f"{name or kind}_{j}") for j, g in enumerate(rm.polygons)]
        else:
            from .geometry import mesh as meshmod

            if kind == "box":
                new = [
                    (
                        meshmod.box(np.array(entry.box.min), np.array(entry.box.max)),
                        name or f"obstacle_{i}",
                    )
                ]
            elif kind == "sphere":
                new = [
                    (
                        meshmod.sphere(np.array(entry.sphere.center), entry.sphere.radius),
                        name or f"obstacle_{i}",
                    )
                ]
            else:
                p = Path(entry.mesh)
                try:
                    mesh = meshmod.load_mesh(
                        p, scale=entry.scale, translate=np.array(entry.translate)
                    )
                except GeometryError as exc:
                    ctx.fail(f"{path}.mesh", str(exc))
                new = [(mesh, name or p.stem)]
        for g, n in new:
            geoms.append(g)
            names.append(n)
            entry_of.append(i)
            known.append(entry.known)
            solid.append(getattr(entry, "solid", True))
            motion.append(getattr(entry, "motion", None))
    if dim == 2:
        _check_geometry(ctx, geoms)
    try:
        if dim == 2:
            from .geometry.planar import PolygonObstacles

            obs = PolygonObstacles(geoms, names)
        else:
            from .geometry.mesh import MeshObstacles

            obs = MeshObstacles(geoms, names, solid=solid)
    except GeometryError as exc:
        msg = str(exc)
        where = "obstacles"
        # "obstacle 3 ('name')" (planar) or "obstacle 'name' (index 3)" (mesh)
        found = re.match(r"obstacle (?:(\d+) \(|.*? \(index (\d+)\))", msg)
        index = int(found.group(1) or found.group(2)) if found else len(entry_of)
        if index < len(entry_of):
            where = f"obstacles[{entry_of[index]}]"
        ctx.fail(where, msg)
    ctx.motions = _motions(spec, geoms, motion, dim)
    if ctx.motions is not None:
        ctx.entry_motion = {i: law for i, law in zip(entry_of, ctx.motions) if law is not None}
    return obs, known


def _at_start(obstacles, motions):
    """The obstacles at their poses at t = 0 (where the agents must start clear of them)."""
    from .geometry.moving import MovingObstacles

    return MovingObstacles(obstacles, motions, t=0.0)


def _motions(spec, geoms, motion, dim):
    """The pose law of each obstacle (None for a static one), or None when nothing moves.

    The reference point is the entry's ``reference``, else the centroid of the
    geometry as the map gives it (the volume centroid of a solid mesh).
    """
    from .spec.motion import build_motion

    if all(mo is None for mo in motion):
        return None
    laws = []
    for g, mo in zip(geoms, motion):
        if mo is None:
            laws.append(None)
            continue
        if dim == 2:
            ref = np.asarray(g.centroid.coords[0], dtype=float)
        else:
            ref = np.asarray(g.center_mass if g.is_watertight else g.centroid, dtype=float)
        laws.append(build_motion(mo, ref, dim))
    return tuple(laws)


def _check_geometry(ctx, polygons):
    """The caps of :mod:`.budget` on the polygons all obstacle entries give together."""
    import shapely

    from .budget import MAX_OBSTACLE_POLYGONS, MAX_OBSTACLE_VERTICES

    n = len(polygons)
    vertices = int(shapely.get_num_coordinates(np.array(polygons, dtype=object)).sum()) if n else 0
    if n > MAX_OBSTACLE_POLYGONS or vertices > MAX_OBSTACLE_VERTICES:
        ctx.fail(
            "obstacles",
            f"{n:,} polygons with {vertices:,} vertices, more than the "
            f"{MAX_OBSTACLE_POLYGONS:,} polygons and {MAX_OBSTACLE_VERTICES:,} vertices a map "
            "may have; merge or simplify the obstacles",
        )


# -------------------------------------------------------------------- agents
def _agents(ctx, spec, grid, obstacles, obstacle_r, collision_r, area=None):
    """Descriptors, initial states ``(N, dim + 1)`` and kinematic models of the checked agents,
    random groups drawn.

    With a coverage ``area``, random agents are drawn inside it and a fixed one outside is an
    error.
    """
    from .spec import RandomGroup
    from .spec.model import build_kinematics

    dim = grid.dim
    descs, blocks, origin, models = [], [], [], []  # blocks: (k, dim + 1) state rows per entry
    for i, entry in enumerate(spec.agents):
        path = f"agents[{i}]"
        desc = entry.descriptor.build()
        model = build_kinematics(entry.kinematics)
        if isinstance(entry, RandomGroup):
            rnd = entry.random
            ss = np.random.SeedSequence([rnd.seed] if spec.seed is None else [rnd.seed, spec.seed])
            rng = np.random.default_rng(ss)
            inside, bbox = _region_geom(rnd.region, dim)
            if area is not None:
                inside = _within_area(inside, area)
            others = np.concatenate([b[:, :dim] for b in blocks]) if blocks else None
            pos = _place(ctx, f"{path}.random", rng, rnd.count, inside, bbox, grid, obstacles,
                         obstacle_r, collision_r, others)
            if entry.heading_deg is not None:
                heading = np.full(rnd.count, math.radians(entry.heading_deg))
            else:  # one draw per agent, in order (the same stream as scalar draws)
                heading = rng.uniform(-math.pi, math.pi, size=rnd.count)
            blocks.append(np.column_stack([pos, heading]))
            descs.extend([desc] * rnd.count)
            origin.extend([path] * rnd.count)
            models.extend([model] * rnd.count)
        else:
            pos = np.array(entry.position)
            if not (np.all(pos >= grid.lo) and np.all(pos <= grid.hi)):
                ctx.fail(
                    f"{path}.position",
                    f"outside the domain {grid.bounds.tolist()}, got {pos.tolist()}",
                )
            if area is not None and not area.contains(pos[None])[0]:
                ctx.fail(
                    f"{path}.position",
                    f"outside the coverage area ({area.what}; domain.area: all takes the whole "
                    f"domain), got {pos.tolist()}",
                )
            descs.append(desc)
            blocks.append(np.concatenate([pos, [math.radians(entry.heading_deg)]])[None, :])
            origin.append(path)
            models.append(model)
    states = np.concatenate(blocks)
    pos = states[:, :dim]
    if obstacles is not None and len(obstacles):
        sd = obstacles.signed_distance(pos)
        for j in np.flatnonzero(sd < obstacle_r):
            what = "inside" if sd[j] <= 0 else f"within r = {obstacle_r:g} of"
            ctx.fail(origin[j], f"agent {j} starts {what} an obstacle (distance {sd[j]:.4g})")
    if collision_r > 0 and len(states) > 1:
        from scipy.spatial import cKDTree

        pairs = cKDTree(pos).query_pairs(collision_r, output_type="ndarray")
        for a, b in pairs:
            dist = float(np.linalg.norm(pos[a] - pos[b]))
            if dist < collision_r:
                ctx.fail(
                    origin[b],
                    f"agents {a} and {b} start {dist:.4g} apart, within the collision "
                    f"term's r = {collision_r:g}",
                )
    return descs, states, models


def _within_area(inside, area):
    """The region predicate ``inside`` restricted to the coverage ``area``."""

    def within(pts):
        return inside(pts) & area.contains(pts)

    return within


def _place(ctx, path, rng, count, inside, bbox, grid, obstacles, obstacle_r, collision_r, others):
    """``(count, dim)`` positions of a random group (:func:`descswarm_geo.placement.place_random`).

    Candidates lie in the region and the domain, 1.05 r clear of the obstacles and, with a
    collision term, 1.05 r apart from each other and from the agents placed before.
    """
    from .placement import PlacementError, capacity, place_random

    lo = np.maximum(bbox[0], grid.lo)
    hi = np.minimum(bbox[1], grid.hi)
    if not np.all(hi > lo):
        ctx.fail(path, "the region lies outside the domain")
    sep = collision_r * 1.05
    room = capacity(hi - lo, sep)
    if count > room:
        ctx.fail(
            path,
            f"{count:,} agents {sep:g} apart (1.05 times the collision term's r) do not fit in "
            f"the region's box of {' x '.join(f'{e:g}' for e in hi - lo)}, which holds at most "
            f"about {int(room):,}; enlarge the region or lower the count",
        )
    clear = max(obstacle_r, 0.0) * 1.05
    has_obstacles = obstacles is not None and len(obstacles)

    def accept(cand):
        keep = np.asarray(inside(cand), dtype=bool)
        if has_obstacles and keep.any():
            idx = np.flatnonzero(keep)
            keep[idx] = obstacles.signed_distance(cand[idx]) >= clear
        return keep

    try:
        return place_random(rng, count, lo, hi, accept=accept, separation=sep, others=others)
    except PlacementError as exc:
        ctx.fail(
            path,
            f"could place only {exc.placed} of {count} agents outside obstacles and "
            f"apart from each other; enlarge the region or lower the count",
        )


# ----------------------------------------------------------------- the rest
def _area(ctx, spec, grid, rasters):
    """The :class:`~descswarm_geo.area.CoverageArea` of ``domain.area``, None for ``all``."""
    from .area import CoverageArea, RasterLayer

    area = spec.domain.area
    if area == "all":
        return None
    if area == "free":
        layers = tuple(
            RasterLayer(~rm.unknown, float(rm.resolution), tuple(rm.origin)) for rm in rasters
        )
        out = CoverageArea(grid.dim, rasters=layers, what="the known cells of the map")
    elif grid.dim == 2:
        import shapely

        shape = shapely.union_all([_shape_2d(r) for r in area])
        out = CoverageArea(2, shape=shape, what="the regions of domain.area")
    else:
        boxes = [[r.box.min, r.box.max] for r in area if r.kind == "box"]
        balls = [[*r.sphere.center, r.sphere.radius] for r in area if r.kind == "sphere"]
        out = CoverageArea(
            3,
            boxes=np.array(boxes, float).reshape(-1, 2, 3),
            balls=np.array(balls, float).reshape(-1, 4),
            what="the regions of domain.area",
        )
    if not out.mask(grid).any():
        ctx.fail("domain.area", f"no cell centre of the grid lies in {out.what}")
    return out


def _demand(demand, grid):
    """The demand of a checked task: a number, or the field ``(G,)`` of its regions summed."""
    if not isinstance(demand, list):
        return demand
    field = np.zeros(grid.size)
    centres = grid.centres()
    for region in demand:
        inside, _ = _region_geom(region, grid.dim)
        field[inside(centres)] += region.value
    return field


def memory_estimate(grid, n_agents, steps, n_state) -> int:
    """Bytes a mission needs: the grid's fields plus the recorded arrays (:mod:`.budget`)."""
    from .budget import grid_bytes, record_bytes

    return grid_bytes(grid.size) + record_bytes(n_agents, n_state, steps)


def available_memory() -> int:
    """Bytes this process may still allocate (:func:`descswarm_geo.budget.available_memory`)."""
    from .budget import available_memory

    return available_memory()


def read_raw(path) -> dict:
    """The map file's YAML as a dict, or a MapError naming the file (and line, for bad YAML)."""
    import yaml

    from .safeyaml import load
    from .spec import show

    file = str(path)
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise MapError(f"{file}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(f"{file}: cannot read the file ({exc})") from None
    try:
        raw = load(text, where=file)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise MapError(f"{file}: not valid YAML: {where}{getattr(exc, 'problem', exc)}") from None
    if not isinstance(raw, dict):
        raise MapError(f"{file}: expected a mapping at the top level, got {show(raw)}")
    return raw


def _check_sizes(file, spec, grid, settings, *, records, n_detected=0):
    """Refuse, before anything is allocated, a mission that cannot fit (:mod:`.budget`).

    The grid's fields and the random placement are always checked (they are allocated while
    loading); the recorded arrays only with ``records`` (``check_memory``).
    """
    from . import budget
    from .spec import RandomGroup

    cells = grid.size
    n_random = sum(e.random.count for e in spec.agents if isinstance(e, RandomGroup))
    n_agents = n_random + sum(not isinstance(e, RandomGroup) for e in spec.agents)
    parts = {
        f"grid fields of {' x '.join(map(str, grid.shape))} = {cells:,} cells":
            budget.grid_bytes(cells),
        f"random placement of {n_random:,} agents": budget.placement_bytes(n_random, grid.dim),
    }
    if records:
        parts[f"recorded arrays of {n_agents:,} agents x {settings.steps + 1:,} states"] = (
            budget.record_bytes(n_agents, grid.dim + 1, settings.steps, n_detected)
        )
    budget.check(
        file, parts,
        advice="coarsen domain.resolution, lower random.count or shorten the run",
    )
    return n_agents


def load_map(path, overrides=None, *, seed=None, check_memory=True):
    """Read a map file and build its :class:`~descswarm_geo.scenario.Scenario`.

    Parameters
    ----------
    path : str or Path
        The YAML map.
    overrides : dict or list of str, optional
        Key-path overrides applied before checking, ``{"controller.beta": 2}``
        or ``["controller.beta=2"]`` (values parsed as YAML).
    seed : int, optional
        The map's ``seed`` (overrides the file's): re-draws every ``random``
        agent placement, combined with each group's own seed.
    check_memory : bool
        Also refuse a mission whose recorded arrays (agents x steps) would not
        fit in the available memory.  What loading itself allocates (the
        grid's fields, the random placement, the geometry of a raster) is
        always checked first (:class:`~descswarm_geo.errors.ResourceError`,
        :mod:`descswarm_geo.budget`).

    Returns
    -------
    Scenario
        Its ``resolved`` is the checked map with every default filled in,
        data paths absolute and the domain explicit: loaded again (from any
        directory) it gives the same scenario.

    Raises
    ------
    MapError
        Anything wrong with the file, with the file and key path first; also
        obstacle geometry above the caps of :mod:`descswarm_geo.budget`.
    ResourceError
        A mission that cannot fit in the available memory, with the estimate.
    """
    from .grid import Grid
    from .scenario import Scenario, Sensing
    from .spec import validate

    path = Path(path)
    file = str(path)
    ctx = _Ctx(file)
    raw = read_raw(path)
    if overrides:
        raw = apply_overrides(raw, overrides, file=file)
    if seed is not None:
        raw = apply_overrides(raw, {"seed": seed}, file=file)
    spec = validate(raw, file=file, base=path.parent)

    try:
        # ------------------------------------------------------------ domain
        dom = spec.domain
        raster = _raster_extent(ctx, spec) if dom.bounds is None or dom.resolution is None else None
        if dom.bounds is not None:
            lo, hi = np.array(dom.bounds[0]), np.array(dom.bounds[1])
        elif raster is not None:
            lo, hi = np.asarray(raster.bounds[0], float), np.asarray(raster.bounds[1], float)
        else:  # no raster: the GeoJSON plans' projected extent plus a margin
            lo, hi = plan_domain(*_plan_extent(ctx, spec))
        if dom.resolution is not None:
            res = dom.resolution
        else:
            res = float(raster.resolution) if raster is not None else plan_resolution(lo, hi)
        grid = Grid(lo, hi, res)
        dim = grid.dim
        settings = spec.simulation.build()
        # refuse what cannot fit (grid fields, placement, records) before anything allocates it
        n_agents = _check_sizes(file, spec, grid, settings, records=check_memory)

        # -------------------------------------------------------- controller
        con = spec.controller
        obstacle_term = None if con.obstacle is None else con.obstacle.build()
        collision_term = None if con.collision is None else con.collision.build()

        # ------------------------------------------------ obstacles, sensing
        rasters = []
        obstacles, known_flags = _obstacles(ctx, spec, dim, rasters)
        area = _area(ctx, spec, grid, rasters)
        sen = spec.sensing
        sensing = Sensing(sen.detection, sen.threshold, sen.occlusion)
        known = np.array([(not sen.detection) if k is None else k for k in known_flags], dtype=bool)

        # ---------------------------------------------- task, simulation, agents
        if check_memory and sensing.detection and len(obstacles):
            # the detected fractions (T, K) are known now that the obstacles are
            _check_sizes(file, spec, grid, settings, records=True, n_detected=len(obstacles))
        from .budget import check_work

        check_work(file, n_agents, grid.size)
        task = spec.task.build(_demand(spec.task.demand, grid))
        descs, states, models = _agents(
            ctx,
            spec,
            grid,
            obstacles if ctx.motions is None else _at_start(obstacles, ctx.motions),
            obstacle_term.r if obstacle_term is not None else 0.0,
            collision_term.r if collision_term is not None else 0.0,
            area,
        )
        return Scenario(
            grid=grid,
            obstacles=obstacles,
            descriptors=descs,
            initial_states=states,
            task=task,
            beta=con.beta,
            weight=con.weight.build(),
            obstacle_term=obstacle_term,
            collision_term=collision_term,
            importance=dom.importance,
            sensing=sensing,
            known=known,
            simulation=settings,
            name=spec.name,
            source=str(path),
            resolved=_resolved(spec, lo, hi, res, ctx.entry_motion),
            area=area,
            motion=ctx.motions,
            kinematics=None if all(m.kind == "single_integrator" for m in models) else models,
        )
    except (MapError, ResourceError):
        raise
    except DescswarmError as exc:  # a rule checked below the loader: say which file
        raise MapError(f"{file}: {exc}") from None


def _resolved(spec, lo, hi, resolution, motions=None) -> dict:
    """What ``resolved.yaml`` records: the checked map, with the derived values made explicit.

    The domain taken from a raster is written out, the collision gain
    alpha = omega * beta (eq. 21) when the map leaves it null, and the
    reference point of each moving obstacle (``motions``: entry index -> law).
    """
    out = spec.model_dump()
    out["domain"].update(bounds=[lo.tolist(), hi.tolist()], resolution=float(resolution))
    col = out["controller"]["collision"]
    if col is not None and col["alpha"] is None:
        col["alpha"] = col["omega"] * out["controller"]["beta"]
    for i, law in (motions or {}).items():  # the reference points used
        out["obstacles"][i]["motion"]["reference"] = law.reference.tolist()
    return out
