"""The descswarm command: run, validate, info, schema; exit codes; light imports."""

import json
import os
import subprocess
import sys
from pathlib import Path

import jsonschema
import numpy as np
import pytest
import yaml
from test_mapfile import BASE

from descswarm_geo.cli import main
from descswarm_geo.mapfile import apply_overrides
from descswarm_geo.spec import json_schema

ROOT = Path(__file__).resolve().parents[1]
QUICK = apply_overrides(BASE, {"simulation.steps": 8, "domain.resolution": 0.5})


@pytest.fixture
def quick_map(tmp_path):
    p = tmp_path / "quick.yaml"
    p.write_text(yaml.safe_dump(QUICK))
    return p


def test_run_writes_outputs_and_summary(quick_map, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(quick_map), "--out", str(out), "--no-plots", "--quiet", "--steps", "5",
                 "--set", "controller.beta=2"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["steps"] == 5
    with np.load(out / "trajectory.npz") as data:
        assert data["p"].shape == (6, 6, 3)
    resolved = yaml.safe_load((out / "resolved.yaml").read_text())
    assert resolved["controller"]["beta"] == 2 and resolved["simulation"]["steps"] == 5
    assert json.loads((out / "metrics.json").read_text())["steps"] == 5


def test_run_says_when_it_compiles_the_kernels_first(quick_map, tmp_path, capsys, monkeypatch):
    """Without numba's cache a fast-path run compiles (a minute): it says so before, not inside
    the bar; an exact-path run compiles nothing and says nothing of it."""
    from descswarm_geo import fast

    asked = []

    def cached(names=None):
        asked.append(names)
        return False

    monkeypatch.setattr(fast, "kernels_cached", cached)
    fast_run = ["--no-plots", "--steps", "2", "--set", "simulation.evaluation=fast"]
    assert main(["run", str(quick_map), "--out", str(tmp_path / "a"), *fast_run]) == 0
    err = capsys.readouterr().err
    assert asked == [["window_pass"]]
    assert "compiling the fast path's kernels for this mission, once per machine" in err
    assert err.index("compiling") < err.index("compiled in") < err.index(", fast path")
    # the same small mission left to auto takes the exact path: no question, no message
    assert main(["run", str(quick_map), "--out", str(tmp_path / "b"), "--no-plots", "--steps",
                 "2"]) == 0
    err = capsys.readouterr().err
    assert asked == [["window_pass"]] and "compiling" not in err and ", exact path" in err
    assert json.loads((tmp_path / "b" / "metrics.json").read_text())["evaluation"] == "exact"
    monkeypatch.setattr(fast, "kernels_cached", lambda names=None: True)
    assert main(["run", str(quick_map), "--out", str(tmp_path / "c"), *fast_run]) == 0
    assert "compiling" not in capsys.readouterr().err
    assert json.loads((tmp_path / "c" / "metrics.json").read_text())["evaluation"] == "fast"


def test_an_exact_path_run_never_imports_numba(quick_map, tmp_path):
    """The first run of a small mission on a new machine waits for no compile: the exact path
    does not even import numba (docs/fast-path.md, "Which path a mission takes")."""
    code = (
        "import sys; from descswarm_geo.cli import main; "
        f"rc = main(['run', {str(quick_map)!r}, '--out', {str(tmp_path / 'r')!r}, '--quiet', "
        "'--steps', '3']); "
        "print(rc, 'numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[-2:] == ["0", "False"]


def test_warm_up_builds_every_window_pass_a_mission_can_take():
    """warm_up (``descswarm warm-up``) leaves nothing for a mission to compile in the window
    pass: the builds with and without the sigmoid rows, the sub-block build of dense Gaussian
    swarms, and the tables of both (serial and on all threads)."""
    from descswarm_geo import _kernels as k
    from descswarm_geo import bench

    bench.warm_up()
    builds = {tuple(str(t) for t in sig[-2:]) for sig in k.window_pass.signatures}
    assert {("none", "none"), ("bool", "none"), ("none", "int64")} <= builds
    assert k.gaussian_tables.signatures and k.gaussian_tables_parallel.signatures


@pytest.mark.parametrize("cached", [False, True])
def test_warm_up_compiles_or_loads_the_kernels_and_says_which(cached, capsys, monkeypatch):
    from descswarm_geo import bench, fast

    calls = []
    monkeypatch.setattr(fast, "kernels_cached", lambda: cached)
    monkeypatch.setattr(bench, "warm_up", lambda: calls.append("warm_up"))
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/some/cache")
    assert main(["warm-up"]) == 0
    out = capsys.readouterr().out
    assert calls == ["warm_up"]
    assert ("already cached; loaded" if cached else "compiled and cached") in out
    assert "numba cache: /some/cache" in out


def test_kernels_cached_sees_an_empty_cache(tmp_path):
    code = "from descswarm_geo.fast import kernels_cached; print(kernels_cached())"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "empty")}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    assert out.stdout.strip() == "False"


def test_bad_map_exits_2_with_file_and_key(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(apply_overrides(QUICK, {"agents[0].descriptor.sigma": -1})))
    assert main(["run", str(p), "--out", str(tmp_path / "r"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{p}: agents[0].descriptor.sigma: must be > 0, got -1" in err
    assert "Traceback" not in err
    assert not (tmp_path / "r").exists()
    assert main(["validate", str(p)]) == 2


def test_validate_and_info(quick_map, capsys):
    assert main(["validate", str(quick_map)]) == 0
    assert "ok" in capsys.readouterr().out
    assert main(["info", str(quick_map), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["grid"] == [40, 20] and info["agents"] == 6 and info["memory_estimate_bytes"] > 0


def test_huge_grid_is_refused_with_estimate(tmp_path, capsys):
    p = tmp_path / "huge.yaml"
    p.write_text(yaml.safe_dump(apply_overrides(QUICK, {"domain.resolution": 1e-5})))
    assert main(["validate", str(p)]) == 2
    code = main(["run", str(p), "--quiet", "--no-plots", "--out", str(tmp_path / "r")])
    assert code == 3
    assert "GiB" in capsys.readouterr().err


def test_schema_accepts_every_shipped_map_and_rejects_a_typo(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema == json.loads(json.dumps(json_schema()))
    jsonschema.Draft202012Validator.check_schema(schema)
    maps = sorted((ROOT / "maps").glob("*.yaml")) + []
    for p in maps:
        jsonschema.validate(yaml.safe_load(p.read_text()), schema)
    jsonschema.validate(QUICK, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(apply_overrides(QUICK, {"controller.betta": 1}), schema)


def test_import_is_light():
    """``import descswarm_geo`` loads none of the heavy dependencies."""
    code = (
        "import sys, descswarm_geo, descswarm_geo.controller; "
        "heavy = [m for m in ('matplotlib', 'shapely', 'trimesh', 'fcl', 'dask', 'numba') "
        "if m in sys.modules]; "
        "print(heavy)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"


def test_console_script_help():
    out = subprocess.run(
        [sys.executable, "-m", "descswarm_geo.cli", "--help"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0 and "validate" in out.stdout


def test_run_with_figures_then_replot(quick_map, tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(quick_map), "--out", str(out), "--quiet", "--steps", "3"]) == 0
    first = (out / "mission.png").stat().st_mtime_ns
    for name in ("mission.png", "cost.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (out / "cost.png").unlink()
    assert main(["plot", str(out)]) == 0
    assert (out / "cost.png").exists() and (out / "mission.png").stat().st_mtime_ns >= first
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    assert main(["plot", str(tmp_path)]) == 2  # not a run directory


def test_sweep_compiles_the_kernels_only_when_a_run_takes_the_fast_path(quick_map, monkeypatch):
    """A sweep whose runs all take the exact path (simulation.evaluation) compiles nothing; one
    with a fast-path run compiles every kernel before its workers start."""
    from descswarm_geo import cli, sweep

    calls = []
    monkeypatch.setattr(cli, "_compile_kernels", lambda quiet: calls.append("compile"))
    monkeypatch.setattr(sweep, "cli_sweep", lambda args: calls.append("sweep") or 0)
    base = ["sweep", str(quick_map), "--seeds", "0..1", "--out", "unused", "--quiet"]
    assert main([*base, "--set", "controller.beta=0.5,1"]) == 0
    assert calls == ["sweep"]
    calls.clear()
    assert main([*base, "--set", "simulation.evaluation=exact,fast"]) == 0
    assert calls == ["compile", "sweep"]
