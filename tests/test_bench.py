"""``descswarm bench``: the smoke run (``--quick``) checks agreement and writes the JSON.

No timing is asserted.
"""

import argparse
import json
import math

import numpy as np
import pytest

from descswarm_geo import ConfigError, Grid, bench
from descswarm_geo.controller import CollisionTerm, Controller, ObstacleTerm, Weight
from descswarm_geo.descriptors import Gaussian, Sigmoid, SigmoidFOV

ROW_KEYS = {
    "name", "grid", "cells", "agents", "obstacles", "task", "steps", "warmup_steps", "fast_steps_per_s",
    "fast_ms_per_step", "evaluate_ms_per_step", "runner_ms_per_step", "cpu_ms_per_step", "naive_evaluations",
    "naive_s_per_step", "naive_steps_per_s", "ratio", "peak_rss_mb", "agreement", "max_rel_diff", "agree",
}


def args(tmp_path, **kw):
    base = {"scenarios": "all", "steps": None, "out": str(tmp_path / "bench.json"), "quick": True}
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
    def in_process(name, steps, quick, tol):
        return bench.run_scenario(name, steps=steps, quick=quick)

    monkeypatch.setattr(bench, "_run_isolated", in_process)
    assert bench.main(args(tmp_path, scenarios="grid1024")) == 1
    assert "FAILED" in capsys.readouterr().err
    assert json.loads((tmp_path / "bench.json").read_text())["scenarios"][0]["agree"] is False


def test_scenario_names_are_checked(tmp_path):
    with pytest.raises(ConfigError, match="--scenarios: expected 'all' or names"):
        bench.main(args(tmp_path, scenarios="grid1024,grid9"))
    with pytest.raises(ConfigError, match="--steps: must be >= 1"):
        bench.main(args(tmp_path, steps=0))


def test_naive_controller_is_the_full_grid_exact_path():
    """The naive baseline computes the same formulas as Controller(window_tol=0)."""
    from discs import Discs

    grid = Grid.from_bounds([[0, 0], [6, 4]], 0.2)
    descs = [Gaussian(sigma=0.7), Sigmoid(range=0.8, steepness=5.0),
             SigmoidFOV(range=1.0, steepness=5.0, fov=math.radians(120), angular_steepness=5.0)]
    kw = {"weight": Weight("clipped", floor=3.0), "obstacle": ObstacleTerm(0.1, 1.0, 2.0),
              "collision": CollisionTerm(r=0.1, R=0.3, D=1.0, d=3.0), "obstacles": Discs([[3.0, 2.0]], [0.6]),
              "importance": np.linspace(0.5, 1.5, grid.size)}
    p = np.array([[1.5, 1.5, 0.3], [4.2, 2.2, 2.0], [2.0, 3.0, -1.0]])
    dstar = np.full(grid.size, 1.2)
    a = bench.NaiveController(grid, descs, **kw).evaluate(p, dstar)
    b = Controller(grid, descs, window_tol=0.0, **kw).evaluate(p, dstar)
    for name in ("u_task", "u_obs", "u_ca", "u", "J_df", "J_ca", "J", "e", "D", "d_obs", "dstar"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12), name
