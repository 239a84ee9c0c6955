"""Tests of :mod:`descswarm_geo.frames`: a run as a table and as labelled arrays.

Every value must come back exactly (``np.array_equal``) from ``trajectory.npz``.
"""

import shutil
import sys

import numpy as np
import pytest
import yaml
from test_rundir import QUICK

from descswarm_geo.errors import DependencyError, MapError
from descswarm_geo.fileio import write_npz
from descswarm_geo.frames import GRID_KEYS, components, to_dataframe, to_xarray
from descswarm_geo.mapfile import apply_overrides
from descswarm_geo.rundir import load_run, run_mission, save_run

pd = pytest.importorskip("pandas")
xr = pytest.importorskip("xarray")

MAP_2D = apply_overrides(QUICK, {"domain.resolution": 1.0, "simulation.steps": 3})
MAP_3D = {
    "name": "tiny3d",
    "domain": {"bounds": [[0, 0, 0], [4, 3, 2]], "resolution": 0.5},
    "obstacles": [{"box": {"min": [2, 0, 0], "max": [2.5, 1, 2]}}],
    "task": {"type": "effective"},
    "agents": [
        {"position": [1.0, 2.0, 1.0], "heading_deg": 30,
         "descriptor": {"type": "gaussian", "sigma": 0.6}},
        {"position": [3.2, 2.0, 1.2], "descriptor": {"type": "gaussian", "sigma": 0.6}},
    ],
    "controller": {"obstacle": {"r": 0.1, "R": 0.5, "M": 5.0}},
    "simulation": {"dt": 0.05, "steps": 3},
}


@pytest.fixture(scope="module", params=["2d", "3d"])
def run_dir(request, tmp_path_factory):
    base = tmp_path_factory.mktemp(f"frames-{request.param}")
    path = base / "map.yaml"
    path.write_text(yaml.safe_dump(MAP_2D if request.param == "2d" else MAP_3D))
    save_run(run_mission(path), base / "run", plots=False)
    return base / "run"


def _npz(run_dir):
    with np.load(run_dir / "trajectory.npz") as data:
        return {k: data[k] for k in data.files}


def test_dataframe_round_trips_the_npz_arrays(run_dir):
    arrays = _npz(run_dir)
    df = load_run(run_dir).to_dataframe()
    T, N, n = arrays["p"].shape
    names = components(n)
    assert len(df) == T * N
    assert list(df.columns[:3 + n]) == ["step", "t", "agent", *names]
    assert np.array_equal(df["t"].to_numpy().reshape(T, N), np.repeat(arrays["t"][:, None], N, 1))
    assert np.array_equal(df["step"].to_numpy().reshape(T, N)[:, 0], np.arange(T))
    assert np.array_equal(df["agent"].to_numpy().reshape(T, N)[0], np.arange(N))
    state = np.stack([df[c].to_numpy() for c in names], axis=-1).reshape(T, N, n)
    assert np.array_equal(state, arrays["p"])
    for key in ("u", "u_task", "u_obs", "u_ca"):
        back = np.stack([df[f"{key}_{c}"].to_numpy() for c in names], axis=-1).reshape(T, N, n)
        assert np.array_equal(back, arrays[key]), key
    for key in ("J_df", "J_ca", "J"):
        per_row = df[key].to_numpy().reshape(T, N)
        assert np.array_equal(per_row, np.repeat(arrays[key][:, None], N, 1)), key
    # grid fields and grid keys are not per (step, agent)
    assert not set(df.columns) & {"final_coverage", "task_state", *GRID_KEYS}


def test_xarray_round_trips_the_npz_arrays(run_dir):
    arrays = _npz(run_dir)
    run = load_run(run_dir)
    ds = run.to_xarray()
    T, N, n = arrays["p"].shape
    names = components(n)
    m = n - 1
    axes = ("x", "y", "z")[:m]
    assert dict(ds.sizes) == {"time": T, "agent": N, **dict(zip(axes, arrays["grid_shape"]))}
    assert np.array_equal(ds["time"].values, arrays["t"])
    for key in ("p", "u", "u_task", "u_obs", "u_ca"):
        assert all(ds[f"{key}_{c}"].dims == ("time", "agent") for c in names)
        back = np.stack([ds[f"{key}_{c}"].values for c in names], axis=-1)
        assert np.array_equal(back, arrays[key]), key
    for key in ("J_df", "J_ca", "J"):
        assert ds[key].dims == ("time",) and np.array_equal(ds[key].values, arrays[key]), key
    shape = tuple(arrays["grid_shape"])
    for key in ("final_dstar", "final_coverage", "task_state"):
        assert ds[key].dims == axes
        assert np.array_equal(ds[key].values, arrays[key].reshape(shape)), key
        assert np.array_equal(ds[key].values.ravel(), arrays[key]), key
    # the coordinates are the cells' own centres, in the stored axis order ("ij")
    centres = run.scenario().grid.centres()
    multi = np.unravel_index(np.arange(centres.shape[0]), shape)
    for a, name in enumerate(axes):
        assert np.array_equal(ds[name].values[multi[a]], centres[:, a]), name
    step = (arrays["grid_upper"] - arrays["grid_lower"]) / arrays["grid_shape"]
    assert np.array_equal(step, arrays["grid_step"])
    assert str(arrays["grid_axis_order"]) == "ij"


def test_per_agent_arrays_are_picked_by_shape():
    """An array a later run adds, (T, N) per agent, becomes a column and a (time, agent) variable;
    ``detected`` (T, K) stays per obstacle even when K == N."""
    T, N = 3, 2
    rng = np.random.default_rng(0)
    arrays = {
        "t": np.array([0.0, 0.1, 0.2]),
        "p": rng.normal(size=(T, N, 3)),
        "v": rng.normal(size=(T, N)),
        "detected": rng.uniform(size=(T, N)),
    }
    df = to_dataframe(arrays)
    assert np.array_equal(df["v"].to_numpy().reshape(T, N), arrays["v"])
    assert "detected" not in df.columns
    ds = to_xarray(arrays)
    assert ds["v"].dims == ("time", "agent") and np.array_equal(ds["v"].values, arrays["v"])
    assert ds["detected"].dims == ("time", "obstacle")
    assert np.array_equal(ds["detected"].values, arrays["detected"])


def test_obstacle_poses_stay_per_obstacle_when_k_equals_n():
    """``obstacle_pose`` (T, K, 3) has the shape of an agent array when K == N: it is not one."""
    T, N = 3, 2
    rng = np.random.default_rng(1)
    arrays = {
        "t": np.array([0.0, 0.1, 0.2]),
        "p": rng.normal(size=(T, N, 3)),
        "obstacle_pose": rng.normal(size=(T, N, 3)),
    }
    df = to_dataframe(arrays)
    assert not [c for c in df.columns if c.startswith("obstacle_pose")]
    ds = to_xarray(arrays)
    assert ds["obstacle_pose"].dims == ("time", "obstacle", "pose")
    assert ds["pose"].values.tolist() == ["dx", "dy", "yaw"]
    assert np.array_equal(ds["obstacle_pose"].values, arrays["obstacle_pose"])


def test_old_npz_without_grid_keys_still_loads(run_dir, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(run_dir, old)
    arrays = {k: v for k, v in _npz(run_dir).items() if k not in GRID_KEYS}
    write_npz(old / "trajectory.npz", arrays)
    run = load_run(old)
    assert not set(run.arrays) & set(GRID_KEYS)
    grid = run.grid()  # from resolved.yaml
    new = load_run(run_dir).grid()
    assert grid.shape == new.shape and np.array_equal(grid.lo, new.lo)
    ds = run.to_xarray()
    assert np.array_equal(ds["final_coverage"].values.ravel(), arrays["final_coverage"])
    assert np.array_equal(run.to_dataframe()["x"].to_numpy(), arrays["p"][:, :, 0].ravel())
    # nothing says what the grid was: the fields keep their flat cells
    (old / "resolved.yaml").unlink()
    ds = load_run(old).to_xarray()
    assert ds["final_coverage"].dims == ("cell",)
    assert np.array_equal(ds["final_coverage"].values, arrays["final_coverage"])


def test_grid_keys_that_do_not_describe_the_grid_are_refused(run_dir, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(run_dir, bad)
    arrays = _npz(run_dir)
    arrays["grid_shape"] = arrays["grid_shape"] + 1
    write_npz(bad / "trajectory.npz", arrays)
    with pytest.raises(MapError, match=r"trajectory.npz: grid_shape: expected \["):
        load_run(bad)
    del arrays["grid_step"]
    write_npz(bad / "trajectory.npz", arrays)
    with pytest.raises(MapError, match="grid_step: expected all of"):
        load_run(bad)


@pytest.mark.parametrize("module, method", [("pandas", to_dataframe), ("xarray", to_xarray)])
def test_a_missing_extra_says_what_to_install(monkeypatch, module, method):
    monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    arrays = {"t": np.zeros(1), "p": np.zeros((1, 1, 3))}
    with pytest.raises(DependencyError, match=r"needs " + module + r".*descswarm_geo\[frames\]"):
        method(arrays)
