"""GeoJSON missions without a ``domain``: the plan's projected extent plus a margin, and
``descswarm info`` saying what that extent and the projection are."""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from descswarm_geo import MapError
from descswarm_geo.cli import main
from descswarm_geo.formats.geojson import read_geojson
from descswarm_geo.mapfile import load_map, plan_domain, plan_resolution

ROOT = Path(__file__).resolve().parents[1]
WESTPORT = ROOT / "maps" / "geojson_floor.yaml"
FLOOR = (ROOT / "maps/data/floorplans/wrld-indoor-maps-api/examples/westport-house/"
         "westport-house-floor-1.geojson")


def _room(tmp_path):
    """A 10 x 4 m room in metres (a crs that is not lon/lat): walls and a block."""
    walls = [[[0, 0], [10, 0], [10, 4], [0, 4], [0, 0]],
             [[0.2, 0.2], [0.2, 3.8], [9.8, 3.8], [9.8, 0.2], [0.2, 0.2]]]
    block = [[[4, 1], [5, 1], [5, 2], [4, 2], [4, 1]]]
    doc = {
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": "EPSG:3857"}},
        "features": [
            {"type": "Feature", "properties": {"name": "walls"},
             "geometry": {"type": "Polygon", "coordinates": walls}},
            {"type": "Feature", "properties": {"name": "block"},
             "geometry": {"type": "Polygon", "coordinates": block}},
        ],
    }
    plan = tmp_path / "room.geojson"
    plan.write_text(json.dumps(doc))
    mission = {
        "obstacles": [{"geojson": "room.geojson"}],
        "agents": [{"position": [2, 2], "descriptor": {"type": "gaussian", "sigma": 0.5}},
                   {"position": [7, 2], "descriptor": {"type": "gaussian", "sigma": 0.5}}],
        "controller": {"obstacle": {"r": 0.05, "R": 0.3, "M": 5.0}},
        "simulation": {"dt": 0.05, "steps": 2},
    }
    path = tmp_path / "room.yaml"
    path.write_text(yaml.safe_dump(mission))
    return path, mission


def test_margin_and_resolution_rule():
    """max(1, 5 % of the longer side) on every side; the longer side / 100, rounded down to
    1, 2 or 5 x 10^k."""
    lo, hi = plan_domain([0.0, 0.0], [10.0, 4.0])
    assert lo.tolist() == [-1.0, -1.0] and hi.tolist() == [11.0, 5.0]  # 5 % of 10 < 1
    lo, hi = plan_domain([0.0, 0.0], [40.0, 100.0])
    assert lo.tolist() == [-5.0, -5.0] and hi.tolist() == [45.0, 105.0]  # 5 % of 100
    assert plan_resolution([-1.0, -1.0], [11.0, 5.0]) == 0.1  # 12 / 100 = 0.12
    assert plan_resolution([0.0, 0.0], [66.0, 70.0]) == 0.5  # 0.7
    assert plan_resolution([0.0, 0.0], [300.0, 1.0]) == 2.0  # 3
    assert plan_resolution([0.0, 0.0], [1000.0, 1.0]) == 10.0


def test_metric_plan_without_domain_takes_its_extent_plus_the_margin(tmp_path):
    path, mission = _room(tmp_path)
    sc = load_map(path)
    assert sc.grid.lo.tolist() == [-1.0, -1.0] and sc.grid.hi.tolist() == [11.0, 5.0]
    assert sc.grid.resolution == 0.1 and sc.grid.shape == (120, 60)
    assert sc.resolved["domain"]["bounds"] == [[-1.0, -1.0], [11.0, 5.0]]
    # a given resolution is kept; given bounds get the rule's resolution
    data = copy.deepcopy(mission)
    data["domain"] = {"resolution": 0.5}
    path.write_text(yaml.safe_dump(data))
    assert load_map(path).grid.shape == (24, 12)
    data["domain"] = {"bounds": [[-2, -2], [18, 6]]}
    path.write_text(yaml.safe_dump(data))
    assert load_map(path).grid.resolution == 0.2  # 20 / 100
    # with no plan and no raster the domain is still required
    data = copy.deepcopy(mission)
    data["obstacles"] = [{"circle": {"center": [5, 2], "radius": 1}}]
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(MapError, match=r"domain.bounds: missing required key .*geojson"):
        load_map(path)


def test_lonlat_plan_mission_without_domain_runs_and_info_prints_the_extent(tmp_path, capsys):
    data = yaml.safe_load(WESTPORT.read_text())
    del data["domain"]
    data["obstacles"][0]["geojson"] = str(FLOOR)
    data["simulation"]["steps"] = 2
    path = tmp_path / "floor.yaml"
    path.write_text(yaml.safe_dump(data))
    plan = read_geojson(FLOOR)
    lo, hi = plan_domain(*plan.bounds)

    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-plots", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["steps"] == 2
    resolved = yaml.safe_load((out / "resolved.yaml").read_text())
    assert np.array_equal(resolved["domain"]["bounds"], [lo.tolist(), hi.tolist()])
    assert resolved["domain"]["resolution"] == 0.5

    assert main(["info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["bounds"] == [lo.tolist(), hi.tolist()]
    (entry,) = info["plans"]
    assert entry["obstacle"] == "obstacles[0]" and entry["extent"] == plan.bounds.tolist()
    assert entry["projection"] == plan.projection and "WGS 84 radii of curvature" in plan.projection
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    mm = [[round(c, 3) for c in corner] for corner in plan.bounds.tolist()]
    assert f"plan_extent: {mm} (obstacles[0]: {FLOOR})" in text
    assert "projection: equirectangular tangent plane about lon0=-2.97839" in text

    # a bare plan: its extent, projection and the domain a map of it would get
    assert main(["info", str(FLOOR), "--json"]) == 0
    bare = json.loads(capsys.readouterr().out)
    assert bare["plans"][0]["extent"] == plan.bounds.tolist()
    assert bare["default_bounds"] == [lo.tolist(), hi.tolist()]
    assert bare["default_resolution"] == 0.5
