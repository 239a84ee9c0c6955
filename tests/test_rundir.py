"""Tests of :mod:`descswarm_geo.rundir` and of the flat, lazy top level of the package."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from test_mapfile import BASE

import descswarm_geo as ds
from descswarm_geo.errors import MapError
from descswarm_geo.frames import GRID_KEYS
from descswarm_geo.mapfile import apply_overrides, load_map
from descswarm_geo.rundir import Run, load_run, mission_view, replot, run_mission, save_run
from descswarm_geo.simulation import Result, Simulation

ROOT = Path(__file__).resolve().parents[1]
QUICK = apply_overrides(
    BASE, {"simulation.steps": 6, "simulation.dt": 0.05, "domain.resolution": 0.25}
)


@pytest.fixture
def quick_map(tmp_path):
    p = tmp_path / "quick.yaml"
    p.write_text(yaml.safe_dump(QUICK))
    return p


# ------------------------------------------------------------------ the top level
def test_flat_api_names_resolve_to_their_modules():
    import descswarm_geo.mapfile
    import descswarm_geo.rundir
    import descswarm_geo.simulation

    assert ds.load_map is descswarm_geo.mapfile.load_map
    assert ds.Simulation is descswarm_geo.simulation.Simulation
    assert ds.run_mission is descswarm_geo.rundir.run_mission
    assert ds.load_run is descswarm_geo.rundir.load_run
    assert ds.save_run is descswarm_geo.rundir.save_run
    assert {"load_map", "Simulation", "run_mission", "load_run", "save_run"} <= set(dir(ds))
    with pytest.raises(AttributeError, match="no attribute 'run_misson'"):
        ds.run_misson  # noqa: B018


def test_import_loads_no_heavy_dependency_until_a_name_is_used():
    """``import descswarm_geo`` loads no matplotlib, shapely, numba or scipy; the names resolve."""
    heavy = "('matplotlib', 'shapely', 'numba', 'scipy')"
    code = (
        "import sys, descswarm_geo as ds\n"
        f"print([m for m in {heavy} if m in sys.modules])\n"
        "names = [ds.load_map, ds.Simulation, ds.run_mission, ds.load_run]\n"
        "print([f'{f.__module__}.{f.__name__}' for f in names])\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    before, names = out.strip().splitlines()
    assert before == "[]"
    assert names == str(
        [
            "descswarm_geo.mapfile.load_map",
            "descswarm_geo.simulation.Simulation",
            "descswarm_geo.rundir.run_mission",
            "descswarm_geo.rundir.load_run",
        ]
    )


def _package_imports(path):
    """Modules of descswarm_geo that ``path`` imports (module level and inside functions)."""
    found = set()
    # the package the file is in, e.g. ("descswarm_geo", "plotting")
    package = path.resolve().parent.relative_to(ROOT.resolve()).parts
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = ".".join(package[: len(package) - node.level + 1])
            found.add(f"{base}.{node.module}" if node.module else base)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("descswarm_geo"):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("descswarm_geo")}
    return found


BOTTOM_LAYER = ("descswarm_geo.errors", "descswarm_geo.grid", "descswarm_geo.rigid")


def test_plotting_imports_nothing_above_the_grid():
    files = sorted((ROOT / "descswarm_geo" / "plotting").glob("*.py"))
    assert files
    for path in files:
        for mod in _package_imports(path):
            assert mod in BOTTOM_LAYER or mod.startswith(
                "descswarm_geo.plotting."
            ), f"{path.name} imports {mod}"


def test_the_bottom_layer_imports_nothing_of_the_package_but_itself():
    for mod in BOTTOM_LAYER:
        path = ROOT / (mod.replace(".", "/") + ".py")
        assert _package_imports(path) <= set(BOTTOM_LAYER), f"{path.name}"


def test_result_is_a_plain_record():
    assert not hasattr(Result, "save")


# ------------------------------------------------------------------ writing and reading
def test_save_then_load_gives_the_same_run(quick_map, tmp_path):
    result = run_mission(quick_map, controller__beta=2.0)
    out = tmp_path / "run"
    files = save_run(result, out)
    assert [f.name for f in files] == [
        "trajectory.npz",
        "metrics.json",
        "resolved.yaml",
        "mission.png",
        "cost.png",
    ]
    run = load_run(out)
    assert isinstance(run, Run) and run.dir == out and run.known is None
    assert set(run.arrays) == {
        "t",
        "p",
        "u_task",
        "u_obs",
        "u_ca",
        "u",
        "J_df",
        "J_ca",
        "J",
        "J_obs",
        "final_dstar",
        "final_coverage",
        "task_state",
        *GRID_KEYS,
    }
    for key, value in run.arrays.items():
        if key not in GRID_KEYS:
            assert np.array_equal(value, getattr(result, key)), key
    assert run.grid().shape == result.scenario.grid.shape
    assert run.metrics == json.loads(json.dumps(result.metrics))
    assert run.resolved["controller"]["beta"] == 2.0 and run.resolved["simulation"]["steps"] == 6
    assert run.scenario().n_agents == result.scenario.n_agents


def test_run_mission_is_simulation_of_load_map(quick_map):
    a = run_mission(quick_map, steps=4, seed=3)
    b = Simulation(load_map(quick_map, seed=3)).run(steps=4, progress=False)
    assert np.array_equal(a.p, b.p) and a.steps == 4


def test_detection_run_keeps_its_known_geometry(tmp_path):
    sc = load_map(ROOT / "maps" / "fig6a.yaml", {"simulation.steps": 40})
    result = Simulation(sc).run(progress=False)
    out = tmp_path / "run"
    names = [f.name for f in save_run(result, out, plots=False)]
    assert names == ["trajectory.npz", "metrics.json", "resolved.yaml", "known.json"]
    run = load_run(out)
    assert run.known == json.loads(json.dumps(result.known_geometry))
    assert np.array_equal(run.arrays["detected"], result.detected)
    view = mission_view(run.scenario(), run.arrays, known=run.known)
    assert view.detection and len(view.known) == len(sc.obstacles)
    seen = [g is not None and not g.is_empty for g in view.known]
    assert seen == [bool(f > 0) for f in result.detected[-1]] and any(seen)
    assert [f.name for f in replot(out)] == ["mission.png", "cost.png"]


def test_not_a_run_directory(tmp_path):
    with pytest.raises(MapError, match="not a run directory"):
        load_run(tmp_path)
    with pytest.raises(MapError, match="not a run directory"):
        replot(tmp_path)


def test_replot_without_resolved_map_says_so(quick_map, tmp_path):
    out = tmp_path / "run"
    save_run(run_mission(quick_map), out, plots=False)
    (out / "resolved.yaml").unlink()
    assert load_run(out).resolved is None
    with pytest.raises(MapError, match="no resolved.yaml to rebuild the map from"):
        replot(out)
    assert not (out / "mission.png").exists()
