"""Bounded parsing: duplicate keys, deep nesting, alias bombs and recursive aliases in every
reader (map YAML, ROS map YAML, GeoJSON, --set values, the sweep planner) end in a MapError
that names the file and key path, exit 2 and no traceback."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from test_mapfile import BASE

from descswarm_geo.cli import main
from descswarm_geo.errors import MapError
from descswarm_geo.formats.geojson import MAX_JSON_DEPTH, read_geojson
from descswarm_geo.formats.ros import read_ros_map
from descswarm_geo.mapfile import load_map, read_raw
from descswarm_geo.overrides import parse_overrides
from descswarm_geo.safeyaml import MAX_DEPTH, MAX_NODES, load

ROOT = Path(__file__).resolve().parents[1]
MAP_TEXT = yaml.safe_dump(BASE, sort_keys=False)


def laughs(levels=9, width=10):
    """A billion-laughs document: ``width ** levels`` values from a few hundred bytes."""
    lines = ["l0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, levels + 1):
        lines.append(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


def deep_list(n):
    return "[" * n + "]" * n


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def cli(argv, capsys):
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


# ----------------------------------------------------------------- the loader
@pytest.mark.parametrize("text, message", [
    ("a: 1\na: 2\n", "m.yaml: a: duplicate key (line 2)"),
    ("a:\n  b: 1\n  c: 2\n  b: 3\n", "m.yaml: a.b: duplicate key (line 4)"),
    ("a:\n  - {x: 1, x: 2}\n", "m.yaml: a[0].x: duplicate key (line 2)"),
    ("a: &a [*a]\n", "m.yaml: an alias refers to itself"),
    ("a: &a {b: [1, *a]}\n", "m.yaml: an alias refers to itself"),
    (laughs(), f"m.yaml: expands to more than {MAX_NODES:,} nodes"),
    ("a: " + deep_list(MAX_DEPTH + 5), f"nested deeper than {MAX_DEPTH} levels"),
    ("a: " + "{b: " * 5000 + "1" + "}" * 5000, f"nested deeper than {MAX_DEPTH} levels"),
    ("- " * 3000 + "x\n", f"nested deeper than {MAX_DEPTH} levels"),
    ("{" * 3000 + "a: 1" + "}: 1" * 3000 + "\n", f"nested deeper than {MAX_DEPTH} levels"),
    ("? " * 3000 + "x\n", f"nested deeper than {MAX_DEPTH} levels"),
])
def test_bounded_loader_refuses(text, message):
    with pytest.raises(MapError) as info:
        load(text, where="m.yaml")
    assert message in str(info.value)


def test_aliases_chained_past_the_depth_limit_are_refused():
    """Each alias is shallow, but the tree they expand to is MAX_DEPTH + 50 levels deep."""
    lines = ["a0: &a0 [1]"] + [f"a{i}: &a{i} [*a{i - 1}]" for i in range(1, MAX_DEPTH + 50)]
    with pytest.raises(MapError, match="through aliases"):
        load("\n".join(lines), where="m.yaml")


def test_loader_keeps_what_safe_load_gives_for_ordinary_yaml():
    text = MAP_TEXT + "extra: &e {x: [1, 2.5, null, true]}\nagain: *e\nmerged: {<<: *e, y: 1}\n"
    assert load(text) == yaml.safe_load(text)
    assert load("") is None


def test_depth_at_the_limit_is_accepted():
    assert load("a: " + deep_list(MAX_DEPTH - 2))["a"] is not None


# ------------------------------------------------------------------- map files
@pytest.mark.parametrize("extra, key", [
    ("controller:\n  beta: 3.0\n", "controller: duplicate key"),
    ("name: again\n", "name: duplicate key"),
])
def test_duplicate_top_level_key_in_a_map(tmp_path, capsys, extra, key):
    p = write(tmp_path, "dup.yaml", MAP_TEXT + extra)
    with pytest.raises(MapError, match=f"dup.yaml: {key}"):
        read_raw(p)
    code, err = cli(["validate", p], capsys)
    assert code == 2 and f"dup.yaml: {key}" in err


def test_duplicate_nested_key_in_a_map(tmp_path):
    text = MAP_TEXT.replace("  beta: 1.0\n", "  beta: 1.0\n  beta: 2.0\n")
    assert text != MAP_TEXT
    with pytest.raises(MapError, match=r"x.yaml: controller.beta: duplicate key \(line \d+\)"):
        load_map(write(tmp_path, "x.yaml", text), check_memory=False)


def test_deep_list_in_a_map_is_a_clean_error(tmp_path, capsys):
    p = write(tmp_path, "deep.yaml", MAP_TEXT + "obstacles2: " + deep_list(50_000) + "\n")
    code, err = cli(["validate", p], capsys)
    assert code == 2 and "deep.yaml: obstacles2" in err and "nested deeper than" in err


def test_validate_reports_every_file_independently(tmp_path, capsys):
    good = write(tmp_path, "good.yaml", MAP_TEXT)
    deep = write(tmp_path, "deep.yaml", "a: " + deep_list(100_000))
    bomb = write(tmp_path, "bomb.yaml", MAP_TEXT + laughs())
    dup = write(tmp_path, "dup.yaml", MAP_TEXT + "version: 1\n")
    code = main(["validate", str(deep), str(bomb), str(good), str(dup)])
    captured = capsys.readouterr()
    assert code == 2
    assert f"{good}: ok" in captured.out
    for p in (deep, bomb, dup):
        assert f"{p}:" in captured.err
    assert "Traceback" not in captured.err


def test_run_refuses_a_bomb_before_the_simulation(tmp_path, capsys):
    p = write(tmp_path, "bomb.yaml", MAP_TEXT + laughs())
    code, err = cli(["run", p, "--out", tmp_path / "out", "--quiet", "--no-plots"], capsys)
    assert code == 2 and "bomb.yaml: expands to more than" in err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------- --set values
@pytest.mark.parametrize("value, message", [
    ("&a [*a]", "--set controller.beta: an alias refers to itself"),
    ("{a: 1, a: 2}", "--set controller.beta: a: duplicate key"),
    (deep_list(10_000), "--set controller.beta: "),
])
def test_hostile_set_values(value, message):
    with pytest.raises(MapError) as info:
        parse_overrides([f"controller.beta={value}"])
    assert str(info.value).startswith(message)


def test_recursive_set_alias_at_the_cli(tmp_path, capsys):
    p = write(tmp_path, "m.yaml", MAP_TEXT)
    code, err = cli(["run", p, "--set", "controller.beta=&a [*a]", "--quiet"], capsys)
    assert code == 2 and "--set controller.beta: an alias refers to itself" in err


def test_set_value_bomb_at_the_cli(tmp_path, capsys):
    p = write(tmp_path, "m.yaml", MAP_TEXT)
    bomb = "{" + laughs().replace("\n", ", ").rstrip(", ") + "}"
    code, err = cli(["run", p, "--set", f"name={bomb}", "--quiet"], capsys)
    assert code == 2 and "--set name: expands to more than" in err


# ------------------------------------------------------------------- ROS map YAML
def test_ros_yaml_deep_and_duplicate(tmp_path):
    deep = write(
        tmp_path, "deep.yaml", "image: m.pgm\nresolution: 0.1\norigin: " + deep_list(20_000)
    )
    with pytest.raises(MapError, match=r"deep.yaml: origin\[0\].*nested deeper than"):
        read_ros_map(deep)
    dup = write(tmp_path, "dup.yaml", "image: m.pgm\nresolution: 0.1\nresolution: 0.2\n")
    with pytest.raises(MapError, match="dup.yaml: resolution: duplicate key"):
        read_ros_map(dup)
    bomb = write(tmp_path, "bomb.yaml", "image: m.pgm\n" + laughs())
    with pytest.raises(MapError, match="bomb.yaml: expands to more than"):
        read_ros_map(bomb)


def test_ros_yaml_deep_through_a_map_names_both_files(tmp_path, capsys):
    write(tmp_path, "ros.yaml", "image: m.pgm\nresolution: 0.1\norigin: " + deep_list(20_000))
    m = write(
        tmp_path,
        "m.yaml",
        "version: 1\nobstacles:\n  - occupancy: ros.yaml\n"
        "agents:\n  - position: [1, 1]\n    descriptor: {type: gaussian, sigma: 1.0}\n",
    )
    code, err = cli(["validate", m], capsys)
    assert code == 2 and "m.yaml: obstacles[0].occupancy" in err and "ros.yaml" in err
    assert "nested deeper than" in err


# ------------------------------------------------------------------- GeoJSON
def test_geojson_deep_arrays_and_objects(tmp_path):
    deep = write(
        tmp_path,
        "deep.geojson",
        '{"type": "FeatureCollection", "features": ' + deep_list(200_000) + "}",
    )
    with pytest.raises(MapError, match=f"deep.geojson: JSON nested deeper than {MAX_JSON_DEPTH}"):
        read_geojson(deep)
    objs = write(tmp_path, "objs.geojson", '{"a": ' * 100_000 + "1" + "}" * 100_000)
    with pytest.raises(MapError, match="objs.geojson: JSON nested deeper than"):
        read_geojson(objs)


def test_geojson_brackets_inside_strings_do_not_count(tmp_path):
    doc = {
        "type": "FeatureCollection",
        "name": "[" * 5000 + '\\"{' * 100,
        "features": [
            {
                "type": "Feature",
                "properties": {"note": "]]]" * 1000},
                "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 0]]]},
            }
        ],
    }
    p = write(tmp_path, "ok.geojson", json.dumps(doc))
    assert len(read_geojson(p, coordinates="metres").polygons) == 1


def test_geojson_deep_through_a_map(tmp_path, capsys):
    write(
        tmp_path,
        "deep.geojson",
        '{"type": "FeatureCollection", "features": ' + deep_list(50_000) + "}",
    )
    m = write(
        tmp_path,
        "m.yaml",
        "version: 1\ndomain: {bounds: [[0, 0], [5, 5]], resolution: 0.5}\n"
        "obstacles:\n  - geojson: deep.geojson\n"
        "agents:\n  - position: [1, 1]\n    descriptor: {type: gaussian, sigma: 1.0}\n",
    )
    code, err = cli(["validate", m], capsys)
    assert code == 2 and "m.yaml: obstacles[0].geojson" in err and "nested deeper than" in err


# ------------------------------------------------------------- under a memory limit
HOSTILE = textwrap.dedent("""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, (1 << 31, 1 << 31))  # 2 GiB of address space
    from descswarm_geo.cli import main
    sys.exit(main(sys.argv[1:]))
""")


def _limited(tmp_path, *argv):
    return subprocess.run(
        [sys.executable, "-c", HOSTILE, *map(str, argv)],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


@pytest.mark.parametrize("command", ["sweep", "validate"])
def test_alias_bomb_under_a_memory_limit(tmp_path, command):
    """The sweep planner used to expand the aliases to 5.5 GB and a MemoryError."""
    p = write(tmp_path, "bomb.yaml", MAP_TEXT + laughs())
    extra = ["--out", tmp_path / "sw", "--seeds", "0..3", "--quiet"] if command == "sweep" else []
    proc = _limited(tmp_path, command, p, *extra)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "bomb.yaml: expands to more than" in proc.stderr and "Traceback" not in proc.stderr


def test_deep_files_of_every_kind_under_a_memory_limit(tmp_path):
    write(tmp_path, "ros.yaml", "image: m.pgm\nresolution: 0.1\norigin: " + deep_list(1_000_000))
    write(tmp_path, "deep.geojson", '{"features": ' + deep_list(1_000_000) + "}")
    agent = "agents:\n  - position: [1, 1]\n    descriptor: {type: gaussian, sigma: 1.0}\n"
    maps = [
        write(tmp_path, "a.yaml", "version: 1\nobstacles:\n  - occupancy: ros.yaml\n" + agent),
        write(
            tmp_path,
            "b.yaml",
            "version: 1\ndomain: {bounds: [[0, 0], [5, 5]], resolution: 0.5}\n"
            "obstacles:\n  - geojson: deep.geojson\n" + agent,
        ),
        write(tmp_path, "c.yaml", MAP_TEXT + "x: " + deep_list(1_000_000)),
    ]
    proc = _limited(tmp_path, "validate", *maps)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    lines = proc.stderr.splitlines()
    assert len(lines) == 3 and all("nested deeper than" in line for line in lines), lines
