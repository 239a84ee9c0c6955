"""Map files: YAML missions (format version 1) and the formats they refer to.

:func:`load_map` reads a map with :func:`yaml.safe_load`, checks every key,
builds the geometry, the swarm, the task and the parameters, and returns a
:class:`~descswarm_geo.scenario.Scenario`.  Every mistake is a
:class:`~descswarm_geo.errors.MapError` whose message starts with the file and
the key path, says what was expected and shows what came::

    maps/x.yaml: agents[3].descriptor.sigma: must be > 0, got -1

Paths inside a map are relative to the map file.  Lengths are in the map's
unit; keys ending in ``_deg`` are degrees, everything inside the code is
radians.  ``docs/map-format.md`` documents every key; :func:`json_schema`
gives the same rules as a JSON Schema.
"""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path

import numpy as np

from .errors import ConfigError, DescswarmError, GeometryError, MapError, ResourceError

__all__ = ["apply_overrides", "load_map", "memory_estimate", "parse_overrides"]

_REQUIRED = object()


class _Ctx:
    def __init__(self, file, base):
        self.file = file
        self.base = Path(base)

    def fail(self, path, msg):
        raise MapError(f"{self.file}: {path}: {msg}" if path else f"{self.file}: {msg}")

    def resolve(self, path, value):
        if not isinstance(value, str) or not value:
            self.fail(path, f"expected a file path, got {_show(value)}")
        p = Path(value)
        if not p.is_absolute():
            p = self.base / p
        if not p.exists():
            self.fail(path, f"file not found: {p}")
        if not p.is_file():
            self.fail(path, f"not a file: {p}")
        return p


def _show(v):
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if v is None:
        return "nothing (null)"
    return repr(v)


def _keys(ctx, path, value, *, required=(), optional=()):
    if not isinstance(value, dict):
        ctx.fail(path, f"expected a mapping, got {_show(value)}")
    allowed = set(required) | set(optional)
    for k in value:
        if k not in allowed:
            near = sorted(allowed)
            ctx.fail(_join(path, str(k)), f"unknown key; expected one of {near}")
    for k in required:
        if k not in value:
            ctx.fail(_join(path, k), "missing required key")
    return value


def _join(path, key):
    return f"{path}.{key}" if path else key


def _num(ctx, path, v, *, positive=False, nonneg=False, integer=False, lo=None, hi=None):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        ctx.fail(path, f"expected a number, got {_show(v)}")
    x = float(v)
    if not math.isfinite(x):
        ctx.fail(path, f"must be finite, got {v}")
    if integer and x != int(x):
        ctx.fail(path, f"must be an integer, got {v}")
    if positive and not x > 0:
        ctx.fail(path, f"must be > 0, got {v}")
    if nonneg and not x >= 0:
        ctx.fail(path, f"must be >= 0, got {v}")
    if lo is not None and x < lo:
        ctx.fail(path, f"must be >= {lo}, got {v}")
    if hi is not None and x > hi:
        ctx.fail(path, f"must be <= {hi}, got {v}")
    return int(x) if integer else x


def _bool(ctx, path, v):
    if not isinstance(v, bool):
        ctx.fail(path, f"expected true or false, got {_show(v)}")
    return v


def _point(ctx, path, v, dim=None):
    if not isinstance(v, (list, tuple)) or len(v) not in (2, 3):
        ctx.fail(path, f"expected a point [x, y] or [x, y, z], got {_show(v)}")
    p = np.array([_num(ctx, f"{path}[{i}]", c) for i, c in enumerate(v)])
    if dim is not None and p.shape[0] != dim:
        ctx.fail(path, f"expected {dim} coordinates (the domain is {dim}-D), got {len(v)}")
    return p


def _ring(ctx, path, v):
    if not isinstance(v, (list, tuple)):
        ctx.fail(path, f"expected a list of [x, y] points, got {_show(v)}")
    pts = [_point(ctx, f"{path}[{i}]", p, 2) for i, p in enumerate(v)]
    distinct = {tuple(p) for p in pts}
    if len(distinct) < 3:
        ctx.fail(path, f"ring needs at least 3 distinct points, got {len(distinct)}")
    return np.array(pts)


# ------------------------------------------------------------------ shapes
def _shape_2d(ctx, path, entry, kind):
    """A shapely polygon for a polygon / circle / box entry."""
    from .geometry import planar

    if kind == "polygon":
        ext = _ring(ctx, _join(path, "polygon"), entry["polygon"])
        holes = entry.get("holes", [])
        if not isinstance(holes, list):
            ctx.fail(_join(path, "holes"), f"expected a list of rings, got {_show(holes)}")
        hs = [_ring(ctx, f"{_join(path, 'holes')}[{i}]", h) for i, h in enumerate(holes)]
        return planar.from_coords(ext, hs)
    if kind == "circle":
        c = entry["circle"]
        _keys(ctx, _join(path, "circle"), c, required=("center", "radius"))
        center = _point(ctx, _join(path, "circle.center"), c["center"], 2)
        radius = _num(ctx, _join(path, "circle.radius"), c["radius"], positive=True)
        return planar.circle(center, radius)
    if kind == "box":
        lo, hi = _box(ctx, path, entry, 2)
        return planar.box(lo, hi)
    raise AssertionError(kind)


def _box(ctx, path, entry, dim):
    b = entry["box"]
    _keys(ctx, _join(path, "box"), b, required=("min", "max"))
    lo = _point(ctx, _join(path, "box.min"), b["min"], dim)
    hi = _point(ctx, _join(path, "box.max"), b["max"], dim)
    if not np.all(hi > lo):
        ctx.fail(_join(path, "box"), f"need min < max on every axis, got min {lo.tolist()}, max {hi.tolist()}")
    return lo, hi


def _sphere(ctx, path, entry):
    s = entry["sphere"]
    _keys(ctx, _join(path, "sphere"), s, required=("center", "radius"))
    center = _point(ctx, _join(path, "sphere.center"), s["center"], 3)
    radius = _num(ctx, _join(path, "sphere.radius"), s["radius"], positive=True)
    return center, radius


_OBSTACLE_KINDS_2D = ("polygon", "circle", "box", "geojson", "occupancy", "movingai")
_OBSTACLE_KINDS_3D = ("box", "sphere", "mesh")
_OBSTACLE_KINDS = ("polygon", "circle", "box", "sphere", "geojson", "occupancy", "movingai", "mesh")
_OBSTACLE_EXTRA = {
    "polygon": ("holes",),
    "movingai": ("cell_size",),
    "geojson": ("select", "exclude"),
    "mesh": ("scale", "translate"),
}


def _entry_kind(ctx, path, entry, kinds):
    if not isinstance(entry, dict):
        ctx.fail(path, f"expected a mapping with one of {list(kinds)}, got {_show(entry)}")
    found = [k for k in kinds if k in entry]
    if len(found) != 1:
        ctx.fail(path, f"expected exactly one of {list(kinds)}, got {found or sorted(entry)}")
    return found[0]


def _raster_extent(ctx, raw):
    """Extent and resolution of the first occupancy / movingai obstacle, if any."""
    for i, entry in enumerate(raw.get("obstacles") or []):
        if isinstance(entry, dict) and ("occupancy" in entry or "movingai" in entry):
            rm = _read_raster(ctx, f"obstacles[{i}]", entry)
            return rm
    return None


def _read_raster(ctx, path, entry):
    from .formats.movingai import read_movingai
    from .formats.ros import read_ros_map

    if "occupancy" in entry:
        p = ctx.resolve(_join(path, "occupancy"), entry["occupancy"])
        return read_ros_map(p, where=f"{ctx.file}: {_join(path, 'occupancy')} ({p})")
    p = ctx.resolve(_join(path, "movingai"), entry["movingai"])
    cell = _num(ctx, _join(path, "cell_size"), entry.get("cell_size", 1.0), positive=True)
    return read_movingai(p, cell_size=cell, where=f"{ctx.file}: {_join(path, 'movingai')} ({p})")


def _feature_filter(ctx, path, entry, properties):
    """Which GeoJSON features to keep: ``select`` / ``exclude`` map a property to allowed values."""
    keep = [True] * len(properties)
    for key, want in (("select", True), ("exclude", False)):
        rule = entry.get(key)
        if rule is None:
            continue
        if not isinstance(rule, dict) or not rule:
            ctx.fail(_join(path, key), f"expected a mapping property: [values...], got {_show(rule)}")
        for prop, values in rule.items():
            if not isinstance(values, list):
                values = [values]
            for j, props in enumerate(properties):
                hit = props.get(prop) in values
                if hit != want:
                    keep[j] = False
    if not any(keep):
        ctx.fail(path, "the select / exclude rules leave no feature")
    return keep


def _obstacles(ctx, raw_list, dim, resolved):
    """Build the true obstacle set; returns (ObstacleSet, known flags or None per obstacle)."""
    if raw_list is None:
        raw_list = []
    if not isinstance(raw_list, list):
        ctx.fail("obstacles", f"expected a list, got {_show(raw_list)}")
    geoms, names, entry_of, known = [], [], [], []
    out_entries = []
    for i, entry in enumerate(raw_list):
        path = f"obstacles[{i}]"
        kind = _entry_kind(ctx, path, entry, _OBSTACLE_KINDS)
        allowed = _OBSTACLE_KINDS_2D if dim == 2 else _OBSTACLE_KINDS_3D
        if kind not in allowed:
            ctx.fail(_join(path, kind), f"a {kind} obstacle needs a {'3' if dim == 2 else '2'}-D domain; "
                     f"in {dim}-D use one of {list(allowed)}")
        _keys(ctx, path, entry, required=(kind,), optional=("name", "known") + _OBSTACLE_EXTRA.get(kind, ()))
        name = entry.get("name")
        if name is not None and not isinstance(name, str):
            ctx.fail(_join(path, "name"), f"expected a string, got {_show(name)}")
        kn = entry.get("known")
        if kn is not None:
            _bool(ctx, _join(path, "known"), kn)
        new = []
        res_entry = copy.deepcopy(entry)
        if dim == 2:
            if kind in ("polygon", "circle", "box"):
                new = [(_shape_2d(ctx, path, entry, kind), name or f"obstacle_{i}")]
            elif kind == "geojson":
                from .formats.geojson import read_geojson

                p = ctx.resolve(_join(path, "geojson"), entry["geojson"])
                vm = read_geojson(p, where=f"{ctx.file}: {_join(path, 'geojson')} ({p})")
                keep = _feature_filter(ctx, path, entry, vm.properties)
                new = [(g, f"{name or p.stem}/{n}") for g, n, k in zip(vm.polygons, vm.names, keep) if k]
                res_entry["geojson"] = str(p)
            else:
                rm = _read_raster(ctx, path, entry)
                new = [(g, f"{name or kind}_{j}") for j, g in enumerate(rm.polygons)]
                res_entry[kind] = str(ctx.resolve(_join(path, kind), entry[kind]))
        else:
            from .geometry import mesh as meshmod

            if kind == "box":
                lo, hi = _box(ctx, path, entry, 3)
                new = [(meshmod.box(lo, hi), name or f"obstacle_{i}")]
            elif kind == "sphere":
                c, r = _sphere(ctx, path, entry)
                new = [(meshmod.sphere(c, r), name or f"obstacle_{i}")]
            else:
                p = ctx.resolve(_join(path, "mesh"), entry["mesh"])
                scale = _num(ctx, _join(path, "scale"), entry.get("scale", 1.0), positive=True)
                tr = entry.get("translate", [0.0, 0.0, 0.0])
                translate = _point(ctx, _join(path, "translate"), tr, 3)
                try:
                    mesh = meshmod.load_mesh(p, scale=scale, translate=translate)
                except GeometryError as exc:
                    ctx.fail(_join(path, "mesh"), str(exc))
                new = [(mesh, name or p.stem)]
                res_entry["mesh"] = str(p)
                res_entry.setdefault("scale", scale)
                res_entry.setdefault("translate", translate.tolist())
        for g, n in new:
            geoms.append(g)
            names.append(n)
            entry_of.append(i)
            known.append(kn)
        out_entries.append(res_entry)
    resolved["obstacles"] = out_entries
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
        import re

        found = re.match(r"obstacle (\d+) \(", msg)
        if found and int(found.group(1)) < len(entry_of):
            where = f"obstacles[{entry_of[int(found.group(1))]}]"
        ctx.fail(where, msg)
    return obs, known


# -------------------------------------------------------------------- agents
def _descriptor(ctx, path, d):
    from .descriptors import Gaussian, Sigmoid, SigmoidFOV

    if not isinstance(d, dict):
        ctx.fail(path, f"expected a mapping with a type, got {_show(d)}")
    kinds = {
        "gaussian": (("sigma",), ("peak",)),
        "sigmoid": (("range", "steepness"), ("peak",)),
        "sigmoid_fov": (("range", "steepness", "fov_deg", "angular_steepness"), ("peak",)),
    }
    t = d.get("type")
    if not isinstance(t, str) or t not in kinds:
        ctx.fail(_join(path, "type"), f"expected one of {sorted(kinds)}, got {_show(t)}")
    req, opt = kinds[t]
    _keys(ctx, path, d, required=("type",) + req, optional=opt)
    vals = {k: _num(ctx, _join(path, k), d[k], positive=True) for k in req + opt if k in d}
    peak = vals.get("peak", 1.0)
    if t == "gaussian":
        desc = Gaussian(peak=peak, sigma=vals["sigma"])
    elif t == "sigmoid":
        desc = Sigmoid(peak=peak, range=vals["range"], steepness=vals["steepness"])
    else:
        if not vals["fov_deg"] <= 360:
            ctx.fail(_join(path, "fov_deg"), f"must be in (0, 360], got {d['fov_deg']}")
        desc = SigmoidFOV(peak=peak, range=vals["range"], steepness=vals["steepness"],
                          fov=math.radians(vals["fov_deg"]), angular_steepness=vals["angular_steepness"])
    return desc, desc.to_dict()


def _region_geom(ctx, path, region, dim):
    """A region (for random placement or demand): polygon / circle / box (2-D), box / sphere (3-D).

    Returns a predicate ``inside(points) -> bool array`` and the region's bbox.
    """
    kinds = ("polygon", "circle", "box") if dim == 2 else ("box", "sphere")
    kind = _entry_kind(ctx, path, region, kinds)
    if dim == 2:
        import shapely

        extra = ("holes",) if kind == "polygon" else ()
        geom = _shape_2d(ctx, path, region, kind)

        def inside(pts):
            return shapely.intersects_xy(geom, pts[:, 0], pts[:, 1])

        return kind, extra, (inside, np.array(geom.bounds).reshape(2, 2))
    if kind == "box":
        lo, hi = _box(ctx, path, region, 3)
        return kind, (), ((lambda pts: np.all((pts >= lo) & (pts <= hi), axis=1)), np.stack([lo, hi]))
    c, r = _sphere(ctx, path, region)
    return kind, (), ((lambda pts: np.linalg.norm(pts - c, axis=1) <= r), np.stack([c - r, c + r]))


def _agents(ctx, raw, dim, grid, obstacles, obstacle_r, collision_r, seed, resolved):
    if not isinstance(raw, list) or not raw:
        ctx.fail("agents", f"expected a non-empty list of agents, got {_show(raw)}")
    descs, states, out = [], [], []
    origin = []
    for i, entry in enumerate(raw):
        path = f"agents[{i}]"
        if not isinstance(entry, dict):
            ctx.fail(path, f"expected a mapping, got {_show(entry)}")
        if "random" in entry:
            _keys(ctx, path, entry, required=("random", "descriptor"), optional=("heading_deg",))
            rnd = entry["random"]
            _keys(ctx, _join(path, "random"), rnd, required=("count", "region"), optional=("seed",))
            count = _num(ctx, _join(path, "random.count"), rnd["count"], integer=True, positive=True)
            eseed = _num(ctx, _join(path, "random.seed"), rnd.get("seed", 0), integer=True, nonneg=True)
            kind, extra, (inside, bbox) = _region_geom(ctx, _join(path, "random.region"), rnd["region"], dim)
            _keys(ctx, _join(path, "random.region"), rnd["region"], required=(kind,), optional=extra)
            desc, dd = _descriptor(ctx, _join(path, "descriptor"), entry["descriptor"])
            heading = entry.get("heading_deg")
            ss = np.random.SeedSequence([eseed] if seed is None else [eseed, int(seed)])
            rng = np.random.default_rng(ss)
            placed = _place(ctx, _join(path, "random"), rng, count, inside, bbox, grid, obstacles,
                            obstacle_r, collision_r, np.array([s[:dim] for s in states]).reshape(-1, dim))
            for pos in placed:
                h = math.radians(_num(ctx, _join(path, "heading_deg"), heading)) if heading is not None \
                    else float(rng.uniform(-math.pi, math.pi))
                descs.append(desc)
                states.append(np.concatenate([pos, [h]]))
                origin.append(path)
            res = {"random": {"count": count, "region": rnd["region"], "seed": eseed}, "descriptor": dd}
            if seed is not None:
                res["random"]["sweep_seed"] = int(seed)
            if heading is not None:
                res["heading_deg"] = heading
            out.append(res)
        else:
            _keys(ctx, path, entry, required=("position", "descriptor"), optional=("heading_deg",))
            pos = _point(ctx, _join(path, "position"), entry["position"], dim)
            if not (np.all(pos >= grid.lo) and np.all(pos <= grid.hi)):
                ctx.fail(_join(path, "position"), f"outside the domain {grid.bounds.tolist()}, got {pos.tolist()}")
            heading = _num(ctx, _join(path, "heading_deg"), entry.get("heading_deg", 0.0))
            desc, dd = _descriptor(ctx, _join(path, "descriptor"), entry["descriptor"])
            descs.append(desc)
            states.append(np.concatenate([pos, [math.radians(heading)]]))
            origin.append(path)
            out.append({"position": pos.tolist(), "heading_deg": heading, "descriptor": dd})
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
                ctx.fail(origin[b], f"agents {a} and {b} start {dist:.4g} apart, within the collision "
                         f"term's r = {collision_r:g}")
    resolved["agents"] = out
    return descs, states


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
            ctx.fail(path, f"could place only {len(placed)} of {count} agents outside obstacles and "
                     f"apart from each other; enlarge the region or lower the count")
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
def _demand(ctx, raw, grid, dim):
    if isinstance(raw, (int, float)) and not isinstance(raw, bool):
        return _num(ctx, "task.demand", raw, nonneg=True), raw
    if not isinstance(raw, list) or not raw:
        ctx.fail("task.demand", f"expected a number >= 0 or a list of regions with values, got {_show(raw)}")
    field = np.zeros(grid.size)
    centres = grid.centres()
    for i, region in enumerate(raw):
        path = f"task.demand[{i}]"
        if not isinstance(region, dict):
            ctx.fail(path, f"expected a mapping, got {_show(region)}")
        kinds = ("polygon", "circle", "box") if dim == 2 else ("box", "sphere")
        body = {k: v for k, v in region.items() if k != "value"}
        if "value" not in region:
            ctx.fail(_join(path, "value"), "missing required key")
        value = _num(ctx, _join(path, "value"), region["value"], nonneg=True)
        kind, extra, (inside, _) = _region_geom(ctx, path, body, dim)
        _keys(ctx, path, region, required=(kind, "value"), optional=extra)
        del kinds
        field[inside(centres)] += value
    return field, raw


def _barrier(ctx, path, section):
    """The scalar law of a controller term: ``paper`` (eqs. 9 / 20, default) or ``capped``."""
    law = section.get("barrier", "paper")
    if law not in ("paper", "capped"):
        ctx.fail(path, f"expected one of ['capped', 'paper'], got {_show(law)}")
    return law


def _section(ctx, raw, key, *, required=(), optional=()):
    v = raw.get(key)
    if v is None:
        v = {}
    return _keys(ctx, key, v, required=required, optional=optional)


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

    file = str(path)
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise MapError(f"{file}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(f"{file}: cannot read the file ({exc})") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise MapError(f"{file}: not valid YAML: {where}{getattr(exc, 'problem', exc)}") from None
    if not isinstance(raw, dict):
        raise MapError(f"{file}: expected a mapping at the top level, got {_show(raw)}")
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
        Re-draws every ``random`` agent placement (combined with each entry's
        own seed).
    check_memory : bool
        Refuse a mission whose fields and records would not fit in the
        available memory.  A grid whose fields alone cannot fit is always
        refused (:class:`~descswarm_geo.errors.ResourceError`).

    Raises
    ------
    MapError
        Anything wrong with the file, with the file and key path first.
    """

    from .controller import CollisionTerm, ObstacleTerm, Weight
    from .grid import Grid
    from .scenario import Scenario, Sensing, SimulationSettings, StopWhen
    from .tasks import make_task

    path = Path(path)
    file = str(path)
    ctx = _Ctx(file, path.parent)
    raw = read_raw(path)
    if overrides:
        raw = apply_overrides(raw, overrides, file=file)
    _keys(ctx, "", raw, required=("agents",),
          optional=("version", "name", "domain", "obstacles", "task", "controller", "sensing", "simulation"))
    version = raw.get("version", 1)
    if version != 1:
        ctx.fail("version", f"only version 1 is supported, got {_show(version)}")
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not name:
        ctx.fail("name", f"expected a non-empty string, got {_show(name)}")
    resolved = {"version": 1, "name": name}

    try:
        # ------------------------------------------------------------ domain
        dom = _section(ctx, raw, "domain", optional=("bounds", "resolution", "importance"))
        raster = None
        if "bounds" not in dom or "resolution" not in dom:
            raster = _raster_extent(ctx, raw)
        if "bounds" in dom:
            b = dom["bounds"]
            if not isinstance(b, list) or len(b) != 2:
                ctx.fail("domain.bounds", f"expected [[min...], [max...]], got {_show(b)}")
            lo = _point(ctx, "domain.bounds[0]", b[0])
            hi = _point(ctx, "domain.bounds[1]", b[1], lo.shape[0])
            if not np.all(hi > lo):
                ctx.fail("domain.bounds", f"need min < max on every axis, got {lo.tolist()}, {hi.tolist()}")
        elif raster is not None:
            lo, hi = np.asarray(raster.bounds[0], float), np.asarray(raster.bounds[1], float)
        else:
            ctx.fail("domain.bounds", "missing required key (only maps with an occupancy or movingai "
                     "obstacle take the domain from the map's extent)")
        if "resolution" in dom:
            res = _num(ctx, "domain.resolution", dom["resolution"], positive=True)
        elif raster is not None:
            res = float(raster.resolution)
        else:
            ctx.fail("domain.resolution", "missing required key")
        importance = _num(ctx, "domain.importance", dom.get("importance", 1.0), positive=True)
        grid = Grid(lo, hi, res)
        dim = grid.dim
        # refuse a grid whose dense fields cannot fit before anything allocates them
        _check_memory(file, grid, memory_estimate(grid, 0, 0, dim + 1))
        resolved["domain"] = {"bounds": [lo.tolist(), hi.tolist()], "resolution": res, "importance": importance}

        # -------------------------------------------------------- controller
        con = _section(ctx, raw, "controller", optional=("beta", "weight", "obstacle", "collision"))
        beta = _num(ctx, "controller.beta", con.get("beta", 1.0), positive=True)
        w = con.get("weight") or {}
        _keys(ctx, "controller.weight", w, optional=("kind", "floor"))
        kind = w.get("kind", "clipped")
        if kind not in ("quadratic", "positive", "clipped"):
            ctx.fail("controller.weight.kind", f"expected one of ['clipped', 'positive', 'quadratic'], got {_show(kind)}")
        floor = _num(ctx, "controller.weight.floor", w.get("floor", 10.0), nonneg=True)
        weight = Weight(kind, floor)
        obstacle_term = None
        if con.get("obstacle") is not None:
            o = _keys(ctx, "controller.obstacle", con["obstacle"], required=("r", "R"), optional=("M", "barrier"))
            law = _barrier(ctx, "controller.obstacle.barrier", o)
            vals = {k: _num(ctx, f"controller.obstacle.{k}", o[k]) for k in o if k != "barrier"}
            try:
                obstacle_term = ObstacleTerm(vals["r"], vals["R"], vals.get("M", 5.0), barrier=law)
            except ConfigError as exc:
                ctx.fail("controller.obstacle", str(exc).split(": ", 1)[-1])
        collision_term = None
        if con.get("collision") is not None:
            c = _keys(ctx, "controller.collision", con["collision"],
                      optional=("omega", "r", "R", "D", "d", "M", "alpha", "barrier"))
            law = _barrier(ctx, "controller.collision.barrier", c)
            vals = {k: _num(ctx, f"controller.collision.{k}", c[k]) for k in c if k != "barrier"}
            try:
                collision_term = CollisionTerm(**vals, barrier=law)
            except ConfigError as exc:
                ctx.fail("controller.collision", str(exc).split(": ", 1)[-1])
        resolved["controller"] = {
            "beta": beta,
            "weight": {"kind": kind, "floor": floor},
            "obstacle": None if obstacle_term is None else
            {"r": obstacle_term.r, "R": obstacle_term.R, "M": obstacle_term.M,
             "barrier": obstacle_term.barrier},
            "collision": None if collision_term is None else {
                "omega": collision_term.omega, "r": collision_term.r, "R": collision_term.R,
                "D": collision_term.D, "d": collision_term.d, "M": collision_term.M,
                "alpha": collision_term.alpha if collision_term.alpha is not None
                else collision_term.omega * beta,
                "barrier": collision_term.barrier},
        }

        # ---------------------------------------------------------- obstacles
        obstacles, known_flags = _obstacles(ctx, raw.get("obstacles"), dim, resolved)

        # ------------------------------------------------------------ sensing
        sen = _section(ctx, raw, "sensing", optional=("detection", "threshold", "occlusion"))
        detection = _bool(ctx, "sensing.detection", sen.get("detection", False))
        occlusion = _bool(ctx, "sensing.occlusion", sen.get("occlusion", False))
        threshold = _num(ctx, "sensing.threshold", sen.get("threshold", 0.5), positive=True)
        sensing = Sensing(detection, threshold, occlusion)
        resolved["sensing"] = {"detection": detection, "threshold": threshold, "occlusion": occlusion}
        known = np.array([(not detection) if k is None else k for k in known_flags], dtype=bool)

        # --------------------------------------------------------------- task
        task_raw = _section(ctx, raw, "task", optional=("type", "demand", "decay"))
        ttype = task_raw.get("type", "static")
        if ttype not in ("static", "effective", "dynamic"):
            ctx.fail("task.type", f"expected one of ['dynamic', 'effective', 'static'], got {_show(ttype)}")
        demand, demand_res = _demand(ctx, task_raw.get("demand", 1.0), grid, dim)
        params = {"demand": demand}
        if "decay" in task_raw:
            if ttype != "dynamic":
                ctx.fail("task.decay", f"only a dynamic task has a decay, this one is {ttype!r}")
            params["decay"] = _num(ctx, "task.decay", task_raw["decay"], nonneg=True)
        task = make_task(ttype, **params)
        resolved["task"] = {"type": ttype, "demand": demand_res}
        if ttype == "dynamic":
            resolved["task"]["decay"] = params.get("decay", 0.0)

        # ---------------------------------------------------------- simulation
        sim = _section(ctx, raw, "simulation", optional=("dt", "steps", "max_speed", "guard", "stop_when"))
        dt = _num(ctx, "simulation.dt", sim.get("dt", 0.01), positive=True)
        steps = _num(ctx, "simulation.steps", sim.get("steps", 2000), integer=True, nonneg=True)
        ms = sim.get("max_speed")
        max_speed = None if ms is None else _num(ctx, "simulation.max_speed", ms, positive=True)
        guard = _bool(ctx, "simulation.guard", sim.get("guard", True))
        sw = sim.get("stop_when") or {}
        _keys(ctx, "simulation.stop_when", sw, optional=("cost_below", "speed_below", "patience"))
        stop = StopWhen(
            cost_below=None if sw.get("cost_below") is None else
            _num(ctx, "simulation.stop_when.cost_below", sw["cost_below"]),
            speed_below=None if sw.get("speed_below") is None else
            _num(ctx, "simulation.stop_when.speed_below", sw["speed_below"], positive=True),
            patience=_num(ctx, "simulation.stop_when.patience", sw.get("patience", 20), integer=True, positive=True),
        )
        settings = SimulationSettings(dt=dt, steps=steps, max_speed=max_speed, guard=guard, stop_when=stop)
        resolved["simulation"] = {
            "dt": dt, "steps": steps, "max_speed": max_speed, "guard": guard,
            "stop_when": {"cost_below": stop.cost_below, "speed_below": stop.speed_below,
                          "patience": stop.patience},
        }

        # ------------------------------------------------------------- agents
        descs, states = _agents(
            ctx, raw.get("agents"), dim, grid, obstacles,
            obstacle_term.r if obstacle_term is not None else 0.0,
            collision_term.r if collision_term is not None else 0.0,
            seed, resolved,
        )
        # order the resolved map like the input
        resolved = {k: resolved[k] for k in
                    ("version", "name", "domain", "obstacles", "task", "agents", "controller", "sensing",
                     "simulation")}
        if check_memory:
            _check_memory(file, grid, memory_estimate(grid, len(descs), steps, dim + 1),
                          f" with {len(descs)} agents over {steps} steps")
        return Scenario(
            grid=grid, obstacles=obstacles, descriptors=descs, initial_states=states, task=task,
            beta=beta, weight=weight, obstacle_term=obstacle_term, collision_term=collision_term,
            importance=importance, sensing=sensing, known=known, simulation=settings, name=name,
            source=str(path), resolved=resolved,
        )
    except (MapError, ResourceError):
        raise
    except DescswarmError as exc:  # a rule checked below the loader: say which file
        raise MapError(f"{file}: {exc}") from None


# ----------------------------------------------------------------- overrides
def parse_overrides(items) -> dict:
    """``["a.b=1", "c[0].d=x"]`` -> ``{"a.b": 1, "c[0].d": "x"}`` (values parsed as YAML)."""
    import yaml

    out = {}
    for item in items or []:
        if "=" not in item:
            raise MapError(f"--set {item}: expected key.path=value")
        key, value = item.split("=", 1)
        key = key.strip()
        if not key:
            raise MapError(f"--set {item}: empty key path")
        try:
            out[key] = yaml.safe_load(value)
        except yaml.YAMLError:
            out[key] = value
    return out


def _split_path(key):
    parts = []
    for piece in key.split("."):
        while "[" in piece:
            head, rest = piece.split("[", 1)
            if head:
                parts.append(head)
            idx, piece = rest.split("]", 1)
            parts.append(int(idx))
        if piece:
            parts.append(piece)
    return parts


def _format_path(parts):
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def apply_overrides(raw: dict, overrides, *, file="<map>") -> dict:
    """A copy of ``raw`` with key-path overrides applied (missing mappings are created)."""
    if isinstance(overrides, (list, tuple)):
        overrides = parse_overrides(overrides)
    from .fileio import plain

    out = copy.deepcopy(raw)
    for key, value in overrides.items():
        value = plain(value)
        try:
            parts = _split_path(key)
        except ValueError:
            raise MapError(f"{file}: {key}: not a key path (use a.b[0].c)") from None
        node = out
        for j, part in enumerate(parts):
            last = j == len(parts) - 1
            where = key if last else _format_path(parts[: j + 1])
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node) or part < 0:
                    raise MapError(f"{file}: {where}: no such list entry")
                if last:
                    node[part] = value
                else:
                    node = node[part]
            else:
                if not isinstance(node, dict):
                    raise MapError(f"{file}: {where}: cannot set a key inside {_show(node)}")
                if last:
                    node[part] = value
                else:
                    if node.get(part) is None:
                        node[part] = {}
                    node = node[part]
    return out
