"""Tests of :mod:`descswarm_geo.formats.movingai` on the MovingAI benchmark maps.

Expected cell counts are counted here straight from the file text.
"""

import collections
import math
import re
from pathlib import Path

import numpy as np
import pytest
import shapely

from descswarm_geo.errors import MapError
from descswarm_geo.formats.movingai import read_movingai

REALMAPS = Path(__file__).resolve().parents[1] / "data" / "realmaps" / "movingai"
RANDOM = REALMAPS / "lacam3/assets/random-32-32-10.map"
SCEN = REALMAPS / "lacam3/assets/random-32-32-10-random-1.scen"
WAREHOUSE = REALMAPS / "pibt2/map/warehouse-20-40-10-2-2.map"
EMPTY = REALMAPS / "pibt2/map/empty-8-8.map"
MAZE = REALMAPS / "pibt2/map/maze-32-32-2.map"
ROOM = REALMAPS / "pibt2/map/room-64-64-8.map"


def terrain_counts(path):
    text = path.read_text()
    body = text.split("\nmap\n", 1)[1]
    return collections.Counter(body.replace("\n", ""))


@pytest.mark.parametrize(
    "path, shape",
    [
        (RANDOM, (32, 32)),
        (MAZE, (32, 32)),
        (ROOM, (64, 64)),
        (WAREHOUSE, (164, 340)),
        (EMPTY, (8, 8)),
    ],
    ids=lambda v: v.name if isinstance(v, Path) else None,
)
def test_benchmark_maps_counts_and_extent(path, shape):
    m = read_movingai(path)
    counts = terrain_counts(path)
    assert m.shape == shape
    assert int(m.occupied.sum()) == sum(counts[c] for c in "@OTW")
    assert int(m.free.sum()) == sum(counts[c] for c in ".GS")
    assert not m.unknown.any()
    np.testing.assert_array_equal(m.bounds, [[0, 0], [shape[1], shape[0]]])
    assert m.origin == (0.0, 0.0, 0.0) and m.resolution == 1.0
    exact = read_movingai(path, simplify=False)
    assert math.isclose(sum(p.area for p in exact.polygons), m.occupied.sum(), rel_tol=1e-12)
    assert all(p.is_valid for p in m.polygons)


def test_warehouse_obstacles_are_all_trees():
    """warehouse-20-40-10-2-2 marks every obstacle 'T' (no '@')."""
    counts = terrain_counts(WAREHOUSE)
    assert counts["@"] == 0 and counts["T"] == 17004
    assert int(read_movingai(WAREHOUSE).occupied.sum()) == 17004


def test_empty_map_has_no_polygons():
    m = read_movingai(EMPTY)
    assert m.polygons == () and m.free.all()


def test_row_zero_is_the_top_scenario_cells_are_free():
    """Every start and goal (x, y) of the .scen file is free: y counts rows from the top.

    The cell centre ((x + 0.5), (H - y - 0.5)) lies outside every exact polygon.
    """
    m = read_movingai(RANDOM, simplify=False)
    height = m.shape[0]
    rows = [line.split("\t") for line in SCEN.read_text().splitlines()[1:] if line.strip()]
    cells = np.array([[int(r[4]), int(r[5]), int(r[6]), int(r[7])] for r in rows])
    xs = np.concatenate([cells[:, 0], cells[:, 2]])
    ys = np.concatenate([cells[:, 1], cells[:, 3]])
    assert m.free[ys, xs].all()
    centres = shapely.points(np.column_stack([xs + 0.5, height - ys - 0.5]))
    union = shapely.union_all(m.polygons)
    assert not shapely.intersects(union, centres).any()
    # The flipped reading (row 0 = bottom) would put some of them in walls.
    assert not m.free[height - 1 - ys, xs].all()


def test_cell_size_scales_the_map():
    m = read_movingai(MAZE, cell_size=0.25, simplify=False)
    np.testing.assert_allclose(m.bounds, [[0, 0], [8.0, 8.0]])
    assert m.resolution == 0.25
    assert math.isclose(sum(p.area for p in m.polygons), 358 * 0.0625, rel_tol=1e-12)


def test_header_order_missing_type_and_crlf(tmp_path):
    """Header lines in any order, no 'type' line, CRLF line ends: same map."""
    reference = read_movingai(RANDOM)
    body = RANDOM.read_text().split("\nmap\n", 1)[1]
    variant = "width 32\r\nheight 32\r\nmap\r\n" + body.replace("\n", "\r\n")
    path = tmp_path / "variant.map"
    path.write_bytes(variant.encode())
    m = read_movingai(path)
    assert np.array_equal(m.occupied, reference.occupied)
    assert len(m.polygons) == len(reference.polygons)


def test_terrain_letters(tmp_path):
    path = tmp_path / "t.map"
    path.write_text("type octile\nheight 1\nwidth 7\nmap\n@OTW.GS\n")
    m = read_movingai(path)
    assert m.occupied.tolist() == [[True] * 4 + [False] * 3]
    assert m.free.tolist() == [[False] * 4 + [True] * 3]


GOOD = "type octile\nheight 2\nwidth 3\nmap\n.@.\n...\n"


@pytest.mark.parametrize(
    "text, words",
    [
        (GOOD.replace(".@.", ".x."), "line 5, column 2: unknown terrain character 'x'"),
        (GOOD.replace("...\n", "..?\n"), "line 6, column 3: unknown terrain character '?'"),
        (GOOD.replace("height 2", "height 3"), "expected 3 map rows (header 'height'), got 2"),
        (GOOD.replace("...\n", "....\n"), "line 6: expected 3 characters (header 'width'), got 4"),
        (GOOD.replace("height 2\n", ""), "'height <n>' is missing"),
        (GOOD.replace("width 3\n", ""), "'width <n>' is missing"),
        (GOOD.replace("map\n", ""), "line 4: expected a header line"),
        (GOOD.split("map\n")[0], "no 'map' line"),
        (GOOD.replace("width 3", "width three"), "line 3: width: expected a positive integer"),
        (GOOD.replace("width 3", "width -3"), "line 3: width: expected a positive integer"),
        (GOOD.replace("width 3", "width 3\nwidth 3"), "line 4: header 'width' given twice"),
        (GOOD.replace("type octile", "tpye octile"), "line 1: expected a header line"),
        (GOOD + ".@.\n", "expected 2 map rows"),
    ],
)
def test_malformed_files_name_line_and_character(tmp_path, text, words):
    path = tmp_path / "bad.map"
    path.write_text(text)
    with pytest.raises(MapError) as info:
        read_movingai(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert words in message, message


def test_where_prefix_and_missing_file(tmp_path):
    with pytest.raises(MapError, match=re.escape("maps/m.yaml: obstacles[0].movingai: ")):
        read_movingai(tmp_path / "none.map", where="maps/m.yaml: obstacles[0].movingai")
    with pytest.raises(MapError, match="file not found"):
        read_movingai(tmp_path / "none.map")


def test_bad_cell_size(tmp_path):
    with pytest.raises(MapError, match="cell_size: must be > 0"):
        read_movingai(EMPTY, cell_size=0)
