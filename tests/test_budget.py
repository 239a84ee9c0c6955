"""One memory and work estimate before any allocation (issue 15, descswarm_geo/budget.py), and
random placement with a spatial index (descswarm_geo/placement.py).

Each family is named by what it guards: cell counts that wrap 2^64, random groups too large to
allocate or to fit, rasters that expand to too much geometry, the address-space limit, and the
greedy placement rule the k-d tree implementation must keep.
"""

import resource
import struct
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.distance import pdist

from descswarm_geo import budget
from descswarm_geo.cli import main
from descswarm_geo.errors import MapError, ResourceError
from descswarm_geo.formats.movingai import read_movingai
from descswarm_geo.formats.ros import read_ros_map
from descswarm_geo.grid import Grid
from descswarm_geo.mapfile import load_map
from descswarm_geo.placement import PlacementError, _greedy, capacity, place_random

AGENT = "agents:\n  - position: [1.5, 0.5]\n    descriptor: {type: gaussian, sigma: 1.0}\n"
SMALL = "version: 1\ndomain: {bounds: [[0, 0], [10, 10]], resolution: 0.5}\n"
ROS = ("image: c.png\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
       "occupied_thresh: 0.65\nfree_thresh: 0.196\n")


def write(tmp_path, name, content):
    p = tmp_path / name
    (p.write_bytes if isinstance(content, bytes) else p.write_text)(content)
    return p


def checker_png(n):
    """A 1-bit n x n checkerboard PNG of a few hundred bytes."""

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(
            ">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    rows = (b"\x00" + b"\x55" * (n // 8) + b"\x00" + b"\xaa" * (n // 8)) * (n // 2)
    head = struct.pack(">IIBBBBB", n, n, 1, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", head) + chunk(b"IDAT", zlib.compress(rows, 9))
            + chunk(b"IEND", b""))


# ------------------------------------------------------- exact cell counts
@pytest.mark.parametrize("bounds, resolution", [
    ([[0, 0], [1.0e9, 1.0e9]], 1.0e-9),  # 1e36 cells: wraps int64 to a small count
    ([[-1.0e9] * 3, [1.0e9] * 3], 1.0e-9),  # 8e54 cells: used to wrap to a negative count
])
def test_cell_counts_that_wrap_2_64_are_refused_with_the_estimate(tmp_path, bounds, resolution):
    lo, hi = bounds
    agent = AGENT.replace("[1.5, 0.5]", "[1.5, 0.5, 0.5]") if len(lo) == 3 else AGENT
    domain = yaml.safe_dump({"version": 1, "domain": {"bounds": bounds, "resolution": resolution}})
    p = write(tmp_path, "m.yaml", domain + agent)
    with pytest.raises(ResourceError, match=r"m.yaml: needs about .* TiB \(grid fields of "):
        load_map(p, check_memory=False)
    g = Grid(np.array(lo, float), np.array(hi, float), resolution)
    assert g.size == int(np.prod(np.array(g.shape, dtype=object))) > 2**64
    assert g.shape == budget.grid_cells(lo, hi, resolution)


def test_grid_shape_is_the_documented_rule():
    g = Grid([0.0, 0.0], [2.0, 1.0], 0.3)
    assert g.shape == (7, 3) and all(type(n) is int for n in g.shape)  # round(6.67), round(3.33)
    assert np.allclose(g.step, [2 / 7, 1 / 3])


# ------------------------------------------------------------ random groups
def test_a_random_group_too_large_to_allocate_is_exit_3_before_placing(tmp_path, capsys):
    p = write(tmp_path, "m.yaml", SMALL + "agents:\n  - random: {count: 1000000000, region: "
              "{box: {min: [0, 0], max: [10, 10]}}}\n    descriptor: {type: gaussian, sigma: 1}\n")
    t0 = time.perf_counter()
    code = main(["run", str(p), "--quiet", "--no-plots", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 3 and "Traceback" not in err, err
    assert "random placement of 1,000,000,000 agents" in err and "GiB" in err
    assert time.perf_counter() - t0 < 10


def test_a_random_group_that_cannot_fit_apart_is_refused_at_once(tmp_path):
    p = write(tmp_path, "m.yaml", SMALL + "agents:\n  - random: {count: 100000, region: "
              "{box: {min: [0, 0], max: [10, 10]}}}\n    descriptor: {type: gaussian, sigma: 1}\n"
              "controller:\n  collision: {omega: 1.0, r: 0.2, R: 1.0, D: 1.5, d: 2.0}\n")
    with pytest.raises(MapError, match=r"agents\[0\].random: 100,000 agents 0.21 apart .* holds "
                                       r"at most about 2,"):
        load_map(p, check_memory=False)


def test_placement_with_separation_uses_a_spatial_index():
    """10,000 agents kept apart in under a second of CPU (the pairwise scan took minutes for
    1e6 agents; 1e5 now take about 3 s)."""
    t0 = time.process_time()  # CPU time: a loaded machine does not fail it
    pts = place_random(np.random.default_rng(4), 10_000, [0, 0], [300, 300], separation=1.05)
    assert time.process_time() - t0 < 3.0
    assert pts.shape == (10_000, 2) and pdist(pts).min() >= 1.05
    again = place_random(np.random.default_rng(4), 10_000, [0, 0], [300, 300], separation=1.05)
    assert np.array_equal(pts, again)  # a seed gives the same positions


def test_placement_keeps_the_mask_and_the_others():
    others = np.array([[5.0, 5.0]])
    accept = lambda p: p[:, 0] < 6.0  # the candidate mask (region, area, obstacles)
    pts = place_random(np.random.default_rng(1), 40, [0, 0], [10, 10], accept=accept,
                       separation=0.8, others=others)
    assert np.all(pts[:, 0] < 6.0) and np.linalg.norm(pts - others, axis=1).min() >= 0.8
    assert pdist(pts).min() >= 0.8


def test_placement_gives_up_when_the_box_is_full():
    with pytest.raises(PlacementError) as info:
        place_random(np.random.default_rng(0), 500, [0, 0], [10, 10], separation=1.0)
    assert 0 < info.value.placed < 500 and capacity([10, 10], 1.0) < 200


def _sequential(batch, sep):
    """The reference: the O(K^2) sequential rule the map loader used before."""
    kept = []
    for j, c in enumerate(batch):
        if all(np.linalg.norm(batch[i] - c) >= sep for i in kept):
            kept.append(j)
    mask = np.zeros(len(batch), dtype=bool)
    mask[kept] = True
    return mask


@pytest.mark.parametrize("seed", range(5))
def test_greedy_rounds_equal_the_sequential_rule(seed):
    batch = np.random.default_rng(seed).uniform(0, 5, size=(300, 2))
    assert np.array_equal(_greedy(batch, 0.6), _sequential(batch, 0.6))


# ------------------------------------------------------------------ rasters
def test_a_checkerboard_png_is_refused_before_polygonising(tmp_path):
    """578 bytes, 500,000 polygons: used to take 4 minutes and 3 GB."""
    write(tmp_path, "c.png", checker_png(1000))
    p = write(tmp_path, "r.yaml", ROS)
    t0 = time.perf_counter()
    with pytest.raises(MapError, match=r"c.png: the 1000 x 1000 raster expands to 500,000 "
                                       r"obstacle polygons with up to 2,000,000 vertices"):
        read_ros_map(p)
    assert time.perf_counter() - t0 < 5


def test_a_checkerboard_movingai_map_is_refused_before_polygonising(tmp_path):
    n = 150  # 11,250 isolated cells, above the cap of 10,000 polygons
    rows = ["".join("@" if (r + c) % 2 else "." for c in range(n)) for r in range(n)]
    p = write(tmp_path, "c.map", f"height {n}\nwidth {n}\nmap\n" + "\n".join(rows) + "\n")
    with pytest.raises(MapError, match="expands to 11,250 obstacle polygons"):
        read_movingai(p)


def test_raster_geometry_counts_edges_and_regions():
    occ = np.zeros((5, 6), dtype=bool)
    occ[1:3, 1:4] = True  # a 2 x 3 block: perimeter 10 edges
    occ[4, 5] = True  # a corner cell: 4 edges
    g = budget.raster_geometry(occ)
    assert (g.cells, g.edges, g.polygons) == (30, 14, 2)


def test_image_decoding_is_refused_above_the_memory(tmp_path, monkeypatch):
    write(tmp_path, "c.png", checker_png(64))
    p = write(tmp_path, "r.yaml", ROS)
    monkeypatch.setattr(budget, "available_memory", lambda: 100_000)
    with pytest.raises(ResourceError, match=r"image: .*c.png: needs about 384.0 KiB \(decoding "
                                            r"64 x 64 pixels"):
        read_ros_map(p)


# ------------------------------------------------------------------ memory
def test_available_memory_respects_the_address_space_limit():
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/status") as fh:
        used = next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmSize:"))
    limit = used + (1 << 30)
    if hard != resource.RLIM_INFINITY and limit > hard:
        pytest.skip("the hard address-space limit is lower than this test needs")
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        have = budget.available_memory()
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
    assert 0 < have <= 1 << 30


def test_records_are_agents_times_steps():
    assert budget.record_bytes(10, 3, 99) == 8 * 100 * (5 * 10 * 3 + 2 * 10 + 6)
    assert budget.record_bytes(10, 3, 99, n_detected=7) == 8 * 100 * (5 * 10 * 3 + 2 * 10 + 6 + 7)


def test_work_per_step_above_the_cap_warns(tmp_path):
    with pytest.warns(budget.SizeWarning, match="agent-cell evaluations per step"):
        budget.check_work("m.yaml", 10**6, 10**5)


def test_shipped_rasters_are_far_below_the_caps():
    root = Path(__file__).resolve().parents[1] / "maps" / "data"
    for p in root.rglob("*.map"):
        g = budget.raster_geometry(read_movingai(p).occupied)
        assert g.polygons < budget.MAX_OBSTACLE_POLYGONS / 10, p


def test_a_scenario_built_in_python_refuses_fields_that_cannot_fit():
    from descswarm_geo.scenario import Scenario

    grid = Grid([0.0, 0.0], [1.0e9, 1.0e9], 1.0e-3)  # 1e24 cells
    with pytest.raises(ResourceError, match=r"scenario: needs about .* \(grid fields of 1,000,"):
        Scenario(grid=grid, obstacles=None, descriptors=[], initial_states=np.zeros((0, 3)),
                 task=None)
