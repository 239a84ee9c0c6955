"""The coverage area (map key ``domain.area``): d* = 0, no random agent and no coverage count
outside it; unknown space of a map_server map is outside by default."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from descswarm_geo import MapError
from descswarm_geo.cli import main
from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation

#: a 12 x 8 map_server image, 0.5 m cells: row 0 is the top
WIDTH, HEIGHT, RES = 12, 8, 0.5
UNKNOWN, OCCUPIED, FREE = 205, 0, 254


def image():
    """Pixel values: columns 0..3 unknown, a 2 x 2 occupied block, the rest free."""
    px = np.full((HEIGHT, WIDTH), FREE, dtype=np.uint8)
    px[:, :4] = UNKNOWN
    px[3:5, 7:9] = OCCUPIED
    return px


def unknown_cells():
    """``(G,)`` bool in grid order (axis 0 = x): the image's unknown pixels."""
    return (image()[::-1].T == UNKNOWN).reshape(-1)


def house_map(folder: Path, name="m.yaml", **changes) -> Path:
    """A mission on a map_server map (PGM + YAML) with free, occupied and unknown cells."""
    px = image()
    (folder / "room.pgm").write_bytes(b"P5 %d %d 255\n" % (WIDTH, HEIGHT) + px.tobytes())
    (folder / "room.yaml").write_text(
        f"image: room.pgm\nresolution: {RES}\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    mission = {
        "version": 1,
        "obstacles": [{"occupancy": "room.yaml"}],
        "task": {"type": "effective", "demand": 1.0},
        "agents": [
            {"position": [4.25, 1.25], "descriptor": {"type": "gaussian", "sigma": 0.5}},
            {
                "random": {"count": 6, "region": {"box": {"min": [0, 0], "max": [6, 4]}}},
                "descriptor": {"type": "gaussian", "sigma": 0.5},
            },
        ],
        "simulation": {"dt": 0.02, "steps": 3},
    }
    for key, value in changes.items():
        section, _, sub = key.partition("__")
        if sub:
            mission.setdefault(section, {})[sub] = value
        else:
            mission[section] = value
    path = folder / name
    path.write_text(yaml.safe_dump(mission))
    return path


def run(sc, steps=3):
    return Simulation(sc).run(steps=steps, progress=False)


# ---------------------------------------------------------------- occupancy maps
def test_unknown_cells_get_no_demand_and_no_agent(tmp_path):
    sc = load_map(house_map(tmp_path))
    unknown = unknown_cells()
    assert sc.grid.shape == (WIDTH, HEIGHT) and unknown.sum() == 4 * HEIGHT
    assert sc.resolved["domain"]["area"] == "free"  # the default, written out
    np.testing.assert_array_equal(sc.area_mask, ~unknown)
    demand = sc.task.demand_field(sc.grid)
    assert np.all(demand[unknown] == 0.0) and np.all(demand[~unknown] == 1.0)
    # every random agent is in known space (x >= 2): drawn from a box over the whole map
    assert sc.initial_states.shape == (7, 3) and np.all(sc.initial_states[:, 0] >= 2.0)
    assert np.all(sc.area.contains(sc.initial_states[:, :2]))
    res = run(sc)
    assert np.all(res.final_dstar[unknown] == 0.0)
    assert np.all(res.final_dstar[~unknown & ~_obstacle_cells(sc)] > 0.0)


def _obstacle_cells(sc):
    cells = np.zeros(sc.grid.size, dtype=bool)
    cells[sc.obstacles.masks(sc.grid).indices] = True
    return cells


def test_area_all_keeps_the_whole_grid(tmp_path):
    """``area: all`` is the behaviour before the key: demand and d* on every cell, unknown too."""
    sc = load_map(house_map(tmp_path, domain__area="all"))
    free = load_map(house_map(tmp_path, "f.yaml"))
    assert sc.area is None and sc.area_mask is None
    assert sc.task.demand == 1.0  # the map's scalar, untouched
    unknown = unknown_cells()
    # the random draw is the same stream, filtered: without the area some agents start on x < 2
    assert np.any(sc.initial_states[:, 0] < 2.0)
    res = run(sc)
    assert np.all(res.final_dstar[unknown] > 0.0)
    np.testing.assert_array_equal(
        free.task.demand_field(free.grid)[~unknown], sc.task.demand_field(sc.grid)[~unknown]
    )


def test_coverage_fraction_counts_the_area_only(tmp_path):
    # a demand no cell reaches in 3 steps: 0 of the area's cells are covered; counting the
    # unknown cells (d* = 0 there) would make it 32 / 92
    big = load_map(house_map(tmp_path, task={"type": "effective", "demand": 1e6}))
    assert run(big).metrics["coverage_fraction"] == 0.0
    sc = load_map(house_map(tmp_path, "s.yaml", task={"type": "effective", "demand": 0.005}))
    res = run(sc)
    counted = sc.area_mask & ~_obstacle_cells(sc)
    covered = (res.task_state >= 0.005) & counted
    assert 0 < covered.sum() < counted.sum()
    assert res.metrics["coverage_fraction"] == covered.sum() / counted.sum()


def test_agent_placed_in_unknown_space_is_an_error(tmp_path, capsys):
    agent = {"position": [1.0, 1.0], "descriptor": {"type": "gaussian", "sigma": 0.5}}
    path = house_map(tmp_path, agents=[agent])
    with pytest.raises(MapError) as info:
        load_map(path)
    assert str(info.value).startswith(
        f"{path}: agents[0].position: outside the coverage area (the known cells of the map"
    )
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "agents[0].position: outside the coverage area" in err and "Traceback" not in err
    load_map(path, {"domain.area": "all"})  # fine without the area


def test_random_group_wholly_in_unknown_space_cannot_be_placed(tmp_path):
    group = {
        "random": {"count": 2, "region": {"box": {"min": [0, 0], "max": [1.9, 4]}}},
        "descriptor": {"type": "gaussian", "sigma": 0.5},
    }
    with pytest.raises(MapError, match=r"agents\[0\]\.random: could place only 0 of 2"):
        load_map(house_map(tmp_path, agents=[group]))


def test_mission_picture_draws_the_unknown_layer(tmp_path):
    from descswarm_geo.plotting import mission_figure
    from descswarm_geo.rundir import mission_view

    def layer(sc):
        arrays = {"t": np.zeros(1), "p": sc.initial_states[None]}  # no run needed for the map
        fig = mission_figure(mission_view(sc, arrays), dpi=40)
        ax = fig.axes[0]
        images = [im for im in ax.get_images() if im.get_gid() == "outside_area"]
        labels = ax.get_legend_handles_labels()[1]
        return images, labels

    sc = load_map(house_map(tmp_path))
    images, labels = layer(sc)
    (image,) = images
    drawn = ~np.ma.getmaskarray(image.get_array())  # (ny, nx): y rows, x columns
    np.testing.assert_array_equal(drawn, unknown_cells().reshape(WIDTH, HEIGHT).T)
    assert "unknown / outside the area" in labels
    images, labels = layer(load_map(house_map(tmp_path, "a.yaml", domain__area="all")))
    assert images == [] and "unknown / outside the area" not in labels


# ---------------------------------------------------------------- other maps
def _plain(tmp_path, area, dim=2, agents=None):
    bounds = [[0, 0], [10, 5]] if dim == 2 else [[0, 0, 0], [4, 4, 4]]
    mission = {
        "domain": {"bounds": bounds, "resolution": 0.5, "area": area},
        "agents": agents or [
            {
                "random": {"count": 5, "region": {"box": {"min": bounds[0], "max": bounds[1]}}},
                "descriptor": {"type": "gaussian", "sigma": 1.0},
            }
        ],
    }
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(mission))
    return path


def test_polygon_area_on_a_map_without_raster(tmp_path):
    import shapely

    area = [{"polygon": [[0, 0], [4, 0], [4, 5], [0, 3]]}, {"circle": {"center": [8, 2.5],
                                                                        "radius": 1.2}}]
    sc = load_map(_plain(tmp_path, area))
    c = sc.grid.centres()
    expected = shapely.intersects_xy(shapely.Polygon([[0, 0], [4, 0], [4, 5], [0, 3]]),
                                     c[:, 0], c[:, 1]) | (np.hypot(c[:, 0] - 8, c[:, 1] - 2.5)
                                                          < 1.15)
    # the disc is a 64-gon inscribed in the circle: centres within 1.15 of its centre are inside
    ring = np.abs(np.hypot(c[:, 0] - 8, c[:, 1] - 2.5) - 1.2) < 0.05
    np.testing.assert_array_equal(sc.area_mask[~ring], expected[~ring])
    assert 0 < sc.area_mask.sum() < sc.grid.size
    assert np.all(sc.task.demand_field(sc.grid)[~sc.area_mask] == 0.0)
    assert np.all(sc.area.contains(sc.initial_states[:, :2]))
    outside = [{"position": [6, 4.5], "descriptor": {"type": "gaussian", "sigma": 1.0}}]
    with pytest.raises(MapError, match=r"agents\[0\]\.position: outside the coverage area "
                                       r"\(the regions of domain.area"):
        load_map(_plain(tmp_path, area, agents=outside))


def test_box_and_sphere_area_in_3d(tmp_path):
    area = [{"box": {"min": [0, 0, 0], "max": [2, 4, 4]}},
            {"sphere": {"center": [3, 3, 3], "radius": 0.8}}]
    sc = load_map(_plain(tmp_path, area, dim=3))
    c = sc.grid.centres()
    expected = (c[:, 0] <= 2) | (np.linalg.norm(c - 3, axis=1) <= 0.8)
    np.testing.assert_array_equal(sc.area_mask, expected)
    assert np.all(sc.area.contains(sc.initial_states[:, :3]))


@pytest.mark.parametrize(
    ("area", "message"),
    [
        ("free", "domain.area: free needs an occupancy or movingai obstacle"),
        ("known", "domain.area: expected one of ['all', 'free'], got 'known'"),
        ([], "domain.area: expected free, all or a non-empty list of regions"),
        ([{"sphere": {"center": [1, 1, 1], "radius": 1}}],
         "domain.area[0].sphere: a sphere region needs a 3-D domain"),
        (
            [{"circle": {"center": [1, 1], "radius": 0}}],
            "domain.area[0].circle.radius: must be > 0",
        ),
        ([{"box": {"min": [20, 20], "max": [30, 30]}}],
         "domain.area: no cell centre of the grid lies in the regions of domain.area"),
    ],
)
def test_area_mistakes_name_the_key(tmp_path, area, message):
    path = _plain(tmp_path, area)
    with pytest.raises(MapError) as info:
        load_map(path)
    assert f"{path}: {message}" in str(info.value)
