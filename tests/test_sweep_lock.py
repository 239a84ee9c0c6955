"""Concurrent sweeps: one sweep at a time writes a sweep directory; a second is refused, naming
the holder.

Each case asserts the exit code, that the message names the directory and
who holds it, that no traceback is printed, and that no row is lost.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")
pytest.importorskip("filelock")

from test_sweep import QUICK_MAP, _opened

from descswarm_geo.cli import main
from descswarm_geo.errors import OutputError
from descswarm_geo.sweep import RESULTS_FILE, read_results
from descswarm_geo.sweep.storage import LOCK_FILE, OWNER_FILE, sweep_lock

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
HOLD = """
import sys, time
from descswarm_geo.sweep.storage import sweep_lock
with sweep_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()
"""


@pytest.fixture
def quick_map(tmp_path):
    p = tmp_path / "quick.yaml"
    p.write_text(QUICK_MAP)
    return p


@pytest.fixture
def holder(tmp_path):
    """Another process holding the lock of ``tmp_path/sw``."""
    out = tmp_path / "sw"
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out)],
        env=ENV,
        text=True,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
    )
    try:
        assert proc.stdout.readline().strip() == "locked"
        yield out, proc
    finally:
        if proc.poll() is None:
            proc.stdin.close()
            proc.wait(30)


def test_second_sweep_is_refused_naming_the_holder(holder, quick_map, tmp_path, capsys):
    out, proc = holder
    before = sorted(p.name for p in out.iterdir())
    assert main(["sweep", str(quick_map), "--out", str(out), "--seeds", "0..1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert f"{out}: another sweep is writing to this directory (held by pid {proc.pid} on " in err
    assert "choose another --out" in err
    assert sorted(p.name for p in out.iterdir()) == before  # no results, no sweep.json
    assert not (out / RESULTS_FILE).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["quick.yaml", "sw"]


def test_the_lock_is_released_when_its_holder_dies(holder):
    out, proc = holder
    with pytest.raises(OutputError, match="another sweep is writing"), sweep_lock(out):
        pass
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    with sweep_lock(out):  # the OS released it with the process
        assert (out / OWNER_FILE).exists()
    assert not (out / OWNER_FILE).exists() and (out / LOCK_FILE).exists()


def test_lock_is_released_after_a_sweep(quick_map, tmp_path):
    from descswarm_geo.sweep import sweep

    out = tmp_path / "sw"
    with _opened(1) as client:
        sweep(quick_map, seeds="0..1", out=out, client=client, progress=False)
        sweep(quick_map, seeds="2..3", out=out, client=client, progress=False)
    with sweep_lock(out):
        pass
    assert len(read_results(out)) == 4


@pytest.mark.slow
def test_two_sweep_processes_into_one_directory_lose_no_row(quick_map, tmp_path):
    """Two ``descswarm sweep`` processes at once: the second exits 2, the first keeps every row."""
    out = tmp_path / "sw"
    with _opened(1) as client:
        addr = client.scheduler.address

        def start(seeds):
            argv = [
                "sweep",
                str(quick_map),
                "--seeds",
                seeds,
                "--out",
                str(out),
                "--scheduler",
                addr,
                "--steps",
                "60",
                "--quiet",
            ]
            return subprocess.Popen(
                [sys.executable, "-m", "descswarm_geo.cli", *argv],
                env=ENV,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )

        first = start("0..7")
        deadline = time.monotonic() + 120
        while not (out / OWNER_FILE).exists() and first.poll() is None:
            assert time.monotonic() < deadline
            time.sleep(0.02)
        second = start("100..103")
        err2 = second.communicate(timeout=120)[1]
        _, err1 = first.communicate(timeout=300)
    assert first.returncode == 0, err1
    if second.returncode == 0:  # the first had finished before the second took the lock
        assert len(read_results(out)) == 12
        pytest.skip("the first sweep ended before the second started; nothing overlapped")
    assert second.returncode == 2 and "Traceback" not in err2
    assert f"{out}: another sweep is writing to this directory (held by pid {first.pid} " in err2
    df = read_results(out)
    assert sorted(df["seed"]) == list(range(8)) and (df["status"] == "ok").all()
