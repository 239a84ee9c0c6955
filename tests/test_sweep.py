"""Sweeps on Dask: run list, ids, resume, failures, a killed worker, worker-count independence.

Every test that needs workers uses a ``LocalCluster`` of processes with one
thread each (``processes=True``, no dashboard) and closes it in a fixture.
The map is tiny: a 10 m x 10 m domain at 0.25 m, one disc, three agents
placed at random so that the seed matters; a run takes a few hundredths of a
second per 20 steps.
"""

import contextlib
import importlib.util
import json
import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

import pandas as pd
import pyarrow.parquet as pq
from distributed import Client, LocalCluster

from descswarm_geo import cli
from descswarm_geo.errors import ConfigError, MapError
from descswarm_geo.sweep import (
    RESULTS_FILE,
    TIMING_COLUMNS,
    parse_grid,
    parse_seeds,
    parse_values,
    plan,
    read_results,
    report,
    run_id,
    run_task,
    sweep,
)

ROOT = Path(__file__).resolve().parents[1]

QUICK_MAP = """\
version: 1
name: quick
domain:
  bounds: [[0, 0], [10, 10]]
  resolution: 0.25
obstacles:
  - circle: {center: [5, 5], radius: 1.0}
task:
  type: static
  demand: 1.0
agents:
  - random:
      count: 3
      region: {box: {min: [1, 1], max: [9, 9]}}
    descriptor: {type: gaussian, sigma: 1.0}
controller:
  beta: 1.0
  obstacle: {r: 0.2, R: 1.0}
  collision: {omega: 1.0, r: 0.2, R: 1.0, D: 1.5, d: 2.0}
simulation:
  dt: 0.05
  steps: 20
"""


def _cluster(n):
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    return cluster, Client(cluster)


@contextlib.contextmanager
def _opened(n):
    cluster, client = _cluster(n)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


@pytest.fixture(scope="module")
def client2():
    with _opened(2) as client:
        yield client


@pytest.fixture
def quick_map(tmp_path):
    p = tmp_path / "quick.yaml"
    p.write_text(QUICK_MAP)
    return p


def _worker_pids(client):
    return client.run(os.getpid)


# ----------------------------------------------------------------- parsing
def test_values_lists_and_ranges():
    assert parse_values("0.5,1,2") == [0.5, 1, 2]
    assert parse_values("0.1:1.0:10") == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    assert parse_values("0:10:3") == [0, 5, 10]
    assert parse_values("0:1:2,5") == [0.0, 1.0, 5]
    assert parse_values("2:2:1") == [2]
    assert parse_values("clipped,quadratic") == ["clipped", "quadratic"]
    assert parse_values("[1, 2],[3, 4]") == [[1, 2], [3, 4]]
    assert parse_values("true,false") == [True, False]
    for bad in ("1,,2", "0:1:0", "0:1:2.5"):
        with pytest.raises(ConfigError, match="--set"):
            parse_values(bad, key="controller.beta")


def test_grid_and_seeds():
    assert parse_grid(["a.b=1,2", "c=x"]) == {"a.b": [1, 2], "c": ["x"]}
    assert parse_grid({"a": np.linspace(0, 1, 3), "b": 4, "c": "1:3:3"}) == {
        "a": [0.0, 0.5, 1.0], "b": [4], "c": [1, 2, 3]}
    with pytest.raises(ConfigError, match="set twice"):
        parse_grid(["a=1", "a=2"])
    with pytest.raises(ConfigError, match="KEY.PATH=V1"):
        parse_grid(["a"])
    assert parse_seeds("0..3") == [0, 1, 2, 3]
    assert parse_seeds("1,2,3") == [1, 2, 3]
    assert parse_seeds("3,0..1,3") == [3, 0, 1]
    assert parse_seeds(range(3)) == [0, 1, 2]
    assert parse_seeds(7) == [7]
    assert parse_seeds(None) == [None]
    for bad in ("3..1", "a", "-1", ""):
        with pytest.raises(ConfigError, match="seeds"):
            parse_seeds(bad)


def test_plan_is_the_product_and_ids_identify_runs(quick_map, tmp_path):
    runs = plan(quick_map, ["controller.beta=0.5,1,2", "controller.collision.alpha=0.1:0.2:2"],
                "0..3")
    assert len(runs) == 3 * 2 * 4
    assert len({r.id for r in runs}) == len(runs)
    assert [r.seed for r in runs[:5]] == [0, 1, 2, 3, 0]
    assert runs[0].overrides == {"controller.beta": 0.5, "controller.collision.alpha": 0.1}
    assert runs[0].columns == {"controller.beta": 0.5, "controller.collision.alpha": 0.1}
    # the same content elsewhere, written differently, gives the same ids
    other = tmp_path / "elsewhere" / "renamed.yaml"
    other.parent.mkdir()
    other.write_text(QUICK_MAP.replace("beta: 1.0", "beta: 1"))
    again = plan(
        other,
        {"controller.beta": [0.5, 1.0, 2.0], "controller.collision.alpha": [0.1, 0.2]},
        range(4),
    )
    assert [r.id for r in again] == [r.id for r in runs]
    # setting a key to its value in the file is the same run; steps and seed count
    base = plan(quick_map)[0]
    assert plan(quick_map, {"controller.beta": 1})[0].id == base.id
    assert plan(quick_map, steps=30)[0].id != base.id
    assert plan(quick_map, seeds=1)[0].id != base.id
    # duplicates in the grid are one run
    assert len(plan(quick_map, {"controller.beta": [1, 1.0, 2]})) == 2
    with pytest.raises(ConfigError, match="simulation.steps"):
        plan(quick_map, {"simulation.steps": [10, 20]}, steps=5)
    with pytest.raises(MapError, match="file not found"):
        plan(tmp_path / "missing.yaml")


def test_run_id_is_a_content_hash():
    a = run_id({"x": {"b": 1, "a": [1.0, 2]}}, 3, None)
    assert a == run_id({"x": {"a": [1, 2.0], "b": 1.0}}, 3, None)
    assert a != run_id({"x": {"a": [1, 2], "b": 1}}, 3, 10)
    assert len(a) == 16 and int(a, 16) >= 0


def test_run_task_in_process(quick_map):
    ok, bad = plan(quick_map, {"controller.collision.D": [1.5, 2.5]}, seeds=0)
    row = run_task(ok)["row"]
    assert row["status"] == "ok" and row["seed"] == 0 and row["controller.collision.D"] == 1.5
    assert row["steps"] == 20 and isinstance(row["J_final"], float)
    assert json.loads(row["versions"])["descswarm_geo"]
    res = run_task(bad, keep_trajectories=True)
    assert res["files"] == {}
    assert res["row"]["status"].startswith(
        f"{ok.map}: controller.collision: need 0 <= r < R <= D < d"
    )


def test_sweep_files_go_through_fileio(quick_map, tmp_path):
    """runs/<id>/ and sweep.json: written atomically with a plain open's mode, JSON without NaN."""
    from descswarm_geo.fileio import json_text
    from descswarm_geo.sweep import storage

    run = plan(quick_map, seeds=0)[0]
    res = run_task(run, keep_trajectories=True)
    assert res["row"]["status"] == "ok"
    storage.write_run_files(tmp_path, run.id, res["files"])
    storage.write_sweep_info(tmp_path, str(quick_map), ["controller.beta"])
    run_dir = tmp_path / "runs" / run.id
    assert sorted(p.name for p in run_dir.iterdir()) == ["metrics.json", "resolved.yaml",
                                                          "trajectory.npz"]
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert (run_dir / "metrics.json").read_text() == json_text(metrics)  # one format for every run
    assert metrics["steps"] == 20 and res["row"]["J_final"] == metrics["J_final"]
    assert json.loads((tmp_path / "sweep.json").read_text())["parameters"] == ["controller.beta"]
    umask = os.umask(0o022)
    os.umask(umask)
    for p in [*run_dir.iterdir(), tmp_path / "sweep.json"]:
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask, p.name
    assert not list(tmp_path.rglob(".*.tmp"))
    with pytest.raises(ValueError, match="JSON"):  # a NaN is an error, not a non-standard token
        storage.table_cell({"x": float("nan")})


def test_import_stays_light():
    code = ("import sys, descswarm_geo.sweep; "
            "print(sorted(m for m in ('dask', 'distributed', 'pandas', 'pyarrow', 'matplotlib') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# --------------------------------------------------------------- on a cluster
def test_sweep_writes_rows_and_trajectories(client2, quick_map, tmp_path):
    out = tmp_path / "sw"
    df = sweep(quick_map, {"controller.beta": [0.5, 2]}, seeds="0..1", client=client2, out=out,
               keep_trajectories=True, progress=False)
    assert len(df) == 4 and (df["status"] == "ok").all()
    assert list(df.columns[:4]) == ["id", "status", "seed", "controller.beta"]
    assert df.attrs["sweep"] == {"runs": 4, "skipped": 0, "ran": 4, "failed": 0}
    on_disk = pd.read_parquet(out / RESULTS_FILE)
    assert sorted(on_disk["id"]) == sorted(df["id"])
    for rid in df["id"]:
        run = out / "runs" / rid
        with np.load(run / "trajectory.npz") as z:
            assert z["p"].shape == (21, 3, 3)
        assert json.loads((run / "metrics.json").read_text())["steps"] == 20
        assert (run / "resolved.yaml").exists()
    # the seeds re-draw the placements: different starts, different results
    assert df.groupby("controller.beta")["J_initial"].nunique().min() == 2
    assert not list(out.glob(".*.tmp"))
    umask = os.umask(0o022)
    os.umask(umask)
    assert stat.S_IMODE((out / RESULTS_FILE).stat().st_mode) == 0o666 & ~umask  # not 0600


def test_resume_skips_what_is_done(client2, quick_map, tmp_path):
    out = tmp_path / "sw"
    grid = {"controller.beta": [0.5, 1.0]}
    first = sweep(quick_map, grid, seeds="0..1", client=client2, out=out, progress=False)
    assert first.attrs["sweep"]["ran"] == 4
    full = sweep(quick_map, grid, seeds="0..3", client=client2, out=out, progress=False)
    assert full.attrs["sweep"] == {"runs": 8, "skipped": 4, "ran": 4, "failed": 0}
    table = read_results(out)
    assert len(table) == 8 and not table["id"].duplicated().any()
    # the first four rows were not run again: their wall times are unchanged
    old = first.set_index("id")["task_wall_s"]
    assert (table.set_index("id").loc[old.index, "task_wall_s"] == old).all()
    again = sweep(quick_map, grid, seeds="0..3", client=client2, out=out, progress=False)
    assert again.attrs["sweep"]["ran"] == 0
    pd.testing.assert_frame_equal(again, full)


def test_interrupted_sweep_keeps_finished_rows_and_resumes(client2, quick_map, tmp_path,
                                                           monkeypatch):
    import descswarm_geo.sweep.driver as sw

    out = tmp_path / "sw"
    grid = {"controller.beta": [0.5, 1.0, 2.0]}
    real = sw._Bar.update

    def ctrl_c(self, done, failed, *, force=False):
        real(self, done, failed, force=force)
        if done == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(sw._Bar, "update", ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        sweep(quick_map, grid, seeds="0..3", client=client2, out=out, progress=False,
              flush_every=60)
    monkeypatch.setattr(sw._Bar, "update", real)
    kept = pq.read_table(out / RESULTS_FILE)  # a complete file with what had finished
    assert kept.num_rows == 3
    df = sweep(quick_map, grid, seeds="0..3", client=client2, out=out, progress=False)
    assert df.attrs["sweep"]["skipped"] == 3 and df.attrs["sweep"]["ran"] == 9
    table = read_results(out)
    assert len(table) == 12 and table["id"].is_unique
    assert set(table["id"]) == {r.id for r in plan(quick_map, grid, "0..3")}


def test_failures_are_recorded_and_the_others_go_on(client2, quick_map, tmp_path):
    """An invalid combination, a task that raises and a task that kills its worker."""

    def patch():
        import descswarm_geo.mapfile as mf

        mf._real_load_map = getattr(mf, "_real_load_map", mf.load_map)

        def load_map(path, overrides=None, *, seed=None, **kw):
            valid = overrides.get("controller.collision.D") == 1.5
            if valid and seed == 1:
                raise RuntimeError("boom in the model")
            if valid and seed == 2:
                os._exit(1)  # a hard crash: the nanny restarts the worker
            return mf._real_load_map(path, overrides, seed=seed, **kw)

        mf.load_map = load_map

    def unpatch():
        import descswarm_geo.mapfile as mf

        if hasattr(mf, "_real_load_map"):
            mf.load_map = mf._real_load_map

    def strict(dask_scheduler, failures, saturation):
        old = dask_scheduler.allowed_failures, dask_scheduler.WORKER_SATURATION
        dask_scheduler.allowed_failures = failures
        dask_scheduler.WORKER_SATURATION = saturation
        return old

    # no retries after a worker death, one task per worker: only the crashing run fails
    old = client2.run_on_scheduler(strict, failures=0, saturation=1.0)
    client2.run(patch)
    try:
        df = sweep(quick_map, {"controller.collision.D": [1.5, 2.5]}, seeds="0..3",
                   client=client2, out=tmp_path / "sw", progress=False)
    finally:
        client2.run_on_scheduler(strict, failures=old[0], saturation=old[1])
        client2.wait_for_workers(2, timeout=60)
        client2.run(unpatch)
    assert len(df) == 8 and df["id"].is_unique
    by = df.set_index(["controller.collision.D", "seed"])["status"]
    assert (by.loc[2.5].str.contains("need 0 <= r < R <= D < d")).all()
    assert by.loc[(1.5, 0)] == "ok" and by.loc[(1.5, 3)] == "ok"
    assert by.loc[(1.5, 1)] == "RuntimeError: boom in the model"
    assert by.loc[(1.5, 2)].startswith("KilledWorker")
    assert df.attrs["sweep"]["failed"] == 6
    assert len(read_results(tmp_path / "sw")) == 8


def test_killed_worker_loses_no_run(client2, quick_map, tmp_path):
    out = tmp_path / "sw"
    grid = {"controller.beta": [0.5, 1.0, 2.0]}
    seeds = "0..3"
    expected = {r.id for r in plan(quick_map, grid, seeds, steps=100)}
    pids = _worker_pids(client2)
    victim_addr, victim = min(pids.items())
    seen = {}
    stop = threading.Event()

    def killer():
        while not stop.is_set():
            try:
                n = pq.read_metadata(out / RESULTS_FILE).num_rows
            except (OSError, ValueError):
                n = 0
            if n >= 2:
                seen["rows"] = n
                seen["processing"] = len(client2.processing().get(victim_addr, ()))
                os.kill(victim, signal.SIGKILL)
                seen["killed"] = victim
                return
            time.sleep(0.01)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    try:
        df = sweep(quick_map, grid, seeds=seeds, client=client2, out=out, steps=100,
                   progress=False, flush_every=0)
    finally:
        stop.set()
        thread.join(10)
        client2.wait_for_workers(2, timeout=120)
    assert "rows" in seen, "the sweep ended before the kill"
    assert seen.get("killed") == victim, "the worker was not killed"
    assert seen["rows"] < len(expected) and seen["processing"] >= 1
    assert victim not in _worker_pids(client2).values()  # the nanny started a new one
    table = read_results(out)
    assert len(table) == len(expected) and table["id"].is_unique
    assert set(table["id"]) == expected == set(df["id"])
    assert (table["status"] == "ok").all()


def test_results_do_not_depend_on_the_number_of_workers(client2, quick_map, tmp_path):
    grid = {"controller.beta": [0.5, 2.0], "controller.collision.D": [1.5, 3.0]}
    two = sweep(quick_map, grid, seeds="0..2", client=client2, out=tmp_path / "two", progress=False)
    with _opened(1) as client1:
        one = sweep(quick_map, grid, seeds="0..2", client=client1, out=tmp_path / "one",
                    progress=False)

    def norm(df):
        return df.drop(columns=list(TIMING_COLUMNS)).sort_values("id").reset_index(drop=True)

    assert (two["status"] == "ok").sum() == 6  # D = 3 > d = 2 is invalid
    pd.testing.assert_frame_equal(norm(one), norm(two))
    pd.testing.assert_frame_equal(norm(read_results(tmp_path / "one")),
                                  norm(read_results(tmp_path / "two")))


# ---------------------------------------------------------------------- CLI
def test_cli_sweep_and_report(client2, quick_map, tmp_path, capsys):
    out = tmp_path / "sw"
    addr = client2.scheduler.address
    argv = ["sweep", str(quick_map), "--set", "controller.beta=0.5,1", "--set",
            "controller.collision.D=1.5,3", "--seeds", "0..1", "--out", str(out),
            "--scheduler", addr, "--steps", "20"]
    assert cli.main(argv) == 0
    cap = capsys.readouterr()
    assert "controller.beta (2) x controller.collision.D (2) x seeds (2) = 8 runs" in cap.err
    summary = json.loads(cap.out)
    assert summary["runs"] == 8 and summary["ran"] == 8 and summary["ok"] == 4
    assert cli.main(argv + ["--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["skipped"] == 8

    assert cli.main(["sweep-report", str(out)]) == 0
    text = capsys.readouterr().out
    assert "controller.beta" in text and "J_final" in text and "deadlock" in text
    assert (out / "report.png").stat().st_size > 1000
    summary_df, png = report(out, plot=False)
    assert png is None
    assert summary_df.loc[("controller.collision.D", "3.0"), ("ok", "")] == 0
    assert summary_df.loc[("controller.beta", "0.5"), ("runs", "")] == 4

    assert cli.main(["sweep", str(quick_map), "--set", "controller.beta", "--out", str(out)]) == 2
    assert "expected KEY.PATH=V1" in capsys.readouterr().err
    assert cli.main(["sweep", str(quick_map), "--seeds", "3..1", "--out", str(out)]) == 2
    assert cli.main(["sweep", str(quick_map), "--out", str(out), "--workers", "2",
                     "--scheduler", addr]) == 2
    assert cli.main(["sweep-report", str(tmp_path / "nothing")]) == 2


def test_cli_killed_mid_sweep_leaves_a_readable_file(client2, quick_map, tmp_path):
    """SIGKILL of the client process: the results file is complete, a rerun resumes."""
    out = tmp_path / "sw"
    addr = client2.scheduler.address
    argv = ["sweep", str(quick_map), "--set", "controller.beta=0.5,1,2", "--seeds", "0..3",
            "--out", str(out), "--scheduler", addr, "--steps", "80", "--quiet"]
    env = dict(os.environ,
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "descswarm_geo.cli", *argv], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / RESULTS_FILE).exists():
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(30)
    # the kill must have hit a running sweep: one that had ended by itself exits with 0
    assert proc.returncode == -signal.SIGKILL, (
        f"the sweep ended before the kill ({proc.returncode})"
    )
    first = pq.read_table(out / RESULTS_FILE)
    assert 1 <= first.num_rows < 12
    assert cli.main(argv) == 0
    table = read_results(out)
    assert len(table) == 12 and table["id"].is_unique and (table["status"] == "ok").all()


# ------------------------------------------------------------------ example
@pytest.mark.parametrize("geometry", ["fig5", "wall"])
def test_deadlock_study_example(client2, geometry, capsys):
    spec = importlib.util.spec_from_file_location("deadlock_study",
                                                  ROOT / "examples" / "deadlock_study.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    table = mod.main(n_seeds=2, steps=30, geometry=geometry, client=client2)
    assert list(table.index) == [0.0, 3.0]
    assert {"runs", "ok", "deadlocks", "deadlock_rate"} <= set(table.columns)
    assert (table["runs"] == 2).all() and (table["ok"] == 2).all()
    assert "deadlocks over 2 random starts" in capsys.readouterr().out


def test_the_sync_cancel_race_of_distributed_is_not_shown_and_nothing_else_is_hidden():
    """distributed's ``sync``, interrupted before its coroutine started, logs a NameError from
    its ``cancel`` callback through tornado (a traceback on a clean SIGTERM of a sweep). The
    sweep's filter drops exactly that record: a NameError raised elsewhere, another error from
    that ``cancel``, or a record without an exception still pass."""
    import logging

    from descswarm_geo.sweep.driver import _SyncCancelFilter

    def record_of(source, filename):
        ns = {}
        # a function compiled under that file name, as the traceback's last frame
        exec(compile(source, filename, "exec"), ns)  # noqa: S102
        try:
            ns["cancel"]()
        except Exception:  # noqa: BLE001 - whatever the snippet raises is the record's
            exc_info = sys.exc_info()
        return logging.LogRecord("tornado.application", logging.ERROR, filename, 1,
                                 "Exception in callback", None, exc_info)

    race = "def cancel():\n    if future is not None:\n        pass\nfuture = None\ndel future\n"
    f = _SyncCancelFilter()
    assert not f.filter(record_of(race, "/site-packages/distributed/utils.py"))
    assert f.filter(record_of(race, "/site-packages/other/utils.py"))
    assert f.filter(record_of("def cancel():\n    raise ValueError('x')\n",
                              "/site-packages/distributed/utils.py"))
    plain = logging.LogRecord("tornado.application", logging.ERROR, "x", 1, "no exc", None, None)
    assert f.filter(plain)
