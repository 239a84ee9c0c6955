"""``resolved.yaml`` is a complete, portable description of a run.

For every shipped map: ``descswarm run MAP --seed S`` from the repository root
(so relative data paths are relative to the start directory's map), then, from
another directory, ``descswarm run RUN/resolved.yaml`` reproduces the
trajectory bit for bit and ``descswarm plot RUN`` redraws the figures.
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from descswarm_geo.cli import main

ROOT = Path(__file__).resolve().parents[1]
MAPS = sorted(p for p in (ROOT / "maps").glob("*.yaml") if not p.name.startswith("."))
STEPS = 5
SEED = 11


def _arrays(run):
    with np.load(run / "trajectory.npz") as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("path", MAPS, ids=[p.stem for p in MAPS])
def test_rerun_of_resolved_yaml_from_elsewhere_is_bit_for_bit(path, tmp_path, monkeypatch):
    run, rerun = tmp_path / "run", tmp_path / "rerun"
    monkeypatch.chdir(ROOT)
    rel = path.relative_to(ROOT).as_posix()
    assert main(["run", rel, "--seed", str(SEED), "--steps", str(STEPS), "--out", str(run),
                 "--no-plots", "--quiet"]) == 0
    resolved = yaml.safe_load((run / "resolved.yaml").read_text())
    assert resolved["seed"] == SEED and resolved["simulation"]["steps"] == STEPS

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert (
        main(["run", str(run / "resolved.yaml"), "--out", str(rerun), "--no-plots", "--quiet"]) == 0
    )
    a, b = _arrays(run), _arrays(rerun)
    assert sorted(a) == sorted(b)
    for key in a:
        assert np.array_equal(a[key], b[key]), key
    # the resolved map of a resolved map is itself: nothing was left implicit
    assert yaml.safe_load((rerun / "resolved.yaml").read_text()) == resolved

    # and the figures redraw from the run directory alone, from yet another directory
    monkeypatch.chdir(tmp_path)
    assert main(["plot", "run"]) == 0
    assert (run / "mission.png").stat().st_size > 0 and (run / "cost.png").stat().st_size > 0


def test_seed_is_a_map_key_and_changes_random_groups(tmp_path, monkeypatch):
    """``--seed S`` is the map's ``seed: S``; with random groups it re-draws them."""
    from descswarm_geo.mapfile import load_map

    path = ROOT / "maps" / "movingai_room.yaml"
    a = load_map(path, seed=3, check_memory=False)
    b = load_map(path, {"seed": 3}, check_memory=False)
    c = load_map(path, check_memory=False)
    assert np.array_equal(a.initial_states, b.initial_states)
    assert not np.array_equal(a.initial_states, c.initial_states)
    assert a.resolved["seed"] == 3 and c.resolved["seed"] is None
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(a.resolved))
    monkeypatch.chdir(tmp_path)
    assert np.array_equal(load_map(p, check_memory=False).initial_states, a.initial_states)


def test_resolved_data_paths_are_absolute(monkeypatch):
    """A map names its data files relative to itself; resolved.yaml names them absolutely."""
    from descswarm_geo.mapfile import load_map

    monkeypatch.chdir(ROOT)
    for name, key in (
        ("ros_house", "occupancy"),
        ("geojson_floor", "geojson"),
        ("mesh_room", "mesh"),
        ("movingai_room", "movingai"),
    ):
        sc = load_map(f"maps/{name}.yaml", check_memory=False)
        paths = [o[key] for o in sc.resolved["obstacles"] if key in o]
        assert paths and all(Path(p).is_absolute() and Path(p).is_file() for p in paths), name
