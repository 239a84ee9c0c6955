"""Tests of :mod:`descswarm_geo.formats.raster` (occupancy grids to polygons).

The oracle is the plain union of one shapely box per occupied cell, built
here from the documented cell formula; regions are counted with
``scipy.ndimage.label`` (4-connectivity).
"""

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given
from scipy import ndimage
from shapely import affinity
from strategies import occupancy_grids, raster_placements

from descswarm_geo.errors import ConfigError
from descswarm_geo.formats.raster import occupancy_to_polygons, raster_extent

REALMAPS = Path(__file__).resolve().parents[1] / "data" / "realmaps"


def cell_union(grid, resolution=1.0, origin=(0.0, 0.0)):
    """Union of the occupied cells, each from the documented cell formula."""
    height = grid.shape[0]
    x0, y0 = origin
    rows, cols = np.nonzero(grid)
    boxes = shapely.box(
        x0 + cols * resolution,
        y0 + (height - 1 - rows) * resolution,
        x0 + (cols + 1) * resolution,
        y0 + (height - rows) * resolution,
    )
    return shapely.union_all(boxes)


def n_regions(grid):
    return ndimage.label(grid)[1]


# ------------------------------------------------------------------ properties
@given(grid=occupancy_grids(), placement=raster_placements())
def test_exact_polygons_are_the_cell_union(grid, placement):
    """Unsimplified, the polygons partition the occupied cells exactly.

    Proposition: union(polygons) = union(cells) (symmetric difference of area
    0), the areas add up to (#cells) res^2, so the polygons are pairwise
    interior-disjoint; each polygon is valid and there is one per
    4-connected region.
    """
    resolution, origin, _ = placement
    polys = occupancy_to_polygons(grid, resolution=resolution, origin=origin, simplify=False)
    assert len(polys) == n_regions(grid)
    assert all(p.geom_type == "Polygon" and p.is_valid for p in polys)
    cell_area = resolution**2
    expected = cell_union(grid, resolution, origin)
    union = shapely.union_all(polys)
    assert math.isclose(sum(p.area for p in polys), grid.sum() * cell_area, rel_tol=1e-12)
    assert math.isclose(union.area, expected.area, rel_tol=1e-12, abs_tol=1e-12)
    assert union.symmetric_difference(expected).area <= 1e-9 * cell_area
    for a in range(len(polys)):
        for b in range(a + 1, len(polys)):
            assert polys[a].intersection(polys[b]).area <= 1e-12 * cell_area


@given(grid=occupancy_grids(), placement=raster_placements())
def test_simplified_polygons_stay_within_half_a_cell(grid, placement):
    """Simplified polygons are valid, one per region, and within res/2 of the exact ones.

    Proposition: Hausdorff(simplified_k, exact_k) <= res / 2 for every region k
    (measured on boundaries densified to res / 20).
    """
    resolution, origin, yaw = placement
    kw = {"resolution": resolution, "origin": origin, "yaw": yaw}
    exact = occupancy_to_polygons(grid, simplify=False, **kw)
    simple = occupancy_to_polygons(grid, **kw)
    assert len(simple) == len(exact)
    for s, e in zip(simple, exact):
        assert s.is_valid, shapely.is_valid_reason(s)
        d = shapely.hausdorff_distance(s, e, densify=0.05)
        assert d <= resolution / 2 + 1e-9


@given(grid=occupancy_grids(max_rows=6, max_cols=6), placement=raster_placements())
def test_yaw_rotates_the_map_about_the_origin(grid, placement):
    """ROS map_server placement: the map rotates counter-clockwise about origin by yaw."""
    resolution, origin, yaw = placement
    flat = occupancy_to_polygons(grid, resolution=resolution, origin=origin, simplify=False)
    turned = occupancy_to_polygons(
        grid, resolution=resolution, origin=origin, yaw=yaw, simplify=False
    )
    for f, t in zip(flat, turned):
        expected = affinity.rotate(f, yaw, origin=origin, use_radians=True)
        assert t.is_valid
        assert shapely.hausdorff_distance(t, expected) < 1e-9
    extent = raster_extent(grid.shape, resolution=resolution, origin=origin, yaw=yaw)
    frame = affinity.rotate(
        shapely.box(
            origin[0],
            origin[1],
            origin[0] + grid.shape[1] * resolution,
            origin[1] + grid.shape[0] * resolution,
        ),
        yaw,
        origin=origin,
        use_radians=True,
    )
    np.testing.assert_allclose(extent.ravel(), frame.bounds, atol=1e-9)


# ------------------------------------------------------------------ examples
def test_cell_coordinates_follow_the_ros_convention():
    """Cell (r, c) covers x in [x0 + c res, ...], y in [y0 + (H-1-r) res, y0 + (H-r) res]."""
    grid = np.zeros((3, 4), dtype=bool)
    grid[0, 3] = True  # top right
    (poly,) = occupancy_to_polygons(grid, resolution=0.5, origin=(-1.0, 2.0), simplify=False)
    assert poly.bounds == (0.5, 3.0, 1.0, 3.5)


def test_corner_contact_gives_separate_polygons_touching_at_a_point():
    grid = np.array([[1, 0], [0, 1]], dtype=bool)
    polys = occupancy_to_polygons(grid, resolution=1.0, simplify=False)
    assert len(polys) == 2
    assert polys[0].intersection(polys[1]).geom_type == "Point"
    assert polys[0].touches(polys[1])


def test_hole_is_kept():
    grid = np.ones((3, 3), dtype=bool)
    grid[1, 1] = False
    (poly,) = occupancy_to_polygons(grid, resolution=1.0, simplify=False)
    assert len(poly.interiors) == 1
    assert poly.area == 8.0


def test_diagonal_holes_in_one_region_are_two_holes_touching_at_a_point():
    """Two free cells meeting at a corner inside one region: a pinched hole.

    A single ring through the pinch would self-touch (invalid); the trace
    keeps the two free cells apart instead.
    """
    grid = np.ones((4, 4), dtype=bool)
    grid[1, 1] = grid[2, 2] = False
    (poly,) = occupancy_to_polygons(grid, resolution=1.0, simplify=False)
    assert poly.is_valid
    assert len(poly.interiors) == 2
    assert poly.area == 14.0


def test_hole_touching_the_outside_at_a_corner():
    grid = np.array([[1, 1, 0], [1, 0, 1], [1, 1, 1]], dtype=bool)
    (poly,) = occupancy_to_polygons(grid, resolution=1.0, simplify=False)
    assert poly.is_valid
    assert poly.area == 7.0


def test_full_grid_is_one_rectangle_with_four_corners():
    (poly,) = occupancy_to_polygons(np.ones((5, 7), dtype=bool), resolution=0.1, simplify=False)
    assert len(poly.exterior.coords) == 5  # 4 corners, closed
    np.testing.assert_allclose(poly.bounds, (0.0, 0.0, 0.7, 0.5))


def test_empty_grid_gives_no_polygons():
    assert occupancy_to_polygons(np.zeros((4, 3), dtype=bool), resolution=1.0) == []
    assert occupancy_to_polygons(np.zeros((0, 0), dtype=bool), resolution=1.0) == []


def test_polygons_come_in_image_raster_order():
    grid = np.zeros((5, 5), dtype=bool)
    grid[4, 0] = grid[0, 4] = grid[2, 2] = True
    polys = occupancy_to_polygons(grid, resolution=1.0, simplify=False)
    assert [p.bounds for p in polys] == [(4, 4, 5, 5), (2, 2, 3, 3), (0, 0, 1, 1)]


def test_willow_map_is_exact_and_valid():
    """A real SLAM map: hundreds of regions, every one valid, areas exact."""
    from PIL import Image

    path = REALMAPS / "ros/turtlebot_apps/turtlebot_navigation/maps/willow-2010-02-18-0.10.pgm"
    values = np.asarray(Image.open(path))
    occupied = (255 - values.astype(float)) / 255 > 0.65
    polys = occupancy_to_polygons(occupied, resolution=0.1, simplify=False)
    assert len(polys) == n_regions(occupied)
    assert all(p.is_valid for p in polys)
    assert math.isclose(sum(p.area for p in polys), occupied.sum() * 0.01, rel_tol=1e-9)
    simple = occupancy_to_polygons(occupied, resolution=0.1)
    assert all(p.is_valid for p in simple)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"occupied": np.zeros(4, dtype=bool), "resolution": 1.0}, "2-D"),
        ({"occupied": np.zeros((2, 2), dtype=bool), "resolution": 0.0}, "resolution"),
        ({"occupied": np.zeros((2, 2), dtype=bool), "resolution": float("nan")}, "resolution"),
        (
            {"occupied": np.zeros((2, 2), dtype=bool), "resolution": 1, "origin": (0, 0, 0)},
            "origin",
        ),
        ({"occupied": np.zeros((2, 2), dtype=bool), "resolution": 1, "yaw": float("inf")}, "yaw"),
    ],
)
def test_bad_arguments_are_config_errors(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        occupancy_to_polygons(**kwargs)
