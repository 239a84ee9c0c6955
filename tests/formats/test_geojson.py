"""Tests of :mod:`descswarm_geo.formats.geojson` on the WRLD Westport House plans.

The projection is checked against straight-line (chord) distances between
points on the WGS 84 ellipsoid, computed here from geodetic to Earth-centred
coordinates; at building scale the chord equals the geodesic to ~1e-12.
"""

import collections
import json
import math
from pathlib import Path

import numpy as np
import pytest

from descswarm_geo.errors import MapError
from descswarm_geo.formats.geojson import MEAN_EARTH_RADIUS, TangentPlane, read_geojson

PLANS = Path(__file__).resolve().parents[1] / "data/realmaps/floorplans/wrld-indoor-maps-api"
FLOOR = PLANS / "examples/westport-house/westport-house-floor-1.geojson"
OUTLINE = PLANS / "examples/westport-house-outline.geojson"
CRS84 = {"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}}


def ecef(lonlat):
    """WGS 84 geodetic (lon, lat) degrees at height 0 to Earth-centred x, y, z metres."""
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    lon, lat = np.radians(lonlat[:, 0]), np.radians(lonlat[:, 1])
    n = a / np.sqrt(1 - e2 * np.sin(lat) ** 2)
    return np.column_stack(
        [n * np.cos(lat) * np.cos(lon), n * np.cos(lat) * np.sin(lon), n * (1 - e2) * np.sin(lat)]
    )


def lonlat_of(path):
    doc = json.loads(path.read_text())
    return [np.array(f["geometry"]["coordinates"][0], dtype=float) for f in doc["features"]]


def write(tmp_path, doc, name="plan.geojson"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def feature(coords, kind="Polygon", **props):
    return {
        "type": "Feature",
        "properties": props,
        "geometry": {"type": kind, "coordinates": coords},
    }


SQUARE = [[[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]]
BOWTIE = [[[0, 0], [2, 2], [2, 0], [0, 2], [0, 0]]]


# ------------------------------------------------------------------ real plans
def test_floor_plan_has_88_polygons_in_crs84():
    m = read_geojson(FLOOR)
    assert len(m.polygons) == 88
    assert all(p.geom_type == "Polygon" and p.is_valid for p in m.polygons)
    assert m.crs == "urn:ogc:def:crs:OGC:1.3:CRS84"
    assert m.skipped == {}
    kinds = collections.Counter(p["type"] for p in m.properties)
    assert kinds == {
        "wall": 44,
        "window": 21,
        "door": 11,
        "stairs": 6,
        "elevator": 5,
        "building_outline": 1,
    }
    # names: properties.name is null everywhere, so properties.id is used
    assert m.names[:3] == ("201", "207", "208") and len(set(m.names)) == 88
    plane = m.tangent_plane
    assert isinstance(plane, TangentPlane) and plane.earth == "wgs84"
    assert math.isclose(plane.lat0, 56.46, abs_tol=0.01)
    assert "lon0=" in m.projection and "lat0=" in m.projection
    # Centred on the bbox: bounds are symmetric about 0, ~59 m x 63 m.
    np.testing.assert_allclose(m.bounds[0], -m.bounds[1], atol=1e-6)
    assert 55 < m.bounds[1, 0] - m.bounds[0, 0] < 65 and 60 < m.bounds[1, 1] - m.bounds[0, 1] < 66


def test_outline_and_floor_share_a_frame():
    """The outline read in the floor's tangent plane overlaps the floor's own outline."""
    floor = read_geojson(FLOOR)
    outline = read_geojson(OUTLINE, tangent_plane=floor.tangent_plane)
    assert len(outline.polygons) == 1 and outline.names == ("101",)
    assert outline.tangent_plane is floor.tangent_plane
    a, b = outline.polygons[0], floor.polygons[0]
    assert a.intersection(b).area / a.union(b).area > 0.9
    shell = b.buffer(0.5)
    assert all(shell.contains(p) for p in floor.polygons[1:])


def test_projection_error_below_1e4_against_the_ellipsoid():
    """Tangent-plane distances agree with WGS 84 chord distances to < 0.01 %.

    Every pair of outline vertices (up to ~70 m apart) is checked.
    """
    m = read_geojson(OUTLINE)
    ring = lonlat_of(OUTLINE)[0]
    xy = m.tangent_plane.forward(ring)
    np.testing.assert_allclose(np.asarray(m.polygons[0].exterior.coords), xy)
    true = np.linalg.norm(ecef(ring)[:, None] - ecef(ring)[None], axis=-1)
    flat = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    far = true > 1.0
    assert np.max(np.abs(flat[far] / true[far] - 1)) < 1e-4


def test_sphere_option_is_the_mean_radius_formula():
    """earth='sphere': x = R (lon - lon0) cos(lat0), y = R (lat - lat0), radians, R = 6371008.8
    m."""
    m = read_geojson(OUTLINE, earth="sphere")
    ring = lonlat_of(OUTLINE)[0]
    lon0, lat0 = m.tangent_plane.lon0, m.tangent_plane.lat0
    expected = np.column_stack(
        [
            MEAN_EARTH_RADIUS * np.radians(ring[:, 0] - lon0) * math.cos(math.radians(lat0)),
            MEAN_EARTH_RADIUS * np.radians(ring[:, 1] - lat0),
        ]
    )
    np.testing.assert_allclose(np.asarray(m.polygons[0].exterior.coords), expected, atol=1e-9)
    # At latitude 56.5 the sphere is 0.34 % short in x (documented).
    true = np.linalg.norm(ecef(ring)[:, None] - ecef(ring)[None], axis=-1)
    flat = np.linalg.norm(expected[:, None] - expected[None], axis=-1)
    far = true > 1.0
    assert 1e-3 < np.max(np.abs(flat[far] / true[far] - 1)) < 5e-3


def test_tangent_plane_round_trip():
    plane = TangentPlane.about(-2.97, 56.46)
    lonlat = np.array([[-2.97, 56.46], [-2.9701, 56.4602]])
    np.testing.assert_allclose(plane.inverse(plane.forward(lonlat)), lonlat, atol=1e-12)
    np.testing.assert_allclose(plane.forward(lonlat)[0], [0.0, 0.0])


# ------------------------------------------------------------------ units
def test_metres_file_with_a_projected_crs(tmp_path):
    doc = {
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}},
        "features": [
            feature(SQUARE, name="desk"),
            feature([[[10, 10], [12, 10], [12, 11], [10, 10]]]),
        ],
    }
    m = read_geojson(write(tmp_path, doc))
    assert m.tangent_plane is None and "metres" in m.projection
    assert m.crs == "urn:ogc:def:crs:EPSG::3857"
    assert m.polygons[0].area == 12.0
    assert m.names == ("desk", "features[1]")
    np.testing.assert_array_equal(m.bounds, [[0, 0], [12, 11]])


def test_out_of_range_coordinates_without_crs_are_metres(tmp_path):
    big = [[[0, 0], [400, 0], [400, 300], [0, 0]]]
    m = read_geojson(write(tmp_path, feature(big)))
    assert m.tangent_plane is None and m.polygons[0].area == 60000.0


def test_small_metric_plan_without_crs_needs_the_override(tmp_path):
    """RFC 7946: no crs + coordinates in lon/lat range means degrees; 'metres' overrides."""
    path = write(tmp_path, feature(SQUARE))
    assert read_geojson(path).tangent_plane is not None  # read as degrees: ~445 km wide
    m = read_geojson(path, coordinates="metres")
    assert m.tangent_plane is None and m.polygons[0].area == 12.0


@pytest.mark.parametrize(
    "name",
    [
        "urn:ogc:def:crs:OGC:1.3:CRS84",
        "EPSG:4326",
        "urn:ogc:def:crs:EPSG::4326",
        "http://www.opengis.net/def/crs/OGC/1.3/CRS84",
    ],
)
def test_crs_names_for_lonlat(tmp_path, name):
    doc = {
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": name}},
        "features": [feature([[[1, 50], [1.001, 50], [1.001, 50.001], [1, 50]]])],
    }
    m = read_geojson(write(tmp_path, doc))
    assert m.tangent_plane is not None
    assert math.isclose(m.polygons[0].area, 0.5 * 71.7 * 111.2, rel_tol=0.01)


def test_lonlat_out_of_range_is_an_error(tmp_path):
    doc = {
        "type": "Feature",
        "properties": {},
        "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [200, 0], [0, 1], [0, 0]]]},
    }
    doc["crs"] = CRS84
    with pytest.raises(MapError, match=r"longitude in \[-180, 180\]"):
        read_geojson(write(tmp_path, doc))


# ------------------------------------------------------------------ structure
def test_multipolygon_collections_and_skipped_geometries(tmp_path):
    multi = [SQUARE, [[[10, 0], [11, 0], [11, 1], [10, 0]]]]
    doc = {
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": "local"}},
        "features": [
            feature(multi, "MultiPolygon", name="shelves"),
            feature([1, 2], "Point"),
            {"type": "Feature", "properties": None, "geometry": None},
            {
                "type": "Feature",
                "id": "col",
                "properties": {},
                "geometry": {
                    "type": "GeometryCollection",
                    "geometries": [
                        {"type": "LineString", "coordinates": [[0, 0], [1, 1]]},
                        {"type": "Polygon", "coordinates": [[[20, 0], [21, 0], [21, 1], [20, 0]]]},
                        {"type": "Polygon", "coordinates": []},
                    ],
                },
            },
        ],
    }
    m = read_geojson(write(tmp_path, doc))
    assert [p.geom_type for p in m.polygons] == ["MultiPolygon", "Polygon"]
    assert m.names == ("shelves", "col[1]")
    assert m.skipped == {"Point": 1, "null": 1, "LineString": 1, "empty": 1}


def test_bare_geometry_and_duplicate_names(tmp_path):
    bare = {"type": "Polygon", "coordinates": SQUARE}
    m = read_geojson(write(tmp_path, bare), coordinates="metres")
    assert m.names == ("geometry",) and m.properties == ({},)
    doc = {
        "type": "FeatureCollection",
        "features": [feature(SQUARE, name="wall"), feature(SQUARE, name="wall")],
    }
    m = read_geojson(write(tmp_path, doc), coordinates="metres")
    assert m.names == ("wall", "wall#2")


def test_hole_is_kept_and_third_coordinate_ignored(tmp_path):
    rings = [
        [[0, 0, 5], [10, 0, 5], [10, 10, 5], [0, 10, 5], [0, 0, 5]],
        [[2, 2], [2, 4], [4, 4], [4, 2], [2, 2]],
    ]
    m = read_geojson(write(tmp_path, feature(rings)), coordinates="metres")
    assert m.polygons[0].area == 96.0 and not m.polygons[0].has_z


# ------------------------------------------------------------------ errors
def test_invalid_polygon_names_the_feature_and_the_reason(tmp_path):
    doc = {"type": "FeatureCollection", "features": [feature(SQUARE), feature(BOWTIE)]}
    path = write(tmp_path, doc)
    with pytest.raises(MapError) as info:
        read_geojson(path, coordinates="metres")
    message = str(info.value)
    assert message.startswith(f"{path}: features[1].geometry: invalid Polygon: ")
    assert "Self-intersection" in message


def test_invalid_lonlat_polygon_in_a_real_plan(tmp_path):
    """Westport floor 1 with one wall turned into a bow-tie: error names features[5]."""
    doc = json.loads(FLOOR.read_text())
    ring = doc["features"][5]["geometry"]["coordinates"][0]
    ring[1], ring[2] = ring[2], ring[1]
    path = write(tmp_path, doc)
    with pytest.raises(MapError, match=r"features\[5\]\.geometry: invalid Polygon: Self-inter"):
        read_geojson(path)


@pytest.mark.parametrize(
    "doc, words",
    [
        (feature([[[0, 0], [1, 0], [1, 1], [0, 1]]]), "ring is not closed"),
        (feature([[[0, 0], [1, 0], [0, 0]]]), "at least 4 positions"),
        (feature([[[0, 0], [1, "a"], [1, 1], [0, 0]]]), "numeric positions"),
        (feature([[[0, 0], [1], [1, 1], [0, 0]]]), "at least 2 numbers"),
        (feature([[[0, 0], [1, True], [1, 1], [0, 0]]]), "numeric positions"),
        (feature("nope"), "list of linear rings"),
        (feature([SQUARE, "x"], "MultiPolygon"), "coordinates[1]"),
        ({"type": "Feature", "properties": 3, "geometry": None}, "properties: expected an object"),
        ({"type": "FeatureCollection", "features": {}}, "features: expected a list"),
        ({"type": "FeatureCollection", "features": [3]}, "features[0]: expected a GeoJSON object"),
        ({"type": "Polygonn", "coordinates": SQUARE}, "type: expected a GeoJSON type"),
        ({"type": "GeometryCollection", "geometries": 1}, "geometries: expected a list"),
        (
            {"type": "FeatureCollection", "features": [feature([1, 2], "Point")]},
            "no Polygon or MultiPolygon",
        ),
        ({"type": "FeatureCollection", "crs": 5, "features": [feature(SQUARE)]}, "crs: expected"),
        ([1, 2], "expected a GeoJSON object"),
    ],
)
def test_malformed_documents(tmp_path, doc, words):
    path = write(tmp_path, doc)
    with pytest.raises(MapError) as info:
        read_geojson(path, coordinates="metres")
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert words in message, message


def test_bad_json_and_missing_file(tmp_path):
    path = tmp_path / "broken.geojson"
    path.write_text('{"type": "FeatureCollection", "features": [')
    with pytest.raises(MapError, match=r"broken.geojson: invalid JSON at line 1, column"):
        read_geojson(path)
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(MapError, match="broken.geojson: "):
        read_geojson(path)
    with pytest.raises(MapError, match="file not found"):
        read_geojson(tmp_path / "none.geojson", where="maps/x.yaml: obstacles[0].geojson")


def test_bad_options():
    with pytest.raises(ValueError, match="coordinates"):
        read_geojson(FLOOR, coordinates="feet")
    with pytest.raises(ValueError, match="earth"):
        read_geojson(FLOOR, earth="moon")
