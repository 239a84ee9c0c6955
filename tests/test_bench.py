"""``descswarm bench``: the smoke run (``--quick``) checks agreement and writes the JSON.

No timing is asserted.
"""

import argparse
import json
from pathlib import Path

import pytest

from descswarm_geo import ConfigError, bench

#: the ROS maps of the realmap scenario (package code never reads tests/: the path is an argument)
REALMAPS = Path(__file__).resolve().parent / "data" / "realmaps"

ROW_KEYS = {
    "name", "grid", "cells", "agents", "obstacles", "task", "steps", "warmup_steps",
    "fast_steps_per_s", "fast_ms_per_step", "evaluate_ms_per_step", "runner_ms_per_step",
    "cpu_ms_per_step", "naive_evaluations", "naive_s_per_step", "naive_steps_per_s", "ratio",
    "peak_rss_mb", "agreement", "max_rel_diff", "agree",
}


def args(tmp_path, **kw):
    base = {"scenarios": "all", "steps": None, "out": str(tmp_path / "bench.json"), "quick": True,
            "realmap": str(REALMAPS)}
    base.update(kw)
    return argparse.Namespace(**base)


def test_quick_bench_agrees_and_writes_json(tmp_path, capsys):
    a = args(tmp_path)
    assert bench.main(a) == 0
    doc = json.loads((tmp_path / "bench.json").read_text())
    assert doc["tolerance"] == bench.TOLERANCE == 1e-6
    assert [r["name"] for r in doc["scenarios"]] == list(bench.SCENARIOS)
    for r in doc["scenarios"]:
        assert ROW_KEYS <= set(r), sorted(ROW_KEYS - set(r))
        assert r["agree"] and r["max_rel_diff"] <= 1e-6
        assert set(r["agreement"]) == {"u_task", "u_obs", "u_ca", "u", "J_df", "J_ca", "J"}
        assert r["naive_evaluations"] >= 2 and r["steps"] >= 1
        assert r["max_move_m"] > 0  # a real stepping loop: the agents moved
    assert {"cpus", "numba", "load_avg_start"} <= set(doc["machine"])
    out = capsys.readouterr().out
    assert "fast st/s" in out and "grid1024" in out


def test_disagreement_fails_loudly(tmp_path, monkeypatch, capsys):
    """A scenario whose terms differ by more than 1e-6 makes the command exit 1."""
    real = bench.run_scenario

    def spoiled(name, **kw):
        row = real(name, **kw)
        row["max_rel_diff"], row["agree"] = 1e-3, False
        return row

    monkeypatch.setattr(bench, "run_scenario", spoiled)
    def in_process(name, steps, quick, tol, realmap):
        return bench.run_scenario(name, steps=steps, quick=quick, realmap=realmap)

    monkeypatch.setattr(bench, "_run_isolated", in_process)
    assert bench.main(args(tmp_path, scenarios="grid1024")) == 1
    assert "FAILED" in capsys.readouterr().err
    assert json.loads((tmp_path / "bench.json").read_text())["scenarios"][0]["agree"] is False


def test_scenario_names_are_checked(tmp_path):
    with pytest.raises(ConfigError, match="--scenarios: expected 'all' or names"):
        bench.main(args(tmp_path, scenarios="grid1024,grid9"))
    with pytest.raises(ConfigError, match="--steps: must be >= 1"):
        bench.main(args(tmp_path, steps=0))


def test_realmap_needs_a_path(tmp_path, monkeypatch, capsys):
    """Without --realmap the realmap scenario is skipped from 'all' with a line, and an error
    when it is named; a wrong path is an error before anything runs."""
    ran = []
    monkeypatch.setattr(
        bench, "_run_isolated", lambda name, *a: ran.append(name) or {"name": name, "agree": True}
    )
    monkeypatch.setattr(bench, "check_targets", lambda rows: [])
    monkeypatch.setattr(bench, "_table", lambda rows: "")
    monkeypatch.setattr(bench, "_machine", dict)
    assert bench.main(args(tmp_path, realmap=None)) == 0
    assert ran == [n for n in bench.SCENARIOS if n not in bench.MAP_SCENARIOS]
    assert bench.MAP_SCENARIOS == ("realmap", "warehouse_fov")
    err = capsys.readouterr().err
    assert "bench: realmap: skipped (no --realmap PATH" in err
    assert "bench: warehouse_fov: skipped (no --realmap PATH" in err
    with pytest.raises(ConfigError, match="--realmap: the warehouse_fov scenario needs a ROS map"):
        bench.main(args(tmp_path, scenarios="warehouse_fov", realmap=None))
    with pytest.raises(ConfigError, match="--realmap: the realmap scenario needs a ROS map"):
        bench.main(args(tmp_path, scenarios="realmap", realmap=None))
    with pytest.raises(ConfigError, match="--realmap: the realmap scenario needs a ROS map"):
        bench.build("realmap", quick=True)
    with pytest.raises(FileNotFoundError, match="--realmap: expected a ROS map .yaml or a folder"):
        bench.main(args(tmp_path, scenarios="realmap", realmap=str(tmp_path / "nowhere")))
    ran.clear()
    bench.main(args(tmp_path, scenarios="realmap"))
    assert ran == ["realmap"]
    assert bench.largest_ros_map(REALMAPS).name == "willow-2010-02-18-0.10.yaml"
    # warehouse_fov: the nav2 warehouse map, else the nav2 depot map (the one shipped here)
    assert bench.fine_ros_map(REALMAPS).name == "depot.yaml"
    with pytest.raises(FileNotFoundError, match="nav2_bringup/maps/warehouse.yaml or depot"):
        bench.fine_ros_map(tmp_path)


def test_isolated_worker_imports_this_package_not_one_in_the_working_directory(
    tmp_path, monkeypatch
):
    """``python -m`` puts the working directory first on sys.path: a ``descswarm_geo`` folder
    there must not be what the scenario's worker process times."""
    import subprocess
    import sys

    import descswarm_geo

    impostor = tmp_path / "descswarm_geo"
    impostor.mkdir()
    (impostor / "__init__.py").write_text("")
    monkeypatch.chdir(tmp_path)
    seen = {}
    real_popen = subprocess.Popen  # subprocess.run would take the patched one

    class FakeWorker:
        """Stands in for the worker process: asks the same interpreter, with the same flags
        and working directory, which package it imports, and writes the row."""

        def __init__(self, cmd, **kw):
            assert cmd[:3] == [sys.executable, "-m", "descswarm_geo.bench"]
            probe = "import importlib.util as u; print(u.find_spec('descswarm_geo').origin)"
            with real_popen([sys.executable, "-c", probe], cwd=kw.get("cwd"),
                            stdout=subprocess.PIPE, text=True) as p:
                seen["origin"] = p.communicate()[0].strip()
            Path(cmd[6]).write_text(json.dumps({"name": cmd[3]}))
            self.returncode = 0

        def wait(self, timeout=None):
            return self.returncode

    monkeypatch.setattr(bench.subprocess, "Popen", FakeWorker)
    assert bench._run_isolated("grid1024", 1, True) == {"name": "grid1024"}
    assert Path(seen["origin"]).resolve() == Path(descswarm_geo.__file__).resolve()


def test_naive_check_uses_what_was_known_at_each_checked_state():
    """With detection on, the obstacles known at the first checked state are fewer than at the
    last: each state is checked against the naive path with its own known set and masks (the
    bench once used the set known at the end for both, a 2e-3 disagreement here)."""
    r = bench.run_scenario("warehouse_fov", steps=60, realmap=str(REALMAPS))
    first, last = r["known_obstacle_cells"]
    assert first < last  # detection revealed more between the two checked states
    assert r["agree"] and r["max_rel_diff"] <= 1e-6, r["agreement"]


def test_the_held_out_fov_map_of_the_benchmarks_loads_as_described():
    """benchmarks/house_fov.yaml (map_ab.py's held-out mission) stays loadable: 0.03 m cells,
    4 Gaussian agents and 4 field-of-view sensors, detection on."""
    from descswarm_geo.descriptors import Gaussian, SigmoidFOV
    from descswarm_geo.mapfile import load_map

    sc = load_map(Path(__file__).resolve().parents[1] / "benchmarks" / "house_fov.yaml")
    assert sc.grid.shape == (667, 433) and sc.grid.step == pytest.approx([0.03, 0.03], rel=1e-3)
    kinds = [type(d) for d in sc.descriptors]
    assert kinds.count(Gaussian) == 4 and kinds.count(SigmoidFOV) == 4
    assert sc.sensing is not None and sc.sensing.detection
