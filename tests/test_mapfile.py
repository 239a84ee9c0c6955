"""Map loader: every mistake is a MapError naming the file and the key path."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from descswarm_geo import MapError, ResourceError
from descswarm_geo.mapfile import apply_overrides, load_map, parse_overrides

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "maps").glob("*.yaml"))

BASE = {
    "version": 1,
    "name": "unit",
    "domain": {"bounds": [[0, 0], [20, 10]], "resolution": 0.5},
    "obstacles": [
        {
            "polygon": [[8, 3], [12, 3], [12, 7], [8, 7]],
            "holes": [[[9, 4], [10, 4], [10, 5], [9, 5]]],
            "name": "block",
        },
        {"circle": {"center": [15, 5], "radius": 1.0}},
        {"box": {"min": [1, 8], "max": [2, 9]}},
    ],
    "task": {
        "type": "dynamic",
        "demand": [{"box": {"min": [10, 0], "max": [20, 10]}, "value": 2.0}],
        "decay": 0.05,
    },
    "agents": [
        {
            "position": [1, 5],
            "heading_deg": 90,
            "descriptor": {"type": "gaussian", "peak": 1.0, "sigma": 1.0},
        },
        {
            "position": [1, 3],
            "descriptor": {
                "type": "sigmoid_fov",
                "range": 3.0,
                "steepness": 4.0,
                "fov_deg": 90,
                "angular_steepness": 8.0,
            },
        },
        {
            "random": {"count": 4, "region": {"box": {"min": [0, 0], "max": [5, 7]}}, "seed": 7},
            "descriptor": {"type": "sigmoid", "range": 1.5, "steepness": 5.0},
        },
    ],
    "controller": {
        "beta": 1.0,
        "weight": {"kind": "clipped", "floor": 10.0},
        "obstacle": {"r": 0.2, "R": 2.0, "M": 5.0},
        "collision": {"omega": 1.0, "r": 0.3, "R": 1.0, "D": 4.0, "d": 8.0, "M": 100.0},
    },
    "sensing": {"detection": False},
    "simulation": {"dt": 0.01, "steps": 10, "max_speed": None, "guard": True},
}


def write(tmp_path, data, name="m.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def test_base_map_builds_everything(tmp_path):
    sc = load_map(write(tmp_path, BASE))
    assert sc.n_agents == 6 and len(sc.obstacles) == 3 and sc.grid.shape == (40, 20)
    assert sc.initial_states[0, 2] == pytest.approx(math.pi / 2)
    assert sc.task.kind == "dynamic" and sc.task.decay == 0.05
    field = sc.task.demand_field(sc.grid)
    assert set(np.unique(field)) == {0.0, 2.0}
    assert (
        sc.collision_term.alpha is None and sc.resolved["controller"]["collision"]["alpha"] == 1.0
    )
    # resolved.yaml reloads to the same scenario
    sc2 = load_map(write(tmp_path, sc.resolved, "resolved.yaml"))
    assert np.allclose(sc2.initial_states, sc.initial_states)


def test_random_placement_is_seeded_outside_obstacles(tmp_path):
    p = write(tmp_path, BASE)
    a, b = load_map(p), load_map(p)
    assert np.array_equal(a.initial_states, b.initial_states)
    c = load_map(p, seed=3)
    assert not np.array_equal(a.initial_states[2:], c.initial_states[2:])
    assert np.all(a.obstacles.signed_distance(c.initial_states[:, :2]) >= 0.2)


@pytest.mark.parametrize(
    "path, value, message",
    [
        ("agents[0].descriptor.sigma", -1, "agents[0].descriptor.sigma: must be > 0, got -1"),
        ("agents[1].descriptor.fov_deg", 400, "agents[1].descriptor.fov_deg: must be in (0, 360]"),
        ("agents[0].position", [8.5, 4.5], "agents[0]: agent 0 starts inside an obstacle"),
        ("agents[0].position", [1.0, 3.1], "agents[1]: agents 0 and 1 start 0.1 apart"),
        ("agents[0].position", [30, 3], "agents[0].position: outside the domain"),
        ("domain.resolution", 0, "domain.resolution: must be > 0, got 0"),
        ("domain.bounds", [[0, 0], [0, 10]], "domain.bounds: need min < max"),
        ("domain.colour", "red", "domain.colour: unknown key"),
        (
            "obstacles[1].circle.radius",
            "big",
            "obstacles[1].circle.radius: expected a number, got 'big'",
        ),
        (
            "obstacles[0].polygon",
            [[0, 0], [1, 1]],
            "obstacles[0].polygon: ring needs at least 3 distinct points, got 2",
        ),
        ("obstacles[2]", {"sphere": {"center": [1, 2, 3], "radius": 1}}, "needs a 3-D domain"),
        ("obstacles[2]", {"geojson": "nowhere.geojson"}, "obstacles[2].geojson: file not found"),
        ("controller.obstacle.r", 3.0, "controller.obstacle: need 0 <= r < R (eq. 9)"),
        ("controller.collision.D", 0.5, "controller.collision: need 0 <= r < R <= D < d (eq. 20)"),
        ("controller.weight.kind", "cubic", "controller.weight.kind: expected one of"),
        ("task.type", "roam", "task.type: expected one of"),
        ("task.decay", -1, "task.decay: must be >= 0"),
        ("simulation.steps", 1.5, "simulation.steps: must be an integer"),
        ("simulation.guard", "yes", "simulation.guard: expected true or false"),
        ("sensing.threshold", float("nan"), "sensing.threshold: must be finite"),
        ("version", 2, "version: only version 1 is supported"),
    ],
)
def test_errors_name_file_and_key_path(tmp_path, path, value, message):
    p = write(tmp_path, apply_overrides(BASE, {path: value}))
    with pytest.raises(MapError) as info:
        load_map(p)
    text = str(info.value)
    assert text.startswith(str(p) + ": "), text
    assert message in text, text


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(MapError, match="file not found"):
        load_map(tmp_path / "nope.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("domain: [1, 2\n")
    with pytest.raises(MapError, match=r"bad.yaml: not valid YAML: line \d+, column \d+"):
        load_map(p)
    p.write_text("- 1\n- 2\n")
    with pytest.raises(MapError, match="expected a mapping at the top level"):
        load_map(p)


def test_overrides_parse_and_apply():
    ov = parse_overrides(["controller.beta=2", "agents[0].descriptor.sigma=0.5", "name=x y"])
    assert ov == {"controller.beta": 2, "agents[0].descriptor.sigma": 0.5, "name": "x y"}
    out = apply_overrides(BASE, ov)
    assert out["controller"]["beta"] == 2 and BASE["controller"]["beta"] == 1.0
    with pytest.raises(MapError, match=r"agents\[9\]: no such list entry"):
        apply_overrides(BASE, {"agents[9].position": [1, 1]})
    with pytest.raises(MapError, match="expected key.path=value"):
        parse_overrides(["controller.beta"])


# ----------------------------------------------------- mutation property
def _paths(node, prefix=""):
    """Every key path of a nested map."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            p = f"{prefix}.{k}" if prefix else k
            out.append(p)
            out += _paths(v, p)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            p = f"{prefix}[{i}]"
            out.append(p)
            out += _paths(v, p)
    return out


def _get(node, path):
    from descswarm_geo.overrides import split_path as _split_path

    for part in _split_path(path):
        node = node[part]
    return node


def _delete(node, path):
    from descswarm_geo.overrides import split_path as _split_path

    parts = _split_path(path)
    for part in parts[:-1]:
        node = node[part]
    del node[parts[-1]]


BAD_VALUES = st.sampled_from([None, "text", -1, -1e9, 0, float("nan"), float("inf"), [], {}, [1],
                              True, {"x": 1}, "missing.file"])


def _maps():
    maps = [(Path("unit.yaml"), BASE)]
    for p in SHIPPED:
        maps.append((p, yaml.safe_load(p.read_text())))
    return maps


@settings(
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow], deadline=None
)
@given(data=st.data())
def test_random_mutations_end_in_a_map_error_naming_a_key(tmp_path_factory, data):
    """Dropping keys, wrong types, NaN, negative sizes and broken references:
    every case loads or ends in a MapError whose message starts with the file."""
    source, raw = data.draw(st.sampled_from(_maps()), label="map")
    raw = copy.deepcopy(raw)
    paths = _paths(raw)
    path = data.draw(st.sampled_from(paths), label="path")
    action = data.draw(st.sampled_from(["drop", "set"]), label="action")
    if action == "drop":
        _delete(raw, path)
    else:
        raw = apply_overrides(raw, {path: data.draw(BAD_VALUES, label="value")})
    tmp = tmp_path_factory.mktemp("mut")
    # keep relative references working: write beside the original map
    target = (source.parent / f".mut-{tmp.name}.yaml") if source.is_absolute() else tmp / "m.yaml"
    try:
        target.write_text(yaml.safe_dump(raw))
        try:
            load_map(target, check_memory=False)
        except (MapError, ResourceError) as exc:
            assert str(exc).startswith(str(target) + ": "), str(exc)
    finally:
        target.unlink(missing_ok=True)


def test_geojson_select_and_exclude(tmp_path):
    floor = ROOT / ("tests/data/realmaps/floorplans/wrld-indoor-maps-api/examples/westport-house/"
                    "westport-house-floor-1.geojson")
    data = {"domain": {"bounds": [[-30, -32], [30, 32]], "resolution": 1.0},
            "obstacles": [{"geojson": str(floor), "exclude": {"type": ["building_outline"]}}],
            "agents": [{"position": [29, 31], "descriptor": {"type": "gaussian", "sigma": 1.0}}]}
    assert len(load_map(write(tmp_path, data)).obstacles) == 87
    data["obstacles"][0] = {"geojson": str(floor), "select": {"type": "wall"}}
    assert len(load_map(write(tmp_path, data)).obstacles) == 44
    data["obstacles"][0] = {"geojson": str(floor), "select": {"type": "roof"}}
    with pytest.raises(
        MapError, match=r"obstacles\[0\]: the select / exclude rules leave no feature"
    ):
        load_map(write(tmp_path, data))


def test_an_exponent_yaml_reads_as_text_gets_a_hint(tmp_path):
    """PyYAML (YAML 1.1) reads ``1e-1`` as the string '1e-1': the error says how to write it."""
    text = (Path(__file__).parent.parent / "maps" / "corridor_crossing.yaml").read_text()
    assert "resolution: 0.25" in text
    path = tmp_path / "m.yaml"
    path.write_text(text.replace("resolution: 0.25", "resolution: 25e-2"))
    with pytest.raises(MapError) as err:
        load_map(path)
    msg = str(err.value)
    assert "m.yaml: domain.resolution: expected a number, got '25e-2'" in msg
    assert "with a decimal point and a sign" in msg
    path.write_text(text.replace("resolution: 0.25", "resolution: 2.5e-1"))
    assert load_map(path).grid.step[0] == 0.25
