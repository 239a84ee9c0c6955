"""The map format, version 1: one pydantic model per section, one field per key.

Each field states its type, default, range and the equation of the paper it
comes from; defaults are read from the parameter dataclasses (``Weight``,
``ObstacleTerm``, ``CollisionTerm``, ``Sensing``, ``SimulationSettings``, ...)
so each lives in one place.  ``build()`` methods turn a checked section into
those dataclasses.  :func:`dimension_rules` holds the rules that depend on the
domain's dimension.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal, Union

import annotated_types as at
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Tag,
    model_serializer,
    model_validator,
)

from .. import descriptors as _desc
from .. import kinematics as _kin
from .. import scenario as _scn
from .. import tasks as _tasks
from ..controller import BARRIERS, CollisionTerm, ObstacleTerm, Weight
from ..errors import ConfigError
from ._types import (
    Bool,
    BoundedCount,
    DataPath,
    Duration,
    Either,
    Filter,
    Gain,
    Holes,
    Length,
    Name,
    NonNegGain,
    NonNegLength,
    Number,
    Point,
    Point2,
    Point3,
    Ring,
    Seed,
    Spec,
    Steps,
    Text,
    by_key,
    by_type,
    choice,
    default_of,
    fail,
    key,
    list_of,
    number,
    section,
    show,
)
from .motion import Motion, motion_rules

__all__ = ["VERSION", "FixedAgent", "MapSpec", "RandomGroup"]

VERSION = 1
OBSTACLES_2D = ("polygon", "circle", "box", "geojson", "occupancy", "movingai")
OBSTACLES_3D = ("box", "sphere", "mesh")
REGIONS_2D = ("polygon", "circle", "box")
REGIONS_3D = ("box", "sphere")


# --------------------------------------------------------------- shapes
class Circle(Spec):
    center: Point2 = key(..., "centre [x, y]")
    radius: Length = key(..., "radius, > 0")


class Box(Spec):
    min: Point = key(..., "lowest corner")
    max: Point = key(..., "highest corner, > min on every axis")

    @model_validator(mode="after")
    def _ordered(self):
        if len(self.min) == len(self.max) and not all(h > lo for lo, h in zip(self.min, self.max)):
            raise fail(f"need min < max on every axis, got min {self.min}, max {self.max}")
        return self


class Sphere(Spec):
    center: Point3 = key(..., "centre [x, y, z]")
    radius: Length = key(..., "radius, > 0")


class PolygonShape(Spec):
    kind: ClassVar[str] = "polygon"
    polygon: Ring = key(..., "outer ring [[x, y], ...], at least 3 distinct points (2-D)")
    holes: Holes = key([], "inner rings")


class CircleShape(Spec):
    kind: ClassVar[str] = "circle"
    circle: Circle = key(..., "a disc, as a 64-gon with its vertices on the circle (2-D)")


class BoxShape(Spec):
    kind: ClassVar[str] = "box"
    box: Box = key(..., "an axis-aligned box (2-D or 3-D)")


class SphereShape(Spec):
    kind: ClassVar[str] = "sphere"
    sphere: Sphere = key(..., "a ball (3-D)")


Region = by_key(polygon=PolygonShape, circle=CircleShape, box=BoxShape, sphere=SphereShape)


class _Valued(Spec):
    value: NonNegGain = key(
        ..., "demand on the region, >= 0; regions add up, 0 elsewhere", eq="eq. 1"
    )


class DemandPolygon(_Valued, PolygonShape):
    pass


class DemandCircle(_Valued, CircleShape):
    pass


class DemandBox(_Valued, BoxShape):
    pass


class DemandSphere(_Valued, SphereShape):
    pass


def _demand_tag(v):
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return "number"
    if isinstance(v, list) and v:
        return "regions"
    return None


DemandRegions = Annotated[
    list[by_key(polygon=DemandPolygon, circle=DemandCircle, box=DemandBox, sphere=DemandSphere)],
    at.MinLen(1),
]
Demand = Annotated[
    Union[Annotated[NonNegGain, Tag("number")], Annotated[DemandRegions, Tag("regions")]],  # noqa: UP007
    Discriminator(_demand_tag),
    Either("a number >= 0 or a list of regions with values"),
]


# ------------------------------------------------------------- obstacles
class _Obstacle(Spec):
    name: Text | None = key(None, "name of the obstacle (default: obstacle_<i>, or from the file)")
    known: Bool | None = key(
        None, "known at the start (default: unknown when sensing.detection is on, known otherwise)"
    )


class _Movable(_Obstacle):
    motion: Motion | None = key(
        None, "how the obstacle moves: velocity, waypoints or keyframes (default: it does not)"
    )


class PolygonObstacle(_Movable, PolygonShape):
    pass


class CircleObstacle(_Movable, CircleShape):
    pass


class BoxObstacle(_Movable, BoxShape):
    pass


class SphereObstacle(_Movable, SphereShape):
    pass


class _Geojson(Spec):
    kind: ClassVar[str] = "geojson"
    geojson: DataPath = key(
        ..., "GeoJSON file; each Polygon / MultiPolygon feature is an obstacle (2-D)"
    )
    select: Filter | None = key(None, "keep only features whose property has one of the values")
    exclude: Filter | None = key(None, "drop features whose property has one of the values")


class _Occupancy(Spec):
    kind: ClassVar[str] = "occupancy"
    occupancy: DataPath = key(..., "ROS map_server YAML; each occupied region is a polygon (2-D)")


class _Movingai(Spec):
    kind: ClassVar[str] = "movingai"
    movingai: DataPath = key(..., "MovingAI .map file; each blocked region is a polygon (2-D)")
    cell_size: Length = key(1.0, "cell width in the map's unit, > 0")


class _Mesh(Spec):
    kind: ClassVar[str] = "mesh"
    mesh: DataPath = key(..., "STL / OBJ / PLY file read with trimesh (3-D)")
    scale: Length = key(1.0, "scale factor applied first, > 0")
    translate: Point3 = key([0.0, 0.0, 0.0], "then translated by [x, y, z]")
    solid: Bool = key(
        True,
        "closed mesh with an inside (true), or a surface such as walls open at the top (false):"
        " unsigned distances, no interior cells",
    )


class GeojsonObstacle(_Obstacle, _Geojson):
    pass


class OccupancyObstacle(_Obstacle, _Occupancy):
    pass


class MovingaiObstacle(_Obstacle, _Movingai):
    pass


class MeshObstacle(_Movable, _Mesh):
    pass


Obstacle = by_key(
    polygon=PolygonObstacle,
    circle=CircleObstacle,
    box=BoxObstacle,
    sphere=SphereObstacle,
    geojson=GeojsonObstacle,
    occupancy=OccupancyObstacle,
    movingai=MovingaiObstacle,
    mesh=MeshObstacle,
)


# ----------------------------------------------------------- descriptors
class GaussianSpec(Spec):
    type: Literal["gaussian"] = key(..., "A exp(-rho^2 / (2 sigma^2))")
    peak: Gain = key(default_of(_desc.Gaussian, "peak"), "peak value A, > 0")
    sigma: Length = key(..., "spread sigma, > 0")

    def build(self):
        return _desc.Gaussian(peak=self.peak, sigma=self.sigma)


class SigmoidSpec(Spec):
    type: Literal["sigmoid"] = key(..., "A sig(k (Rs - rho))")
    peak: Gain = key(default_of(_desc.Sigmoid, "peak"), "peak value A, > 0")
    range: Length = key(..., "sensing range Rs, > 0")
    steepness: Gain = key(..., "steepness k, > 0")

    def build(self):
        return _desc.Sigmoid(peak=self.peak, range=self.range, steepness=self.steepness)


class SigmoidFOVSpec(Spec):
    type: Literal["sigmoid_fov"] = key(..., "A sig(k (Rs - rho)) sig(k_t (phi/2 - alpha)) (Fig. 1)")
    peak: Gain = key(default_of(_desc.SigmoidFOV, "peak"), "peak value A, > 0")
    range: Length = key(..., "sensing range Rs, > 0")
    steepness: Gain = key(..., "steepness k, > 0")
    fov_deg: number(gt=0, le=360) = key(..., "field of view phi in degrees, in (0, 360]")
    angular_steepness: Gain = key(..., "angular steepness k_t, > 0")

    def build(self):
        return _desc.SigmoidFOV(
            peak=self.peak,
            range=self.range,
            steepness=self.steepness,
            fov=math.radians(self.fov_deg),
            angular_steepness=self.angular_steepness,
        )


Descriptor = by_type(gaussian=GaussianSpec, sigmoid=SigmoidSpec, sigmoid_fov=SigmoidFOVSpec)


# ------------------------------------------------------------ kinematics
def _k(name):
    return default_of(_kin.Unicycle, name)


class UnicycleParams(Spec):
    v_max: Length = key(..., "largest forward speed |v|, > 0 (map units per unit time)")
    omega_max: Gain = key(..., "largest turn rate |omega|, > 0 (radians per unit time)")
    lookahead: Length = key(..., "distance l > 0 of the look-ahead point that follows u")
    reverse: Bool = key(_k("reverse"), "v may be negative (false: v in [0, v_max])")
    vz_max: Length | None = key(
        _k("vz_max"), "largest vertical speed |v_z|, > 0: required in 3-D, not allowed in 2-D"
    )

    def build(self):
        return _kin.Unicycle(
            v_max=self.v_max,
            omega_max=self.omega_max,
            lookahead=self.lookahead,
            reverse=self.reverse,
            vz_max=self.vz_max,
        )


class UnicycleKinematics(Spec):
    unicycle: UnicycleParams = key(
        ..., "x' = v cos theta, y' = v sin theta, theta' = omega, (z' = v_z in 3-D)"
    )

    def build(self):
        return self.unicycle.build()


def _check_kinematics_name(v):
    if v == "unicycle":
        raise fail("a unicycle needs its limits: {unicycle: {v_max, omega_max, lookahead}}")
    if v != _kin.SingleIntegrator.kind:
        raise fail(f"expected single_integrator or {{unicycle: {{...}}}}, got {show(v)}")
    return v


def _kinematics_tag(v):
    if isinstance(v, str):
        return "name"
    if isinstance(v, (dict, UnicycleKinematics)):
        return "unicycle"
    return None


SingleIntegratorName = Annotated[
    Literal["single_integrator"], BeforeValidator(_check_kinematics_name)
]
Kinematics = Annotated[
    Union[  # noqa: UP007
        Annotated[SingleIntegratorName, Tag("name")],
        Annotated[UnicycleKinematics, Tag("unicycle")],
    ],
    Discriminator(_kinematics_tag),
    Either("single_integrator or a mapping {unicycle: {v_max, omega_max, lookahead}}"),
]
KINEMATICS_DOC = "the robot model: single_integrator (p' = u) or {unicycle: {...}}"


def build_kinematics(k):
    """The model of a checked ``kinematics`` value."""
    return _kin.SingleIntegrator() if isinstance(k, str) else k.build()


# ---------------------------------------------------------------- agents
class FixedAgent(Spec):
    position: Point = key(..., "[x, y] or [x, y, z], inside the domain")
    heading_deg: Number = key(0.0, "heading (2-D) or yaw (3-D) in degrees")
    descriptor: Descriptor = key(..., "the agent's descriptor function d_i")
    kinematics: Kinematics = key(_kin.SingleIntegrator.kind, KINEMATICS_DOC)


class RandomPlacement(Spec):
    count: BoundedCount = key(..., "number of agents, an integer > 0")
    region: Region = key(..., "where they start: polygon, circle or box (2-D); box or sphere (3-D)")
    seed: Seed = key(0, "seed of the draw, an integer >= 0 (combined with the map's seed)")


class RandomGroup(Spec):
    random: RandomPlacement = key(..., "agents placed uniformly at random in free space")
    heading_deg: Number | None = key(None, "heading of all of them in degrees (null: drawn too)")
    descriptor: Descriptor = key(..., "the descriptor function of each")
    kinematics: Kinematics = key(_kin.SingleIntegrator.kind, KINEMATICS_DOC)


def _agent_tag(v):
    if isinstance(v, BaseModel):
        return "random" if isinstance(v, RandomGroup) else "position"
    return "random" if isinstance(v, dict) and "random" in v else "position"


Agent = Annotated[
    Union[Annotated[FixedAgent, Tag("position")], Annotated[RandomGroup, Tag("random")]],  # noqa: UP007
    Discriminator(_agent_tag),
]


# -------------------------------------------------------------- sections
AREA_WORDS = ("free", "all")


def _area_tag(v):
    if isinstance(v, str):
        return "word"
    if isinstance(v, list) and v:
        return "regions"
    return None


Area = Annotated[
    Union[  # noqa: UP007
        Annotated[choice(*AREA_WORDS), Tag("word")],
        Annotated[list[Region], at.MinLen(1), Tag("regions")],
    ],
    Discriminator(_area_tag),
    Either("free, all or a non-empty list of regions {polygon|circle|box|sphere: ...}"),
]


def _check_bounds(v):
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise fail(f"expected [[min...], [max...]], got {show(v)}")
    return list(v)


class DomainSpec(Spec):
    bounds: Annotated[list[Point], BeforeValidator(_check_bounds), at.Len(2, 2)] | None = key(
        None,
        "[[min...], [max...]], 2 or 3 numbers each; fixes the dimension "
        "(default: the extent of the first occupancy or movingai obstacle, else the GeoJSON "
        "plans' projected extent plus max(1, 5 % of its longer side) on every side)",
    )
    resolution: Length | None = key(
        None,
        "cell width h > 0; round((hi - lo) / h) cells per axis (default: the raster's "
        "resolution, else for GeoJSON plans the domain's longer side / 100 rounded down to "
        "1, 2 or 5 times a power of ten)",
    )
    importance: Gain = key(1.0, "importance sigma(q) of every cell, > 0", eq="eqs. 5-6")
    area: Area | None = key(
        None,
        "where coverage is wanted (d* = 0 and no random agent outside): free (the known cells "
        "of the occupancy / movingai maps), all (the whole domain) or a list of regions "
        "(default: free with such a map, all otherwise)",
    )

    @model_validator(mode="after")
    def _box(self):
        if self.bounds is not None:
            lo, hi = self.bounds
            if len(hi) != len(lo):
                raise fail(
                    f"expected {len(lo)} coordinates (the domain is {len(lo)}-D), got {len(hi)}",
                    ("bounds", 1),
                )
            if not all(h > low for low, h in zip(lo, hi)):
                raise fail(f"need min < max on every axis, got {lo}, {hi}", ("bounds",))
        return self


class TaskSpec(Spec):
    type: choice("static", "effective", "dynamic") = key(
        "static", "static; effective (eq. 7); dynamic (coverage decays)"
    )
    demand: Demand = key(
        default_of(_tasks.StaticTask, "demand"),
        "a number >= 0, or a list of regions {polygon|circle|box|sphere: ..., value: v}",
        eq="eq. 1",
    )
    decay: NonNegGain | None = key(
        None,
        f"decay lambda >= 0 of a dynamic task (default {default_of(_tasks.DynamicTask, 'decay')})",
    )

    @model_validator(mode="after")
    def _decay(self):
        if self.decay is not None and self.type != "dynamic":
            raise fail(f"only a dynamic task has a decay, this one is {self.type!r}", ("decay",))
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler):
        out = handler(self)
        if self.type != "dynamic":
            out.pop("decay", None)
        elif out.get("decay") is None:
            out["decay"] = default_of(_tasks.DynamicTask, "decay")
        return out

    def build(self, demand):
        params = {"demand": demand}
        if self.decay is not None:
            params["decay"] = self.decay
        return _tasks.make_task(self.type, **params)


class WeightSpec(Spec):
    kind: choice("quadratic", "positive", "clipped") = key(
        default_of(Weight, "kind"),
        "error weight f(e): quadratic (eq. 12), positive (eq. 13), clipped (eq. 15)",
    )
    floor: NonNegGain = key(
        default_of(Weight, "floor"),
        "depth -g on known obstacle cells (clipped only), >= 0",
        eq="eq. 15",
    )

    def build(self):
        return Weight(self.kind, self.floor)


def _term(cls, **values):
    try:
        return cls(**values)
    except ConfigError as exc:
        raise fail(str(exc).split(": ", 1)[-1]) from None


class ObstacleTermSpec(Spec):
    r: NonNegLength = key(..., "safety distance r >= 0: h = M within it", eq="eq. 9")
    R: Length = key(..., "influence distance R > r: h = 0 beyond it", eq="eq. 9")
    M: Gain = key(default_of(ObstacleTerm, "M"), "value of h within r, > 0", eq="eq. 9")
    barrier: choice(*BARRIERS) = key(
        default_of(ObstacleTerm, "barrier"), "the scalar law: paper (eq. 9) or capped"
    )

    @model_validator(mode="after")
    def _rule(self):
        self.build()
        return self

    def build(self):
        return _term(ObstacleTerm, r=self.r, R=self.R, M=self.M, barrier=self.barrier)


def _c(name):
    return default_of(CollisionTerm, name)


class CollisionTermSpec(Spec):
    omega: Gain = key(_c("omega"), "weight omega of J_ca in J, > 0", eq="eq. 16")
    r: NonNegLength = key(_c("r"), "safety distance between agents", eq="eq. 20")
    R: Length = key(_c("R"), "end of the repulsive band (r, R)", eq="eq. 20")
    D: Length = key(_c("D"), "start of the attractive band (D, d)", eq="eq. 20")
    d: Length = key(_c("d"), "largest distance between agents; 0 <= r < R <= D < d", eq="eq. 20")
    M: Gain = key(_c("M"), "value of f_ca outside (r, d), > 0", eq="eq. 20")
    alpha: Gain | None = key(_c("alpha"), "gain alpha of u_ca (null: omega * beta)", eq="eq. 21")
    barrier: choice(*BARRIERS) = key(_c("barrier"), "the scalar law: paper (eq. 20) or capped")

    @model_validator(mode="after")
    def _rule(self):
        self.build()
        return self

    def build(self):
        return _term(
            CollisionTerm,
            omega=self.omega,
            r=self.r,
            R=self.R,
            D=self.D,
            d=self.d,
            M=self.M,
            alpha=self.alpha,
            barrier=self.barrier,
        )


class ControllerSpec(Spec):
    beta: Gain = key(
        default_of(_scn.Scenario, "beta"), "gain of the task and obstacle terms, > 0", eq="eq. 2"
    )
    weight: section(WeightSpec) = key(WeightSpec, "the error weight f(e)")
    obstacle: ObstacleTermSpec | None = key(
        None, "the obstacle term u_obs {r, R, M} (null: off)", eq="eqs. 8-10"
    )
    collision: CollisionTermSpec | None = key(
        None, "the collision term u_ca {omega, r, R, D, d, M, alpha} (null: off)", eq="eqs. 16-21"
    )


class SensingSpec(Spec):
    detection: Bool = key(
        default_of(_scn.Sensing, "detection"),
        "obstacles start unknown and become known when seen (Section II-E)",
    )
    threshold: Gain = key(
        default_of(_scn.Sensing, "threshold"),
        "tau > 0: the sensed region is {q : d_i(p_i, q) >= tau}",
    )
    occlusion: Bool = key(
        default_of(_scn.Sensing, "occlusion"), "what is hidden behind an obstacle is not sensed"
    )


class StopWhenSpec(Spec):
    cost_below: Number | None = key(
        default_of(_scn.StopWhen, "cost_below"), "stop once J is below this (null: never)"
    )
    speed_below: Length | None = key(
        default_of(_scn.StopWhen, "speed_below"),
        "stop once every agent is slower than this for patience steps",
    )
    patience: BoundedCount = key(
        default_of(_scn.StopWhen, "patience"),
        "steps of stillness for speed_below and for deadlock detection, an integer > 0",
    )

    def build(self):
        return _scn.StopWhen(
            cost_below=self.cost_below, speed_below=self.speed_below, patience=self.patience
        )


def _s(name):
    return default_of(_scn.SimulationSettings, name)


class SimulationSpec(Spec):
    dt: Duration = key(_s("dt"), "explicit Euler step, > 0")
    steps: Steps = key(_s("steps"), "number of steps, an integer >= 0 (steps + 1 recorded states)")
    max_speed: Length | None = key(
        _s("max_speed"), "cap on the norm of each agent's position velocity (null: none)"
    )
    guard: Bool = key(_s("guard"), "the safety guard (docs/outputs.md)")
    stop_when: section(StopWhenSpec) = key(StopWhenSpec, "early-stop rules")
    evaluation: choice(*_scn.EVALUATIONS) = key(
        _s("evaluation"),
        "fast: numba kernels on the agents' windows (compiled once per machine); exact: the "
        "NumPy reference, nothing to compile; auto: exact when steps x window cells <= "
        f"{_scn.AUTO_EXACT_WORK:.0e}, else fast (docs/fast-path.md)",
    )

    def build(self):
        return _scn.SimulationSettings(
            dt=self.dt,
            steps=self.steps,
            max_speed=self.max_speed,
            guard=self.guard,
            stop_when=self.stop_when.build(),
            evaluation=self.evaluation,
        )


def _check_version(v):
    if v != VERSION or isinstance(v, bool):
        raise fail(f"only version {VERSION} is supported, got {show(v)}")
    return v


class MapSpec(Spec):
    """A map file, version 1."""

    model_config = ConfigDict(extra="forbid", title=f"descswarm_geo map file, version {VERSION}")

    version: Annotated[Literal[1], BeforeValidator(_check_version)] = key(
        VERSION, "format version; only 1"
    )
    name: Name | None = key(
        None, "mission name, used for the run directory (default: the file's stem)"
    )
    seed: Seed | None = key(
        None, "seed combined with each random group's own (descswarm run --seed; null: none)"
    )
    domain: section(DomainSpec) = key(DomainSpec, "the grid")
    obstacles: Annotated[
        Annotated[list[Obstacle], list_of("obstacles")] | None,
        AfterValidator(lambda v: [] if v is None else v),
    ] = key([], "the true obstacles")
    task: section(TaskSpec) = key(TaskSpec, "the task descriptor function d*")
    agents: Annotated[list[Agent], list_of("agents", nonempty=True), at.MinLen(1)] = key(
        ..., "agents and random groups of agents"
    )
    controller: section(ControllerSpec) = key(ControllerSpec, "gains and terms of the control law")
    sensing: section(SensingSpec) = key(SensingSpec, "obstacle detection (Section II-E)")
    simulation: section(SimulationSpec) = key(SimulationSpec, "integration settings")

    @model_validator(mode="after")
    def _whole_map(self, info):
        if self.name is None:
            self.name = (info.context or {}).get("stem", "mission")
        dimension_rules(self)
        return self

    @property
    def dim(self) -> int:
        return len(self.domain.bounds[0]) if self.domain.bounds is not None else 2


def dimension_rules(m):
    """The rules that depend on the domain's dimension (and on a domain being given at all)."""
    # an occupancy / movingai raster gives the domain and its resolution; a GeoJSON plan its
    # projected extent plus a margin and a resolution (mapfile.plan_domain, plan_resolution)
    extent = any(o.kind in ("occupancy", "movingai", "geojson") for o in m.obstacles)
    # only a raster has unknown cells, so only a raster gives the area `free`
    raster = any(o.kind in ("occupancy", "movingai") for o in m.obstacles)
    if m.domain.bounds is None and not extent:
        raise fail(
            "missing required key (only maps with an occupancy, movingai or geojson obstacle "
            "take the domain from the map's extent)",
            ("domain", "bounds"),
        )
    if m.domain.resolution is None and not extent:
        raise fail("missing required key", ("domain", "resolution"))
    if m.domain.area is None:
        m.domain.area = "free" if raster else "all"
    elif m.domain.area == "free" and not raster:
        raise fail(
            "free needs an occupancy or movingai obstacle (its known cells are the area); "
            "use all or a list of regions",
            ("domain", "area"),
        )
    dim = m.dim
    other = 3 if dim == 2 else 2

    def box(b, where):
        for k in ("min", "max"):
            n = len(getattr(b, k))
            if n != dim:
                raise fail(
                    f"expected {dim} coordinates (the domain is {dim}-D), got {n}",
                    (*where, "box", k),
                )

    allowed = OBSTACLES_2D if dim == 2 else OBSTACLES_3D
    for i, o in enumerate(m.obstacles):
        if o.kind not in allowed:
            raise fail(
                f"a {o.kind} obstacle needs a {other}-D domain; "
                f"in {dim}-D use one of {list(allowed)}",
                ("obstacles", i, o.kind),
            )
        if o.kind == "box":
            box(o.box, ("obstacles", i))
        motion_rules(getattr(o, "motion", None), dim, ("obstacles", i, "motion"))
    regions = REGIONS_2D if dim == 2 else REGIONS_3D

    def region(r, where):
        if r.kind not in regions:
            raise fail(
                f"a {r.kind} region needs a {other}-D domain; "
                f"in {dim}-D use one of {list(regions)}",
                (*where, r.kind),
            )
        if r.kind == "box":
            box(r.box, where)

    if isinstance(m.domain.area, list):
        for i, r in enumerate(m.domain.area):
            region(r, ("domain", "area", i))
    if isinstance(m.task.demand, list):
        for i, r in enumerate(m.task.demand):
            region(r, ("task", "demand", i))
    for i, a in enumerate(m.agents):
        if not isinstance(a.kinematics, str):
            vz = a.kinematics.unicycle.vz_max
            where = ("agents", i, "kinematics", "unicycle", "vz_max")
            if dim == 3 and vz is None:
                raise fail("missing required key (a 3-D unicycle's vertical speed limit)", where)
            if dim == 2 and vz is not None:
                raise fail("only a 3-D unicycle has a vertical speed limit", where)
        if isinstance(a, RandomGroup):
            region(a.random.region, ("agents", i, "random", "region"))
        elif len(a.position) != dim:
            raise fail(
                f"expected {dim} coordinates (the domain is {dim}-D), got {len(a.position)}",
                ("agents", i, "position"),
            )
