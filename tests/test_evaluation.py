"""simulation.evaluation: which path evaluates the controller (docs/fast-path.md, "Which path a
mission takes")."""

import json

import pytest
import yaml
from test_mapfile import BASE

from descswarm_geo.cli import main
from descswarm_geo.mapfile import apply_overrides, load_map
from descswarm_geo.scenario import AUTO_EXACT_WORK, choose_evaluation, window_cells
from descswarm_geo.simulation import Simulation

QUICK = apply_overrides(BASE, {"simulation.steps": 8, "domain.resolution": 0.5})


def _map(tmp_path, **overrides):
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(apply_overrides(QUICK, overrides)))
    return p


def test_auto_takes_the_exact_path_up_to_the_work_threshold_and_the_fast_path_beyond(tmp_path):
    sc = load_map(_map(tmp_path), {})
    cells = window_cells(sc)
    under = int(AUTO_EXACT_WORK // cells)  # the most steps the exact path is given
    assert under > 8
    for steps, path in ((under, "exact"), (under + 1, "fast")):
        sc = load_map(_map(tmp_path), {"simulation.steps": steps})
        assert sc.simulation.evaluation == "auto"
        assert choose_evaluation(sc) == path
    # an explicit setting wins either way, in the map and from Python
    big = {"simulation.steps": under + 1}
    assert choose_evaluation(load_map(_map(tmp_path), {**big, "simulation.evaluation": "exact"})) \
        == "exact"
    small = load_map(_map(tmp_path), {"simulation.evaluation": "fast"})
    assert choose_evaluation(small) == "fast"
    assert Simulation(small).evaluation == "fast"
    assert Simulation(small, fast=False).evaluation == "exact"
    assert Simulation(load_map(_map(tmp_path), {})).evaluation == "exact"


def test_the_path_is_in_metrics_and_info_and_both_paths_agree(tmp_path, capsys):
    p = _map(tmp_path)
    got = {}
    for path in ("exact", "fast"):
        out = tmp_path / path
        assert main(["run", str(p), "--out", str(out), "--quiet", "--no-plots",
                     "--set", f"simulation.evaluation={path}"]) == 0
        got[path] = json.loads((out / "metrics.json").read_text())
        assert got[path]["evaluation"] == path
    capsys.readouterr()
    assert got["exact"]["J_final"] == pytest.approx(got["fast"]["J_final"], rel=1e-9)
    assert main(["info", str(p), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["evaluation"] == "exact"


def test_a_wrong_evaluation_names_the_key_and_the_choices(tmp_path, capsys):
    p = _map(tmp_path, **{"simulation.evaluation": "quick"})
    assert main(["run", str(p), "--out", str(tmp_path / "r"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "simulation.evaluation" in err and "'exact'" in err and "'quick'" in err
    assert str(p) in err and not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "name",
    [
        "fig3_unicycle.yaml",  # unicycle kinematics, a field-of-view agent
        "fig6_moving.yaml",  # moving obstacles: the masks move on both paths
        "fig6b.yaml",  # obstacle detection, dynamic task, collision term
        "mesh_room_detect.yaml",  # 3-D meshes found by the sensor
    ],
)
def test_both_paths_run_the_same_mission(name):
    """Missions the default now gives the exact path still run on the fast one, and the two
    agree (the per-evaluation agreement is 1e-12, tests/test_fast.py)."""
    from pathlib import Path

    import numpy as np

    sc = load_map(Path(__file__).resolve().parents[1] / "maps" / name, {})
    a = Simulation(sc, fast=True).run(steps=30, progress=False)
    b = Simulation(sc, fast=False).run(steps=30, progress=False)
    assert a.metrics["evaluation"] == "fast" and b.metrics["evaluation"] == "exact"
    scale = np.abs(b.p).max()
    assert np.abs(a.p - b.p).max() <= 1e-9 * scale
    assert a.J == pytest.approx(b.J, rel=1e-9)
