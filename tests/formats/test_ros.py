"""Tests of :mod:`descswarm_geo.formats.ros` on real map_server maps.

Expected counts come from ``tests/data/realmaps/SOURCES.md`` or from grey
values read here by a separate, minimal P5 parser (not Pillow).
"""

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import shapely
from PIL import Image
from shapely import affinity

from descswarm_geo.errors import MapError
from descswarm_geo.formats.ros import read_ros_map

REALMAPS = Path(__file__).resolve().parents[1] / "data" / "realmaps"
ROS = REALMAPS / "ros"
TB3 = ROS / "turtlebot3/turtlebot3_navigation2/map/map.yaml"
HOUSE = ROS / "aws-robomaker-small-house-world/maps/turtlebot3_waffle_pi/map.yaml"
DEPOT = ROS / "navigation2/nav2_bringup/maps/depot.yaml"
SANDBOX = ROS / "navigation2/nav2_bringup/maps/tb3_sandbox.yaml"
TESTMAP = ROS / "navigation2/nav2_map_server/test/testmap.yaml"
INVALID_IMAGE = ROS / "navigation2/nav2_map_server/test/invalid_image.yaml"
TENBYTEN = ROS / "navigation2/nav2_costmap_2d/test/map/TenByTen.yaml"
TESTMAP2 = ROS / "navigation/map_server/test/testmap2.yaml"
SPECTRUM = ROS / "navigation/map_server/test/spectrum.png"
WILLOW = ROS / "turtlebot_apps/turtlebot_navigation/maps/willow-2010-02-18-0.10.yaml"

BASE_YAML = (
    "image: {image}\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
    "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
)


def p5_values(path):
    """Grey values of a binary 8-bit PGM, parsed by hand (test oracle)."""
    data = Path(path).read_bytes()
    tokens, pos = [], 2
    while len(tokens) < 3:
        match = re.compile(rb"\s*(#[^\n]*\n\s*)*(\d+)").match(data, pos)
        tokens.append(int(match.group(2)))
        pos = match.end()
    width, height, maxval = tokens
    assert maxval == 255
    return np.frombuffer(data[pos + 1 : pos + 1 + width * height], np.uint8).reshape(height, width)


def counts(m):
    return int(m.occupied.sum()), int(m.free.sum()), int(m.unknown.sum())


def write_map(folder, text, name="m.yaml"):
    path = Path(folder) / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------ real maps
def test_turtlebot3_map_trinary_without_mode_key():
    """SOURCES.md: 795 occ / 7939 free / 138722 unknown at 0.65 / 0.196; no `mode` key."""
    m = read_ros_map(TB3)
    assert m.shape == (384, 384)
    assert counts(m) == (795, 7939, 138722)
    assert m.resolution == 0.05 and m.origin == (-10.0, -10.0, 0.0)
    np.testing.assert_allclose(m.bounds, [[-10.0, -10.0], [9.2, 9.2]])
    assert m.source == TB3
    assert all(p.is_valid for p in m.polygons)
    # Every occupied cell centre is inside (or on) some polygon.
    rows, cols = np.nonzero(m.occupied)
    centres = np.column_stack([-10 + (cols + 0.5) * 0.05, -10 + (384 - rows - 0.5) * 0.05])
    union = shapely.union_all(m.polygons)
    assert shapely.covers(union, shapely.points(centres)).all()


def test_grey_205_is_unknown_at_0196_because_50_over_255_exceeds_it():
    """0.196 < 50/255 = 0.19608: map_saver's grey 205 stays unknown in trinary mode."""
    values = p5_values(TB3.with_name("map.pgm"))
    m = read_ros_map(TB3)
    assert np.array_equal(m.unknown, values == 205)
    assert np.array_equal(m.occupied, values == 0)


def test_small_house_counts():
    """SOURCES.md: 3442 occ / 63021 free on a 500 x 500 map, origin [-12.5, -12.5]."""
    m = read_ros_map(HOUSE)
    assert counts(m)[:2] == (3442, 63021)
    np.testing.assert_allclose(m.bounds, [[-12.5, -12.5], [12.5, 12.5]])
    occupied_area = sum(p.area for p in read_ros_map(HOUSE, simplify=False).polygons)
    assert math.isclose(occupied_area, 3442 * 0.05**2, rel_tol=1e-9)


def test_depot_free_thresh_025_makes_grey_205_free(tmp_path):
    """depot.yaml: free_thresh 0.25 (so 205 is FREE), integer yaw, mode: trinary."""
    m = read_ros_map(DEPOT)
    assert m.shape == (307, 604)
    assert counts(m) == (5947, 8894 + 170587, 0)
    np.testing.assert_allclose(m.bounds, [[0.0, 0.0], [30.2, 15.35]])
    assert m.origin == (0.0, 0.0, 0.0)
    # The same image at free_thresh 0.196 leaves the 205 cells unknown.
    text = DEPOT.read_text().replace("free_thresh: 0.25", "free_thresh: 0.196")
    text = text.replace("image: depot.pgm", f"image: {DEPOT.with_name('depot.pgm')}")
    strict = read_ros_map(write_map(tmp_path, text))
    assert counts(strict) == (5947, 170587, 8894)


def test_sandbox_resolution_written_with_trailing_zeros():
    m = read_ros_map(SANDBOX)
    assert m.resolution == 0.05 and m.origin == (-10.0, -10.0, 0.0)
    assert m.shape == (384, 384)


def test_rgb_png_with_nonzero_yaw(tmp_path):
    """testmap.png: RGB, 29 occupied / 71 free; origin [2, 3, 1.0 rad], keys out of order."""
    m = read_ros_map(TESTMAP)
    assert counts(m) == (29, 71, 0)
    assert m.origin == (2.0, 3.0, 1.0)
    # Same image with yaw 0 (absolute image path): rotating by 1 rad about the
    # origin gives the yawed polygons.
    text = TESTMAP.read_text().replace("[2.0, 3.0, 1.0]", "[2.0, 3.0, 0]")
    text = text.replace('"testmap.png"', f'"{TESTMAP.with_name("testmap.png")}"')
    flat = read_ros_map(write_map(tmp_path, text))
    assert len(flat.polygons) == len(m.polygons)
    for f, t in zip(flat.polygons, m.polygons):
        expected = affinity.rotate(f, 1.0, origin=(2.0, 3.0), use_radians=True)
        assert shapely.hausdorff_distance(t, expected) < 1e-9
    frame = affinity.rotate(shapely.box(2, 3, 3, 4), 1.0, origin=(2, 3), use_radians=True)
    np.testing.assert_allclose(m.bounds.ravel(), frame.bounds, atol=1e-12)


def test_negate_makes_white_pixels_occupied():
    """testmap2.png with negate 1: the WHITE pixels are occupied (56 occ / 88 free)."""
    m = read_ros_map(TESTMAP2)
    assert counts(m) == (56, 88, 0)
    rgb = np.asarray(Image.open(TESTMAP2.with_name("testmap2.png")))
    assert np.array_equal(m.occupied, rgb.mean(axis=-1) == 255)
    assert m.origin == (-2.0, -3.0, -1.0)


def test_ten_by_ten_five_grey_levels():
    """TenByTen.pgm {0:6, 26:12, 51:2, 179:2, 255:78}: p = 1, .90, .80 occupied, .30 unknown."""
    values = p5_values(TENBYTEN.with_name("TenByTen.pgm"))
    levels, n = np.unique(values, return_counts=True)
    assert dict(zip(levels.tolist(), n.tolist())) == {0: 6, 26: 12, 51: 2, 179: 2, 255: 78}
    m = read_ros_map(TENBYTEN)
    assert counts(m) == (20, 78, 2)
    assert np.array_equal(m.unknown, values == 179)
    assert m.origin == (0.0, 0.0, 0.0) and m.resolution == 1.0


def test_willow_slam_map_many_grey_levels():
    """willow: 150 grey levels (not trinary); occupied iff (255 - v) / 255 > 0.65, i.e. v <= 89."""
    values = p5_values(WILLOW.with_name("willow-2010-02-18-0.10.pgm"))
    assert np.unique(values).size == 150
    m = read_ros_map(WILLOW)
    assert m.shape == (608, 566)
    assert np.array_equal(m.occupied, values <= 89)
    assert np.array_equal(m.free, values >= 206)
    np.testing.assert_allclose(m.bounds, [[0.0, 0.0], [56.6, 60.8]])


def test_missing_image_names_the_yaml_and_the_key():
    with pytest.raises(MapError) as info:
        read_ros_map(INVALID_IMAGE)
    message = str(info.value)
    assert message.startswith(f"{INVALID_IMAGE}: image: ")
    assert "invalid.png" in message and "not found" in message


# ------------------------------------------------------------------ modes
def spectrum_map(tmp_path, **keys):
    """A YAML around spectrum.png (16 x 16, each grey level 0..255 once)."""
    shutil.copy(SPECTRUM, tmp_path / "spectrum.png")
    text = BASE_YAML.format(image="spectrum.png")
    for key, value in keys.items():
        text = (
            re.sub(rf"^{key}: .*$", f"{key}: {value}", text, flags=re.MULTILINE)
            if f"{key}:" in text
            else text + f"{key}: {value}\n"
        )
    return read_ros_map(write_map(tmp_path, text))


def test_trinary_thresholds_on_every_grey_level(tmp_path):
    """p = (255 - v) / 255: occupied v <= 89 (p > .65), free v >= 206 (p < .196)."""
    values = np.asarray(Image.open(SPECTRUM)).astype(int)
    m = spectrum_map(tmp_path)
    assert np.array_equal(m.occupied, values <= 89)
    assert np.array_equal(m.free, values >= 206)
    assert counts(m) == (90, 50, 116)


def test_negate_on_every_grey_level(tmp_path):
    """negate: p = v / 255: occupied v >= 166, free v <= 49."""
    values = np.asarray(Image.open(SPECTRUM)).astype(int)
    for negate in ("1", "true"):
        m = spectrum_map(tmp_path, negate=negate)
        assert np.array_equal(m.occupied, values >= 166)
        assert np.array_equal(m.free, values <= 49)


def test_raw_mode_reads_values_as_percent(tmp_path):
    """raw (Nav2): v <= 100 is occupancy v %, v > 100 unknown; negate ignored."""
    values = np.asarray(Image.open(SPECTRUM)).astype(int)
    for negate in ("0", "1"):
        m = spectrum_map(tmp_path, mode="raw", negate=negate)
        assert np.array_equal(m.occupied, (values >= 66) & (values <= 100))
        assert np.array_equal(m.free, values <= 19)
        assert np.array_equal(m.unknown, (values > 100) | ((values >= 20) & (values <= 65)))


def test_scale_mode_without_alpha_thresholds_like_trinary(tmp_path):
    m = spectrum_map(tmp_path, mode="scale")
    assert counts(m) == (90, 50, 116)


def test_alpha_channel_trinary_averages_it_scale_makes_it_unknown(tmp_path):
    """RGBA: trinary averages alpha with R, G, B (nav2 map_io); scale: not opaque = unknown."""
    rgba = np.zeros((1, 3, 4), dtype=np.uint8)
    rgba[0, 0] = (0, 0, 0, 255)  # opaque black: p = 1
    rgba[0, 1] = (0, 0, 0, 0)  # transparent black: trinary shade 0 -> occupied
    rgba[0, 2] = (255, 255, 255, 0)  # transparent white: shade 0.75, p = 0.25 -> unknown
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    tri = read_ros_map(write_map(tmp_path, BASE_YAML.format(image="a.png")))
    assert tri.occupied.tolist() == [[True, True, False]]
    assert tri.unknown.tolist() == [[False, False, True]]
    scale = read_ros_map(write_map(tmp_path, BASE_YAML.format(image="a.png") + "mode: scale\n"))
    assert scale.occupied.tolist() == [[True, False, False]]
    assert scale.unknown.tolist() == [[False, True, True]]


def test_grey_png_and_palette_png(tmp_path):
    grey = np.array([[0, 255], [255, 0]], dtype=np.uint8)
    Image.fromarray(grey, "L").save(tmp_path / "g.png")
    Image.fromarray(grey, "L").convert("P").save(tmp_path / "p.png")
    for name in ("g.png", "p.png"):
        m = read_ros_map(write_map(tmp_path, BASE_YAML.format(image=name)))
        assert m.occupied.tolist() == [[True, False], [False, True]]
        assert len(m.polygons) == 2


# ------------------------------------------------------------------ ASCII PGM
def test_ascii_pgm_with_comments_matches_binary(tmp_path):
    """TenByTen rewritten as P2, comments in the header and between rows: same masks."""
    values = p5_values(TENBYTEN.with_name("TenByTen.pgm"))
    lines = ["P2", "# written by the test", "10 # width", "10", "# maxval next", "255"]
    lines += [" ".join(map(str, row)) + "  # a row" for row in values]
    (tmp_path / "ten.pgm").write_text("\n".join(lines) + "\n")
    text = TENBYTEN.read_text().replace("TenByTen.pgm", "ten.pgm")
    ascii_map = read_ros_map(write_map(tmp_path, text))
    binary = read_ros_map(TENBYTEN)
    for mask in ("occupied", "free", "unknown"):
        assert np.array_equal(getattr(ascii_map, mask), getattr(binary, mask))


def test_ascii_pgm_scales_by_maxval(tmp_path):
    (tmp_path / "m.pgm").write_bytes(b"P2\n3 1\n15\n0 8 15\n")
    m = read_ros_map(write_map(tmp_path, BASE_YAML.format(image="m.pgm")))
    # shade = v / 15: p = 1, 0.47, 0
    assert m.occupied.tolist() == [[True, False, False]]
    assert m.unknown.tolist() == [[False, True, False]]


def test_ascii_pgm_is_read_by_pillow_with_comments_and_odd_maxval(tmp_path):
    """P2 with a comment inside the header and maxval 7: shades are v / 7 (to Pillow's 8 bits)."""
    (tmp_path / "m.pgm").write_bytes(b"P2 4 1 # c\n 7 0 1 6\n7")
    m = read_ros_map(write_map(tmp_path, BASE_YAML.format(image="m.pgm")))
    # p = 1 - v / 7 = 1, 0.857, 0.143, 0; occupied above 0.65, free below 0.196
    assert m.occupied.tolist() == [[True, True, False, False]]
    assert m.free.tolist() == [[False, False, True, True]]


# ------------------------------------------------------------------ YAML forms
def test_unknown_keys_bools_and_absolute_image_path(tmp_path):
    image = TENBYTEN.with_name("TenByTen.pgm")
    text = (
        f"image: {image}\nresolution: 1\norigin: [0, 0, 0]\nnegate: false\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nextra_key: [1, 2]\n"
    )
    m = read_ros_map(write_map(tmp_path, text))
    assert counts(m) == (20, 78, 2)


def test_where_prefixes_every_message(tmp_path):
    path = write_map(tmp_path, BASE_YAML.format(image="m.png").replace("0.1", "-0.1"))
    with pytest.raises(MapError) as info:
        read_ros_map(path, where="maps/x.yaml: obstacles[3].occupancy")
    assert str(info.value).startswith(f"maps/x.yaml: obstacles[3].occupancy: {path}: resolution:")


# ------------------------------------------------------------------ errors
GOOD = BASE_YAML.format(image="ok.pgm")


@pytest.mark.parametrize(
    "edit, key, words",
    [
        (("image: ok.pgm\n", ""), "image", "missing"),
        (("resolution: 0.1\n", ""), "resolution", "missing"),
        (("origin: [0, 0, 0]\n", ""), "origin", "missing"),
        (("negate: 0\n", ""), "negate", "missing"),
        (("occupied_thresh: 0.65\n", ""), "occupied_thresh", "missing"),
        (("free_thresh: 0.196\n", ""), "free_thresh", "missing"),
        (("image: ok.pgm", "image: 5"), "image", "file name"),
        (("image: ok.pgm", "image: nothere.pgm"), "image", "not found"),
        (("resolution: 0.1", "resolution: fine"), "resolution", "number"),
        (("resolution: 0.1", "resolution: 0"), "resolution", "> 0"),
        (("resolution: 0.1", "resolution: .nan"), "resolution", "finite"),
        (("resolution: 0.1", "resolution: true"), "resolution", "number"),
        (("origin: [0, 0, 0]", "origin: [0, 0]"), "origin", "3 numbers"),
        (("origin: [0, 0, 0]", "origin: 0"), "origin", "3 numbers"),
        (("origin: [0, 0, 0]", "origin: [0, a, 0]"), "origin[1]", "number"),
        (("negate: 0", "negate: 2"), "negate", "0, 1, true or false"),
        (("negate: 0", "negate: maybe"), "negate", "0, 1, true or false"),
        (("occupied_thresh: 0.65", "occupied_thresh: 1.5"), "occupied_thresh", "[0, 1]"),
        (("free_thresh: 0.196", "free_thresh: -0.1"), "free_thresh", "[0, 1]"),
        (("free_thresh: 0.196", "free_thresh: 0.7"), "free_thresh", "occupied_thresh"),
        (("negate: 0", "negate: 0\nmode: ternary"), "mode", "trinary, scale, raw"),
    ],
)
def test_bad_keys_name_the_key(tmp_path, edit, key, words):
    (tmp_path / "ok.pgm").write_bytes(b"P2 1 1 255 0")
    path = write_map(tmp_path, GOOD.replace(*edit))
    with pytest.raises(MapError) as info:
        read_ros_map(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {key}: "), message
    assert words in message


@pytest.mark.parametrize(
    "text, words",
    [
        ("image: [unclosed\n", "invalid YAML at line"),
        ("- image\n- resolution\n", "expected a mapping"),
        ("", "expected a mapping"),
    ],
)
def test_bad_yaml_documents(tmp_path, text, words):
    path = write_map(tmp_path, text)
    with pytest.raises(MapError) as info:
        read_ros_map(path)
    assert str(info.value).startswith(f"{path}: ")
    assert words in str(info.value)


def test_missing_yaml_file(tmp_path):
    with pytest.raises(MapError, match=re.escape(f"{tmp_path / 'none.yaml'}: file not found")):
        read_ros_map(tmp_path / "none.yaml")


@pytest.mark.parametrize(
    "content, words",
    [
        (lambda: TB3.with_name("map.pgm").read_bytes()[:5000], "cannot decode image"),
        (lambda: b"this is not an image\n", "not an image"),
        (lambda: b"P2 3 2 255 0 0 0 0", "truncated or corrupt ASCII PGM"),
        (lambda: b"P2 2 1 255 0 300", "truncated or corrupt ASCII PGM"),
        (lambda: b"P2 2 1 255 0 x", "truncated or corrupt ASCII PGM"),
        (lambda: b"P2 2 # only a width", "truncated or corrupt ASCII PGM"),
        (lambda: b"P2 2 a 255 0 0", "truncated or corrupt ASCII PGM"),
        (lambda: b"P2 0 1 255", "truncated or corrupt ASCII PGM"),
        (lambda: TESTMAP.with_name("testmap.png").read_bytes()[:60], "cannot decode image"),
    ],
)
def test_bad_images_are_map_errors(tmp_path, content, words):
    (tmp_path / "bad.pgm").write_bytes(content())
    path = write_map(tmp_path, BASE_YAML.format(image="bad.pgm"))
    with pytest.raises(MapError) as info:
        read_ros_map(path)
    message = str(info.value)
    assert message.startswith(f"{path}: image: {tmp_path / 'bad.pgm'}: "), message
    assert words in message


def test_image_that_is_a_directory(tmp_path):
    (tmp_path / "folder.pgm").mkdir()
    path = write_map(tmp_path, BASE_YAML.format(image="folder.pgm"))
    with pytest.raises(MapError, match="image"):
        read_ros_map(path)


def test_sixteen_bit_binary_pgm(tmp_path):
    """P5 with maxval 65535 (big-endian samples): shade = v / 65535."""
    (tmp_path / "w.pgm").write_bytes(b"P5 3 1 65535 \xff\xff\x00\x00\x80\x00")
    m = read_ros_map(write_map(tmp_path, BASE_YAML.format(image="w.pgm")))
    assert m.free.tolist() == [[True, False, False]]
    assert m.occupied.tolist() == [[False, True, False]]
    assert m.unknown.tolist() == [[False, False, True]]


def test_empty_image_file(tmp_path):
    (tmp_path / "e.pgm").write_bytes(b"")
    path = write_map(tmp_path, BASE_YAML.format(image="e.pgm"))
    with pytest.raises(MapError, match="image file is empty"):
        read_ros_map(path)
