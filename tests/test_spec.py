"""The map spec (descswarm_geo.spec): one declaration of every key.

1. The defaults are today's loader defaults (and the dataclasses' own).
2. Every key of the spec is documented in docs/map-format.md.
3. The JSON Schema is generated from the spec and agrees with the loader:
   whatever the schema rejects, the loader rejects too.
4. Error locations come out in our form, through the unions' tags.
5. A checked map dumped and checked again is unchanged (resolved.yaml is a fixed point).
"""

import copy
import json
import re
import typing
from pathlib import Path

import jsonschema
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel
from test_mapfile import BASE, _paths

from descswarm_geo import MapError
from descswarm_geo.mapfile import apply_overrides, load_map
from descswarm_geo.spec import MapSpec, json_schema, validate

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(p for p in (ROOT / "maps").glob("*.yaml") if not p.name.startswith("."))
MINIMAL = {"domain": {"bounds": [[0, 0], [10, 5]], "resolution": 0.5},
           "agents": [{"position": [1, 1], "descriptor": {"type": "gaussian", "sigma": 1.0}}]}


def _models(tp, seen):
    """Every pydantic model reachable from the annotation ``tp``."""
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        if tp in seen:
            return
        seen.add(tp)
        for f in tp.model_fields.values():
            _models(f.annotation, seen)
            for m in f.metadata:
                _models(m, seen)
        return
    for arg in typing.get_args(tp):
        _models(arg, seen)


# ------------------------------------------------------------ 1. defaults
def test_defaults_are_the_loaders():
    spec = validate(MINIMAL, file="m.yaml")
    c = spec.controller
    assert spec.version == 1 and spec.name == "m" and spec.seed is None
    assert spec.domain.importance == 1.0
    assert spec.obstacles == [] and c.obstacle is None and c.collision is None
    assert (c.beta, c.weight.kind, c.weight.floor) == (1.0, "clipped", 10.0)
    assert (spec.task.type, spec.task.demand, spec.task.decay) == ("static", 1.0, None)
    assert (spec.sensing.detection, spec.sensing.threshold,
            spec.sensing.occlusion) == (False, 0.5, False)
    s = spec.simulation
    assert (s.dt, s.steps, s.max_speed, s.guard) == (0.01, 2000, None, True)
    assert (s.stop_when.cost_below, s.stop_when.speed_below,
            s.stop_when.patience) == (None, None, 20)
    a = spec.agents[0]
    assert a.heading_deg == 0.0 and a.descriptor.peak == 1.0

    full = apply_overrides(
        MINIMAL,
        {
            "controller.obstacle": {"r": 0.2, "R": 2.0},
            "controller.collision": {},
            "task.type": "dynamic",
            "obstacles": [
                {"movingai": str(ROOT / "maps/data/movingai/pibt2/map/room-64-64-8.map")}
            ],
            "agents[0].random": {"count": 2, "region": {"box": {"min": [0, 0], "max": [5, 5]}}},
        },
    )
    del full["agents"][0]["position"]
    spec = validate(full, file="m.yaml")
    o, col = spec.controller.obstacle, spec.controller.collision
    assert (o.M, o.barrier) == (5.0, "paper")
    assert (col.omega, col.r, col.R, col.D, col.d, col.M, col.alpha, col.barrier) == (
        1.0, 0.3, 1.0, 4.0, 8.0, 100.0, None, "paper")
    assert spec.obstacles[0].cell_size == 1.0
    assert spec.agents[0].random.seed == 0 and spec.agents[0].heading_deg is None
    assert spec.task.model_dump()["decay"] == 0.0


def test_barrier_keys_are_in_the_spec_and_the_schema():
    schema = json.loads(json.dumps(json_schema()))
    defs = schema["$defs"]
    for name in ("ObstacleTermSpec", "CollisionTermSpec"):
        barrier = defs[name]["properties"]["barrier"]
        assert sorted(barrier["enum"]) == ["capped", "paper"] and barrier["default"] == "paper"
    with pytest.raises(
        MapError, match=r"controller\.collision\.barrier: expected one of \['capped', 'paper'\]"
    ):
        validate(apply_overrides(MINIMAL, {"controller.collision.barrier": "soft"}), file="m.yaml")


# ---------------------------------------------------------------- 2. docs
def test_every_key_is_documented():
    doc = (ROOT / "docs" / "map-format.md").read_text()
    seen = set()
    _models(MapSpec, seen)
    assert len(seen) > 20
    def documented(k):  # as `k` or as the last part of a key path, `controller.collision.D`
        return re.search(rf"`(?:[\w\[\]]+\.)*{re.escape(k)}`", doc) is not None

    missing = sorted(
        {f"{m.__name__}.{k}" for m in seen for k in m.model_fields if not documented(k)}
    )
    assert not missing, missing


# -------------------------------------------------------------- 3. schema
def test_schema_is_generated_from_the_spec():
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    body = {k: v for k, v in schema.items() if k not in ("$schema", "$id")}
    assert body == MapSpec.model_json_schema()
    for p in SHIPPED:
        jsonschema.validate(yaml.safe_load(p.read_text()), schema)


BAD = st.sampled_from([None, "text", -1, 0, 0.5, 2.5, float("nan"), [], {}, [1, 2], True, {"x": 1}])


@settings(
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    deadline=None,
    max_examples=60,
)
@given(data=st.data())
def test_what_the_schema_rejects_the_loader_rejects(tmp_path_factory, data):
    raw = copy.deepcopy(BASE)
    path = data.draw(st.sampled_from(_paths(raw)), label="path")
    raw = apply_overrides(raw, {path: data.draw(BAD, label="value")})
    try:
        jsonschema.validate(raw, json_schema())
    except jsonschema.ValidationError:
        p = tmp_path_factory.mktemp("s") / "m.yaml"
        p.write_text(yaml.safe_dump(raw))
        with pytest.raises(MapError):
            load_map(p, check_memory=False)


# ------------------------------------------------------- 4. error locations
@pytest.mark.parametrize(
    "path, value, message",
    [
        (
            "agents[0].descriptor.type",
            "foo",
            (
                "agents[0].descriptor.type: expected one of "
                "['gaussian', 'sigmoid', 'sigmoid_fov'], got 'foo'"
            ),
        ),
        ("agents[0].descriptor", 3, "agents[0].descriptor: expected a mapping with a type, got 3"),
        (
            "obstacles[1]",
            {"circle": {"center": [1, 1], "radius": 1}, "box": {"min": [0, 0], "max": [1, 1]}},
            (
                "obstacles[1]: expected exactly one of ['polygon', 'circle', 'box', 'sphere', "
                "'geojson', 'occupancy', 'movingai', 'mesh'], got ['circle', 'box']"
            ),
        ),
        (
            "obstacles[1].colour",
            1,
            ("obstacles[1].colour: unknown key; expected one of "
             "['circle', 'known', 'motion', 'name']"),
        ),
        (
            "agents[2].random.sweep_seed",
            3,
            "agents[2].random.sweep_seed: unknown key; expected one of ['count', 'region', 'seed']",
        ),
        (
            "agents[2].random.region",
            {"sphere": {"center": [1, 1, 1], "radius": 1}},
            "agents[2].random.region.sphere: a sphere region needs a 3-D domain",
        ),
        ("task.demand[0].value", -2, "task.demand[0].value: must be >= 0, got -2 (eq. 1)"),
        (
            "task.demand",
            "lots",
            "task.demand: expected a number >= 0 or a list of regions with values, got 'lots'",
        ),
        ("controller.obstacle.R", -1, "controller.obstacle.R: must be > 0, got -1 (eq. 9)"),
        (
            "controller.collision.omega",
            0,
            "controller.collision.omega: must be > 0, got 0 (eq. 16)",
        ),
        (
            "agents[0].position",
            [1, 2, 3],
            "agents[0].position: expected 2 coordinates (the domain is 2-D), got 3",
        ),
        ("agents[0].position[1]", "x", "agents[0].position[1]: expected a number, got 'x'"),
        (
            "obstacles[2].box.min",
            [1, 8, 0],
            "obstacles[2].box.min: expected 2 coordinates (the domain is 2-D)",
        ),
        (
            "domain.bounds",
            [[0, 0], [1, 1, 1]],
            "domain.bounds[1]: expected 2 coordinates (the domain is 2-D), got 3",
        ),
        ("seed", -1, "seed: must be >= 0, got -1"),
        ("agents", [], "agents: expected a non-empty list of agents, got a list of 0"),
    ],
)
def test_messages_name_the_key_path(path, value, message):
    with pytest.raises(MapError) as info:
        validate(apply_overrides(BASE, {path: value}), file="maps/x.yaml")
    assert str(info.value).startswith(f"maps/x.yaml: {message}"), str(info.value)


def test_every_mistake_is_reported_one_per_line():
    raw = apply_overrides(
        BASE, {"controller.beta": -1, "sensing.colour": 1, "simulation.dt": "fast"}
    )
    with pytest.raises(MapError) as info:
        validate(raw, file="m.yaml")
    lines = str(info.value).splitlines()
    assert lines == ["m.yaml: controller.beta: must be > 0, got -1 (eq. 2)",
                     ("m.yaml: sensing.colour: unknown key; "
                      "expected one of ['detection', 'occlusion', 'threshold']"),
                     "m.yaml: simulation.dt: expected a number, got 'fast'"]


def test_a_validation_error_never_escapes():
    """pydantic's own error type never reaches a caller: it is always a MapError."""
    for raw in ({}, {"agents": None}, {"agents": [{}]}, {"agents": [[]]},
                {"domain": [], "agents": [1]}):
        with pytest.raises(MapError):
            validate(raw, file="m.yaml")


# ---------------------------------------------------------- 5. fixed point
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_dump_checks_to_itself(path):
    spec = validate(yaml.safe_load(path.read_text()), file=str(path))
    dumped = spec.model_dump()
    again = validate(yaml.safe_load(yaml.safe_dump(dumped)), file="/elsewhere/resolved.yaml")
    assert again.model_dump() == dumped
