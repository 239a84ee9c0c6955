"""Shipped maps (``maps/``) and the paper checks of their examples (``examples/``).

1. Every shipped map loads and runs a few steps; the recorded arrays have
   the documented shapes (T = steps + 1 states, time first).
2. Each paper check holds at full length: the test calls the example's
   ``main()`` (imported by path) and asserts on the numbers it returns.
3. The real-format data under ``maps/data/`` are the files that
   ``maps/data/SOURCES.md`` describes (sha256 prefixes), and every map is
   listed in ``maps/README.md``.
"""

import hashlib
import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation

ROOT = Path(__file__).resolve().parent.parent
MAPS = sorted((ROOT / "maps").glob("*.yaml"))
SHORT = 5


def _example(name):
    """Import ``examples/<name>.py`` as a module."""
    path = ROOT / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"examples_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_shipped_maps_are_there():
    names = {p.stem for p in MAPS}
    assert {"fig3", "fig4", "fig5", "fig8", "fig9", "ros_house", "movingai_room",
            "geojson_floor", "mesh_room"} <= names


# ------------------------------------------------------------- 1. short runs
@pytest.mark.parametrize("path", MAPS, ids=[p.stem for p in MAPS])
def test_map_loads_and_runs_shortened(path):
    sc = load_map(path)
    N, n = sc.initial_states.shape
    assert n == sc.grid.dim + 1
    res = Simulation(sc).run(steps=SHORT, progress=False)
    T = SHORT + 1
    assert res.t.shape == (T,)
    for key in ("p", "u_task", "u_obs", "u_ca", "u"):
        arr = getattr(res, key)
        assert arr.shape == (T, N, n), key
        assert np.all(np.isfinite(arr)), key
    for key in ("J_df", "J_ca", "J"):
        assert getattr(res, key).shape == (T,), key
    assert np.allclose(res.t, np.arange(T) * sc.simulation.dt)
    assert np.array_equal(res.p[0], sc.initial_states)
    assert res.metrics["steps"] == SHORT
    assert res.metrics["collisions"] == 0


# ----------------------------------------------------- 2. the paper's checks
def test_fig3_without_u_obs_an_agent_crosses_with_it_none_comes_within_r():
    out = _example("fig3_obstacle_avoidance").main()
    r = out["r"]
    wo, w = out["without_u_obs"], out["with_u_obs"]
    assert wo["collisions"] > 0 or wo["min_obstacle_distance"] < 0
    # agent 0, the field-of-view agent on the wall's line of sight, goes through it
    assert 0 in wo["agents_crossed"]
    assert w["min_obstacle_distance"] >= r
    assert w["collisions"] == 0 and w["agents_inside"] == []
    # and it still gets past the wall (its final x beyond the wall's far face at x = 7.4)
    assert w["final_positions"][0][0] > 7.4
    assert all(out["checks"].values())


def test_fig4_effective_coverage_J_non_increasing_and_above_zero():
    out = _example("fig4_effective_coverage").main()
    assert out["rises"] == 0
    assert out["max_relative_change"] <= 1e-9
    assert out["J_final"] < out["J_initial"]
    assert out["J_final"] > 0.1 * out["J_initial"]
    assert out["last_quarter_drop"] < 0.1  # levelled off, not heading to zero
    assert out["collisions"] == 0 and out["min_obstacle_distance"] >= out["r"]
    assert all(out["checks"].values())


def test_fig5_symmetric_deadlock_is_reported():
    out = _example("fig5_deadlock").main()
    assert out["deadlock"] is True
    assert out["J_final"] > 0.5 * out["J_initial"]
    assert out["distance_moved"] > 0.5
    assert 0 < out["wall_distance_final"] < out["R"]
    # the two terms cancel along the axis; nothing pushes the agent sideways
    ut, uo = np.array(out["u_task_final"]), np.array(out["u_obs_final"])
    assert ut[0] > 0 > uo[0]
    assert abs(ut[0] + uo[0]) < 1e-6 * abs(ut[0])
    assert abs(ut[1]) < 1e-9 and abs(out["end"][1] - 5.0) < 1e-9
    assert all(out["checks"].values())


def test_fig8_collision_avoidance_keeps_pairs_r_apart():
    out = _example("fig8_collision_avoidance").main()
    r = out["r"]
    assert out["without_ca"]["min_pair_distance"] < r
    assert out["with_ca"]["min_pair_distance"] >= r
    assert out["with_ca"]["guard_interventions"] == 0
    assert all(out["checks"].values())


def test_fig9_collision_avoidance_keeps_the_swarm_within_d():
    out = _example("fig9_effective_collision").main()
    w, wo = out["with_ca"], out["without_ca"]
    assert w["max_pair_distance"] <= out["d"]
    assert w["min_pair_distance"] >= out["r"]
    assert wo["max_pair_distance"] > out["d"]
    assert w["centroid_travel"] > 5.0  # the swarm moves as a group, it does not just sit
    assert all(out["checks"].values())


def test_moving_obstacles_no_contact_detection_and_J_split():
    """examples/moving_obstacles.py, shortened (the cart reaches the agents' row, the crate is
    seen): no state within r of an obstacle at its time, no unavoidable contact, the moving
    obstacles detected, and per step only the obstacles' part of J's change is ever positive
    (docs/theory.md, "Moving obstacles")."""
    out = _example("moving_obstacles").main(
        steps={"corridor_crossing": 100, "fig6_moving": 200}, split=True)
    cc, fig6 = out["corridor_crossing"], out["fig6_moving"]
    for row in (cc, fig6):
        assert all(row["checks"].values()), row["checks"]
        assert row["min_clearance"] >= row["r"]
    assert cc["J_rises"] > 0 and cc["obstacle_part"]["rises"] > 0  # J is not monotone ...
    assert cc["agent_part"]["max"] < 0  # ... but the agents' part never raises it
    assert fig6["first_seen_s"][2] is not None and fig6["first_seen_s"][2] < 10.0  # the crate


REAL = ("ros_house", "movingai_room", "geojson_floor", "mesh_room")


@pytest.mark.parametrize("name", REAL)
def test_real_map_mission_is_safe_and_makes_progress(name):
    run = _example("real_maps").main(maps=(name,))[name]
    assert run["collisions"] == 0
    assert run["min_obstacle_distance"] >= run["obstacle_r"]
    assert run["min_pair_distance"] >= run["collision_r"]
    assert run["J_final"] < run["J_initial"]
    assert run["obstacles"] > 0
    assert all(run["checks"].values())


def test_walls_room_guard_keeps_r_from_a_surface_and_no_step_goes_through_it():
    """maps/mesh_walls.yaml (an open room mesh, ``solid: false``), coarsened and with long steps
    so that the walls are reached within 40 steps: the guard alone keeps every agent r from
    them; without it agents pass through (the check can fail)."""
    walls = _example("walls_room")
    coarse = {"simulation.dt": 0.2, "domain.resolution": 0.5}
    runs = {}
    for guard in (True, False):
        sc = load_map(ROOT / "maps" / "mesh_walls.yaml", {**coarse, "simulation.guard": guard})
        res = Simulation(sc).run(steps=40, progress=False)
        runs[guard] = (res.metrics, walls.crossing_steps(sc.obstacles.meshes[0], res.p[:, :, :3]))
    assert not sc.obstacles.solid and sc.obstacles.masks(sc.grid).nnz == 0
    (m, crossed), (m_off, crossed_off) = runs[True], runs[False]
    assert m["guard_interventions"] > 0
    assert m["collisions"] == 0 and crossed == 0
    assert m["min_obstacle_distance"] >= sc.obstacle_term.r
    assert crossed_off > 0 and m_off["min_obstacle_distance"] < sc.obstacle_term.r


def test_walls_room_mesh_file_is_the_generated_one():
    walls = _example("walls_room")
    shipped = trimesh.load_mesh(walls.MESH, process=False)
    made = walls.walls_room_mesh()
    assert np.array_equal(shipped.vertices, made.vertices)
    assert np.array_equal(shipped.faces, made.faces)


# ------------------------------------------------- 3. data files and README
def _data_files():
    data = ROOT / "maps" / "data"
    return sorted(p for p in data.rglob("*") if p.is_file() and p.name != "SOURCES.md")


def test_data_files_match_their_sources_entry():
    sources = (ROOT / "maps" / "data" / "SOURCES.md").read_text()
    files = _data_files()
    assert files
    for p in files:
        rel = p.relative_to(ROOT / "maps" / "data").as_posix()
        row = next((line for line in sources.splitlines() if line.startswith(f"| `{rel}` |")), None)
        assert row is not None, f"{rel} is not described in maps/data/SOURCES.md"
        prefix = re.search(r"sha256 ([0-9a-f]+)", row).group(1)
        assert hashlib.sha256(p.read_bytes()).hexdigest().startswith(prefix), rel


def test_readme_lists_every_map():
    readme = (ROOT / "maps" / "README.md").read_text()
    for p in MAPS:
        assert f"`{p.name}`" in readme, p.name


def test_plot_laws_draws_figs_2_and_7(tmp_path):
    """examples/plot_laws.py: the figure of h and f in docs/ is drawn from the package's laws."""
    out = _example("plot_laws").main(out=tmp_path / "laws.png")
    assert (tmp_path / "laws.png").stat().st_size > 10_000
    assert out["h_capped"] == [5.0, 5.0]  # the capped law's plateau at 0.6 and 1.12 m
    assert out["h_paper"][0] == pytest.approx(1.4**3 / 0.4)
    assert out["f_paper_7.5"] == pytest.approx(69.42857142857143)
