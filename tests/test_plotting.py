"""Tests of :mod:`descswarm_geo.plotting`: files, pixels, orientation, laziness.

The views are tiny synthetic missions.  Pixel checks read the saved PNG at
points placed with the map axes' data transform, so they prove what is in the
file, not what the code meant to draw.
"""

import importlib.util
import math
import subprocess
import sys

import numpy as np
import pytest
import shapely
from PIL import Image

from descswarm_geo.descriptors import Gaussian, Sigmoid, SigmoidFOV
from descswarm_geo.errors import ConfigError
from descswarm_geo.geometry.planar import PolygonObstacles, box, circle
from descswarm_geo.grid import Grid
from descswarm_geo.plotting import (
    DETECTED_COLOR,
    MAX_MESH_FACES,
    OBSTACLE_COLOR,
    UNDETECTED_COLOR,
    MissionView,
    animate_mission,
    cost_figure,
    mission_figure,
    plot_cost,
    plot_mission,
)
from descswarm_geo.plotting.three_d import _face_budget

RING = box([2, 2], [10, 10]).difference(box([4, 4], [8, 8]))  # a square with a square hole
PILLAR = circle([15.0, 15.0], 2.5)
KNOWN_RING = RING.intersection(box([0, 0], [6, 20]))  # the left half of the ring
# sample points, far from every edge, trajectory and footprint
IN_KNOWN = (3.0, 6.0)  # left band of the ring: known
IN_UNKNOWN = (9.0, 6.0)  # right band of the ring: not known
IN_HOLE = (6.0, 6.0)
IN_PILLAR = (15.0, 15.0)


def rgb(color):
    from matplotlib.colors import to_rgb

    return np.array(to_rgb(color)) * 255


def make_view(*, known=None, T=40, dstar=True, name="tiny", detected=None, descriptors=None, **kw):
    grid = Grid.from_bounds([[0, 0], [20, 20]], 0.5)
    obs = PolygonObstacles([RING, PILLAR], ["ring", "pillar"])
    t = np.linspace(0.0, 4.0, T)
    p = np.zeros((T, 2, 3))
    p[:, 0, 0] = np.linspace(2.0, 16.0, T)  # agent 0 along y = 18.5, heading +x
    p[:, 0, 1] = 18.5
    p[:, 1, 0] = 18.5  # agent 1 along x = 18.5, heading +y
    p[:, 1, 1] = np.linspace(1.0, 9.0, T)
    p[:, 1, 2] = math.pi / 2
    c = grid.centres()
    J_df = 50.0 * np.exp(-t) + 0.5
    J_ca = 0.1 * np.exp(-((t - 2.0) ** 2))
    if descriptors is None:
        descriptors = [
            Sigmoid(range=1.0, steepness=8.0),
            SigmoidFOV(range=1.5, fov=math.radians(60)),
        ]
    return MissionView(
        grid, obs, t, p, J_df, J_ca, J_df + 2.0 * J_ca, omega=2.0, descriptors=descriptors,
        known=known, dstar_final=np.exp(-np.sum((c - 10.0) ** 2, axis=1) / 50.0) if dstar else None,
        name=name, detected=detected, **kw,
    )


def open_image(path, fmt):
    with Image.open(path) as im:
        im.verify()  # raises on a corrupt file
    im = Image.open(path)
    assert im.format == fmt
    assert im.size[0] >= 200 and im.size[1] >= 150
    return im


def pixels_at(fig, path, points):
    """RGB ``(P, 3)`` of the saved PNG at data points of the map axes (3 x 3 median)."""
    fig.canvas.draw()
    ax = fig.axes[0]
    width, height = fig.canvas.get_width_height()
    img = np.asarray(Image.open(path).convert("RGB")).astype(float)
    assert img.shape[:2] == (height, width), "saved PNG must have the figure's pixel layout"
    out = []
    for x, y in ax.transData.transform(np.asarray(points, dtype=float)):
        col, row = round(x), round(height - y)
        out.append(np.median(img[row - 1 : row + 2, col - 1 : col + 2].reshape(-1, 3), axis=0))
    return np.array(out)


def close(pixel, color, tol=12.0):
    return bool(np.all(np.abs(pixel - rgb(color)) <= tol))


# ------------------------------------------------------------------ 2-D map
def test_mission_png_grey_obstacles_with_hole(tmp_path):
    view = make_view()
    path = plot_mission(view, tmp_path / "map.png")
    assert path == tmp_path / "map.png"
    open_image(path, "PNG")
    px = pixels_at(mission_figure(view), path, [IN_KNOWN, IN_UNKNOWN, IN_PILLAR, IN_HOLE])
    assert (
        close(px[0], OBSTACLE_COLOR)
        and close(px[1], OBSTACLE_COLOR)
        and close(px[2], OBSTACLE_COLOR)
    )
    # the hole shows the background, not the obstacle fill
    assert not close(px[3], OBSTACLE_COLOR, tol=40)


def test_detection_colours_known_part_green_rest_red(tmp_path):
    """Fig. 6 colouring: undetected parts red, detected parts green, holes empty."""
    view = make_view(known=[KNOWN_RING, shapely.Polygon()], detected=np.full((40, 2), 0.3))
    path = plot_mission(view, tmp_path / "detect.png")
    open_image(path, "PNG")
    px = pixels_at(mission_figure(view), path, [IN_KNOWN, IN_UNKNOWN, IN_PILLAR, IN_HOLE])
    assert close(px[0], DETECTED_COLOR), px[0]
    assert close(px[1], UNDETECTED_COLOR), px[1]
    assert close(px[2], UNDETECTED_COLOR), px[2]
    for color in (DETECTED_COLOR, UNDETECTED_COLOR):
        assert not close(px[3], color, tol=40)


def test_legend_and_title():
    view = make_view(known=[KNOWN_RING, None], name="Fig. 6 replica")
    fig = mission_figure(view)
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    for label in ("undetected obstacle", "detected", "agent 0", "agent 1", "start",
                  "end (heading)"):
        assert label in texts
    assert any(t.startswith("final footprint") for t in texts)
    assert fig.axes[0].get_title() == "Fig. 6 replica"
    assert fig.axes[0].get_xlabel() == "x [m]"


def test_background_orientation_and_extent():
    """Grid fields are C-order over (n_x, n_y), axis 0 = x: drawn x to the right, y up."""
    grid = Grid.from_bounds([[0, 0], [30, 10]], 1.0)  # 30 x 10 cells
    c = grid.centres()
    field = c[:, 0] + 100.0 * c[:, 1]
    view = MissionView(
        grid, None, t=np.arange(2.0), p=np.zeros((2, 1, 3)) + 5.0, coverage_final=field
    )
    fig = mission_figure(view)
    image = fig.axes[0].images[0]
    arr = np.asarray(image.get_array())
    assert arr.shape == (10, 30)
    assert image.origin == "lower"
    assert np.all(np.diff(arr, axis=1) > 0) and np.all(np.diff(arr, axis=0) > 50)
    assert tuple(image.get_extent()) == (0.0, 30.0, 0.0, 10.0)
    assert image.get_label() == "final coverage"


def test_footprints_are_level_set_disk_and_sector():
    """Footprints are descriptor.level_set(0.5 peak): a disk, and a sector along the heading."""
    view = make_view()
    fig = mission_figure(view, background="none")
    ax = fig.axes[0]
    assert not ax.images
    (coll,) = [c for c in ax.collections if len(c.get_paths()) == 2]
    for i, path in enumerate(coll.get_paths()):
        ls = view.descriptors[i].level_set(0.5 * view.descriptors[i].peak)
        x, y, th = view.p[-1, i]

        def at(rho, ang, x=x, y=y, th=th):
            return [x + rho * math.cos(th + ang), y + rho * math.sin(th + ang)]

        r, a = ls.radius, ls.half_angle
        if i == 0:  # omnidirectional: a disk of radius r
            assert a == math.pi
            inside = [at(0.97 * r, k * math.pi / 4) for k in range(8)]
            outside = [at(1.03 * r, k * math.pi / 4) for k in range(8)]
        else:  # field of view: the sector about the final heading (+y)
            assert a < math.pi / 2
            inside = [at(0.97 * r, 0.0), at(0.5 * r, a - 0.03), at(0.5 * r, -a + 0.03)]
            outside = [at(1.03 * r, 0.0), at(0.5 * r, a + 0.05), at(0.5 * r, -a - 0.05),
                       at(0.5 * r, math.pi)]
        assert path.contains_points(inside).all()
        assert not path.contains_points(outside).any()


def test_many_agents_and_no_descriptors(tmp_path):
    rng = np.random.default_rng(3)
    grid = Grid.from_bounds([[0, 0], [10, 10]], 0.5)
    p = np.cumsum(rng.normal(0, 0.1, (30, 12, 3)), axis=0) + [5, 5, 0]
    view = MissionView(grid, PolygonObstacles([]), t=np.arange(30.0), p=p)
    fig = mission_figure(view)
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "trajectories (12 agents)" in texts and "agent 0" not in texts
    open_image(plot_mission(view, tmp_path / "many.png"), "PNG")


def test_large_map_draws_with_one_path_per_layer(tmp_path):
    """A 1536 x 1504 background and 2000 obstacles draw as one image and one path per layer
    (speed itself belongs in benchmarks, not in a timed test)."""
    rng = np.random.default_rng(0)
    grid = Grid.from_bounds([[0, 0], [76.8, 75.2]], 0.05)
    assert grid.shape == (1536, 1504)
    lo = rng.uniform(0, 74, (2000, 2))
    geoms = list(shapely.box(lo[:, 0], lo[:, 1], lo[:, 0] + 0.6, lo[:, 1] + 0.4))
    obs = PolygonObstacles(geoms)
    known = [g.intersection(box([0, 0], [38, 76])) for g in geoms]
    view = MissionView(grid, obs, t=np.arange(50.0), p=np.full((50, 4, 3), 30.0),
                       dstar_final=rng.random(grid.size), known=known,
                       descriptors=[Gaussian(sigma=2.0)])
    plot_mission(view, tmp_path / "big.png")
    open_image(tmp_path / "big.png", "PNG")
    ax = mission_figure(view).axes[0]
    assert len(ax.patches) == 2  # one PathPatch for all obstacles, one for the known parts


# ------------------------------------------------------------------ cost
def test_cost_png_and_log_scale(tmp_path):
    view = make_view()
    open_image(plot_cost(view, tmp_path / "cost.png"), "PNG")
    ax = cost_figure(view).axes[0]
    assert ax.get_yscale() == "log"  # J_ca spans far more than 3 decades
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0] == "J" and "J_{df}" in labels[1] and "omega J_{ca}" in labels[2]
    # the third line is omega * J_ca
    assert np.allclose(ax.lines[2].get_ydata(), 2.0 * view.J_ca)


def test_cost_linear_when_span_is_small_or_zero():
    T = 10
    grid = Grid.from_bounds([[0, 0], [1, 1]], 0.5)
    base = {"grid": grid, "obstacles": None, "t": np.arange(float(T)), "p": np.zeros((T, 1, 3))}
    flat = MissionView(
        **base, J_df=np.linspace(2, 1, T), J_ca=np.full(T, 0.5), J=np.linspace(3, 2, T)
    )
    assert cost_figure(flat).axes[0].get_yscale() == "linear"
    zero = MissionView(
        **base, J_df=np.linspace(1e4, 0, T), J_ca=np.zeros(T), J=np.linspace(1e4, 0, T)
    )
    assert cost_figure(zero).axes[0].get_yscale() == "linear"
    with pytest.raises(ConfigError, match="needs J, J_df and J_ca"):
        cost_figure(MissionView(**base))


# ------------------------------------------------------------------ animation
def green_pixels(frame):
    img = np.asarray(frame.convert("RGB")).astype(float)
    return int(np.sum(np.all(np.abs(img - rgb(DETECTED_COLOR)) <= 30, axis=2)))


def test_animation_gif_shows_detection_growing(tmp_path):
    T = 40
    history = [
        [RING.intersection(box([0, 0], [x, 20])) if x > 0 else None, None] for x in (0, 4, 6, 10)
    ]
    view = make_view(
        known=[KNOWN_RING, None], T=T, detected=np.linspace(0, 1, T)[:, None].repeat(2, 1)
    )
    path = animate_mission(view, tmp_path / "run.gif", frames=8, fps=5, known_history=history,
                           known_steps=[0, 10, 20, 35])
    im = open_image(path, "GIF")
    assert im.n_frames == 8
    counts = []
    for k in (0, im.n_frames - 1):
        im.seek(k)
        counts.append(green_pixels(im))
    assert counts[0] == 0 and counts[1] > 200


def test_animation_subsamples_and_checks_path(tmp_path):
    view = make_view(T=5)
    path = animate_mission(view, tmp_path / "short.gif", frames=60)
    assert open_image(path, "GIF").n_frames == 5  # never more frames than steps
    with pytest.raises(ConfigError, match=r"\.gif"):
        animate_mission(view, tmp_path / "short.png")
    with pytest.raises(ConfigError, match="known_history\\[0\\]: expected 2"):
        animate_mission(view, tmp_path / "bad.gif", known_history=[[None]])


# ------------------------------------------------------------------ 3-D
class _MeshSet:
    """A stand-in 3-D obstacle set: the plotting needs only ``dim``, ``len`` and ``meshes``."""

    dim = 3

    def __init__(self, meshes):
        self.meshes = list(meshes)

    def __len__(self):
        return len(self.meshes)


def view_3d(obstacles, *, detected=None):
    grid = Grid.from_bounds([[0, 0, 0], [10, 10, 5]], 0.5)
    T = 20
    s = np.linspace(0, 1, T)
    p = np.zeros((T, 2, 4))
    p[:, 0, 0], p[:, 0, 1], p[:, 0, 2] = 1 + 8 * s, 1.0, 1 + 2 * s
    p[:, 1, 0], p[:, 1, 1], p[:, 1, 2] = 9.0, 1 + 8 * s, 4.0
    return MissionView(grid, obstacles, t=s * 5, p=p, name="3-D", detected=detected)


def test_3d_mission_decimates_big_meshes(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    meshes = [
        trimesh.creation.box((2, 2, 3)).apply_translation((3, 3, 1.5)),
        trimesh.creation.icosphere(subdivisions=4, radius=1.5).apply_translation((7, 6, 2)),
    ]
    assert sum(len(m.faces) for m in meshes) > MAX_MESH_FACES
    view = view_3d(_MeshSet(meshes), detected=np.linspace(0, 1, 20)[:, None].repeat(2, 1))
    fig = mission_figure(view)
    ax = fig.axes[0]
    assert ax.name == "3d"
    (coll,) = ax.collections
    assert 0.9 * MAX_MESH_FACES <= len(coll.get_facecolor()) <= MAX_MESH_FACES
    open_image(plot_mission(view, tmp_path / "m3.png"), "PNG")
    assert open_image(animate_mission(view, tmp_path / "m3.gif", frames=4), "GIF").n_frames == 4


def test_face_budget_keeps_small_meshes_whole():
    assert _face_budget([12, 5120], 5000).tolist() == [12, 4988]
    assert _face_budget([5120, 12, 300], 1000).tolist() == [688, 12, 300]
    assert _face_budget([10, 20], 100).tolist() == [10, 20]


@pytest.mark.skipif(
    importlib.util.find_spec("descswarm_geo.geometry.mesh") is None,
    reason="descswarm_geo/geometry/mesh.py (the trimesh backend) is not written yet",
)
def test_3d_mission_with_mesh_obstacles(tmp_path):
    import trimesh

    from descswarm_geo.geometry.mesh import MeshObstacles

    obs = MeshObstacles([trimesh.creation.box((2, 2, 2)).apply_translation((5, 5, 2))])
    view = view_3d(obs)
    open_image(plot_mission(view, tmp_path / "mesh.png"), "PNG")
    assert len(mission_figure(view).axes[0].collections) == 1


class _Opaque:
    """A 3-D set that does not expose its meshes."""

    dim = 3

    def __len__(self):
        return 1


def test_3d_without_meshes_is_an_error():
    with pytest.raises(ConfigError, match="expected an attribute 'meshes'"):
        mission_figure(view_3d(_Opaque()))


# ------------------------------------------------------------------ the view
def test_view_rejects_bad_shapes():
    grid = Grid.from_bounds([[0, 0], [4, 4]], 1.0)
    with pytest.raises(ConfigError, match=r"MissionView\.p: expected shape \(T, N, 3\) with T = 3"):
        MissionView(grid, None, t=np.arange(3.0), p=np.zeros((3, 2, 4)))
    with pytest.raises(ConfigError, match=r"MissionView\.J: expected shape \(3,\)"):
        MissionView(grid, None, t=np.arange(3.0), p=np.zeros((3, 2, 3)), J=np.zeros(4))
    obs = PolygonObstacles([box([0, 0], [1, 1])])
    with pytest.raises(ConfigError, match="known: expected 1 entries"):
        MissionView(grid, obs, t=np.arange(3.0), p=np.zeros((3, 2, 3)), known=[])
    with pytest.raises(ConfigError, match=r"dstar_final: expected shape \(16,\)"):
        MissionView(grid, obs, t=np.arange(3.0), p=np.zeros((3, 2, 3)), dstar_final=np.zeros(15))
    with pytest.raises(ConfigError, match="descriptors: expected 0, 1 or N = 2"):
        MissionView(
            grid, obs, t=np.arange(3.0), p=np.zeros((3, 2, 3)), descriptors=[Gaussian()] * 3
        )
    with pytest.raises(ConfigError, match="background: expected"):
        mission_figure(
            MissionView(grid, obs, t=np.arange(3.0), p=np.zeros((3, 2, 3))), background="d*"
        )


# ------------------------------------------------------------------ laziness
@pytest.mark.parametrize("module", ["descswarm_geo", "descswarm_geo.plotting"])
def test_import_does_not_load_matplotlib(module):
    code = f"import sys, {module}; print(any(m.split('.')[0] == 'matplotlib' for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
