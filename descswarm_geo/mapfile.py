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
import os
import re
from pathlib import Path

import numpy as np

from .errors import DescswarmError, GeometryError, MapError, ResourceError
from .overrides import apply_overrides, parse_overrides

__all__ = ["apply_overrides", "load_map", "memory_estimate", "parse_overrides"]


class _Ctx:
    def __init__(self, file):
        self.file = file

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
    """A predicate ``inside(points) -> bool array`` and the bbox ``(2, dim)`` of a checked region."""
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


def _read_raster(ctx, path, entry):
    from .formats.movingai import read_movingai
    from .formats.ros import read_ros_map

    if entry.kind == "occupancy":
        return read_ros_map(
            entry.occupancy, where=f"{ctx.file}: {path}.occupancy ({entry.occupancy})"
        )
    return read_movingai(
        entry.movingai,
        cell_size=entry.cell_size,
        where=f"{ctx.file}: {path}.movingai ({entry.movingai})",
    )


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


def _obstacles(ctx, spec, dim):
    """Build the true obstacle set; returns (ObstacleSet, known flag or None per obstacle)."""
    geoms, names, entry_of, known = [], [], [], []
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
    try:
        if dim == 2:
            from .geometry.planar import PolygonObstacles

            obs = PolygonObstacles(geoms, names)
        else:
            from .geometry.mesh import MeshObstacles

            obs = MeshObstacles(geoms, names)
    except GeometryError as exc:
        msg = str(exc)
        where = "obstacles"
        found = re.match(r"obstacle (\d+) \(", msg)
        if found and int(found.group(1)) < len(entry_of):
            where = f"obstacles[{entry_of[int(found.group(1))]}]"
        ctx.fail(where, msg)
    return obs, known


# -------------------------------------------------------------------- agents
def _agents(ctx, spec, grid, obstacles, obstacle_r, collision_r):
    """Descriptors, initial states ``(N, dim + 1)`` and kinematic models of the checked agents,
    random groups drawn."""
    from .spec import RandomGroup
    from .spec.model import build_kinematics

    dim = grid.dim
    descs, states, origin, models = [], [], [], []
    for i, entry in enumerate(spec.agents):
        path = f"agents[{i}]"
        desc = entry.descriptor.build()
        model = build_kinematics(entry.kinematics)
        if isinstance(entry, RandomGroup):
            rnd = entry.random
            ss = np.random.SeedSequence([rnd.seed] if spec.seed is None else [rnd.seed, spec.seed])
            rng = np.random.default_rng(ss)
            inside, bbox = _region_geom(rnd.region, dim)
            placed = _place(
                ctx,
                f"{path}.random",
                rng,
                rnd.count,
                inside,
                bbox,
                grid,
                obstacles,
                obstacle_r,
                collision_r,
                np.array([s[:dim] for s in states]).reshape(-1, dim),
            )
            for pos in placed:
                h = (
                    math.radians(entry.heading_deg)
                    if entry.heading_deg is not None
                    else float(rng.uniform(-math.pi, math.pi))
                )
                descs.append(desc)
                states.append(np.concatenate([pos, [h]]))
                origin.append(path)
                models.append(model)
        else:
            pos = np.array(entry.position)
            if not (np.all(pos >= grid.lo) and np.all(pos <= grid.hi)):
                ctx.fail(
                    f"{path}.position",
                    f"outside the domain {grid.bounds.tolist()}, got {pos.tolist()}",
                )
            descs.append(desc)
            states.append(np.concatenate([pos, [math.radians(entry.heading_deg)]]))
            origin.append(path)
            models.append(model)
    states = np.array(states)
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


def _place(ctx, path, rng, count, inside, bbox, grid, obstacles, obstacle_r, collision_r, others):
    lo = np.maximum(bbox[0], grid.lo)
    hi = np.minimum(bbox[1], grid.hi)
    if not np.all(hi > lo):
        ctx.fail(path, "the region lies outside the domain")
    placed = []
    tries = 0
    while len(placed) < count:
        tries += 1
        if tries > 200:
            ctx.fail(
                path,
                f"could place only {len(placed)} of {count} agents outside obstacles and "
                f"apart from each other; enlarge the region or lower the count",
            )
        cand = rng.uniform(lo, hi, size=(max(64, 4 * count), lo.shape[0]))
        cand = cand[inside(cand)]
        if obstacles is not None and len(obstacles) and cand.shape[0]:
            cand = cand[obstacles.signed_distance(cand) >= max(obstacle_r, 0.0) * 1.05]
        for c in cand:
            if len(placed) >= count:
                break
            sep = collision_r * 1.05
            if sep > 0:
                if others.shape[0] and np.min(np.linalg.norm(others - c, axis=1)) < sep:
                    continue
                if placed and np.min(np.linalg.norm(np.array(placed) - c, axis=1)) < sep:
                    continue
            placed.append(c)
    return placed


# ----------------------------------------------------------------- the rest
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
    """Bytes a mission needs: about 16 float fields per cell plus the records."""
    fields = 16 * 8 * grid.size
    records = (5 * n_agents * n_state + 3) * 8 * (steps + 1)
    return int(fields + records)


def available_memory() -> int:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 1 << 62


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


def _check_memory(file, grid, need, what=""):
    have = available_memory()
    if need > have:
        raise ResourceError(
            f"{file}: domain: the grid of {' x '.join(map(str, grid.shape))} cells{what} needs about "
            f"{need / 2**30:.1f} GiB, more than the {have / 2**30:.1f} GiB available; coarsen "
            "domain.resolution or shorten the run"
        )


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
        Refuse a mission whose fields and records would not fit in the
        available memory.  A grid whose fields alone cannot fit is always
        refused (:class:`~descswarm_geo.errors.ResourceError`).

    Returns
    -------
    Scenario
        Its ``resolved`` is the checked map with every default filled in,
        data paths absolute and the domain explicit: loaded again (from any
        directory) it gives the same scenario.

    Raises
    ------
    MapError
        Anything wrong with the file, with the file and key path first.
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
        else:
            lo, hi = np.asarray(raster.bounds[0], float), np.asarray(raster.bounds[1], float)
        res = dom.resolution if dom.resolution is not None else float(raster.resolution)
        grid = Grid(lo, hi, res)
        dim = grid.dim
        # refuse a grid whose dense fields cannot fit before anything allocates them
        _check_memory(file, grid, memory_estimate(grid, 0, 0, dim + 1))

        # -------------------------------------------------------- controller
        con = spec.controller
        obstacle_term = None if con.obstacle is None else con.obstacle.build()
        collision_term = None if con.collision is None else con.collision.build()

        # ------------------------------------------------ obstacles, sensing
        obstacles, known_flags = _obstacles(ctx, spec, dim)
        sen = spec.sensing
        sensing = Sensing(sen.detection, sen.threshold, sen.occlusion)
        known = np.array([(not sen.detection) if k is None else k for k in known_flags], dtype=bool)

        # ---------------------------------------------- task, simulation, agents
        task = spec.task.build(_demand(spec.task.demand, grid))
        settings = spec.simulation.build()
        descs, states, models = _agents(
            ctx,
            spec,
            grid,
            obstacles,
            obstacle_term.r if obstacle_term is not None else 0.0,
            collision_term.r if collision_term is not None else 0.0,
        )
        if check_memory:
            _check_memory(
                file,
                grid,
                memory_estimate(grid, len(descs), settings.steps, dim + 1),
                f" with {len(descs)} agents over {settings.steps} steps",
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
            resolved=_resolved(spec, lo, hi, res),
            kinematics=None if all(m.kind == "single_integrator" for m in models) else models,
        )
    except (MapError, ResourceError):
        raise
    except DescswarmError as exc:  # a rule checked below the loader: say which file
        raise MapError(f"{file}: {exc}") from None


def _resolved(spec, lo, hi, resolution) -> dict:
    """What ``resolved.yaml`` records: the checked map, with the derived values made explicit.

    The domain taken from a raster is written out, and the collision gain
    alpha = omega * beta (eq. 21) when the map leaves it null.
    """
    out = spec.model_dump()
    out["domain"].update(bounds=[lo.tolist(), hi.tolist()], resolution=float(resolution))
    col = out["controller"]["collision"]
    if col is not None and col["alpha"] is None:
        col["alpha"] = col["omega"] * out["controller"]["beta"]
    return out
