"""SIGINT and SIGTERM during a run: it stops after the current step, saves whole files, exits
130 / 143 (issue 15); a second signal aborts at once and still leaves only whole files."""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from descswarm_geo.interrupts import stop_on_signals
from descswarm_geo.rundir import load_run

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, "-c", "import sys; from descswarm_geo.cli import main; sys.exit(main())"]


def _start(out, steps=20000):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(RUN + ["run", str(ROOT / "maps" / "fig3.yaml"), "--out", str(out),
                                   "--steps", str(steps), "--no-plots"],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    # wait for the line printed just before the step loop starts
    lines = []
    while True:
        line = proc.stderr.readline()
        assert line, "the run ended before it started: " + "".join(lines)
        lines.append(line)
        if "steps of dt" in line:
            return proc, lines


def _no_partial_files(out):
    leftovers = [p.name for p in Path(out).glob(".*.tmp")] if Path(out).exists() else []
    assert leftovers == []


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130)] * 3 + [(signal.SIGTERM, 143)] * 2)
def test_signal_stops_the_run_between_steps_and_saves_it(tmp_path, sig, code):
    out = tmp_path / "run"
    proc, _ = _start(out)
    time.sleep(random.uniform(0.1, 2.0))
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr and "SystemError" not in stderr
    assert f"interrupted by {signal.Signals(sig).name}" in stderr
    run = load_run(out)
    assert run.metrics["interrupted"] is True and run.metrics["stopped"] == "interrupted"
    T = run.arrays["p"].shape[0]
    assert 1 <= T < 20001 and run.metrics["steps"] == T - 1
    assert np.all(np.isfinite(run.arrays["p"]))
    _no_partial_files(out)


def test_second_signal_aborts_and_leaves_only_whole_files(tmp_path):
    out = tmp_path / "run"
    proc, _ = _start(out)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    _no_partial_files(out)
    if (out / "trajectory.npz").exists():  # it may have finished the first file before the second
        with np.load(out / "trajectory.npz") as data:
            assert data["p"].ndim == 3


def test_stop_flag_is_polled_between_steps():
    from descswarm_geo.mapfile import load_map
    from descswarm_geo.simulation import Simulation

    calls = []

    def stop():
        calls.append(1)
        return len(calls) > 5

    res = Simulation(load_map(ROOT / "maps" / "fig8.yaml")).run(
        steps=100, progress=False, stop=stop
    )
    assert res.interrupted and res.metrics["stopped"] == "interrupted"
    assert res.p.shape[0] == 6  # five steps taken, the state after the fifth recorded


def test_handlers_are_restored():
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with stop_on_signals() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        assert stop() and stop.exit_code == 130 and stop.name == "SIGINT"
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


# ------------------------------------------------------------------- sweeps
# every run fails at once in its worker (the agent starts inside the obstacle): a row per run
# without a simulation, so the test spends its time on the interrupt, not on the kernels
SWEEP_MAP = """\
version: 1
domain: {bounds: [[0, 0], [6, 6]], resolution: 0.5}
obstacles:
  - circle: {center: [3, 3], radius: 1.0}
agents:
  - position: [3, 3]
    descriptor: {type: gaussian, sigma: 1.0}
simulation: {dt: 0.05, steps: 5}
"""


@pytest.mark.slow  # starts a local cluster in a subprocess: about 10 s on an idle machine
def test_sigterm_stops_a_sweep_whole_and_its_workers_quietly(tmp_path):
    """SIGTERM to the whole process group (as a batch scheduler sends it) once the first row is
    written: exit 143, the finished rows in a whole parquet, no traceback from the sweep or its
    workers, and no worker left behind."""
    import pyarrow.parquet as pq

    (tmp_path / "m.yaml").write_text(SWEEP_MAP)
    out = tmp_path / "sw"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(RUN + ["sweep", str(tmp_path / "m.yaml"), "--out", str(out),
                                   "--seeds", "0..5000", "--workers", "1"],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while not (out / "results.parquet").exists():
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGTERM)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr and "sweep: interrupted" in stderr, stderr
    table = pq.read_table(out / "results.parquet")
    assert 1 <= table.num_rows < 5001
    assert len(set(table.column("id").to_pylist())) == table.num_rows
    _no_partial_files(out)
    for _ in range(100):  # the cluster's processes end with the sweep
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("worker processes outlived the sweep")


def _children(pid):
    """Pids of the live processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            # "pid (comm) state ppid ...": comm may hold spaces, so split after its ')'
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_sigterm_to_bench_alone_stops_its_scenario_worker(tmp_path):
    """SIGTERM to the bench process only (``kill PID``, ``timeout``), not its group: the
    scenario runs in a child process, which must not go on alone; exit 143, no JSON."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = tmp_path / "b.json"
    proc = subprocess.Popen(RUN + ["bench", "--scenarios", "grid4096", "--out", str(out)],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not (kids := _children(proc.pid)):
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.05)
        time.sleep(0.5)  # the worker is importing or building its scenario
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=60)
        for _ in range(100):
            if not any(Path(f"/proc/{k}").exists() for k in kids):
                break
            time.sleep(0.1)
        else:
            pytest.fail(f"the scenario worker outlived the bench: {kids}")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert proc.returncode == 143, stderr
    assert not out.exists()
